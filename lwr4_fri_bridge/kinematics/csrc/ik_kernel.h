/* Copyright 2026 The lwr4_fri_bridge authors
 * SPDX-License-Identifier: Apache-2.0
 *
 * The compiled kernel of the LWR4+ inverse kinematics: a line-by-line C port of the Python
 * reference (srs.py, elbow_forms.py, psi_distance.py, nearest.py, solve._best_at_psi).
 *
 * Same operations in the same order on IEEE doubles, with CPython's own float semantics
 * where C differs (math.hypot, x ** 2 as pow(), float %, min/max on ties), so the results
 * equal the Python path's bit for bit (test/test_ik_kernel.py checks it to 1e-12).
 * Units: radians and metres; joint vectors in FRI order (A1, A2, E1, A3, A4, A5, A6).
 */
#ifndef LWR4_IK_KERNEL_H
#define LWR4_IK_KERNEL_H

#define IK_PI 3.14159265358979323846
#define IK_TWO_PI (2.0 * IK_PI)

/* chain.py DH_D */
#define IK_D_BS 0.310
#define IK_D_SE 0.400
#define IK_D_EW 0.390
#define IK_D_WF 0.078

/* srs.py */
#define IK_SINGULAR_EPS 1e-10
#define IK_AXIS_EPS 1e-12
#define IK_BLEND_NEAR_M 0.01
#define IK_BLEND_FAR_M 0.05

/* Python's min(a, b) and max(a, b): the first argument unless the second is strictly better. */
#define PY_MIN(a, b) ((b) < (a) ? (b) : (a))
#define PY_MAX(a, b) ((b) > (a) ? (b) : (a))

/* Status of a search that ran out of fixed-size room: the caller uses the Python path. */
#define IK_OVERFLOW (-1)

typedef struct {
    double lo[7], hi[7];
} IkLimits;

typedef struct {
    double u[3], n[3], b[3];
    double dist, a, r, t4, c4, s4, rho;
    double target[12];
} IkGeometry;

typedef struct {
    double cost;
    double q[7];
    int sh, el, wr;
    double psi;
} IkBest;

/* 30 coefficients of the joint forms of one elbow sign (elbow_forms.Forms). */
typedef double IkForms[30];

/* py_math.c: CPython float semantics */
double ik_sq(double x);             /* x ** 2 (CPython: pow(x, 2.0)) */
double ik_hypot(double x, double y);  /* math.hypot */
double ik_pymod(double x, double y);  /* x % y for floats */
double ik_wrap(double x);           /* srs.wrap_angle */
double ik_flip(double x);           /* x + pi wrapped, for x in (-pi, pi] */
void ik_flip_joints(double t[3]);   /* the other branch of a spherical joint: flip, -, flip */

/* srs.c */
int ik_geometry(const double rows[12], IkGeometry *g);  /* 0, or 1 if out of reach */
void ik_solve_branch(const IkGeometry *g, double cpsi, double spsi, int el, double seed_a1,
                     double seed_a4, int has_e1, double e1, double q[7]);
double ik_seed_elbow_angle(const IkGeometry *g, const double seed[7]);
int ik_best_at_psi(const IkGeometry *g, double psi, const double seed[7], const double w[7],
                   const IkLimits *lim, const int *family, double best_cost, IkBest *out);

/* forms.c */
void ik_elbow_forms(const IkGeometry *g, int el, IkForms f);
int ik_form_roots(double fc, double fs, double fk, double out[2]);
int ik_limit_cuts(const double *f, const IkLimits *lim, double cuts[32]);
void ik_joint_values(const double *f, double c, double s, double t[6]);
void ik_sinusoid_range(double fc, double fs, double fk, double lo, double hi, double *low,
                       double *high);
void ik_tangent_range(const double *f, int n, int d, double lo, double hi, double *low,
                      double *high);
double ik_angle_gap(double x, double low, double high);

/* distance.c (psi_distance.py) */
typedef struct {
    const double *f;
    double lo, hi, base;
    const double *seed, *w;
    double cos_[2][2];  /* [A2, A5][sign +1, -1] */
    int tan_done[4];    /* A1, E1, A4, A6 */
    double tan_[4][2];
} IkBound;

double ik_distance(const double *f, double x, int sh, int wr, const double *seed,
                   const double *w, double base, double *grad, double *hess, double t[6]);
double ik_descend(const double *f, int sh, int wr, const double *seed, const double *w,
                  double base, double x, double lo, double hi, const IkLimits *lim,
                  double *x_out, int *clean);
void ik_family_joints(const double *f, double x, int sh, int wr, double t[6]);
int ik_feasible(const double t[6], const IkLimits *lim);
void ik_bound_init(IkBound *bd, const double *f, double lo, double hi, const double *seed,
                   const double *w, double base);
double ik_bound_cheap(const IkBound *bd, int sh, int wr);
double ik_bound_full(IkBound *bd, int sh, int wr, double enough);

/* pieces.c (nearest.py: _nearest_split, _parts, swing_points, _pieces) */
#define IK_PIECES_MAX 96
void ik_nearest_split(double total, int i, int k, const double *seed, const double *w,
                      const IkLimits *lim, double *qi, double *qk);
int ik_parts(const double *cuts, int ncuts, double lo, double hi, double out[][2]);
int ik_swing_points(const double *f, double out[4]);
int ik_make_pieces(double half, const double *cuts, int ncuts, double out[][3]);

/* nearest.c: 1 found, 0 none, IK_OVERFLOW. The scratch lists (about 64 kB, plain malloc)
 * belong to one search at a time: one per thread. */
typedef struct IkScratch IkScratch;
IkScratch *ik_scratch_new(void);
void ik_scratch_free(IkScratch *scratch);
int ik_nearest(const IkGeometry *g, const double seed[7], const double w[7],
               const IkLimits *lim, const int *family, IkBest *out, IkScratch *lists);

#endif
