/* The planner's compiled kernel: the numeric loops that dominate planning a CAM program,
 * on small arrays where numpy's cost per call outweighs the arithmetic.
 *
 * What lives here (each the twin of a numpy function in planner, which stays the
 * reference and the fallback where this module is not built; ``planner.kernel`` picks):
 *
 *   within(points, pieces, tol)   planner.blend._within: whether every point lies within
 *                                 tol of one of the pieces (lines, arcs, helices)
 *   shape(control)                planner.blend._shape for one degree-7 Bezier curve
 *   curve_length(control)         planner.blend._curve_length of one (bit for bit)
 *   line_blend(corner, ...)       a line blend's control points and length (bit for bit)
 *   blend_distance, blend_check   planner.blend._arc_distance's search and _candidate's
 *   blend_control                 final check of a blend next to an arc, and its control
 *                                 points (_arc_controls; bit for bit)
 *   fit_windows(...)              planner.arcfit._Fits: arcs through windows of vertices
 *   longest_in(...)               planner.arcfit._Runs._longest_in: the search over them
 *   chord_deviation(...)          planner.blend._merged's distance of a chain from its chord
 *   merge_lines(starts, ends, ...)  planner.blend._merged on a run of plain lines: the
 *                                 chains it merges them into
 *   corner_caps(points, ...)      planner.arcfit._corner_caps: the estimated blend caps at
 *                                 a polyline's vertices (to rounding)
 *   reach3, solve3, duration3     planner.transition's reach, _solve and duration for the
 *                                 smooth family (bit for bit)
 *   rest_to_rest3(runs)           the durations of planner.lookahead.rest_to_rest's runs,
 *                                 summed as planner.blend._local_time sums them (bit for bit)
 *   trial_runs(pieces, ...)       the same from the pieces themselves: lookahead._units'
 *                                 runs and junction limits first (bit for bit)
 *   junction(before, after, ...)  planner.junction.junction_feed from two trial pieces (bit
 *                                 for bit)
 *   envelope_merge(tail, seg, ...)  planner.lookahead._units' envelope of a segment next
 *                                 to a blend, from trial pieces (bit for bit)
 *   line_corner(prefix, ...)      planner.blend._corner_times at a corner between two
 *                                 lines: its trial runs, the cut lines made here (bit for
 *                                 bit)
 *   varying_caps(feed, rooms)     planner.caps._varying_caps' feed bisection and what the
 *                                 rooms leave there (bit for bit)
 *   helix_caps(feed, k, t, ...)   planner.caps._path_caps of a curve: lines' and arcs' caps
 *                                 without axis limits (bit for bit)
 *   arc_table(control, length, out)  planner.blend.Blend._arc_table: a blend's arc-length
 *                                 table (its bases set once by arc_table_bases)
 *   blend_points(...)             planner.trajectory._blend_points: sampled blends
 *   sample_pieces(pieces, ...)    planner.trajectory._fill for the blocks along lines, arcs
 *                                 and blends: their profiles and positions, row by row
 *   pack_pieces, sample_packed    sample_pieces in two steps: what it reads of the blocks,
 *                                 packed into bytes, and the rows made from them (in
 *                                 another process: the file's writer)
 *   integrate(order, v0, ...)     planner.profile.build_profile's integration and check
 *                                 (bit for bit)
 *   snap_fits(shape, v, ...)      planner.nurbs._snap_split's fractions of the caps per snap
 *                                 offer (bit for bit)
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
#include <float.h>
#include <math.h>
#ifdef __SSE2__
#include <emmintrin.h>
#endif
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

/* The C library's pow as Python's ``**`` of floats calls it: through a pointer the
 * compiler cannot see into, which keeps pow(x, 2.0) from becoming x * x (glibc's pow
 * rounds that square an ulp away now and then). */
static double (*volatile libm_pow)(double, double) = pow;

/* The functions whose loops are chains of fma(): built twice where the compiler and the C
 * library can pick one at load time (GCC's target_clones on x86-64 Linux), once for
 * processors with the FMA instruction, where fma() is that instruction, and once for
 * the others, where it is the C library's call. Both round a fused multiply-add once:
 * the same floats, an instruction instead of a call. */
#if defined(__x86_64__) && defined(__linux__) && defined(__has_attribute)
#if __has_attribute(target_clones)
#define FMA_CLONES __attribute__((target_clones("fma", "default")))
#endif
#endif
#ifndef FMA_CLONES
#define FMA_CLONES
#endif
#define ALWAYS_INLINE inline __attribute__((always_inline))

/* ------------------------------------------------------------------ buffers */

/* ``obj``'s buffer, C-contiguous, of items ``itemsize`` bytes whose type code (the last
 * character of the buffer's format, after any byte-order mark) is one of ``format``'s:
 * "d" for float64, "lq" for int64 (numpy says "l" where a C long has 64 bits). */
static int
get_buffer(PyObject *obj, Py_buffer *view, const char *format, Py_ssize_t itemsize,
           int writable, const char *name)
{
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, view, flags) < 0)
        return -1;
    size_t length = view->format ? strlen(view->format) : 0;
    char code = length ? view->format[length - 1] : '\0';
    if (view->itemsize != itemsize || code == '\0' || strchr(format, code) == NULL) {
        PyErr_Format(PyExc_TypeError, "%s: expected a contiguous array of '%s' (%s), got '%s'",
                     name, format, format[0] == 'd' ? "float64" : "int64",
                     view->format ? view->format : "?");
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

/* args[0..want) as floats into out; -1 with ``usage`` as the TypeError where nargs is not
 * want, or an exception set on a bad item. */
static int floats(PyObject *const *args, Py_ssize_t nargs, Py_ssize_t want, double *out,
                  const char *usage);

/* The records of a sequence, each read by ``read`` into ``size`` bytes: an array of
 * *count of them (PyMem_Malloc'ed, to PyMem_Free), or NULL with an exception set. */
typedef int (*ReadRecord)(PyObject *item, void *record);

static void *
read_records(PyObject *arg, size_t size, ReadRecord read, const char *what,
             Py_ssize_t *count)
{
    PyObject *seq = PySequence_Fast(arg, what);
    if (seq == NULL)
        return NULL;
    Py_ssize_t n = PySequence_Fast_GET_SIZE(seq);
    char *records = PyMem_Malloc((n ? n : 1) * size);
    if (records == NULL) {
        Py_DECREF(seq);
        return PyErr_NoMemory();
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        if (read(PySequence_Fast_GET_ITEM(seq, i), records + i * size) < 0) {
            PyMem_Free(records);
            Py_DECREF(seq);
            return NULL;
        }
    }
    Py_DECREF(seq);
    *count = n;
    return records;
}

/* planner.junction._norm and Line.length: sqrt of numpy's dot of two 3-vectors, its
 * products added by fused multiply-adds in order (OpenBLAS) */
static double
dot_norm(const double v[3])
{
    return sqrt(fma(v[2], v[2], fma(v[1], v[1], v[0] * v[0])));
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

/* An arc's plane axes and scalars, f[1..11]: p, q, n, cp, cq, L, sweep, theta0, r0, r1,
 * rise (the fields planner.kernel.piece and segment share). */
static int
read_arc_head(const double *f, Piece *piece)
{
    piece->arc = 1;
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
    return 0;
}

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
    if (read_arc_head(f, piece) < 0)
        return -1;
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
point_distance(const Piece *arc, const double point[3], double s)
{
    double at[3], off[3];
    arc_point(arc, s, at);
    for (int k = 0; k < 3; k++)
        off[k] = point[k] - at[k];
    return norm3(off);
}

/* The arc length of the point of ``arc`` at the angle of ``point`` about its axis (clipped
 * to the piece), and that angle's offset ``delta`` in [-pi, pi) from the piece's middle. */
static double
arc_projection(const Piece *arc, const double point[3], double *delta_out)
{
    double w = arc->sweep / arc->L;
    double mid = 0.5 * (arc->s0 + arc->s1);
    double alpha = atan2(point[arc->q] - arc->cq, point[arc->p] - arc->cp);
    double delta = remainder_floor(alpha - (arc->theta0 + w * mid) + M_PI, 2.0 * M_PI) - M_PI;
    *delta_out = delta;
    return clip(mid + delta / w, arc->s0, arc->s1);
}

/* planner.blend._distance_to_piece for one point of an arc: to the point at its angle,
 * and on a helix the smaller of that and the Newton-refined one (np.fmin), the latter
 * asked for only where the former is not within ``tol`` already (the same decision). */
static double
arc_distance(const Piece *arc, const double point[3], double tol)
{
    double delta;
    double s = arc_projection(arc, point, &delta);
    double near = point_distance(arc, point, s);
    if (arc->rise == 0.0 || near <= tol)
        return near;
    return fmin(near, point_distance(arc, point, helix_nearest(arc, point, s)));
}

/* Whether every one of the m points (m, 3) lies within tol of one of the pieces, each
 * measured against the lines first (exact and cheap), then the arcs, each in its given
 * order, and only while no piece before it brought it within tol; a NaN distance fails.
 * ``left``: room for m indices. */
static int
points_within(const double *points, Py_ssize_t m, const Piece *pieces, Py_ssize_t count,
              double tol, Py_ssize_t *left)
{
    for (Py_ssize_t i = 0; i < m; i++)
        left[i] = i;
    Py_ssize_t remaining = m;
    int result = 0, failed = 0;
    for (int pass = 0; pass < 2 && !result && !failed; pass++) {
        for (Py_ssize_t i = 0; i < count && !result && !failed; i++) {
            const Piece *piece = &pieces[i];
            if (piece->arc != pass)
                continue;
            Py_ssize_t kept = 0;
            for (Py_ssize_t k = 0; k < remaining; k++) {
                const double *point = points + 3 * left[k];
                double near = piece->arc ? arc_distance(piece, point, tol)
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
    return result;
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
    Py_ssize_t count = 0;
    Piece *pieces = read_records(args[1], sizeof(Piece), (ReadRecord)read_piece,
                                 "pieces: a sequence", &count);
    if (pieces == NULL)
        return NULL;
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
    int result = points_within(points, m, pieces, count, tol, left);
    PyMem_Free(left);
    PyBuffer_Release(&view);
    PyMem_Free(pieces);
    return PyBool_FromLong(result);
}

/* ------------------------------------------------------------------ blends next to arcs */

/* A line or arc as planner.blend's blend search reads it: a line's ends and length; an
 * arc's plane axes p, q, n, centre (cp, cq), length, sweep, start angle, radii, rise and
 * its ends (planner.kernel.segment). */
typedef struct {
    int arc;
    double start[3], end[3], L;
    Piece piece; /* an arc's, its arc lengths s0, s1 set where it is measured */
} Segment;

enum { SEGMENT_LINE_FIELDS = 8, SEGMENT_ARC_FIELDS = 18 };

static int
read_segment(PyObject *tuple, Segment *seg)
{
    double f[SEGMENT_ARC_FIELDS];
    Py_ssize_t n = PyTuple_Check(tuple) ? PyTuple_GET_SIZE(tuple) : 0;
    if (n != SEGMENT_LINE_FIELDS && n != SEGMENT_ARC_FIELDS) {
        PyErr_SetString(PyExc_TypeError, "a segment is a tuple of 8 (line) or 18 (arc) floats");
        return -1;
    }
    if (tuple_floats(tuple, f, n) < 0)
        return -1;
    seg->arc = n == SEGMENT_ARC_FIELDS;
    if (!seg->arc) {
        memcpy(seg->start, f + 1, 3 * sizeof(double));
        memcpy(seg->end, f + 4, 3 * sizeof(double));
        seg->L = f[7];
        return 0;
    }
    Piece *arc = &seg->piece;
    if (read_arc_head(f, arc) < 0)
        return -1;
    seg->L = arc->L;
    memcpy(seg->start, f + 12, 3 * sizeof(double));
    memcpy(seg->end, f + 15, 3 * sizeof(double));
    arc->start_n = seg->start[arc->n];
    arc->end_n = seg->end[arc->n];
    memcpy(arc->end, seg->end, 3 * sizeof(double));
    return 0;
}

/* planner.blend._local: position and first three arc-length derivatives at s */
static void
segment_local(const Segment *g, double s, double out[4][3])
{
    double L = g->L;
    if (!g->arc) {
        double u = s / L;
        for (int k = 0; k < 3; k++) {
            out[0][k] = g->start[k] * (1.0 - u) + g->end[k] * u;
            out[1][k] = (g->end[k] - g->start[k]) / L;
            out[2][k] = out[3][k] = 0.0;
        }
        return;
    }
    /* planner.blend._arc_local, its operations in their order */
    const Piece *arc = &g->piece;
    int p = arc->p, q = arc->q, n = arc->n;
    double sweep = arc->sweep, w = sweep / L, h = arc->rise / L, r0 = arc->r0, r1 = arc->r1;
    double dr = (r1 - r0) / L;
    double theta = arc->theta0 + sweep * s / L;
    double r = r0 + (r1 - r0) * s / L;
    double c = cos(theta), sn = sin(theta);
    double e_r[3] = {0.0, 0.0, 0.0}, e_t[3] = {0.0, 0.0, 0.0}, unit[3] = {0.0, 0.0, 0.0};
    e_r[p] = c;
    e_r[q] = sn;
    e_t[p] = -sn;
    e_t[q] = c;
    unit[n] = 1.0;
    double rw = r * w, w3 = pow(w, 3.0);
    for (int k = 0; k < 3; k++) {
        out[1][k] = dr * e_r[k] + rw * e_t[k] + h * unit[k];
        out[2][k] = 2.0 * dr * w * e_t[k] - rw * w * e_r[k];
        out[3][k] = -3.0 * dr * w * w * e_r[k] - r * w3 * e_t[k];
    }
    if (s >= L) {
        memcpy(out[0], g->end, 3 * sizeof(double));
        return;
    }
    double u = L > 0.0 ? s / L : 0.0;
    double angle = arc->theta0 + sweep * u;
    double radius = r0 + (r1 - r0) * u;
    out[0][p] = arc->cp + radius * cos(angle);
    out[0][q] = arc->cq + radius * sin(angle);
    out[0][n] = arc->start_n * (1.0 - u) + arc->end_n * u;
}

/* planner.blend._end_controls into control[0..3] (step +1) or control[7..4] (step -1) */
static void
end_controls(const double local[4][3], double lam, double control[8][3], int first, int step)
{
    double c1 = lam / 7.0, c2 = lam * lam / 42.0, c3 = pow(lam, 3.0) / 210.0;
    const double *x = local[0];
    double *p0 = control[first], *p1 = control[first + step], *p2 = control[first + 2 * step],
           *p3 = control[first + 3 * step];
    for (int k = 0; k < 3; k++) {
        p0[k] = x[k];
        p1[k] = x[k] + c1 * local[1][k];
        p2[k] = 2.0 * p1[k] - x[k] + c2 * local[2][k];
        p3[k] = 3.0 * p2[k] - 3.0 * p1[k] + x[k] + c3 * local[3][k];
    }
}

/* planner.blend._arc_controls: the blend taking d of a's end and of b's start */
static void
blend_controls(const Segment *a, const Segment *b, double d, double control[8][3])
{
    double lam = 1.75 * d, local[4][3];
    segment_local(a, a->L - d, local);
    end_controls(local, lam, control, 0, 1);
    segment_local(b, d, local);
    end_controls(local, -lam, control, 7, -1);
}

/* planner.kernel.piece: ``g`` between arc lengths s0 and s1 as within measures it */
static void
segment_piece(const Segment *g, double s0, double s1, Piece *piece)
{
    if (!g->arc) { /* Line.point at s0 and s1 */
        double u0 = s0 / g->L, u1 = s1 / g->L;
        piece->arc = 0;
        for (int k = 0; k < 3; k++) {
            piece->a[k] = g->start[k] * (1.0 - u0) + g->end[k] * u0;
            piece->b[k] = g->start[k] * (1.0 - u1) + g->end[k] * u1;
        }
        return;
    }
    *piece = g->piece;
    piece->s0 = s0;
    piece->s1 = s1;
}

/* The Bernstein bases planner.blend measures blends at: the search's and the final
 * check's (rows of 8), set once by blend_bases. */
static double *search_basis, *check_basis;
static Py_ssize_t search_rows, check_rows;

/* Row r of ``basis`` times the blend's control points: numpy's matrix product (fused, in
 * order). */
FMA_CLONES static void
basis_point(const double *basis, Py_ssize_t r, const double control[8][3], double out[3])
{
    for (int c = 0; c < 3; c++) {
        double sum = 0.0;
        for (int i = 0; i < 8; i++)
            sum = fma(basis[8 * r + i], control[i][c], sum);
        out[c] = sum;
    }
}

/* Whether the blend taking d of a and b lies within tol of what it replaces, measured at
 * the rows of ``basis`` (basis @ control); ``points`` and ``left`` hold room for the rows. */
static int
blend_fits(const Segment *a, const Segment *b, double d, double tol, const double *basis,
           Py_ssize_t rows, double *points, Py_ssize_t *left)
{
    double control[8][3];
    blend_controls(a, b, d, control);
    for (Py_ssize_t r = 0; r < rows; r++)
        basis_point(basis, r, control, points + 3 * r);
    Piece pieces[2];
    segment_piece(a, a->L - d, a->L, &pieces[0]);
    segment_piece(b, 0.0, d, &pieces[1]);
    return points_within(points, rows, pieces, 2, tol, left);
}

/* Whether ``point`` passes points_within's test: within tol of a piece, the lines asked
 * first, then the arcs, each in order, until one holds it; -1 for a NaN distance (which
 * fails the whole check there). */
static int
point_passes(const double point[3], const Piece *pieces, int count, double tol)
{
    for (int pass = 0; pass < 2; pass++) {
        for (int i = 0; i < count; i++) {
            if (pieces[i].arc != pass)
                continue;
            double near = pass ? arc_distance(&pieces[i], point, tol)
                               : line_distance(&pieces[i], point);
            if (isnan(near))
                return -1;
            if (near <= tol)
                return 1;
        }
    }
    return 0;
}

/* The final check's rows are measured every CHECK_STRIDE rows first, the search's every
 * SEARCH_STRIDE (blend_checked). */
enum { CHECK_STRIDE = 8, SEARCH_STRIDE = 4 };

/* What blend_checked measures of a piece at a measured row: the distance the check's first
 * step gives (a line's; an arc's to its point at the row's angle, before a helix's
 * refinement), and for an arc that angle's offset from the piece's middle, the arc length
 * it gives before clipping, and the row's distance from the axis in the plane. */
typedef struct {
    double near, delta, sigma, rho;
} Measured;

/* A bound of the distance to ``piece`` the check's first step gives at the rows strictly
 * between two measured ones (h apart in u), from what was measured at both (m0, m1), M and
 * M2 (bounds of |C'| and |C''| in u); INFINITY where it gives none. A line's distance is
 * convex, so on the chord between the two points it is at most the larger of theirs, and
 * the curve leaves its chord by at most h^2/8 M2. An arc's first-step distance is
 * |(rho - r(alpha), z - z(alpha))| (r, z linear in the angle alpha on a spiral or helix):
 * the same holds of that vector, whose second derivative is bounded from those of rho and
 * alpha (|rho''| <= M^2/rho + M2, |alpha''| <= M^2/rho^2 + M2/rho), where no row between is
 * clipped to the piece's ends or all are clipped to one end (the distance to a point:
 * convex again), rho stays positive and the angle cannot wrap round. */
static double
between_bound(const Piece *piece, const Measured *m0, const Measured *m1, double M, double M2,
              double h)
{
    double bend = 0.125 * h * h, far = fmax(m0->near, m1->near);
    if (!piece->arc)
        return far + bend * M2;
    double low = fmin(m0->rho, m1->rho) - M * h;
    if (!(low > 0.0))
        return INFINITY;
    double w = fabs(piece->sweep / piece->L), turn = M * h / low; /* the angle's reach */
    if (fabs(m0->delta) + turn >= M_PI || fabs(m1->delta) + turn >= M_PI)
        return INFINITY;
    double reach = turn / w, s0 = piece->s0, s1 = piece->s1; /* sigma's */
    if ((m0->sigma <= s0 - reach && m1->sigma <= s0 - reach) ||
        (m0->sigma >= s1 + reach && m1->sigma >= s1 + reach))
        return far + bend * M2; /* the distance to one end point throughout */
    if (!(m0->sigma >= s0 + reach && m1->sigma >= s0 + reach && m0->sigma <= s1 - reach &&
          m1->sigma <= s1 - reach))
        return INFINITY;
    double k_r = fabs((piece->r1 - piece->r0) / piece->sweep);
    double k_z = fabs((piece->end_n - piece->start_n) / piece->sweep);
    double angle2 = M * M / (low * low) + M2 / low, radius2 = M * M / low + M2;
    return far + bend * ((radius2 + k_r * angle2) + (M2 + k_z * angle2));
}

/* What blend_checked knows of the blend taking d of a and b before measuring: its control
 * points, pieces, M and M2, and the margin below tol (``usable`` 0: a degenerate piece or
 * a NaN, where every row is measured). */
typedef struct {
    double control[8][3];
    Piece pieces[2];
    double M, M2, margin;
    int usable;
} CheckSetup;

static void
check_setup(const Segment *a, const Segment *b, double d, CheckSetup *c)
{
    blend_controls(a, b, d, c->control);
    segment_piece(a, a->L - d, a->L, &c->pieces[0]);
    segment_piece(b, 0.0, d, &c->pieces[1]);
    double legs = 0.0, bends = 0.0, size = 0.0;
    for (int i = 0; i < 8; i++)
        for (int k = 0; k < 3; k++)
            size = fmax(size, fabs(c->control[i][k]));
    for (int i = 0; i < 7; i++) {
        double leg[3], bend[3];
        for (int k = 0; k < 3; k++) {
            leg[k] = c->control[i + 1][k] - c->control[i][k];
            bend[k] = i < 6 ? c->control[i + 2][k] - 2.0 * c->control[i + 1][k] +
                              c->control[i][k] : 0.0;
        }
        legs = fmax(legs, norm3(leg));
        bends = fmax(bends, norm3(bend));
    }
    /* |C'| <= 7 max |leg| and |C''| <= 42 max |bend| (the hodographs' hulls) */
    c->M = 7.0 * legs * (1.0 + 1e-9);
    c->M2 = 42.0 * bends * (1.0 + 1e-9);
    c->margin = 1e-9 * (1.0 + size);
    int usable = isfinite(c->M) && isfinite(c->M2) && isfinite(size);
    for (int k = 0; k < 2 && usable; k++) {
        const Piece *piece = &c->pieces[k];
        if (!piece->arc) {
            double dd = 0.0;
            for (int j = 0; j < 3; j++)
                dd += (piece->b[j] - piece->a[j]) * (piece->b[j] - piece->a[j]);
            usable = dd > 0.0 && isfinite(dd);
        }
        else
            usable = piece->L > 0.0 && isfinite(piece->L) && piece->sweep != 0.0 &&
                     isfinite(piece->sweep) && isfinite(piece->r0) && isfinite(piece->r1) &&
                     isfinite(piece->end_n - piece->start_n);
    }
    c->usable = usable;
}

/* The measured rows (every ``stride`` of ``basis``, ``coarse`` of them) into ``measured``
 * (2 per row, a's then b's); 0 where one is NaN (every row is then measured). */
static int
measure_rows(const CheckSetup *c, const double *basis, int stride, Py_ssize_t coarse,
             Measured *measured)
{
    for (Py_ssize_t i = 0; i < coarse; i++) {
        double point[3];
        basis_point(basis, i * stride, c->control, point);
        for (int k = 0; k < 2; k++) {
            const Piece *piece = &c->pieces[k];
            Measured *m = &measured[2 * i + k];
            if (piece->arc) {
                double s = arc_projection(piece, point, &m->delta);
                m->sigma = 0.5 * (piece->s0 + piece->s1) + m->delta / (piece->sweep / piece->L);
                m->near = point_distance(piece, point, s);
                m->rho = hypot(point[piece->p] - piece->cp, point[piece->q] - piece->cq);
            }
            else
                m->near = line_distance(piece, point);
            if (isnan(m->near) || (piece->arc && !(isfinite(m->sigma) && isfinite(m->rho))))
                return 0;
        }
    }
    return 1;
}

/* blend_fits on ``basis`` (``rows`` of it), the same decision, without measuring every row
 * where a bound shows they hold (``between_bound``).
 *
 * The rows every ``stride`` are measured with the check's own first step. A measured row
 * whose smaller distance is within tol passes as points_within passes it; the rows between
 * two measured ones pass together where some piece's bound keeps them a margin (1e-9 of
 * the coordinates' size, far above the arithmetic's rounding) within tol. Every other row
 * is measured as points_within measures it (the helix refinement, the order of the pieces,
 * a NaN failing the check). A degenerate piece, a NaN or a tolerance at the margin measures
 * every row. ``points`` and ``left``: room for the rows. */
static int
blend_checked(const Segment *a, const Segment *b, double d, double tol, const double *basis,
              Py_ssize_t rows, int stride, double *points, Py_ssize_t *left)
{
    Py_ssize_t coarse = (rows - 1) / stride + 1;
    /* ``points`` holds the measured rows: 2 Measured (8 doubles) a row, in 3 doubles a row */
    if (rows < 2 || (rows - 1) % stride || 8 * coarse > 3 * rows)
        return blend_fits(a, b, d, tol, basis, rows, points, left);
    CheckSetup c;
    check_setup(a, b, d, &c);
    double limit = tol - c.margin, h = (double)stride / (double)(rows - 1);
    Measured *measured = (Measured *)points;
    if (!c.usable || !(limit > 0.0) || !measure_rows(&c, basis, stride, coarse, measured))
        return blend_fits(a, b, d, tol, basis, rows, points, left);
    for (Py_ssize_t i = 0; i < coarse; i++) {
        const Measured *m = &measured[2 * i];
        if (fmin(m[0].near, m[1].near) > tol) { /* measured as points_within measures it */
            double point[3];
            basis_point(basis, i * stride, c.control, point);
            if (point_passes(point, c.pieces, 2, tol) != 1)
                return 0;
        }
        if (i + 1 == coarse ||
            between_bound(&c.pieces[0], &m[0], &m[2], c.M, c.M2, h) <= limit ||
            between_bound(&c.pieces[1], &m[1], &m[3], c.M, c.M2, h) <= limit)
            continue;
        for (Py_ssize_t r = i * stride + 1; r < (i + 1) * stride; r++) {
            double point[3];
            basis_point(basis, r, c.control, point);
            if (point_passes(point, c.pieces, 2, tol) != 1)
                return 0;
        }
    }
    return 1;
}

PyDoc_STRVAR(blend_bases_doc,
"blend_bases(search, check)\n\n"
"The Bernstein bases (rows of 8, float64) planner.blend measures a blend next to an arc\n"
"at: the d search's (_SEARCH_BASIS) and the final check's (_CHECK_BASIS).");

static PyObject *
blend_bases(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 2) {
        PyErr_SetString(PyExc_TypeError, "blend_bases(search, check)");
        return NULL;
    }
    double **slots[2] = {&search_basis, &check_basis};
    Py_ssize_t *sizes[2] = {&search_rows, &check_rows};
    for (int k = 0; k < 2; k++) {
        Py_buffer view;
        if (get_buffer(args[k], &view, "d", 8, 0, k ? "check" : "search") < 0)
            return NULL;
        Py_ssize_t n = items(&view);
        if (n == 0 || n % 8) {
            PyBuffer_Release(&view);
            PyErr_SetString(PyExc_ValueError, "blend_bases: rows of 8 weights");
            return NULL;
        }
        double *copy = PyMem_Malloc(n * sizeof(double));
        if (copy == NULL) {
            PyBuffer_Release(&view);
            return PyErr_NoMemory();
        }
        memcpy(copy, view.buf, n * sizeof(double));
        PyBuffer_Release(&view);
        PyMem_Free(*slots[k]);
        *slots[k] = copy;
        *sizes[k] = n / 8;
    }
    Py_RETURN_NONE;
}

/* The arguments (a, b, tol, d) of blend_distance and blend_check (``usage`` where there are
 * not four), and room for ``rows`` points. */
static int
read_blend_args(PyObject *const *args, Py_ssize_t nargs, const char *usage, Segment *a,
                Segment *b, double *tol, double *d, double **points, Py_ssize_t **left,
                Py_ssize_t rows)
{
    if (nargs != 4) {
        PyErr_SetString(PyExc_TypeError, usage);
        return -1;
    }
    if (read_segment(args[0], a) < 0 || read_segment(args[1], b) < 0)
        return -1;
    double f[2];
    if (floats(args + 2, 2, 2, f, "") < 0)
        return -1;
    *tol = f[0];
    *d = f[1];
    if (rows == 0) {
        PyErr_SetString(PyExc_RuntimeError, "blend_bases was not called");
        return -1;
    }
    *points = PyMem_Malloc(3 * rows * sizeof(double));
    *left = PyMem_Malloc(rows * sizeof(Py_ssize_t));
    if (*points == NULL || *left == NULL) {
        PyMem_Free(*points);
        PyMem_Free(*left);
        PyErr_NoMemory();
        return -1;
    }
    return 0;
}

PyDoc_STRVAR(blend_distance_doc,
"blend_distance(a, b, tol, d_max) -> float\n\n"
"planner.blend._arc_distance's search for the corner from segment a into segment b\n"
"(planner.kernel.segment's tuples): d_max if the blend taking it fits, else the\n"
"quartering down to one that fits and the bisection of log d to 1 %, each fit measured\n"
"on the search basis; 0.0 where none fits. The Python search's very floats.");

static PyObject *
blend_distance(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    Segment a, b;
    double tol, d_max, *points = NULL;
    Py_ssize_t *left = NULL;
    if (read_blend_args(args, nargs, "blend_distance(a, b, tol, d_max)", &a, &b, &tol, &d_max,
                        &points, &left, search_rows) < 0)
        return NULL;
#define FITS(x) \
    blend_checked(&a, &b, (x), tol, search_basis, search_rows, SEARCH_STRIDE, points, left)
    double found = d_max;
    if (!FITS(d_max)) {
        double hi = d_max, lo = 0.0, d = d_max;
        for (int i = 0; i < 60; i++) { /* the deviation grows like d or d^2: quarter d */
            d *= 0.25;
            if (FITS(d)) {
                lo = d;
                break;
            }
            hi = d;
        }
        if (lo != 0.0) {
            while (hi > 1.01 * lo) { /* bisect log d between a fitting lo and a failing hi */
                double mid = sqrt(lo * hi);
                if (FITS(mid))
                    lo = mid;
                else
                    hi = mid;
            }
        }
        found = lo;
    }
#undef FITS
    PyMem_Free(points);
    PyMem_Free(left);
    return PyFloat_FromDouble(found);
}

PyDoc_STRVAR(blend_control_doc,
"blend_control(a, b, d) -> bytes\n\n"
"planner.blend._arc_controls: the control points (8, 3) float64 of the blend taking d of\n"
"segments a and b, the same floats.");

/* The arguments (a, b, d) of blend_control and blend_check_bounds (``usage`` where there
 * are not three). */
static int
read_blend_pair(PyObject *const *args, Py_ssize_t nargs, const char *usage, Segment *a,
                Segment *b, double *d)
{
    if (nargs != 3) {
        PyErr_SetString(PyExc_TypeError, usage);
        return -1;
    }
    *d = PyFloat_AsDouble(args[2]);
    if ((*d == -1.0 && PyErr_Occurred()) || read_segment(args[0], a) < 0 ||
        read_segment(args[1], b) < 0)
        return -1;
    return 0;
}

static PyObject *
blend_control(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    Segment a, b;
    double d;
    if (read_blend_pair(args, nargs, "blend_control(a, b, d)", &a, &b, &d) < 0)
        return NULL;
    double control[8][3];
    blend_controls(&a, &b, d, control);
    return PyBytes_FromStringAndSize((const char *)control, sizeof(control));
}

PyDoc_STRVAR(blend_check_bounds_doc,
"blend_check_bounds(a, b, d) -> list | None\n\n"
"What blend_check bounds between the rows it measures first (every 8th of the check\n"
"basis) for the blend taking d of segments a and b: per interval, the two pieces' bounds\n"
"of the distance the check's first step gives at the rows between (inf where none\n"
"holds); None where it measures every row.");

static PyObject *
blend_check_bounds(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    Segment a, b;
    double d;
    if (read_blend_pair(args, nargs, "blend_check_bounds(a, b, d)", &a, &b, &d) < 0)
        return NULL;
    Py_ssize_t rows = check_rows, coarse = (rows - 1) / CHECK_STRIDE + 1;
    if (rows < 2 || (rows - 1) % CHECK_STRIDE)
        Py_RETURN_NONE;
    Measured *measured = PyMem_Malloc(2 * coarse * sizeof(Measured));
    if (measured == NULL)
        return PyErr_NoMemory();
    CheckSetup c;
    check_setup(&a, &b, d, &c);
    PyObject *result = NULL;
    if (!c.usable || !measure_rows(&c, check_basis, CHECK_STRIDE, coarse, measured))
        result = Py_NewRef(Py_None);
    else {
        double h = (double)CHECK_STRIDE / (double)(rows - 1);
        result = PyList_New(coarse - 1);
        for (Py_ssize_t i = 0; result != NULL && i + 1 < coarse; i++) {
            const Measured *m = &measured[2 * i];
            PyObject *pair = Py_BuildValue(
                "(dd)", between_bound(&c.pieces[0], &m[0], &m[2], c.M, c.M2, h),
                between_bound(&c.pieces[1], &m[1], &m[3], c.M, c.M2, h));
            if (pair == NULL)
                Py_CLEAR(result);
            else
                PyList_SET_ITEM(result, i, pair);
        }
    }
    PyMem_Free(measured);
    return result;
}

PyDoc_STRVAR(blend_check_doc,
"blend_check(a, b, tol, d) -> bool\n\n"
"planner.blend._candidate's final check: whether the blend taking d of segments a and b\n"
"lies within tol of them on the check basis.");

static PyObject *
blend_check(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    Segment a, b;
    double tol, d, *points = NULL;
    Py_ssize_t *left = NULL;
    if (read_blend_args(args, nargs, "blend_check(a, b, tol, d)", &a, &b, &tol, &d, &points,
                        &left, check_rows) < 0)
        return NULL;
    int fits = blend_checked(&a, &b, d, tol, check_basis, check_rows, CHECK_STRIDE, points, left);
    PyMem_Free(points);
    PyMem_Free(left);
    return PyBool_FromLong(fits);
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

/* planner.blend._bernstein's bases, coef * u^i * (1 - u)^(n - i), of degrees 6, 5, 4, 3 at
 * the parameters u[j], j < n (n <= SHAPE_POINTS), by basis and point, as shape_block
 * reads them: basis i of order ``order`` at columns[(7 order + i) stride + j]. The powers
 * are products (numpy's pow rounds them differently, by an ulp or so), in loops over the
 * points, which the compiler runs two to an instruction. */
enum { SHAPE_POINTS = 520 };
_Static_assert(DENSE + 1 <= SHAPE_POINTS && 4 * FINE <= SHAPE_POINTS,
               "shape_columns: the dense grid and the finer grids fit");

static void
shape_columns(const double *u, int n, double *columns, int stride)
{
    static double up[7][SHAPE_POINTS], vp[7][SHAPE_POINTS];
    for (int j = 0; j < n; j++)
        up[0][j] = vp[0][j] = 1.0;
    for (int i = 1; i <= 6; i++)
        for (int j = 0; j < n; j++) {
            up[i][j] = up[i - 1][j] * u[j];
            vp[i][j] = vp[i - 1][j] * (1.0 - u[j]);
        }
    for (int order = 0; order < 4; order++) {
        int degree = 6 - order;
        for (int i = 0; i <= degree; i++) {
            double *out = columns + (7 * order + i) * stride;
            for (int j = 0; j < n; j++)
                out[j] = binomial[degree][i] * up[i][j] * vp[degree - i][j];
        }
    }
}

/* The dense grid's bases, the same at every curve (the last point twice, so that the
 * points go in pairs): made once (PyInit__kernel). */
static double dense_columns[4][7][DENSE + 1];

static void
make_dense_bases(void)
{
    double u[DENSE + 1];
    for (int i = 0; i < DENSE; i++)
        u[i] = (double)i / (double)(DENSE - 1);
    u[DENSE] = u[DENSE - 1];
    shape_columns(u, DENSE + 1, &dense_columns[0][0][0], DENSE + 1);
}

/* Two doubles side by side (SSE2's width, which every x86-64 has; elsewhere the compiler
 * splits them): each operation acts on each lane alone, as on a double. */
typedef double Pair __attribute__((vector_size(16)));

static inline Pair
pair_sqrt(Pair x)
{
#ifdef __SSE2__
    return (Pair)_mm_sqrt_pd((__m128d)x);
#else
    return (Pair){sqrt(x[0]), sqrt(x[1])};
#endif
}

/* The four quantities of planner.blend._shape_at (curvature, normal third, |p3|, |p4|) at
 * the points j < n (n even: they go in pairs) of the curve whose derivative control
 * points are d1 (7, 3), d2 (6, 3), d3 (5, 3), d4 (4, 3), basis i of order ``order`` at
 * point j being columns[(7 order + i) stride + j], into values[q][j]. Each lane is the
 * scalar code's operations on its point. The powers of s1 are products (numpy's pow
 * rounds s1^3 and s1^4 once, these twice: the same to rounding, and pow took a third of
 * the time). */
static void
shape_block(const double derivs[4][7][3], const double *columns, int stride, int n,
            double *const values[4])
{
    for (int j = 0; j < n; j += 2) {
        Pair d[4][3];
        for (int order = 0; order < 4; order++)
            for (int c = 0; c < 3; c++) {
                Pair sum = {0.0, 0.0};
                for (int i = 0; i <= 6 - order; i++) {
                    Pair basis;
                    memcpy(&basis, columns + (7 * order + i) * stride + j, sizeof(basis));
                    sum += basis * derivs[order][i][c];
                }
                d[order][c] = sum;
            }
#define DOT(x, y) ((x)[0] * (y)[0] + (x)[1] * (y)[1] + (x)[2] * (y)[2])
        Pair s1 = pair_sqrt(DOT(d[0], d[0]));
        Pair s2 = DOT(d[0], d[1]) / s1;
        Pair s1_2 = s1 * s1;
        Pair s3 = (DOT(d[1], d[1]) + DOT(d[0], d[2]) - s2 * s2) / s1;
        Pair s1_3 = s1_2 * s1;
        Pair s4 = (3.0 * DOT(d[1], d[2]) + DOT(d[0], d[3]) - 3.0 * s2 * s3) / s1;
        Pair s1_4 = s1_2 * s1_2;
        Pair p1[3], p2[3], p3[3], p4[3], third[3];
        for (int c = 0; c < 3; c++) {
            p1[c] = d[0][c] / s1;
            p2[c] = (d[1][c] - p1[c] * s2) / s1_2;
            p3[c] = (d[2][c] - 3.0 * p2[c] * s1 * s2 - p1[c] * s3) / s1_3;
            p4[c] = (d[3][c] - 6.0 * p3[c] * s1_2 * s2 -
                     p2[c] * (4.0 * s1 * s3 + 3.0 * s2 * s2) - p1[c] * s4) / s1_4;
        }
        Pair along = DOT(p3, p1);
        for (int c = 0; c < 3; c++)
            third[c] = p3[c] - along * p1[c];
        Pair out[4] = {pair_sqrt(DOT(p2, p2)), pair_sqrt(DOT(third, third)),
                       pair_sqrt(DOT(p3, p3)), pair_sqrt(DOT(p4, p4))};
#undef DOT
        for (int q = 0; q < 4; q++)
            memcpy(values[q] + j, &out[q], sizeof(out[q]));
    }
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
    static double values[4][DENSE + 1]; /* under the interpreter lock: one call at a time */
    double *const dense_out[4] = {values[0], values[1], values[2], values[3]};
    shape_block(derivs, &dense_columns[0][0][0], DENSE + 1, DENSE + 1, dense_out);
    for (int i = 0; i < DENSE; i++)
        for (int k = 0; k < 4; k++)
            take_larger(values[k][i], i, &best[k], &at[k]);
    for (int k = 0; k < 4; k++) {
        int below = at[k] - 1 < 0 ? 0 : at[k] - 1;
        int above = at[k] + 1 > DENSE - 1 ? DENSE - 1 : at[k] + 1;
        lo[k] = (double)below / (double)(DENSE - 1);
        hi[k] = (double)above / (double)(DENSE - 1);
    }
    /* The finer grids: quantity k's 33 points are points 33 k .. 33 k + 32 of one batch,
     * evaluated together (all four quantities at each; quantity k read at its own). */
    enum { BATCH = 4 * FINE };
    static double columns[4][7][BATCH], fine[4][BATCH], grid[BATCH];
    for (int round = 0; round < 2; round++) {
        for (int k = 0; k < 4; k++)
            for (int i = 0; i < FINE; i++)
                grid[FINE * k + i] = lo[k] + (hi[k] - lo[k]) * ((double)i / (double)(FINE - 1));
        shape_columns(grid, BATCH, &columns[0][0][0], BATCH);
        double *const fine_out[4] = {fine[0], fine[1], fine[2], fine[3]};
        shape_block(derivs, &columns[0][0][0], BATCH, BATCH, fine_out);
        for (int k = 0; k < 4; k++) {
            double top = -INFINITY, centre = lo[k];
            int where = 0;
            for (int i = 0; i < FINE; i++) {
                take_larger(fine[k][FINE * k + i], i, &top, &where);
                if (where == i)
                    centre = grid[FINE * k + i];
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

/* ------------------------------------------------------------------ fit_windows */

/* np.maximum: a NaN wins */
static double
maximum(double a, double b)
{
    return (a >= b || isnan(a)) ? a : b;
}

/* What every window of one fit_windows call shares: the plane's axes, the centre line's
 * point (the ``centre`` variant) and planner.arcfit's bounds. */
typedef struct {
    int p, q, n, has_centre;
    double centre_p, centre_q, max_turn, max_sweep, max_radius;
} FitSpec;

enum { FIT_OUTPUTS = 6 };

/* planner.arcfit._Fits for one window: vertices start .. start + size of points (m, 3),
 * an index past the last point taken as the last (numpy's clipping); ``scratch`` holds
 * 5 (size + 1) doubles. out: deviation (inf where no arc), residual, sweep, radius, cx,
 * cy. The sums run along this window's own vertices, in order. */
static void
fit_window(const double *points, Py_ssize_t m, Py_ssize_t start, Py_ssize_t size,
           const FitSpec *spec, double *scratch, double out[FIT_OUTPUTS])
{
    Py_ssize_t w = size + 1;
    double *px = scratch, *py = px + w, *pn = py + w, *d = pn + w, *step = d + w;
    for (Py_ssize_t j = 0; j <= size; j++) {
        Py_ssize_t i = start + j < m - 1 ? start + j : m - 1;
        px[j] = points[3 * i + spec->p];
        py[j] = points[3 * i + spec->q];
        pn[j] = points[3 * i + spec->n];
    }
    double ap = px[0], aq = py[0], an = pn[0], bp = px[size], bq = py[size], bn = pn[size];
    double mx = 0.5 * (ap + bp), my = 0.5 * (aq + bq);
    double ex = bp - ap, ey = bq - aq;
    double half2 = 0.25 * (ex * ex + ey * ey); /* |a - m|^2 */
    double span = sqrt(4.0 * half2);
    double ux = -ey / span, uy = ex / span;
    double t;
    if (spec->has_centre) {
        /* c = m + t u on the line a + s w (w = centre - a) */
        double wx = spec->centre_p - ap, wy = spec->centre_q - aq;
        double cross = ux * wy - uy * wx;
        t = -((mx - ap) * wy - (my - aq) * wx) / cross;
        if (!(fabs(cross) > 1e-12 * hypot(wx, wy)))
            t = NAN;
    }
    else {
        /* least squares in t on the bisector, then one Gauss-Newton step */
        double num = 0.0, den = 0.0;
        for (Py_ssize_t j = 0; j <= size; j++) {
            double x = px[j] - mx, y = py[j] - my;
            double g = 2.0 * (x * ux + y * uy);
            num += g * (x * x + y * y - half2);
            den += g * g;
        }
        t = num / den;
        double tux = t * ux, tuy = t * uy, r = sqrt(half2 + t * t), tr = t / r;
        double dd = 0.0, dr = 0.0;
        for (Py_ssize_t j = 0; j <= size; j++) {
            double dx = (px[j] - mx) - tux, dy = (py[j] - my) - tuy;
            double dj = hypot(dx, dy);
            double df = -(dx * ux + dy * uy) / dj - tr;
            dd += df * df;
            dr += df * (dj - r);
        }
        t = t - (dd > 0.0 ? dr / dd : 0.0);
    }
    double r = sqrt(half2 + t * t);
    double cx = mx + t * ux, cy = my + t * uy;
    double before = 0.0;
    for (Py_ssize_t j = 0; j <= size; j++) {
        double dx = px[j] - cx, dy = py[j] - cy;
        double angle = atan2(dy, dx);
        d[j] = hypot(dx, dy);
        if (j > 0)
            step[j] = remainder_floor(angle - before + M_PI, 2.0 * M_PI) - M_PI;
        before = angle;
    }
    double sign = size >= 1 && step[1] > 0.0 ? 1.0 : -1.0;
    double sweep = 0.0;
    int one_way = 1;
    for (Py_ssize_t j = 1; j <= size; j++) {
        double turn = step[j] * sign;
        one_way = one_way && turn > 0.0 && turn <= spec->max_turn;
        sweep += step[j];
    }
    /* Both maxima start at 0, as numpy's take the zeros beyond a shorter window's end
     * (and the ends' eps): the deviation the same wherever the window is ok (every
     * chord's bound is positive there), the residual always. */
    double cumulative = 0.0, before_eps = 0.0, residual = 0.0, deviation = 0.0;
    for (Py_ssize_t j = 0; j <= size; j++) {
        if (j > 0)
            cumulative += step[j];
        double share = cumulative / sweep;
        double normal = pn[j] - (an * (1.0 - share) + bn * share);
        /* the ends lie on the arc by construction */
        double eps = j == 0 || j == size ? 0.0 : hypot(d[j] - r, normal);
        residual = maximum(residual, eps);
        if (j > 0) {
            double h = 0.5 * (step[j] * sign);
            double chord = r * (1.0 - cos(h)) + r * pow(h, 3.0) / 12.0 +
                           maximum(before_eps, eps);
            deviation = maximum(deviation, chord);
        }
        before_eps = eps;
    }
    int ok = half2 > 0.0 && isfinite(t) && r < spec->max_radius && one_way &&
             fabs(sweep) <= spec->max_sweep && isfinite(deviation);
    out[0] = ok ? deviation : INFINITY;
    out[1] = residual;
    out[2] = sweep;
    out[3] = r;
    out[4] = cx;
    out[5] = cy;
}

static int
axis_arg(PyObject *obj, int *axis)
{
    long value = PyLong_AsLong(obj);
    if (value == -1 && PyErr_Occurred())
        return -1;
    if (value < 0 || value > 2) {
        PyErr_SetString(PyExc_ValueError, "a plane's axes are 0, 1 or 2");
        return -1;
    }
    *axis = (int)value;
    return 0;
}

/* A plane's axes p, q, n and the ``centre`` (cp, cq) or None at args[0..3] into spec. */
static int
read_plane(PyObject *const *args, FitSpec *spec)
{
    if (axis_arg(args[0], &spec->p) < 0 || axis_arg(args[1], &spec->q) < 0 ||
        axis_arg(args[2], &spec->n) < 0)
        return -1;
    spec->has_centre = args[3] != Py_None;
    if (spec->has_centre) {
        double centre[2];
        if (tuple_floats(args[3], centre, 2) < 0)
            return -1;
        spec->centre_p = centre[0];
        spec->centre_q = centre[1];
    }
    return 0;
}

PyDoc_STRVAR(fit_windows_doc,
"fit_windows(points, starts, sizes, p, q, n, centre, max_turn, max_sweep, max_radius,\n"
"            out) -> None\n\n"
"planner.arcfit._Fits: the arc through each window k of vertices\n"
"points[starts[k]:starts[k] + sizes[k] + 1] in the plane of axes p, q (normal n), its\n"
"centre on the bisector of the window's ends, or with ``centre`` (cp, cq) on the line\n"
"through the first vertex and that in-plane point. ``points`` (m, 3) float64, ``starts``\n"
"and ``sizes`` (K,) int64, ``out`` (6, K) float64, written: the deviation bound (inf\n"
"where no arc goes round one way within max_turn per chord, max_sweep and\n"
"max_radius), the largest vertex residual, the signed sweep, the radius and the\n"
"centre's p and q; NaN and inf flow through as in numpy. A window past the last vertex\n"
"repeats it (numpy's clipped index). Each window is fitted over its own vertices alone,\n"
"its sums in order; numpy sums over the longest window's width (pairwise) and its\n"
"arctan2 and power may round otherwise, so the two agree to rounding, not bit for bit.");

static PyObject *
fit_windows(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 11) {
        PyErr_SetString(PyExc_TypeError, "fit_windows(points, starts, sizes, p, q, n, centre, "
                                         "max_turn, max_sweep, max_radius, out)");
        return NULL;
    }
    FitSpec spec = {0};
    double bounds[3];
    if (read_plane(args + 3, &spec) < 0 || floats(args + 7, 3, 3, bounds, "") < 0)
        return NULL;
    spec.max_turn = bounds[0];
    spec.max_sweep = bounds[1];
    spec.max_radius = bounds[2];
    Py_buffer views[4];
    const char *formats[4] = {"d", "lq", "lq", "d"};
    const char *names[4] = {"points", "starts", "sizes", "out"};
    const int slots[4] = {0, 1, 2, 10};
    for (int k = 0; k < 4; k++) {
        if (get_buffer(args[slots[k]], &views[k], formats[k], 8, k == 3, names[k]) < 0) {
            while (k-- > 0)
                PyBuffer_Release(&views[k]);
            return NULL;
        }
    }
    const double *points = views[0].buf;
    const int64_t *starts = views[1].buf, *sizes = views[2].buf;
    double *out = views[3].buf;
    Py_ssize_t m = items(&views[0]) / 3, count = items(&views[1]);
    Py_ssize_t widest = 0;
    const char *error = NULL;
    if (items(&views[0]) != 3 * m)
        error = "points: (m, 3)";
    else if (items(&views[2]) != count)
        error = "starts and sizes: one size for each start";
    else if (items(&views[3]) != FIT_OUTPUTS * count)
        error = "out: (6, K) for K windows";
    for (Py_ssize_t k = 0; k < count && error == NULL; k++) {
        if (starts[k] < 0 || starts[k] >= m)
            error = "starts: vertex indices of points";
        else if (sizes[k] < 0)
            error = "sizes: chords, at least 0";
        else if (sizes[k] > widest)
            widest = (Py_ssize_t)sizes[k];
    }
    double *scratch = NULL;
    PyObject *result = NULL;
    if (error != NULL) {
        PyErr_SetString(PyExc_ValueError, error);
        goto done;
    }
    scratch = PyMem_Malloc(5 * (widest + 1) * sizeof(double));
    if (scratch == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    for (Py_ssize_t k = 0; k < count; k++) {
        double one[FIT_OUTPUTS];
        fit_window(points, m, (Py_ssize_t)starts[k], (Py_ssize_t)sizes[k], &spec, scratch, one);
        for (int i = 0; i < FIT_OUTPUTS; i++)
            out[i * count + k] = one[i];
    }
    result = Py_NewRef(Py_None);
done:
    PyMem_Free(scratch);
    for (int k = 0; k < 4; k++)
        PyBuffer_Release(&views[k]);
    return result;
}

/* planner.arcfit._Runs._longest_in with the kernel's windows: the doubling, the search
 * between the longest fitting size and the next failing one, and the ends tried beyond,
 * with the same sizes and stops. Each window's fit is its own (fit_window), so fitting
 * only the windows the search reads gives the Python search's floats and choices. */
typedef struct {
    const double *points;
    Py_ssize_t m, start;
    const FitSpec *spec;
    double *scratch;
} Search;

static void
search_fit(const Search *s, Py_ssize_t size, double out[FIT_OUTPUTS])
{
    fit_window(s->points, s->m, s->start, size, s->spec, s->scratch, out);
}

PyDoc_STRVAR(longest_in_doc,
"longest_in(points, start, top, p, q, n, centre, budget, max_turn, max_sweep,\n"
"           max_radius, min_chords, hard, long, beyond) -> (chords, deviation, residual,\n"
"           sweep, radius, cx, cy) or None\n\n"
"planner.arcfit._Runs._longest_in: the longest run of at most ``top`` chords from vertex\n"
"``start`` of points (m, 3) float64 whose arc (fit_windows) lies within ``budget``.");

static PyObject *
longest_in(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 15) {
        PyErr_SetString(PyExc_TypeError, "longest_in(points, start, top, p, q, n, centre, "
                        "budget, max_turn, max_sweep, max_radius, min_chords, hard, long, "
                        "beyond)");
        return NULL;
    }
    FitSpec spec = {0};
    Py_ssize_t start = PyLong_AsSsize_t(args[1]), top = PyLong_AsSsize_t(args[2]);
    if ((start == -1 || top == -1) && PyErr_Occurred())
        return NULL;
    double f[8];
    if (read_plane(args + 3, &spec) < 0 || floats(args + 7, 8, 8, f, "") < 0)
        return NULL;
    double budget = f[0], hard = f[5];
    spec.max_turn = f[1];
    spec.max_sweep = f[2];
    spec.max_radius = f[3];
    Py_ssize_t min_chords = (Py_ssize_t)f[4], long_run = (Py_ssize_t)f[6],
               beyond = (Py_ssize_t)f[7];
    Py_buffer view;
    if (get_buffer(args[0], &view, "d", 8, 0, "points") < 0)
        return NULL;
    Py_ssize_t m = items(&view) / 3;
    if (items(&view) != 3 * m || start < 0 || top < min_chords || min_chords < 1 ||
        start + top >= m) {
        PyBuffer_Release(&view);
        PyErr_SetString(PyExc_ValueError, "longest_in: points (m, 3), and start + top < m");
        return NULL;
    }
    double *scratch = PyMem_Malloc(5 * (top + 1) * sizeof(double));
    if (scratch == NULL) {
        PyBuffer_Release(&view);
        return PyErr_NoMemory();
    }
    Search search = {view.buf, m, start, &spec, scratch};
    double fit[FIT_OUTPUTS], good_fit[FIT_OUTPUTS] = {0};
    Py_ssize_t sizes[64], count = 0;
    sizes[count++] = min_chords;
    while (sizes[count - 1] < top && count < 64)
        sizes[count] = 2 * sizes[count - 1] < top ? 2 * sizes[count - 1] : top, count++;
    Py_ssize_t good = -1, bad = -1, misses = 0;
    /* the doubling: once a size is clearly off, or twice past a fit, longer ones fail too */
    for (Py_ssize_t k = 0; k < count; k++) {
        search_fit(&search, sizes[k], fit);
        double dev = fit[0];
        if (dev <= budget) {
            good = sizes[k];
            memcpy(good_fit, fit, sizeof(fit));
            bad = -1;
            misses = 0;
            continue;
        }
        if (bad < 0)
            bad = sizes[k];
        misses++;
        if ((isfinite(dev) && dev > hard * budget) || (good >= 0 && misses >= 2))
            break;
    }
    PyObject *result = NULL;
    if (good < 0) {
        result = Py_NewRef(Py_None);
        goto done;
    }
    /* between the longest fitting size and the next failing one, 16 sizes at a time
     * (np.unique(np.linspace(lo + 1, hi - 1, 16).astype(int)) where more lie between) */
    Py_ssize_t lo = good, hi = bad > good ? bad : -1;
    while (hi >= 0 && hi - lo > 1) {
        Py_ssize_t between[16], n = 0;
        if (hi - lo - 1 <= 16) {
            for (Py_ssize_t v = lo + 1; v < hi; v++)
                between[n++] = v;
        }
        else {
            double first = (double)(lo + 1), last = (double)(hi - 1);
            double step = (last - first) / 15.0;
            for (int i = 0; i < 16; i++) {
                Py_ssize_t v = (Py_ssize_t)(i == 15 ? last : (double)i * step + first);
                if (n == 0 || v != between[n - 1])
                    between[n++] = v;
            }
        }
        Py_ssize_t passing = -1;
        double passing_fit[FIT_OUTPUTS] = {0};
        for (Py_ssize_t k = 0; k < n; k++) {
            search_fit(&search, between[k], fit);
            if (fit[0] <= budget) {
                passing = k;
                memcpy(passing_fit, fit, sizeof(fit));
            }
        }
        if (passing < 0) {
            hi = between[0];
            continue;
        }
        lo = good = between[passing];
        memcpy(good_fit, passing_fit, sizeof(fit));
        if (passing + 1 < n)
            hi = between[passing + 1];
    }
    /* one noisy vertex can end a long run early: the next few ends too */
    if (lo >= long_run && lo + 2 <= top) {
        Py_ssize_t end = lo + beyond < top ? lo + beyond : top;
        for (Py_ssize_t v = lo + 2; v <= end; v++) {
            search_fit(&search, v, fit);
            if (fit[0] <= budget) {
                good = v;
                memcpy(good_fit, fit, sizeof(fit));
            }
        }
    }
    result = Py_BuildValue("(ndddddd)", good, good_fit[0], good_fit[1], good_fit[2],
                           good_fit[3], good_fit[4], good_fit[5]);
done:
    PyMem_Free(scratch);
    PyBuffer_Release(&view);
    return result;
}

/* ------------------------------------------------------------------ feed changes */

/* planner.transition for order 3 (the smooth family's _SnapLimited model): reach, the
 * peak-feed solve and a profile's duration. Scalar arithmetic in Python's order, with
 * Python's float power (pow) and math.sqrt / math.cbrt (sqrt, cbrt): the very floats of
 * the Python code, which the tests check bit for bit. Where Python raises (bad input, an
 * infeasible block) these return None and the caller runs the Python code, which raises. */

static double feasibility_tol = 1e-12, boundary_ulps = 4.0 * 0x1p-52;
static int max_iter = 200;

typedef struct {
    double A, J, S, c, jerk_accel, dv_jerk, dv_accel, rise_accel;
} Snap;

static void
snap_model(Snap *m, double A, double J, double S)
{
    m->A = A;
    m->J = J;
    m->S = S;
    double c = J / S;
    m->c = c;
    double jerk_accel = J * c;
    m->jerk_accel = jerk_accel;
    if (jerk_accel < A) {
        m->rise_accel = A / J + c;
        m->dv_jerk = 2.0 * jerk_accel * c;
    }
    else {
        m->rise_accel = 2.0 * sqrt(A / S);
        m->dv_jerk = INFINITY;
    }
    m->dv_accel = A * m->rise_accel;
}

static double
snap_time(const Snap *m, double dv)
{
    if (dv >= m->dv_accel)
        return dv / m->A + m->rise_accel;
    if (dv >= m->dv_jerk) {
        double c = m->c;
        return c + sqrt(c * c + 4.0 * dv / m->J);
    }
    return 4.0 * cbrt(dv / (2.0 * m->S));
}

static void
snap_time_slope(const Snap *m, double dv, double *T, double *slope)
{
    if (dv >= m->dv_accel) {
        *T = dv / m->A + m->rise_accel;
        *slope = 1.0 / m->A;
        return;
    }
    if (dv >= m->dv_jerk) {
        double c = m->c;
        double r = sqrt(c * c + 4.0 * dv / m->J);
        *T = c + r;
        *slope = 2.0 / (m->J * r);
        return;
    }
    *T = 4.0 * cbrt(dv / (2.0 * m->S));
    *slope = dv > 0.0 ? *T / (3.0 * dv) : INFINITY;
}

static double
change_distance(const Snap *m, double v_low, double dv)
{
    return (v_low + 0.5 * dv) * snap_time(m, dv);
}

/* Python's min(a, b) and max(a, b): the first unless the second is strictly beyond it */
static double
py_min(double a, double b)
{
    return b < a ? b : a;
}

static double
py_max(double a, double b)
{
    return b > a ? b : a;
}

typedef void (*Slope)(const void *context, double x, double *f, double *df);

/* transition._solve_increasing */
static double
solve_increasing(Slope fun, const void *context, double lo, double hi, double goal)
{
    double x = hi;
    double step_before = hi - lo, step = hi - lo;
    double tol_f = 4e-16 * goal;
    for (int i = 0; i < max_iter; i++) {
        double f, df, xn = 0.0;
        fun(context, x, &f, &df);
        f -= goal;
        if (f > 0.0)
            hi = x;
        else if (f < 0.0)
            lo = x;
        if (-tol_f <= f && f <= tol_f)
            return x;
        int newton = 0;
        if (0.0 < df && df < INFINITY) {
            xn = x - f / df;
            newton = lo < xn && xn < hi && fabs(xn - x) < 0.5 * fabs(step_before);
        }
        if (!newton)
            xn = 0.5 * (lo + hi);
        step_before = step;
        step = xn - x;
        if (newton && fabs(step) <= 1e-8 * fabs(xn))
            return xn;
        if (hi - lo <= 1e-15 * hi)
            return xn;
        x = xn;
    }
    return x;
}

typedef struct {
    const Snap *m;
    double v0, v_high, gap;
} Rise;

static void
rise_slope(const void *context, double w, double *f, double *df)
{
    /* reach_excess's distance_slope, in w = cbrt(dv) */
    const Rise *r = context;
    double dv = w * w * w;
    double T, dT;
    snap_time_slope(r->m, dv, &T, &dT);
    *f = (r->v0 + 0.5 * dv) * T;
    *df = (0.5 * T + (r->v0 + 0.5 * dv) * dT) * 3.0 * w * w;
}

/* transition.reach_excess, order 3 */
static double
reach_excess(const Snap *m, double length, double v0, double dv_max)
{
    double A = m->A, dv_accel = m->dv_accel;
    if (dv_accel < dv_max && change_distance(m, v0, dv_accel) <= length) {
        double rise = m->rise_accel;
        double b = v0 / A + 0.5 * rise;
        double c = length - v0 * rise;
        if (c <= 0.0)
            return 0.0;
        return 2.0 * c / (b + sqrt(b * b + 2.0 * c / A));
    }
    double lo = 0.0, hi = py_min(dv_max, dv_accel), b = m->dv_jerk;
    if (lo < b && b < hi) {
        if (change_distance(m, v0, b) <= length)
            lo = b;
        else
            hi = b;
    }
    Rise rise = {m, v0, 0.0, 0.0};
    return pow(solve_increasing(rise_slope, &rise, cbrt(lo), cbrt(hi), length), 3.0);
}

/* transition.reach */
static double
reach(const Snap *m, double length, double v0, double vmax)
{
    double dv_max = vmax - v0;
    if (dv_max <= 0.0)
        return vmax;
    if (change_distance(m, v0, dv_max) <= length)
        return vmax;
    if (length <= 0.0)
        return v0;
    return v0 + reach_excess(m, length, v0, dv_max);
}

/* transition.accel_reached_excess */
static double
accel_reached_excess(double A, double rise, double length, double v_high, double v_low)
{
    double gap = v_high - v_low;
    double d0 = (v_high - 0.5 * gap) * (gap / A + rise) + v_high * rise;
    double c = length - d0;
    if (c <= 0.0)
        return 0.0;
    double b = 2.0 * v_high / A + rise;
    return 2.0 * c / (b + sqrt(b * b + 4.0 * c / A));
}

static double
peak_distance(const Rise *r, double x)
{
    return (r->v_high + 0.5 * x) * snap_time(r->m, x) +
           (r->v_high + 0.5 * (x - r->gap)) * snap_time(r->m, x + r->gap);
}

static void
peak_slope(const void *context, double w, double *f, double *df)
{
    /* peak_excess's distance_slope, in w = x^(1/3) */
    const Rise *r = context;
    double x = pow(w, 3.0);
    double t1, d1, t2, d2;
    snap_time_slope(r->m, x, &t1, &d1);
    snap_time_slope(r->m, x + r->gap, &t2, &d2);
    double m1 = r->v_high + 0.5 * x;
    double m2 = m1 - 0.5 * r->gap;
    *f = m1 * t1 + m2 * t2;
    *df = (0.5 * (t1 + t2) + m1 * d1 + m2 * d2) * 3.0 * libm_pow(w, 2.0);
}

/* transition.peak_excess, order 3 */
static double
peak_excess(const Snap *m, double length, double v_high, double v_low, double x_max)
{
    Rise r = {m, 0.0, v_high, v_high - v_low};
    double gap = r.gap, dv_accel = m->dv_accel;
    double lo = 0.0, hi = x_max;
    if (dv_accel < x_max) {
        if (peak_distance(&r, dv_accel) <= length)
            return accel_reached_excess(m->A, m->rise_accel, length, v_high, v_low);
        hi = dv_accel;
    }
    double bounds[3] = {dv_accel - gap, m->dv_jerk, m->dv_jerk - gap};
    for (int i = 1; i < 3; i++)  /* sorted(): three values, none NaN */
        for (int k = i; k > 0 && bounds[k] < bounds[k - 1]; k--) {
            double t = bounds[k];
            bounds[k] = bounds[k - 1];
            bounds[k - 1] = t;
        }
    for (int i = 0; i < 3; i++) {
        double b = bounds[i];
        if (lo < b && b < hi) {
            if (peak_distance(&r, b) <= length)
                lo = b;
            else {
                hi = b;
                break;
            }
        }
    }
    double root = 1.0 / 3.0;
    return pow(solve_increasing(peak_slope, &r, pow(lo, root), pow(hi, root), length), 3.0);
}

/* smooth._rest_peak and its three closed forms */
static double
rest_peak(const Snap *m, double length)
{
    double dv = m->dv_accel;
    if (length >= dv * snap_time(m, dv))
        return accel_reached_excess(m->A, m->rise_accel, length, 0.0, 0.0);
    dv = m->dv_jerk;
    if (length >= dv * snap_time(m, dv)) {
        double c = m->c;
        double mm = 0.5 * length / m->J;
        double w = cbrt(pow(c, 3.0) / 27.0 + 0.5 * mm +
                        sqrt(pow(c, 3.0) * mm / 27.0 + 0.25 * mm * mm));
        double x = c / 3.0 + w + c * c / (9.0 * w);
        x -= (x * x * (x - c) - mm) / (x * (3.0 * x - 2.0 * c));
        return m->J * (x - c) * x;
    }
    double t = sqrt(sqrt(length / (8.0 * m->S)));
    return 2.0 * m->S * pow(t, 3.0);
}

typedef struct {
    double v0, v1, peak, dv_rise, dv_fall, t_cruise;
    int feed_reached;
} Solved;

/* transition.check_inputs and transition._solve; 0 where Python raises */
static int
solve(const Snap *m, double length, double v0, double v1, double vmax, Solved *out)
{
    if (!(0.0 <= length && length < INFINITY) || !(0.0 <= v0 && v0 < INFINITY) ||
        !(0.0 <= v1 && v1 < INFINITY))
        return 0;
    double limits[4] = {vmax, m->A, m->J, m->S};
    for (int i = 0; i < 4; i++)
        if (!(0.0 < limits[i] && limits[i] < INFINITY))
            return 0;
    if (v0 > vmax) {
        if (v0 > vmax * (1.0 + 1e-12))
            return 0;
        v0 = vmax;
    }
    if (v1 > vmax) {
        if (v1 > vmax * (1.0 + 1e-12))
            return 0;
        v1 = vmax;
    }
    double v_high = v0 >= v1 ? v0 : v1, v_low = v0 >= v1 ? v1 : v0;
    double gap = v_high - v_low, x_max = vmax - v_high, x, t_cruise;
    int feed_reached;
    double d_full = (v_high + 0.5 * x_max) * snap_time(m, x_max) +
                    (v_low + 0.5 * (x_max + gap)) * snap_time(m, x_max + gap);
    if (d_full <= length) {
        x = x_max;
        t_cruise = (length - d_full) / vmax;
        feed_reached = 1;
    }
    else {
        t_cruise = 0.0;
        feed_reached = 0;
        double d_min = (v_low + 0.5 * gap) * snap_time(m, gap);
        double ulps = boundary_ulps * v_high;
        if (d_min >= length * (1.0 - feasibility_tol) ||
            (gap > 0.0 && (v_low + 0.5 * (gap + ulps)) * snap_time(m, gap + ulps) >=
                              length * (1.0 - feasibility_tol))) {
            double limit = length * (1.0 + feasibility_tol);
            if (d_min > limit) {
                double gap_lo = py_max(gap - ulps, 0.0);
                if ((v_low + 0.5 * gap_lo) * snap_time(m, gap_lo) > limit)
                    return 0; /* InfeasibleProfile */
            }
            gap = length > 0.0 ? reach_excess(m, length, v_low, vmax - v_low) : 0.0;
            x = 0.0;
        }
        else if (v_high == 0.0) {
            x = rest_peak(m, length);
        }
        else {
            x = peak_excess(m, length, v_high, v_low, x_max);
        }
    }
    out->v0 = v0;
    out->v1 = v1;
    out->peak = v_high + x;
    out->dv_rise = v0 >= v1 ? x : x + gap;
    out->dv_fall = v0 >= v1 ? x + gap : x;
    out->t_cruise = t_cruise;
    out->feed_reached = feed_reached;
    return 1;
}

/* _SnapLimited.phases' durations of one change, added to total in their order */
static double
add_phases(const Snap *m, double dv, double total)
{
    double c = m->c, ts, tj, ta;
    if (dv >= m->dv_accel) {
        if (m->jerk_accel < m->A) {
            ts = c;
            tj = m->A / m->J - c;
        }
        else {
            ts = sqrt(m->A / m->S);
            tj = 0.0;
        }
        ta = py_max(dv / m->A - m->rise_accel, 0.0);
    }
    else if (dv >= m->dv_jerk) {
        ts = c;
        tj = py_max(0.5 * (sqrt(c * c + 4.0 * dv / m->J) - 3.0 * c), 0.0);
        ta = 0.0;
    }
    else {
        ts = cbrt(dv / (2.0 * m->S));
        tj = 0.0;
        ta = 0.0;
    }
    double phases[7] = {ts, tj, ts, ta, ts, tj, ts};
    for (int i = 0; i < 7; i++)
        total += phases[i];
    return total;
}

/* transition.duration for the smooth family: the phases of the solved profile summed in
 * order into *out; 0 where the Python code raises (solve's checks, bad limits included) */
static int
profile_duration(double A, double J, double S, double length, double v0, double v1,
                 double vmax, double *out)
{
    Snap m;
    Solved s;
    snap_model(&m, A, J, S);
    if (!solve(&m, length, v0, v1, vmax, &s))
        return 0;
    double total = add_phases(&m, s.dv_rise, 0.0);
    total += s.t_cruise;
    *out = add_phases(&m, s.dv_fall, total);
    return 1;
}

static int
floats(PyObject *const *args, Py_ssize_t nargs, Py_ssize_t want, double *out,
       const char *usage)
{
    if (nargs != want) {
        PyErr_SetString(PyExc_TypeError, usage);
        return -1;
    }
    for (Py_ssize_t i = 0; i < want; i++) {
        out[i] = PyFloat_AsDouble(args[i]);
        if (out[i] == -1.0 && PyErr_Occurred())
            return -1;
    }
    return 0;
}

PyDoc_STRVAR(reach3_doc,
"reach3(A, J, S, length, v0, vmax) -> float\n\n"
"planner.transition.reach for the smooth family's model of limits A, J, S.");

static PyObject *
reach3(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    double f[6];
    if (floats(args, nargs, 6, f, "reach3(A, J, S, length, v0, vmax)") < 0)
        return NULL;
    Snap m;
    snap_model(&m, f[0], f[1], f[2]);
    return PyFloat_FromDouble(reach(&m, f[3], f[4], f[5]));
}

PyDoc_STRVAR(solve3_doc,
"solve3(A, J, S, length, v0, v1, vmax) -> (v0, v1, peak, dv_rise, dv_fall, t_cruise,\n"
"feed_reached) or None\n\n"
"planner.transition._solve for the smooth family; None where it raises.");

static PyObject *
solve3(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    double f[7];
    if (floats(args, nargs, 7, f, "solve3(A, J, S, length, v0, v1, vmax)") < 0)
        return NULL;
    Snap m;
    Solved s;
    snap_model(&m, f[0], f[1], f[2]);
    if (!solve(&m, f[3], f[4], f[5], f[6], &s))
        Py_RETURN_NONE;
    return Py_BuildValue("(ddddddO)", s.v0, s.v1, s.peak, s.dv_rise, s.dv_fall, s.t_cruise,
                         s.feed_reached ? Py_True : Py_False);
}

PyDoc_STRVAR(duration3_doc,
"duration3(A, J, S, length, v0, v1, vmax) -> float or None\n\n"
"planner.transition.duration for the smooth family (its phases summed in order); None\n"
"where it raises.");

static PyObject *
duration3(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    double f[7];
    if (floats(args, nargs, 7, f, "duration3(A, J, S, length, v0, v1, vmax)") < 0)
        return NULL;
    double duration;
    if (!profile_duration(f[0], f[1], f[2], f[3], f[4], f[5], f[6], &duration))
        Py_RETURN_NONE;
    return PyFloat_FromDouble(duration);
}

PyDoc_STRVAR(configure_doc,
"configure(feasibility_tol, boundary_ulps, max_iter)\n\n"
"The constants of planner.profile and planner.transition the solves use.");

static PyObject *
configure(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    double f[3];
    if (floats(args, nargs, 3, f, "configure(feasibility_tol, boundary_ulps, max_iter)") < 0)
        return NULL;
    feasibility_tol = f[0];
    boundary_ulps = f[1];
    max_iter = (int)f[2];
    Py_RETURN_NONE;
}

/* ------------------------------------------------------------------ CAM noise */

/* chord_deviation's distance of points[1 .. count) from the chord from points[0] to b */
static double
chord_far(const double *p, Py_ssize_t count, const double *b)
{
    double chord[3], L2 = 0.0;
    for (int k = 0; k < 3; k++)
        chord[k] = b[k] - p[k];
    for (int k = 0; k < 3; k++)
        L2 += chord[k] * chord[k];
    double far = 0.0;
    int nan = 0;
    for (Py_ssize_t i = 1; i < count; i++) {
        const double *x = p + 3 * i;
        double along = 0.0;
        for (int k = 0; k < 3; k++)
            along += (x[k] - p[k]) * chord[k];
        double u = L2 > 1e-18 ? clip(along / L2, 0.0, 1.0) : 0.0;
        double off2 = 0.0;
        for (int k = 0; k < 3; k++) {
            double off = x[k] - (p[k] + u * chord[k]);
            off2 += off * off;
        }
        if (isnan(off2))
            nan = 1;
        else if (off2 > far)
            far = off2;
    }
    if (L2 <= 1e-18)
        return INFINITY;
    return nan ? NAN : sqrt(far);
}

PyDoc_STRVAR(merge_lines_doc,
"merge_lines(starts, ends, tol, collinear, middle, max_share, max_merge) -> (bytes, bytes)\n\n"
"planner.blend._merged on a run of N lines of one feed, rapid flag and tolerance that\n"
"move X, Y, Z alone, each at least 1e-9 mm long, from ``starts`` to ``ends`` (N, 3): the\n"
"chains it merges them into, as the index of each chain's last line (int64, ascending,\n"
"the last N - 1) and its deviation (float64; 0 for a lone line). ``tol``: MERGE_SHARE of\n"
"the tolerance; ``collinear``, ``middle``, ``max_share``, ``max_merge``: _COLLINEAR,\n"
"_MIDDLE, MAX_SHARE and MAX_MERGE. The same tests in the same order, the very decisions\n"
"and deviations of _merged with chord_deviation.");

static PyObject *
merge_lines(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    double f[4];
    if (nargs != 7) {
        PyErr_SetString(PyExc_TypeError, "merge_lines(starts, ends, tol, collinear, middle, "
                        "max_share, max_merge)");
        return NULL;
    }
    if (floats(args + 2, 4, 4, f, "") < 0)
        return NULL;
    Py_ssize_t max_merge = PyLong_AsSsize_t(args[6]);
    if (max_merge == -1 && PyErr_Occurred())
        return NULL;
    if (max_merge < 1) {
        PyErr_SetString(PyExc_ValueError, "merge_lines: max_merge >= 1");
        return NULL;
    }
    double tol = f[0], collinear_turn = f[1], middle = f[2], max_share = f[3];
    Py_buffer sv, ev;
    if (get_buffer(args[0], &sv, "d", 8, 0, "starts") < 0)
        return NULL;
    if (get_buffer(args[1], &ev, "d", 8, 0, "ends") < 0) {
        PyBuffer_Release(&sv);
        return NULL;
    }
    Py_ssize_t n = items(&sv) / 3;
    PyObject *result = NULL;
    int64_t *last = NULL;
    double *deviation = NULL, *points = NULL;
    if (n < 1 || items(&sv) % 3 || items(&ev) != items(&sv)) {
        PyErr_SetString(PyExc_ValueError, "merge_lines: starts and ends are (N, 3), N >= 1");
        goto done;
    }
    const double (*start)[3] = (const double (*)[3])sv.buf, (*end)[3] = (const double (*)[3])ev.buf;
    last = PyMem_Malloc(sizeof(int64_t) * n);
    deviation = PyMem_Malloc(sizeof(double) * n);
    points = PyMem_Malloc(sizeof(double) * 3 * (max_merge + 2));
    if (last == NULL || deviation == NULL || points == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    Py_ssize_t chains = 0, count = 0, collinear = 0;
    double last_dir[3] = {0.0, 0.0, 0.0}, last_length = 0.0, far_kept = 0.0;
    for (Py_ssize_t i = 0; i < n; i++) {
        double d[3], direction[3], diff[3];
        for (int k = 0; k < 3; k++)
            d[k] = end[i][k] - start[i][k];
        double length = dot_norm(d);
        for (int k = 0; k < 3; k++) {
            direction[k] = d[k] / length;
            diff[k] = direction[k] - last_dir[k];
        }
        if (count && count <= max_merge) {
            double turn = dot_norm(diff);
            if ((collinear_turn < turn || count > 2 + collinear) &&
                turn * middle * max_share * py_min(last_length, length) < 2.0 * tol) {
                double far = chord_far(points, count, end[i]);
                if (far <= tol) {
                    memcpy(points + 3 * count, end[i], sizeof(double[3]));
                    count++;
                    collinear += turn <= collinear_turn;
                    memcpy(last_dir, direction, sizeof(last_dir));
                    last_length = length;
                    far_kept = far;
                    continue;
                }
            }
        }
        if (count) { /* the chain ends with the line before */
            last[chains] = i - 1;
            deviation[chains++] = far_kept;
        }
        memcpy(points, start[i], sizeof(double[3]));
        memcpy(points + 3, end[i], sizeof(double[3]));
        count = 2;
        collinear = 0;
        far_kept = 0.0;
        memcpy(last_dir, direction, sizeof(last_dir));
        last_length = length;
    }
    last[chains] = n - 1;
    deviation[chains++] = far_kept;
    result = Py_BuildValue("(y#y#)", (const char *)last, (Py_ssize_t)(sizeof(int64_t) * chains),
                           (const char *)deviation, (Py_ssize_t)(sizeof(double) * chains));
done:
    PyMem_Free(last);
    PyMem_Free(deviation);
    PyMem_Free(points);
    PyBuffer_Release(&sv);
    PyBuffer_Release(&ev);
    return result;
}

/* ------------------------------------------------------------------ corner caps */

/* numpy's minimum and maximum: a NaN on either side is the result */
static double
np_min(double a, double b)
{
    return isnan(a) || isnan(b) ? NAN : (a < b ? a : b);
}

static double
np_max(double a, double b)
{
    return isnan(a) || isnan(b) ? NAN : (a > b ? a : b);
}

/* planner.blend's line-shape table (the angle step between its columns; its length,
 * largest curvature, curvature rate, |p3| and |p4| rows) and the constants of a corner
 * between two lines, set once by line_shape_table: for planner.arcfit._corner_caps'
 * estimate and planner.blend._candidate's line corners (line_candidate). */
enum { SHAPE_LENGTH, SHAPE_KAPPA, SHAPE_RATE, SHAPE_M3, SHAPE_M4, SHAPE_ROWS };

static struct {
    double step, tangent_chord, n3_curve, middle, reversal, max_share, corner;
    double *rows[SHAPE_ROWS];
    Py_ssize_t n;
} ls;

/* Copies of ``count`` float64 rows of one length (at least 2) into ``rows`` (PyMem):
 * their length, or -1 with an exception set (and nothing allocated). */
static Py_ssize_t
copy_rows(PyObject *const *args, int count, double **rows, const char *who)
{
    Py_ssize_t n = -1;
    for (int k = 0; k < count; k++)
        rows[k] = NULL;
    for (int k = 0; k < count; k++) {
        Py_buffer view;
        if (get_buffer(args[k], &view, "d", 8, 0, "row") < 0)
            goto fail;
        Py_ssize_t m = items(&view);
        if ((n >= 0 && m != n) || m < 2) {
            PyBuffer_Release(&view);
            PyErr_Format(PyExc_ValueError, "%s: rows of one length, >= 2", who);
            goto fail;
        }
        n = m;
        rows[k] = PyMem_Malloc(sizeof(double) * m);
        if (rows[k] == NULL) {
            PyBuffer_Release(&view);
            PyErr_NoMemory();
            goto fail;
        }
        memcpy(rows[k], view.buf, sizeof(double) * m);
        PyBuffer_Release(&view);
    }
    return n;
fail:
    for (int k = 0; k < count; k++) {
        PyMem_Free(rows[k]);
        rows[k] = NULL;
    }
    return -1;
}

PyDoc_STRVAR(line_shape_table_doc,
"line_shape_table(step, lengths, kappa, rate, m3, m4, tangent_chord, n3_curve, middle,\n"
"                 reversal, max_share, corner)\n\n"
"planner.blend.line_shape's table rows (float64, of one length; the angle step between\n"
"columns), planner.junction's _TANGENT_CHORD and N3_CURVE, planner.blend's _MIDDLE,\n"
"_REVERSAL and MAX_SHARE and planner.arcfit's _CORNER, for corner_caps and\n"
"line_candidate.");

static PyObject *
line_shape_table(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 12) {
        PyErr_SetString(PyExc_TypeError, "line_shape_table(step, lengths, kappa, rate, m3, m4, "
                        "tangent_chord, n3_curve, middle, reversal, max_share, corner)");
        return NULL;
    }
    double f[7];
    PyObject *const scalars[7] = {args[0], args[6], args[7], args[8], args[9], args[10],
                                  args[11]};
    for (int i = 0; i < 7; i++) {
        f[i] = PyFloat_AsDouble(scalars[i]);
        if (f[i] == -1.0 && PyErr_Occurred())
            return NULL;
    }
    double *rows[SHAPE_ROWS];
    Py_ssize_t n = copy_rows(args + 1, SHAPE_ROWS, rows, "line_shape_table");
    if (n < 0)
        return NULL;
    for (int k = 0; k < SHAPE_ROWS; k++) {
        PyMem_Free(ls.rows[k]);
        ls.rows[k] = rows[k];
    }
    ls.n = n;
    ls.step = f[0];
    ls.tangent_chord = f[1];
    ls.n3_curve = f[2];
    ls.middle = f[3];
    ls.reversal = f[4];
    ls.max_share = f[5];
    ls.corner = f[6];
    Py_RETURN_NONE;
}

/* sqrt((x^2 + y^2) + z^2): numpy's norm along a row of three */
static double
row_norm(const double v[3])
{
    return sqrt((v[0] * v[0] + v[1] * v[1]) + v[2] * v[2]);
}

PyDoc_STRVAR(screen_doc,
"screen(points, p, q, n, limit) -> bytes\n\n"
"planner.arcfit._screen of the vertices ``points`` (N, 3), N > 4, in the plane of axes\n"
"p, q (normal n): N - 4 bytes, 1 where the window of 4 chords from that vertex passes.\n"
"numpy's formulas in their order (its sums and cumulative sums along a window run\n"
"first to last), with the C library's hypot and square root: the same floats.");

/* One window of planner.arcfit._screen: x, y the in-plane coordinates of its 5 vertices,
 * zn their normal coordinate, v the vertices themselves. */
static int
screen_window(const double (*v)[3], int p, int q, int n, double limit)
{
    enum { W = 5 };
    /* numpy's sums start from their first term */
    double x[W], y[W], z[W], mx = v[0][p], my = v[0][q];
    for (int j = 1; j < W; j++) {
        mx += v[j][p];
        my += v[j][q];
    }
    mx /= 5.0;
    my /= 5.0;
    for (int j = 0; j < W; j++) {
        x[j] = v[j][p] - mx;
        y[j] = v[j][q] - my;
        z[j] = x[j] * x[j] + y[j] * y[j];
    }
    double sxx = x[0] * x[0], sxy = x[0] * y[0], syy = y[0] * y[0], sxz = x[0] * z[0],
           syz = y[0] * z[0], zmean = z[0];
    for (int j = 1; j < W; j++) {
        sxx += x[j] * x[j];
        sxy += x[j] * y[j];
        syy += y[j] * y[j];
        sxz += x[j] * z[j];
        syz += y[j] * z[j];
        zmean += z[j];
    }
    zmean /= 5.0;
    double det = sxx * syy - sxy * sxy;
    double cx = 0.5 * (sxz * syy - syz * sxy) / det;
    double cy = 0.5 * (syz * sxx - sxz * sxy) / det;
    double r = sqrt(np_max(zmean + cx * cx + cy * cy, 0.0));
    double ex = x[W - 1] - x[0], ey = y[W - 1] - y[0];
    double length = hypot(ex, ey);
    double circle = fabs(hypot(x[0] - cx, y[0] - cy) - r);
    double line = fabs((x[0] - x[0]) * ey - (y[0] - y[0]) * ex);
    for (int j = 1; j < W; j++) {
        circle = np_max(circle, fabs(hypot(x[j] - cx, y[j] - cy) - r));
        line = np_max(line, fabs((x[j] - x[0]) * ey - (y[j] - y[0]) * ex));
    }
    line /= length;
    /* the normal coordinate against its share of the chords' length (in 3-D) */
    double along[W];
    along[0] = 0.0;
    for (int j = 0; j < W - 1; j++) {
        double d[3];
        for (int k = 0; k < 3; k++)
            d[k] = v[j + 1][k] - v[j][k];
        along[j + 1] = j == 0 ? row_norm(d) : along[j] + row_norm(d);
    }
    double normal = 0.0;
    for (int j = 0; j < W; j++) {
        double share = along[j] / along[W - 1];
        double off = fabs(v[j][n] - (v[0][n] * (1.0 - share) + v[W - 1][n] * share));
        normal = j == 0 ? off : np_max(normal, off);
    }
    /* np.fmin drops a NaN; np.nan_to_num reads one left as inf, and inf as the largest
     * float */
    double planar = isnan(circle) ? line : (isnan(line) ? circle : (circle < line ? circle : line));
    planar = isnan(planar) ? INFINITY : (planar == INFINITY ? DBL_MAX : planar);
    normal = isnan(normal) ? INFINITY : (normal == INFINITY ? DBL_MAX : normal);
    return planar <= limit && length > 0.0 && normal <= limit;
}

static PyObject *
screen(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 5) {
        PyErr_SetString(PyExc_TypeError, "screen(points, p, q, n, limit)");
        return NULL;
    }
    int axis[3];
    for (int k = 0; k < 3; k++) {
        long value = PyLong_AsLong(args[1 + k]);
        if (value == -1 && PyErr_Occurred())
            return NULL;
        if (value < 0 || value > 2) {
            PyErr_SetString(PyExc_ValueError, "screen: axes are 0, 1 or 2");
            return NULL;
        }
        axis[k] = (int)value;
    }
    double limit = PyFloat_AsDouble(args[4]);
    if (limit == -1.0 && PyErr_Occurred())
        return NULL;
    Py_buffer view;
    if (get_buffer(args[0], &view, "d", 8, 0, "points") < 0)
        return NULL;
    Py_ssize_t count = items(&view) / 3 - 4; /* windows */
    if (count < 1 || items(&view) % 3) {
        PyBuffer_Release(&view);
        PyErr_SetString(PyExc_ValueError, "screen: points are (N, 3), N > 4");
        return NULL;
    }
    PyObject *out = PyBytes_FromStringAndSize(NULL, count);
    if (out == NULL) {
        PyBuffer_Release(&view);
        return NULL;
    }
    const double (*v)[3] = (const double (*)[3])view.buf;
    char *passed = PyBytes_AS_STRING(out);
    for (Py_ssize_t i = 0; i < count; i++)
        passed[i] = (char)screen_window(v + i, axis[0], axis[1], axis[2], limit);
    PyBuffer_Release(&view);
    return out;
}

PyDoc_STRVAR(corner_caps_doc,
"corner_caps(points, feed, tol, A, J, S) -> bytes\n\n"
"planner.arcfit._corner_caps of the polyline ``points`` (N + 1, 3), N >= 2: the N - 1\n"
"float64 caps at its inner vertices, numpy's formulas in their order with the C\n"
"library's sines, roots and powers (which may round an ulp from numpy's own).");

static PyObject *
corner_caps(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 6) {
        PyErr_SetString(PyExc_TypeError, "corner_caps(points, feed, tol, A, J, S)");
        return NULL;
    }
    if (ls.rows[0] == NULL) {
        PyErr_SetString(PyExc_RuntimeError, "corner_caps: line_shape_table was not called");
        return NULL;
    }
    double f[5];
    if (floats(args + 1, 5, 5, f, "") < 0)
        return NULL;
    double feed = f[0], tol = f[1], A = f[2], J = f[3], S = f[4];
    Py_buffer view;
    if (get_buffer(args[0], &view, "d", 8, 0, "points") < 0)
        return NULL;
    Py_ssize_t n = items(&view) / 3 - 1; /* chords */
    if (n < 2 || items(&view) % 3) {
        PyBuffer_Release(&view);
        PyErr_SetString(PyExc_ValueError, "corner_caps: points are (N + 1, 3), N >= 2");
        return NULL;
    }
    const double (*v)[3] = (const double (*)[3])view.buf;
    PyObject *out = PyBytes_FromStringAndSize(NULL, sizeof(double) * (n - 1));
    if (out == NULL) {
        PyBuffer_Release(&view);
        return NULL;
    }
    double *caps = (double *)PyBytes_AS_STRING(out);
    double unit_before[3] = {0.0, 0.0, 0.0}, length_before = 0.0;
    for (Py_ssize_t c = 0; c < n; c++) {
        double chord[3], unit[3];
        for (int k = 0; k < 3; k++)
            chord[k] = v[c + 1][k] - v[c][k];
        double length = row_norm(chord);
        for (int k = 0; k < 3; k++)
            unit[k] = chord[k] / length;
        if (c > 0) {
            Py_ssize_t at = c - 1; /* the vertex between chords c - 1 and c */
            double step[3], across[3];
            for (int k = 0; k < 3; k++) {
                step[k] = unit[k] - unit_before[k];
                across[k] = v[c + 1][k] - v[c - 1][k];
            }
            double diff = row_norm(step);
            double turn = 2.0 * asin(np_min(0.5 * diff, 1.0));
            double x = turn / ls.step;
            /* astype(int): toward zero; a NaN (a chord of no length, which arc fitting
             * never hands over) reads the table's first column, not outside it */
            Py_ssize_t i = x >= 0.0 ? (x < (double)(ls.n - 2) ? (Py_ssize_t)x : ls.n - 2) : 0;
            double d = np_min(tol / (ls.middle * diff),
                              ls.max_share * np_min(length_before, length));
            double kk = np_max(ls.rows[SHAPE_KAPPA][i], ls.rows[SHAPE_KAPPA][i + 1]) / d;
            double p3 = np_max(ls.rows[SHAPE_M3][i], ls.rows[SHAPE_M3][i + 1]) / (d * d);
            double p4 = np_max(ls.rows[SHAPE_M4][i], ls.rows[SHAPE_M4][i + 1]) / pow(d, 3.0);
            double cap = np_min(np_min(np_min(sqrt(A / kk), cbrt(0.75 * J / p3)),
                                       pow(0.5 * S / p4, 0.25)), feed);
            if (!(diff > 0.0))
                cap = feed;
            if (diff >= ls.reversal || !isfinite(cap))
                cap = 0.0;
            double bend = 2.0 * sin(turn) / row_norm(across);
            double local = np_min(sqrt(A / bend), cbrt(J / (bend * bend)));
            caps[at] = (turn > ls.corner || cap >= 0.9 * local) ? feed : cap;
        }
        memcpy(unit_before, unit, sizeof(unit));
        length_before = length;
    }
    PyBuffer_Release(&view);
    return out;
}

PyDoc_STRVAR(chord_deviation_doc,
"chord_deviation(points, count, end) -> float\n\n"
"planner.blend._merged's test of a chain of lines: the largest distance of the inner\n"
"points points[1:count] ((n, 3) float64, C order) from the chord from points[0] to\n"
"``end`` (3 floats); inf for a chord of (nearly) zero length, NaN where a distance is.");

static PyObject *
chord_deviation(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 3) {
        PyErr_SetString(PyExc_TypeError, "chord_deviation(points, count, end)");
        return NULL;
    }
    Py_ssize_t count = PyLong_AsSsize_t(args[1]);
    if (count == -1 && PyErr_Occurred())
        return NULL;
    Py_buffer view, end_view;
    if (get_buffer(args[0], &view, "d", 8, 0, "points") < 0)
        return NULL;
    if (get_buffer(args[2], &end_view, "d", 8, 0, "end") < 0) {
        PyBuffer_Release(&view);
        return NULL;
    }
    if (count < 1 || 3 * count > items(&view) || items(&end_view) != 3) {
        PyBuffer_Release(&view);
        PyBuffer_Release(&end_view);
        PyErr_SetString(PyExc_ValueError, "chord_deviation: count beyond the points, or an "
                        "end that is not 3 floats");
        return NULL;
    }
    double far = chord_far(view.buf, count, end_view.buf);
    PyBuffer_Release(&view);
    PyBuffer_Release(&end_view);
    return PyFloat_FromDouble(far);
}

/* ------------------------------------------------------------------ trial runs */

/* planner.lookahead.rest_to_rest's queue (one backward and one forward pass over a few
 * runs, from rest to rest) and the sum of their profiles' durations, for the smooth
 * family: what planner.blend._local_time adds up, the very float. A run: its length, caps
 * (feed, accel, jerk, snap), junction limit, whether it is a run of NURBS pieces, and its
 * snap from rest to rest (negative: none). */

typedef struct {
    double length, feed, accel, jerk, snap, junction, rest_snap;
    int on_curve, valid;
    Snap model;
    double reach0, back, lowest;
} Trial;

static double
trial_reach(const Trial *u, double v)
{
    /* _Queue._reach: from rest (or -0.0) the reach kept from rest */
    if (v == 0.0)
        return u->reach0;
    return reach(&u->model, u->length, v, u->feed);
}

static double
trial_lowest(Trial *u)
{
    /* _Queue._lowest: golden section for the end feed where reach is lowest */
    if (u->lowest < 0.0) {
        double lo = 0.0, hi = u->feed;
        double g = 0.5 * (pow(5.0, 0.5) - 1.0);
        double a = hi - g * (hi - lo), b = lo + g * (hi - lo);
        double ra = trial_reach(u, a), rb = trial_reach(u, b);
        for (int i = 0; i < 90; i++) {
            if (ra <= rb) {
                hi = b;
                b = a;
                rb = ra;
                a = hi - g * (hi - lo);
                ra = trial_reach(u, a);
            }
            else {
                lo = a;
                a = b;
                ra = rb;
                b = lo + g * (hi - lo);
                rb = trial_reach(u, b);
            }
        }
        u->lowest = ra <= rb ? a : b;
    }
    return u->lowest;
}

static double
trial_back(Trial *u, double after)
{
    /* _Queue._back */
    if (u->on_curve)
        return py_min(u->junction, trial_reach(u, py_max(after, trial_lowest(u))));
    if (u->reach0 >= u->junction)
        return u->junction;
    return py_min(u->junction, py_max(u->reach0, trial_reach(u, after)));
}

static double
trial_end_feed(const Trial *u, double v_in, double limit)
{
    /* _Queue._end_feed */
    if (limit >= v_in || v_in <= trial_reach(u, limit))
        return py_min(limit, trial_reach(u, v_in));
    double lo = 0.0, hi = limit;
    while (hi - lo > 1e-13 * limit) {
        double mid = 0.5 * (lo + hi);
        if (change_distance(&u->model, mid, v_in - mid) <= u->length)
            lo = mid;
        else
            hi = mid;
    }
    return lo;
}

static int
valid_caps(const Trial *u)
{
    /* planner.reach's and transition.check_inputs' checks, else the Python code raises */
    double limits[4] = {u->feed, u->accel, u->jerk, u->snap};
    for (int i = 0; i < 4; i++)
        if (!(0.0 < limits[i] && limits[i] < INFINITY))
            return 0;
    return 0.0 <= u->length && u->length < INFINITY;
}

PyDoc_STRVAR(rest_to_rest3_doc,
"rest_to_rest3(runs) -> float or None\n\n"
"The sum of the smooth profiles' durations of planner.lookahead.rest_to_rest over\n"
"``runs``, each (length, feed, accel, jerk, snap, junction, on_curve, rest_snap or -1), in\n"
"one pass each way (fewer runs than the queue's batch); None where the Python code would\n"
"raise (bad caps, an infeasible profile).");

static int
read_trial(PyObject *tuple, Trial *u)
{
    double f[8];
    if (tuple_floats(tuple, f, 8) < 0)
        return -1;
    u->length = f[0];
    u->feed = f[1];
    u->accel = f[2];
    u->jerk = f[3];
    u->snap = f[4];
    u->junction = f[5];
    u->on_curve = f[6] != 0.0;
    u->rest_snap = f[7];
    u->lowest = -1.0;
    u->valid = valid_caps(u);
    if (u->valid) {
        snap_model(&u->model, u->accel, u->jerk, u->snap);
        u->reach0 = reach(&u->model, u->length, 0.0, u->feed);
    }
    return 0;
}

/* The durations summed, or 0 where a profile is infeasible (the Python code raises). */
static int
trial_time(Trial *units, Py_ssize_t n, double *total)
{
    double after = 0.0;
    for (Py_ssize_t i = n - 1; i >= 0; i--) {
        units[i].back = trial_back(&units[i], after);
        after = units[i].back;
    }
    double v_in = 0.0;
    *total = 0.0;
    for (Py_ssize_t i = 0; i < n; i++) {
        Trial *u = &units[i];
        double limit = i + 1 < n ? units[i + 1].back : 0.0;
        double v_out = trial_end_feed(u, v_in, limit);
        double snap = u->snap;
        if (u->rest_snap >= 0.0 && v_in == 0.0 && v_out == 0.0)
            snap = u->rest_snap;
        double duration;
        if (!profile_duration(u->accel, u->jerk, snap, u->length, v_in, v_out, u->feed,
                              &duration))
            return 0;
        *total += duration;
        v_in = v_out;
    }
    return 1;
}

static PyObject *
rest_to_rest3(PyObject *module, PyObject *arg)
{
    Py_ssize_t n = 0;
    Trial *units = read_records(arg, sizeof(Trial), (ReadRecord)read_trial,
                                "runs: a sequence", &n);
    if (units == NULL)
        return NULL;
    int valid = 1;
    for (Py_ssize_t i = 0; i < n; i++)
        valid = valid && units[i].valid;
    double total;
    int ok = valid && trial_time(units, n, &total);
    PyMem_Free(units);
    if (!ok)
        Py_RETURN_NONE;
    return PyFloat_FromDouble(total);
}

/* ------------------------------------------------------------------ trial runs */

/* planner.lookahead._units for the trial runs of corner blending (smooth family, no
 * exact stop, no axis limits, lines, arcs and blends that move neither a rotary axis nor
 * E): the grouping into runs, the junction limits (planner.junction's turn_and_bend,
 * run_kicks_fit, junction_feed, _highest_feed) and the envelope of blends
 * (lookahead._envelope), in their operations and order, the very floats; then
 * rest_to_rest3's passes. numpy's dot of two 3-vectors adds its products with fused
 * multiply-adds in order (OpenBLAS), so ``norm`` does: the tests check it bit for bit. */

typedef struct {
    double length, feed, accel, jerk, snap;
    int exact_stop, blend, line;
    double t0[3], t1[3], k0[3], k1[3], p0[3], p1[3];
} Move;

/* lookahead's and junction's constants (``trial_constants``) */
static struct {
    double tangent_chord, same_curvature, merge_share, practical_stop, envelope_feed,
        envelope_ratio, straight, share_a, share_j, kink_snap, n3_slope, n3_curve, n3_peak,
        min_length;
    Py_ssize_t batch;
    int set;
} tc;

/* The argument count of a function of the trial runs, and that trial_constants was
 * called: 0, or -1 with an exception set (``usage``: the call, its name first). */
static int
trial_call(Py_ssize_t nargs, Py_ssize_t want, const char *usage)
{
    if (nargs != want) {
        PyErr_SetString(PyExc_TypeError, usage);
        return -1;
    }
    if (!tc.set) {
        int name = (int)strcspn(usage, "(");
        PyErr_Format(PyExc_RuntimeError, "%.*s: trial_constants was not called", name, usage);
        return -1;
    }
    return 0;
}

PyDoc_STRVAR(trial_constants_doc,
"trial_constants(tangent_chord, same_curvature, merge_share, practical_stop,\n"
"                envelope_feed, envelope_ratio, straight, share_a, share_j, kink_snap,\n"
"                n3_slope, n3_curve, n3_peak, min_length, batch)\n\n"
"planner.junction's and planner.lookahead's constants that trial_runs uses.");

static PyObject *
trial_constants(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    double f[15];
    if (floats(args, nargs, 15, f, "trial_constants(tangent_chord, same_curvature, "
               "merge_share, practical_stop, envelope_feed, envelope_ratio, straight, "
               "share_a, share_j, kink_snap, n3_slope, n3_curve, n3_peak, min_length, "
               "batch)") < 0)
        return NULL;
    tc.tangent_chord = f[0];
    tc.same_curvature = f[1];
    tc.merge_share = f[2];
    tc.practical_stop = f[3];
    tc.envelope_feed = f[4];
    tc.envelope_ratio = f[5];
    tc.straight = f[6];
    tc.share_a = f[7];
    tc.share_j = f[8];
    tc.kink_snap = f[9];
    tc.n3_slope = f[10];
    tc.n3_curve = f[11];
    tc.n3_peak = f[12];
    tc.min_length = f[13];
    tc.batch = (Py_ssize_t)f[14];
    tc.set = 1;
    Py_RETURN_NONE;
}


static int
nonzero3(const double v[3])
{
    return v[0] != 0.0 || v[1] != 0.0 || v[2] != 0.0;
}

/* turn_and_bend(before, after): the turn and bend, zeroed where tangent and where the
 * curvature vectors are the same */
static void
turned(const Move *before, const Move *after, double turn[3], double bend[3])
{
    for (int c = 0; c < 3; c++)
        turn[c] = after->t0[c] - before->t1[c];
    if (dot_norm(turn) <= tc.tangent_chord)
        turn[0] = turn[1] = turn[2] = 0.0;
    bend[0] = bend[1] = bend[2] = 0.0;
    if (before->line && after->line)
        return;
    for (int c = 0; c < 3; c++)
        bend[c] = after->k0[c] - before->k1[c];
    if (dot_norm(bend) <= tc.same_curvature * py_max(dot_norm(after->k0), dot_norm(before->k1)))
        bend[0] = bend[1] = bend[2] = 0.0;
}

/* jump_of_third(before, after) */
static void
third_jump(const Move *before, const Move *after, double jump[3])
{
    for (int c = 0; c < 3; c++)
        jump[c] = before->line && after->line ? 0.0 : after->p0[c] - before->p1[c];
}

/* junction._highest_feed */
static double
highest_feed(double quadratic, double linear, double room, double cubic)
{
    if (!isfinite(room))
        return INFINITY;
    if (room <= 0.0)
        return (cubic > 0.0 || quadratic > 0.0 || linear > 0.0) ? 0.0 : INFINITY;
    if (cubic <= 0.0) {
        if (quadratic <= 0.0)
            return linear > 0.0 ? room / linear : INFINITY;
        return 2.0 * room / (linear + sqrt(linear * linear + 4.0 * quadratic * room));
    }
    double v = pow(room / cubic, 1.0 / 3.0);
    for (int i = 0; i < 60; i++) {
        double f = ((cubic * v + quadratic) * v + linear) * v - room;
        if (f <= 0.0)
            return v;
        double step = f / ((3.0 * cubic * v + 2.0 * quadratic) * v + linear);
        v -= step;
        if (step <= 1e-15 * v)
            break;
    }
    return v * (1.0 - 1e-12);
}

typedef struct {
    double A, J, S, T;
} PathLimits;

/* junction.junction_feed(before, after, limits, T, "smooth") */
static double
junction_limit(const Move *before, const Move *after, const PathLimits *l)
{
    double turn[3], bend[3], jump[3];
    turned(before, after, turn, bend);
    third_jump(before, after, jump);
    double nt = dot_norm(turn), nb = dot_norm(bend), nj = dot_norm(jump), T = l->T;
    if (nt == 0.0 && nb == 0.0 && nj == 0.0)
        return INFINITY;
    double feed = INFINITY;
    feed = py_min(feed, highest_feed(nb, nt / T, tc.share_a * l->A, 0.0));
    feed = py_min(feed, highest_feed(nb / T, nt / (T * T), tc.share_j * l->J, 0.0));
    feed = py_min(feed, highest_feed(tc.n3_slope * nb / (T * T), tc.n3_curve * nt / pow(T, 3.0),
                                     tc.kink_snap * l->S, tc.n3_peak * nj / T));
    return feed;
}

/* junction.run_kicks_fit(before, after, feed, limits, T, MERGE_SHARE, turned, accel,
 * jerk, "smooth") for the path's budget, given the turn and bend */
static int
kicks_fit(const Move *before, const Move *after, const double turn[3],
          const double bend[3], double feed, double accel, double jerk, const PathLimits *l)
{
    double jump[3];
    third_jump(before, after, jump);
    double nt = dot_norm(turn), nb = dot_norm(bend), nj = dot_norm(jump), T = l->T;
    double step_v = feed * nt;
    double step_a = accel * nt + nb * feed * feed;
    double step_j = jerk * nt + 3.0 * feed * accel * nb + nj * pow(feed, 3.0);
    double a = step_v / T + step_a;
    double j = step_v / (T * T) + step_a / T;
    double s = tc.n3_curve * step_v / pow(T, 3.0) + tc.n3_slope * step_a / (T * T) +
               tc.n3_peak * step_j / T;
    double share = tc.merge_share;
    return !(a > share * l->A || j > share * l->J || s > tc.kink_snap * l->S);
}

typedef struct {
    double feed, accel, jerk, snap;
} Caps4;

/* lookahead._envelope(3, run, run_length, excess, caps, length): 1 with *merged and
 * *excess set, or 0 (None) */
static int
envelope(const Caps4 *run, double run_length, double *excess, const Caps4 *caps,
         double length, Caps4 *merged)
{
    Caps4 m = {py_min(run->feed, caps->feed), py_min(run->accel, caps->accel),
               py_min(run->jerk, caps->jerk), py_min(run->snap, caps->snap)};
    if (m.accel < tc.envelope_ratio * py_max(run->accel, caps->accel) ||
        m.jerk < tc.envelope_ratio * py_max(run->jerk, caps->jerk))
        return 0;
    double lo = m.feed, hi = py_max(run->feed, caps->feed);
    *merged = m;
    if (hi <= lo * (1.0 + tc.envelope_feed))
        return 1;
    int caps_higher = caps->feed > run->feed;
    const Caps4 *higher = caps_higher ? caps : run;
    Snap model;
    snap_model(&model, higher->accel, higher->jerk, higher->snap);
    double room = 2.0 * change_distance(&model, lo, hi - lo);
    if (caps_higher) {
        if (*excess + length <= room) {
            *excess = *excess + length;
            return 1;
        }
        return 0;
    }
    if (run_length <= room) {
        *excess = run_length;
        return 1;
    }
    return 0;
}

static int
read_move(PyObject *tuple, Move *p)
{
    double f[26];
    if (tuple_floats(tuple, f, 26) < 0)
        return -1;
    p->length = f[0];
    p->feed = f[1];
    p->accel = f[2];
    p->jerk = f[3];
    p->snap = f[4];
    p->exact_stop = f[5] != 0.0;
    p->blend = f[6] != 0.0;
    p->line = f[7] != 0.0;
    double *vectors[6] = {p->t0, p->t1, p->k0, p->k1, p->p0, p->p1};
    for (int v = 0; v < 6; v++)
        memcpy(vectors[v], f + 8 + 3 * v, sizeof(double[3]));
    return 0;
}

PyDoc_STRVAR(junction_doc,
"junction(before, after, A, J, S, period) -> float\n\n"
"planner.junction.junction_feed(before, after, limits, period, \"smooth\") of two lines,\n"
"arcs or blends moving X, Y, Z alone under limits without per-axis ones, from their\n"
"trial pieces (trial_runs' tuples): the very float.");

static PyObject *
junction(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    if (trial_call(nargs, 6, "junction(before, after, A, J, S, period)") < 0)
        return NULL;
    double f[4];
    Move before, after;
    if (floats(args + 2, 4, 4, f, "") < 0 || read_move(args[0], &before) < 0 ||
        read_move(args[1], &after) < 0)
        return NULL;
    PathLimits l = {f[0], f[1], f[2], f[3]};
    return PyFloat_FromDouble(junction_limit(&before, &after, &l));
}

PyDoc_STRVAR(envelope_merge_doc,
"envelope_merge(tail, seg, run, run_length, excess, caps, length) -> tuple or None\n\n"
"planner.lookahead._units' test for a segment ``seg`` with other caps than its run's,\n"
"next to a blend, from the trial pieces of the run's last segment ``tail`` and of\n"
"``seg`` (trial_runs' tuples): None where the junction turns or bends, or _envelope(3,\n"
"run, run_length, excess, caps, length) refuses; else the merged caps (feed, accel, jerk,\n"
"snap) and excess. ``run``, ``caps``: 4 floats each. The very floats.");

static PyObject *
envelope_merge(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    if (trial_call(nargs, 7,
                   "envelope_merge(tail, seg, run, run_length, excess, caps, length)") < 0)
        return NULL;
    Move tail, seg;
    double run4[4], caps4[4], f[2], length;
    if (read_move(args[0], &tail) < 0 || read_move(args[1], &seg) < 0 ||
        tuple_floats(args[2], run4, 4) < 0 || floats(args + 3, 2, 2, f, "") < 0 ||
        tuple_floats(args[5], caps4, 4) < 0 || floats(args + 6, 1, 1, &length, "") < 0)
        return NULL;
    double turn[3], bend[3];
    turned(&tail, &seg, turn, bend);
    if (nonzero3(turn) || nonzero3(bend))
        Py_RETURN_NONE;
    Caps4 run = {run4[0], run4[1], run4[2], run4[3]};
    Caps4 caps = {caps4[0], caps4[1], caps4[2], caps4[3]}, merged;
    double excess = f[1];
    if (!envelope(&run, f[0], &excess, &caps, length, &merged))
        Py_RETURN_NONE;
    return Py_BuildValue("(ddddd)", merged.feed, merged.accel, merged.jerk, merged.snap, excess);
}

/* The run pieces[first .. first + count) closed into units[*n] (lookahead's close_run);
 * 0 where the queue's batch is reached (the Python code takes the run then). */
static int
close_run(const Move *pieces, Py_ssize_t first, Py_ssize_t count, Caps4 caps, int kicked,
          Py_ssize_t previous_last, const PathLimits *l, double line_snap, Trial *units,
          Py_ssize_t *n)
{
    if (*n >= tc.batch)
        return 0;
    if (kicked) {
        double keep = 1.0 - tc.merge_share;
        caps.accel *= keep;
        caps.jerk *= keep;
    }
    double rest_snap = -1.0;
    if (!kicked) { /* lookahead._straight_snap without axis limits: lines going straight */
        int straight = 1;
        for (Py_ssize_t i = first; i < first + count && straight; i++) {
            straight = pieces[i].line;
            if (straight && i > first) {
                double most = 0.0;
                int nan = 0;
                for (int c = 0; c < 3; c++) {
                    double d = fabs(pieces[i].t1[c] - pieces[i - 1].t1[c]);
                    nan = nan || isnan(d);
                    most = py_max(most, d);
                }
                straight = nan || !(most > tc.straight);
            }
        }
        if (straight)
            rest_snap = line_snap;
    }
    double length = 0.0;
    for (Py_ssize_t i = first; i < first + count; i++)
        length += pieces[i].length;
    Trial *u = &units[*n];
    memset(u, 0, sizeof(*u));
    u->length = length;
    u->feed = caps.feed;
    u->accel = caps.accel;
    u->jerk = caps.jerk;
    u->snap = caps.snap;
    u->rest_snap = rest_snap;
    u->junction = 0.0;
    if (previous_last >= 0 && !pieces[previous_last].exact_stop) {
        double junction = py_min(py_min(caps.feed, units[*n - 1].feed),
                                 junction_limit(&pieces[previous_last], &pieces[first], l));
        u->junction = junction < tc.practical_stop ? 0.0 : junction;
    }
    u->lowest = -1.0;
    u->valid = valid_caps(u);
    if (u->valid) {
        snap_model(&u->model, u->accel, u->jerk, u->snap);
        u->reach0 = reach(&u->model, u->length, 0.0, u->feed);
    }
    (*n)++;
    return 1;
}

static int run_trial(const Move *pieces, Py_ssize_t count, const PathLimits *l,
                     double *total);

PyDoc_STRVAR(trial_runs_doc,
"trial_runs(pieces, A, J, S, period) -> float or None\n\n"
"planner.lookahead.rest_to_rest_time's sum for pieces of lines, arcs and blends (each\n"
"(length, feed, accel, jerk, snap, exact_stop, blend, line, then the unit tangent, the\n"
"curvature vector and d3p/ds3 at the start and at the end, 3 floats each); A, J, S the\n"
"path's limits (no axis limits), ``period`` the sampling period. None where the Python\n"
"code decides (as many runs as the queue's batch, caps planner.reach refuses, an\n"
"infeasible profile).");

static PyObject *
trial_runs(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    if (trial_call(nargs, 5, "trial_runs(pieces, A, J, S, period)") < 0)
        return NULL;
    double f[4];
    if (floats(args + 1, 4, 4, f, "") < 0)
        return NULL;
    PathLimits l = {f[0], f[1], f[2], f[3]};
    Py_ssize_t count;
    Move *pieces = read_records(args[0], sizeof(Move), (ReadRecord)read_move,
                                 "pieces: a sequence", &count);
    if (pieces == NULL)
        return NULL;
    double total;
    int found = run_trial(pieces, count, &l, &total);
    PyMem_Free(pieces);
    if (found < 0)
        return PyErr_NoMemory();
    if (!found)
        Py_RETURN_NONE;
    return PyFloat_FromDouble(total);
}

/* A tuple of ``n`` Python floats. */
static PyObject *
float_tuple(const double *values, Py_ssize_t n)
{
    PyObject *out = PyTuple_New(n);
    if (out == NULL)
        return NULL;
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *x = PyFloat_FromDouble(values[i]);
        if (x == NULL) {
            Py_DECREF(out);
            return NULL;
        }
        PyTuple_SET_ITEM(out, i, x);
    }
    return out;
}

/* A move as trial_runs reads it (read_move's 26 floats), as lookahead._trial_piece
 * makes it */
static PyObject *
move_tuple(const Move *m)
{
    double f[26] = {m->length, m->feed, m->accel, m->jerk, m->snap, m->exact_stop ? 1.0 : 0.0,
                    m->blend ? 1.0 : 0.0, m->line ? 1.0 : 0.0};
    const double *vectors[6] = {m->t0, m->t1, m->k0, m->k1, m->p0, m->p1};
    for (int v = 0; v < 6; v++)
        memcpy(f + 8 + 3 * v, vectors[v], sizeof(double[3]));
    return float_tuple(f, 26);
}

/* planner.blend._trimmed(line, start_cut, end_cut) of the line from a to b (length L,
 * its caps, its exact stop) as lookahead._trial_piece makes its move: 1, or 0 where
 * nothing is left (_trim's None). The cut points are _trim's, per coordinate; the length
 * Line.length's and the direction end_tangent's. */
static int
cut_line(const double a[3], const double b[3], double L, double start_cut, double end_cut,
         const double caps[4], int exact_stop, Move *m)
{
    double start[3], end[3], d[3];
    double length = L;
    memcpy(start, a, sizeof(start));
    memcpy(end, b, sizeof(end));
    if (start_cut > 0.0 || end_cut > 0.0) {
        if (L - start_cut - end_cut <= 1e-12 * py_max(L, 1.0))
            return 0;
        double u0 = start_cut / L, u1 = (L - end_cut) / L;
        for (int c = 0; c < 3; c++) {
            if (start_cut > 0.0)
                start[c] = a[c] * (1.0 - u0) + b[c] * u0;
            if (end_cut > 0.0)
                end[c] = a[c] * (1.0 - u1) + b[c] * u1;
        }
        for (int c = 0; c < 3; c++)
            d[c] = end[c] - start[c];
        length = dot_norm(d);
    }
    memset(m, 0, sizeof(*m));
    m->length = length;
    m->feed = caps[0];
    m->accel = caps[1];
    m->jerk = caps[2];
    m->snap = caps[3];
    m->exact_stop = exact_stop;
    m->line = 1;
    for (int c = 0; c < 3; c++)
        m->t0[c] = m->t1[c] = (end[c] - start[c]) / length;
    return 1;
}

PyDoc_STRVAR(line_corner_doc,
"line_corner(prefix, blend, corner, stop, A, J, S, period)\n"
"    -> (with, without, before, after) or None\n\n"
"planner.blend._corner's trial runs at a corner between two lines moving X, Y, Z alone\n"
"(smooth family, no axis limits): the trial_runs sums of the prefix's pieces (``prefix``,\n"
"trial_runs' tuples) followed by what is left of the incoming line, the blend (``blend``,\n"
"its piece) and what is left of the outgoing one, and of the prefix followed by the\n"
"incoming line's rest and the outgoing line; with ``stop``, the latter is the lower of\n"
"that and the two run apart (a stop at the corner). ``corner``: the incoming line's\n"
"start, end, length, the length a blend before already took of it and its caps (feed,\n"
"accel, jerk, snap), then the outgoing line's start, end, length, caps and exact stop,\n"
"then the length d the blend takes of each (25 floats). The lines' pieces are\n"
"planner.blend._trimmed's and lookahead._trial_piece's, the very floats; the pieces of\n"
"what the blend leaves of each line (None where nothing is left) come back too. None\n"
"where trial_runs would give None for one of the runs.");

static PyObject *
line_corner(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    if (trial_call(nargs, 8,
                   "line_corner(prefix, blend, corner, stop, A, J, S, period)") < 0)
        return NULL;
    double f[4], c[25];
    if (floats(args + 4, 4, 4, f, "") < 0 || tuple_floats(args[2], c, 25) < 0)
        return NULL;
    int stop = PyObject_IsTrue(args[3]);
    if (stop < 0)
        return NULL;
    PathLimits l = {f[0], f[1], f[2], f[3]};
    const double *held_a = c, *held_b = c + 3, *held_caps = c + 8;
    double held_L = c[6], held_cut = c[7];
    const double *seg_a = c + 12, *seg_b = c + 15, *seg_caps = c + 19;
    double seg_L = c[18], d = c[24];
    int seg_stop = c[23] != 0.0;
    Py_ssize_t count;
    Move *prefix = read_records(args[0], sizeof(Move), (ReadRecord)read_move,
                                "prefix: a sequence", &count);
    if (prefix == NULL)
        return NULL;
    Move *moves = PyMem_Malloc(sizeof(Move) * (count + 3));
    if (moves == NULL) {
        PyMem_Free(prefix);
        return PyErr_NoMemory();
    }
    memcpy(moves, prefix, sizeof(Move) * count);
    PyMem_Free(prefix);
    Move blend, rest, seg;
    if (read_move(args[1], &blend) < 0) {
        PyMem_Free(moves);
        return NULL;
    }
    if (!cut_line(held_a, held_b, held_L, held_cut, 0.0, held_caps, 0, &rest))
        cut_line(held_a, held_b, held_L, 0.0, 0.0, held_caps, 0, &rest);  /* `or held` */
    cut_line(seg_a, seg_b, seg_L, 0.0, 0.0, seg_caps, seg_stop, &seg);
    /* the prefix, then the incoming line's piece before the blend, the blend, and the
     * outgoing line's after it */
    Py_ssize_t n = count;
    n += cut_line(held_a, held_b, held_L, held_cut, d, held_caps, 0, &moves[n]);
    moves[n++] = blend;
    n += cut_line(seg_a, seg_b, seg_L, d, 0.0, seg_caps, seg_stop, &moves[n]);
    double with_blend, without, apart, alone;
    int found = run_trial(moves, n, &l, &with_blend);
    if (found > 0) {  /* the prefix, the incoming line's rest, the outgoing line */
        moves[count] = rest;
        moves[count + 1] = seg;
        found = run_trial(moves, count + 2, &l, &without);
    }
    if (found > 0 && stop) {
        found = run_trial(moves, count + 1, &l, &apart);
        if (found > 0)
            found = run_trial(&seg, 1, &l, &alone);
        if (found > 0)
            without = py_min(without, apart + alone);
    }
    Move before, after;
    int has_before = cut_line(held_a, held_b, held_L, held_cut, d, held_caps, 0, &before);
    int has_after = cut_line(seg_a, seg_b, seg_L, d, 0.0, seg_caps, seg_stop, &after);
    PyMem_Free(moves);
    if (found < 0)
        return PyErr_NoMemory();
    if (!found)
        Py_RETURN_NONE;
    PyObject *a = has_before ? move_tuple(&before) : Py_NewRef(Py_None);
    PyObject *b = has_after ? move_tuple(&after) : Py_NewRef(Py_None);
    if (a == NULL || b == NULL) {
        Py_XDECREF(a);
        Py_XDECREF(b);
        return NULL;
    }
    return Py_BuildValue("(ddNN)", with_blend, without, a, b);
}

/* trial_runs' sum for the moves pieces[0 .. count) into *total: 1, or 0 where the Python
 * code decides, or -1 out of memory (no exception set). */
static int
run_trial(const Move *pieces, Py_ssize_t count, const PathLimits *lp, double *total)
{
    PathLimits l = *lp;
    Trial *units = PyMem_Malloc(sizeof(Trial) * (tc.batch > 0 ? tc.batch : 1));
    if (units == NULL)
        return -1;
    Py_ssize_t n = 0, first = -1, pending = 0, previous_last = -1;
    Caps4 run = {0};
    double run_length = 0.0, excess = 0.0;
    int kicked = 0, ok = 1;
    for (Py_ssize_t i = 0; i < count && ok; i++) {
        const Move *seg = &pieces[i];
        if (seg->length < tc.min_length)
            continue;
        Caps4 caps = {seg->feed, seg->accel, seg->jerk, seg->snap};
        if (pending) {
            const Move *tail = &pieces[first + pending - 1];
            if (!tail->exact_stop) {
                double turn[3], bend[3];
                if (caps.feed == run.feed && caps.accel == run.accel &&
                    caps.jerk == run.jerk && caps.snap == run.snap) {
                    turned(tail, seg, turn, bend);
                    if (kicks_fit(tail, seg, turn, bend, caps.feed, caps.accel, caps.jerk, &l)) {
                        pending++;
                        run_length += seg->length;
                        kicked = kicked || nonzero3(turn) || nonzero3(bend);
                        continue;
                    }
                }
                else if (seg->blend || tail->blend) {
                    turned(tail, seg, turn, bend);
                    Caps4 merged;
                    if (!nonzero3(turn) && !nonzero3(bend) &&
                        envelope(&run, run_length, &excess, &caps, seg->length, &merged)) {
                        pending++;
                        run = merged;
                        run_length += seg->length;
                        continue;
                    }
                }
            }
            ok = close_run(pieces, first, pending, run, kicked, previous_last, &l,
                           l.S, units, &n);
            previous_last = first + pending - 1;
        }
        first = i;
        pending = 1;
        run = caps;
        run_length = seg->length;
        excess = 0.0;
        kicked = 0;
    }
    if (ok && pending)
        ok = close_run(pieces, first, pending, run, kicked, previous_last, &l, l.S, units, &n);
    ok = ok && n < tc.batch; /* as many runs as a batch: the Python queue's */
    *total = 0.0;
    for (Py_ssize_t i = 0; i < n && ok; i++)
        ok = units[i].valid;
    ok = ok && trial_time(units, n, total);
    PyMem_Free(units);
    return ok;
}

/* ------------------------------------------------------------------ curve caps */

/* planner.caps._varying_caps' bisection for the highest admissible feed: the rooms of
 * _varying_constants and their test _varying_admits, the very floats (Python's pow for
 * v ** 3 and v ** 4, min and max as Python's). */

typedef struct {
    double k, k_s, AA, JJ, kk, k3, reserve, J;
    int finite_J;
    double need_a;
    int check_a;
    double need_j;
    int check_j;
    int has_snap;
    double R, m3, m4, k6, at_feed_S, need, k_shape;
} Room;

static int
read_room(PyObject *tuple, Room *room)
{
    if (!PyTuple_Check(tuple) || PyTuple_GET_SIZE(tuple) != 14) {
        PyErr_SetString(PyExc_TypeError, "a room is a tuple of 14 (caps._varying_constants)");
        return -1;
    }
    double *floats[] = {&room->k, &room->k_s, &room->AA, &room->JJ, &room->kk, &room->k3,
                        &room->reserve, &room->J};
    for (int i = 0; i < 8; i++) {
        *floats[i] = PyFloat_AsDouble(PyTuple_GET_ITEM(tuple, i));
        if (*floats[i] == -1.0 && PyErr_Occurred())
            return -1;
    }
    int flags[3];
    int at[3] = {8, 10, 12};
    for (int i = 0; i < 3; i++) {
        flags[i] = PyObject_IsTrue(PyTuple_GET_ITEM(tuple, at[i]));
        if (flags[i] < 0)
            return -1;
    }
    room->finite_J = flags[0];
    room->check_a = flags[1];
    room->check_j = flags[2];
    room->need_a = PyFloat_AsDouble(PyTuple_GET_ITEM(tuple, 9));
    room->need_j = PyFloat_AsDouble(PyTuple_GET_ITEM(tuple, 11));
    if (PyErr_Occurred())
        return -1;
    PyObject *snap = PyTuple_GET_ITEM(tuple, 13);
    room->has_snap = snap != Py_None;
    if (room->has_snap) {
        if (!PyTuple_Check(snap) || PyTuple_GET_SIZE(snap) != 7) {
            PyErr_SetString(PyExc_TypeError, "a room's snap is None or a tuple of 7");
            return -1;
        }
        double *snaps[] = {&room->R, &room->m3, &room->m4, &room->k6, &room->at_feed_S,
                           &room->need, &room->k_shape};
        for (int i = 0; i < 7; i++) {
            *snaps[i] = PyFloat_AsDouble(PyTuple_GET_ITEM(snap, i));
            if (*snaps[i] == -1.0 && PyErr_Occurred())
                return -1;
        }
    }
    return 0;
}

/* caps._varying_room_at(v, c): the tangential acceleration and jerk a room leaves */
static void
varying_room_at(double v, const Room *r, double *a_out, double *j_out)
{
    double kv2 = r->k * v * v;
    double a_t = r->AA > kv2 * kv2 ? sqrt(r->AA - kv2 * kv2) : -1.0, j_t;
    if (!r->finite_J) {
        j_t = INFINITY;
    }
    else {
        double v3 = pow(v, 3.0);
        double reserved_j = r->reserve + r->kk * v3;
        if (reserved_j >= r->J) {
            a_t = j_t = -1.0;
        }
        else {
            double normal = sqrt(r->JJ - reserved_j * reserved_j) - r->k_s * v3;
            if (normal < 0.0) {
                a_t = j_t = -1.0;
            }
            else {
                if (r->k * v > 0.0)
                    a_t = py_min(a_t, normal / (r->k3 * v));
                double coupling = r->k3 * v * py_max(a_t, 0.0) + r->k_s * v3;
                j_t = sqrt(py_max(r->JJ - coupling * coupling, 0.0)) - r->kk * v3;
            }
        }
    }
    *a_out = a_t;
    *j_out = j_t;
}

/* caps._snap_limit_at(v, a_t, snap) of a snap room (R, m3, m4, k6 = 6 k, k): the
 * acceleration and jerk it leaves */
static void
snap_limit(double R, double m3, double m4, double k6, double k, double v, double a_t,
           double *a_out, double *j_out)
{
    double R1 = R - m4 * pow(v, 4.0);
    if (R1 <= 0.0) {
        *a_out = *j_out = -1.0;
        return;
    }
    double b = 6.0 * m3 * v * v;
    double root = b + sqrt(b * b + k6 * R1);
    double a_s = root > 0.0 ? R1 / root : INFINITY;
    double a = py_max(py_min(a_t, a_s), 0.0);
    double used = 3.0 * k * a * a + b * a;
    *a_out = a_s;
    *j_out = k * v > 0.0 ? (R1 - used) / (4.0 * k * v) : INFINITY;
}

/* caps._varying_admits */
static int
varying_admits(double v, const Room *rooms, Py_ssize_t count)
{
    for (Py_ssize_t i = 0; i < count; i++) {
        const Room *r = &rooms[i];
        if (r->has_snap) {
            double top = r->m4 * pow(v, 4.0);
            if (!(top <= r->at_feed_S))
                return 0;
            double R1 = r->R - top, a_s;
            if (R1 <= 0.0) {
                a_s = -1.0;
            }
            else {
                double b = 6.0 * r->m3 * v * v;
                double root = b + sqrt(b * b + r->k6 * R1);
                a_s = root > 0.0 ? R1 / root : INFINITY;
            }
            if (!(a_s >= r->need))
                return 0;
        }
        double a_t, j_t;
        varying_room_at(v, r, &a_t, &j_t);
        if ((r->check_a && a_t < r->need_a) || (r->check_j && j_t < r->need_j))
            return 0;
    }
    return 1;
}

/* caps._curve_caps' and _varying_caps' feed: ``feed`` where it is admitted, else the
 * bisection's highest admitted feed below it (to a relative width of 1e-12). */
typedef int (*Admits)(const void *context, double v);

static double
highest_admissible(double feed, Admits admits, const void *context)
{
    if (admits(context, feed))
        return feed;
    double lo = 0.0, hi = feed;
    while (hi - lo > 1e-12 * hi) {
        double mid = 0.5 * (lo + hi);
        if (admits(context, mid))
            lo = mid;
        else
            hi = mid;
    }
    return lo;
}

typedef struct {
    const Room *rooms;
    Py_ssize_t count;
} Rooms;

static int
rooms_admit(const void *context, double v)
{
    const Rooms *all = context;
    return varying_admits(v, all->rooms, all->count);
}

PyDoc_STRVAR(varying_caps_doc,
"varying_caps(feed, rooms) -> (feed, accel, jerk)\n\n"
"planner.caps._varying_caps' caps but the snap: its feed (``feed`` if\n"
"_varying_admits(feed, rooms), else the bisection's highest admissible feed below it)\n"
"and the acceleration and jerk the rooms leave there (_varying_room_at, then\n"
"_snap_limit_at), the very floats.");

static PyObject *
varying_caps(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 2) {
        PyErr_SetString(PyExc_TypeError, "varying_caps(feed, rooms)");
        return NULL;
    }
    double feed = PyFloat_AsDouble(args[0]);
    if (feed == -1.0 && PyErr_Occurred())
        return NULL;
    Py_ssize_t count = 0;
    Room *rooms = read_records(args[1], sizeof(Room), (ReadRecord)read_room,
                               "rooms: a sequence", &count);
    if (rooms == NULL)
        return NULL;
    Rooms all = {rooms, count};
    double vc = highest_admissible(feed, rooms_admit, &all);
    double accel = INFINITY, jerk = INFINITY, a, j;
    for (Py_ssize_t i = 0; i < count; i++) {
        varying_room_at(vc, &rooms[i], &a, &j);
        accel = py_min(accel, a);
        jerk = py_min(jerk, j);
    }
    for (Py_ssize_t i = 0; i < count; i++) {
        if (!rooms[i].has_snap)
            continue;
        const Room *r = &rooms[i];
        snap_limit(r->R, r->m3, r->m4, r->k6, r->k_shape, vc, accel, &a, &j);
        accel = py_min(accel, a);
        jerk = py_min(jerk, j);
    }
    PyMem_Free(rooms);
    return Py_BuildValue("(ddd)", vc, accel, jerk);
}

/* ------------------------------------------------------------------ blend points */

/* planner.blend.hermite_inverse for one arc length s in interval k of a table of
 * ``table`` intervals: numpy's elementwise operations in their order. */
static double
hermite_u(double s, Py_ssize_t k, double s0, double s1, double d0, double d1, Py_ssize_t table,
          double e0, double e1)
{
    double h = 1.0 / (double)table;
    double m0 = d0 * h, m1 = d1 * h, n0 = e0 * (h * h), n1 = e1 * (h * h);
    double width = s1 - s0;
    double c2 = 0.5 * n0;
    double c3 = 10.0 * width - 6.0 * m0 - 4.0 * m1 - 1.5 * n0 + 0.5 * n1;
    double c4 = -15.0 * width + 8.0 * m0 + 7.0 * m1 + 1.5 * n0 - n1;
    double c5 = 6.0 * width - 3.0 * m0 - 3.0 * m1 - 0.5 * n0 + 0.5 * n1;
    double x = width > 0.0 ? (s - s0) / width : 0.0;
    for (int i = 0; i < 4; i++) {
        double f = s0 + x * (m0 + x * (c2 + x * (c3 + x * (c4 + x * c5)))) - s;
        double slope = m0 + x * (2.0 * c2 + x * (3.0 * c3 + x * (4.0 * c4 + 5.0 * x * c5)));
        x = clip(x - (slope > 0.0 ? f / slope : 0.0), 0.0, 1.0);
    }
    return ((double)k + x) * h;
}

/* Blend.point of one blend at arc length s: its degree-7 curve ``control`` (8, 3) at the
 * parameter its arc-length table ``grid`` (3, edges: s, ds/du, d2s/du2) gives; the ends
 * themselves at s <= 0 and s >= length. */
FMA_CLONES static void
blend_point(const double *control, const double *grid, Py_ssize_t edges, double length,
            double s, double out[3])
{
    const double *slope = grid + edges, *bend = grid + 2 * edges;
    if (s >= length) { /* the ends themselves */
        memcpy(out, control + 21, 3 * sizeof(double));
        if (!(s <= 0.0))
            return;
    }
    if (s <= 0.0) {
        memcpy(out, control, 3 * sizeof(double));
        return;
    }
    Py_ssize_t table = edges - 1;
    double sq = clip(s, 0.0, length);
    /* searchsorted(grid, sq, side="right") - 1, clipped to an interval */
    Py_ssize_t lo = 0, hi = edges;
    while (lo < hi) {
        Py_ssize_t mid = (lo + hi) / 2;
        if (grid[mid] <= sq)
            lo = mid + 1;
        else
            hi = mid;
    }
    Py_ssize_t k = lo - 1 < 0 ? 0 : (lo - 1 > table - 1 ? table - 1 : lo - 1);
    double u = hermite_u(sq, k, grid[k], grid[k + 1], slope[k], slope[k + 1], table, bend[k],
                         bend[k + 1]);
    double basis[8], v = 1.0 - u, up[8], vp[8];
    up[0] = vp[0] = 1.0;
    for (int i = 1; i < 8; i++) {
        up[i] = up[i - 1] * u;
        vp[i] = vp[i - 1] * v;
    }
    for (int i = 0; i < 8; i++)
        basis[i] = binomial[7][i] * up[i] * vp[7 - i];
    for (int c = 0; c < 3; c++) { /* numpy's matrix product (OpenBLAS): fused, in order */
        double sum = 0.0;
        for (int i = 0; i < 8; i++)
            sum = fma(basis[i], control[3 * i + c], sum);
        out[c] = sum;
    }
}

PyDoc_STRVAR(blend_points_doc,
"blend_points(controls, tables, lengths, which, s, out)\n\n"
"planner.trajectory._blend_points: row r of ``out`` (n, 3) float64 is blend which[r] at\n"
"arc length s[r]: its arc-length table (``tables`` (B, 3, e): s, ds/du, d2s/du2 at the\n"
"edges) inverted as Blend.parameter does, then its degree-7 curve ``controls`` (B, 8, 3)\n"
"there (the Bernstein basis from products of u and 1 - u); the ends themselves at s <= 0\n"
"and s >= lengths[which[r]].");

static PyObject *
blend_points(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 6) {
        PyErr_SetString(PyExc_TypeError, "blend_points(controls, tables, lengths, which, s, out)");
        return NULL;
    }
    Py_buffer views[6];
    const char *formats[6] = {"d", "d", "d", "lq", "d", "d"};
    const char *names[6] = {"controls", "tables", "lengths", "which", "s", "out"};
    int held = 0;
    PyObject *result = NULL;
    for (; held < 6; held++)
        if (get_buffer(args[held], &views[held], formats[held], 8, held == 5, names[held]) < 0)
            goto done;
    Py_ssize_t blends = items(&views[2]), rows = items(&views[4]);
    Py_ssize_t edges = blends ? items(&views[1]) / (3 * blends) : 0;
    if (items(&views[0]) != 24 * blends || items(&views[1]) != 3 * edges * blends ||
        (blends && edges < 2) || items(&views[3]) != rows || items(&views[5]) != 3 * rows) {
        PyErr_SetString(PyExc_ValueError, "blend_points: controls (B, 8, 3), tables (B, 3, e), "
                        "lengths (B,), which and s (n,), out (n, 3)");
        goto done;
    }
    const double *controls = views[0].buf, *tables = views[1].buf, *lengths = views[2].buf,
                 *s = views[4].buf;
    const int64_t *which = views[3].buf;
    double *out = views[5].buf;
    for (Py_ssize_t r = 0; r < rows; r++) {
        if (which[r] < 0 || which[r] >= blends) {
            PyErr_SetString(PyExc_ValueError, "blend_points: which holds indices of the blends");
            goto done;
        }
    }
    for (Py_ssize_t r = 0; r < rows; r++) {
        Py_ssize_t b = (Py_ssize_t)which[r];
        blend_point(controls + 24 * b, tables + 3 * edges * b, edges, lengths[b], s[r],
                    out + 3 * r);
    }
    result = Py_NewRef(Py_None);
done:
    for (int i = 0; i < held; i++)
        PyBuffer_Release(&views[i]);
    return result;
}

/* ------------------------------------------------------------------ sampling */

/* The bases planner.blend evaluates every blend with (``arc_table_bases``): degree 6 at the
 * Gauss nodes and their weights, degrees 6 and 5 at the table's edges. */
static double *node_basis, *node_weights, *edge_basis, *edge_basis_2;
static Py_ssize_t table_nodes, table_edges;

/* The attribute names the sampler reads, interned once (PyInit__kernel). */
static PyObject *name_profile, *name_path, *name_start, *name_end, *name_duration, *name_order,
                *name_data, *name_length, *name_segments, *name_line, *name_control,
                *name_rotary, *name_extrude, *name_sweep, *name_center,
                *name_axes, *name_start_radius, *name_end_radius, *name_radius, *name_rise,
                *name_max_curvature;

static int
intern_names(void)
{
    struct { PyObject **slot; const char *text; } names[] = {
        {&name_profile, "profile"}, {&name_path, "path"}, {&name_start, "start"},
        {&name_end, "end"}, {&name_duration, "duration"}, {&name_order, "order"},
        {&name_data, "data"}, {&name_length, "length"}, {&name_segments, "segments"},
        {&name_line, "line"}, {&name_control, "control"},
        {&name_rotary, "rotary"}, {&name_extrude, "extrude"}, {&name_sweep, "sweep"},
        {&name_center, "center"}, {&name_axes, "axes"}, {&name_start_radius, "start_radius"},
        {&name_end_radius, "end_radius"}, {&name_radius, "radius"}, {&name_rise, "rise"},
        {&name_max_curvature, "max_curvature"},
    };
    for (size_t i = 0; i < sizeof(names) / sizeof(names[0]); i++)
        if ((*names[i].slot = PyUnicode_InternFromString(names[i].text)) == NULL)
            return -1;
    return 0;
}

/* A float attribute; -1 with an exception set where it is missing or not a number. */
static int
float_attr(PyObject *obj, PyObject *name, double *out)
{
    PyObject *value = PyObject_GetAttr(obj, name);
    if (value == NULL)
        return -1;
    *out = PyFloat_AsDouble(value);
    Py_DECREF(value);
    return *out == -1.0 && PyErr_Occurred() ? -1 : 0;
}

/* A point attribute: a float64 array of 3 (any strides); 0 where it is not one (no
 * exception), -1 with an exception where the attribute is missing. */
static int
point_attr(PyObject *obj, PyObject *name, double out[3])
{
    PyObject *value = PyObject_GetAttr(obj, name);
    if (value == NULL)
        return -1;
    Py_buffer view;
    int got = 0;
    if (PyObject_GetBuffer(value, &view, PyBUF_STRIDED_RO | PyBUF_FORMAT) < 0) {
        PyErr_Clear();
    }
    else {
        const char *format = view.format ? view.format : "";
        size_t length = strlen(format);
        if (view.ndim == 1 && view.shape[0] == 3 && view.itemsize == 8 && length &&
            format[length - 1] == 'd') {
            for (int k = 0; k < 3; k++)
                memcpy(&out[k], (const char *)view.buf + k * view.strides[0], sizeof(double));
            got = 1;
        }
        PyBuffer_Release(&view);
    }
    Py_DECREF(value);
    return got;
}

/* One segment of a run: its kind, length, the run's arc length at its end and its source
 * line; a line's ends a, b (and whether it moves auxiliary axes); an arc's ends, plane
 * axes p, q, n, centre, start angle, sweep and radii; a blend's control points (its
 * buffer held while the piece is packed) and, while it is sampled, its arc-length table. */
enum { RUN_LINE, RUN_BLEND, RUN_ARC };

typedef struct {
    int kind, held, auxiliary;
    double length, end_s;
    int64_t line;
    double a[3], b[3];
    Piece arc; /* an arc's, as arc_point takes it */
    Py_buffer control;
    const double *points, *table; /* a blend's (8, 3) control points and (3, e) table */
} RunSegment;

static void
release_segments(RunSegment *segs, Py_ssize_t n)
{
    for (Py_ssize_t i = 0; i < n; i++) {
        if (segs[i].held) {
            PyBuffer_Release(&segs[i].control);
            segs[i].held = 0;
        }
    }
}

/* Whether ``obj`` is None; -1 with an exception where the attribute is missing. */
static int
attr_is_none(PyObject *obj, PyObject *name)
{
    PyObject *value = PyObject_GetAttr(obj, name);
    if (value == NULL)
        return -1;
    int none = value == Py_None;
    Py_DECREF(value);
    return none;
}

/* An arc's plane axes (its ``axes``): 1 read, 0 not three axes 0..2, -1 an error. */
static int
read_axes(PyObject *arc, int out[3])
{
    PyObject *axes = PyObject_GetAttr(arc, name_axes);
    if (axes == NULL)
        return -1;
    int ok = PyTuple_Check(axes) && PyTuple_GET_SIZE(axes) == 3;
    for (int k = 0; ok && k < 3; k++) {
        long axis = PyLong_AsLong(PyTuple_GET_ITEM(axes, k));
        if (axis == -1 && PyErr_Occurred()) {
            Py_DECREF(axes);
            return -1;
        }
        ok = axis >= 0 && axis <= 2;
        out[k] = (int)axis;
    }
    Py_DECREF(axes);
    return ok;
}

/* An arc's plane, centre, start angle, sweep and radii (Arc._angles and Arc.point's
 * quantities; its radii are its own properties, math.hypot's). */
static int
read_arc(PyObject *seg, RunSegment *out)
{
    int plane[3] = {0, 0, 0};
    int ok = read_axes(seg, plane);
    if (ok < 0)
        return -1;
    Piece *arc = &out->arc;
    memset(arc, 0, sizeof(*arc));
    arc->arc = 1;
    arc->p = plane[0];
    arc->q = plane[1];
    arc->n = plane[2];
    double centre[3];
    if (!ok)
        return 0;
    int got = point_attr(seg, name_center, centre);
    if (got <= 0)
        return got;
    if (float_attr(seg, name_sweep, &arc->sweep) < 0 ||
        float_attr(seg, name_start_radius, &arc->r0) < 0 ||
        float_attr(seg, name_end_radius, &arc->r1) < 0)
        return -1;
    arc->cp = centre[arc->p];
    arc->cq = centre[arc->q];
    arc->theta0 = atan2(out->a[arc->q] - arc->cq, out->a[arc->p] - arc->cp);
    arc->L = out->length;
    arc->start_n = out->a[arc->n];
    arc->end_n = out->b[arc->n];
    memcpy(arc->end, out->b, 3 * sizeof(double));
    return 1;
}

/* Segment ``seg`` into ``out``: 1 read, 0 not a segment the sampler reads (no exception),
 * -1 an error. ``arc_types``: a tuple of the arc classes whose point is Arc.point. */
static int
read_run_segment(PyObject *seg, PyObject *line_type, PyObject *blend_type, PyObject *arc_types,
                 RunSegment *out)
{
    PyObject *type = (PyObject *)Py_TYPE(seg);
    out->held = out->auxiliary = 0;
    if (type == line_type)
        out->kind = RUN_LINE;
    else if (type == blend_type)
        out->kind = RUN_BLEND;
    else {
        int arc = 0;
        for (Py_ssize_t k = 0; k < PyTuple_GET_SIZE(arc_types); k++)
            arc = arc || PyTuple_GET_ITEM(arc_types, k) == type;
        if (!arc)
            return 0;
        out->kind = RUN_ARC;
    }
    if (float_attr(seg, name_length, &out->length) < 0)
        return -1;
    PyObject *line = PyObject_GetAttr(seg, name_line);
    if (line == NULL)
        return -1;
    out->line = PyLong_AsLongLong(line);
    Py_DECREF(line);
    if (out->line == -1 && PyErr_Occurred())
        return -1;
    if (out->kind != RUN_BLEND) {
        int got = point_attr(seg, name_start, out->a);
        if (got > 0)
            got = point_attr(seg, name_end, out->b);
        if (got <= 0 || out->kind == RUN_ARC)
            return got <= 0 ? got : read_arc(seg, out);
        int still = attr_is_none(seg, name_rotary), dry = still < 0 ? -1 : attr_is_none(seg, name_extrude);
        if (still < 0 || dry < 0)
            return -1;
        out->auxiliary = !(still && dry);
        return 1;
    }
    PyObject *control = PyObject_GetAttr(seg, name_control);
    if (control == NULL)
        return -1;
    int got = get_buffer(control, &out->control, "d", 8, 0, "control") == 0;
    Py_DECREF(control);
    if (!got) { /* not contiguous float64: left to numpy */
        PyErr_Clear();
        return 0;
    }
    out->held = 1;
    if (items(&out->control) != 24) {
        release_segments(out, 1);
        return 0;
    }
    out->points = out->control.buf;
    return 1;
}

/* The profile of planner.profile.Profile ``data`` (order 1, 2 or 3) at tau: s, v, a, j
 * and the snap, as planner.trajectory._evaluate_stacked computes them. */
static void
profile_at(const double *data, Py_ssize_t n, int order, double tau, double out[5])
{
    Py_ssize_t m = n + 1;
    double tq = clip(tau, 0.0, data[m - 1]);
    /* the number of phase ends data[1..n] <= tq (non-decreasing) */
    Py_ssize_t lo = 0, hi = n;
    while (lo < hi) {
        Py_ssize_t mid = (lo + hi) >> 1;
        if (data[1 + mid] <= tq)
            lo = mid + 1;
        else
            hi = mid;
    }
    double dt = tq - data[lo];
    double s0 = data[lo + m], v0 = data[lo + 2 * m], a0 = data[lo + 3 * m];
    if (order == 1) {
        out[0] = s0 + dt * (v0 + dt * (0.5 * a0));
        out[1] = v0 + dt * a0;
        out[2] = a0;
        out[3] = out[4] = 0.0;
        return;
    }
    double j0 = data[lo + 4 * m];
    if (order == 2) {
        out[0] = s0 + dt * (v0 + dt * (0.5 * a0 + dt * (j0 / 6.0)));
        out[1] = v0 + dt * (a0 + dt * (0.5 * j0));
        out[2] = a0 + dt * j0;
        out[3] = j0;
        out[4] = 0.0;
        return;
    }
    double d = data[lo + 6 * n + 5];
    out[0] = s0 + dt * (v0 + dt * (0.5 * a0 + dt * (j0 / 6.0 + dt * (d / 24.0))));
    out[1] = v0 + dt * (a0 + dt * (0.5 * j0 + dt * (d / 6.0)));
    out[2] = a0 + dt * (j0 + dt * (0.5 * d));
    out[3] = j0 + dt * d;
    out[4] = d;
}

/* How a run's positions are made: as planner.trajectory._simple_positions makes them (a
 * run of lines alone, or of lines and blends), or as Run.point does (a run with arcs). */
enum { ONLY_LINES, SIMPLE, RUN_POINT };

/* The position at run arc length s (0 <= s <= its length) of the run ``segs``, and the
 * source line there, for one row. */
static void
run_position(const RunSegment *segs, Py_ssize_t nseg, int way, double length, double s,
             double out[3], int64_t *line)
{
    /* Run._index: the segment holding s (the last one from its end on) */
    Py_ssize_t lo = 0, hi = nseg;
    while (lo < hi) {
        Py_ssize_t mid = (lo + hi) >> 1;
        if (segs[mid].end_s <= s)
            lo = mid + 1;
        else
            hi = mid;
    }
    Py_ssize_t g = lo < nseg - 1 ? lo : nseg - 1;
    const RunSegment *seg = &segs[g];
    double before = g ? segs[g - 1].end_s : 0.0;
    double local = s - before;
    *line = seg->line;
    if (way == ONLY_LINES) { /* Run.point of a run of lines: from each start along its direction */
        if (s >= length) {
            memcpy(out, segs[nseg - 1].b, 3 * sizeof(double));
            return;
        }
        double width = seg->end_s - before;
        for (int c = 0; c < 3; c++)
            out[c] = seg->a[c] + (seg->b[c] - seg->a[c]) / width * local;
        return;
    }
    if (nseg > 1) /* a single segment gets the run's s itself, one of a run its own clipped s */
        local = clip(local, 0.0, seg->length);
    double L = seg->length;
    if (seg->kind == RUN_BLEND) {
        blend_point(seg->points, seg->table, table_edges, L, local, out);
        return;
    }
    if (seg->kind == RUN_ARC) { /* Arc.point */
        arc_point(&seg->arc, local, out);
        return;
    }
    if (way == RUN_POINT && L == 0.0) { /* Line.point */
        memcpy(out, seg->a, 3 * sizeof(double));
        return;
    }
    /* Line.point: from both ends, so that s = L gives ``end`` bit-exactly */
    double u = local / L;
    for (int c = 0; c < 3; c++)
        out[c] = seg->a[c] * (1.0 - u) + seg->b[c] * u;
}

/* A piece packed for the sampler: PACK_HEAD doubles (its segment count, way, profile
 * order and phase count n, lo, hi, the block's start and duration, the path's length),
 * the profile's 7 n + 6 data, then per segment its kind, length and source line and a
 * line's ends (PACK_LINE), an arc's plane and quantities (PACK_ARC: p, q, n, cp, cq,
 * theta0, sweep, r0, r1, L, start_n, end_n, end) or a blend's control points
 * (PACK_BLEND). Integers are stored as doubles, exact below 2^53. */
enum { PACK_HEAD = 9, PACK_SEGMENT = 3, PACK_LINE = 6, PACK_ARC = 15, PACK_BLEND = 24 };
static const double PACK_EXACT = 9007199254740992.0; /* 2^53 */

typedef struct {
    double *v;
    Py_ssize_t n, cap;
} Doubles;

/* ``more`` new slots at the end of ``d``; NULL with MemoryError. */
static double *
doubles_room(Doubles *d, Py_ssize_t more)
{
    if (d->n + more > d->cap) {
        Py_ssize_t cap = d->cap ? d->cap : 1024;
        while (cap < d->n + more)
            cap *= 2;
        double *grown = PyMem_Realloc(d->v, cap * sizeof(double));
        if (grown == NULL) {
            PyErr_NoMemory();
            return NULL;
        }
        d->v = grown;
        d->cap = cap;
    }
    double *at = d->v + d->n;
    d->n += more;
    return at;
}

/* The piece (``block``, lo, hi) packed onto ``out``: 1 packed, 0 a piece the sampler
 * leaves to numpy (nothing appended, no exception), -1 an error. ``segs`` and
 * ``capacity``: room for the path's segments, grown here. */
static int
pack_piece(PyObject *block, Py_ssize_t lo, Py_ssize_t hi, PyObject *line_type,
           PyObject *blend_type, PyObject *arc_types, Doubles *out, RunSegment **segs_io,
           Py_ssize_t *capacity)
{
    int result = -1;
    PyObject *profile = PyObject_GetAttr(block, name_profile);
    if (profile == NULL)
        return -1;
    PyObject *path = profile == Py_None ? NULL : PyObject_GetAttr(block, name_path);
    PyObject *segments = path == NULL || path == Py_None ? NULL
                                                         : PyObject_GetAttr(path, name_segments);
    PyObject *order_obj = NULL, *data_obj = NULL;
    Py_buffer data = {0};
    int has_data = 0, ok = segments != NULL && PyList_Check(segments);
    Py_ssize_t nseg = ok ? PyList_GET_SIZE(segments) : 0, got = 0;
    RunSegment *segs = *segs_io;
    if (profile != Py_None && (path == NULL || (path != Py_None && segments == NULL)))
        goto finish; /* an attribute is missing */
    ok = ok && nseg > 0 && (double)hi <= PACK_EXACT && (double)lo >= -PACK_EXACT;
    if (ok && nseg > *capacity) {
        RunSegment *grown = PyMem_Realloc(segs, nseg * sizeof(RunSegment));
        if (grown == NULL) {
            PyErr_NoMemory();
            goto finish;
        }
        *segs_io = segs = grown;
        *capacity = nseg;
    }
    int lines = 1, arcs = 0, auxiliary = 0;
    for (; ok && got < nseg; got++) {
        RunSegment *seg = &segs[got];
        int read = read_run_segment(PyList_GET_ITEM(segments, got), line_type, blend_type,
                                    arc_types, seg);
        if (read < 0)
            goto finish;
        ok = read && fabs((double)seg->line) <= PACK_EXACT;
        if (!read)
            break;
        lines = lines && seg->kind == RUN_LINE;
        arcs = arcs || seg->kind == RUN_ARC;
        auxiliary = auxiliary || (seg->kind == RUN_LINE && seg->auxiliary);
    }
    /* Line.point of a line moving auxiliary axes alone is its end: left to numpy */
    ok = ok && !(arcs && auxiliary);
    int way = arcs ? RUN_POINT : (lines && nseg > 1 ? ONLY_LINES : SIMPLE);
    if (ok) {
        double start, duration, length;
        if (float_attr(block, name_start, &start) < 0 ||
            float_attr(block, name_duration, &duration) < 0 ||
            float_attr(path, name_length, &length) < 0)
            goto finish;
        order_obj = PyObject_GetAttr(profile, name_order);
        data_obj = order_obj ? PyObject_GetAttr(profile, name_data) : NULL;
        if (data_obj == NULL)
            goto finish;
        long order = PyLong_AsLong(order_obj);
        if (order == -1 && PyErr_Occurred())
            goto finish;
        if (get_buffer(data_obj, &data, "d", 8, 0, "data") < 0)
            goto finish;
        has_data = 1;
        Py_ssize_t size = items(&data), n = (size - 6) / 7;
        ok = order >= 1 && order <= 3 && n >= 1 && size == 7 * n + 6;
        if (ok) {
            Py_ssize_t total = PACK_HEAD + size;
            for (Py_ssize_t g = 0; g < nseg; g++)
                total += PACK_SEGMENT + (segs[g].kind == RUN_LINE ? PACK_LINE :
                                         segs[g].kind == RUN_ARC ? PACK_ARC : PACK_BLEND);
            double *p = doubles_room(out, total);
            if (p == NULL)
                goto finish;
            double head[PACK_HEAD] = {(double)nseg, (double)way, (double)order, (double)n,
                                      (double)lo, (double)hi, start, duration, length};
            memcpy(p, head, sizeof(head));
            p += PACK_HEAD;
            memcpy(p, data.buf, size * sizeof(double));
            p += size;
            for (Py_ssize_t g = 0; g < nseg; g++) {
                const RunSegment *seg = &segs[g];
                *p++ = (double)seg->kind;
                *p++ = seg->length;
                *p++ = (double)seg->line;
                if (seg->kind == RUN_LINE) {
                    memcpy(p, seg->a, 3 * sizeof(double));
                    memcpy(p + 3, seg->b, 3 * sizeof(double));
                    p += PACK_LINE;
                }
                else if (seg->kind == RUN_ARC) {
                    const Piece *arc = &seg->arc;
                    double f[PACK_ARC] = {arc->p, arc->q, arc->n, arc->cp, arc->cq, arc->theta0,
                                          arc->sweep, arc->r0, arc->r1, arc->L, arc->start_n,
                                          arc->end_n, arc->end[0], arc->end[1], arc->end[2]};
                    memcpy(p, f, sizeof(f));
                    p += PACK_ARC;
                }
                else {
                    memcpy(p, seg->points, PACK_BLEND * sizeof(double));
                    p += PACK_BLEND;
                }
            }
        }
    }
    result = ok;
finish:
    release_segments(segs, got);
    if (has_data)
        PyBuffer_Release(&data);
    Py_XDECREF(order_obj);
    Py_XDECREF(data_obj);
    Py_XDECREF(segments);
    Py_XDECREF(path);
    Py_DECREF(profile);
    return result;
}

/* The columns the sampler fills, ``rows`` long. */
typedef struct {
    double *t, *position, *feed, *accel, *jerk, *snap;
    int64_t *line;
    Py_ssize_t rows;
} Columns;

/* Room for a packed piece's segments and its blends' arc-length tables. */
typedef struct {
    RunSegment *segs;
    double *tables;
    Py_ssize_t capacity;
} Scratch;

static void arc_table_rows(const double (*control)[3], double length, double *grid);

static int
scratch_room(Scratch *scratch, Py_ssize_t nseg)
{
    if (nseg <= scratch->capacity)
        return 0;
    RunSegment *segs = PyMem_Realloc(scratch->segs, nseg * sizeof(RunSegment));
    if (segs == NULL) {
        PyErr_NoMemory();
        return -1;
    }
    scratch->segs = segs;
    double *tables = PyMem_Realloc(scratch->tables, nseg * 3 * table_edges * sizeof(double));
    if (tables == NULL) {
        PyErr_NoMemory();
        return -1;
    }
    scratch->tables = tables;
    scratch->capacity = nseg;
    return 0;
}

static int
packed_broken(void)
{
    PyErr_SetString(PyExc_ValueError, "sample_packed: the buffer does not hold whole pieces");
    return -1;
}

/* The rows of the packed piece at ``*cursor`` (before ``end``) into ``out`` from row
 * ``*row`` on, the same floats as planner.trajectory._fill; both advance past it. */
static int
sample_packed_piece(const double **cursor, const double *end, double period, const Columns *out,
                    Py_ssize_t *row, Scratch *scratch)
{
    const double *p = *cursor;
    if (end - p < PACK_HEAD)
        return packed_broken();
    Py_ssize_t nseg = (Py_ssize_t)p[0], n = (Py_ssize_t)p[3];
    int way = (int)p[1], order = (int)p[2];
    Py_ssize_t lo = (Py_ssize_t)p[4], hi = (Py_ssize_t)p[5];
    double start = p[6], duration = p[7], length = p[8];
    p += PACK_HEAD;
    if (nseg < 1 || order < 1 || order > 3 || n < 1 || hi < lo || way < ONLY_LINES ||
        way > RUN_POINT || end - p < 7 * n + 6)
        return packed_broken();
    if (*row + (hi - lo) > out->rows) {
        PyErr_SetString(PyExc_ValueError, "sample_packed: the pieces hold more rows than t");
        return -1;
    }
    const double *data = p;
    p += 7 * n + 6;
    if (scratch_room(scratch, nseg) < 0)
        return -1;
    double end_s = 0.0;
    for (Py_ssize_t g = 0; g < nseg; g++) {
        RunSegment *seg = &scratch->segs[g];
        if (end - p < PACK_SEGMENT)
            return packed_broken();
        seg->kind = (int)p[0];
        seg->length = p[1];
        seg->line = (int64_t)p[2];
        seg->held = seg->auxiliary = 0;
        p += PACK_SEGMENT;
        if (seg->kind == RUN_LINE) {
            if (end - p < PACK_LINE)
                return packed_broken();
            memcpy(seg->a, p, 3 * sizeof(double));
            memcpy(seg->b, p + 3, 3 * sizeof(double));
            p += PACK_LINE;
        }
        else if (seg->kind == RUN_ARC) {
            if (end - p < PACK_ARC)
                return packed_broken();
            Piece *arc = &seg->arc;
            memset(arc, 0, sizeof(*arc));
            arc->arc = 1;
            arc->p = (int)p[0];
            arc->q = (int)p[1];
            arc->n = (int)p[2];
            if (arc->p < 0 || arc->p > 2 || arc->q < 0 || arc->q > 2 || arc->n < 0 || arc->n > 2)
                return packed_broken();
            arc->cp = p[3];
            arc->cq = p[4];
            arc->theta0 = p[5];
            arc->sweep = p[6];
            arc->r0 = p[7];
            arc->r1 = p[8];
            arc->L = p[9];
            arc->start_n = p[10];
            arc->end_n = p[11];
            memcpy(arc->end, p + 12, 3 * sizeof(double));
            p += PACK_ARC;
        }
        else if (seg->kind == RUN_BLEND) {
            if (end - p < PACK_BLEND)
                return packed_broken();
            if (node_basis == NULL) {
                PyErr_SetString(PyExc_RuntimeError,
                                "sample_packed: arc_table_bases was not called");
                return -1;
            }
            double *table = scratch->tables + g * 3 * table_edges;
            arc_table_rows((const double (*)[3])p, seg->length, table);
            seg->points = p;
            seg->table = table;
            p += PACK_BLEND;
        }
        else
            return packed_broken();
        end_s += seg->length; /* np.cumsum: in order */
        seg->end_s = end_s;
    }
    double offset = (double)lo * period - start, values[5];
    Py_ssize_t r = *row;
    for (Py_ssize_t k = lo; k < hi; k++, r++) {
        out->t[r] = (double)k * period;
        /* time into the block from small integer offsets (see _fill) */
        double tau = clip((double)(k - lo) * period + offset, 0.0, duration);
        profile_at(data, n, order, tau, values);
        double s = clip(values[0], 0.0, length), v = values[1];
        /* np.maximum(v, 0.0): v above zero or NaN, else 0.0 itself */
        out->feed[r] = v > 0.0 || isnan(v) ? v : 0.0;
        out->accel[r] = values[2];
        out->jerk[r] = values[3];
        out->snap[r] = values[4];
        run_position(scratch->segs, nseg, way, length, s, out->position + 3 * r, out->line + r);
    }
    *row = r;
    *cursor = p;
    return 0;
}

/* The column arguments (t, position, feed, accel, jerk, snap, line) into ``views`` and
 * ``out``; ``extra`` more int64 buffers after them (``done``). The views held: ``*held``. */
static int
read_columns(PyObject *const *args, int extra, Py_buffer *views, int *held, Columns *out,
             const char *who)
{
    static const char *names[8] = {"t", "position", "feed", "accel", "jerk", "snap", "line",
                                   "done"};
    for (*held = 0; *held < 7 + extra; (*held)++)
        if (get_buffer(args[*held], &views[*held], *held >= 6 ? "lq" : "d", 8, 1,
                       names[*held]) < 0)
            return -1;
    Py_ssize_t rows = items(&views[0]);
    for (int k = 2; k < 7; k++) {
        if (items(&views[k]) != rows || items(&views[1]) != 3 * rows) {
            PyErr_Format(PyExc_ValueError, "%s: position (n, 3) and the other columns (n,)", who);
            return -1;
        }
    }
    out->t = views[0].buf;
    out->position = views[1].buf;
    out->feed = views[2].buf;
    out->accel = views[3].buf;
    out->jerk = views[4].buf;
    out->snap = views[5].buf;
    out->line = views[6].buf;
    out->rows = rows;
    return 0;
}

/* A piece's (block, lo, hi). */
static int
read_piece_item(PyObject *item, PyObject **block, Py_ssize_t *lo, Py_ssize_t *hi)
{
    if (!PyTuple_Check(item) || PyTuple_GET_SIZE(item) != 3) {
        PyErr_SetString(PyExc_TypeError, "a piece is (block, lo, hi)");
        return -1;
    }
    *block = PyTuple_GET_ITEM(item, 0);
    *lo = PyLong_AsSsize_t(PyTuple_GET_ITEM(item, 1));
    *hi = PyLong_AsSsize_t(PyTuple_GET_ITEM(item, 2));
    if ((*lo == -1 || *hi == -1) && PyErr_Occurred())
        return -1;
    if (*hi < *lo) {
        PyErr_SetString(PyExc_ValueError, "a piece's hi is below its lo");
        return -1;
    }
    return 0;
}

static int
check_types(PyObject *arc_types, const char *who)
{
    if (!PyTuple_Check(arc_types)) {
        PyErr_Format(PyExc_TypeError, "%s: arc_types is a tuple of classes", who);
        return -1;
    }
    return 0;
}

PyDoc_STRVAR(sample_pieces_doc,
"sample_pieces(pieces, period, line_type, blend_type, arc_types, t, position, feed,\n"
"              accel, jerk, snap, line, done) -> None\n\n"
"planner.trajectory._sample_pieces' rows for every (block, lo, hi) of ``pieces`` whose\n"
"block has a profile and a path of segments of exactly ``line_type``, ``blend_type`` or\n"
"one of ``arc_types`` (a tuple of classes whose point is Arc.point), the lines of a path\n"
"with arcs moving X, Y, Z alone: the rows lo <= k < hi, one after another\n"
"from row 0 of the outputs (t, feed, accel, jerk, snap (n,) and position (n, 3) float64,\n"
"line (n,) int64), the same floats as planner.trajectory._fill. done[i] (int64) is set\n"
"to 1 for each piece made; the others' rows are left to _fill. Reads the blocks'\n"
"attributes (profile.order, profile.data, start, duration, path.length, path.segments,\n"
"and the segments' length, line, start, end, rotary and extrude, an arc's axes, center,\n"
"sweep, start_radius and end_radius, a blend's control); a blend's arc-length table is\n"
"arc_table's. Each piece is packed as pack_pieces packs it and made as sample_packed\n"
"makes it.");

static PyObject *
sample_pieces(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 13) {
        PyErr_SetString(PyExc_TypeError, "sample_pieces(pieces, period, line_type, blend_type, "
                        "arc_types, t, position, feed, accel, jerk, snap, line, done)");
        return NULL;
    }
    double period = PyFloat_AsDouble(args[1]);
    if ((period == -1.0 && PyErr_Occurred()) || check_types(args[4], "sample_pieces") < 0)
        return NULL;
    PyObject *seq = PySequence_Fast(args[0], "pieces: a sequence");
    if (seq == NULL)
        return NULL;
    Py_ssize_t count = PySequence_Fast_GET_SIZE(seq);
    Py_buffer views[8];
    int held = 0;
    PyObject *result = NULL;
    RunSegment *segs = NULL;
    Py_ssize_t capacity = 0;
    Doubles packed = {0};
    Scratch scratch = {0};
    Columns out;
    if (read_columns(args + 5, 1, views, &held, &out, "sample_pieces") < 0)
        goto done;
    if (items(&views[7]) != count) {
        PyErr_SetString(PyExc_ValueError, "sample_pieces: done holds one flag per piece");
        goto done;
    }
    int64_t *made = views[7].buf;
    Py_ssize_t row = 0;
    for (Py_ssize_t i = 0; i < count; i++) {
        PyObject *block;
        Py_ssize_t lo, hi;
        if (read_piece_item(PySequence_Fast_GET_ITEM(seq, i), &block, &lo, &hi) < 0)
            goto done;
        if (row + (hi - lo) > out.rows) {
            PyErr_SetString(PyExc_ValueError, "sample_pieces: the pieces hold more rows than t");
            goto done;
        }
        made[i] = 0;
        packed.n = 0;
        int got = pack_piece(block, lo, hi, args[2], args[3], args[4], &packed, &segs,
                             &capacity);
        if (got < 0)
            goto done;
        if (!got) {
            row += hi - lo;
            continue;
        }
        const double *cursor = packed.v;
        if (sample_packed_piece(&cursor, packed.v + packed.n, period, &out, &row, &scratch) < 0)
            goto done;
        made[i] = 1;
    }
    result = Py_NewRef(Py_None);
done:
    PyMem_Free(segs);
    PyMem_Free(packed.v);
    PyMem_Free(scratch.segs);
    PyMem_Free(scratch.tables);
    for (int i = 0; i < held; i++)
        PyBuffer_Release(&views[i]);
    Py_DECREF(seq);
    return result;
}

PyDoc_STRVAR(pack_pieces_doc,
"pack_pieces(pieces, line_type, blend_type, arc_types) -> (bytes, int) | None\n\n"
"What sample_pieces reads of every (block, lo, hi) of ``pieces``, packed (float64) for\n"
"sample_packed, and their row count; None where sample_pieces would leave any of them\n"
"to planner.trajectory._fill. The bytes hold no Python object: another process can\n"
"sample them.");

static PyObject *
pack_pieces(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 4) {
        PyErr_SetString(PyExc_TypeError, "pack_pieces(pieces, line_type, blend_type, arc_types)");
        return NULL;
    }
    if (check_types(args[3], "pack_pieces") < 0)
        return NULL;
    PyObject *seq = PySequence_Fast(args[0], "pieces: a sequence");
    if (seq == NULL)
        return NULL;
    Py_ssize_t count = PySequence_Fast_GET_SIZE(seq), rows = 0;
    PyObject *result = NULL;
    RunSegment *segs = NULL;
    Py_ssize_t capacity = 0;
    Doubles packed = {0};
    int all = 1;
    for (Py_ssize_t i = 0; all && i < count; i++) {
        PyObject *block;
        Py_ssize_t lo, hi;
        if (read_piece_item(PySequence_Fast_GET_ITEM(seq, i), &block, &lo, &hi) < 0)
            goto done;
        int got = pack_piece(block, lo, hi, args[1], args[2], args[3], &packed, &segs,
                             &capacity);
        if (got < 0)
            goto done;
        all = got;
        rows += hi - lo;
    }
    if (!all)
        result = Py_NewRef(Py_None);
    else
        result = Py_BuildValue("(y#n)", (const char *)packed.v,
                               (Py_ssize_t)(packed.n * sizeof(double)), rows);
done:
    PyMem_Free(segs);
    PyMem_Free(packed.v);
    Py_DECREF(seq);
    return result;
}

PyDoc_STRVAR(sample_packed_doc,
"sample_packed(packed, period, t, position, feed, accel, jerk, snap, line) -> None\n\n"
"sample_pieces' rows of the pieces pack_pieces packed into ``packed`` (bytes), all of\n"
"them, one after another from row 0: as many as t holds.");

static PyObject *
sample_packed(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 9) {
        PyErr_SetString(PyExc_TypeError, "sample_packed(packed, period, t, position, feed, "
                        "accel, jerk, snap, line)");
        return NULL;
    }
    double period = PyFloat_AsDouble(args[1]);
    if (period == -1.0 && PyErr_Occurred())
        return NULL;
    Py_buffer source, views[7];
    int held = 0;
    PyObject *result = NULL;
    Scratch scratch = {0};
    Columns out;
    if (PyObject_GetBuffer(args[0], &source, PyBUF_C_CONTIGUOUS) < 0)
        return NULL;
    if (source.len % sizeof(double)) {
        PyErr_SetString(PyExc_ValueError, "sample_packed: the buffer does not hold whole pieces");
        goto done;
    }
    if (read_columns(args + 2, 0, views, &held, &out, "sample_packed") < 0)
        goto done;
    const double *cursor = source.buf, *end = cursor + source.len / sizeof(double);
    Py_ssize_t row = 0;
    while (cursor < end)
        if (sample_packed_piece(&cursor, end, period, &out, &row, &scratch) < 0)
            goto done;
    if (row != out.rows) {
        PyErr_Format(PyExc_ValueError, "sample_packed: the pieces hold %zd rows, t %zd", row,
                     out.rows);
        goto done;
    }
    result = Py_NewRef(Py_None);
done:
    PyMem_Free(scratch.segs);
    PyMem_Free(scratch.tables);
    for (int i = 0; i < held; i++)
        PyBuffer_Release(&views[i]);
    PyBuffer_Release(&source);
    return result;
}

/* ------------------------------------------------------------------ profiles */

/* planner.profile's tolerances (profile_constants) */
static double position_tol = 1e-9, feed_tol = 1e-9, accel_tol = 1e-9, jerk_tol = 1e-9,
              snap_tol = 1e-9;

PyDoc_STRVAR(profile_constants_doc,
"profile_constants(position_tol, feed_tol, accel_tol, jerk_tol, snap_tol)\n\n"
"The tolerances of planner.profile's checker, which integrate applies.");

static PyObject *
profile_constants(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    double f[5];
    if (floats(args, nargs, 5, f, "profile_constants(position_tol, feed_tol, accel_tol, "
                                  "jerk_tol, snap_tol)") < 0)
        return NULL;
    position_tol = f[0];
    feed_tol = f[1];
    accel_tol = f[2];
    jerk_tol = f[3];
    snap_tol = f[4];
    Py_RETURN_NONE;
}

/* Python's min and max of a sequence of floats: the first item, replaced by each later one
 * below (above) it, so a NaN stays where Python keeps it. */
static double
py_seq_min(const double *x, Py_ssize_t n)
{
    double m = x[0];
    for (Py_ssize_t i = 1; i < n; i++)
        if (x[i] < m)
            m = x[i];
    return m;
}

static double
py_seq_max(const double *x, Py_ssize_t n)
{
    double m = x[0];
    for (Py_ssize_t i = 1; i < n; i++)
        if (x[i] > m)
            m = x[i];
    return m;
}

PyDoc_STRVAR(integrate_doc,
"integrate(order, v0, length, v1, durations, derivative, limits) -> bytes or None\n\n"
"planner.profile.build_profile's integration and check of the phases ``durations`` and\n"
"``derivative`` (sequences of n floats) from (0, 0, v0, 0, 0) under ``limits`` (vmax,\n"
"amax, jmax, smax): the 7 n + 6 float64 of its Profile.data, the same floats, or None\n"
"where the check fails (build_profile then says why).");

static PyObject *
integrate(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 7) {
        PyErr_SetString(PyExc_TypeError,
                        "integrate(order, v0, length, v1, durations, derivative, limits)");
        return NULL;
    }
    long order = PyLong_AsLong(args[0]);
    if (order == -1 && PyErr_Occurred())
        return NULL;
    double head[3], lim[4] = {0.0, 0.0, 0.0, 0.0};
    if (floats(args + 1, 3, 3, head, "") < 0)
        return NULL;
    double v0 = head[0], length = head[1], v1 = head[2];
    if (order < 1 || order > 3) {
        PyErr_SetString(PyExc_ValueError, "integrate: order is 1, 2 or 3");
        return NULL;
    }
    /* (vmax, amax, jmax, smax) as far as the order uses them */
    if (!PyTuple_Check(args[6]) || PyTuple_GET_SIZE(args[6]) < order + 1 ||
        PyTuple_GET_SIZE(args[6]) > 4) {
        PyErr_SetString(PyExc_TypeError, "integrate: limits is a tuple of order + 1 to 4 floats");
        return NULL;
    }
    if (tuple_floats(args[6], lim, PyTuple_GET_SIZE(args[6])) < 0)
        return NULL;
    PyObject *dur_seq = PySequence_Fast(args[4], "durations: a sequence");
    if (dur_seq == NULL)
        return NULL;
    PyObject *der_seq = PySequence_Fast(args[5], "derivative: a sequence");
    if (der_seq == NULL) {
        Py_DECREF(dur_seq);
        return NULL;
    }
    Py_ssize_t n = PySequence_Fast_GET_SIZE(dur_seq);
    PyObject *result = NULL, *blob = NULL;
    if (n < 1 || PySequence_Fast_GET_SIZE(der_seq) != n) {
        PyErr_SetString(PyExc_ValueError, "integrate: as many durations as derivatives, >= 1");
        goto done;
    }
    Py_ssize_t m = n + 1;
    blob = PyBytes_FromStringAndSize(NULL, (7 * n + 6) * (Py_ssize_t)sizeof(double));
    if (blob == NULL)
        goto done;
    /* data: t, s, v, a, j (m each), durations, derivative (n each), 0 */
    double *data = (double *)PyBytes_AS_STRING(blob);
    double *ts = data, *ss = data + m, *vs = data + 2 * m, *as = data + 3 * m,
           *js = data + 4 * m, *hs = data + 5 * m, *ds = data + 5 * m + n;
    for (Py_ssize_t k = 0; k < n; k++) {
        hs[k] = PyFloat_AsDouble(PySequence_Fast_GET_ITEM(dur_seq, k));
        ds[k] = PyFloat_AsDouble(PySequence_Fast_GET_ITEM(der_seq, k));
        if ((hs[k] == -1.0 || ds[k] == -1.0) && PyErr_Occurred())
            goto done;
    }
    data[7 * n + 5] = 0.0;
    /* _integrate: exact Taylor steps from (0, 0, v0, 0, 0), the highest powers innermost */
    double tt = 0.0, s = 0.0, v = v0, a = 0.0, j = 0.0;
    Py_ssize_t cruise = n / 2;
    ts[0] = ss[0] = as[0] = js[0] = 0.0;
    vs[0] = v0;
    for (Py_ssize_t k = 0; k < n; k++) {
        double h = hs[k], d = ds[k];
        if (k == cruise && order >= 2) { /* _at_rest: the rise ends with a = j = 0 */
            if (fabs(a) > accel_tol * lim[1] || (order == 3 && fabs(j) > jerk_tol * lim[2]))
                goto failed;
            a = j = 0.0;
        }
        if (h != 0.0) {
            if (order == 3) {
                s += h * (v + h * (0.5 * a + h * (j * (1.0 / 6.0) + h * (d * (1.0 / 24.0)))));
                v += h * (a + h * (0.5 * j + h * (d * (1.0 / 6.0))));
                a += h * (j + h * (0.5 * d));
                j += h * d;
            }
            else if (order == 2) {
                s += h * (v + h * (0.5 * a + h * (d * (1.0 / 6.0))));
                v += h * (a + h * (0.5 * d));
                a += h * d;
            }
            else {
                s += h * (v + h * (0.5 * d));
                v += h * d;
            }
            tt += h;
        }
        ts[k + 1] = tt;
        ss[k + 1] = s;
        vs[k + 1] = v;
        as[k + 1] = order >= 2 ? a : 0.0;
        js[k + 1] = order == 3 ? j : 0.0;
    }
    /* steps at phase starts (order 1: the acceleration, 2: the jerk): the value just after */
    if (order < 3) {
        double *steps = order == 1 ? as : js;
        for (Py_ssize_t k = 0; k < n; k++)
            steps[k] = ds[k];
        steps[n] = 0.0;
    }
    double s_end = ss[n], v_end = vs[n], a_end = as[n], j_end = js[n];
    double vmax = lim[0];
    double top = fabs(ds[0]);
    for (Py_ssize_t k = 1; k < n; k++) /* max(map(abs, derivative)) */
        if (fabs(ds[k]) > top)
            top = fabs(ds[k]);
    double order_tol = order == 1 ? accel_tol : (order == 2 ? jerk_tol : snap_tol);
    int ok = py_seq_min(hs, n) >= 0.0 && fabs(s_end - length) <= position_tol * length &&
             fabs(v_end - v1) <= feed_tol * vmax && py_seq_max(vs, m) <= vmax * (1.0 + feed_tol) &&
             py_seq_min(vs, m) >= -feed_tol * vmax && top <= lim[order] * (1.0 + order_tol);
    if (ok && order >= 2) {
        double amax = lim[1] * (1.0 + accel_tol);
        ok = fabs(a_end) <= accel_tol * lim[1] && py_seq_max(as, m) <= amax &&
             py_seq_min(as, m) >= -amax;
        if (ok && order == 3) {
            double jmax = lim[2] * (1.0 + jerk_tol);
            ok = fabs(j_end) <= jerk_tol * lim[2] && py_seq_max(js, m) <= jmax &&
                 py_seq_min(js, m) >= -jmax;
        }
    }
    if (!ok)
        goto failed;
    /* the checked end is the target up to rounding: the target itself */
    ss[n] = length;
    vs[n] = v1;
    as[n] = js[n] = 0.0;
    result = blob;
    blob = NULL;
    goto done;
failed:
    result = Py_NewRef(Py_None);
done:
    Py_XDECREF(blob);
    Py_DECREF(dur_seq);
    Py_DECREF(der_seq);
    return result;
}

/* ------------------------------------------------------------------ NURBS snap split */

/* One offer of planner.nurbs._snap_split's fits: whether the caps at the common fraction
 * lam of accel and jerk, with the tangential snap Q, keep the snap bound within R on every
 * row (the terms of _snap_terms, ``terms`` 6 per row) and jerk band. */
static int
snap_offer_fits(const double *terms, Py_ssize_t rows, double lam, double accel, double jerk,
                double Q, double R, int bands)
{
    for (int band = 0; band < bands; band++) {
        double low = (double)band / (double)bands, high = ((double)band + 1.0) / (double)bands;
        double j = lam * jerk * high, step = lam * jerk * low;
        double a = lam * accel - step * step / (2.0 * Q);
        a = a > 0.0 || isnan(a) ? a : 0.0; /* np.maximum(a, 0.0): 0.0 itself at zero */
        for (Py_ssize_t r = 0; r < rows; r++) {
            const double *c = terms + 6 * r; /* c_ta, t_0, c_nj, c_na2, c_na, n_0 */
            double tangential = Q + c[0] * a + c[1];
            double normal = c[2] * j + (c[3] * a + c[4]) * a + c[5];
            if (!(tangential * tangential + normal * normal <= R * R))
                return 0;
        }
    }
    return 1;
}

PyDoc_STRVAR(snap_fits_doc,
"snap_fits(shape, v, accel, jerk, R, offers, bands, rounds, out) -> None\n\n"
"planner.nurbs._snap_split's fractions: for each share of R in ``offers`` (a tuple), the\n"
"largest common fraction lam <= 1 of accel and jerk that keeps the snap bound within R\n"
"on every row of ``shape`` ((m, 4) float64: k, 3 k |k'|, |p3n|, |p4n|) at feed cap v\n"
"with the jerk in each of ``bands`` bands: 1 where lam = 1 fits, else ``rounds`` rounds\n"
"of bisection, 0 where not even lam = 0 fits; into ``out`` (len(offers),) float64. The\n"
"numpy code's very floats.");

static PyObject *
snap_fits(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 9) {
        PyErr_SetString(PyExc_TypeError,
                        "snap_fits(shape, v, accel, jerk, R, offers, bands, rounds, out)");
        return NULL;
    }
    double f[4];
    if (floats(args + 1, 4, 4, f, "") < 0)
        return NULL;
    double v = f[0], accel = f[1], jerk = f[2], R = f[3];
    long bands = PyLong_AsLong(args[6]), rounds = PyLong_AsLong(args[7]);
    if ((bands == -1 || rounds == -1) && PyErr_Occurred())
        return NULL;
    if (!PyTuple_Check(args[5]) || bands < 1 || rounds < 0) {
        PyErr_SetString(PyExc_ValueError, "snap_fits: offers a tuple, bands >= 1, rounds >= 0");
        return NULL;
    }
    Py_ssize_t count = PyTuple_GET_SIZE(args[5]);
    double *offers = PyMem_Malloc((count ? count : 1) * sizeof(double));
    if (offers == NULL)
        return PyErr_NoMemory();
    PyObject *result = NULL;
    double *terms = NULL;
    Py_buffer views[2];
    int held = 0;
    if (tuple_floats(args[5], offers, count) < 0)
        goto done;
    for (; held < 2; held++)
        if (get_buffer(args[held ? 8 : 0], &views[held], "d", 8, held, held ? "out" : "shape") < 0)
            goto done;
    Py_ssize_t rows = items(&views[0]) / 4;
    if (items(&views[0]) != 4 * rows || items(&views[1]) != count) {
        PyErr_SetString(PyExc_ValueError, "snap_fits: shape (m, 4), out one per offer");
        goto done;
    }
    terms = PyMem_Malloc((rows ? 6 * rows : 1) * sizeof(double));
    if (terms == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    /* _snap_terms: 6 k^2 v^2, t4 v^4, 4 k v, 3 k, 6 n3 v^2, n4 v^4 */
    const double *shape = views[0].buf;
    double v2 = v * v, v4 = v2 * v2;
    for (Py_ssize_t r = 0; r < rows; r++) {
        double k = shape[4 * r], t4 = shape[4 * r + 1], n3 = shape[4 * r + 2],
               n4 = shape[4 * r + 3];
        double *c = terms + 6 * r;
        c[0] = 6.0 * k * k * v2;
        c[1] = t4 * v4;
        c[2] = 4.0 * k * v;
        c[3] = 3.0 * k;
        c[4] = 6.0 * n3 * v2;
        c[5] = n4 * v4;
    }
    double *out = views[1].buf;
    for (Py_ssize_t o = 0; o < count; o++) {
        double Q = offers[o] * R, lo = 0.0, hi = 1.0;
#define FITS(lam) snap_offer_fits(terms, rows, (lam), accel, jerk, Q, R, (int)bands)
        int whole = FITS(1.0);
        for (long i = 0; i < rounds; i++) {
            double mid = 0.5 * (lo + hi);
            if (FITS(mid))
                lo = mid;
            else
                hi = mid;
        }
        double lam = whole ? 1.0 : lo;
        out[o] = FITS(0.0) ? lam : 0.0;
#undef FITS
    }
    result = Py_NewRef(Py_None);
done:
    for (int i = 0; i < held; i++)
        PyBuffer_Release(&views[i]);
    PyMem_Free(terms);
    PyMem_Free(offers);
    return result;
}

/* ------------------------------------------------------------------ helix caps */

/* planner.caps.path_caps of a curve of curvature k > 0 and torsion t under the path's
 * limits A, J, S: the room of ``_resultant`` and the snap room of ``_snap_room`` for the
 * helix's shape (k, m3, m4), the operations of ``_tangential``, ``limit`` and ``ok`` in
 * their order. */
typedef struct {
    double k, t, m3, m4, A, J, S, share; /* share: caps._TANGENTIAL_SHARE */
    double need_a, need_j, R, need, at_feed_S;
    int snap; /* S finite: the snap room is there */
} Helix;

static void
helix_tangential(const Helix *h, double v, double *a_out, double *j_out)
{
    double k = h->k, kv2 = k * v * v;
    double a_room = h->A * h->A - kv2 * kv2;
    double a_t = a_room > 0.0 ? sqrt(a_room) : -1.0;
    if (k * v > 0.0 && isfinite(h->J))
        a_t = py_min(a_t, h->J * h->share / (3.0 * k * v));
    if (!isfinite(h->J)) {
        *a_out = a_t;
        *j_out = INFINITY;
        return;
    }
    double coupling = k * v > 0.0 ? 3.0 * k * v * py_max(a_t, 0.0) : 0.0;
    double j_room = h->J * h->J - libm_pow(coupling, 2.0) -
                    libm_pow(k * h->t * pow(v, 3.0), 2.0);
    *a_out = a_t;
    *j_out = (j_room > 0.0 ? sqrt(j_room) : -1.0) - k * k * pow(v, 3.0);
}

static void
helix_snap_limit(const Helix *h, double v, double a_t, double *a_out, double *j_out)
{
    snap_limit(h->R, h->m3, h->m4, 6.0 * h->k, h->k, v, a_t, a_out, j_out);
}

static int
helix_admits(const void *context, double v)
{
    const Helix *h = context;
    double a_t, j_t;
    helix_tangential(h, v, &a_t, &j_t);
    if ((isfinite(h->need_a) && a_t < h->need_a) || (isfinite(h->need_j) && j_t < h->need_j))
        return 0;
    if (h->snap) {
        if (!(h->m4 * pow(v, 4.0) <= h->at_feed_S))
            return 0;
        double a_s, j_s;
        helix_snap_limit(h, v, INFINITY, &a_s, &j_s);
        if (!(a_s >= h->need))
            return 0;
    }
    return 1;
}

PyDoc_STRVAR(helix_caps_doc,
"helix_caps(feed, k, t, m3, m4, A, J, S, tangential_share, snap_share, snap_feed_share,\n"
"           snap_rest) -> (feed, accel, jerk)\n\n"
"planner.caps._path_caps of a curve of curvature k > 0, torsion t and shape bounds m3, m4\n"
"(``_helix_shape``) under the path limits A, J, S, with caps' shares: the feed, the\n"
"tangential acceleration and jerk caps, the very floats.");

static PyObject *
helix_caps(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    double f[12];
    if (floats(args, nargs, 12, f, "helix_caps(feed, k, t, m3, m4, A, J, S, "
               "tangential_share, snap_share, snap_feed_share, snap_rest)") < 0)
        return NULL;
    double feed = f[0];
    Helix h = {.k = f[1], .t = f[2], .m3 = f[3], .m4 = f[4], .A = f[5], .J = f[6], .S = f[7],
               .share = f[8]};
    h.need_a = h.share * h.A;
    h.need_j = h.share * h.J;
    h.snap = isfinite(h.S);
    if (h.snap) {
        h.R = (1.0 - f[9]) * h.S;
        double rest = h.k > 0.0 ? sqrt(h.R / (6.0 * h.k)) : INFINITY;
        h.need = py_min(h.need_a, f[11] * rest);
        h.at_feed_S = f[10] * h.S;
    }
    double vc = highest_admissible(feed, helix_admits, &h);
    double a_t, j_t;
    helix_tangential(&h, vc, &a_t, &j_t);
    double accel = py_min(INFINITY, a_t), jerk = py_min(INFINITY, j_t);
    if (h.snap) {
        double a_s, j_s;
        helix_snap_limit(&h, vc, accel, &a_s, &j_s);
        accel = py_min(accel, a_s);
        jerk = py_min(jerk, j_s);
    }
    return Py_BuildValue("(ddd)", vc, accel, jerk);
}

/* ------------------------------------------------------------------ arc table */

/* The bases are node_basis .. edge_basis_2 (declared before the sampler, which uses them). */

PyDoc_STRVAR(arc_table_bases_doc,
"arc_table_bases(node_basis, node_weights, edge_basis, edge_basis_2)\n\n"
"The Bernstein bases planner.blend's arc-length table uses (float64, C order): degree 6\n"
"at the Gauss nodes (m, 7) with their weights (m,), degrees 6 (e, 7) and 5 (e, 6) at the\n"
"table's e edges; m a multiple of e - 1. Copied.");

static PyObject *
arc_table_bases(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 4) {
        PyErr_SetString(PyExc_TypeError,
                        "arc_table_bases(node_basis, node_weights, edge_basis, edge_basis_2)");
        return NULL;
    }
    Py_buffer views[4];
    const char *names[4] = {"node_basis", "node_weights", "edge_basis", "edge_basis_2"};
    int held = 0;
    for (; held < 4; held++)
        if (get_buffer(args[held], &views[held], "d", 8, 0, names[held]) < 0)
            goto fail;
    Py_ssize_t m = items(&views[1]), e = items(&views[2]) / 7;
    if (m < 1 || e < 2 || items(&views[0]) != 7 * m || items(&views[2]) != 7 * e ||
        items(&views[3]) != 6 * e || m % (e - 1) != 0) {
        PyErr_SetString(PyExc_ValueError, "arc_table_bases: the bases' sizes do not match");
        goto fail;
    }
    double *copies[4];
    for (int i = 0; i < 4; i++) {
        copies[i] = PyMem_Malloc(views[i].len);
        if (copies[i] == NULL) {
            for (int j = 0; j < i; j++)
                PyMem_Free(copies[j]);
            PyErr_NoMemory();
            goto fail;
        }
        memcpy(copies[i], views[i].buf, views[i].len);
    }
    PyMem_Free(node_basis);
    PyMem_Free(node_weights);
    PyMem_Free(edge_basis);
    PyMem_Free(edge_basis_2);
    node_basis = copies[0];
    node_weights = copies[1];
    edge_basis = copies[2];
    edge_basis_2 = copies[3];
    table_nodes = m;
    table_edges = e;
    for (int i = 0; i < 4; i++)
        PyBuffer_Release(&views[i]);
    Py_RETURN_NONE;
fail:
    for (int i = 0; i < held; i++)
        PyBuffer_Release(&views[i]);
    return NULL;
}

/* Row ``row`` of basis (n + 1 columns) times the (n + 1, 3) control points, as numpy's
 * matrix product adds them up (in order, without fused multiply-adds). */
static void
basis_times(const double *basis, int n, Py_ssize_t row, const double (*control)[3],
            double out[3])
{
    const double *b = basis + row * (n + 1);
    for (int c = 0; c < 3; c++) {
        double sum = 0.0;
        for (int i = 0; i <= n; i++)
            sum += b[i] * control[i][c];
        out[c] = sum;
    }
}

/* numpy's dot of two float64 vectors of 128 (OpenBLAS's kernel on AVX-512: four
 * accumulators of eight lanes, each a chain of fused multiply-adds, their halves added,
 * then the four in order, then the lanes pairwise). The tests check it bit for bit
 * where numpy's dot is that kernel; on other processors the two may differ by an ulp. */
static ALWAYS_INLINE double
dot128(const double *x, const double *y)
{
    double acc[4][8] = {{0.0}};
    for (int i = 0; i < 128; i += 32)
        for (int k = 0; k < 4; k++)
            for (int l = 0; l < 8; l++)
                acc[k][l] = fma(x[i + 8 * k + l], y[i + 8 * k + l], acc[k][l]);
    double half[4][4], sum[4];
    for (int k = 0; k < 4; k++)
        for (int l = 0; l < 4; l++)
            half[k][l] = acc[k][l] + acc[k][l + 4];
    for (int l = 0; l < 4; l++)
        sum[l] = half[0][l] + half[1][l] + half[2][l] + half[3][l];
    return (sum[0] + sum[2]) + (sum[1] + sum[3]);
}

/* The Gauss-Legendre nodes' degree-6 bases and weights of planner.blend._curve_length
 * (128 nodes), set once by curve_length_bases. */
static double length_basis[128][7], length_weights[128];
static int length_set;

PyDoc_STRVAR(curve_length_bases_doc,
"curve_length_bases(basis, weights)\n\n"
"planner.blend's _LEN_BASIS (128, 7) and _LEN_WEIGHTS (128,), float64, for curve_length.");

static PyObject *
curve_length_bases(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 2) {
        PyErr_SetString(PyExc_TypeError, "curve_length_bases(basis, weights)");
        return NULL;
    }
    Py_buffer basis, weights;
    if (get_buffer(args[0], &basis, "d", 8, 0, "basis") < 0)
        return NULL;
    if (get_buffer(args[1], &weights, "d", 8, 0, "weights") < 0) {
        PyBuffer_Release(&basis);
        return NULL;
    }
    int fits = items(&basis) == 128 * 7 && items(&weights) == 128;
    if (fits) {
        memcpy(length_basis, basis.buf, sizeof(length_basis));
        memcpy(length_weights, weights.buf, sizeof(length_weights));
        length_set = 1;
    }
    PyBuffer_Release(&basis);
    PyBuffer_Release(&weights);
    if (!fits) {
        PyErr_SetString(PyExc_ValueError, "curve_length_bases: expected (128, 7) and (128,)");
        return NULL;
    }
    Py_RETURN_NONE;
}

/* planner.blend._curve_length(7 (control[1:] - control[:-1])) */
FMA_CLONES static double
control_length(const double (*control)[3])
{
    double first[7][3], speed[128];
    for (int i = 0; i < 7; i++)
        for (int c = 0; c < 3; c++)
            first[i][c] = 7.0 * (control[i + 1][c] - control[i][c]);
    for (int r = 0; r < 128; r++) {
        double d[3];
        for (int c = 0; c < 3; c++) {
            double sum = 0.0;
            for (int i = 0; i < 7; i++)
                sum = fma(length_basis[r][i], first[i][c], sum);
            d[c] = sum;
        }
        speed[r] = sqrt((d[0] * d[0] + d[1] * d[1]) + d[2] * d[2]);
    }
    return dot128(speed, length_weights);
}

PyDoc_STRVAR(curve_length_doc,
"curve_length(control) -> float\n\n"
"planner.blend._curve_length(7 (control[1:] - control[:-1])) of the degree-7 curve\n"
"``control`` (8, 3) float64: numpy's products (fused, in order), norms and dot, the very\n"
"float.");

static PyObject *
curve_length(PyObject *module, PyObject *arg)
{
    if (!length_set) {
        PyErr_SetString(PyExc_RuntimeError, "curve_length: curve_length_bases was not called");
        return NULL;
    }
    Py_buffer view;
    if (get_buffer(arg, &view, "d", 8, 0, "control") < 0)
        return NULL;
    if (items(&view) != 24) {
        PyBuffer_Release(&view);
        PyErr_SetString(PyExc_ValueError, "curve_length: expected control (8, 3)");
        return NULL;
    }
    double length = control_length((const double (*)[3])view.buf);
    PyBuffer_Release(&view);
    return PyFloat_FromDouble(length);
}

PyDoc_STRVAR(line_blend_doc,
"line_blend(corner, t_in, t_out, d) -> (bytes, float)\n\n"
"The control points (8, 3) float64 of the blend of a corner at ``corner`` between lines\n"
"of unit directions ``t_in`` and ``t_out`` taking ``d`` of each (planner.blend's\n"
"_line_controls: corner + (shares d) t_in + (shares d) t_out, elementwise in numpy's\n"
"order) and its length (curve_length): the very floats.");

static PyObject *
line_blend(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    static const double in[8] = {-1.0, -0.75, -0.5, -0.25, 0.0, 0.0, 0.0, 0.0};
    static const double out[8] = {0.0, 0.0, 0.0, 0.0, 0.25, 0.5, 0.75, 1.0};
    if (nargs != 4) {
        PyErr_SetString(PyExc_TypeError, "line_blend(corner, t_in, t_out, d)");
        return NULL;
    }
    if (!length_set) {
        PyErr_SetString(PyExc_RuntimeError, "line_blend: curve_length_bases was not called");
        return NULL;
    }
    double d = PyFloat_AsDouble(args[3]);
    if (d == -1.0 && PyErr_Occurred())
        return NULL;
    double v[3][3];
    const char *names[3] = {"corner", "t_in", "t_out"};
    for (int k = 0; k < 3; k++) {
        Py_buffer view;
        if (get_buffer(args[k], &view, "d", 8, 0, names[k]) < 0)
            return NULL;
        int fits = items(&view) == 3;
        if (fits)
            memcpy(v[k], view.buf, sizeof(v[k]));
        PyBuffer_Release(&view);
        if (!fits) {
            PyErr_Format(PyExc_ValueError, "line_blend: %s is 3 floats", names[k]);
            return NULL;
        }
    }
    double control[8][3];
    for (int i = 0; i < 8; i++) {
        double a = in[i] * d, b = out[i] * d;
        for (int c = 0; c < 3; c++)
            control[i][c] = (v[0][c] + a * v[1][c]) + b * v[2][c];
    }
    return Py_BuildValue("(y#d)", (const char *)control, (Py_ssize_t)sizeof(control),
                         control_length(control));
}

/* planner.blend.Blend._arc_table of the degree-7 curve ``control`` of arc length ``length``
 * into ``grid`` (3, table_edges): s at the edges (scaled to end at ``length``), ds/du and
 * d2s/du2 there. The bases must be set (arc_table_bases). */
static void
arc_table_rows(const double (*control)[3], double length, double *grid)
{
    Py_ssize_t e = table_edges, intervals = e - 1, per = table_nodes / intervals;
    double *slope = grid + e, *bend = grid + 2 * e;
    /* planner.blend._derivative_controls: 7 (q[1:] - q[:-1]), then 6 (...) */
    double first[7][3], second[6][3];
    for (int i = 0; i < 7; i++)
        for (int c = 0; c < 3; c++)
            first[i][c] = 7.0 * (control[i + 1][c] - control[i][c]);
    for (int i = 0; i < 6; i++)
        for (int c = 0; c < 3; c++)
            second[i][c] = 6.0 * (first[i + 1][c] - first[i][c]);
    /* s at the edges: the weighted speeds of each interval's nodes summed in order, then
     * their running sum from 0, scaled to end at ``length`` */
    double s = 0.0;
    grid[0] = 0.0;
    for (Py_ssize_t k = 0; k < intervals; k++) {
        double piece = 0.0;
        for (Py_ssize_t j = 0; j < per; j++) {
            Py_ssize_t node = k * per + j;
            double d1[3];
            basis_times(node_basis, 6, node, first, d1);
            piece += norm3(d1) * node_weights[node];
        }
        s += piece;
        grid[k + 1] = s;
    }
    double scale = length / grid[intervals];
    for (Py_ssize_t k = 0; k <= intervals; k++)
        grid[k] *= scale;
    /* ds/du = |C'| and d2s/du2 = (C' . C'') / |C'| (0 where C' vanishes) */
    for (Py_ssize_t k = 0; k < e; k++) {
        double d1[3], d2[3];
        basis_times(edge_basis, 6, k, first, d1);
        basis_times(edge_basis_2, 5, k, second, d2);
        slope[k] = norm3(d1);
        double along = d1[0] * d2[0] + d1[1] * d2[1] + d1[2] * d2[2];
        bend[k] = slope[k] > 0.0 ? along / slope[k] : 0.0;
    }
}

PyDoc_STRVAR(arc_table_doc,
"arc_table(control, length, out)\n\n"
"planner.blend.Blend._arc_table of the degree-7 curve ``control`` (8, 3) float64 of arc\n"
"length ``length``: s at the table's edges (scaled so that the last is ``length``), ds/du\n"
"and d2s/du2 there, into the rows of ``out`` (3, e) float64.");

static PyObject *
arc_table(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 3) {
        PyErr_SetString(PyExc_TypeError, "arc_table(control, length, out)");
        return NULL;
    }
    if (node_basis == NULL) {
        PyErr_SetString(PyExc_RuntimeError, "arc_table: arc_table_bases was not called");
        return NULL;
    }
    double length = PyFloat_AsDouble(args[1]);
    if (length == -1.0 && PyErr_Occurred())
        return NULL;
    Py_buffer control_view, out_view;
    if (get_buffer(args[0], &control_view, "d", 8, 0, "control") < 0)
        return NULL;
    if (get_buffer(args[2], &out_view, "d", 8, 1, "out") < 0) {
        PyBuffer_Release(&control_view);
        return NULL;
    }
    Py_ssize_t e = table_edges;
    if (items(&control_view) != 24 || items(&out_view) != 3 * e) {
        PyErr_Format(PyExc_ValueError, "arc_table: expected control (8, 3) and out (3, %zd)", e);
        PyBuffer_Release(&control_view);
        PyBuffer_Release(&out_view);
        return NULL;
    }
    arc_table_rows((const double (*)[3])control_view.buf, length, (double *)out_view.buf);
    PyBuffer_Release(&control_view);
    PyBuffer_Release(&out_view);
    Py_RETURN_NONE;
}

/* ------------------------------------------------------------------ module */

/* planner.junction._highest_feed(0.0, linear, room) (no quadratic, no cubic term). */
static double
highest_linear_feed(double linear, double room)
{
    if (!isfinite(room))
        return INFINITY;
    if (room <= 0.0)
        return linear > 0.0 ? 0.0 : INFINITY;
    return linear > 0.0 ? room / linear : INFINITY;
}

/* A line's direction (planner.junction.line_direction) from its end points and length:
 * 0 where it is no line of float64 end points and positive length, -1 on an error. */
static int
read_direction(PyObject *line, double out[3], double *length)
{
    double a[3], b[3];
    int got = point_attr(line, name_start, a);
    if (got > 0)
        got = point_attr(line, name_end, b);
    if (got <= 0)
        return got;
    if (float_attr(line, name_length, length) < 0)
        return -1;
    if (!(*length > 0.0))
        return 0;
    for (int k = 0; k < 3; k++)
        out[k] = (b[k] - a[k]) / *length;
    return 1;
}

PyDoc_STRVAR(line_candidate_doc,
"line_candidate(held, seg, tol, A, J, S, period, share_a, share_j, share_s)\n"
"    -> (kink, turn, d, length, kappa, rate, m3, m4), or None\n\n"
"planner.blend._candidate's geometry at a corner between two lines that move X, Y, Z\n"
"alone (no axis limits): the junction feed of the smooth family (junction_feed's path for\n"
"two such lines), |t_out - t_in|, the blend distance d (blend_distance; 0: no blend) and\n"
"_scaled_shape's length and bounds at d (where d > 0), the very floats. None where a\n"
"line has no float64 end points or no length (the Python code then answers).");

static PyObject *
line_candidate(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 10) {
        PyErr_SetString(PyExc_TypeError, "line_candidate(held, seg, tol, A, J, S, period, "
                        "share_a, share_j, share_s)");
        return NULL;
    }
    if (ls.rows[0] == NULL) {
        PyErr_SetString(PyExc_RuntimeError, "line_candidate: line_shape_table was not called");
        return NULL;
    }
    double f[8];
    if (floats(args + 2, 8, 8, f, "") < 0)
        return NULL;
    double tol = f[0], A = f[1], J = f[2], S = f[3], T = f[4];
    double share_a = f[5], share_j = f[6], share_s = f[7];
    double t_in[3], t_out[3], len_in, len_out;
    int got = read_direction(args[0], t_in, &len_in);
    if (got > 0)
        got = read_direction(args[1], t_out, &len_out);
    if (got < 0)
        return NULL;
    if (got == 0)
        Py_RETURN_NONE;
    double diff[3];
    for (int k = 0; k < 3; k++)
        diff[k] = t_out[k] - t_in[k];
    double turn = dot_norm(diff); /* junction._norm's, and _candidate's */
    /* junction_feed: a turn within the tangent chord is none */
    double kink = INFINITY;
    if (turn > ls.tangent_chord && turn != 0.0) {
        kink = py_min(kink, highest_linear_feed(turn / T, share_a * A));
        kink = py_min(kink, highest_linear_feed(turn / (T * T), share_j * J));
        kink = py_min(kink, highest_linear_feed(ls.n3_curve * turn / libm_pow(T, 3.0),
                                                share_s * S));
    }
    /* blend_distance, then _scaled_shape of line_shape at the turn angle */
    double d = 0.0, shape[5] = {0.0, 0.0, 0.0, 0.0, 0.0};
    if (!(turn <= 0.0 || turn >= ls.reversal)) {
        d = py_min(py_min(tol / (ls.middle * turn), ls.max_share * len_in),
                   ls.max_share * len_out);
        if (d > 0.0) {
            double angle = 2.0 * asin(py_min(0.5 * turn, 1.0));
            double x = angle / ls.step;
            Py_ssize_t i = (Py_ssize_t)x; /* int(): toward zero, x >= 0 */
            if (i > ls.n - 2)
                i = ls.n - 2;
            Py_ssize_t j = i + 1;
            double share = x - (double)i;
            const double *lengths = ls.rows[SHAPE_LENGTH];
            double d2 = libm_pow(d, 2.0);
            shape[0] = (lengths[i] + share * (lengths[j] - lengths[i])) * d;
            shape[1] = py_max(ls.rows[SHAPE_KAPPA][i], ls.rows[SHAPE_KAPPA][j]) / d;
            shape[2] = py_max(ls.rows[SHAPE_RATE][i], ls.rows[SHAPE_RATE][j]) / d2;
            shape[3] = py_max(ls.rows[SHAPE_M3][i], ls.rows[SHAPE_M3][j]) / d2;
            shape[4] = py_max(ls.rows[SHAPE_M4][i], ls.rows[SHAPE_M4][j]) / libm_pow(d, 3.0);
        }
    }
    return Py_BuildValue("(dddddddd)", kink, turn, d, shape[0], shape[1], shape[2], shape[3],
                         shape[4]);
}

/* An arc's end points, centre and plane axes: 1 read, 0 where a point is no float64
 * 3-vector or the axes are not three of 0..2, -1 an error. */
static int
read_arc_frame(PyObject *arc, double start[3], double end[3], double centre[3], int axis[3])
{
    int got = point_attr(arc, name_start, start);
    if (got > 0)
        got = point_attr(arc, name_end, end);
    if (got > 0)
        got = point_attr(arc, name_center, centre);
    return got > 0 ? read_axes(arc, axis) : got;
}

PyDoc_STRVAR(arc_point_at_doc,
"arc_point_at(arc, s) -> (x, y, z), or None\n\n"
"gcode.segments.Arc.point_at(s) for s below the arc's length: its point at arc length s,\n"
"the very floats (the arc's radii and length read from it); None where its points are no\n"
"float64 3-vectors.");

static PyObject *
arc_point_at(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 2) {
        PyErr_SetString(PyExc_TypeError, "arc_point_at(arc, s)");
        return NULL;
    }
    PyObject *arc = args[0];
    double s = PyFloat_AsDouble(args[1]);
    if (s == -1.0 && PyErr_Occurred())
        return NULL;
    double start[3], end[3], centre[3];
    int axis[3];
    int got = read_arc_frame(arc, start, end, centre, axis);
    if (got < 0)
        return NULL;
    if (got == 0)
        Py_RETURN_NONE;
    int p = axis[0], q = axis[1], n = axis[2];
    double L, sweep, r0, r1;
    if (float_attr(arc, name_length, &L) < 0 || float_attr(arc, name_sweep, &sweep) < 0 ||
        float_attr(arc, name_start_radius, &r0) < 0 ||
        float_attr(arc, name_end_radius, &r1) < 0)
        return NULL;
    double out[3];
    if (s >= L) { /* the end itself */
        memcpy(out, end, sizeof(out));
    }
    else {
        double u = L > 0 ? s / L : 0.0;
        double theta = atan2(start[q] - centre[q], start[p] - centre[p]) + sweep * u;
        double r = r0 + (r1 - r0) * u;
        out[p] = centre[p] + r * cos(theta);
        out[q] = centre[q] + r * sin(theta);
        out[n] = start[n] * (1.0 - u) + end[n] * u;
    }
    return Py_BuildValue("(ddd)", out[0], out[1], out[2]);
}

PyDoc_STRVAR(arc_ends_doc,
"arc_ends(arc) -> 18 floats, or None\n\n"
"planner.junction.arc_ends: the arc's unit tangent, curvature vector and d^3 p / ds^3\n"
"at its start and at its end (t0, t1, k0, k1, p3 at 0, p3 at the end, each x, y, z),\n"
"the very floats of its Python end functions (the signs of zeros too). Its radii,\n"
"mean radius, rise, length and curvature are read from the arc (math.hypot's and its\n"
"own properties' floats); None where an end point or the centre is no float64 3-vector.");

/* ``x ** 3`` of a float as Python computes it (float_pow: the power of |x|, negated for a
 * negative x). */
static double
python_cube(double x)
{
    return x < 0.0 ? -libm_pow(-x, 3.0) : libm_pow(x, 3.0);
}

static PyObject *
arc_ends(PyObject *module, PyObject *arc)
{
    double start[3], end[3], centre[3];
    int plane[3];
    int got = read_arc_frame(arc, start, end, centre, plane);
    if (got < 0)
        return NULL;
    if (got == 0)
        Py_RETURN_NONE;
    int p = plane[0], q = plane[1], n = plane[2];
    double L, sweep, radius, rise, curvature, r0, r1;
    if (float_attr(arc, name_length, &L) < 0 || float_attr(arc, name_sweep, &sweep) < 0 ||
        float_attr(arc, name_radius, &radius) < 0 || float_attr(arc, name_rise, &rise) < 0 ||
        float_attr(arc, name_max_curvature, &curvature) < 0 ||
        float_attr(arc, name_start_radius, &r0) < 0 ||
        float_attr(arc, name_end_radius, &r1) < 0)
        return NULL;
    double out[18];
    /* The tangents (junction._arc_tangent_floats). */
    double theta0 = atan2(start[q] - centre[q], start[p] - centre[p]);
    double rw = radius * sweep;
    for (int at_end = 0; at_end < 2; at_end++) {
        double u = L > 0 ? (at_end ? L : 0.0) / L : 0.0;
        double theta = theta0 + sweep * u, *t = out + 3 * at_end;
        t[p] = -rw * sin(theta);
        t[q] = rw * cos(theta);
        t[n] = rise;
        for (int k = 0; k < 3; k++)
            t[k] = L > 0 ? t[k] / L : t[k] * 0.0;
    }
    /* The curvature vectors (_arc_curvature_floats): towards the axis, the curvature long;
     * the end's distance from the axis is its radius (math.hypot of the same differences,
     * whose signs it drops). */
    for (int at_end = 0; at_end < 2; at_end++) {
        const double *point = at_end ? end : start;
        double norm = at_end ? r1 : r0, *k = out + 6 + 3 * at_end;
        k[0] = k[1] = k[2] = 0.0;
        k[p] = centre[p] - point[p];
        k[q] = centre[q] - point[q];
        if (norm > 0) {
            double scale = curvature / norm;
            for (int c = 0; c < 3; c++)
                k[c] = k[c] * scale;
        }
    }
    /* The third derivatives (_arc_third_floats). */
    for (int at_end = 0; at_end < 2; at_end++) {
        const double *point = at_end ? end : start;
        double *third = out + 12 + 3 * at_end;
        third[0] = third[1] = third[2] = 0.0;
        if ((at_end ? r1 : r0) > 0.0 && L > 0.0) {
            double w3 = python_cube(sweep / L);
            third[p] = w3 * (point[q] - centre[q]);
            third[q] = -w3 * (point[p] - centre[p]);
        }
    }
    return float_tuple(out, 18);
}

static PyMethodDef methods[] = {
    {"within", (PyCFunction)(void (*)(void))within, METH_FASTCALL, within_doc},
    {"shape", (PyCFunction)shape, METH_O, shape_doc},
    {"curve_length", (PyCFunction)curve_length, METH_O, curve_length_doc},
    {"line_blend", (PyCFunction)(void (*)(void))line_blend, METH_FASTCALL, line_blend_doc},
    {"curve_length_bases", (PyCFunction)(void (*)(void))curve_length_bases, METH_FASTCALL,
     curve_length_bases_doc},
    {"fit_windows", (PyCFunction)(void (*)(void))fit_windows, METH_FASTCALL, fit_windows_doc},
    {"longest_in", (PyCFunction)(void (*)(void))longest_in, METH_FASTCALL, longest_in_doc},
    {"reach3", (PyCFunction)(void (*)(void))reach3, METH_FASTCALL, reach3_doc},
    {"solve3", (PyCFunction)(void (*)(void))solve3, METH_FASTCALL, solve3_doc},
    {"duration3", (PyCFunction)(void (*)(void))duration3, METH_FASTCALL, duration3_doc},
    {"chord_deviation", (PyCFunction)(void (*)(void))chord_deviation, METH_FASTCALL,
     chord_deviation_doc},
    {"merge_lines", (PyCFunction)(void (*)(void))merge_lines, METH_FASTCALL, merge_lines_doc},
    {"corner_caps", (PyCFunction)(void (*)(void))corner_caps, METH_FASTCALL, corner_caps_doc},
    {"screen", (PyCFunction)(void (*)(void))screen, METH_FASTCALL, screen_doc},
    {"line_shape_table", (PyCFunction)(void (*)(void))line_shape_table, METH_FASTCALL,
     line_shape_table_doc},
    {"line_candidate", (PyCFunction)(void (*)(void))line_candidate, METH_FASTCALL,
     line_candidate_doc},
    {"rest_to_rest3", (PyCFunction)rest_to_rest3, METH_O, rest_to_rest3_doc},
    {"varying_caps", (PyCFunction)(void (*)(void))varying_caps, METH_FASTCALL, varying_caps_doc},
    {"configure", (PyCFunction)(void (*)(void))configure, METH_FASTCALL, configure_doc},
    {"arc_table_bases", (PyCFunction)(void (*)(void))arc_table_bases, METH_FASTCALL,
     arc_table_bases_doc},
    {"arc_table", (PyCFunction)(void (*)(void))arc_table, METH_FASTCALL, arc_table_doc},
    {"pack_pieces", (PyCFunction)(void (*)(void))pack_pieces, METH_FASTCALL, pack_pieces_doc},
    {"sample_packed", (PyCFunction)(void (*)(void))sample_packed, METH_FASTCALL,
     sample_packed_doc},
    {"helix_caps", (PyCFunction)(void (*)(void))helix_caps, METH_FASTCALL, helix_caps_doc},
    {"arc_ends", (PyCFunction)arc_ends, METH_O, arc_ends_doc},
    {"arc_point_at", (PyCFunction)(void (*)(void))arc_point_at, METH_FASTCALL,
     arc_point_at_doc},
    {"blend_points", (PyCFunction)(void (*)(void))blend_points, METH_FASTCALL,
     blend_points_doc},
    {"trial_constants", (PyCFunction)(void (*)(void))trial_constants, METH_FASTCALL,
     trial_constants_doc},
    {"trial_runs", (PyCFunction)(void (*)(void))trial_runs, METH_FASTCALL, trial_runs_doc},
    {"line_corner", (PyCFunction)(void (*)(void))line_corner, METH_FASTCALL, line_corner_doc},
    {"junction", (PyCFunction)(void (*)(void))junction, METH_FASTCALL, junction_doc},
    {"envelope_merge", (PyCFunction)(void (*)(void))envelope_merge, METH_FASTCALL,
     envelope_merge_doc},
    {"sample_pieces", (PyCFunction)(void (*)(void))sample_pieces, METH_FASTCALL,
     sample_pieces_doc},
    {"profile_constants", (PyCFunction)(void (*)(void))profile_constants, METH_FASTCALL,
     profile_constants_doc},
    {"integrate", (PyCFunction)(void (*)(void))integrate, METH_FASTCALL, integrate_doc},
    {"snap_fits", (PyCFunction)(void (*)(void))snap_fits, METH_FASTCALL, snap_fits_doc},
    {"blend_bases", (PyCFunction)(void (*)(void))blend_bases, METH_FASTCALL, blend_bases_doc},
    {"blend_distance", (PyCFunction)(void (*)(void))blend_distance, METH_FASTCALL,
     blend_distance_doc},
    {"blend_check", (PyCFunction)(void (*)(void))blend_check, METH_FASTCALL, blend_check_doc},
    {"blend_check_bounds", (PyCFunction)(void (*)(void))blend_check_bounds, METH_FASTCALL,
     blend_check_bounds_doc},
    {"blend_control", (PyCFunction)(void (*)(void))blend_control, METH_FASTCALL,
     blend_control_doc},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef kernel_module = {
    PyModuleDef_HEAD_INIT, "_kernel",
    "The planner's compiled kernel (planner/_kernel.c); planner.kernel chooses it or numpy.",
    -1, methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC
PyInit__kernel(void)
{
    make_binomials();
    make_dense_bases();
    if (intern_names() < 0)
        return NULL;
    return PyModule_Create(&kernel_module);
}
