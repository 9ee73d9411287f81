/*
 * pgv.perceptibility._kernels: three per-frame passes of the attention and superpixel stages, compiled.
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
 *
 * The numpy versions are batched matrix products, morphology and small OpenCV calls: at the attention resolution
 * (~128 x 72 px) their time is mostly the per-call cost of ~60 numpy and OpenCV calls a frame. Here each is one
 * pass. Arrays come in and go out through the buffer protocol (C-contiguous, checked by the Python wrapper and
 * again here by size), so the module needs numpy neither to build nor to import. The arithmetic follows the
 * numpy versions' (float32 where they are float32, float64 sums); where the order of additions differs, results
 * differ by round-off, and a pixel within round-off of two seeds may choose otherwise: tests bound how often.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* Columns of the per-superpixel sums: x, y, count, l, alpha, beta, saliency (superpixels._X ... _SALIENCY). */
#define N_VALUES 7

static int check_size(const Py_buffer *buffer, Py_ssize_t expected, const char *name) {
    if (buffer->len != expected) {
        PyErr_Format(PyExc_ValueError, "%s: expected %zd bytes, got %zd", name, expected, buffer->len);
        return -1;
    }
    return 0;
}

/* Distance offset of a seed that does not exist or has no pixel (superpixels._FAR): larger than any real distance. */
#define FAR 1e30f

/* The memberships m_j (1 or 0) of nb pixels (channels X, Y, L, A, B) in the 4 seeds of their block, each seed j
 * as the affine form c0[j] + cx[j] x + cy[j] y + cl[j] l + ca[j] a + cb[j] b: 1 where the seed is at the smallest
 * distance. One straight loop over the pixels, which the compiler vectorizes. */
static void distances_to_members(Py_ssize_t nb, const float *restrict X, const float *restrict Y,
                                 const float *restrict L, const float *restrict A, const float *restrict B,
                                 const float *cx, const float *cy, const float *cl, const float *ca,
                                 const float *cb, const float *c0, float *restrict m0, float *restrict m1,
                                 float *restrict m2, float *restrict m3) {
    const float x0 = cx[0], x1 = cx[1], x2 = cx[2], x3 = cx[3], y0 = cy[0], y1 = cy[1], y2 = cy[2], y3 = cy[3];
    const float l0 = cl[0], l1 = cl[1], l2 = cl[2], l3 = cl[3], a0 = ca[0], a1 = ca[1], a2 = ca[2], a3 = ca[3];
    const float b0 = cb[0], b1 = cb[1], b2 = cb[2], b3 = cb[3], k0 = c0[0], k1 = c0[1], k2 = c0[2], k3 = c0[3];
    for (Py_ssize_t q = 0; q < nb; q++) {
        const float x = X[q], y = Y[q], l = L[q], a = A[q], b = B[q];
        const float d0 = k0 + x0 * x + y0 * y + l0 * l + a0 * a + b0 * b;
        const float d1 = k1 + x1 * x + y1 * y + l1 * l + a1 * a + b1 * b;
        const float d2 = k2 + x2 * x + y2 * y + l2 * l + a2 * a + b2 * b;
        const float d3 = k3 + x3 * x + y3 * y + l3 * l + a3 * a + b3 * b;
        const float e01 = d0 < d1 ? d0 : d1, e23 = d2 < d3 ? d2 : d3;
        const float best = e01 < e23 ? e01 : e23;
        m0[q] = (float)(d0 == best);
        m1[q] = (float)(d1 == best);
        m2[q] = (float)(d2 == best);
        m3[q] = (float)(d3 == best);
    }
}

/*
 * local_kmeans(lab, saliency, h, w, step, compactness, n_iter, sums_out, labels_out or None, work)
 *
 * lab: (h, w, 3) float32; saliency: (h, w) float32; sums_out: writable (gy * gx, 7) float64 (overwritten);
 * work: writable (11 h w) float32, overwritten;
 * labels_out: writable (h, w) int64 or None, each pixel's superpixel after the last iteration (ties to the first
 * of its candidates in the order (-1, -1), (-1, 0), (0, -1), (0, 0); the seeding grid when n_iter is 0).
 *
 * The numpy version's arithmetic, in one pass per iteration: the pixels are put in block order once (block
 * (r, c) = the pixels nearer the seeds of cells (r - 1 .. r) x (c - 1 .. c) than any other's, o = S / 2), channel
 * by channel; a pixel's squared distance to a seed, |d colour|^2 + (compactness / S)^2 |d xy|^2 less the pixel's
 * own |p|^2 (the same for all its seeds), is the float32 affine form (-2 w c) . p + sum(w c^2); a seed that does not
 * exist or has no pixel is at FAR. The pixel counts in every seed at the smallest distance (a pixel exactly
 * equidistant from two counts in both). The sums of each block go to its 4 seeds in float32, then to the sums
 * in float64.
 */
static PyObject *local_kmeans(PyObject *self, PyObject *args) {
    Py_buffer lab_b, sal_b, sums_b, work_b;
    PyObject *labels_obj;
    Py_ssize_t h, w, step;
    double compactness;
    int n_iter;
    (void)self;
    if (!PyArg_ParseTuple(args, "y*y*nnndiw*Ow*", &lab_b, &sal_b, &h, &w, &step, &compactness, &n_iter, &sums_b,
                          &labels_obj, &work_b))
        return NULL;
    Py_buffer labels_b = {0};
    int have_labels = labels_obj != Py_None;
    Py_ssize_t *start = NULL;
    double *centres = NULL;
    PyObject *result = NULL;
    if (have_labels && PyObject_GetBuffer(labels_obj, &labels_b, PyBUF_WRITABLE) < 0)
        goto done_no_labels;
    if (step < 1 || h < step || w < step || h % step || w % step || n_iter < 0 || !(compactness > 0)) {
        PyErr_SetString(PyExc_ValueError, "local_kmeans: bad sizes or parameters");
        goto done;
    }
    const Py_ssize_t gy = h / step, gx = w / step, k = gy * gx, o = step / 2, n_pix = h * w;
    const Py_ssize_t by = gy + 1, bx = gx + 1, n_blocks = by * bx;
    if (check_size(&lab_b, n_pix * 3 * (Py_ssize_t)sizeof(float), "lab") < 0 ||
        check_size(&sal_b, n_pix * (Py_ssize_t)sizeof(float), "saliency") < 0 ||
        check_size(&sums_b, k * N_VALUES * (Py_ssize_t)sizeof(double), "sums") < 0 ||
        (have_labels && check_size(&labels_b, n_pix * (Py_ssize_t)sizeof(int64_t), "labels") < 0) ||
        check_size(&work_b, n_pix * 11 * (Py_ssize_t)sizeof(float), "work") < 0)
        goto done;
    const float *lab = (const float *)lab_b.buf;
    const float *sal = (const float *)sal_b.buf;
    double *sums = (double *)sums_b.buf;
    int64_t *labels = have_labels ? (int64_t *)labels_b.buf : NULL;
    /* Work (the caller's, kept from frame to frame: a new one would fault its pages in on every call): 6 channels
     * (x, y, l, alpha, beta, saliency) in block order, 4 membership rows, each pixel's index. */
    float *work = (float *)work_b.buf;
    start = (Py_ssize_t *)malloc((size_t)(n_blocks + 1) * sizeof(Py_ssize_t));
    centres = (double *)malloc((size_t)k * N_VALUES * sizeof(double));
    if (start == NULL || centres == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    const float ratio2 = (float)((compactness / (double)step) * (compactness / (double)step));

    Py_BEGIN_ALLOW_THREADS
    float *X = work, *Y = work + n_pix, *L = work + 2 * n_pix, *A = work + 3 * n_pix, *B = work + 4 * n_pix;
    float *S = work + 5 * n_pix, *member = work + 6 * n_pix;
    int32_t *index = (int32_t *)(work + 10 * n_pix);
    /* Block order (only the iterations read it). */
    Py_ssize_t n = 0;
    for (Py_ssize_t r = 0; r < (n_iter > 0 ? by : 0); r++) {
        const Py_ssize_t y0 = r * step - o < 0 ? 0 : r * step - o;
        const Py_ssize_t y1 = (r + 1) * step - o > h ? h : (r + 1) * step - o;
        for (Py_ssize_t c = 0; c < bx; c++) {
            const Py_ssize_t x0 = c * step - o < 0 ? 0 : c * step - o;
            const Py_ssize_t x1 = (c + 1) * step - o > w ? w : (c + 1) * step - o;
            start[r * bx + c] = n;
            for (Py_ssize_t y = y0; y < y1; y++) {
                for (Py_ssize_t x = x0; x < x1; x++, n++) {
                    const Py_ssize_t i = y * w + x;
                    X[n] = (float)x;
                    Y[n] = (float)y;
                    L[n] = lab[3 * i];
                    A[n] = lab[3 * i + 1];
                    B[n] = lab[3 * i + 2];
                    S[n] = sal[i];
                    index[n] = (int32_t)i;
                }
            }
        }
    }
    start[n_blocks] = n;
    /* The seeding grid: every pixel in its own cell (a row of a cell at a time, summed in registers). */
    memset(sums, 0, (size_t)(k * N_VALUES) * sizeof(double));
    for (Py_ssize_t y = 0; y < h; y++) {
        const Py_ssize_t row_cell = (y / step) * gx;
        const float *p = lab + 3 * y * w, *q = sal + y * w;
        for (Py_ssize_t cx = 0; cx < gx; cx++) {
            float sl = 0, sa = 0, sb = 0, ss = 0;
            for (Py_ssize_t x = cx * step; x < (cx + 1) * step; x++) {
                sl += p[3 * x];
                sa += p[3 * x + 1];
                sb += p[3 * x + 2];
                ss += q[x];
            }
            double *row = sums + (row_cell + cx) * N_VALUES;
            /* x from cx S to (cx + 1) S - 1: S (cx S) + S (S - 1) / 2. */
            row[0] += (double)step * (double)(cx * step) + 0.5 * (double)step * (double)(step - 1);
            row[1] += (double)step * (double)y;
            row[2] += (double)step;
            row[3] += sl;
            row[4] += sa;
            row[5] += sb;
            row[6] += ss;
            if (labels != NULL && n_iter == 0)
                for (Py_ssize_t x = cx * step; x < (cx + 1) * step; x++)
                    labels[y * w + x] = row_cell + cx;
        }
    }
    for (int it = 0; it < n_iter; it++) {
        memcpy(centres, sums, (size_t)(k * N_VALUES) * sizeof(double));
        memset(sums, 0, (size_t)(k * N_VALUES) * sizeof(double));
        const int last = it == n_iter - 1;
        for (Py_ssize_t r = 0; r < by; r++) {
            for (Py_ssize_t c = 0; c < bx; c++) {
                const Py_ssize_t b0 = start[r * bx + c], b1 = start[r * bx + c + 1], nb = b1 - b0;
                if (nb == 0)
                    continue;
                Py_ssize_t cell[4];
                float cx[4], cy[4], cl[4], ca[4], cb[4], c0[4];
                for (int j = 0; j < 4; j++) {
                    const Py_ssize_t ny = r - 1 + (j >> 1), nx = c - 1 + (j & 1);
                    const int valid = ny >= 0 && ny < gy && nx >= 0 && nx < gx;
                    cell[j] = valid ? ny * gx + nx : -1;
                    const double *row = valid ? centres + cell[j] * N_VALUES : NULL;
                    if (row == NULL || !(row[2] > 0)) {
                        cx[j] = cy[j] = cl[j] = ca[j] = cb[j] = 0.0f;
                        c0[j] = FAR;
                        continue;
                    }
                    /* The centre in float32, then (-2 w c, sum w c^2), as the numpy version. */
                    const float mx = (float)(row[0] / row[2]), my = (float)(row[1] / row[2]);
                    const float ml = (float)(row[3] / row[2]), ma = (float)(row[4] / row[2]);
                    const float mb = (float)(row[5] / row[2]);
                    cx[j] = -2.0f * ratio2 * mx;
                    cy[j] = -2.0f * ratio2 * my;
                    cl[j] = -2.0f * ml;
                    ca[j] = -2.0f * ma;
                    cb[j] = -2.0f * mb;
                    c0[j] = ratio2 * (mx * mx + my * my) + ml * ml + ma * ma + mb * mb;
                }
                float *m0 = member, *m1 = member + nb, *m2 = member + 2 * nb, *m3 = member + 3 * nb;
                const float *bX = X + b0, *bY = Y + b0, *bL = L + b0, *bA = A + b0, *bB = B + b0;
                distances_to_members(nb, bX, bY, bL, bA, bB, cx, cy, cl, ca, cb, c0, m0, m1, m2, m3);
                const float *bS = S + b0;
                for (int j = 0; j < 4; j++) {
                    if (cell[j] < 0) /* no such seed: the numpy version's row of sums that stays empty */
                        continue;
                    const float *m = member + j * nb;
                    float sx = 0, sy = 0, sn = 0, sl = 0, sa = 0, sb = 0, ss = 0;
                    for (Py_ssize_t q = 0; q < nb; q++) {
                        sx += m[q] * bX[q];
                        sy += m[q] * bY[q];
                        sn += m[q];
                        sl += m[q] * bL[q];
                        sa += m[q] * bA[q];
                        sb += m[q] * bB[q];
                        ss += m[q] * bS[q];
                    }
                    double *row = sums + cell[j] * N_VALUES;
                    row[0] += sx;
                    row[1] += sy;
                    row[2] += sn;
                    row[3] += sl;
                    row[4] += sa;
                    row[5] += sb;
                    row[6] += ss;
                }
                if (labels != NULL && last) {
                    for (Py_ssize_t q = 0; q < nb; q++) {
                        const int j = m0[q] != 0.0f ? 0 : m1[q] != 0.0f ? 1 : m2[q] != 0.0f ? 2 : 3;
                        /* Ties to the first candidate; a missing first choice (all at FAR) goes to the pixel's cell. */
                        const Py_ssize_t i = index[b0 + q];
                        labels[i] = cell[j] >= 0 ? cell[j] : ((i / w) / step) * gx + (i % w) / step;
                    }
                }
            }
        }
    }
    Py_END_ALLOW_THREADS

    result = Py_NewRef(Py_None);
done:
    free(start);
    free(centres);
    if (have_labels)
        PyBuffer_Release(&labels_b);
done_no_labels:
    PyBuffer_Release(&lab_b);
    PyBuffer_Release(&sal_b);
    PyBuffer_Release(&sums_b);
    PyBuffer_Release(&work_b);
    return result;
}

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
static void map_maxima(const float *map, Py_ssize_t h, Py_ssize_t w, double threshold, const float *none,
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
static float normalization_factor(const double *found) {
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
static PyObject *normalization_sums(PyObject *self, PyObject *args) {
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
    if (check_size(&maps_b, n * rows * w * (Py_ssize_t)sizeof(float), "maps") < 0 ||
        check_size(&out_b, n * 3 * (Py_ssize_t)sizeof(double), "out") < 0)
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
        map_maxima(maps + m * rows * w, h, w, threshold, none + 1, out + 3 * m);
    Py_END_ALLOW_THREADS
    free(none);
    result = Py_NewRef(Py_None);
done:
    PyBuffer_Release(&maps_b);
    PyBuffer_Release(&out_b);
    return result;
}

/* OpenCV's bilinear sample of output index d along an axis of n source samples at scale n / n': the source
 * coordinate (d + 0.5) * scale - 0.5 (in float32), returned as its first sample, with the weight of the next one in
 * *weight; clamped to the axis, with weight 0, before the first sample and from the last on. */
static Py_ssize_t linear_source(Py_ssize_t d, double scale, Py_ssize_t n, float *weight) {
    float f = (float)((d + 0.5) * scale - 0.5);
    Py_ssize_t s = (Py_ssize_t)floorf(f);
    f -= (float)s;
    if (s < 0)
        f = 0.0f, s = 0;
    if (s >= n - 1)
        f = 0.0f, s = n - 1;
    *weight = f;
    return s;
}

/* cv2.resize(src, (dw, dh), interpolation=INTER_LINEAR) of a float32 (sh, sw, 3) image, OpenCV's sampling: source
 * coordinate (d + 0.5) * s / d' - 0.5, clamped to the image (weight 0 beyond its last sample); the weights in
 * float32, every source row resampled horizontally first (into `rows`, sh x dw x 3 floats), then each output row
 * blended from two of them. */
static void resize_linear3(const float *src, Py_ssize_t sh, Py_ssize_t sw, float *dst, Py_ssize_t dh, Py_ssize_t dw,
                           Py_ssize_t *xofs, float *xw, float *rows) {
    const double scale_x = (double)sw / (double)dw, scale_y = (double)sh / (double)dh;
    for (Py_ssize_t dx = 0; dx < dw; dx++)
        xofs[dx] = linear_source(dx, scale_x, sw, &xw[dx]);
    for (Py_ssize_t sy = 0; sy < sh; sy++) {
        const float *row = src + sy * sw * 3;
        float *out = rows + sy * dw * 3;
        for (Py_ssize_t dx = 0; dx < dw; dx++) {
            const Py_ssize_t x0 = xofs[dx] * 3, x1 = (xofs[dx] + 1 < sw ? xofs[dx] + 1 : xofs[dx]) * 3;
            const float a0 = 1.0f - xw[dx], a1 = xw[dx];
            out[3 * dx] = row[x0] * a0 + row[x1] * a1;
            out[3 * dx + 1] = row[x0 + 1] * a0 + row[x1 + 1] * a1;
            out[3 * dx + 2] = row[x0 + 2] * a0 + row[x1 + 2] * a1;
        }
    }
    for (Py_ssize_t dy = 0; dy < dh; dy++) {
        float fy;
        const Py_ssize_t sy = linear_source(dy, scale_y, sh, &fy);
        const Py_ssize_t sy1 = sy + 1 < sh ? sy + 1 : sy;
        const float *restrict h0 = rows + sy * dw * 3, *restrict h1 = rows + sy1 * dw * 3;
        float *restrict out = dst + dy * dw * 3;
        const float b0 = 1.0f - fy, b1 = fy;
        for (Py_ssize_t i = 0; i < dw * 3; i++)
            out[i] = h0[i] * b0 + h1[i] * b1;
    }
}

/* Area-average the float32 (sh, sw, cn) image `src` down to (dh, dw) <= (sh, sw), as cv2.resize's INTER_AREA: each
 * output pixel the mean of the source area it covers, the pixels on its edges weighted by the fraction covered; in
 * double, then float32. Channel planes of the output go to `planes` (cn planes of dh x dw). */
static void resize_area_planar(const float *src, Py_ssize_t sh, Py_ssize_t sw, int cn, float *planes, Py_ssize_t dh,
                               Py_ssize_t dw, double *rows) {
    const double scale_x = (double)sw / (double)dw, scale_y = (double)sh / (double)dh;
    for (Py_ssize_t dy = 0; dy < dh; dy++) {
        const double y0 = dy * scale_y, y1 = (dy + 1) * scale_y;
        /* Weighted sum of the source rows this output row covers, per column and channel. */
        for (Py_ssize_t i = 0; i < sw * cn; i++)
            rows[i] = 0.0;
        for (Py_ssize_t sy = (Py_ssize_t)floor(y0); sy < sh && (double)sy < y1; sy++) {
            const double lo = (double)sy > y0 ? (double)sy : y0, hi = (double)(sy + 1) < y1 ? (double)(sy + 1) : y1;
            const double wy = hi - lo;
            if (wy <= 0)
                continue;
            const float *row = src + sy * sw * cn;
            for (Py_ssize_t i = 0; i < sw * cn; i++)
                rows[i] += wy * row[i];
        }
        for (Py_ssize_t dx = 0; dx < dw; dx++) {
            const double x0 = dx * scale_x, x1 = (dx + 1) * scale_x;
            double acc[3] = {0.0, 0.0, 0.0};
            for (Py_ssize_t sx = (Py_ssize_t)floor(x0); sx < sw && (double)sx < x1; sx++) {
                const double lo = (double)sx > x0 ? (double)sx : x0, hi = (double)(sx + 1) < x1 ? (double)(sx + 1) : x1;
                const double wx = hi - lo;
                if (wx <= 0)
                    continue;
                for (int c = 0; c < cn; c++)
                    acc[c] += wx * rows[sx * cn + c];
            }
            const double area = scale_x * scale_y;
            for (int c = 0; c < cn; c++)
                planes[(c * dh + dy) * dw + dx] = (float)(acc[c] / area);
        }
    }
}

/*
 * centre_surround(levels, shapes, pairs, sum_h, sum_w, peak_threshold, weights, out)
 *
 * Steps 4-6 of attention's recipe (attention.saliency_from_lab) on its pyramid, up to the sum level:
 * levels: the pyramid, float32 (h_i, w_i, 3) images; shapes: (h_0, w_0, h_1, w_1, ...); pairs: (centre_0,
 * surround_0, centre_1, ...) level indices, every centre at least (sum_h, sum_w); weights: the 3 channel weights
 * (float32 values); out: writable (sum_h, sum_w) float32, the weighted sum of the normalized conspicuity maps.
 * Feature map = |centre - surround resized to the centre (bilinear)|, area-averaged to the sum level; N(.) of
 * every feature plane; conspicuity of a channel = the sum of its normalized planes, pair after pair (float32, as
 * numpy adds them); N(.) again; 0 + t_l + t_alpha + t_beta with t = conspicuity x factor x weight (float32).
 */
static PyObject *centre_surround(PyObject *self, PyObject *args) {
    PyObject *levels_obj, *shapes_obj, *pairs_obj;
    Py_ssize_t sum_h, sum_w;
    double threshold, weight[3];
    Py_buffer out_b;
    (void)self;
    if (!PyArg_ParseTuple(args, "OOOnnd(ddd)w*", &levels_obj, &shapes_obj, &pairs_obj, &sum_h, &sum_w, &threshold,
                          &weight[0], &weight[1], &weight[2], &out_b))
        return NULL;
    PyObject *result = NULL, *levels = NULL, *shapes = NULL, *pairs = NULL;
    Py_buffer *bufs = NULL;
    Py_ssize_t n_levels = 0, n_got = 0, *hs = NULL, *ws = NULL, *pair = NULL;
    float *work = NULL;
    Py_ssize_t *xofs = NULL;
    double *rows = NULL;
    levels = PySequence_Fast(levels_obj, "levels must be a sequence");
    shapes = levels ? PySequence_Fast(shapes_obj, "shapes must be a sequence") : NULL;
    pairs = shapes ? PySequence_Fast(pairs_obj, "pairs must be a sequence") : NULL;
    if (pairs == NULL)
        goto done;
    n_levels = PySequence_Fast_GET_SIZE(levels);
    const Py_ssize_t n_pairs = PySequence_Fast_GET_SIZE(pairs) / 2;
    if (n_levels < 1 || PySequence_Fast_GET_SIZE(shapes) != 2 * n_levels || PySequence_Fast_GET_SIZE(pairs) % 2 ||
        sum_h < 1 || sum_w < 1) {
        PyErr_SetString(PyExc_ValueError, "centre_surround: bad sizes");
        goto done;
    }
    bufs = (Py_buffer *)calloc((size_t)n_levels, sizeof(Py_buffer));
    hs = (Py_ssize_t *)malloc((size_t)(2 * n_levels + 2 * n_pairs + 1) * sizeof(Py_ssize_t));
    if (bufs == NULL || hs == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    ws = hs + n_levels;
    pair = ws + n_levels;
    for (Py_ssize_t i = 0; i < n_levels; i++) {
        hs[i] = PyLong_AsSsize_t(PySequence_Fast_GET_ITEM(shapes, 2 * i));
        ws[i] = PyLong_AsSsize_t(PySequence_Fast_GET_ITEM(shapes, 2 * i + 1));
    }
    for (Py_ssize_t i = 0; i < 2 * n_pairs; i++)
        pair[i] = PyLong_AsSsize_t(PySequence_Fast_GET_ITEM(pairs, i));
    if (PyErr_Occurred())
        goto done;
    Py_ssize_t max_pixels = 0, max_w = 0;
    for (Py_ssize_t i = 0; i < n_levels; i++) {
        if (hs[i] < 1 || ws[i] < 1) {
            PyErr_SetString(PyExc_ValueError, "centre_surround: bad sizes");
            goto done;
        }
        if (PyObject_GetBuffer(PySequence_Fast_GET_ITEM(levels, i), &bufs[i], PyBUF_SIMPLE) < 0)
            goto done;
        n_got++;
        if (check_size(&bufs[i], hs[i] * ws[i] * 3 * (Py_ssize_t)sizeof(float), "levels") < 0)
            goto done;
        max_pixels = hs[i] * ws[i] > max_pixels ? hs[i] * ws[i] : max_pixels;
        max_w = ws[i] > max_w ? ws[i] : max_w;
    }
    Py_ssize_t max_rows = 0; /* the horizontally resampled surround rows of a pair: its height x the centre's width */
    for (Py_ssize_t k = 0; k < n_pairs; k++) {
        const Py_ssize_t c = pair[2 * k], sl = pair[2 * k + 1];
        if (c < 0 || c >= n_levels || sl < 0 || sl >= n_levels || hs[c] < sum_h || ws[c] < sum_w) {
            PyErr_SetString(PyExc_ValueError, "centre_surround: bad pairs");
            goto done;
        }
        max_rows = hs[sl] * ws[c] > max_rows ? hs[sl] * ws[c] : max_rows;
    }
    if (check_size(&out_b, sum_h * sum_w * (Py_ssize_t)sizeof(float), "out") < 0)
        goto done;
    const Py_ssize_t plane = sum_h * sum_w;
    /* Work: feature planes (3 per pair), conspicuity (3), the resized surround / difference (one level); the
     * resize offsets and weights, the area resize's row sums, a row of -inf, the maxima found. */
    work = (float *)malloc((size_t)(3 * n_pairs * plane + 3 * plane + 3 * max_pixels + 3 * max_rows + 2 * max_w + 2) *
                           sizeof(float));
    xofs = (Py_ssize_t *)malloc((size_t)max_w * sizeof(Py_ssize_t));
    rows = (double *)malloc((size_t)(3 * max_w + 3 * (3 * n_pairs + 1)) * sizeof(double));
    if (work == NULL || xofs == NULL || rows == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    float *const out = (float *)out_b.buf;
    Py_BEGIN_ALLOW_THREADS
    float *features = work, *conspicuity = features + 3 * n_pairs * plane, *resized = conspicuity + 3 * plane;
    float *hrows = resized + 3 * max_pixels, *xw = hrows + 3 * max_rows, *none = xw + max_w;
    double *found = rows + 3 * max_w;
    for (Py_ssize_t x = 0; x < max_w + 2; x++)
        none[x] = -INFINITY;
    for (Py_ssize_t k = 0; k < n_pairs; k++) {
        const Py_ssize_t c = pair[2 * k], sl = pair[2 * k + 1], hc = hs[c], wc = ws[c];
        const float *centre = (const float *)bufs[c].buf;
        resize_linear3((const float *)bufs[sl].buf, hs[sl], ws[sl], resized, hc, wc, xofs, xw, hrows);
        for (Py_ssize_t i = 0; i < hc * wc * 3; i++)
            resized[i] = fabsf(centre[i] - resized[i]);
        float *planes = features + 3 * k * plane;
        if (hc == sum_h && wc == sum_w) {
            for (Py_ssize_t i = 0; i < plane; i++)
                for (int ch = 0; ch < 3; ch++)
                    planes[ch * plane + i] = resized[3 * i + ch];
        } else {
            resize_area_planar(resized, hc, wc, 3, planes, sum_h, sum_w, rows);
        }
    }
    /* N(.) of every feature plane; the conspicuity of each channel, pair after pair. */
    for (Py_ssize_t q = 0; q < 3 * n_pairs; q++)
        map_maxima(features + q * plane, sum_h, sum_w, threshold, none + 1, found + 3 * q);
    for (int ch = 0; ch < 3; ch++) {
        float *cons = conspicuity + ch * plane;
        for (Py_ssize_t k = 0; k < n_pairs; k++) {
            const float f = normalization_factor(found + 3 * (3 * k + ch));
            const float *fp = features + (3 * k + ch) * plane;
            if (k == 0)
                for (Py_ssize_t i = 0; i < plane; i++)
                    cons[i] = fp[i] * f;
            else
                for (Py_ssize_t i = 0; i < plane; i++)
                    cons[i] = cons[i] + fp[i] * f;
        }
        if (n_pairs == 0)
            for (Py_ssize_t i = 0; i < plane; i++)
                cons[i] = 0.0f;
    }
    float factor[3];
    for (int ch = 0; ch < 3; ch++) {
        map_maxima(conspicuity + ch * plane, sum_h, sum_w, threshold, none + 1, found);
        factor[ch] = normalization_factor(found);
    }
    const float w0 = (float)weight[0], w1 = (float)weight[1], w2 = (float)weight[2];
    for (Py_ssize_t i = 0; i < plane; i++) {
        const float t0 = (conspicuity[i] * factor[0]) * w0;
        const float t1 = (conspicuity[plane + i] * factor[1]) * w1;
        const float t2 = (conspicuity[2 * plane + i] * factor[2]) * w2;
        out[i] = ((0.0f + t0) + t1) + t2;
    }
    Py_END_ALLOW_THREADS
    result = Py_NewRef(Py_None);
done:
    free(work);
    free(xofs);
    free(rows);
    for (Py_ssize_t i = 0; i < n_got; i++)
        PyBuffer_Release(&bufs[i]);
    free(bufs);
    free(hs);
    Py_XDECREF(levels);
    Py_XDECREF(shapes);
    Py_XDECREF(pairs);
    PyBuffer_Release(&out_b);
    return result;
}

/*
 * assignment(cost, n, m, col4row)
 *
 * The one-to-one assignment of least total cost of a wide (n <= m) float64 cost matrix (finite or +inf; the caller
 * checked for NaN and -inf), by shortest augmenting paths (Crouse 2016), as SciPy's rectangular_lsap implements it:
 * the same scan order of the columns (from the last; a reached column swaps places with the last one), the same tie
 * rule (the first column at the lowest distance, or a later one at that distance that is still free), the same dual
 * updates, in the same floating-point operations, so the same pairs, ties included (assignment.py is its numpy
 * version; tests/test_assignment.py checks both against SciPy). col4row: writable (n,) int64, each row's column.
 * Raises ValueError when no complete assignment of finite cost exists.
 */
static PyObject *assignment(PyObject *self, PyObject *args) {
    Py_buffer cost_b, out_b;
    Py_ssize_t nr, nc;
    (void)self;
    if (!PyArg_ParseTuple(args, "y*nnw*", &cost_b, &nr, &nc, &out_b))
        return NULL;
    PyObject *result = NULL;
    double *u = NULL;
    Py_ssize_t *path = NULL;
    if (nr < 0 || nc < nr) {
        PyErr_SetString(PyExc_ValueError, "assignment: needs 0 <= rows <= columns");
        goto done;
    }
    if (check_size(&cost_b, nr * nc * (Py_ssize_t)sizeof(double), "cost") < 0 ||
        check_size(&out_b, nr * (Py_ssize_t)sizeof(int64_t), "col4row") < 0)
        goto done;
    const double *cost = (const double *)cost_b.buf;
    int64_t *col4row = (int64_t *)out_b.buf;
    /* u (nr), v (nc), shortest (nc); path, row4col, remaining (nc each); SR (nr), SC (nc) as bytes after them. */
    u = (double *)malloc((size_t)(nr + 2 * nc + 1) * sizeof(double));
    path = (Py_ssize_t *)malloc((size_t)(3 * nc + 1) * sizeof(Py_ssize_t) + (size_t)(nr + nc + 1));
    if (u == NULL || path == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    double *v = u + nr, *shortest = v + nc;
    Py_ssize_t *row4col = path + nc, *remaining = row4col + nc;
    unsigned char *SR = (unsigned char *)(remaining + nc), *SC = SR + nr;
    int infeasible = 0;
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t i = 0; i < nr; i++) {
        u[i] = 0.0;
        col4row[i] = -1;
    }
    for (Py_ssize_t j = 0; j < nc; j++) {
        v[j] = 0.0;
        path[j] = -1;
        row4col[j] = -1;
    }
    for (Py_ssize_t current = 0; current < nr && !infeasible; current++) {
        Py_ssize_t n_remaining = nc, i = current, sink = -1;
        double min_value = 0.0;
        for (Py_ssize_t it = 0; it < nc; it++) {
            remaining[it] = nc - it - 1;
            shortest[it] = INFINITY;
            SC[it] = 0;
        }
        memset(SR, 0, (size_t)nr);
        while (sink == -1) {
            Py_ssize_t index = -1;
            double lowest = INFINITY;
            SR[i] = 1;
            for (Py_ssize_t it = 0; it < n_remaining; it++) {
                const Py_ssize_t j = remaining[it];
                const double r = min_value + cost[i * nc + j] - u[i] - v[j];
                if (r < shortest[j]) {
                    path[j] = i;
                    shortest[j] = r;
                }
                if (shortest[j] < lowest || (shortest[j] == lowest && row4col[j] == -1)) {
                    lowest = shortest[j];
                    index = it;
                }
            }
            min_value = lowest;
            if (min_value == INFINITY) {
                infeasible = 1;
                break;
            }
            const Py_ssize_t j = remaining[index];
            if (row4col[j] == -1)
                sink = j;
            else
                i = row4col[j];
            SC[j] = 1;
            remaining[index] = remaining[--n_remaining];
        }
        if (infeasible)
            break;
        u[current] += min_value;
        for (Py_ssize_t r = 0; r < nr; r++)
            if (SR[r] && r != current)
                u[r] += min_value - shortest[col4row[r]];
        for (Py_ssize_t j = 0; j < nc; j++)
            if (SC[j])
                v[j] -= min_value - shortest[j];
        Py_ssize_t j = sink;
        for (;;) { /* augment along the path back to the current row */
            const Py_ssize_t r = path[j];
            row4col[j] = r;
            const Py_ssize_t previous = (Py_ssize_t)col4row[r];
            col4row[r] = j;
            j = previous;
            if (r == current)
                break;
        }
    }
    Py_END_ALLOW_THREADS
    if (infeasible) {
        PyErr_SetString(PyExc_ValueError, "cost matrix is infeasible: no complete assignment of finite cost");
        goto done;
    }
    result = Py_NewRef(Py_None);
done:
    free(u);
    free(path);
    PyBuffer_Release(&cost_b);
    PyBuffer_Release(&out_b);
    return result;
}

static PyMethodDef methods[] = {
    {"local_kmeans", local_kmeans, METH_VARARGS,
     "local_kmeans(lab, saliency, h, w, step, compactness, n_iter, sums_out, labels_out_or_None, work): SLIC's local "
     "k-means into sums_out (gy * gx, 7) float64 (see pgv.perceptibility.kernels)."},
    {"normalization_sums", normalization_sums, METH_VARARGS,
     "normalization_sums(maps, n, rows, h, w, peak_threshold, out): per map (maximum, count and sum of its local "
     "maxima above the threshold) into out (n, 3) float64 (see pgv.perceptibility.kernels)."},
    {"centre_surround", centre_surround, METH_VARARGS,
     "centre_surround(levels, shapes, pairs, sum_h, sum_w, peak_threshold, weights, out): attention's feature, "
     "conspicuity and weighted saliency maps at the sum level into out (see pgv.perceptibility.kernels)."},
    {"assignment", assignment, METH_VARARGS,
     "assignment(cost, n, m, col4row): each row's column in the least-cost one-to-one assignment of a wide (n <= m) "
     "float64 cost matrix, as SciPy's linear_sum_assignment (see pgv.perceptibility.assignment)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_kernels",
    "Compiled per-frame loops of the attention and superpixel stages (see pgv.perceptibility.kernels).", -1,
    methods,
};

PyMODINIT_FUNC PyInit__kernels(void) {
    PyObject *m = PyModule_Create(&module);
    if (m != NULL && PyModule_AddIntConstant(m, "VERSION", 3) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
