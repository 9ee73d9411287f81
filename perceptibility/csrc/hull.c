/* The convex hull of the FOAs and its centre (pgv.perceptibility.hull), to the bit. */
#include "kernels.h"
/* The hull's turn test and centroid below are the float64 operations of hull.py, in its order (tests hold the two
 * to the bit). */
#include "exact_fp.h"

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

/* hull._vertices of n >= 0 points (n, 2): the hull's vertices into `vertices` (room for n), counter-clockwise on the
 * image from the leftmost (topmost of those); returns their number, 0 for a degenerate hull, -1 when out of memory. */
static Py_ssize_t hull_vertices(const double *p, Py_ssize_t n, double rtol, int64_t *vertices) {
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

/*
 * hull(points, n, collinear_rtol, vertices, centre)
 *
 * hull.hull_vertices_and_centre of n validated points ((n, 2) float64 pixels): the vertices into vertices ((n,)
 * int64), the polygon centre into centre ((2,) float64, left as it is when there is no hull). Returns V, 0 for a
 * degenerate hull.
 */
PyObject *pgv_hull(PyObject *self, PyObject *args) {
    Py_buffer pts_b, ver_b, cen_b;
    Py_ssize_t n;
    double rtol;
    (void)self;
    if (!PyArg_ParseTuple(args, "y*ndw*w*", &pts_b, &n, &rtol, &ver_b, &cen_b))
        return NULL;
    PyObject *result = NULL;
    if (n < 0) {
        PyErr_SetString(PyExc_ValueError, "hull: needs n >= 0");
        goto done;
    }
    if (pgv_check_size(&pts_b, 2 * n * (Py_ssize_t)sizeof(double), "points") < 0 ||
        pgv_check_size(&ver_b, n * (Py_ssize_t)sizeof(int64_t), "vertices") < 0 ||
        pgv_check_size(&cen_b, 2 * (Py_ssize_t)sizeof(double), "centre") < 0)
        goto done;
    const double *p = (const double *)pts_b.buf;
    int64_t *vertices = (int64_t *)ver_b.buf;
    Py_ssize_t nv = 0;
    int failed = 0;
    Py_BEGIN_ALLOW_THREADS
    nv = n >= 3 ? hull_vertices(p, n, rtol, vertices) : 0;
    if (nv < 0 || (nv > 0 && polygon_centre(p, vertices, nv, (double *)cen_b.buf) < 0))
        failed = 1;
    Py_END_ALLOW_THREADS
    if (failed) {
        PyErr_NoMemory();
        goto done;
    }
    result = PyLong_FromSsize_t(nv);
done:
    PyBuffer_Release(&pts_b);
    PyBuffer_Release(&ver_b);
    PyBuffer_Release(&cen_b);
    return result;
}
