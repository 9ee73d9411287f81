/*
 * pgv.perceptibility._kernels: seven per-frame passes of pgv's method, compiled. This file defines the module; each
 * pass is in the source file of its topic (kernels.h).
 *
 * Each is the algorithm of its numpy (and OpenCV) reference implementation, which stays in the package and tests
 * it (tests/test_kernels.py); pgv.perceptibility.kernels chooses between the two (design section 12):
 *
 *   local_kmeans         SLIC's local k-means (pgv.perceptibility.superpixels._kmeans_numpy): each pixel
 *                        chooses among the 2 x 2 grid seeds nearest to it; returns the per-superpixel sums.
 *   normalization_sums   what Itti's N(.) needs of each map (pgv.perceptibility.attention._normalization_factors):
 *                        its maximum, and the count and sum of its local maxima above a threshold.
 *   centre_surround      steps 4-6 of the saliency map up to the sum level (attention.saliency_from_lab): feature
 *                        maps, N(.), conspicuity maps, N(.) again, their weighted sum.
 *   assignment           the tracker's one-to-one matching (pgv.perceptibility.assignment): SciPy's shortest
 *                        augmenting path algorithm, the same pairs.
 *   gated_cost           the tracker's matching cost of every FOA and candidate, gated (tracking.FoaTracker._match).
 *   hull                 the convex hull of the FOAs and its centre (pgv.perceptibility.hull), to the bit.
 *   classify_rot2        the perceptibilities the classification needs of the FOAs under the rot2 task
 *                        (classify.classify_vertices): individual, overall and leave-one-out.
 *
 * The numpy versions are batched matrix products, morphology and small OpenCV calls: at the attention resolution
 * (~128 x 72 px) their time is mostly the per-call cost of ~60 numpy and OpenCV calls a frame. Here each is one
 * pass. Arrays come in and go out through the buffer protocol (C-contiguous, checked by the Python wrapper and
 * again here by size), so the module needs numpy neither to build nor to import. The arithmetic follows the
 * numpy versions' (float32 where they are float32, float64 sums); where the order of additions differs, results
 * differ by round-off, and a pixel within round-off of two seeds may choose otherwise: tests bound how often.
 */
#include "kernels.h"

int pgv_check_size(const Py_buffer *buffer, Py_ssize_t expected, const char *name) {
    if (buffer->len != expected) {
        PyErr_Format(PyExc_ValueError, "%s: expected %zd bytes, got %zd", name, expected, buffer->len);
        return -1;
    }
    return 0;
}

static PyMethodDef methods[] = {
    {"local_kmeans", pgv_local_kmeans, METH_VARARGS,
     "local_kmeans(lab, saliency, h, w, step, compactness, n_iter, sums_out, labels_out_or_None, work): SLIC's local "
     "k-means into sums_out (gy * gx, 7) float64 (see pgv.perceptibility.kernels)."},
    {"normalization_sums", pgv_normalization_sums, METH_VARARGS,
     "normalization_sums(maps, n, rows, h, w, peak_threshold, out): per map (maximum, count and sum of its local "
     "maxima above the threshold) into out (n, 3) float64 (see pgv.perceptibility.kernels)."},
    {"centre_surround", pgv_centre_surround, METH_VARARGS,
     "centre_surround(levels, shapes, pairs, sum_h, sum_w, peak_threshold, weights, out): attention's feature, "
     "conspicuity and weighted saliency maps at the sum level into out (see pgv.perceptibility.kernels)."},
    {"assignment", pgv_assignment, METH_VARARGS,
     "assignment(cost, n, m, col4row): each row's column in the least-cost one-to-one assignment of a wide (n <= m) "
     "float64 cost matrix, as SciPy's linear_sum_assignment (see pgv.perceptibility.assignment)."},
    {"gated_cost", pgv_gated_cost, METH_VARARGS,
     "gated_cost(colour_a, colour_b, xy_a, xy_b, n, m, colour_factor, colour_scale, position_factor, position_scale, "
     "gate, no_match, out): the tracker's gated colour + position cost (n, m) into out (see "
     "pgv.perceptibility.tracking)."},
    {"hull", pgv_hull, METH_VARARGS,
     "hull(points, n, collinear_rtol, vertices, centre): the convex hull's vertices and polygon centre of n points, "
     "as pgv.perceptibility.hull's; returns the number of vertices."},
    {"classify_rot2", pgv_classify_rot2, METH_VARARGS,
     "classify_rot2(normalized, n, fx, fy, rank_rtol, vertices, n_vertices, individual, without): the rot2 "
     "classification's perceptibilities of n points and of each hull vertex left out; returns the overall one (see "
     "pgv.perceptibility.classify)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    .m_base = PyModuleDef_HEAD_INIT,
    .m_name = "_kernels",
    .m_doc = "Compiled per-frame passes of pgv's method (see pgv.perceptibility.kernels).",
    .m_size = -1,
    .m_methods = methods,
};

PyMODINIT_FUNC PyInit__kernels(void) {
    PyObject *m = PyModule_Create(&module);
    if (m != NULL && PyModule_AddIntConstant(m, "VERSION", PGV_KERNELS_VERSION) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
