/* Copyright 2026 The lwr4_fri_bridge authors
 * SPDX-License-Identifier: Apache-2.0
 *
 * psi_distance.py in C: the weighted distance of one family to the seed as a function of
 * psi, its derivatives, the safeguarded Newton descent and the lower bounds on an interval.
 */
#include <math.h>
#include <stddef.h>

#include "ik_kernel.h"

enum { N1 = 0, D1 = 3, C2 = 6, N3 = 9, D3 = 12, N5 = 15, D5 = 18, C6 = 21, N7 = 24, D7 = 27 };

/* _spherical: one spherical joint's distance and derivatives; t gets its three joints. */
static double spherical(const double *f, int o, double c, double s, int sign,
                        const double *seed, const double *w, int j, double *grad,
                        double *hess, double t[3])
{
    double n = f[o] * c + f[o + 1] * s + f[o + 2];
    double n1 = f[o + 1] * c - f[o] * s;
    double d = f[o + 3] * c + f[o + 4] * s + f[o + 5];
    double d1 = f[o + 4] * c - f[o + 3] * s;
    double qq = n * n + d * d, p, q1, g1, h1, t1, root, k, k1, t2, g2, h2;
    double m, m1, e, e1, qe, pe, g3, h3, t3, wa, wb, wc, r1, r2, r3, a1, a2, a3;

    if (qq < 1e-60) {
        qq = 1e-60;
    }
    p = n1 * d - n * d1;
    q1 = 2.0 * (n * n1 + d * d1);
    g1 = p / qq;
    h1 = (((f[o + 2] - n) * d - n * (f[o + 5] - d)) * qq - p * q1) / (qq * qq);
    t1 = atan2(n, d);
    root = sqrt(qq);
    k = f[o + 6] * c + f[o + 7] * s + f[o + 8];
    k1 = f[o + 7] * c - f[o + 6] * s;
    t2 = atan2(root, k);
    g2 = -k1 / root;
    h2 = -((f[o + 8] - k) * root - k1 * q1 / (2.0 * root)) / qq;
    m = f[o + 9] * c + f[o + 10] * s + f[o + 11];
    m1 = f[o + 10] * c - f[o + 9] * s;
    e = f[o + 12] * c + f[o + 13] * s + f[o + 14];
    e1 = f[o + 13] * c - f[o + 12] * s;
    qe = m * m + e * e;
    if (qe < 1e-60) {
        qe = 1e-60;
    }
    pe = m1 * e - m * e1;
    g3 = pe / qe;
    h3 = (((f[o + 11] - m) * e - m * (f[o + 14] - e)) * qe
          - pe * 2.0 * (m * m1 + e * e1)) / (qe * qe);
    t3 = atan2(m, e);
    if (sign < 0) {
        t1 = t1 > 0.0 ? t1 - IK_PI : t1 + IK_PI;
        t2 = -t2;
        g2 = -g2;
        h2 = -h2;
        t3 = t3 > 0.0 ? t3 - IK_PI : t3 + IK_PI;
    }
    wa = w[j];
    wb = w[j + 1];
    wc = w[j + 2];
    r1 = t1 - seed[j];
    r2 = t2 - seed[j + 1];
    r3 = t3 - seed[j + 2];
    a1 = wa * r1;
    a2 = wb * r2;
    a3 = wc * r3;
    t[0] = t1;
    t[1] = t2;
    t[2] = t3;
    *grad = 2.0 * (a1 * g1 + a2 * g2 + a3 * g3);
    *hess = 2.0 * (wa * g1 * g1 + wb * g2 * g2 + wc * g3 * g3 + a1 * h1 + a2 * h2 + a3 * h3);
    return a1 * r1 + a2 * r2 + a3 * r3;
}

double ik_distance(const double *f, double x, int sh, int wr, const double *seed,
                   const double *w, double base, double *grad, double *hess, double t[6])
{
    double c = cos(x), s = sin(x), g1, h1, g2, h2;
    double c1 = spherical(f, 0, c, s, sh, seed, w, 0, &g1, &h1, t);
    double c2 = spherical(f, 15, c, s, wr, seed, w, 4, &g2, &h2, t + 3);

    *grad = g1 + g2;
    *hess = h1 + h2;
    return base + c1 + c2;
}

int ik_feasible(const double t[6], const IkLimits *lim)
{
    const double *lo = lim->lo, *hi = lim->hi;

    return lo[0] <= t[0] && t[0] <= hi[0] && lo[1] <= t[1] && t[1] <= hi[1]
           && lo[2] <= t[2] && t[2] <= hi[2] && lo[4] <= t[3] && t[3] <= hi[4]
           && lo[5] <= t[4] && t[4] <= hi[5] && lo[6] <= t[5] && t[5] <= hi[6];
}

void ik_family_joints(const double *f, double x, int sh, int wr, double t[6])
{
    ik_joint_values(f, cos(x), sin(x), t);
    if (sh < 0) {
        ik_flip_joints(t);
    }
    if (wr < 0) {
        ik_flip_joints(t + 3);
    }
}

/* psi_distance.descend; lim NULL means the whole interval is taken to be within limits. */
double ik_descend(const double *f, int sh, int wr, const double *seed, const double *w,
                  double base, double x, double lo, double hi, const IkLimits *lim,
                  double *x_out, int *clean)
{
    double grad, hess, t[6], cost = ik_distance(f, x, sh, wr, seed, w, base, &grad, &hess, t);
    int it;

    *clean = 1;
    if (lim != NULL && !ik_feasible(t, lim)) {
        *x_out = x;
        *clean = 0;
        return cost;
    }
    for (it = 0; it < 60; it++) {
        double step, nw, c2, g2, h2;
        int halvings = 0;
        if (hess > 0.0) {
            step = -grad / hess;
        } else {
            step = grad > 0.0 ? -0.2 : 0.2;
        }
        step = PY_MAX(-0.4, PY_MIN(0.4, step));
        nw = PY_MIN(hi, PY_MAX(lo, x + step));
        step = nw - x;
        if (step == 0.0) {
            break;
        }
        c2 = ik_distance(f, nw, sh, wr, seed, w, base, &g2, &h2, t);
        while (c2 > cost && halvings < 40) {
            step *= 0.5;
            nw = x + step;
            c2 = ik_distance(f, nw, sh, wr, seed, w, base, &g2, &h2, t);
            halvings++;
        }
        if (c2 > cost) {
            break;
        }
        if (lim != NULL && !ik_feasible(t, lim)) {
            *x_out = x;
            *clean = 0;
            return cost;
        }
        x = nw;
        cost = c2;
        grad = g2;
        hess = h2;
        if (fabs(step) < 1e-7 && hess > 0.0) {
            double last = PY_MIN(hi, PY_MAX(lo, x - grad / hess));
            if (lim == NULL) {
                x = last;
            } else {
                ik_family_joints(f, last, sh, wr, t);
                if (ik_feasible(t, lim)) {
                    x = last;
                }
            }
            break;
        }
    }
    *x_out = x;
    return cost;
}

void ik_bound_init(IkBound *bd, const double *f, double lo, double hi, const double *seed,
                   const double *w, double base)
{
    static const int ks[2] = {C2, C6}, joints[2] = {1, 5};
    int i;

    bd->f = f;
    bd->lo = lo;
    bd->hi = hi;
    bd->seed = seed;
    bd->w = w;
    bd->base = base;
    for (i = 0; i < 4; i++) {
        bd->tan_done[i] = 0;
    }
    for (i = 0; i < 2; i++) {
        int k = ks[i], joint = joints[i], sign;
        double low, high, a, b, value = seed[joint], weight = w[joint];
        ik_sinusoid_range(f[k], f[k + 1], f[k + 2], lo, hi, &low, &high);
        a = acos(PY_MIN(1.0, PY_MAX(-1.0, high)));
        b = acos(PY_MIN(1.0, PY_MAX(-1.0, low)));
        for (sign = 0; sign < 2; sign++) {
            double x = sign == 0 ? a : -b, y = sign == 0 ? b : -a;
            double gap = value < x ? x - value : (value > y ? value - y : 0.0);
            bd->cos_[i][sign] = weight * gap * gap;
        }
    }
}

double ik_bound_cheap(const IkBound *bd, int sh, int wr)
{
    return bd->base + bd->cos_[0][sh > 0 ? 0 : 1] + bd->cos_[1][wr > 0 ? 0 : 1];
}

double ik_bound_full(IkBound *bd, int sh, int wr, double enough)
{
    static const int ns[4] = {N1, N3, N5, N7}, ds[4] = {D1, D3, D5, D7};
    static const int joints[4] = {0, 2, 4, 6};
    double total = ik_bound_cheap(bd, sh, wr);
    int i;

    for (i = 0; i < 4; i++) {
        int sign = i < 2 ? sh : wr, joint = joints[i];
        if (total >= enough) {
            return total;
        }
        if (!bd->tan_done[i]) {
            double low, high, gap;
            ik_tangent_range(bd->f, ns[i], ds[i], bd->lo, bd->hi, &low, &high);
            gap = ik_angle_gap(bd->seed[joint], low + 0.0, high + 0.0);
            bd->tan_[i][0] = bd->w[joint] * gap * gap;
            gap = ik_angle_gap(bd->seed[joint], low + IK_PI, high + IK_PI);
            bd->tan_[i][1] = bd->w[joint] * gap * gap;
            bd->tan_done[i] = 1;
        }
        total += bd->tan_[i][sign > 0 ? 0 : 1];
    }
    return total;
}
