/* Copyright 2026 The lwr4_fri_bridge authors
 * SPDX-License-Identifier: Apache-2.0
 *
 * CPython's float semantics where plain C differs, so the kernel rounds like the Python path.
 */
#include <float.h>
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "ik_kernel.h"

/* Opaque to the optimiser: pow(x, 2.0) must not become x * x (glibc's pow differs from the
 * correctly rounded product in about 1 of 1000 cases, and CPython's x ** 2 calls pow, on
 * |x| for a negative x). */
static volatile double ik_two = 2.0;

/*
 * x ** 2 as CPython computes it, pow(|x|, 2.0), without paying for pow in most cases.
 * The product p = x * x is the correctly rounded square; its rounding error e is exact
 * (Veltkamp split, Dekker product: needs -ffp-contract=off). When p is not a power of two
 * and |e| < 0.4 ulp(p), every other double is more than 0.6 ulp from the exact square, so a
 * pow accurate to 0.6 ulp (glibc's: 0.52) must return p itself. Otherwise (within 0.1 ulp of
 * a rounding tie, a power of two, outside the normal range) it calls pow.
 */
double ik_sq(double x)
{
    double p = x * x, c, hi, lo, e, binade;
    uint64_t bits;

    if (p > 0x1p-960 && p < 0x1p1000) {
        memcpy(&bits, &p, sizeof(bits));
        if (bits & 0x000fffffffffffffULL) {
            bits &= 0x7ff0000000000000ULL;
            memcpy(&binade, &bits, sizeof(binade));  /* 2^E <= p: ulp(p) = 2^(E - 52) */
            c = 134217729.0 * x;  /* 2^27 + 1 */
            hi = c - (c - x);
            lo = x - hi;
            e = ((hi * hi - p) + 2.0 * hi * lo) + lo * lo;
            if (fabs(e) < binade * (0.4 * 0x1p-52)) {
                return p;
            }
        }
    }
    return pow(fabs(x), ik_two);
}

/* frexp(max, &e) and ldexp(1.0, -e) from the bits for the common case (no library calls). */
static void frexp_scale(double max, int *max_e, double *scale)
{
    uint64_t bits, field;

    memcpy(&bits, &max, sizeof(bits));
    field = (bits >> 52) & 0x7ff;
    if (field == 0 || field >= 2045) {  /* subnormal, or 2^-e not normal */
        frexp(max, max_e);
        *scale = *max_e >= -1023 ? ldexp(1.0, -*max_e) : 0.0;
        return;
    }
    *max_e = (int)field - 1022;  /* max = m 2^e with 0.5 <= m < 1 */
    bits = (uint64_t)(2045 - field) << 52;  /* 2^-e */
    memcpy(scale, &bits, sizeof(*scale));
}

/* CPython 3.10 / 3.11 Modules/mathmodule.c vector_norm for two coordinates (math.hypot). */
static double vector_norm2(const double vec[2], double max)
{
    const double T27 = 134217729.0;  /* ldexp(1.0, 27) + 1.0 */
    double x, scale, oldcsum, csum = 1.0, frac1 = 0.0, frac2 = 0.0, frac3 = 0.0;
    double t, hi, lo, h;
    int max_e, i;

    if (isinf(max)) {
        return max;
    }
    if (max == 0.0) {
        return max;
    }
    frexp_scale(max, &max_e, &scale);
    if (max_e >= -1023) {
        for (i = 0; i < 2; i++) {
            x = vec[i];
            x *= scale;
            t = x * T27;
            hi = t - (t - x);
            lo = x - hi;
            x = hi * hi;
            oldcsum = csum;
            csum += x;
            frac1 += (oldcsum - csum) + x;
            x = 2.0 * hi * lo;
            oldcsum = csum;
            csum += x;
            frac2 += (oldcsum - csum) + x;
            frac3 += lo * lo;
        }
        h = sqrt(csum - 1.0 + (frac1 + frac2 + frac3));
        x = h;
        t = x * T27;
        hi = t - (t - x);
        lo = x - hi;
        x = -hi * hi;
        oldcsum = csum;
        csum += x;
        frac1 += (oldcsum - csum) + x;
        x = -2.0 * hi * lo;
        oldcsum = csum;
        csum += x;
        frac2 += (oldcsum - csum) + x;
        x = -lo * lo;
        oldcsum = csum;
        csum += x;
        frac3 += (oldcsum - csum) + x;
        x = csum - 1.0 + (frac1 + frac2 + frac3);
        return (h + x / (2.0 * h)) / scale;
    }
    for (i = 0; i < 2; i++) {
        x = vec[i];
        x /= max;
        x = x * x;
        oldcsum = csum;
        csum += x;
        frac1 += (oldcsum - csum) + x;
    }
    return max * sqrt(csum - 1.0 + frac1);
}

double ik_hypot(double x, double y)
{
    double vec[2], max = 0.0;

    x = fabs(x);
    y = fabs(y);
    vec[0] = x;
    vec[1] = y;
    if (x > max) {
        max = x;
    }
    if (y > max) {
        max = y;
    }
    if (isinf(max)) {
        return max;
    }
    if (isnan(x) || isnan(y)) {
        return NAN;
    }
    return vector_norm2(vec, max);
}

double ik_pymod(double x, double y)
{
    double mod = fmod(x, y);

    if (mod != 0.0) {
        if ((y < 0.0) != (mod < 0.0)) {
            mod += y;
        }
    } else {
        mod = copysign(0.0, y);
    }
    return mod;
}

double ik_wrap(double x)
{
    if (-IK_PI < x && x <= IK_PI) {
        return x;
    }
    x = fmod(x + IK_PI, IK_TWO_PI);
    if (x <= 0.0) {
        x += IK_TWO_PI;
    }
    return x - IK_PI;
}

double ik_flip(double x)
{
    return x > 0.0 ? x - IK_PI : x + IK_PI;
}

void ik_flip_joints(double t[3])
{
    t[0] = ik_flip(t[0]);
    t[1] = -t[1];
    t[2] = ik_flip(t[2]);
}
