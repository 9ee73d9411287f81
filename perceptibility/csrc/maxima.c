/* The local maxima of Itti's normalization operator N(.) (pgv.perceptibility.attention._normalization_factors). */
#include "kernels.h"

/* The largest of n > 0 floats (none NaN), in 8 independent lanes (one running maximum would wait on each compare). */
static float map_maximum(const float *values, Py_ssize_t n) {
    float lane[8];
    for (int j = 0; j < 8; j++)
        lane[j] = values[0];
    Py_ssize_t i = 0;
    for (; i + 8 <= n; i += 8)
        for (int j = 0; j < 8; j++)
            lane[j] = values[i + j] > lane[j] ? values[i + j] : lane[j];
    for (; i < n; i++)
        lane[0] = values[i] > lane[0] ? values[i] : lane[0];
    float peak = lane[0];
    for (int j = 1; j < 8; j++)
        peak = lane[j] > peak ? lane[j] : peak;
    return peak;
}

/* The smallest float32 value that is above `threshold * peak` computed in double (the numpy version compares the
 * float32 map with that double product): comparing in float32 with it gives the same answer for every float32. */
static float threshold_floor(double threshold, float peak) {
    const double limit = threshold * (double)peak;
    float f = (float)limit; /* nearest float: step to the largest float <= limit, then the first one above */
    while ((double)f > limit)
        f = nextafterf(f, -INFINITY);
    return f; /* v > limit  <=>  v > f, for every float32 v */
}

/* What N(.) needs of one (h, w) map (rows of w floats, none NaN): out[0] its maximum M, out[1] the number of its
 * local maxima above threshold * M, out[2] their sum (double). A local maximum is a pixel >= its 8 neighbours and
 * strictly above the 4 that precede it in raster order (up-left, up, up-right, left); outside the map there is no
 * neighbour (`none`: w floats of -inf). Branch-free, so the interior loop vectorizes. */
void pgv_map_maxima(const float *map, Py_ssize_t h, Py_ssize_t w, double threshold, const float *none,
                       double *out) {
    const float peak = map_maximum(map, h * w);
    const float floor = threshold_floor(threshold, peak);
    Py_ssize_t count = 0;
    double total = 0.0;
    for (Py_ssize_t y = 0; y < h; y++) {
        const float *up = y > 0 ? map + (y - 1) * w : none, *here = map + y * w;
        const float *down = y + 1 < h ? map + (y + 1) * w : none;
        /* The first and last columns (no left or right neighbour), then the others in one straight loop. */
        for (Py_ssize_t x = 0; x < w; x += (w > 1 ? w - 1 : 1)) {
            const float v = here[x], left = x > 0 ? here[x - 1] : -INFINITY;
            const float right = x + 1 < w ? here[x + 1] : -INFINITY;
            const float ul = x > 0 ? up[x - 1] : -INFINITY, ur = x + 1 < w ? up[x + 1] : -INFINITY;
            const float dl = x > 0 ? down[x - 1] : -INFINITY, dr = x + 1 < w ? down[x + 1] : -INFINITY;
            const int is_max = (v > floor) & (left < v) & (ul < v) & (up[x] < v) & (ur < v) & (right <= v) &
                               (dl <= v) & (down[x] <= v) & (dr <= v);
            count += is_max;
            total += is_max ? (double)v : 0.0;
        }
        for (Py_ssize_t x = 1; x + 1 < w; x++) {
            const float v = here[x];
            const int is_max = (v > floor) & (here[x - 1] < v) & (up[x - 1] < v) & (up[x] < v) & (up[x + 1] < v) &
                               (here[x + 1] <= v) & (down[x - 1] <= v) & (down[x] <= v) & (down[x + 1] <= v);
            count += is_max;
            total += is_max ? (double)v : 0.0;
        }
    }
    out[0] = peak;
    out[1] = (double)count;
    out[2] = total;
}

/* N(.)'s factor (1 - mean of the other maxima / M)^2 from map_maxima's (M, count, sum), in double as
 * attention._factors, then float32; 1 for a map with no positive value or no other maximum. */
float pgv_normalization_factor(const double *found) {
    const double top = found[0], c = found[1], t = found[2];
    const double f = top > 0.0 && c > 1 ? 1.0 - (t - top) / (c - 1) / top : 1.0;
    return (float)(f * f);
}

/*
 * normalization_sums(maps, n, rows, h, w, peak_threshold, out)
 *
 * maps: (n, rows, w) float32, of which the first h rows of each map are read (rows >= h: a stack with a separator
 * row, as attention._map_stack makes); out: writable (n, 3) float64, per map (maximum M, number of local maxima
 * above peak_threshold * M, their sum). A local maximum is a pixel >= its 8 neighbours and strictly above the 4
 * that precede it in raster order (up-left, up, up-right, left); outside the map there is no neighbour.
 */
PyObject *pgv_normalization_sums(PyObject *self, PyObject *args) {
    Py_buffer maps_b, out_b;
    Py_ssize_t n, rows, h, w;
    double threshold;
    (void)self;
    if (!PyArg_ParseTuple(args, "y*nnnndw*", &maps_b, &n, &rows, &h, &w, &threshold, &out_b))
        return NULL;
    PyObject *result = NULL;
    if (n < 0 || h < 1 || w < 1 || rows < h) {
        PyErr_SetString(PyExc_ValueError, "normalization_sums: bad sizes");
        goto done;
    }
    if (pgv_check_size(&maps_b, n * rows * w * (Py_ssize_t)sizeof(float), "maps") < 0 ||
        pgv_check_size(&out_b, n * 3 * (Py_ssize_t)sizeof(double), "out") < 0)
        goto done;
    const float *maps = (const float *)maps_b.buf;
    double *out = (double *)out_b.buf;
    float *none = (float *)malloc((size_t)(w + 2) * sizeof(float)); /* a row beyond the map: no neighbour */
    if (none == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t x = 0; x < w + 2; x++)
        none[x] = -INFINITY;
    for (Py_ssize_t m = 0; m < n; m++)
        pgv_map_maxima(maps + m * rows * w, h, w, threshold, none + 1, out + 3 * m);
    Py_END_ALLOW_THREADS
    free(none);
    result = Py_NewRef(Py_None);
done:
    PyBuffer_Release(&maps_b);
    PyBuffer_Release(&out_b);
    return result;
}

