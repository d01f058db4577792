/* Copyright 2026 The lwr4_fri_bridge authors
 * SPDX-License-Identifier: Apache-2.0
 *
 * srs.py (geometry, solve_branch, seed_elbow_angle) and solve._best_at_psi, in C.
 */
#include <math.h>
#include <stddef.h>
#include <string.h>

#include "ik_kernel.h"

static const double REACH_M = IK_D_SE + IK_D_EW;
static const double D3_INV = 1.0 / IK_D_SE;

static void reference_direction(double ux, double uy, double uz, double n[3])
{
    double h = sqrt(ux * ux + uy * uy);

    if (h < IK_AXIS_EPS) {
        double vx = -uz - (-uz * ux) * ux;
        double vy = -(-uz * ux) * uy;
        double vz = -(-uz * ux) * uz;
        double norm = sqrt(vx * vx + vy * vy + vz * vz);
        n[0] = vx / norm;
        n[1] = vy / norm;
        n[2] = vz / norm;
        return;
    }
    n[0] = -uz * ux / h;
    n[1] = -uz * uy / h;
    n[2] = h;
}

int ik_geometry(const double rows[12], IkGeometry *g)
{
    double wx = rows[3] - IK_D_WF * rows[2];
    double wy = rows[7] - IK_D_WF * rows[6];
    double wz = rows[11] - IK_D_WF * rows[10] - IK_D_BS;
    double dist = sqrt(wx * wx + wy * wy + wz * wz);
    double inner, ux, uy, uz, gap, d3_minus_a, a, r;
    int i;

    if (dist > REACH_M) {
        if (dist > REACH_M * (1.0 + 1e-12)) {
            return 1;
        }
        dist = REACH_M;
    }
    inner = fabs(IK_D_SE - IK_D_EW);
    if (dist <= inner) {
        return 1;
    }
    ux = wx / dist;
    uy = wy / dist;
    uz = wz / dist;
    g->u[0] = ux;
    g->u[1] = uy;
    g->u[2] = uz;
    reference_direction(ux, uy, uz, g->n);
    gap = IK_D_SE + IK_D_EW - dist;
    d3_minus_a = gap * (IK_D_EW - IK_D_SE + dist) / (2.0 * dist);
    a = IK_D_SE - d3_minus_a;
    r = sqrt(PY_MAX(0.0, d3_minus_a * (IK_D_SE + a)));
    g->t4 = atan2(r, a) + atan2(r, dist - a);
    g->b[0] = uy * g->n[2] - uz * g->n[1];
    g->b[1] = uz * g->n[0] - ux * g->n[2];
    g->b[2] = ux * g->n[1] - uy * g->n[0];
    g->dist = dist;
    g->a = a;
    g->r = r;
    g->c4 = cos(g->t4);
    g->s4 = sin(g->t4);
    g->rho = sqrt(wx * wx + wy * wy);
    for (i = 0; i < 12; i++) {
        g->target[i] = rows[i];
    }
    return 0;
}

void ik_solve_branch(const IkGeometry *g, double cpsi, double spsi, int el, double seed_a1,
                     double seed_a4, int has_e1, double e1, double q[7])
{
    double ux = g->u[0], uy = g->u[1], uz = g->u[2];
    double nx = g->n[0], ny = g->n[1], nz = g->n[2];
    double bx = g->b[0], by = g->b[1], bz = g->b[2];
    double a = g->a, r = g->r, e = (double)el;
    double mx = cpsi * nx + spsi * bx, my = cpsi * ny + spsi * by, mz = cpsi * nz + spsi * bz;
    double y3x = -(a * ux + r * mx) * D3_INV, y3y = -(a * uy + r * my) * D3_INV;
    double y3z = -(a * uz + r * mz) * D3_INV;
    double z3x = e * (my * uz - mz * uy), z3y = e * (mz * ux - mx * uz);
    double z3z = e * (mx * uy - my * ux);
    double k = e * D3_INV;
    double x3x = k * (r * ux - a * mx), x3y = k * (r * uy - a * my), x3z = k * (r * uz - a * mz);
    double s2 = sqrt(y3x * y3x + y3y * y3y), c2 = -y3z, t2 = atan2(s2, c2);
    double t1, c1, s1, t3, c4, s4, x4x, x4y, x4z, z4x, z4y, z4z;
    double x7x, x7y, x7z, z7x, z7y, z7z, kx, ky, kz, s6, t6, t5, c5, s5, c6;
    double x5x, x5y, x5z, y6x, y6y, y6z, x6x, x6y, x6z;
    const double *rows = g->target;

    if (s2 > IK_SINGULAR_EPS) {
        t1 = atan2(y3y, y3x);
        c1 = y3x / s2;
        s1 = y3y / s2;
    } else if (!has_e1) {
        t1 = seed_a1;
        c1 = cos(t1);
        s1 = sin(t1);
    } else {
        t1 = ik_wrap(atan2(x3y, c2 * x3x + s2 * x3z) - e1);
        c1 = cos(t1);
        s1 = sin(t1);
    }
    t3 = atan2(c1 * x3y - s1 * x3x, c2 * (c1 * x3x + s1 * x3y) + s2 * x3z);
    c4 = g->c4;
    s4 = e * g->s4;
    x4x = c4 * x3x + s4 * y3x;
    x4y = c4 * x3y + s4 * y3y;
    x4z = c4 * x3z + s4 * y3z;
    z4x = s4 * x3x - c4 * y3x;
    z4y = s4 * x3y - c4 * y3y;
    z4z = s4 * x3z - c4 * y3z;
    x7x = rows[0];
    x7y = rows[4];
    x7z = rows[8];
    z7x = rows[2];
    z7y = rows[6];
    z7z = rows[10];
    kx = x4x * z7x + x4y * z7y + x4z * z7z;
    ky = z3x * z7x + z3y * z7y + z3z * z7z;
    kz = z4x * z7x + z4y * z7y + z4z * z7z;
    s6 = sqrt(kx * kx + ky * ky);
    t6 = atan2(s6, kz);
    if (s6 > IK_SINGULAR_EPS) {
        t5 = atan2(-ky, -kx);
        c5 = -kx / s6;
        s5 = -ky / s6;
    } else {
        t5 = seed_a4;
        c5 = cos(t5);
        s5 = sin(t5);
    }
    c6 = kz;
    x5x = c5 * x4x + s5 * z3x;
    x5y = c5 * x4y + s5 * z3y;
    x5z = c5 * x4z + s5 * z3z;
    y6x = c5 * z3x - s5 * x4x;
    y6y = c5 * z3y - s5 * x4y;
    y6z = c5 * z3z - s5 * x4z;
    x6x = c6 * x5x + s6 * z4x;
    x6y = c6 * x5y + s6 * z4y;
    x6z = c6 * x5z + s6 * z4z;
    q[0] = t1;
    q[1] = t2;
    q[2] = t3;
    q[3] = e * g->t4;
    q[4] = t5;
    q[5] = t6;
    q[6] = atan2(y6x * x7x + y6y * x7y + y6z * x7z, x6x * x7x + x6y * x7y + x6z * x7z);
}

/* srs._seed_arm: psi of q, the distance of its wrist centre from the A1 axis, its elbow. */
static double seed_arm(const double q[7], double *rho, double e[3])
{
    double c1 = cos(q[0]), s1 = sin(q[0]), c2 = cos(q[1]), s2 = sin(q[1]);
    double c3 = cos(q[2]), s3 = sin(q[2]), c4 = cos(q[3]), s4 = sin(q[3]);
    double x2x = c2 * c1, x2y = c2 * s1, x2z = s2, y2x = -s1, y2y = c1;
    double z2x = -s2 * c1, z2y = -s2 * s1, z2z = c2;
    double x3x = c3 * x2x + s3 * y2x, x3y = c3 * x2y + s3 * y2y, x3z = c3 * x2z;
    double z3x = c3 * y2x - s3 * x2x, z3y = c3 * y2y - s3 * x2y, z3z = -s3 * x2z;
    double z4x = s4 * x3x + c4 * z2x, z4y = s4 * x3y + c4 * z2y, z4z = s4 * x3z + c4 * z2z;
    double ex = IK_D_SE * z2x, ey = IK_D_SE * z2y, ez = IK_D_SE * z2z;
    double wx = ex + IK_D_EW * z4x, wy = ey + IK_D_EW * z4y, wz = ez + IK_D_EW * z4z;
    double dist = sqrt(wx * wx + wy * wy + wz * wz);
    double ux = wx / dist, uy = wy / dist, uz = wz / dist, n[3], bx, by, bz, el, mx, my, mz;

    reference_direction(ux, uy, uz, n);
    bx = uy * n[2] - uz * n[1];
    by = uz * n[0] - ux * n[2];
    bz = ux * n[1] - uy * n[0];
    el = copysign(1.0, q[3]) > 0.0 ? 1.0 : -1.0;
    mx = el * (uy * z3z - uz * z3y);
    my = el * (uz * z3x - ux * z3z);
    mz = el * (ux * z3y - uy * z3x);
    *rho = sqrt(wx * wx + wy * wy);
    e[0] = ex;
    e[1] = ey;
    e[2] = ez;
    return atan2(mx * bx + my * by + mz * bz, mx * n[0] + my * n[1] + mz * n[2]);
}

double ik_seed_elbow_angle(const IkGeometry *g, const double seed[7])
{
    double rho_seed, e[3];
    double psi_hold = seed_arm(seed, &rho_seed, e);
    double rho = PY_MIN(g->rho, rho_seed);
    double ux = g->u[0], uy = g->u[1], uz = g->u[2], px, py, pz, along, psi_near, t, weight;

    if (rho >= IK_BLEND_FAR_M) {
        return psi_hold;
    }
    px = e[0] - g->a * ux;
    py = e[1] - g->a * uy;
    pz = e[2] - g->a * uz;
    along = px * ux + py * uy + pz * uz;
    px = px - along * ux;
    py = py - along * uy;
    pz = pz - along * uz;
    if (px * px + py * py + pz * pz < 1e-18) {
        return psi_hold;
    }
    psi_near = atan2(px * g->b[0] + py * g->b[1] + pz * g->b[2],
                     px * g->n[0] + py * g->n[1] + pz * g->n[2]);
    t = PY_MAX(0.0, PY_MIN(1.0, (rho - IK_BLEND_NEAR_M) / (IK_BLEND_FAR_M - IK_BLEND_NEAR_M)));
    weight = t * t * (3.0 - 2.0 * t);
    return ik_wrap(psi_near + weight * ik_wrap(psi_hold - psi_near));
}

/*
 * The cheaper in-limit branch of one spherical joint (j = 0: A1, A2, E1; j = 4: A4, A5, A6):
 * +1 as solved, -1 flipped (x + pi, -y, z + pi), 0 if neither; only ``sign`` if non-zero.
 */
static int pick_branch(const double q[7], int j, const double seed[7], const double w[7],
                       const IkLimits *lim, int sign, double *cost)
{
    const double *lo = lim->lo + j, *hi = lim->hi + j, *s = seed + j, *v = w + j;
    double a = q[j], b = q[j + 1], c = q[j + 2], fa = ik_flip(a), fc = ik_flip(c), flipped;
    int out = 0;

    *cost = INFINITY;
    if (sign >= 0 && lo[0] <= a && a <= hi[0] && lo[1] <= b && b <= hi[1] && lo[2] <= c
        && c <= hi[2]) {
        *cost = v[0] * ik_sq(a - s[0]) + v[1] * ik_sq(b - s[1]) + v[2] * ik_sq(c - s[2]);
        out = 1;
    }
    if (sign <= 0 && lo[0] <= fa && fa <= hi[0] && lo[1] <= -b && -b <= hi[1] && lo[2] <= fc
        && fc <= hi[2]) {
        flipped = v[0] * ik_sq(fa - s[0]) + v[1] * ik_sq(b + s[1]) + v[2] * ik_sq(fc - s[2]);
        if (flipped < *cost) {
            *cost = flipped;
            out = -1;
        }
    }
    return out;
}

/* solve._best_at_psi without e1 (the e1 mode stays on the Python path): 1 found, 0 none. */
int ik_best_at_psi(const IkGeometry *g, double psi, const double seed[7], const double w[7],
                   const IkLimits *lim, const int *family, double best_cost, IkBest *out)
{
    const double *lo = lim->lo, *hi = lim->hi;
    double cpsi = cos(psi), spsi = sin(psi), q[7];
    int elbows[2], count, k, found = 0;

    if (family != NULL) {
        elbows[0] = family[1];
        count = 1;
    } else {
        elbows[0] = copysign(1.0, seed[3]) > 0.0 ? 1 : -1;
        elbows[1] = -elbows[0];
        count = 2;
    }
    for (k = 0; k < count; k++) {
        int el = elbows[k], sh = 0, wr = 0;
        double t4 = el * g->t4, cost4 = w[3] * ik_sq(t4 - seed[3]);
        double sh_cost, wr_cost, cost;

        if (cost4 >= best_cost || !(lo[3] <= t4 && t4 <= hi[3])) {
            continue;
        }
        ik_solve_branch(g, cpsi, spsi, el, seed[0], seed[4], 0, 0.0, q);
        sh = pick_branch(q, 0, seed, w, lim, family == NULL ? 0 : family[0], &sh_cost);
        if (sh == 0) {
            continue;
        }
        wr = pick_branch(q, 4, seed, w, lim, family == NULL ? 0 : family[2], &wr_cost);
        if (wr == 0) {
            continue;
        }
        cost = cost4 + sh_cost + wr_cost;
        if (cost < best_cost) {
            best_cost = cost;
            out->cost = cost;
            memcpy(out->q, q, sizeof(out->q));
            if (sh < 0) {
                ik_flip_joints(out->q);
            }
            if (wr < 0) {
                ik_flip_joints(out->q + 4);
            }
            out->sh = sh;
            out->el = el;
            out->wr = wr;
            out->psi = psi;
            found = 1;
        }
    }
    return found;
}
