/* Copyright 2026 The lwr4_fri_bridge authors
 * SPDX-License-Identifier: Apache-2.0
 *
 * elbow_forms.py in C: the joints of one elbow sign as closed-form functions of psi, their
 * limit crossings and their ranges over an interval of psi.
 */
#include <math.h>
#include <stddef.h>

#include "ik_kernel.h"

/* Offsets of the forms (elbow_forms.N1 ... D7). */
enum { N1 = 0, D1 = 3, C2 = 6, N3 = 9, D3 = 12, N5 = 15, D5 = 18, C6 = 21, N7 = 24, D7 = 27 };

void ik_elbow_forms(const IkGeometry *g, int el, IkForms out)
{
    double ux = g->u[0], uy = g->u[1], uz = g->u[2];
    double nx = g->n[0], ny = g->n[1], nz = g->n[2];
    double bx = g->b[0], by = g->b[1], bz = g->b[2];
    double e = (double)el, k = e / IK_D_SE;
    double ka = k * g->a, kr = k * g->r, ha = g->a / IK_D_SE, hr = g->r / IK_D_SE;
    double c4 = g->c4, s4 = e * g->s4;
    const double *t = g->target;
    double x7[3] = {t[0], t[4], t[8]}, y7[3] = {t[1], t[5], t[9]}, z7[3] = {t[2], t[6], t[10]};
    double x4[9] = {
        c4 * (-ka) * nx + s4 * (-hr) * nx, c4 * (-ka) * bx + s4 * (-hr) * bx,
        c4 * kr * ux + s4 * (-ha) * ux,
        c4 * (-ka) * ny + s4 * (-hr) * ny, c4 * (-ka) * by + s4 * (-hr) * by,
        c4 * kr * uy + s4 * (-ha) * uy,
        c4 * (-ka) * nz + s4 * (-hr) * nz, c4 * (-ka) * bz + s4 * (-hr) * bz,
        c4 * kr * uz + s4 * (-ha) * uz};
    double z4[9] = {
        s4 * (-ka) * nx + c4 * hr * nx, s4 * (-ka) * bx + c4 * hr * bx,
        s4 * kr * ux + c4 * ha * ux,
        s4 * (-ka) * ny + c4 * hr * ny, s4 * (-ka) * by + c4 * hr * by,
        s4 * kr * uy + c4 * ha * uy,
        s4 * (-ka) * nz + c4 * hr * nz, s4 * (-ka) * bz + c4 * hr * bz,
        s4 * kr * uz + c4 * ha * uz};
    double kyc = -e * (bx * z7[0] + by * z7[1] + bz * z7[2]);
    double kys = e * (nx * z7[0] + ny * z7[1] + nz * z7[2]);
    const double head[18] = {
        -hr * ny, -hr * by, -ha * uy,
        -hr * nx, -hr * bx, -ha * ux,
        hr * nz, hr * bz, ha * uz,
        e * bz, -e * nz, 0.0,
        -ka * nz, -ka * bz, kr * uz,
        -kyc, -kys, 0.0};
    const double *vs[4] = {x4, z4, z4, z4}, *ws[4] = {z7, z7, y7, x7};
    const double signs[4] = {-1.0, 1.0, -1.0, 1.0};
    int i, j;

    for (i = 0; i < 18; i++) {
        out[i] = head[i];
    }
    for (i = 0; i < 4; i++) {
        const double *v = vs[i], *w = ws[i];
        for (j = 0; j < 3; j++) {
            out[18 + 3 * i + j] = signs[i] * (v[j] * w[0] + v[3 + j] * w[1] + v[6 + j] * w[2]);
        }
    }
}

int ik_form_roots(double fc, double fs, double fk, double out[2])
{
    double norm = ik_hypot(fc, fs), x, centre, half;

    if (norm < 1e-14) {
        return 0;
    }
    x = -fk / norm;
    if (x > 1.0 || x < -1.0) {
        return 0;
    }
    centre = atan2(fs, fc);
    half = acos(x);
    out[0] = ik_wrap(centre - half);
    out[1] = ik_wrap(centre + half);
    return 2;
}

/* Stable insertion sort (Python's list.sort keeps equal values in order). */
static void sort_doubles(double *v, int n)
{
    int i, j;

    for (i = 1; i < n; i++) {
        double x = v[i];
        for (j = i; j > 0 && x < v[j - 1]; j--) {
            v[j] = v[j - 1];
        }
        v[j] = x;
    }
}

int ik_limit_cuts(const double *f, const IkLimits *lim, double cuts[32])
{
    static const int atan_joints[4][3] = {{0, N1, D1}, {2, N3, D3}, {4, N5, D5}, {6, N7, D7}};
    static const int cos_joints[2][2] = {{1, C2}, {5, C6}};
    int count = 0, i, side, m;

    for (i = 0; i < 4; i++) {
        int joint = atan_joints[i][0], n = atan_joints[i][1], d = atan_joints[i][2];
        for (side = 0; side < 2; side++) {
            double l = side == 0 ? lim->lo[joint] : lim->hi[joint], cl = cos(l), sl = sin(l);
            count += ik_form_roots(f[n] * cl - f[d] * sl, f[n + 1] * cl - f[d + 1] * sl,
                                   f[n + 2] * cl - f[d + 2] * sl, cuts + count);
        }
    }
    for (i = 0; i < 2; i++) {
        int joint = cos_joints[i][0], k = cos_joints[i][1];
        double levels[4] = {cos(lim->lo[joint]), cos(lim->hi[joint]), 1.0, -1.0};
        for (m = 0; m < 4; m++) {
            count += ik_form_roots(f[k], f[k + 1], f[k + 2] - levels[m], cuts + count);
        }
    }
    sort_doubles(cuts, count);
    return count;
}

void ik_joint_values(const double *f, double c, double s, double t[6])
{
    double n1 = f[0] * c + f[1] * s + f[2];
    double d1 = f[3] * c + f[4] * s + f[5];
    double n5 = f[15] * c + f[16] * s + f[17];
    double d5 = f[18] * c + f[19] * s + f[20];

    t[0] = atan2(n1, d1);
    t[1] = atan2(sqrt(n1 * n1 + d1 * d1), f[6] * c + f[7] * s + f[8]);
    t[2] = atan2(f[9] * c + f[10] * s + f[11], f[12] * c + f[13] * s + f[14]);
    t[3] = atan2(n5, d5);
    t[4] = atan2(sqrt(n5 * n5 + d5 * d5), f[21] * c + f[22] * s + f[23]);
    t[5] = atan2(f[24] * c + f[25] * s + f[26], f[27] * c + f[28] * s + f[29]);
}

static int inside(double x, double lo, double hi)
{
    return lo + ik_pymod(x - lo, IK_TWO_PI) <= hi;
}

void ik_sinusoid_range(double fc, double fs, double fk, double lo, double hi, double *low,
                       double *high)
{
    double a = fc * cos(lo) + fs * sin(lo) + fk;
    double b = fc * cos(hi) + fs * sin(hi) + fk;
    double norm = ik_hypot(fc, fs), peak = atan2(fs, fc);

    *low = PY_MIN(a, b);
    *high = PY_MAX(a, b);
    if (inside(peak, lo, hi)) {
        *high = fk + norm;
    }
    if (inside(peak + IK_PI, lo, hi)) {
        *low = fk - norm;
    }
}

void ik_tangent_range(const double *f, int n, int d, double lo, double hi, double *low,
                      double *high)
{
    double nc = f[n], ns = f[n + 1], nk = f[n + 2], dc = f[d], ds = f[d + 1], dk = f[d + 2];
    double p0 = ns * dc - nc * ds, ps = nk * dc - nc * dk, pc = ns * dk - nk * ds;
    double points[4], roots[2], c, s, prev, value, lw, hg;
    int count = 1, nroots, i, k;

    points[0] = lo;
    nroots = ik_form_roots(pc, ps, p0, roots);
    for (i = 0; i < nroots; i++) {
        double x = lo + ik_pymod(roots[i] - lo, IK_TWO_PI);
        if (x < hi) {
            points[count++] = x;
        }
    }
    sort_doubles(points, count);
    points[count++] = hi;
    c = cos(lo);
    s = sin(lo);
    prev = atan2(nc * c + ns * s + nk, dc * c + ds * s + dk);
    value = lw = hg = prev;
    for (k = 1; k < count; k++) {
        double x0 = points[k - 1], x1 = points[k], angle, step, mid, slope;
        c = cos(x1);
        s = sin(x1);
        angle = atan2(nc * c + ns * s + nk, dc * c + ds * s + dk);
        step = ik_wrap(angle - prev);
        mid = 0.5 * (x0 + x1);
        slope = p0 + ps * sin(mid) + pc * cos(mid);
        if (slope > 0.0 && step < 0.0) {
            step += IK_TWO_PI;
        } else if (slope < 0.0 && step > 0.0) {
            step -= IK_TWO_PI;
        }
        value += step;
        prev = angle;
        lw = PY_MIN(lw, value);
        hg = PY_MAX(hg, value);
    }
    *low = lw;
    *high = hg;
}

double ik_angle_gap(double x, double low, double high)
{
    double half = 0.5 * (high - low);

    if (half >= IK_PI) {
        return 0.0;
    }
    return PY_MAX(0.0, fabs(ik_wrap(x - (low + half))) - half);
}
