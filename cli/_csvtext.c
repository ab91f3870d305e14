/* CSV text of setpoint rows, compiled: the twin of cli.output's numpy formatter
 * (``_block_text``), which stays the reference and the fallback where this module is not
 * built, and which writes the values this one leaves to it.
 *
 *   rows(groups)   the rows of ``groups``, a sequence of (array, decimals): (n, c)
 *                  C-contiguous arrays of consecutive columns, float64 with ``decimals``
 *                  places or int64 with None; bytes, or None where a value lies outside
 *                  the fixed-point range (then the numpy code writes the block)
 *
 * A float v with d places is k = rint(v * 10**d) (numpy.round's first step, in the same
 * double operations), written as k's digits with the point put in and trailing zeros
 * dropped, a minus sign where k < 0: the shortest decimal that reads back as
 * numpy.round(v, d) while k < 10**15 (cli.output's module docstring says why). Outside
 * (k >= 10**min(15, d + 8), NaN, infinities, and for d > 6 a nonzero k below 10**(d - 6),
 * which pyarrow writes in exponent notation) it returns None. An int64 is written as is
 * below 10**8 in magnitude, else None. The text is the same bytes as the numpy code's, by
 * construction: the same rounding, then integer arithmetic alone.
 *
 * The formatting runs without the interpreter lock, so a writer thread formats while the
 * planner's thread plans. Arrays come in through the buffer protocol (Python's headers
 * alone).
 */

#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

#define INLINE static inline __attribute__((always_inline))
#define MAX_GROUPS 16
#define MAX_DECIMALS 15
/* The longest value: separator, sign, 15 digits and the point; and what put_fixed may
 * write past the end. */
#define VALUE_BYTES 18
#define SLACK 32

static const double powers[MAX_DECIMALS + 1] = {
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15};

typedef struct {
    Py_buffer view;
    int decimals; /* -1: int64 */
    Py_ssize_t columns;
} Group;

/* The 8 decimal digits of k < 10**8 as bytes 0..9 of a word, the most significant in the
 * lowest byte (the first in memory on a little-endian machine, which the callers check):
 * the 4-digit halves in 32-bit lanes, then their 2-digit halves in 16-bit lanes, then
 * their digits in bytes, divided by 100 and by 10 as multiplications (exact below 10**4
 * and 10**2). */
INLINE uint64_t
eight_digits(uint32_t k)
{
    uint64_t hi = k / 10000, lo = k - 10000 * hi;
    uint64_t y = hi | (lo << 32);
    uint64_t y_hi = ((y * 10486) >> 20) & 0x0000007F0000007FULL;
    uint64_t z = y_hi | ((y - 100 * y_hi) << 16);
    uint64_t z_hi = ((z * 103) >> 10) & 0x000F000F000F000FULL;
    return z_hi | ((z - 10 * z_hi) << 8);
}

/* Bytes first.. of the 16-byte string (a, b) (first < 16), as two words. */
INLINE void
shift_down(uint64_t a, uint64_t b, int first, uint64_t *out_a, uint64_t *out_b)
{
    if (first == 0) {
        *out_a = a;
        *out_b = b;
    } else if (first < 8) {
        *out_a = (a >> (8 * first)) | (b << (64 - 8 * first));
        *out_b = b >> (8 * first);
    } else {
        *out_a = b >> (8 * (first - 8));
        *out_b = 0;
    }
}

static const uint64_t ascii_zeros = 0x3030303030303030ULL;

/* k < 10**16 at out as an integer part and, for d > 0, the point and d places with
 * trailing zeros dropped (no point where they all are); returns the end. Writes up to 16
 * bytes past the end (the callers leave room: ``SLACK``). */
INLINE char *
put_fixed(char *out, uint64_t k, int d)
{
    uint64_t top = k / 100000000;
    uint64_t a = eight_digits((uint32_t)top), b = eight_digits((uint32_t)(k - 100000000 * top));
    int point = 16 - d;
    /* leading zero digits: the lowest zero bytes (a digit word's zero bytes are 0, not '0') */
    int zeros = a ? __builtin_ctzll(a) / 8 : (b ? 8 + __builtin_ctzll(b) / 8 : 16);
    int first = zeros < point - 1 ? zeros : point - 1;
    uint64_t wa, wb;
    shift_down(a, b, first, &wa, &wb);
    wa += ascii_zeros;
    wb += ascii_zeros;
    memcpy(out, &wa, 8);
    memcpy(out + 8, &wb, 8);
    out += point - first;
    if (d > 0) {
        /* trailing zero digits: the highest zero bytes */
        int trailing = b ? __builtin_clzll(b) / 8 : (a ? 8 + __builtin_clzll(a) / 8 : 16);
        int last = 16 - trailing;
        if (last > point) {
            shift_down(a, b, point, &wa, &wb);
            wa += ascii_zeros;
            wb += ascii_zeros;
            *out = '.';
            memcpy(out + 1, &wa, 8);
            memcpy(out + 9, &wb, 8);
            out += 1 + last - point;
        }
    }
    return out;
}

/* rint(y) in the default rounding mode (to nearest, ties to even), as numpy.rint: adding
 * and taking away 2**52 leaves the integer nearest to y where |y| < 2**52. */
INLINE double
round_even(double y)
{
    if (fabs(y) < 0x1p52)
        return y >= 0.0 ? (y + 0x1p52) - 0x1p52 : (y - 0x1p52) + 0x1p52;
    return rint(y);
}

/* One float with d places at out (after the separator); NULL where it is outside the range. */
INLINE char *
put_float(char *out, double v, int d, double upper, double tiny)
{
    double k = round_even(v * powers[d]);
    double a = fabs(k);
    if (!(a < upper) || (d > 6 && a > 0.0 && a < tiny))
        return NULL;
    if (k < 0.0)
        *out++ = '-';
    return put_fixed(out, (uint64_t)a, d);
}

INLINE char *
put_int(char *out, int64_t v)
{
    if (v <= -100000000 || v >= 100000000)
        return NULL;
    if (v < 0) {
        *out++ = '-';
        v = -v;
    }
    return put_fixed(out, (uint64_t)v, 0);
}

/* The rows at text (room enough); the end, or NULL where a value is outside the range. */
static char *
format_rows(char *text, const Group *groups, int count, Py_ssize_t n)
{
    double upper[MAX_GROUPS], tiny[MAX_GROUPS];
    for (int g = 0; g < count; g++) {
        int d = groups[g].decimals;
        if (d >= 0) {
            upper[g] = powers[d + 8 < MAX_DECIMALS ? d + 8 : MAX_DECIMALS];
            tiny[g] = d > 6 ? powers[d - 6] : 0.0;
        }
    }
    char *out = text;
    for (Py_ssize_t r = 0; r < n; r++) {
        int first = 1;
        for (int g = 0; g < count; g++) {
            const Group *group = &groups[g];
            Py_ssize_t c = group->columns;
            for (Py_ssize_t j = 0; j < c; j++) {
                if (!first)
                    *out++ = ',';
                first = 0;
                if (group->decimals < 0)
                    out = put_int(out, ((const int64_t *)group->view.buf)[r * c + j]);
                else
                    out = put_float(out, ((const double *)group->view.buf)[r * c + j],
                                    group->decimals, upper[g], tiny[g]);
                if (out == NULL)
                    return NULL;
            }
        }
        *out++ = '\n';
    }
    return out;
}

static int
read_group(PyObject *item, Group *group, Py_ssize_t *rows)
{
    PyObject *array, *decimals;
    if (!PyTuple_Check(item) || PyTuple_GET_SIZE(item) != 2) {
        PyErr_SetString(PyExc_TypeError, "rows: expected (array, decimals) pairs");
        return -1;
    }
    array = PyTuple_GET_ITEM(item, 0);
    decimals = PyTuple_GET_ITEM(item, 1);
    if (decimals == Py_None) {
        group->decimals = -1;
    } else {
        long d = PyLong_AsLong(decimals);
        if (d == -1 && PyErr_Occurred())
            return -1;
        if (d < 0 || d > MAX_DECIMALS) {
            PyErr_Format(PyExc_ValueError, "rows: decimals must lie in 0..%d, got %ld",
                         MAX_DECIMALS, d);
            return -1;
        }
        group->decimals = (int)d;
    }
    if (PyObject_GetBuffer(array, &group->view, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0)
        return -1;
    const char *format = group->view.format ? group->view.format : "";
    char code = *format ? format[strlen(format) - 1] : '\0';
    int ok = group->view.itemsize == 8 && group->view.ndim == 2 &&
             (group->decimals < 0 ? (code == 'l' || code == 'q') : code == 'd');
    if (!ok) {
        PyErr_Format(PyExc_TypeError, "rows: expected a 2-d contiguous array of %s, got '%s'",
                     group->decimals < 0 ? "int64" : "float64", format);
        PyBuffer_Release(&group->view);
        return -1;
    }
    if (*rows >= 0 && group->view.shape[0] != *rows) {
        PyErr_SetString(PyExc_ValueError, "rows: the groups have different row counts");
        PyBuffer_Release(&group->view);
        return -1;
    }
    *rows = group->view.shape[0];
    group->columns = group->view.shape[1];
    return 0;
}

PyDoc_STRVAR(rows_doc,
"rows(groups) -> bytes | None\n\n"
"The CSV rows of groups, (array, decimals) pairs of consecutive columns; None where a\n"
"value is outside the fixed-point range.");

static PyObject *
rows(PyObject *module, PyObject *arg)
{
    PyObject *seq = PySequence_Fast(arg, "rows: expected a sequence of groups");
    if (seq == NULL)
        return NULL;
    Py_ssize_t count = PySequence_Fast_GET_SIZE(seq);
    if (count < 1 || count > MAX_GROUPS) {
        Py_DECREF(seq);
        return PyErr_Format(PyExc_ValueError, "rows: expected 1 to %d groups, got %zd",
                            MAX_GROUPS, count);
    }
    Group groups[MAX_GROUPS];
    Py_ssize_t n = -1, width = 0;
    int held = 0;
    PyObject *result = NULL;
    for (; held < count; held++) {
        if (read_group(PySequence_Fast_GET_ITEM(seq, held), &groups[held], &n) < 0)
            goto done;
        width += groups[held].columns;
    }
    size_t room = (size_t)n * (size_t)(width * VALUE_BYTES + 1) + SLACK;
    result = PyBytes_FromStringAndSize(NULL, (Py_ssize_t)room);
    if (result == NULL)
        goto done;
    char *text = PyBytes_AS_STRING(result), *end;
    Py_BEGIN_ALLOW_THREADS
    end = format_rows(text, groups, held, n);
    Py_END_ALLOW_THREADS
    if (end == NULL) {
        Py_DECREF(result);
        result = Py_NewRef(Py_None);
    } else if (_PyBytes_Resize(&result, end - text) < 0) {
        result = NULL;
    }
done:
    for (int g = 0; g < held; g++)
        PyBuffer_Release(&groups[g].view);
    Py_DECREF(seq);
    return result;
}

static PyMethodDef methods[] = {
    {"rows", (PyCFunction)rows, METH_O, rows_doc},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef csvtext_module = {
    PyModuleDef_HEAD_INIT, "_csvtext",
    "CSV text of setpoint rows, compiled (cli.output's numpy formatter is its twin).", -1,
    methods,
};

PyMODINIT_FUNC
PyInit__csvtext(void)
{
#if !defined(__BYTE_ORDER__) || __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "cli/_csvtext.c writes digit words little-endian"
#endif
    return PyModule_Create(&csvtext_module);
}
