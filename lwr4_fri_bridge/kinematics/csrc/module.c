/* Copyright 2026 The lwr4_fri_bridge authors
 * SPDX-License-Identifier: Apache-2.0
 *
 * lwr4_fri_bridge.kinematics._ik_kernel: the Python face of the compiled kernel (used by
 * lwr4_fri_bridge/kinematics/fast.py).
 *
 * solve(pose, tool, seed, weights, lower, upper, family, psi) -> (cost, q, sh, el, wr, psi)
 * or None. None means "take the Python path": an input not in a fast form (only float64
 * ndarrays and lists or tuples of floats are read here), one that the Python checks would
 * refuse (not rigid, not finite), an unreachable pose, no solution within the limits, or a
 * search that outgrew its fixed-size lists. The Python path then answers or raises exactly
 * as it always did, so the kernel never changes an outcome; it only makes the common case
 * fast. psi None is the nearest-solution search; a float is that elbow angle.
 *
 * solve_batch(flange, seeds, weights, lower, upper, families, psis, q_out, status) solves
 * N rows the same way into q_out (N, 7) and status (N,) int8: 1 solved, 0 refused (out of
 * reach or limits), 2 take the Python path for that row; it returns None (nothing written
 * that counts) if any row is not rigid or not finite: the whole batch then takes the
 * Python path, which raises or answers as before.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <string.h>

#include "ik_kernel.h"

static PyTypeObject *ndarray_type, *float64_type;
/* The search lists of the single calls: they run under the GIL, one at a time. */
static IkScratch *single_lists;

static int is_float(PyObject *v)
{
    return PyFloat_CheckExact(v) || Py_TYPE(v) == float64_type;
}

/* One number as float() would read it, for exact floats, numpy float64 and ints. */
static int read_number(PyObject *v, double *out)
{
    if (is_float(v)) {
        *out = PyFloat_AS_DOUBLE(v);
        return 1;
    }
    if (PyLong_Check(v)) {
        *out = PyLong_AsDouble(v);
        if (*out == -1.0 && PyErr_Occurred()) {
            PyErr_Clear();
            return 0;
        }
        return 1;
    }
    return 0;
}

/* A float64 ndarray of the given shape (ndim 1 or 2) into out, row-major. */
static int read_array(PyObject *obj, int ndim, Py_ssize_t rows, Py_ssize_t cols, double *out)
{
    Py_buffer view;
    Py_ssize_t i, j;
    int ok;

    if (PyObject_GetBuffer(obj, &view, PyBUF_RECORDS_RO) != 0) {
        PyErr_Clear();
        return 0;
    }
    ok = view.ndim == ndim && view.itemsize == 8 && view.format != NULL
         && strcmp(view.format, "d") == 0 && view.shape[0] == rows
         && (ndim == 1 || view.shape[1] == cols);
    if (ok) {
        for (i = 0; i < rows; i++) {
            for (j = 0; j < cols; j++) {
                const char *p = (const char *)view.buf + i * view.strides[0]
                                + (ndim == 2 ? j * view.strides[1] : 0);
                memcpy(&out[i * cols + j], p, sizeof(double));
            }
        }
    }
    PyBuffer_Release(&view);
    return ok;
}

/* A list or tuple of n numbers. */
static int read_flat(PyObject *obj, Py_ssize_t n, double *out)
{
    Py_ssize_t i;

    if (!(PyList_CheckExact(obj) || PyTuple_CheckExact(obj))
        || PySequence_Fast_GET_SIZE(obj) != n) {
        return 0;
    }
    for (i = 0; i < n; i++) {
        if (!read_number(PySequence_Fast_GET_ITEM(obj, i), &out[i])) {
            return 0;
        }
    }
    return 1;
}

/* The checks of frames.rigid_frame on a 4x4 row-major matrix: its 12 floats, or 0. */
static int rigid_rows(const double m[16], double rows[12])
{
    double err;

    if (!(m[12] == 0.0 && m[13] == 0.0 && m[14] == 0.0 && m[15] == 1.0)) {
        return 0;
    }
    err = (fabs(m[0] * m[0] + m[4] * m[4] + m[8] * m[8] - 1.0)
           + fabs(m[1] * m[1] + m[5] * m[5] + m[9] * m[9] - 1.0)
           + fabs(m[0] * m[1] + m[4] * m[5] + m[8] * m[9])
           + fabs(m[4] * m[9] - m[8] * m[5] - m[2]) + fabs(m[8] * m[1] - m[0] * m[9] - m[6])
           + fabs(m[0] * m[5] - m[4] * m[1] - m[10]));
    if (!(err < 1e-9)) {
        return 0;
    }
    memcpy(rows, m, 12 * sizeof(double));
    return 1;
}

/* frames.rigid_frame: a strictly rigid 4x4 transform as 12 floats, or 0. */
static int read_rigid(PyObject *obj, double rows[12])
{
    double m[16];
    int i;

    if (Py_TYPE(obj) == ndarray_type) {
        if (!read_array(obj, 2, 4, 4, m)) {
            return 0;
        }
    } else {
        if (!(PyList_CheckExact(obj) || PyTuple_CheckExact(obj))
            || PySequence_Fast_GET_SIZE(obj) != 4) {
            return 0;
        }
        for (i = 0; i < 4; i++) {
            if (!read_flat(PySequence_Fast_GET_ITEM(obj, i), 4, m + 4 * i)) {
                return 0;
            }
        }
    }
    return rigid_rows(m, rows);
}

/* frames.compose_frames(a, frames.inverse_frame(b)). */
static void compose_inverse(const double a[12], const double t[12], double out[12])
{
    double b[12];
    int r, c;

    b[0] = t[0], b[1] = t[4], b[2] = t[8];
    b[3] = -(t[0] * t[3] + t[4] * t[7] + t[8] * t[11]);
    b[4] = t[1], b[5] = t[5], b[6] = t[9];
    b[7] = -(t[1] * t[3] + t[5] * t[7] + t[9] * t[11]);
    b[8] = t[2], b[9] = t[6], b[10] = t[10];
    b[11] = -(t[2] * t[3] + t[6] * t[7] + t[10] * t[11]);
    for (r = 0; r < 3; r++) {
        for (c = 0; c < 4; c++) {
            out[4 * r + c] = a[4 * r] * b[c] + a[4 * r + 1] * b[4 + c] + a[4 * r + 2] * b[8 + c];
        }
        out[4 * r + 3] += a[4 * r + 3];
    }
}

/* chain.joint_floats: seven finite numbers (their sum finite, as the Python check). */
static int read_seed(PyObject *obj, double seed[7])
{
    double total = 0.0;
    int i;

    if (Py_TYPE(obj) == ndarray_type) {
        if (!read_array(obj, 1, 7, 1, seed)) {
            return 0;
        }
    } else if (!read_flat(obj, 7, seed)) {
        return 0;
    }
    for (i = 0; i < 7; i++) {
        total += seed[i];
    }
    return total - total == 0.0;
}

static int read_family(PyObject *obj, int family[3])
{
    int i;

    if (!PyTuple_Check(obj) || PyTuple_GET_SIZE(obj) != 3) {
        return 0;
    }
    for (i = 0; i < 3; i++) {
        PyObject *v = PyTuple_GET_ITEM(obj, i);
        long x;
        if (!PyLong_CheckExact(v)) {
            return 0;
        }
        x = PyLong_AsLong(v);
        if (PyErr_Occurred() || (x != 1 && x != -1)) {
            PyErr_Clear();
            return 0;
        }
        family[i] = (int)x;
    }
    return 1;
}

static PyObject *best_tuple(const IkBest *best)
{
    PyObject *q = PyTuple_New(7);
    int i;

    if (q == NULL) {
        return NULL;
    }
    for (i = 0; i < 7; i++) {
        PyObject *v = PyFloat_FromDouble(best->q[i]);
        if (v == NULL) {
            Py_DECREF(q);
            return NULL;
        }
        PyTuple_SET_ITEM(q, i, v);
    }
    return Py_BuildValue("(dNiiid)", best->cost, q, best->sh, best->el, best->wr, best->psi);
}

/* 1 found, 0 take the Python path. */
static int solve_rows(const double rows[12], const double seed[7], const double w[7],
                      const IkLimits *lim, const int *family, PyObject *psi_obj, IkBest *best)
{
    IkGeometry g;

    if (ik_geometry(rows, &g) != 0) {
        return 0;
    }
    if (psi_obj == Py_None) {
        return ik_nearest(&g, seed, w, lim, family, best, single_lists) == 1;
    }
    return ik_best_at_psi(&g, ik_wrap(PyFloat_AS_DOUBLE(psi_obj)), seed, w, lim, family,
                          INFINITY, best);
}

static int read_options(PyObject *const *args, double w[7], IkLimits *lim, int family[3],
                        int **fam_ptr)
{
    PyObject *psi = args[7];
    int i;

    if (!read_flat(args[3], 7, w) || !read_flat(args[4], 7, lim->lo)
        || !read_flat(args[5], 7, lim->hi)) {
        return 0;
    }
    for (i = 0; i < 7; i++) {
        if (!(isfinite(w[i]) && w[i] >= 0.0)) {  /* checks.check_weights */
            return 0;
        }
    }
    *fam_ptr = NULL;
    if (args[6] != Py_None) {
        if (!read_family(args[6], family)) {
            return 0;
        }
        *fam_ptr = family;
    }
    return psi == Py_None || (is_float(psi) && isfinite(PyFloat_AS_DOUBLE(psi)));
}

static PyObject *kernel_solve(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    double pose[12], tool[12], rows[12], seed[7], w[7];
    IkLimits lim;
    IkBest best;
    int family[3], *fam;

    (void)self;
    if (nargs != 8) {
        PyErr_SetString(PyExc_TypeError,
                        "solve(pose, tool, seed, weights, lower, upper, family, psi)");
        return NULL;
    }
    if (!read_rigid(args[0], pose) || !read_seed(args[2], seed)
        || !read_options(args, w, &lim, family, &fam)) {
        Py_RETURN_NONE;
    }
    if (args[1] == Py_None) {
        memcpy(rows, pose, sizeof(rows));
    } else if (read_rigid(args[1], tool)) {
        compose_inverse(pose, tool, rows);
    } else {
        Py_RETURN_NONE;
    }
    if (!solve_rows(rows, seed, w, &lim, fam, args[7], &best)) {
        Py_RETURN_NONE;
    }
    return best_tuple(&best);
}

#include "batch_rows.h"

static PyObject *kernel_hypot(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 2 || !PyFloat_Check(args[0]) || !PyFloat_Check(args[1])) {
        PyErr_SetString(PyExc_TypeError, "hypot(x: float, y: float)");
        return NULL;
    }
    return PyFloat_FromDouble(ik_hypot(PyFloat_AS_DOUBLE(args[0]), PyFloat_AS_DOUBLE(args[1])));
}

static PyObject *kernel_square(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 1 || !PyFloat_Check(args[0])) {
        PyErr_SetString(PyExc_TypeError, "square(x: float)");
        return NULL;
    }
    return PyFloat_FromDouble(ik_sq(PyFloat_AS_DOUBLE(args[0])));
}

static PyMethodDef kernel_methods[] = {
    {"solve", (PyCFunction)(void (*)(void))kernel_solve, METH_FASTCALL,
     "solve(pose, tool, seed, weights, lower, upper, family, psi): best or None."},
    {"solve_batch", (PyCFunction)(void (*)(void))kernel_solve_batch, METH_FASTCALL,
     "solve_batch(flange, seeds, weights, lower, upper, families, psis, q_out, status)."},
    {"hypot", (PyCFunction)(void (*)(void))kernel_hypot, METH_FASTCALL,
     "hypot(x, y): the kernel's port of math.hypot (for the tests)."},
    {"square", (PyCFunction)(void (*)(void))kernel_square, METH_FASTCALL,
     "square(x): the kernel's x ** 2 (for the tests)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef kernel_module = {
    PyModuleDef_HEAD_INIT, "_ik_kernel",
    "Compiled kernel of the LWR4+ inverse kinematics (see kinematics/csrc/module.c).", -1,
    kernel_methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__ik_kernel(void)
{
    PyObject *numpy = PyImport_ImportModule("numpy"), *module;

    if (numpy == NULL) {
        return NULL;
    }
    ndarray_type = (PyTypeObject *)PyObject_GetAttrString(numpy, "ndarray");
    float64_type = (PyTypeObject *)PyObject_GetAttrString(numpy, "float64");
    Py_DECREF(numpy);
    if (ndarray_type == NULL || float64_type == NULL) {
        return NULL;
    }
    single_lists = ik_scratch_new();
    if (single_lists == NULL) {
        return PyErr_NoMemory();
    }
    module = PyModule_Create(&kernel_module);
    if (module == NULL) {
        return NULL;
    }
    if (PyModule_AddObject(module, "D_BS", PyFloat_FromDouble(IK_D_BS)) < 0
        || PyModule_AddObject(module, "D_SE", PyFloat_FromDouble(IK_D_SE)) < 0
        || PyModule_AddObject(module, "D_EW", PyFloat_FromDouble(IK_D_EW)) < 0
        || PyModule_AddObject(module, "D_WF", PyFloat_FromDouble(IK_D_WF)) < 0) {
        Py_DECREF(module);
        return NULL;
    }
    return module;
}
