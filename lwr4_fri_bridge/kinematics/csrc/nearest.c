/* Copyright 2026 The lwr4_fri_bridge authors
 * SPDX-License-Identifier: Apache-2.0
 *
 * nearest.py in C: the solution nearest to the seed over psi and the families, searched in
 * the same pieces, in the same order, with the same bounds as the Python reference.
 * Fixed-size lists; a search that would outgrow one returns IK_OVERFLOW (the caller then
 * takes the Python path), so no input changes the answer.
 */
#include <math.h>
#include <stddef.h>
#include <stdlib.h>

#include "ik_kernel.h"

#define SMALL_CIRCLE_M 0.05
#define MIN_SPLIT_RAD 0.05
#define INWARD_RAD 1e-9
#define WORK_MAX 512

typedef struct {
    double lo, hi, start;
    int nfam, fams[4][2];
} Piece;

typedef struct {
    Piece items[WORK_MAX];
    int head, tail, discard, overflow;
} Work;

/* The work lists of one search: the queue, and the sink of the first search's far sides. */
struct IkScratch {
    Work work, sink;
};

IkScratch *ik_scratch_new(void)
{
    return (IkScratch *)malloc(sizeof(IkScratch));
}

void ik_scratch_free(IkScratch *scratch)
{
    free(scratch);
}

typedef struct {
    const IkGeometry *g;
    const double *seed, *w;
    const IkLimits *lim;
    double best_cost, best_x;
    const double *best_f;
    int has_best, best_el, best_sh, best_wr;
    int cuts_valid, ncuts;
    double cuts[32];
    double half_cost, half_value;
    double arc_a, arc_b, arc_k, centre, radius;
} Search;

static void push(Work *work, double lo, double hi, double start, int nfam,
                 const int fams[][2])
{
    Piece *p;
    int i;

    if (work->discard) {
        return;
    }
    if (work->tail >= WORK_MAX) {
        work->overflow = 1;
        return;
    }
    p = &work->items[work->tail++];
    p->lo = lo;
    p->hi = hi;
    p->start = start;
    p->nfam = nfam;
    for (i = 0; i < nfam; i++) {
        p->fams[i][0] = fams[i][0];
        p->fams[i][1] = fams[i][1];
    }
}

static void far_side(Work *work, double lo, double hi, double start, double end, int sh, int wr)
{
    int fam[1][2];

    if (end > start) {
        hi = start;
    } else if (end < start) {
        lo = start;
    } else {
        return;
    }
    if (hi - lo > MIN_SPLIT_RAD) {
        fam[0][0] = sh;
        fam[0][1] = wr;
        push(work, lo, hi, 0.5 * (lo + hi), 1, fam);
    }
}

static void search_init(Search *s, const IkGeometry *g, const double *seed, const double *w,
                        const IkLimits *lim)
{
    double s0 = seed[0], s1 = seed[1], sin1 = sin(s1);
    double dx = -sin1 * cos(s0), dy = -sin1 * sin(s0), dz = cos(s1);

    s->g = g;
    s->seed = seed;
    s->w = w;
    s->lim = lim;
    s->best_cost = INFINITY;
    s->has_best = 0;
    s->cuts_valid = 0;
    s->half_cost = NAN;
    s->half_value = IK_PI;
    s->arc_a = g->r * (g->n[0] * dx + g->n[1] * dy + g->n[2] * dz);
    s->arc_b = g->r * (g->b[0] * dx + g->b[1] * dy + g->b[2] * dz);
    s->arc_k = g->a * (g->u[0] * dx + g->u[1] * dy + g->u[2] * dz);
    s->centre = atan2(s->arc_b, s->arc_a);
    s->radius = ik_hypot(s->arc_a, s->arc_b);
    if (s->radius < SMALL_CIRCLE_M) {
        s->centre = ik_seed_elbow_angle(g, seed);
    }
}

static double compute_half_width(const Search *s)
{
    double cost = s->best_cost, s1, d1, sine, cone, k, x;
    const double *w = s->w;

    if (cost == INFINITY || w[0] <= 0.0 || w[1] <= 0.0) {
        return IK_PI;
    }
    s1 = s->seed[1];
    d1 = sqrt(cost / w[1]);
    if (d1 >= 0.5 * IK_PI
        || floor((s1 - d1) / IK_PI - 0.5) != floor((s1 + d1) / IK_PI - 0.5)) {
        sine = 1.0;
    } else {
        sine = PY_MAX(fabs(sin(s1 - d1)), fabs(sin(s1 + d1)));
    }
    cone = sqrt(cost * PY_MAX(1.0 / w[1], sine * sine / w[0]));
    if (cone >= IK_PI) {
        return IK_PI;
    }
    k = s->arc_k - IK_D_SE * cos(cone);
    if (s->radius < 1e-15) {
        return k >= 0.0 ? IK_PI : -1.0;
    }
    x = -k / s->radius;
    if (x <= -1.0) {
        return IK_PI;
    }
    if (x > 1.0) {
        return -1.0;
    }
    return acos(x);
}

static double half_width(Search *s)
{
    if (s->half_cost != s->best_cost) {
        s->half_cost = s->best_cost;
        s->half_value = compute_half_width(s);
    }
    return s->half_value;
}

static void offer(Search *s, double cost, const double *f, int el, int sh, int wr, double x)
{
    if (cost < s->best_cost) {
        s->best_cost = cost;
        s->has_best = 1;
        s->best_f = f;
        s->best_el = el;
        s->best_sh = sh;
        s->best_wr = wr;
        s->best_x = x;
    }
}

/* _solution: the joint vector of one family at psi (exact rules near a singularity). */
static void solution(const Search *s, const double *f, int el, int sh, int wr, double psi,
                     double q[7])
{
    double c = cos(psi), sn = sin(psi), t[6];
    double n1 = f[0] * c + f[1] * sn + f[2], d1 = f[3] * c + f[4] * sn + f[5];
    double n5 = f[15] * c + f[16] * sn + f[17], d5 = f[18] * c + f[19] * sn + f[20];
    double shoulder = n1 * n1 + d1 * d1, wrist = n5 * n5 + d5 * d5;

    if (PY_MIN(shoulder, wrist) >= ik_sq(1e-4)) {
        ik_family_joints(f, psi, sh, wr, t);
        q[0] = t[0];
        q[1] = t[1];
        q[2] = t[2];
        q[3] = el * s->g->t4;
        q[4] = t[3];
        q[5] = t[4];
        q[6] = t[5];
        return;
    }
    ik_solve_branch(s->g, c, sn, el, s->seed[0], s->seed[4], 0, 0.0, q);
    if (sh < 0) {
        ik_flip_joints(q);
    }
    if (wr < 0) {
        ik_flip_joints(q + 4);
    }
    if (fabs(sin(q[1])) <= IK_SINGULAR_EPS) {
        ik_nearest_split(q[0] + q[2], 0, 2, s->seed, s->w, s->lim, &q[0], &q[2]);
    }
    if (fabs(sin(q[5])) <= IK_SINGULAR_EPS) {
        ik_nearest_split(q[4] + q[6], 4, 6, s->seed, s->w, s->lim, &q[4], &q[6]);
    }
}

static void offer_singular(Search *s, const double *f, int el, int nfam, const int fams[][2],
                           double x)
{
    double c = cos(x), sn = sin(x), q[7];
    double n1 = f[0] * c + f[1] * sn + f[2], d1 = f[3] * c + f[4] * sn + f[5];
    double n5 = f[15] * c + f[16] * sn + f[17], d5 = f[18] * c + f[19] * sn + f[20];
    int m, i;

    if (PY_MIN(n1 * n1 + d1 * d1, n5 * n5 + d5 * d5) > ik_sq(1e-12)) {
        return;
    }
    for (m = 0; m < nfam; m++) {
        int ok = 1;
        solution(s, f, el, fams[m][0], fams[m][1], x, q);
        for (i = 0; i < 7; i++) {
            ok = ok && s->lim->lo[i] <= q[i] && q[i] <= s->lim->hi[i];
        }
        if (ok) {
            double cost = 0.0;
            for (i = 0; i < 7; i++) {
                cost += s->w[i] * ik_sq(q[i] - s->seed[i]);
            }
            offer(s, cost, f, el, fams[m][0], fams[m][1], x);
        }
    }
}

static void search_piece(Search *s, const double *f, int el, int sh, int wr, double base,
                         double lo, double hi, double start, Work *work, int split)
{
    const double *seed = s->seed, *w = s->w;
    double half = half_width(s), a, b, cost, x, part[33][2];
    int clean, nparts, i;

    if (half >= IK_PI) {
        a = -INFINITY;
        b = INFINITY;
    } else {
        a = s->centre - half;
        b = s->centre + half;
    }
    cost = ik_descend(f, sh, wr, seed, w, base, start, a, b, s->lim, &x, &clean);
    if (clean) {
        offer(s, cost, f, el, sh, wr, x);
        if (split) {
            far_side(work, lo, hi, start, x, sh, wr);
        }
        return;
    }
    if (!s->cuts_valid) {
        s->ncuts = ik_limit_cuts(f, s->lim, s->cuts);
        s->cuts_valid = 1;
    }
    if (hi - lo >= 2.0 * IK_PI && s->ncuts > 0) {
        lo = s->cuts[0];
        hi = lo + 2.0 * IK_PI;
    }
    nparts = ik_parts(s->cuts, s->ncuts, lo, hi, part);
    for (i = 0; i < nparts; i++) {
        double pa = part[i][0], pb = part[i][1], mid = 0.5 * (pa + pb), inward, y, t[6];
        IkBound bound;
        int unused;
        ik_family_joints(f, mid, sh, wr, t);
        if (!ik_feasible(t, s->lim)) {
            continue;
        }
        inward = PY_MIN(INWARD_RAD, 0.25 * (pb - pa));
        pa = pa + inward;
        pb = pb - inward;
        ik_bound_init(&bound, f, pa, pb, seed, w, base);
        if (ik_bound_cheap(&bound, sh, wr) >= s->best_cost) {
            continue;
        }
        cost = ik_descend(f, sh, wr, seed, w, base, mid, pa, pb, NULL, &y, &unused);
        if (cost < s->best_cost) {
            ik_family_joints(f, y, sh, wr, t);
            if (ik_feasible(t, s->lim)) {
                offer(s, cost, f, el, sh, wr, y);
            } else {
                double grad, hess;
                cost = ik_distance(f, mid, sh, wr, seed, w, base, &grad, &hess, t);
                offer(s, cost, f, el, sh, wr, mid);
            }
        }
        far_side(work, pa, pb, mid, y, sh, wr);
    }
}

int ik_nearest(const IkGeometry *g, const double seed[7], const double w[7],
               const IkLimits *lim, const int *family, IkBest *out, IkScratch *lists)
{
    Work *work = &lists->work, *scratch = &lists->sink;
    Search s;
    IkForms forms[2];
    int have_forms[2] = {0, 0};
    int elbows[2], branches[4][2], nel, nbr, first[3], i, m, has_first = 0;
    double x_first = 0.0, centre, s3 = seed[3];

    if (family != NULL) {
        elbows[0] = family[1];
        branches[0][0] = family[0];
        branches[0][1] = family[2];
        nel = 1;
        nbr = 1;
    } else {
        int sh = copysign(1.0, seed[1]) > 0.0 ? 1 : -1;
        int wr = copysign(1.0, seed[5]) > 0.0 ? 1 : -1;
        int el = copysign(1.0, s3) > 0.0 ? 1 : -1;
        int order[4][2] = {{sh, wr}, {sh, -wr}, {-sh, wr}, {-sh, -wr}};
        elbows[0] = el;
        elbows[1] = -el;
        for (m = 0; m < 4; m++) {
            branches[m][0] = order[m][0];
            branches[m][1] = order[m][1];
        }
        nel = 2;
        nbr = 4;
    }
    search_init(&s, g, seed, w, lim);
    centre = s.centre;
    first[0] = elbows[0];
    first[1] = branches[0][0];
    first[2] = branches[0][1];
    if (lim->lo[3] <= first[0] * g->t4 && first[0] * g->t4 <= lim->hi[3]) {
        int k = first[0] > 0 ? 0 : 1;
        ik_elbow_forms(g, first[0], forms[k]);
        have_forms[k] = 1;
        scratch->head = scratch->tail = scratch->overflow = 0;
        scratch->discard = 1;
        search_piece(&s, forms[k], first[0], first[1], first[2],
                     w[3] * ik_sq(first[0] * g->t4 - s3), centre - IK_PI, centre + IK_PI,
                     centre, scratch, 0);
        if (s.has_best) {
            x_first = s.best_x;
            has_first = 1;
        }
    }
    for (i = 0; i < nel; i++) {
        int el = elbows[i], k = el > 0 ? 0 : 1, alive[4][2], nalive = 0, npoints, npieces;
        double t4 = el * g->t4, base = w[3] * ik_sq(t4 - s3), half = half_width(&s);
        double points[4], swings[4], pieces[IK_PIECES_MAX][3];
        IkBound whole;
        if (!(lim->lo[3] <= t4 && t4 <= lim->hi[3]) || base >= s.best_cost || half < 0.0) {
            continue;
        }
        if (!have_forms[k]) {
            ik_elbow_forms(g, el, forms[k]);
            have_forms[k] = 1;
        }
        s.cuts_valid = 0;
        ik_bound_init(&whole, forms[k], centre - half, centre + half, seed, w, base);
        for (m = 0; m < nbr; m++) {
            int is_first = el == first[0] && branches[m][0] == first[1]
                           && branches[m][1] == first[2];
            if (is_first || ik_bound_cheap(&whole, branches[m][0], branches[m][1])
                    < s.best_cost) {
                alive[nalive][0] = branches[m][0];
                alive[nalive][1] = branches[m][1];
                nalive++;
            }
        }
        if (nalive == 0) {
            continue;
        }
        npoints = ik_swing_points(forms[k], points);
        for (m = 0; m < npoints; m++) {
            offer_singular(&s, forms[k], el, nalive, alive, points[m]);
        }
        for (m = 0; m < npoints; m++) {
            swings[m] = points[m] - centre;
        }
        npieces = ik_make_pieces(half, swings, npoints, pieces);
        if (npieces < 0) {
            return IK_OVERFLOW;
        }
        work->head = work->tail = work->discard = work->overflow = 0;
        for (m = 0; m < npieces; m++) {
            push(work, centre + pieces[m][0], centre + pieces[m][1], centre + pieces[m][2],
                 nalive, alive);
        }
        while (work->head < work->tail) {
            Piece piece = work->items[work->head++];
            double lo, hi, start;
            IkBound bound;
            int have_bound = 0, fam;
            half = half_width(&s);
            lo = PY_MAX(piece.lo, centre - half);
            hi = PY_MIN(piece.hi, centre + half);
            if (lo > hi) {
                continue;
            }
            start = PY_MIN(hi, PY_MAX(lo, piece.start));
            for (fam = 0; fam < piece.nfam; fam++) {
                int sh = piece.fams[fam][0], wr = piece.fams[fam][1];
                if (el == first[0] && sh == first[1] && wr == first[2] && has_first
                    && lo <= x_first && x_first <= hi && start == centre) {
                    continue;
                }
                if (!have_bound) {
                    ik_bound_init(&bound, forms[k], lo, hi, seed, w, base);
                    have_bound = 1;
                }
                if (ik_bound_full(&bound, sh, wr, s.best_cost) >= s.best_cost) {
                    continue;
                }
                search_piece(&s, forms[k], el, sh, wr, base, lo, hi, start, work, 1);
            }
        }
        if (work->overflow) {
            return IK_OVERFLOW;
        }
    }
    if (!s.has_best) {
        return 0;
    }
    out->cost = s.best_cost;
    out->psi = ik_wrap(s.best_x);
    out->sh = s.best_sh;
    out->el = s.best_el;
    out->wr = s.best_wr;
    solution(&s, s.best_f, s.best_el, s.best_sh, s.best_wr, out->psi, out->q);
    return 1;
}
