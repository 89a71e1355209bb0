/* The compiled hot loops of Layer 1 (zenfleet_agent.paper_layers.l1_avoidance).
 *
 * Each function is a transcription of the pure-Python reference of the same name in
 * l1_avoidance.py (scan_points, ring_points, corridor_window, straddled) that performs the
 * same IEEE double operations in the same order, so that its results are bit-identical to the
 * reference's, including the signs of zeros, infinities and NaNs:
 *
 * - a world point is a Python complex; `p - c` and `a * b` of two complex numbers are CPython's
 *   _Py_c_diff and _Py_c_prod; `float * complex` converts the float to complex(f, 0.0) and
 *   takes the full product (CPython 3.11-3.13; 3.14 changed mixed-mode arithmetic, so the
 *   module refuses to build there and the reference is used);
 * - abs(complex) is CPython's _Py_c_abs: libm hypot, |inf| for an infinite component, NaN for
 *   a NaN one, OverflowError when the finite result overflows;
 * - a float division by zero raises ZeroDivisionError, math.cos/math.sin of an infinity raise
 *   ValueError, as the reference does at the same point;
 * - Python's `max(a, b)` is `b if b > a else a`.
 *
 * Inputs the transcription does not cover exactly (a point that is not exactly a complex, a
 * parameter that is not exactly a float, sequences of other types or unequal lengths) make a
 * function return None: the caller then runs the reference. Build with -O2 -ffp-contract=off
 * (no FMA contraction) and never with -ffast-math (hatch_build.py does this).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdlib.h>

#if PY_VERSION_HEX >= 0x030E0000
#error "float * complex changed in Python 3.14: the kernel is verified for 3.11-3.13 only"
#endif

typedef struct {
    double real, imag;
} cplx;

static inline cplx c_diff(cplx a, cplx b) {
    cplx r = {a.real - b.real, a.imag - b.imag};
    return r;
}

static inline cplx c_prod(cplx a, cplx b) {
    cplx r;
    r.real = a.real * b.real - a.imag * b.imag;
    r.imag = a.real * b.imag + a.imag * b.real;
    return r;
}

/* abs(z) as CPython's complex_abs; returns -1 with OverflowError set on overflow. */
static inline int c_abs(cplx z, double *out) {
    if (!isfinite(z.real) || !isfinite(z.imag)) {
        if (isinf(z.real)) {
            *out = fabs(z.real);
        } else if (isinf(z.imag)) {
            *out = fabs(z.imag);
        } else {
            *out = Py_NAN;
        }
        return 0;
    }
    double r = hypot(z.real, z.imag);
    if (!isfinite(r)) {
        PyErr_SetString(PyExc_OverflowError, "absolute value too large");
        return -1;
    }
    *out = r;
    return 0;
}

static int zero_division(void) {
    PyErr_SetString(PyExc_ZeroDivisionError, "float division by zero");
    return -1;
}

/* Exactly a float (not a subclass: numpy scalars do their own arithmetic and warnings). */
static inline int get_float(PyObject *o, double *out) {
    if (!PyFloat_CheckExact(o)) {
        return 0;
    }
    *out = PyFloat_AS_DOUBLE(o);
    return 1;
}

static inline int get_complex(PyObject *o, cplx *out) {
    if (!PyComplex_CheckExact(o)) {
        return 0;
    }
    Py_complex v = ((PyComplexObject *)o)->cval;
    out->real = v.real;
    out->imag = v.imag;
    return 1;
}

static PyObject *float_pair(double a, double b) {
    PyObject *x = PyFloat_FromDouble(a);
    if (x == NULL) {
        return NULL;
    }
    PyObject *y = PyFloat_FromDouble(b);
    if (y == NULL) {
        Py_DECREF(x);
        return NULL;
    }
    PyObject *t = PyTuple_New(2);
    if (t == NULL) {
        Py_DECREF(x);
        Py_DECREF(y);
        return NULL;
    }
    PyTuple_SET_ITEM(t, 0, x);
    PyTuple_SET_ITEM(t, 1, y);
    return t;
}

enum {
    S_POINTS,
    S_CENTRE,
    S_ROT,
    S_RADIUS,
    S_BEHIND_BACK,
    S_BEHIND,
    S_LANE,
    S_HALF,
    S_FADE,
    S_OUTSIDE,
    S_INFLUENCE,
    S_SPAN,
    S_FLOOR,
    S_MIN_D,
    S_CENTRE_M,
    S_CLOSE,
    S_BEYOND,
    S_NEG_K,
    S_NARGS
};

#define STACK_TERMS 256 /* points held on the stack; more are allocated */

PyDoc_STRVAR(scan_doc,
             "scan(points, centre, rot, radius, behind_back, behind, lane, half, fade, outside,"
             " influence, span, floor_m, min_d, centre_m, close, beyond, neg_k)\n"
             "--\n\n"
             "l1_avoidance.scan_points compiled: (d_ahead, d_near, d_left, d_right, gates, force)"
             " bit-identical, or None when an input is not exactly a complex/float.");

static PyObject *scan(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != S_NARGS) {
        PyErr_Format(PyExc_TypeError, "scan() takes %d arguments (%zd given)", S_NARGS, nargs);
        return NULL;
    }
    PyObject *seq = args[S_POINTS];
    if (!PyList_CheckExact(seq)) {
        Py_RETURN_NONE;
    }
    cplx centre, rot;
    double radius, behind_back, behind, lane, half, fade, outside, influence, span, floor_m,
        min_d, centre_m, close, beyond, neg_k;
    if (!get_complex(args[S_CENTRE], &centre) || !get_complex(args[S_ROT], &rot) ||
        !get_float(args[S_RADIUS], &radius) || !get_float(args[S_BEHIND_BACK], &behind_back) ||
        !get_float(args[S_BEHIND], &behind) || !get_float(args[S_LANE], &lane) ||
        !get_float(args[S_HALF], &half) || !get_float(args[S_FADE], &fade) ||
        !get_float(args[S_OUTSIDE], &outside) || !get_float(args[S_INFLUENCE], &influence) ||
        !get_float(args[S_SPAN], &span) || !get_float(args[S_FLOOR], &floor_m) ||
        !get_float(args[S_MIN_D], &min_d) || !get_float(args[S_CENTRE_M], &centre_m) ||
        !get_float(args[S_CLOSE], &close) || !get_float(args[S_BEYOND], &beyond) ||
        !get_float(args[S_NEG_K], &neg_k)) {
        Py_RETURN_NONE;
    }
    /* The points and their terms, copied out first (no Python object is touched in the loop) */
    Py_ssize_t n = PyList_GET_SIZE(seq);
    cplx stack_buf[2 * STACK_TERMS];
    cplx *points = stack_buf;
    if (n > STACK_TERMS) {
        points = (cplx *)PyMem_Malloc(2 * (size_t)n * sizeof(cplx));
        if (points == NULL) {
            return PyErr_NoMemory();
        }
    }
    cplx *terms = points + n;
    PyObject *gates = NULL;
    for (Py_ssize_t i = 0; i < n; i++) {
        if (!get_complex(PyList_GET_ITEM(seq, i), &points[i])) {
            if (points != stack_buf) {
                PyMem_Free(points);
            }
            Py_RETURN_NONE;
        }
    }
    gates = PyList_New(0);
    if (gates == NULL) {
        goto fail;
    }
    double d_ahead = Py_HUGE_VAL, d_near = Py_HUGE_VAL, d_left = Py_HUGE_VAL,
           d_right = Py_HUGE_VAL;
    int pushing = 0;
    for (Py_ssize_t i = 0; i < n; i++) {
        terms[i].real = 0.0;
        terms[i].imag = 0.0;
        cplx rel = c_diff(points[i], centre);
        cplx q = c_prod(rel, rot);
        double x_r = q.real;
        if (x_r <= behind_back) {
            continue;
        }
        double y_r = q.imag;
        double dist;
        if (c_abs(rel, &dist) < 0) {
            goto fail;
        }
        double d = dist - radius;
        if (d < min_d) {
            d = min_d;
        }
        if (x_r > 0.0) {
            double a_y = y_r >= 0.0 ? y_r : -y_r;
            if (a_y < lane && d < d_ahead) {
                d_ahead = d;
            }
            if (d < influence) {
                /* neg_k / (d * d) / dist * rel, the float taken as complex(f, 0.0) */
                double dd = d * d;
                if (dd == 0.0) {
                    zero_division();
                    goto fail;
                }
                double f = neg_k / dd;
                if (dist == 0.0) {
                    zero_division();
                    goto fail;
                }
                f = f / dist;
                cplx scale = {f, 0.0};
                terms[i] = c_prod(scale, rel);
                pushing = 1;
                if (a_y < outside && dist <= beyond) {
                    if (fade == 0.0) {
                        zero_division();
                        goto fail;
                    }
                    double lateral = 1.0 - (a_y - half) / fade;
                    if (lateral > 0.0) {
                        if (span == 0.0) {
                            zero_division();
                            goto fail;
                        }
                        double reach = (influence - d) / span;
                        double gate = lateral < 1.0 ? lateral : 1.0;
                        PyObject *pair = float_pair(d, reach < 1.0 ? gate * reach : gate);
                        if (pair == NULL) {
                            goto fail;
                        }
                        int bad = PyList_Append(gates, pair);
                        Py_DECREF(pair);
                        if (bad) {
                            goto fail;
                        }
                    }
                }
            }
        }
        if (d < close) {
            if (d < floor_m && x_r > behind && d < d_near) {
                d_near = d;
            }
            if (d < centre_m && x_r < radius) {
                if (y_r > 0.0) {
                    if (d < d_left) {
                        d_left = d;
                    }
                } else if (y_r < 0.0 && d < d_right) {
                    d_right = d;
                }
            }
        }
    }
    PyObject *force;
    if (pushing) {
        /* repulsive_force: OpenBLAS ddot's order, two accumulators, the tail on the first */
        Py_ssize_t n4 = n & -4;
        double first_r = 0.0, first_i = 0.0, second_r = 0.0, second_i = 0.0;
        for (Py_ssize_t j = 0; j < n4; j += 4) {
            first_r += terms[j].real + terms[j + 2].real;
            first_i += terms[j].imag + terms[j + 2].imag;
            second_r += terms[j + 1].real + terms[j + 3].real;
            second_i += terms[j + 1].imag + terms[j + 3].imag;
        }
        for (Py_ssize_t j = n4; j < n; j++) {
            first_r += terms[j].real;
            first_i += terms[j].imag;
        }
        force = float_pair(first_r + second_r, first_i + second_i);
        if (force == NULL) {
            goto fail;
        }
    } else {
        force = Py_NewRef(Py_None);
    }
    if (points != stack_buf) {
        PyMem_Free(points);
    }
    PyObject *result = Py_BuildValue("(ddddNN)", d_ahead, d_near, d_left, d_right, gates, force);
    return result;
fail:
    if (points != stack_buf) {
        PyMem_Free(points);
    }
    Py_XDECREF(gates);
    return NULL;
}

/* math.cos / math.sin as CPython's math_1: ValueError for a NaN result of a non-NaN input. */
static inline int checked(double (*func)(double), double x, double *out) {
    double r = func(x);
    if (isnan(r) && !isnan(x)) {
        PyErr_SetString(PyExc_ValueError, "math domain error");
        return -1;
    }
    *out = r;
    return 0;
}

PyDoc_STRVAR(ring_points_doc,
             "ring_points(ranges, angles, pose, radius_m, range_m)\n"
             "--\n\n"
             "l1_avoidance.ring_points compiled: the list of echo points (complex) or None per"
             " sensor, bit-identical; None when an input is not exactly a list/tuple of floats.");

static int float_items(PyObject *seq, PyObject ***items, Py_ssize_t *n) {
    if (PyList_CheckExact(seq)) {
        *items = PySequence_Fast_ITEMS(seq);
        *n = PyList_GET_SIZE(seq);
    } else if (PyTuple_CheckExact(seq)) {
        *items = PySequence_Fast_ITEMS(seq);
        *n = PyTuple_GET_SIZE(seq);
    } else {
        return 0;
    }
    for (Py_ssize_t i = 0; i < *n; i++) {
        if (!PyFloat_CheckExact((*items)[i])) {
            return 0;
        }
    }
    return 1;
}

static PyObject *ring_points(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 5) {
        PyErr_Format(PyExc_TypeError, "ring_points() takes 5 arguments (%zd given)", nargs);
        return NULL;
    }
    PyObject **ranges, **angles;
    Py_ssize_t n, n_angles;
    double x, y, phi, radius, range;
    PyObject *pose = args[2];
    if (!float_items(args[0], &ranges, &n) || !float_items(args[1], &angles, &n_angles) ||
        n != n_angles || !PyTuple_CheckExact(pose) || PyTuple_GET_SIZE(pose) != 3 ||
        !get_float(PyTuple_GET_ITEM(pose, 0), &x) || !get_float(PyTuple_GET_ITEM(pose, 1), &y) ||
        !get_float(PyTuple_GET_ITEM(pose, 2), &phi) || !get_float(args[3], &radius) ||
        !get_float(args[4], &range)) {
        Py_RETURN_NONE;
    }
    double limit = range * (1.0 - 1e-9);
    double low = -Py_HUGE_VAL;
    PyObject *ring = PyList_New(n);
    if (ring == NULL) {
        return NULL;
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        double r = PyFloat_AS_DOUBLE(ranges[i]);
        PyObject *item;
        if (low < r && r < limit) {
            double a = PyFloat_AS_DOUBLE(angles[i]);
            double mount = phi + a, reach = radius + r, c, s;
            if (checked(cos, mount, &c) < 0 || checked(sin, mount, &s) < 0) {
                Py_DECREF(ring);
                return NULL;
            }
            item = PyComplex_FromDoubles(x + reach * c, y + reach * s);
            if (item == NULL) {
                Py_DECREF(ring);
                return NULL;
            }
        } else {
            item = Py_NewRef(Py_None);
        }
        PyList_SET_ITEM(ring, i, item);
    }
    return ring;
}

PyDoc_STRVAR(corridor_window_doc,
             "corridor_window(points, centre, rot, radius_m, window_x, window_d, min_d)\n"
             "--\n\n"
             "l1_avoidance.corridor_window's loop compiled: (left, right) lists of d,"
             " bit-identical; None when an input is not exactly a complex/float.");

static PyObject *corridor_window(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 7) {
        PyErr_Format(PyExc_TypeError, "corridor_window() takes 7 arguments (%zd given)", nargs);
        return NULL;
    }
    PyObject *seq = args[0];
    cplx centre, rot;
    double radius, window_x, window_d, min_d;
    if (!PyList_CheckExact(seq) || !get_complex(args[1], &centre) ||
        !get_complex(args[2], &rot) || !get_float(args[3], &radius) ||
        !get_float(args[4], &window_x) || !get_float(args[5], &window_d) ||
        !get_float(args[6], &min_d)) {
        Py_RETURN_NONE;
    }
    Py_ssize_t n = PyList_GET_SIZE(seq);
    cplx stack_buf[STACK_TERMS];
    cplx *points = stack_buf;
    if (n > STACK_TERMS) {
        points = (cplx *)PyMem_Malloc((size_t)n * sizeof(cplx));
        if (points == NULL) {
            return PyErr_NoMemory();
        }
    }
    PyObject *left = NULL, *right = NULL;
    for (Py_ssize_t i = 0; i < n; i++) {
        if (!get_complex(PyList_GET_ITEM(seq, i), &points[i])) {
            if (points != stack_buf) {
                PyMem_Free(points);
            }
            Py_RETURN_NONE;
        }
    }
    left = PyList_New(0);
    right = PyList_New(0);
    if (left == NULL || right == NULL) {
        goto fail;
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        cplx rel = c_diff(points[i], centre);
        cplx q = c_prod(rel, rot);
        double x_r = q.real;
        if (x_r <= -radius || x_r >= window_x) {
            continue;
        }
        double dist;
        if (c_abs(rel, &dist) < 0) {
            goto fail;
        }
        double d = dist - radius;
        if (min_d > d) { /* max(d, min_d) */
            d = min_d;
        }
        if (d < window_d) {
            PyObject *side = q.imag > 0.0 ? left : (q.imag < 0.0 ? right : NULL);
            if (side != NULL) {
                PyObject *v = PyFloat_FromDouble(d);
                if (v == NULL) {
                    goto fail;
                }
                int bad = PyList_Append(side, v);
                Py_DECREF(v);
                if (bad) {
                    goto fail;
                }
            }
        }
    }
    if (points != stack_buf) {
        PyMem_Free(points);
    }
    return Py_BuildValue("(NN)", left, right);
fail:
    if (points != stack_buf) {
        PyMem_Free(points);
    }
    Py_XDECREF(left);
    Py_XDECREF(right);
    return NULL;
}

PyDoc_STRVAR(straddled_doc,
             "straddled(points, centre, rot, inner_m, outer_m, reach_m, beyond_m)\n"
             "--\n\n"
             "l1_avoidance.straddled compiled: True/False, bit-identical (the same exceptions"
             " at the same point); None when an input is not exactly a complex/float.");

static PyObject *straddled(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 7) {
        PyErr_Format(PyExc_TypeError, "straddled() takes 7 arguments (%zd given)", nargs);
        return NULL;
    }
    PyObject *seq = args[0];
    cplx centre, rot;
    double inner, outer, reach, beyond;
    if (!PyList_CheckExact(seq) || !get_complex(args[1], &centre) ||
        !get_complex(args[2], &rot) || !get_float(args[3], &inner) ||
        !get_float(args[4], &outer) || !get_float(args[5], &reach) ||
        !get_float(args[6], &beyond)) {
        Py_RETURN_NONE;
    }
    Py_ssize_t n = PyList_GET_SIZE(seq);
    /* Every item is checked before any arithmetic: the reference's result must not depend on
     * where a non-complex item sits (the reference would run anyway, with its own errors). */
    for (Py_ssize_t i = 0; i < n; i++) {
        if (!PyComplex_CheckExact(PyList_GET_ITEM(seq, i))) {
            Py_RETURN_NONE;
        }
    }
    int left = 0, right = 0;
    for (Py_ssize_t i = 0; i < n; i++) {
        Py_complex v = ((PyComplexObject *)PyList_GET_ITEM(seq, i))->cval;
        cplx p = {v.real, v.imag};
        cplx rel = c_diff(p, centre);
        cplx q = c_prod(rel, rot);
        if (q.real <= 0.0) {
            continue;
        }
        double a_y = fabs(q.imag);
        if (!(inner <= a_y && a_y < outer)) {
            continue;
        }
        double dist;
        if (c_abs(rel, &dist) < 0) {
            return NULL;
        }
        if (dist >= reach || dist > beyond) {
            continue;
        }
        if (q.imag > 0.0) {
            left = 1;
        } else {
            right = 1;
        }
        if (left && right) {
            Py_RETURN_TRUE;
        }
    }
    Py_RETURN_FALSE;
}

static PyMethodDef methods[] = {
    {"scan", (PyCFunction)(void (*)(void))scan, METH_FASTCALL, scan_doc},
    {"ring_points", (PyCFunction)(void (*)(void))ring_points, METH_FASTCALL, ring_points_doc},
    {"corridor_window", (PyCFunction)(void (*)(void))corridor_window, METH_FASTCALL,
     corridor_window_doc},
    {"straddled", (PyCFunction)(void (*)(void))straddled, METH_FASTCALL, straddled_doc},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT,
    "zenfleet_agent.paper_layers._l1_kernel",
    "Layer 1's per-point loops compiled, bit-identical to the pure-Python reference"
    " (l1_avoidance.py).",
    -1,
    methods,
    NULL,
    NULL,
    NULL,
    NULL,
};

#ifndef KERNEL_SOURCE_SHA256
#define KERNEL_SOURCE_SHA256 "unknown"
#endif

PyMODINIT_FUNC PyInit__l1_kernel(void) {
    PyObject *m = PyModule_Create(&module);
    if (m == NULL) {
        return NULL;
    }
    /* The SHA-256 of this file as built (hatch_build.py): a test tells a stale build. */
    if (PyModule_AddStringConstant(m, "source_sha256", KERNEL_SOURCE_SHA256) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
