/* The compiled hot loops of Layer 1 (zenfleet_agent.paper_layers.l1_avoidance), and the scalar
 * math of L1's steering, L2 and L0 that the `paper` controller runs every tick.
 *
 * Each function is a transcription of the pure-Python reference of the same name in
 * l1_avoidance.py (scan_points, ring_points, corridor_window, fit_walls, straddled, steer,
 * remember), l2_goal.py (goal_step), l0_motion.py (motion_step), arbitration.py
 * (arbitration_step) or openings.py (footprints) that performs the same IEEE double operations
 * in the same order, so that its results are bit-identical to the reference's, including the signs of zeros, infinities
 * and NaNs:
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
#include <limits.h>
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
    S_FADE_PER_M,
    S_NARGS
};

#define STACK_TERMS 256 /* points held on the stack; more are allocated */

PyDoc_STRVAR(scan_doc,
             "scan(points, centre, rot, radius, behind_back, behind, lane, half, fade, outside,"
             " influence, span, floor_m, min_d, centre_m, close, beyond, neg_k, fade_per_m)\n"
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
        min_d, centre_m, close, beyond, neg_k, fade_per_m;
    if (!get_complex(args[S_CENTRE], &centre) || !get_complex(args[S_ROT], &rot) ||
        !get_float(args[S_RADIUS], &radius) || !get_float(args[S_BEHIND_BACK], &behind_back) ||
        !get_float(args[S_BEHIND], &behind) || !get_float(args[S_LANE], &lane) ||
        !get_float(args[S_HALF], &half) || !get_float(args[S_FADE], &fade) ||
        !get_float(args[S_OUTSIDE], &outside) || !get_float(args[S_INFLUENCE], &influence) ||
        !get_float(args[S_SPAN], &span) || !get_float(args[S_FLOOR], &floor_m) ||
        !get_float(args[S_MIN_D], &min_d) || !get_float(args[S_CENTRE_M], &centre_m) ||
        !get_float(args[S_CLOSE], &close) || !get_float(args[S_BEYOND], &beyond) ||
        !get_float(args[S_NEG_K], &neg_k) || !get_float(args[S_FADE_PER_M], &fade_per_m)) {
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
                double widen = fade_per_m * x_r;
                if (a_y < outside + widen && dist <= beyond) {
                    double width = fade + widen;
                    if (width == 0.0) {
                        zero_division();
                        goto fail;
                    }
                    double lateral = 1.0 - (a_y - half) / width;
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

PyDoc_STRVAR(fit_walls_doc,
             "fit_walls(points, centre, rot, radius_m, window_m, lateral_m, max_rms_m)\n"
             "--\n\n"
             "l1_avoidance.fit_walls compiled: (valid, slope, offset), bit-identical; None"
             " when an input is not exactly a list of complex / a complex / a float.");

/* One side's least-squares line y = b + m x through q[0..n-1], as fit_walls' loop body:
 * returns 0 when it is no wall (too few points, no spread in x, rms above max_rms). */
static int fit_side(const cplx *q, Py_ssize_t n, double max_rms, double *m_out, double *b_out) {
    if (n < 3) {
        return 0;
    }
    double sum_x = 0.0, sum_y = 0.0;
    for (Py_ssize_t i = 0; i < n; i++) {
        sum_x += q[i].real;
        sum_y += q[i].imag;
    }
    double mean_x = sum_x / (double)n, mean_y = sum_y / (double)n;
    double s_xx = 0.0, s_xy = 0.0;
    for (Py_ssize_t i = 0; i < n; i++) {
        double dx = q[i].real - mean_x;
        s_xx += dx * dx;
        s_xy += dx * (q[i].imag - mean_y);
    }
    if (!(s_xx >= 1e-4)) { /* also NaN */
        return 0;
    }
    double m = s_xy / s_xx;
    double b = mean_y - m * mean_x;
    double squares = 0.0;
    for (Py_ssize_t i = 0; i < n; i++) {
        double r = q[i].imag - b - m * q[i].real;
        squares += r * r;
    }
    if (!(squares <= max_rms * max_rms * (double)n)) { /* also NaN */
        return 0;
    }
    *m_out = m;
    *b_out = b;
    return 1;
}

static PyObject *fit_walls(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 7) {
        PyErr_Format(PyExc_TypeError, "fit_walls() takes 7 arguments (%zd given)", nargs);
        return NULL;
    }
    PyObject *seq = args[0];
    cplx centre, rot;
    double radius, window, lateral, max_rms;
    if (!PyList_CheckExact(seq) || !get_complex(args[1], &centre) ||
        !get_complex(args[2], &rot) || !get_float(args[3], &radius) ||
        !get_float(args[4], &window) || !get_float(args[5], &lateral) ||
        !get_float(args[6], &max_rms)) {
        Py_RETURN_NONE;
    }
    Py_ssize_t n = PyList_GET_SIZE(seq);
    for (Py_ssize_t i = 0; i < n; i++) {
        if (!PyComplex_CheckExact(PyList_GET_ITEM(seq, i))) {
            Py_RETURN_NONE;
        }
    }
    if (max_rms < 0.0) {
        return Py_BuildValue("(idd)", 0, 0.0, 0.0);
    }
    cplx stack_buf[2 * STACK_TERMS];
    cplx *left = stack_buf;
    if (n > STACK_TERMS) {
        left = (cplx *)PyMem_Malloc(2 * (size_t)n * sizeof(cplx));
        if (left == NULL) {
            return PyErr_NoMemory();
        }
    }
    cplx *right = left + (n > STACK_TERMS ? n : STACK_TERMS);
    Py_ssize_t n_left = 0, n_right = 0;
    for (Py_ssize_t i = 0; i < n; i++) {
        cplx p;
        get_complex(PyList_GET_ITEM(seq, i), &p);
        cplx q = c_prod(c_diff(p, centre), rot);
        if (q.real <= -radius || q.real >= window) {
            continue;
        }
        if (0.0 < q.imag && q.imag < lateral) {
            left[n_left++] = q;
        } else if (-lateral < q.imag && q.imag < 0.0) {
            right[n_right++] = q;
        }
    }
    double m_left = 0.0, b_left = 0.0, m_right = 0.0, b_right = 0.0;
    int valid = fit_side(left, n_left, max_rms, &m_left, &b_left) &&
                fit_side(right, n_right, max_rms, &m_right, &b_right);
    if (left != stack_buf) {
        PyMem_Free(left);
    }
    if (!valid) {
        return Py_BuildValue("(idd)", 0, 0.0, 0.0);
    }
    /* slope = offset = 0.0, then += per side, as the reference. */
    double slope = (0.0 + m_left) + m_right, offset = (0.0 + b_left) + b_right;
    return Py_BuildValue("(idd)", 1, 0.5 * slope, 0.5 * offset);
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

/* ---- The scalar math of eq. 12-25 (L1's steering after its loop, L2's goal_step, L0's
 * motion_step), transcribed from the Python references of the same names:
 *
 * - wrap_angle(a) = (a + pi) % (2 pi) - pi with Python's float `%` (float_rem: fmod, the
 *   remainder moved to the sign of the divisor, a zero remainder +0.0);
 * - math.atan2 as CPython's m_atan2 (its own answers for infinities and zeros, else libm);
 * - math.cos / math.sin as math_1 (`checked`: ValueError for an infinite argument);
 * - math.hypot is called through the interpreter (Python's own correctly rounded algorithm,
 *   not libm's hypot), so it is the same function by construction.
 */

static PyObject *math_hypot = NULL; /* math.hypot, looked up at import */

static int py_hypot(double a, double b, double *out) {
    PyObject *args[2];
    args[0] = PyFloat_FromDouble(a);
    if (args[0] == NULL) {
        return -1;
    }
    args[1] = PyFloat_FromDouble(b);
    if (args[1] == NULL) {
        Py_DECREF(args[0]);
        return -1;
    }
    PyObject *r = PyObject_Vectorcall(math_hypot, args, 2, NULL);
    Py_DECREF(args[0]);
    Py_DECREF(args[1]);
    if (r == NULL) {
        return -1;
    }
    *out = PyFloat_AsDouble(r);
    Py_DECREF(r);
    return 0;
}

/* Python's float `%` for a non-zero divisor (CPython's float_rem). */
static inline double py_mod(double vx, double wx) {
    double mod = fmod(vx, wx);
    if (mod) {
        if ((wx < 0) != (mod < 0)) {
            mod += wx;
        }
    } else {
        mod = copysign(0.0, wx);
    }
    return mod;
}

/* controller.wrap_angle */
static inline double wrap(double a) {
    return py_mod(a + Py_MATH_PI, 2.0 * Py_MATH_PI) - Py_MATH_PI;
}

/* math.atan2(y, x): CPython's m_atan2 */
static double py_atan2(double y, double x) {
    if (isnan(x) || isnan(y)) {
        return Py_NAN;
    }
    if (isinf(y)) {
        if (isinf(x)) {
            if (copysign(1., x) == 1.) {
                return copysign(0.25 * Py_MATH_PI, y);
            }
            return copysign(0.75 * Py_MATH_PI, y);
        }
        return copysign(0.5 * Py_MATH_PI, y);
    }
    if (isinf(x) || y == 0.) {
        if (copysign(1., x) == 1.) {
            return copysign(0., y);
        }
        return copysign(Py_MATH_PI, y);
    }
    return atan2(y, x);
}

/* l0_motion.lyapunov_step (dt·D at most 1); the caller has checked dt != 0. */
static inline double lyapunov(double u_prev, double sigma, double sigma_prev, double gain,
                              double dt, double plant_gain) {
    double rate = dt * gain;
    if (rate > 1.0) {
        rate = 1.0;
    }
    return u_prev + (plant_gain / dt) * ((1.0 + rate) * sigma - sigma_prev);
}

/* l1_avoidance.limit_norm; -1 with an exception set if hypot fails. */
static int limit_norm(double *u_r, double *u_phi, double bound) {
    double norm;
    if (py_hypot(*u_r, *u_phi, &norm) < 0) {
        return -1;
    }
    if (norm > bound && bound > 0.0) {
        *u_r = *u_r * bound / norm;
        *u_phi = *u_phi * bound / norm;
    }
    return 0;
}

/* l1_avoidance.desired_relative_angle */
static double desired_relative_angle(double u_r, double u_phi, double theta) {
    if (u_r == 0.0 && u_phi == 0.0) {
        return theta;
    }
    double base = py_atan2(-u_r, u_phi);
    double other = wrap(base + Py_MATH_PI);
    if (fabs(wrap(base - theta)) <= fabs(wrap(other - theta))) {
        return base;
    }
    return other;
}

/* theta of l1_avoidance.decompose_force: wrap(phi - atan2(-f_y, -f_x)) (its other results
 * are products of finite or NaN values, which cannot raise). */
static inline double relative_angle(double f_x, double f_y, double phi) {
    return wrap(phi - py_atan2(-f_y, -f_x));
}

static PyObject *float_tuple(const double *values, Py_ssize_t n) {
    PyObject *t = PyTuple_New(n);
    if (t == NULL) {
        return NULL;
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *v = PyFloat_FromDouble(values[i]);
        if (v == NULL) {
            Py_DECREF(t);
            return NULL;
        }
        PyTuple_SET_ITEM(t, i, v);
    }
    return t;
}

/* Exactly the int -1, 0 or 1 (a latched side). */
static inline int get_side(PyObject *o, long *out) {
    if (!PyLong_CheckExact(o)) {
        return 0;
    }
    int overflow = 0;
    long v = PyLong_AsLongAndOverflow(o, &overflow);
    if (overflow || v < -1 || v > 1) {
        return 0;
    }
    *out = v;
    return 1;
}

enum {
    T_FX,
    T_FY,
    T_PHI,
    T_SIDE,
    T_E_R,
    T_E_PHI,
    T_F_R,
    T_F_PHI,
    T_GOAL_BEARING,
    T_FLOOR,
    T_FLOOR_BIAS,
    T_SIDE_SWITCH,
    T_DT,
    T_D_R,
    T_D_PHI,
    T_U_LIMIT,
    T_NARGS
};

PyDoc_STRVAR(steer_doc,
             "steer(f_x, f_y, phi, side, e_r, e_phi, f_r, f_phi, goal_bearing, floor,"
             " floor_bias, side_switch, dt, d_r, d_phi, u_limit)\n"
             "--\n\n"
             "l1_avoidance.steer compiled: (magnitude, theta, side, e_r, e_phi, f_r, f_phi, u_r,"
             " u_phi, dphi) bit-identical, or None when an input is not exactly a float (side:"
             " the int -1, 0 or 1; goal_bearing: a float or None).");

static PyObject *steer(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != T_NARGS) {
        PyErr_Format(PyExc_TypeError, "steer() takes %d arguments (%zd given)", T_NARGS, nargs);
        return NULL;
    }
    double f_x, f_y, phi, e_r_prev, e_phi_prev, f_r_prev, f_phi_prev, bearing = 0.0, floor,
        floor_bias, side_switch, dt, d_r, d_phi, u_limit;
    long side;
    int has_goal = args[T_GOAL_BEARING] != Py_None;
    if (!get_float(args[T_FX], &f_x) || !get_float(args[T_FY], &f_y) ||
        !get_float(args[T_PHI], &phi) || !get_side(args[T_SIDE], &side) ||
        !get_float(args[T_E_R], &e_r_prev) || !get_float(args[T_E_PHI], &e_phi_prev) ||
        !get_float(args[T_F_R], &f_r_prev) || !get_float(args[T_F_PHI], &f_phi_prev) ||
        (has_goal && !get_float(args[T_GOAL_BEARING], &bearing)) ||
        !get_float(args[T_FLOOR], &floor) || !get_float(args[T_FLOOR_BIAS], &floor_bias) ||
        !get_float(args[T_SIDE_SWITCH], &side_switch) || !get_float(args[T_DT], &dt) ||
        !get_float(args[T_D_R], &d_r) || !get_float(args[T_D_PHI], &d_phi) ||
        !get_float(args[T_U_LIMIT], &u_limit)) {
        Py_RETURN_NONE;
    }
    double magnitude;
    if (py_hypot(f_x, f_y, &magnitude) < 0) {
        return NULL;
    }
    double theta = relative_angle(f_x, f_y, phi);
    double theta_obs = wrap(phi - theta);
    /* A new side, or the first engaged tick after a free one (f = (0, 0)). */
    int fresh = side == 0 || (f_r_prev == 0.0 && f_phi_prev == 0.0);
    if (side == 0 || (double)side * theta < -side_switch) {
        if (!has_goal) { /* choose_side */
            side = theta >= 0.0 ? 1 : -1;
        } else {
            double left = fabs(wrap(theta_obs + Py_MATH_PI / 2.0 - bearing));
            double right = fabs(wrap(theta_obs - Py_MATH_PI / 2.0 - bearing));
            side = left <= right ? 1 : -1;
        }
        fresh = 1;
    }
    double target = (double)side * (Py_MATH_PI / 2.0 + floor_bias * floor);
    double cos_target, sin_target, f_r, f_phi;
    if (checked(cos, target, &cos_target) < 0 || checked(cos, theta, &f_r) < 0 ||
        checked(sin, target, &sin_target) < 0 || checked(sin, theta, &f_phi) < 0) {
        return NULL;
    }
    double e_r = cos_target - f_r, e_phi = sin_target - f_phi;
    if (dt == 0.0) {
        zero_division();
        return NULL;
    }
    double u_r = lyapunov(fresh ? 0.0 : (f_r - f_r_prev) / dt, e_r, fresh ? 0.0 : e_r_prev, d_r,
                          dt, 1.0);
    double u_phi = lyapunov(fresh ? 0.0 : (f_phi - f_phi_prev) / dt, e_phi,
                            fresh ? 0.0 : e_phi_prev, d_phi, dt, 1.0);
    if (limit_norm(&u_r, &u_phi, u_limit * (1.0 / dt + d_r)) < 0) {
        return NULL;
    }
    double dphi = wrap(desired_relative_angle(u_r, u_phi, theta) - theta);
    PyObject *side_obj = PyLong_FromLong(side);
    if (side_obj == NULL) {
        return NULL;
    }
    double values[] = {magnitude, theta, 0.0, e_r, e_phi, f_r, f_phi, u_r, u_phi, dphi};
    PyObject *result = float_tuple(values, 10);
    if (result == NULL) {
        Py_DECREF(side_obj);
        return NULL;
    }
    Py_SETREF(PyTuple_GET_ITEM(result, 2), side_obj);
    return result;
}

enum {
    G_X,
    G_Y,
    G_PHI,
    G_GOAL_X,
    G_GOAL_Y,
    G_K_ATT,
    G_DT,
    G_D_R,
    G_D_PHI,
    G_U_LIMIT,
    G_ACTIVE,
    G_G_R,
    G_G_PHI,
    G_E_R,
    G_E_PHI,
    G_NARGS
};

PyDoc_STRVAR(goal_step_doc,
             "goal_step(x, y, phi, goal_x, goal_y, k_att, dt, d_r, d_phi, u_limit, active, g_r,"
             " g_phi, e_r, e_phi)\n"
             "--\n\n"
             "l2_goal.goal_step compiled: () when the force is zero, else (u_r, u_phi, e_r,"
             " e_phi, g_r, g_phi, dphi, theta) bit-identical; None when an input is not exactly"
             " a float (active: a bool).");

static PyObject *goal_step(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != G_NARGS) {
        PyErr_Format(PyExc_TypeError, "goal_step() takes %d arguments (%zd given)", G_NARGS,
                     nargs);
        return NULL;
    }
    double x, y, phi, goal_x, goal_y, k_att, dt, d_r, d_phi, u_limit, g_r_prev = 0.0,
        g_phi_prev = 0.0, e_r_prev = 0.0, e_phi_prev = 0.0;
    PyObject *active = args[G_ACTIVE];
    if (!get_float(args[G_X], &x) || !get_float(args[G_Y], &y) ||
        !get_float(args[G_PHI], &phi) || !get_float(args[G_GOAL_X], &goal_x) ||
        !get_float(args[G_GOAL_Y], &goal_y) || !get_float(args[G_K_ATT], &k_att) ||
        !get_float(args[G_DT], &dt) || !get_float(args[G_D_R], &d_r) ||
        !get_float(args[G_D_PHI], &d_phi) || !get_float(args[G_U_LIMIT], &u_limit) ||
        (active != Py_True && active != Py_False)) {
        Py_RETURN_NONE;
    }
    if (active == Py_True &&
        (!get_float(args[G_G_R], &g_r_prev) || !get_float(args[G_G_PHI], &g_phi_prev) ||
         !get_float(args[G_E_R], &e_r_prev) || !get_float(args[G_E_PHI], &e_phi_prev))) {
        Py_RETURN_NONE;
    }
    /* attractive_force */
    double dx = goal_x - x, dy = goal_y - y, d;
    if (py_hypot(dx, dy, &d) < 0) {
        return NULL;
    }
    double f_x = k_att * d * dx, f_y = k_att * d * dy;
    if (f_x == 0.0 && f_y == 0.0) {
        return PyTuple_New(0);
    }
    /* decompose_force(-f_x, -f_y, phi)'s theta, wrapped once more (θ' = wrap(θ_rep)) */
    double theta = wrap(relative_angle(-f_x, -f_y, phi));
    double g_r, g_phi;
    if (checked(cos, theta, &g_r) < 0 || checked(sin, theta, &g_phi) < 0) {
        return NULL;
    }
    double e_r = 1.0 - g_r, e_phi = 0.0 - g_phi; /* force_errors(theta, 0.0) */
    if (dt == 0.0) {
        zero_division();
        return NULL;
    }
    double u_r_prev = 0.0, u_phi_prev = 0.0;
    if (active == Py_True) {
        u_r_prev = (g_r - g_r_prev) / dt;
        u_phi_prev = (g_phi - g_phi_prev) / dt;
    }
    double u_r = lyapunov(u_r_prev, e_r, e_r_prev, d_r, dt, 1.0);
    double u_phi = lyapunov(u_phi_prev, e_phi, e_phi_prev, d_phi, dt, 1.0);
    if (limit_norm(&u_r, &u_phi, u_limit * (1.0 / dt + d_r)) < 0) {
        return NULL;
    }
    double dphi = wrap(desired_relative_angle(u_r, u_phi, theta) - theta);
    double values[] = {u_r, u_phi, e_r, e_phi, g_r, g_phi, dphi, theta};
    return float_tuple(values, 8);
}

enum {
    M_X_REF,
    M_Y_REF,
    M_SIGMA_R,
    M_SIGMA_PHI,
    M_X,
    M_Y,
    M_PHI,
    M_V_RIGHT,
    M_V_LEFT,
    M_V_REF,
    M_PHI_REF,
    M_WHEEL_BASE,
    M_DT,
    M_D_R,
    M_D_PHI,
    M_MAX_LEAD,
    M_NARGS
};

PyDoc_STRVAR(motion_step_doc,
             "motion_step(x_ref, y_ref, sigma_r_prev, sigma_phi_prev, x, y, phi, v_right,"
             " v_left, v_ref, phi_ref, wheel_base, dt, d_r, d_phi, max_lead)\n"
             "--\n\n"
             "l0_motion.motion_step compiled: (x_ref, y_ref, sigma_r, sigma_phi, u1, u2)"
             " bit-identical; None when an input is not exactly a float.");

static PyObject *motion_step(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != M_NARGS) {
        PyErr_Format(PyExc_TypeError, "motion_step() takes %d arguments (%zd given)", M_NARGS,
                     nargs);
        return NULL;
    }
    double v[M_NARGS];
    for (Py_ssize_t i = 0; i < M_NARGS; i++) {
        if (!get_float(args[i], &v[i])) {
            Py_RETURN_NONE;
        }
    }
    double x = v[M_X], y = v[M_Y], phi = v[M_PHI], v_ref = v[M_V_REF], phi_ref = v[M_PHI_REF],
           dt = v[M_DT];
    /* advance_reference (eq. 2) */
    double c_ref, s_ref;
    if (checked(cos, phi_ref, &c_ref) < 0 || checked(sin, phi_ref, &s_ref) < 0) {
        return NULL;
    }
    double x_ref = v[M_X_REF] + v_ref * dt * c_ref;
    double y_ref = v[M_Y_REF] + v_ref * dt * s_ref;
    double e_x = x_ref - x, e_y = y_ref - y, lead;
    if (py_hypot(e_x, e_y, &lead) < 0) {
        return NULL;
    }
    if (lead > v[M_MAX_LEAD]) {
        if (lead == 0.0) {
            zero_division();
            return NULL;
        }
        double shrink = v[M_MAX_LEAD] / lead;
        e_x = e_x * shrink;
        e_y = e_y * shrink;
        x_ref = x + e_x;
        y_ref = y + e_y;
    }
    /* project_errors (eq. 4), corrected_errors (eq. 5) */
    double c, s;
    if (checked(cos, phi, &c) < 0 || checked(sin, phi, &s) < 0) {
        return NULL;
    }
    double e_r = e_x * c + e_y * s;
    double e_phi = -e_x * s + e_y * c;
    double sigma_r = e_r, sigma_phi = wrap(phi_ref - phi) + e_phi;
    /* controls_from_wheels (eq. 6), lyapunov_step (eq. 9) */
    double u1_prev = v[M_V_RIGHT] + v[M_V_LEFT], u2_prev = v[M_V_RIGHT] - v[M_V_LEFT];
    if (dt == 0.0) {
        zero_division();
        return NULL;
    }
    double u1 = lyapunov(u1_prev, sigma_r, v[M_SIGMA_R], v[M_D_R], dt, 2.0);
    double u2 = lyapunov(u2_prev, sigma_phi, v[M_SIGMA_PHI], v[M_D_PHI], dt, v[M_WHEEL_BASE]);
    double values[] = {x_ref, y_ref, sigma_r, sigma_phi, u1, u2};
    return float_tuple(values, 6);
}

/* Python's max(a, b) and min(a, b) of two floats (the first wins ties and NaNs). */
static inline double py_max(double a, double b) {
    return b > a ? b : a;
}

static inline double py_min(double a, double b) {
    return b < a ? b : a;
}

/* arbitration.speed_reference; -1 with an exception set where it raises. */
static int speed_reference(double cruise, double heading_error, int has_goal,
                           double goal_distance, double gain, double d_ahead, double slow,
                           double stop, double min_fraction, double *out) {
    double c;
    if (checked(cos, heading_error, &c) < 0) {
        return -1;
    }
    double v = cruise * py_max(0.0, c);
    if (has_goal) {
        v = py_min(v, gain * goal_distance);
    }
    if (d_ahead <= stop) {
        *out = 0.0;
        return 0;
    }
    if (d_ahead < slow) {
        double span = slow - stop;
        if (span == 0.0) {
            return zero_division();
        }
        v = v * (min_fraction + (1.0 - min_fraction) * (d_ahead - stop) / span);
    }
    *out = py_max(0.0, v);
    return 0;
}

enum {
    A_ENGAGED,
    A_THETA,
    A_THREAT,
    A_FLOOR,
    A_DPHI_OA,
    A_DPHI_CENTRE,
    A_DPHI_DTG,
    A_PHI,
    A_WEIGHT,
    A_PHI_REF,
    A_RELEASE,
    A_URGENT_FLOOR,
    A_SMOOTHING,
    A_RATE,
    A_DT,
    A_CRUISE,
    A_MAX_WHEEL,
    A_GOAL_DISTANCE,
    A_GOAL_GAIN,
    A_D_AHEAD,
    A_SLOW,
    A_STOP,
    A_MIN_FRACTION,
    A_NARGS
};

PyDoc_STRVAR(arbitration_step_doc,
             "arbitration_step(engaged, theta, threat, floor, dphi_oa, dphi_centre, dphi_dtg,"
             " phi, weight, phi_ref, release, urgent_floor, smoothing, rate, dt, cruise,"
             " max_wheel, goal_distance, goal_gain, d_ahead, slow, stop, min_fraction)\n"
             "--\n\n"
             "arbitration.arbitration_step compiled: (A, phi_ref, v_ref, v_safe) bit-identical;"
             " None when an input is not exactly a float (engaged: a bool; phi_ref and"
             " goal_distance: a float or None).");

static PyObject *arbitration_step(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != A_NARGS) {
        PyErr_Format(PyExc_TypeError, "arbitration_step() takes %d arguments (%zd given)",
                     A_NARGS, nargs);
        return NULL;
    }
    double v[A_NARGS];
    int has_previous = args[A_PHI_REF] != Py_None;
    int has_goal = args[A_GOAL_DISTANCE] != Py_None;
    PyObject *engaged = args[A_ENGAGED];
    if (engaged != Py_True && engaged != Py_False) {
        Py_RETURN_NONE;
    }
    for (Py_ssize_t i = 1; i < A_NARGS; i++) {
        v[i] = 0.0;
        if ((i == A_PHI_REF && !has_previous) || (i == A_GOAL_DISTANCE && !has_goal)) {
            continue;
        }
        if (!get_float(args[i], &v[i])) {
            Py_RETURN_NONE;
        }
    }
    /* obstacle_weight (eq. 27) when L1 is engaged */
    double A = 0.0;
    if (engaged == Py_True) {
        double ahead = fabs(v[A_THETA]) < Py_MATH_PI / 2.0 ? v[A_THREAT] : 0.0;
        A = py_min(1.0, py_max(py_max(0.0, ahead), v[A_FLOOR]));
    }
    int urgent = v[A_FLOOR] > v[A_URGENT_FLOOR];
    if (!urgent) {
        A = py_max(A, v[A_WEIGHT] - v[A_RELEASE]);
    }
    /* arbitrate (eq. 26), the corridor turn, smooth_heading, the rate limit */
    double B = 1.0 - A, phi = v[A_PHI], previous = v[A_PHI_REF];
    double raw = phi + A * A * v[A_DPHI_OA] + B * B * v[A_DPHI_DTG] + v[A_DPHI_CENTRE];
    double phi_ref = has_previous ? wrap(previous + v[A_SMOOTHING] * wrap(raw - previous))
                                  : wrap(raw);
    if (has_previous && isfinite(v[A_RATE]) && !urgent) {
        double step = v[A_RATE] * v[A_DT];
        double turn = py_min(step, py_max(-step, wrap(phi_ref - previous)));
        phi_ref = wrap(previous + turn);
    }
    double heading_error = wrap(phi_ref - phi), v_ref, v_safe;
    if (speed_reference(v[A_CRUISE], heading_error, has_goal, v[A_GOAL_DISTANCE],
                        v[A_GOAL_GAIN], v[A_D_AHEAD], v[A_SLOW], v[A_STOP], v[A_MIN_FRACTION],
                        &v_ref) < 0 ||
        speed_reference(v[A_MAX_WHEEL], 0.0, 0, 0.0, v[A_GOAL_GAIN], v[A_D_AHEAD], v[A_SLOW],
                        v[A_STOP], v[A_MIN_FRACTION], &v_safe) < 0) {
        return NULL;
    }
    double values[] = {A, phi_ref, v_ref, v_safe};
    return float_tuple(values, 4);
}

/* Exactly an int in [low, high] (a slot index, a count). */
static inline int get_index(PyObject *o, long low, long high, long *out) {
    if (!PyLong_CheckExact(o)) {
        return 0;
    }
    int overflow = 0;
    long v = PyLong_AsLongAndOverflow(o, &overflow);
    if (overflow || v < low || v > high) {
        return 0;
    }
    *out = v;
    return 1;
}

PyDoc_STRVAR(remember_doc,
             "remember(ring, memory, sensors, slot, memory_ticks)\n"
             "--\n\n"
             "l1_avoidance.remember compiled, with the memory flattened: (memory, next slot,"
             " points) as remember() and list(chain.from_iterable(memory)) give them; None when"
             " an input is not exactly a list/tuple, a tuple of tuples or an int in range.");

static PyObject *remember(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 5) {
        PyErr_Format(PyExc_TypeError, "remember() takes 5 arguments (%zd given)", nargs);
        return NULL;
    }
    PyObject *ring = args[0], *memory = args[1];
    long sensors, slot, ticks;
    if (!(PyList_CheckExact(ring) || PyTuple_CheckExact(ring)) ||
        !get_index(args[4], 1, 1L << 20, &ticks)) {
        Py_RETURN_NONE;
    }
    Py_ssize_t n_ring = PySequence_Fast_GET_SIZE(ring);
    PyObject **ring_items = PySequence_Fast_ITEMS(ring);
    int fresh = memory == Py_None;
    if (!fresh) {
        if (!PyTuple_CheckExact(memory) || !get_index(args[2], LONG_MIN, LONG_MAX, &sensors)) {
            Py_RETURN_NONE;
        }
        fresh = sensors != (long)n_ring;
    }
    Py_ssize_t n_slots = fresh ? (Py_ssize_t)ticks : PyTuple_GET_SIZE(memory);
    if (fresh) {
        slot = 0;
    } else {
        if (!get_index(args[3], 0, (long)n_slots - 1, &slot)) {
            Py_RETURN_NONE;
        }
        for (Py_ssize_t i = 0; i < n_slots; i++) {
            if (!PyTuple_CheckExact(PyTuple_GET_ITEM(memory, i))) {
                Py_RETURN_NONE;
            }
        }
    }
    /* This tick's echoes: the ring's entries that are not None, in ring order. */
    Py_ssize_t n_echoes = 0;
    for (Py_ssize_t i = 0; i < n_ring; i++) {
        n_echoes += ring_items[i] != Py_None;
    }
    PyObject *echoes = PyTuple_New(n_echoes);
    if (echoes == NULL) {
        return NULL;
    }
    for (Py_ssize_t i = 0, j = 0; i < n_ring; i++) {
        if (ring_items[i] != Py_None) {
            PyTuple_SET_ITEM(echoes, j++, Py_NewRef(ring_items[i]));
        }
    }
    PyObject *slots = PyTuple_New(n_slots);
    if (slots == NULL) {
        Py_DECREF(echoes);
        return NULL;
    }
    Py_ssize_t n_points = 0;
    for (Py_ssize_t i = 0; i < n_slots; i++) {
        PyObject *kept;
        if (i == slot) {
            kept = Py_NewRef(echoes);
        } else if (fresh) {
            kept = PyTuple_New(0);
            if (kept == NULL) {
                Py_DECREF(echoes);
                Py_DECREF(slots);
                return NULL;
            }
        } else {
            kept = Py_NewRef(PyTuple_GET_ITEM(memory, i));
        }
        n_points += PyTuple_GET_SIZE(kept);
        PyTuple_SET_ITEM(slots, i, kept);
    }
    Py_DECREF(echoes);
    PyObject *points = PyList_New(n_points);
    if (points == NULL) {
        Py_DECREF(slots);
        return NULL;
    }
    for (Py_ssize_t i = 0, k = 0; i < n_slots; i++) {
        PyObject *kept = PyTuple_GET_ITEM(slots, i);
        for (Py_ssize_t j = 0; j < PyTuple_GET_SIZE(kept); j++) {
            PyList_SET_ITEM(points, k++, Py_NewRef(PyTuple_GET_ITEM(kept, j)));
        }
    }
    return Py_BuildValue("(NlN)", slots, (slot + 1) % ticks, points);
}

PyDoc_STRVAR(footprints_doc,
             "footprints(ranges, ring, orders, mounts, edges, centre, heading, radius_m,"
             " range_m, cos_grazing, flank_max_m, depth_m, others)\n"
             "--\n\n"
             "openings.footprints' loop compiled: a list of (origin, u, n, start, end, flank_m)"
             " tuples, bit-identical to the reference (the same exceptions at the same point);"
             " None when an input is not exactly of the types ring_geometry and ring_points"
             " build.");

static inline double c_dot(cplx a, cplx b) { return a.real * b.real + a.imag * b.imag; }

/* float * complex: the float taken as complex(f, 0.0), the full product (see the header). */
static inline cplx f_prod(double f, cplx z) {
    cplx w = {f, 0.0};
    return c_prod(w, z);
}

static inline cplx c_sum(cplx a, cplx b) {
    cplx r = {a.real + b.real, a.imag + b.imag};
    return r;
}

/* A tuple of exactly `n` items, each a tuple of ints in [0, n): one side of ring_geometry's
 * orders. */
static int index_tuple(PyObject *t, Py_ssize_t n) {
    if (!PyTuple_CheckExact(t)) {
        return 0;
    }
    for (Py_ssize_t k = 0; k < PyTuple_GET_SIZE(t); k++) {
        PyObject *j = PyTuple_GET_ITEM(t, k);
        if (!PyLong_CheckExact(j)) {
            return 0;
        }
        Py_ssize_t v = PyLong_AsSsize_t(j);
        if (v == -1 && PyErr_Occurred()) {
            PyErr_Clear();
            return 0;
        }
        if (v < 0 || v >= n) {
            return 0;
        }
    }
    return 1;
}

/* The first index of `side` whose echo is nearer than `nearer` (ring item a complex and
 * 0 <= range < nearer), or -1. */
static Py_ssize_t first_flank(PyObject *side, PyObject **ranges, PyObject **ring, double nearer) {
    for (Py_ssize_t k = 0; k < PyTuple_GET_SIZE(side); k++) {
        Py_ssize_t j = PyLong_AsSsize_t(PyTuple_GET_ITEM(side, k));
        double r = PyFloat_AS_DOUBLE(ranges[j]);
        if (ring[j] != Py_None && 0.0 <= r && r < nearer) {
            return j;
        }
    }
    return -1;
}

static PyObject *footprints(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 13) {
        PyErr_Format(PyExc_TypeError, "footprints() takes 13 arguments (%zd given)", nargs);
        return NULL;
    }
    PyObject **ranges;
    Py_ssize_t n;
    PyObject *ring_seq = args[1], *orders = args[2], *mounts = args[3], *edges = args[4];
    PyObject *others = args[12];
    cplx centre, heading;
    double radius, range, cos_grazing, flank_max, depth_m;
    if (!float_items(args[0], &ranges, &n) || !PyList_CheckExact(ring_seq) ||
        PyList_GET_SIZE(ring_seq) != n || !PyTuple_CheckExact(orders) ||
        PyTuple_GET_SIZE(orders) != n || !PyTuple_CheckExact(mounts) ||
        PyTuple_GET_SIZE(mounts) != n || !PyTuple_CheckExact(edges) ||
        PyTuple_GET_SIZE(edges) != n || !get_complex(args[5], &centre) ||
        !get_complex(args[6], &heading) || !get_float(args[7], &radius) ||
        !get_float(args[8], &range) || !get_float(args[9], &cos_grazing) ||
        !get_float(args[10], &flank_max) || !get_float(args[11], &depth_m) ||
        !(PyList_CheckExact(others) || PyTuple_CheckExact(others))) {
        Py_RETURN_NONE;
    }
    PyObject **ring = PySequence_Fast_ITEMS(ring_seq);
    /* Every item is checked before any arithmetic (see straddled). */
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *p = ring[i], *o = PyTuple_GET_ITEM(orders, i);
        PyObject *m = PyTuple_GET_ITEM(mounts, i), *e = PyTuple_GET_ITEM(edges, i);
        if ((p != Py_None && !PyComplex_CheckExact(p)) || !PyTuple_CheckExact(o) ||
            PyTuple_GET_SIZE(o) != 2 || !index_tuple(PyTuple_GET_ITEM(o, 0), n) ||
            !index_tuple(PyTuple_GET_ITEM(o, 1), n) || !PyComplex_CheckExact(m) ||
            !PyTuple_CheckExact(e) || PyTuple_GET_SIZE(e) != 2 ||
            !PyComplex_CheckExact(PyTuple_GET_ITEM(e, 0)) ||
            !PyComplex_CheckExact(PyTuple_GET_ITEM(e, 1))) {
            Py_RETURN_NONE;
        }
    }
    Py_ssize_t n_others = PySequence_Fast_GET_SIZE(others);
    PyObject **discs = PySequence_Fast_ITEMS(others);
    for (Py_ssize_t k = 0; k < n_others; k++) {
        PyObject *disc = discs[k];
        if (!PyTuple_CheckExact(disc) || PyTuple_GET_SIZE(disc) != 2 ||
            !PyComplex_CheckExact(PyTuple_GET_ITEM(disc, 0)) ||
            !PyFloat_CheckExact(PyTuple_GET_ITEM(disc, 1))) {
            Py_RETURN_NONE;
        }
    }
    PyObject *found = PyList_New(0);
    if (found == NULL) {
        return NULL;
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        double r = PyFloat_AS_DOUBLE(ranges[i]);
        if (!(r >= 0.0)) {
            continue;
        }
        double reach = r < range ? r : range;
        double nearer = reach - depth_m;
        if (flank_max < nearer) { /* min(reach - depth_m, flank_max) */
            nearer = flank_max;
        }
        if (!(nearer > 0.0)) {
            continue;
        }
        PyObject *order = PyTuple_GET_ITEM(orders, i);
        Py_ssize_t a_j = first_flank(PyTuple_GET_ITEM(order, 0), ranges, ring, nearer);
        if (a_j < 0) {
            continue;
        }
        Py_ssize_t b_j = first_flank(PyTuple_GET_ITEM(order, 1), ranges, ring, nearer);
        if (b_j < 0) {
            continue;
        }
        cplx a, b;
        get_complex(ring[a_j], &a);
        get_complex(ring[b_j], &b);
        int on_agent = 0;
        for (int side = 0; side < 2 && !on_agent; side++) {
            cplx p = side == 0 ? a : b;
            for (Py_ssize_t k = 0; k < n_others; k++) {
                PyObject *disc = discs[k];
                cplx c;
                get_complex(PyTuple_GET_ITEM(disc, 0), &c);
                double d;
                if (c_abs(c_diff(p, c), &d) < 0) {
                    Py_DECREF(found);
                    return NULL;
                }
                if (d < PyFloat_AS_DOUBLE(PyTuple_GET_ITEM(disc, 1))) {
                    on_agent = 1;
                    break;
                }
            }
        }
        if (on_agent) {
            continue;
        }
        cplx chord = c_diff(b, a);
        double length;
        if (c_abs(chord, &length) < 0) {
            Py_DECREF(found);
            return NULL;
        }
        if (!(length > 0.05)) {
            continue;
        }
        cplx u = {chord.real / length, chord.imag / length};
        cplx mount, right, left;
        get_complex(PyTuple_GET_ITEM(mounts, i), &mount);
        PyObject *edge = PyTuple_GET_ITEM(edges, i);
        get_complex(PyTuple_GET_ITEM(edge, 0), &right);
        get_complex(PyTuple_GET_ITEM(edge, 1), &left);
        cplx sensor = c_sum(centre, f_prod(radius, c_prod(heading, mount)));
        cplx unit_i = {0.0, 1.0};
        cplx nrm = c_prod(u, unit_i);
        double depth = c_dot(c_diff(a, sensor), nrm);
        if (depth < 0.0) {
            nrm.real = -nrm.real;
            nrm.imag = -nrm.imag;
            depth = -depth;
        }
        if (!(depth > 0.0)) {
            continue;
        }
        cplx first = c_prod(heading, right), second = c_prod(heading, left);
        double c1 = c_dot(first, nrm), c2 = c_dot(second, nrm);
        if (!(c1 > cos_grazing && c2 > cos_grazing)) {
            continue;
        }
        if (c1 == 0.0 || c2 == 0.0) {
            Py_DECREF(found);
            zero_division();
            return NULL;
        }
        double t1 = depth / c1, t2 = depth / c2;
        double far = t2 > t1 ? t2 : t1; /* max(t1, t2) */
        if (reach < far + depth_m) {
            continue;
        }
        double ra = PyFloat_AS_DOUBLE(ranges[a_j]), rb = PyFloat_AS_DOUBLE(ranges[b_j]);
        double flank = rb > ra ? rb : ra; /* max(ra, rb) */
        cplx start = c_sum(sensor, f_prod(t1, first)), end = c_sum(sensor, f_prod(t2, second));
        PyObject *item = Py_BuildValue("(ODDDDd)", ring[a_j], &(Py_complex){u.real, u.imag},
                                       &(Py_complex){nrm.real, nrm.imag},
                                       &(Py_complex){start.real, start.imag},
                                       &(Py_complex){end.real, end.imag}, flank);
        if (item == NULL || PyList_Append(found, item) < 0) {
            Py_XDECREF(item);
            Py_DECREF(found);
            return NULL;
        }
        Py_DECREF(item);
    }
    return found;
}

static PyMethodDef methods[] = {
    {"scan", (PyCFunction)(void (*)(void))scan, METH_FASTCALL, scan_doc},
    {"ring_points", (PyCFunction)(void (*)(void))ring_points, METH_FASTCALL, ring_points_doc},
    {"corridor_window", (PyCFunction)(void (*)(void))corridor_window, METH_FASTCALL,
     corridor_window_doc},
    {"straddled", (PyCFunction)(void (*)(void))straddled, METH_FASTCALL, straddled_doc},
    {"fit_walls", (PyCFunction)(void (*)(void))fit_walls, METH_FASTCALL, fit_walls_doc},
    {"steer", (PyCFunction)(void (*)(void))steer, METH_FASTCALL, steer_doc},
    {"goal_step", (PyCFunction)(void (*)(void))goal_step, METH_FASTCALL, goal_step_doc},
    {"motion_step", (PyCFunction)(void (*)(void))motion_step, METH_FASTCALL, motion_step_doc},
    {"arbitration_step", (PyCFunction)(void (*)(void))arbitration_step, METH_FASTCALL,
     arbitration_step_doc},
    {"remember", (PyCFunction)(void (*)(void))remember, METH_FASTCALL, remember_doc},
    {"footprints", (PyCFunction)(void (*)(void))footprints, METH_FASTCALL, footprints_doc},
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
    if (math_hypot == NULL) {
        PyObject *math = PyImport_ImportModule("math");
        if (math == NULL) {
            return NULL;
        }
        math_hypot = PyObject_GetAttrString(math, "hypot"); /* kept for the process */
        Py_DECREF(math);
        if (math_hypot == NULL) {
            return NULL;
        }
    }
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
