/* The classification of one frame's FOAs under the rot2 task, in one pass (pgv.perceptibility.classify). */
#include "kernels.h"

/* The product of the two singular values of a (k, 2) matrix from det(JᵀJ) and trace(JᵀJ), with measure.py's rank
 * rule: 0 when sigma_min <= rank_rtol * sigma_max. */
static double omega_from_gram(double det, double trace, double rank_rtol) {
    if (!(det > 0.0)) return 0.0;
    double disc = trace * trace - 4.0 * det;
    double big = 0.5 * (trace + sqrt(disc > 0.0 ? disc : 0.0));  /* sigma_max^2 */
    double small = det / big;                                   /* sigma_min^2 */
    return small > rank_rtol * rank_rtol * big ? sqrt(det) : 0.0;
}

/*
 * classify_rot2(normalized, n, fx, fy, rank_rtol, vertices, n_vertices, individual, without)
 *
 * The perceptibilities classify_vertices needs of n FOAs under the rot2 task (jacobian.py's J_rot, two columns):
 *
 *   individual (n,)   each point's |det J_i| = fx fy (1 + x^2 + y^2), the closed form of jacobian.py's docstring;
 *   overall           (returned) sqrt(det(JᵀJ)) of the 2n stacked rows, det(JᵀJ) by Cauchy-Binet: the sum of the
 *                     squared 2 x 2 minors of J, pairs of rows (a sum of squares: nothing cancels; the minor of a
 *                     point's own two rows is its closed form);
 *   without (V,)      omega of all points but vertex j, for each of the V hull vertices: the minors not touching j's
 *                     rows, i.e. the whole sum less j's share; where that share is 99% of the sum or more, the
 *                     remaining minors summed afresh.
 *
 * normalized: (n, 2) float64 (x, y) = ((u - cx) / fx, (v - cy) / fy) from Camera.to_normalized; vertices: (V,) int64
 * indices of the points (the hull's, from hull.c). Perceptibilities agree with measure.py's SVDs to round-off.
 */
PyObject *pgv_classify_rot2(PyObject *self, PyObject *args) {
    Py_buffer nrm_b, ver_b, ind_b, wo_b;
    Py_ssize_t n, nv;
    double fx, fy, rank_rtol;
    (void)self;
    if (!PyArg_ParseTuple(args, "y*ndddy*nw*w*", &nrm_b, &n, &fx, &fy, &rank_rtol, &ver_b, &nv, &ind_b, &wo_b))
        return NULL;
    PyObject *result = NULL;
    double *rows = NULL;
    if (n < 0 || nv < 0 || nv > n) {
        PyErr_SetString(PyExc_ValueError, "classify_rot2: needs n >= 0 and 0 <= n_vertices <= n");
        goto done;
    }
    Py_ssize_t vec = n * (Py_ssize_t)sizeof(double);
    if (pgv_check_size(&nrm_b, 2 * vec, "normalized") < 0 ||
        pgv_check_size(&ver_b, nv * (Py_ssize_t)sizeof(int64_t), "vertices") < 0 ||
        pgv_check_size(&ind_b, vec, "individual") < 0 ||
        pgv_check_size(&wo_b, nv * (Py_ssize_t)sizeof(double), "without") < 0)
        goto done;
    const double *xy = (const double *)nrm_b.buf;
    const int64_t *vertices = (const int64_t *)ver_b.buf;
    double *individual = (double *)ind_b.buf, *without = (double *)wo_b.buf;
    for (Py_ssize_t v = 0; v < nv; v++) {
        if (vertices[v] < 0 || vertices[v] >= n) {
            PyErr_SetString(PyExc_ValueError, "classify_rot2: a vertex index outside [0, n)");
            goto done;
        }
    }
    Py_ssize_t k = 2 * n;
    /* J (2n, 2), rows interleaved point by point; each row's squared norm; each row's sum of squared minors with
     * every other row (row_share, for the leave-one-out shares); each point's own minor squared (own2). */
    rows = (double *)malloc((size_t)(4 * k + n + 1) * sizeof(double));
    if (rows == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    double *J = rows, *norm2 = rows + 2 * k, *row_share = rows + 3 * k, *own2 = rows + 4 * k;
    double overall = 0.0;
    Py_BEGIN_ALLOW_THREADS
    double det = 0.0, trace = 0.0;
    for (Py_ssize_t i = 0; i < n; i++) {
        double x = xy[2 * i], y = xy[2 * i + 1];
        double *r0 = J + 4 * i, *r1 = r0 + 2;
        r0[0] = x * y * fx;          /* wx: (x y, 1 + y^2), wy: (-(1 + x^2), -x y), rows scaled by (fx, fy) */
        r0[1] = -(1.0 + x * x) * fx;
        r1[0] = (1.0 + y * y) * fy;
        r1[1] = -(x * y) * fy;
        double own = fx * fy * (1.0 + x * x + y * y);
        own2[i] = own * own;
        norm2[2 * i] = r0[0] * r0[0] + r0[1] * r0[1];
        norm2[2 * i + 1] = r1[0] * r1[0] + r1[1] * r1[1];
        individual[i] = omega_from_gram(own2[i], norm2[2 * i] + norm2[2 * i + 1], rank_rtol);
        row_share[2 * i] = row_share[2 * i + 1] = own2[i];
    }
    for (Py_ssize_t r = 0; r < k; r++) {
        trace += norm2[r];
        for (Py_ssize_t s = (r | 1) + 1; s < k; s++) {  /* rows of later points */
            double m = J[2 * r] * J[2 * s + 1] - J[2 * r + 1] * J[2 * s];
            row_share[r] += m * m;
            row_share[s] += m * m;
        }
    }
    for (Py_ssize_t r = 0; r < k; r++) det += row_share[r];
    /* Each pair of rows was counted in both its rows' shares: det is half the sum. */
    det *= 0.5;
    overall = k == 0 ? 0.0 : omega_from_gram(det, trace, rank_rtol);
    for (Py_ssize_t v = 0; v < nv; v++) {
        Py_ssize_t j = (Py_ssize_t)vertices[v], a = 2 * j, b = a + 1;
        /* j's share: the minors with a row of j, its own counted once. */
        double share = row_share[a] + row_share[b] - own2[j];
        double left = det - share, left_trace = trace - norm2[a] - norm2[b];
        if (!(left > 0.01 * det)) {  /* j holds most of the sum: the rest afresh, nothing subtracted */
            left = 0.0;
            left_trace = 0.0;
            for (Py_ssize_t r = 0; r < k; r++) {
                if (r == a || r == b) continue;
                left_trace += norm2[r];
                if (r % 2 == 0) left += own2[r / 2];  /* the minor of point r / 2's own two rows */
                for (Py_ssize_t s = (r | 1) + 1; s < k; s++) {
                    if (s == a || s == b) continue;
                    double m = J[2 * r] * J[2 * s + 1] - J[2 * r + 1] * J[2 * s];
                    left += m * m;
                }
            }
        }
        without[v] = omega_from_gram(left, left_trace, rank_rtol);
    }
    Py_END_ALLOW_THREADS
    result = PyFloat_FromDouble(overall);
done:
    free(rows);
    PyBuffer_Release(&nrm_b);
    PyBuffer_Release(&ver_b);
    PyBuffer_Release(&ind_b);
    PyBuffer_Release(&wo_b);
    return result;
}
