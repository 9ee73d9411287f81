/* The tracker's gated matching cost (pgv.perceptibility.tracking.FoaTracker._match). */
#include "kernels.h"
/* The numpy version's float64 operations, in its order, to the bit. */
#include "exact_fp.h"

/*
 * gated_cost(colour_a, colour_b, xy_a, xy_b, n, m, colour_factor, colour_scale, position_factor, position_scale,
 *            gate, no_match, out)
 *
 * The (n, m) cost of matching each of n FOAs (rows) to each of m candidates (columns), as tracking._gated_cost_numpy:
 *
 *     cost = colour_factor * |colour_a_i - colour_b_j| / colour_scale
 *            + position_factor * |xy_a_i - xy_b_j| / position_scale,
 *
 * each distance the square root of the squared differences added in order of the coordinate, in float64 (the
 * colours (n, 3) and (m, 3) float32, already through tanh; the positions (n, 2) and (m, 2) float64, pixels), and
 * no_match wherever the cost is not <= gate. out: (n, m) float64.
 */
PyObject *pgv_gated_cost(PyObject *self, PyObject *args) {
    Py_buffer ca_b, cb_b, pa_b, pb_b, out_b;
    Py_ssize_t n, m;
    double colour_factor, colour_scale, position_factor, position_scale, gate, no_match;
    (void)self;
    if (!PyArg_ParseTuple(args, "y*y*y*y*nnddddddw*", &ca_b, &cb_b, &pa_b, &pb_b, &n, &m, &colour_factor,
                          &colour_scale, &position_factor, &position_scale, &gate, &no_match, &out_b))
        return NULL;
    PyObject *result = NULL;
    if (n < 0 || m < 0) {
        PyErr_SetString(PyExc_ValueError, "gated_cost: needs n, m >= 0");
        goto done;
    }
    if (pgv_check_size(&ca_b, 3 * n * (Py_ssize_t)sizeof(float), "colour_a") < 0 ||
        pgv_check_size(&cb_b, 3 * m * (Py_ssize_t)sizeof(float), "colour_b") < 0 ||
        pgv_check_size(&pa_b, 2 * n * (Py_ssize_t)sizeof(double), "xy_a") < 0 ||
        pgv_check_size(&pb_b, 2 * m * (Py_ssize_t)sizeof(double), "xy_b") < 0 ||
        pgv_check_size(&out_b, n * m * (Py_ssize_t)sizeof(double), "out") < 0)
        goto done;
    const float *ca = (const float *)ca_b.buf, *cb = (const float *)cb_b.buf;
    const double *pa = (const double *)pa_b.buf, *pb = (const double *)pb_b.buf;
    double *out = (double *)out_b.buf;
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t i = 0; i < n; i++) {
        double a0 = ca[3 * i], a1 = ca[3 * i + 1], a2 = ca[3 * i + 2], ax = pa[2 * i], ay = pa[2 * i + 1];
        for (Py_ssize_t j = 0; j < m; j++) {
            double d0 = a0 - (double)cb[3 * j], d1 = a1 - (double)cb[3 * j + 1], d2 = a2 - (double)cb[3 * j + 2];
            double colour = sqrt((d0 * d0 + d1 * d1) + d2 * d2);
            double dx = ax - pb[2 * j], dy = ay - pb[2 * j + 1];
            double position = sqrt(dx * dx + dy * dy);
            double cost = colour_factor * colour / colour_scale + position_factor * position / position_scale;
            out[i * m + j] = cost <= gate ? cost : no_match;
        }
    }
    Py_END_ALLOW_THREADS
    result = Py_None;
    Py_INCREF(result);
done:
    PyBuffer_Release(&ca_b);
    PyBuffer_Release(&cb_b);
    PyBuffer_Release(&pa_b);
    PyBuffer_Release(&pb_b);
    PyBuffer_Release(&out_b);
    return result;
}
