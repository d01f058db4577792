/* Copyright 2026 The lwr4_fri_bridge authors
 * SPDX-License-Identifier: Apache-2.0
 *
 * nearest.py in C, part two: how the elbow circle is cut into search pieces (_pieces,
 * _parts, swing_points) and the split of A1 + E1 (A4 + A6) at a singularity.
 */
#include <math.h>
#include <stddef.h>

#include "ik_kernel.h"

#define PIECE_RAD 0.8
#define SWING_RAD 0.5

/* _nearest_split: (q_i, q_k) with q_i + q_k = total (any turn), within limits, nearest. */
void ik_nearest_split(double total, int i, int k, const double *seed, const double *w,
                      const IkLimits *lim, double *qi, double *qk)
{
    double lo_i = lim->lo[i], hi_i = lim->hi[i], lo_k = lim->lo[k], hi_k = lim->hi[k];
    double wi = w[i], wk = w[k], turns[3] = {-2.0 * IK_PI, 0.0, 2.0 * IK_PI};
    double best_cost = 0.0, best_x = 0.0, best_y = 0.0;
    int m, found = 0;

    for (m = 0; m < 3; m++) {
        double t = ik_wrap(total) + turns[m], lo, hi, x, cost;
        lo = PY_MAX(lo_i, t - hi_k);
        hi = PY_MIN(hi_i, t - lo_k);
        if (lo > hi) {
            continue;
        }
        x = wi + wk > 0.0 ? (wi * seed[i] + wk * (t - seed[k])) / (wi + wk) : seed[i];
        x = PY_MIN(hi, PY_MAX(lo, x));
        cost = wi * ik_sq(x - seed[i]) + wk * ik_sq(t - x - seed[k]);
        if (!found || cost < best_cost) {
            found = 1;
            best_cost = cost;
            best_x = x;
            best_y = t - x;
        }
    }
    if (!found) {
        *qi = seed[i];
        *qk = ik_wrap(total - seed[i]);
        return;
    }
    *qi = best_x;
    *qk = best_y;
}

/* _parts: [lo, hi] cut at every cut point (any turn); returns the number of parts. */
int ik_parts(const double *cuts, int ncuts, double lo, double hi, double out[][2])
{
    double points[34];
    int n = 1, i, j, count = 0;

    points[0] = lo;
    for (i = 0; i < ncuts; i++) {
        double x = lo + ik_pymod(cuts[i] - lo, IK_TWO_PI);
        if (x < hi) {
            /* stable insertion into the sorted inner points */
            for (j = n; j > 1 && x < points[j - 1]; j--) {
                points[j] = points[j - 1];
            }
            points[j] = x;
            n++;
        }
    }
    points[n++] = hi;
    for (i = 0; i + 1 < n; i++) {
        if (points[i + 1] > points[i]) {
            out[count][0] = points[i];
            out[count][1] = points[i + 1];
            count++;
        }
    }
    return count;
}

int ik_swing_points(const double *f, double out[4])
{
    static const int ks[2] = {6, 21};  /* C2, C6 */
    double cos_swing = cos(SWING_RAD);
    int count = 0, i;

    for (i = 0; i < 2; i++) {
        double fc = f[ks[i]], fs = f[ks[i] + 1], fk = f[ks[i] + 2];
        double norm = ik_hypot(fc, fs), peak = atan2(fs, fc);
        if (fk + norm > cos_swing) {
            out[count++] = peak;
        }
        if (fk - norm < -cos_swing) {
            out[count++] = ik_wrap(peak + IK_PI);
        }
    }
    return count;
}

static double distance_from_centre(const double *piece)
{
    double lo = piece[0], hi = piece[1];

    return lo <= 0.0 && 0.0 <= hi ? 0.0 : PY_MIN(fabs(lo), fabs(hi));
}

/* _pieces: the search pieces (lo, hi, start) of [-half, half], nearest first; -1 if full. */
int ik_make_pieces(double half, const double *cuts, int ncuts, double out[][3])
{
    double width, inner[4], points[4];
    int count = (int)ceil(2.0 * half / PIECE_RAD), ninner = 0, total = 0, k, i, m;

    if (count < 1) {
        count = 1;
    }
    if (count % 2 == 0) {
        count += 1;
    }
    width = 2.0 * half / count;
    for (i = 0; i < ncuts; i++) {
        double x = ik_wrap(cuts[i]);
        if (-half < x && x < half) {
            inner[ninner++] = x;
        }
    }
    for (k = 0; k < count; k++) {
        int j = k % 2 ? (k + 1) / 2 : -(k / 2), npoints = 0, first = total;
        double lo = (j - 0.5) * width, hi = (j + 0.5) * width;
        for (i = 0; i < ninner; i++) {
            if (lo < inner[i] && inner[i] < hi) {
                for (m = npoints; m > 0 && inner[i] < points[m - 1]; m--) {
                    points[m] = points[m - 1];
                }
                points[m] = inner[i];
                npoints++;
            }
        }
        if (total + 3 * (npoints + 1) > IK_PIECES_MAX) {
            return -1;
        }
        if (npoints == 0) {
            out[total][0] = lo;
            out[total][1] = hi;
            out[total][2] = lo <= 0.0 && 0.0 <= hi ? 0.0 : 0.5 * (lo + hi);
            total++;
            continue;
        }
        for (i = 0; i <= npoints; i++) {
            double a = i == 0 ? lo : points[i - 1], b = i == npoints ? hi : points[i];
            double ends[2];
            int nends = 0, holds_zero = a <= 0.0 && 0.0 <= b;
            for (m = 0; m < npoints; m++) {
                if (points[m] == a) {
                    ends[nends++] = a;
                    break;
                }
            }
            for (m = 0; m < npoints; m++) {
                if (points[m] == b) {
                    ends[nends++] = b;
                    break;
                }
            }
            if (holds_zero) {
                out[total][0] = a;
                out[total][1] = b;
                out[total++][2] = 0.0;
            }
            for (m = 0; m < nends; m++) {
                out[total][0] = a;
                out[total][1] = b;
                out[total++][2] = ends[m];
            }
            if (nends == 0 && !holds_zero) {
                out[total][0] = a;
                out[total][1] = b;
                out[total++][2] = 0.5 * (a + b);
            }
        }
        /* parts.sort(key=_distance_from_centre): stable */
        for (i = first + 1; i < total; i++) {
            double piece[3] = {out[i][0], out[i][1], out[i][2]};
            double key = distance_from_centre(piece);
            for (m = i; m > first && key < distance_from_centre(out[m - 1]); m--) {
                out[m][0] = out[m - 1][0];
                out[m][1] = out[m - 1][1];
                out[m][2] = out[m - 1][2];
            }
            out[m][0] = piece[0];
            out[m][1] = piece[1];
            out[m][2] = piece[2];
        }
    }
    return total;
}
