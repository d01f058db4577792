/* Copyright 2026 The lwr4_fri_bridge authors
 * SPDX-License-Identifier: Apache-2.0
 *
 * solve_batch of module.c (included there once: it shares module.c's static readers).
 */
#ifndef LWR4_IK_BATCH_ROWS_H
#define LWR4_IK_BATCH_ROWS_H

/* A strided view of an N-row buffer of 8-byte items ('d', or 'l'/'q' for families). */
typedef struct {
    Py_buffer view;
    int held;
} Rows;

static int get_rows(PyObject *obj, Rows *rows, int ndim, Py_ssize_t n, Py_ssize_t a,
                    Py_ssize_t b, int integer, int writable)
{
    Py_buffer *v = &rows->view;
    const char *f;
    int ok;

    rows->held = 0;
    if (PyObject_GetBuffer(obj, v, writable ? PyBUF_RECORDS : PyBUF_RECORDS_RO) != 0) {
        PyErr_Clear();
        return 0;
    }
    rows->held = 1;
    f = v->format;
    ok = v->ndim == ndim && v->shape[0] == n && (ndim < 2 || v->shape[1] == a)
         && (ndim < 3 || v->shape[2] == b) && f != NULL
         && (integer ? v->itemsize == 8 && (strcmp(f, "l") == 0 || strcmp(f, "q") == 0)
                     : v->itemsize == 8 && strcmp(f, "d") == 0);
    return ok;
}

static void release_rows(Rows *rows)
{
    if (rows->held) {
        PyBuffer_Release(&rows->view);
        rows->held = 0;
    }
}

static const char *at(const Rows *rows, Py_ssize_t i, Py_ssize_t j, Py_ssize_t k)
{
    const Py_buffer *v = &rows->view;
    const char *p = (const char *)v->buf + i * v->strides[0];

    if (v->ndim > 1) {
        p += j * v->strides[1];
    }
    if (v->ndim > 2) {
        p += k * v->strides[2];
    }
    return p;
}

/* Read row i of the batch: rigid flange rows, finite seed, family, psi; 0 if not exact. */
static int batch_row(Rows *bufs, int has_fam, int has_psi, Py_ssize_t i, double rows[12],
                     double seed[7], int family[3], double *psi)
{
    double m[16], total = 0.0;
    Py_ssize_t j, k;

    for (j = 0; j < 4; j++) {
        for (k = 0; k < 4; k++) {
            memcpy(&m[4 * j + k], at(&bufs[0], i, j, k), sizeof(double));
        }
    }
    for (j = 0; j < 7; j++) {
        memcpy(&seed[j], at(&bufs[1], i, j, 0), sizeof(double));
        total += seed[j];
    }
    if (!(total - total == 0.0) || !rigid_rows(m, rows)) {
        return 0;
    }
    if (has_fam) {
        for (j = 0; j < 3; j++) {
            long long x;
            memcpy(&x, at(&bufs[2], i, j, 0), sizeof(x));
            if (x != 1 && x != -1) {
                return 0;
            }
            family[j] = (int)x;
        }
    }
    if (has_psi) {
        memcpy(psi, at(&bufs[3], i, 0, 0), sizeof(double));
        if (!isfinite(*psi)) {
            return 0;
        }
    }
    return 1;
}

static PyObject *kernel_solve_batch(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    Rows bufs[6];
    double w[7], rows[12], seed[7], psi = 0.0;
    IkLimits lim;
    IkBest best;
    IkGeometry g;
    IkScratch *lists;
    int family[3], *unused, has_fam, has_psi, ok = 1, b, m;
    Py_ssize_t n, i;
    PyObject *wopt[8];

    (void)self;
    if (nargs != 9) {
        PyErr_SetString(PyExc_TypeError, "solve_batch(flange, seeds, weights, lower, upper, "
                                         "families, psis, q_out, status)");
        return NULL;
    }
    for (m = 0; m < 8; m++) {
        wopt[m] = Py_None;
    }
    wopt[3] = args[2];
    wopt[4] = args[3];
    wopt[5] = args[4];
    if (!read_options(wopt, w, &lim, family, &unused)) {
        Py_RETURN_NONE;
    }
    has_fam = args[5] != Py_None;
    has_psi = args[6] != Py_None;
    for (b = 0; b < 6; b++) {
        bufs[b].held = 0;
    }
    n = PyObject_Length(args[0]);
    if (n < 0) {
        PyErr_Clear();
        Py_RETURN_NONE;
    }
    ok = get_rows(args[0], &bufs[0], 3, n, 4, 4, 0, 0)
         && get_rows(args[1], &bufs[1], 2, n, 7, 0, 0, 0)
         && (!has_fam || get_rows(args[5], &bufs[2], 2, n, 3, 0, 1, 0))
         && (!has_psi || get_rows(args[6], &bufs[3], 1, n, 0, 0, 0, 0))
         && get_rows(args[7], &bufs[4], 2, n, 7, 0, 0, 1);
    if (ok) {
        ok = PyObject_GetBuffer(args[8], &bufs[5].view, PyBUF_RECORDS) == 0;
        bufs[5].held = ok;
        ok = ok && bufs[5].view.ndim == 1 && bufs[5].view.shape[0] == n
             && bufs[5].view.itemsize == 1 && strcmp(bufs[5].view.format, "b") == 0;
    }
    for (i = 0; ok && i < n; i++) {
        ok = batch_row(bufs, has_fam, has_psi, i, rows, seed, family, &psi);
    }
    lists = ok ? ik_scratch_new() : NULL;
    if (ok && lists == NULL) {
        ok = 0;
    }
    if (ok) {
        /* No Python object is touched from here on: other threads (a control loop in this
         * process) run while a long batch is solved. */
        Py_BEGIN_ALLOW_THREADS
        for (i = 0; i < n; i++) {
            signed char status = 0;
            batch_row(bufs, has_fam, has_psi, i, rows, seed, family, &psi);
            if (ik_geometry(rows, &g) == 0) {
                const int *fam = has_fam ? family : NULL;
                int found = has_psi
                    ? ik_best_at_psi(&g, ik_wrap(psi), seed, w, &lim, fam, INFINITY, &best)
                    : ik_nearest(&g, seed, w, &lim, fam, &best, lists);
                status = found == IK_OVERFLOW ? 2 : (signed char)found;
                if (found == 1) {
                    for (m = 0; m < 7; m++) {
                        memcpy((char *)at(&bufs[4], i, m, 0), &best.q[m], sizeof(double));
                    }
                }
            }
            *(signed char *)at(&bufs[5], i, 0, 0) = status;
        }
        Py_END_ALLOW_THREADS
        ik_scratch_free(lists);
    }
    if (PyErr_Occurred()) {
        PyErr_Clear();
        ok = 0;
    }
    for (b = 0; b < 6; b++) {
        release_rows(&bufs[b]);
    }
    if (!ok) {
        Py_RETURN_NONE;
    }
    return PyLong_FromSsize_t(n);
}

#endif
