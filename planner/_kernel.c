/* The planner's compiled kernel: the numeric loops that dominate planning a CAM program,
 * on small arrays where numpy's cost per call outweighs the arithmetic.
 *
 * What lives here (each the twin of a numpy function in planner, which stays the
 * reference and the fallback where this module is not built; ``planner.kernel`` picks):
 *
 *   within(points, pieces, tol)   planner.blend._within: whether every point lies within
 *                                 tol of one of the pieces (lines, arcs, helices)
 *   shape(control)                planner.blend._shape for one degree-7 Bezier curve
 *   fit_windows(...)              planner.arcfit._Fits: arcs through windows of vertices
 *
 * Each follows its twin's formulas in the same order, in double precision without fused
 * multiply-adds, so the two agree to rounding (numpy's sums, matrix products and
 * transcendental functions may round differently; the tests compare them).
 *
 * Arrays come in through the buffer protocol (C-contiguous float64, or int64 for indices),
 * so this file needs Python's headers alone, not numpy's.
 */

#define _GNU_SOURCE /* sincos */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

/* ------------------------------------------------------------------ buffers */

static int
get_buffer(PyObject *obj, Py_buffer *view, const char *format, Py_ssize_t itemsize,
           int writable, const char *name)
{
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, view, flags) < 0)
        return -1;
    if (view->itemsize != itemsize || view->format == NULL ||
        strchr(view->format, format[0]) == NULL) {
        PyErr_Format(PyExc_TypeError, "%s: expected a contiguous array of '%s', got '%s'",
                     name, format, view->format ? view->format : "?");
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

static Py_ssize_t
items(const Py_buffer *view)
{
    return view->len / view->itemsize;
}

/* Floats of a tuple into out[0..n); -1 with an exception set on a bad item. */
static int
tuple_floats(PyObject *tuple, double *out, Py_ssize_t n)
{
    if (!PyTuple_Check(tuple) || PyTuple_GET_SIZE(tuple) != n) {
        PyErr_Format(PyExc_TypeError, "expected a tuple of %zd floats", n);
        return -1;
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        out[i] = PyFloat_AsDouble(PyTuple_GET_ITEM(tuple, i));
        if (out[i] == -1.0 && PyErr_Occurred())
            return -1;
    }
    return 0;
}

static double
clip(double x, double lo, double hi)
{
    /* np.clip: minimum(maximum(x, lo), hi); a NaN stays NaN */
    if (x < lo)
        return lo;
    if (x > hi)
        return hi;
    return x;
}

static double
remainder_floor(double a, double b)
{
    /* np.remainder for floats: the sign of the divisor */
    double mod = fmod(a, b);
    if (mod != 0.0) {
        if ((b < 0.0) != (mod < 0.0))
            mod += b;
    }
    else {
        mod = copysign(0.0, b);
    }
    return mod;
}

/* ------------------------------------------------------------------ within */

/* A piece of programmed path between arc lengths s0 < s1 (planner.blend._distance_to_piece).
 * Lines: a, b its ends at s0, s1. Arcs: in-plane axes p, q and normal n; centre (cp, cq);
 * length L, signed sweep, start angle theta0, start and end radii, rise along n, the
 * start's and end's normal coordinates and the end point. */
typedef struct {
    int arc;
    double a[3], b[3];
    int p, q, n;
    double cp, cq, L, sweep, theta0, r0, r1, rise, start_n, end_n, end[3], s0, s1;
} Piece;

enum { LINE_FIELDS = 7, ARC_FIELDS = 19 };

static int
read_piece(PyObject *tuple, Piece *piece)
{
    double f[ARC_FIELDS];
    if (!PyTuple_Check(tuple) || PyTuple_GET_SIZE(tuple) < 1) {
        PyErr_SetString(PyExc_TypeError, "a piece is a tuple");
        return -1;
    }
    Py_ssize_t n = PyTuple_GET_SIZE(tuple) == LINE_FIELDS ? LINE_FIELDS : ARC_FIELDS;
    if (tuple_floats(tuple, f, n) < 0)
        return -1;
    piece->arc = f[0] != 0.0;
    if (!piece->arc) {
        memcpy(piece->a, f + 1, 3 * sizeof(double));
        memcpy(piece->b, f + 4, 3 * sizeof(double));
        return 0;
    }
    piece->p = (int)f[1];
    piece->q = (int)f[2];
    piece->n = (int)f[3];
    if (piece->p < 0 || piece->p > 2 || piece->q < 0 || piece->q > 2 || piece->n < 0 ||
        piece->n > 2) {
        PyErr_SetString(PyExc_ValueError, "an arc's axes are 0, 1 or 2");
        return -1;
    }
    piece->cp = f[4];
    piece->cq = f[5];
    piece->L = f[6];
    piece->sweep = f[7];
    piece->theta0 = f[8];
    piece->r0 = f[9];
    piece->r1 = f[10];
    piece->rise = f[11];
    piece->start_n = f[12];
    piece->end_n = f[13];
    memcpy(piece->end, f + 14, 3 * sizeof(double));
    piece->s0 = f[17];
    piece->s1 = f[18];
    return 0;
}

/* planner.blend._arc_point at one arc length */
static void
arc_point(const Piece *arc, double s, double out[3])
{
    double L = arc->L;
    if (s >= L) {
        memcpy(out, arc->end, 3 * sizeof(double));
        return;
    }
    double u = L > 0.0 ? s / L : 0.0;
    double theta = arc->theta0 + arc->sweep * u;
    double r = arc->r0 + (arc->r1 - arc->r0) * u;
    double c, sn;
    sincos(theta, &sn, &c);
    out[arc->p] = arc->cp + r * c;
    out[arc->q] = arc->cq + r * sn;
    out[arc->n] = arc->start_n * (1.0 - u) + arc->end_n * u;
}

static double
norm3(const double x[3])
{
    return sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2]);
}

static double
line_distance(const Piece *line, const double point[3])
{
    double d[3], off[3], dd = 0.0, along = 0.0;
    for (int k = 0; k < 3; k++) {
        d[k] = line->b[k] - line->a[k];
        off[k] = point[k] - line->a[k];
    }
    for (int k = 0; k < 3; k++) {
        along += off[k] * d[k];
        dd += d[k] * d[k];
    }
    double u = clip(along / dd, 0.0, 1.0);
    double rest[3];
    for (int k = 0; k < 3; k++)
        rest[k] = point[k] - (line->a[k] + u * d[k]);
    return norm3(rest);
}

/* planner.blend._helix_nearest for one point: three clipped Newton steps from s. The
 * frame and the point at s share one angle (numpy works the angle out twice, the same
 * value to rounding) and one sincos. */
static double
helix_nearest(const Piece *arc, const double point[3], double s)
{
    int p = arc->p, q = arc->q, n = arc->n;
    double L = arc->L, sweep = arc->sweep;
    double w = sweep / L, h = arc->rise / L;
    double dr_total = arc->r1 - arc->r0;
    double dr = dr_total / L;
    for (int it = 0; it < 3; it++) {
        double u = s / L;
        double theta = arc->theta0 + sweep * u;
        double r = arc->r0 + dr_total * u;
        double c, sn;
        sincos(theta, &sn, &c);
        double e_r[3] = {0.0, 0.0, 0.0}, e_t[3] = {0.0, 0.0, 0.0}, rise[3] = {0.0, 0.0, 0.0};
        e_r[p] = c;
        e_r[q] = sn;
        e_t[p] = -sn;
        e_t[q] = c;
        rise[n] = h;
        double c1[3], c2[3], at[3], off[3];
        double rw = r * w, rww = r * w * w, drw2 = 2.0 * dr * w;
        for (int k = 0; k < 3; k++) {
            c1[k] = dr * e_r[k] + rw * e_t[k] + rise[k];
            c2[k] = drw2 * e_t[k] - rww * e_r[k];
        }
        if (s >= L) {
            memcpy(at, arc->end, 3 * sizeof(double));
        }
        else {
            at[p] = arc->cp + r * c;
            at[q] = arc->cq + r * sn;
            at[n] = arc->start_n * (1.0 - u) + arc->end_n * u;
        }
        for (int k = 0; k < 3; k++)
            off[k] = point[k] - at[k];
        double slope = -(off[0] * c1[0] + off[1] * c1[1] + off[2] * c1[2]);
        double curve = (c1[0] * c1[0] + c1[1] * c1[1] + c1[2] * c1[2]) -
                       (off[0] * c2[0] + off[1] * c2[1] + off[2] * c2[2]);
        s = clip(s - (curve > 0.0 ? slope / curve : 0.0), arc->s0, arc->s1);
    }
    return s;
}

static double
arc_distance(const Piece *arc, const double point[3])
{
    double w = arc->sweep / arc->L;
    double mid = 0.5 * (arc->s0 + arc->s1);
    double alpha = atan2(point[arc->q] - arc->cq, point[arc->p] - arc->cp);
    double delta = remainder_floor(alpha - (arc->theta0 + w * mid) + M_PI, 2.0 * M_PI) - M_PI;
    double s = clip(mid + delta / w, arc->s0, arc->s1);
    if (arc->rise != 0.0)
        s = helix_nearest(arc, point, s);
    double at[3], off[3];
    arc_point(arc, s, at);
    for (int k = 0; k < 3; k++)
        off[k] = point[k] - at[k];
    return norm3(off);
}

PyDoc_STRVAR(within_doc,
"within(points, pieces, tol) -> bool\n\n"
"planner.blend._within: whether every point of ``points`` ((m, 3) float64, C order) lies\n"
"within ``tol`` of some piece, each measured against the lines first, then the arcs; a\n"
"NaN distance fails. A piece is (0.0, a..., b...) for a line between a and b, or\n"
"(1.0, p, q, n, cp, cq, L, sweep, theta0, r0, r1, rise, start_n, end_n, end..., s0, s1)\n"
"for an arc between arc lengths s0 and s1 (see planner.kernel.piece).");

static PyObject *
within(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 3) {
        PyErr_SetString(PyExc_TypeError, "within(points, pieces, tol)");
        return NULL;
    }
    double tol = PyFloat_AsDouble(args[2]);
    if (tol == -1.0 && PyErr_Occurred())
        return NULL;
    PyObject *seq = PySequence_Fast(args[1], "pieces: a sequence");
    if (seq == NULL)
        return NULL;
    Py_ssize_t count = PySequence_Fast_GET_SIZE(seq);
    Piece *pieces = PyMem_Malloc((count ? count : 1) * sizeof(Piece));
    if (pieces == NULL) {
        Py_DECREF(seq);
        return PyErr_NoMemory();
    }
    for (Py_ssize_t i = 0; i < count; i++) {
        if (read_piece(PySequence_Fast_GET_ITEM(seq, i), &pieces[i]) < 0) {
            PyMem_Free(pieces);
            Py_DECREF(seq);
            return NULL;
        }
    }
    Py_DECREF(seq);
    Py_buffer view;
    if (get_buffer(args[0], &view, "d", 8, 0, "points") < 0) {
        PyMem_Free(pieces);
        return NULL;
    }
    const double *points = view.buf;
    Py_ssize_t m = items(&view) / 3;
    Py_ssize_t *left = PyMem_Malloc((m ? m : 1) * sizeof(Py_ssize_t));
    if (left == NULL) {
        PyBuffer_Release(&view);
        PyMem_Free(pieces);
        return PyErr_NoMemory();
    }
    for (Py_ssize_t i = 0; i < m; i++)
        left[i] = i;
    Py_ssize_t remaining = m;
    int result = 0, failed = 0;
    /* the lines first (exact and cheap), then the arcs, each in its given order */
    for (int pass = 0; pass < 2 && !result && !failed; pass++) {
        for (Py_ssize_t i = 0; i < count && !result && !failed; i++) {
            const Piece *piece = &pieces[i];
            if (piece->arc != pass)
                continue;
            Py_ssize_t kept = 0;
            for (Py_ssize_t k = 0; k < remaining; k++) {
                const double *point = points + 3 * left[k];
                double near = piece->arc ? arc_distance(piece, point)
                                         : line_distance(piece, point);
                if (isnan(near))
                    failed = 1;
                else if (near > tol)
                    left[kept++] = left[k];
            }
            remaining = kept;
            result = !failed && remaining == 0;
        }
    }
    PyMem_Free(left);
    PyBuffer_Release(&view);
    PyMem_Free(pieces);
    return PyBool_FromLong(result);
}

/* ------------------------------------------------------------------ shape */

enum { DENSE = 513, FINE = 33 };

static double binomial[8][8];

static void
make_binomials(void)
{
    for (int n = 0; n < 8; n++) {
        binomial[n][0] = 1.0;
        for (int k = 1; k <= n; k++)
            binomial[n][k] = binomial[n][k - 1] * (double)(n - k + 1) / (double)k;
    }
}

/* planner.blend._bernstein: coef * u^i * (1 - u)^(n - i), the powers as products (numpy's
 * pow rounds them differently, by an ulp or so) */
static void
bernstein(int n, double u, double *out)
{
    double up[8], vp[8], v = 1.0 - u;
    up[0] = vp[0] = 1.0;
    for (int i = 1; i <= n; i++) {
        up[i] = up[i - 1] * u;
        vp[i] = vp[i - 1] * v;
    }
    for (int i = 0; i <= n; i++)
        out[i] = binomial[n][i] * up[i] * vp[n - i];
}

/* The four quantities of planner.blend._shape_at at parameter u of the curve whose
 * derivative control points are d1 (7, 3), d2 (6, 3), d3 (5, 3), d4 (4, 3). */
static void
shape_at(const double derivs[4][7][3], double u, double out[4])
{
    double d[4][3];
    for (int order = 0; order < 4; order++) {
        int degree = 6 - order;
        double basis[7];
        bernstein(degree, u, basis);
        for (int c = 0; c < 3; c++) {
            double sum = 0.0;
            for (int i = 0; i <= degree; i++)
                sum += basis[i] * derivs[order][i][c];
            d[order][c] = sum;
        }
    }
    /* planner.caps.arc_length_derivatives */
#define DOT(x, y) ((x)[0] * (y)[0] + (x)[1] * (y)[1] + (x)[2] * (y)[2])
    double s1 = sqrt(DOT(d[0], d[0]));
    double s2 = DOT(d[0], d[1]) / s1;
    double s3 = (DOT(d[1], d[1]) + DOT(d[0], d[2]) - s2 * s2) / s1;
    double s4 = (3.0 * DOT(d[1], d[2]) + DOT(d[0], d[3]) - 3.0 * s2 * s3) / s1;
    double p1[3], p2[3], p3[3], p4[3], third[3];
    /* numpy squares with a product, other powers with pow */
    double s1_2 = s1 * s1, s1_3 = pow(s1, 3.0), s1_4 = pow(s1, 4.0);
    for (int c = 0; c < 3; c++) {
        p1[c] = d[0][c] / s1;
        p2[c] = (d[1][c] - p1[c] * s2) / s1_2;
        p3[c] = (d[2][c] - 3.0 * p2[c] * s1 * s2 - p1[c] * s3) / s1_3;
        p4[c] = (d[3][c] - 6.0 * p3[c] * s1_2 * s2 - p2[c] * (4.0 * s1 * s3 + 3.0 * s2 * s2) -
                 p1[c] * s4) / s1_4;
    }
    double along = DOT(p3, p1);
    for (int c = 0; c < 3; c++)
        third[c] = p3[c] - along * p1[c];
#undef DOT
    out[0] = norm3(p2);
    out[1] = norm3(third);
    out[2] = norm3(p3);
    out[3] = norm3(p4);
}

/* np.max / np.argmax: the first largest, a NaN the largest of all */
static void
take_larger(double value, int index, double *best, int *at)
{
    if (isnan(*best))
        return;
    if (isnan(value) || value > *best) {
        *best = value;
        *at = index;
    }
}

PyDoc_STRVAR(shape_doc,
"shape(control) -> (curvature, normal third, |p3|, |p4|)\n\n"
"planner.blend._shape for one degree-7 Bezier curve, ``control`` (8, 3) float64: the\n"
"largest of each quantity on 513 points, refined twice on 33 points about the largest,\n"
"times 1.01.");

static PyObject *
shape(PyObject *module, PyObject *arg)
{
    Py_buffer view;
    if (get_buffer(arg, &view, "d", 8, 0, "control") < 0)
        return NULL;
    if (items(&view) != 24) {
        PyBuffer_Release(&view);
        PyErr_SetString(PyExc_ValueError, "control: 8 points of 3 coordinates");
        return NULL;
    }
    const double *control = view.buf;
    /* planner.blend._derivative_controls */
    double derivs[4][7][3];
    double q[8][3];
    memcpy(q, control, sizeof(q));
    PyBuffer_Release(&view);
    int count = 8;
    for (int order = 0; order < 4; order++) {
        double factor = (double)(count - 1);
        for (int i = 0; i + 1 < count; i++)
            for (int c = 0; c < 3; c++)
                derivs[order][i][c] = factor * (q[i + 1][c] - q[i][c]);
        count -= 1;
        memcpy(q, derivs[order], sizeof(derivs[order]));
    }
    double best[4], lo[4], hi[4];
    int at[4];
    for (int k = 0; k < 4; k++) {
        best[k] = -INFINITY;
        at[k] = 0;
    }
    for (int i = 0; i < DENSE; i++) {
        double u = (double)i / (double)(DENSE - 1), values[4];
        shape_at(derivs, u, values);
        for (int k = 0; k < 4; k++)
            take_larger(values[k], i, &best[k], &at[k]);
    }
    for (int k = 0; k < 4; k++) {
        int below = at[k] - 1 < 0 ? 0 : at[k] - 1;
        int above = at[k] + 1 > DENSE - 1 ? DENSE - 1 : at[k] + 1;
        lo[k] = (double)below / (double)(DENSE - 1);
        hi[k] = (double)above / (double)(DENSE - 1);
    }
    for (int round = 0; round < 2; round++) {
        for (int k = 0; k < 4; k++) {
            double top = -INFINITY, centre = lo[k];
            int where = 0;
            for (int i = 0; i < FINE; i++) {
                double u = lo[k] + (hi[k] - lo[k]) * ((double)i / (double)(FINE - 1));
                double values[4];
                shape_at(derivs, u, values);
                take_larger(values[k], i, &top, &where);
                if (where == i)
                    centre = u;
            }
            if (isnan(top) || top > best[k])
                best[k] = isnan(best[k]) ? best[k] : top;
            double step = (hi[k] - lo[k]) / 32.0;
            lo[k] = centre - step > 0.0 ? centre - step : 0.0;
            hi[k] = centre + step < 1.0 ? centre + step : 1.0;
        }
    }
    return Py_BuildValue("(dddd)", 1.01 * best[0], 1.01 * best[1], 1.01 * best[2],
                         1.01 * best[3]);
}

/* ------------------------------------------------------------------ module */

static PyMethodDef methods[] = {
    {"within", (PyCFunction)(void (*)(void))within, METH_FASTCALL, within_doc},
    {"shape", (PyCFunction)shape, METH_O, shape_doc},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef kernel_module = {
    PyModuleDef_HEAD_INIT, "_kernel",
    "The planner's compiled kernel (planner/_kernel.c); planner.kernel chooses it or numpy.",
    -1, methods,
};

PyMODINIT_FUNC
PyInit__kernel(void)
{
    make_binomials();
    return PyModule_Create(&kernel_module);
}
