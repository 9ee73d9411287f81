/* The classification of one frame's FOAs under the rot2 task, in one pass (pgv.perceptibility.classify). */
#include "kernels.h"

/*
 * The hull's turn test and centroid below must be the float64 operations of hull.py, in its order (the tests hold
 * the two to the bit): no reassociation in this file, whatever the flags of the others.
 */
#if defined(__clang__)
#pragma clang fp reassociate(off)
#elif defined(__GNUC__)
#pragma GCC optimize("no-associative-math")
#endif

typedef struct {
    double x, y;
    Py_ssize_t i;
} sorted_point;

/* Python's sorted() of (x, y, index) tuples: by x, then y, then index (each point's index is unique). */
static int compare_points(const void *pa, const void *pb) {
    const sorted_point *a = (const sorted_point *)pa, *b = (const sorted_point *)pb;
    if (a->x < b->x) return -1;
    if (a->x > b->x) return 1;
    if (a->y < b->y) return -1;
    if (a->y > b->y) return 1;
    return (a->i > b->i) - (a->i < b->i);
}

/* numpy's pairwise sum of a float64 array (np.add.reduce of a contiguous array): the same additions in the same
 * order, so the same result to the bit. */
static double pairwise_sum(const double *a, Py_ssize_t n) {
    if (n < 8) {
        double res = 0.0;
        for (Py_ssize_t i = 0; i < n; i++) res += a[i];
        return res;
    }
    if (n <= 128) {
        double r[8];
        Py_ssize_t i;
        for (int j = 0; j < 8; j++) r[j] = a[j];
        for (i = 8; i < n - (n % 8); i += 8)
            for (int j = 0; j < 8; j++) r[j] += a[i + j];
        double res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for (; i < n; i++) res += a[i];
        return res;
    }
    Py_ssize_t n2 = n / 2;
    n2 -= n2 % 8;
    return pairwise_sum(a, n2) + pairwise_sum(a + n2, n - n2);
}

/* One monotone chain over `order` (hull._chain): only strict left turns in raw (x, y) are kept. Returns its length. */
static Py_ssize_t chain(const double *p, const Py_ssize_t *order, Py_ssize_t n, double rtol, Py_ssize_t *out) {
    Py_ssize_t len = 0;
    for (Py_ssize_t k = 0; k < n; k++) {
        Py_ssize_t b = order[k];
        double xb = p[2 * b], yb = p[2 * b + 1];
        while (len >= 2) {
            Py_ssize_t o = out[len - 2], a = out[len - 1];
            double xo = p[2 * o], yo = p[2 * o + 1], xa = p[2 * a], ya = p[2 * a + 1];
            double cross = (xa - xo) * (yb - yo) - (ya - yo) * (xb - xo);
            double na = hypot(xa - xo, ya - yo), nb = hypot(xb - xo, yb - yo);
            if (cross > rtol * na * nb) break;
            len--;
        }
        out[len++] = b;
    }
    return len;
}

/* hull._vertices: the hull's vertices into `vertices`, counter-clockwise on the image from the leftmost (topmost of
 * those); returns their number, 0 for a degenerate hull, -1 when out of memory. */
static Py_ssize_t hull(const double *p, Py_ssize_t n, double rtol, int64_t *vertices) {
    sorted_point *sorted = (sorted_point *)malloc((size_t)(n + 1) * sizeof(sorted_point));
    Py_ssize_t *work = (Py_ssize_t *)malloc((size_t)(4 * n + 2) * sizeof(Py_ssize_t));
    if (sorted == NULL || work == NULL) {
        free(sorted);
        free(work);
        return -1;
    }
    Py_ssize_t *distinct = work, *reversed = work + n, *lower = work + 2 * n, *upper = work + 3 * n + 1;
    for (Py_ssize_t i = 0; i < n; i++) {
        sorted[i].x = p[2 * i];
        sorted[i].y = p[2 * i + 1];
        sorted[i].i = i;
    }
    qsort(sorted, (size_t)n, sizeof(sorted_point), compare_points);
    Py_ssize_t nd = 0;
    for (Py_ssize_t k = 0; k < n; k++) {  /* of equal points (0.0 and -0.0 equal) the lowest index, first in order */
        if (nd == 0 || sorted[k].x != p[2 * distinct[nd - 1]] || sorted[k].y != p[2 * distinct[nd - 1] + 1])
            distinct[nd++] = sorted[k].i;
    }
    Py_ssize_t count = 0;
    if (nd >= 3) {
        for (Py_ssize_t k = 0; k < nd; k++) reversed[k] = distinct[nd - 1 - k];
        Py_ssize_t nl = chain(p, distinct, nd, rtol, lower);
        Py_ssize_t nu = chain(p, reversed, nd, rtol, upper);
        /* ring = lower[:-1] + upper[:-1], turned to counter-clockwise on screen keeping its start. */
        Py_ssize_t ring = (nl - 1) + (nu - 1);
        if (ring >= 3) {
            vertices[0] = lower[0];
            for (Py_ssize_t k = 1; k < ring; k++) {
                Py_ssize_t r = ring - k;
                vertices[k] = r < nl - 1 ? lower[r] : upper[r - (nl - 1)];
            }
            count = ring;
        }
    }
    free(sorted);
    free(work);
    return count;
}

/* hull.polygon_centre: the shoelace centroid relative to the first vertex, the three sums numpy's. -1 on no memory. */
static int polygon_centre(const double *p, const int64_t *vertices, Py_ssize_t nv, double *centre) {
    double *terms = (double *)malloc((size_t)(3 * nv) * sizeof(double));
    if (terms == NULL) return -1;
    double *tx = terms, *ty = terms + nv, *cross = terms + 2 * nv;
    double ox = p[2 * vertices[0]], oy = p[2 * vertices[0] + 1];
    for (Py_ssize_t k = 0; k < nv; k++) {
        Py_ssize_t a = (Py_ssize_t)vertices[k], b = (Py_ssize_t)vertices[(k + 1) % nv];
        double xi = p[2 * a] - ox, yi = p[2 * a + 1] - oy, xn = p[2 * b] - ox, yn = p[2 * b + 1] - oy;
        double c = xi * yn - xn * yi;
        cross[k] = c;
        tx[k] = (xi + xn) * c;
        ty[k] = (yi + yn) * c;
    }
    double area3 = 3.0 * pairwise_sum(cross, nv);
    centre[0] = ox + pairwise_sum(tx, nv) / area3;
    centre[1] = oy + pairwise_sum(ty, nv) / area3;
    free(terms);
    return 0;
}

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
 * classify_rot2(points, normalized, n, fx, fy, collinear_rtol, rank_rtol, individual, vertices, without, centre)
 *
 * What classify_vertices needs of n FOAs under the rot2 task (jacobian.py's J_rot, two columns), in one pass:
 *
 *   individual (n,)   each point's |det J_i| = fx fy (1 + x^2 + y^2), the closed form of jacobian.py's docstring;
 *   overall           sqrt(det(JᵀJ)) of the 2n stacked rows, det(JᵀJ) by Cauchy-Binet: the sum of the squared
 *                     2 x 2 minors of J, pairs of rows (a sum of squares: nothing cancels; the minor of a point's
 *                     own two rows is its closed form);
 *   vertices (V,)     the convex hull's vertices, hull.py's algorithm and float64 operations, to the bit;
 *   without (V,)      omega of all points but vertex j: the minors not touching j's rows, i.e. the whole sum less
 *                     j's share; where that share is 99% of the sum or more, the remaining minors summed afresh;
 *   centre (2,)       hull.polygon_centre of the vertices, to the bit (the mean of the points when there is no hull
 *                     is left to the caller: V = 0).
 *
 * points: (n, 2) float64 pixels (the hull's); normalized: (n, 2) float64 (x, y) = ((u - cx) / fx, (v - cy) / fy)
 * from Camera.to_normalized. Returns (overall, V). Perceptibilities agree with measure.py's SVDs to round-off.
 */
PyObject *pgv_classify_rot2(PyObject *self, PyObject *args) {
    Py_buffer pts_b, nrm_b, ind_b, ver_b, wo_b, cen_b;
    Py_ssize_t n;
    double fx, fy, collinear_rtol, rank_rtol;
    (void)self;
    if (!PyArg_ParseTuple(args, "y*y*nddddw*w*w*w*", &pts_b, &nrm_b, &n, &fx, &fy, &collinear_rtol, &rank_rtol,
                          &ind_b, &ver_b, &wo_b, &cen_b))
        return NULL;
    PyObject *result = NULL;
    double *rows = NULL;
    if (n < 0) {
        PyErr_SetString(PyExc_ValueError, "classify_rot2: needs n >= 0");
        goto done;
    }
    Py_ssize_t vec = n * (Py_ssize_t)sizeof(double);
    if (pgv_check_size(&pts_b, 2 * vec, "points") < 0 || pgv_check_size(&nrm_b, 2 * vec, "normalized") < 0 ||
        pgv_check_size(&ind_b, vec, "individual") < 0 ||
        pgv_check_size(&ver_b, n * (Py_ssize_t)sizeof(int64_t), "vertices") < 0 ||
        pgv_check_size(&wo_b, vec, "without") < 0 || pgv_check_size(&cen_b, 2 * (Py_ssize_t)sizeof(double), "centre") < 0)
        goto done;
    const double *p = (const double *)pts_b.buf, *xy = (const double *)nrm_b.buf;
    double *individual = (double *)ind_b.buf, *without = (double *)wo_b.buf, *centre = (double *)cen_b.buf;
    int64_t *vertices = (int64_t *)ver_b.buf;
    Py_ssize_t k = 2 * n;
    /* J (2n, 2), rows interleaved point by point; then each row's squared norm; then each row's sum of squared
     * minors with every other row (row_share), for the leave-one-out shares. */
    rows = (double *)malloc((size_t)(4 * k + 1) * sizeof(double));
    if (rows == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    double *J = rows, *norm2 = rows + 2 * k, *row_share = rows + 3 * k;
    Py_ssize_t nv = 0;
    double overall = 0.0;
    int failed = 0;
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
        individual[i] = omega_from_gram(own * own, r0[0] * r0[0] + r0[1] * r0[1] + r1[0] * r1[0] + r1[1] * r1[1],
                                        rank_rtol);
        norm2[2 * i] = r0[0] * r0[0] + r0[1] * r0[1];
        norm2[2 * i + 1] = r1[0] * r1[0] + r1[1] * r1[1];
        row_share[2 * i] = row_share[2 * i + 1] = own * own;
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
    nv = n >= 3 ? hull(p, n, collinear_rtol, vertices) : 0;
    if (nv < 0) {
        failed = 1;
    } else if (nv > 0) {
        if (polygon_centre(p, vertices, nv, centre) < 0) failed = 1;
        for (Py_ssize_t v = 0; v < nv && !failed; v++) {
            Py_ssize_t j = (Py_ssize_t)vertices[v], a = 2 * j, b = a + 1;
            double own = fx * fy * (1.0 + xy[a] * xy[a] + xy[b] * xy[b]);
            /* j's share: the minors with a row of j, its own counted once. */
            double share = row_share[a] + row_share[b] - own * own;
            double left = det - share, left_trace = trace - norm2[a] - norm2[b];
            if (!(left > 0.01 * det)) {  /* j holds most of the sum: the rest afresh, nothing subtracted */
                left = 0.0;
                left_trace = 0.0;
                for (Py_ssize_t r = 0; r < k; r++) {
                    if (r == a || r == b) continue;
                    left_trace += norm2[r];
                    if (r % 2 == 0) {  /* the minor of point r / 2's own two rows */
                        double x = xy[r], y = xy[r + 1], o = fx * fy * (1.0 + x * x + y * y);
                        left += o * o;
                    }
                    for (Py_ssize_t s = (r | 1) + 1; s < k; s++) {
                        if (s == a || s == b) continue;
                        double m = J[2 * r] * J[2 * s + 1] - J[2 * r + 1] * J[2 * s];
                        left += m * m;
                    }
                }
            }
            without[v] = omega_from_gram(left, left_trace, rank_rtol);
        }
    }
    Py_END_ALLOW_THREADS
    if (failed) {
        PyErr_NoMemory();
        goto done;
    }
    result = Py_BuildValue("dn", overall, nv);
done:
    free(rows);
    PyBuffer_Release(&pts_b);
    PyBuffer_Release(&nrm_b);
    PyBuffer_Release(&ind_b);
    PyBuffer_Release(&ver_b);
    PyBuffer_Release(&wo_b);
    PyBuffer_Release(&cen_b);
    return result;
}
