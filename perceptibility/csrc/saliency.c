/* The centre-surround pass of the saliency map (pgv.perceptibility.attention.saliency_from_lab, steps 4-6). */
#include "kernels.h"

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

/* Area-average the float32 (sh, sw, 3) image `src` down to (dh, dw) <= (sh, sw), as cv2.resize's INTER_AREA: each
 * output pixel the mean of the source area it covers, the pixels on its edges weighted by the fraction covered; in
 * double (`rows`: sw x 3), then float32. The 3 channel planes of the output go to `planes` (3 planes of dh x dw). */
static void resize_area3(const float *src, Py_ssize_t sh, Py_ssize_t sw, float *planes, Py_ssize_t dh, Py_ssize_t dw,
                         double *rows) {
    const double scale_x = (double)sw / (double)dw, scale_y = (double)sh / (double)dh, area = scale_x * scale_y;
    for (Py_ssize_t dy = 0; dy < dh; dy++) {
        const double y0 = dy * scale_y, y1 = (dy + 1) * scale_y;
        /* Weighted sum of the source rows this output row covers, per column and channel. */
        for (Py_ssize_t i = 0; i < sw * 3; i++)
            rows[i] = 0.0;
        for (Py_ssize_t sy = (Py_ssize_t)floor(y0); sy < sh && (double)sy < y1; sy++) {
            const double lo = (double)sy > y0 ? (double)sy : y0, hi = (double)(sy + 1) < y1 ? (double)(sy + 1) : y1;
            const double wy = hi - lo;
            if (wy <= 0)
                continue;
            const float *row = src + sy * sw * 3;
            for (Py_ssize_t i = 0; i < sw * 3; i++)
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
                for (int c = 0; c < 3; c++)
                    acc[c] += wx * rows[sx * 3 + c];
            }
            for (int c = 0; c < 3; c++)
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
PyObject *pgv_centre_surround(PyObject *self, PyObject *args) {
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
        if (pgv_check_size(&bufs[i], hs[i] * ws[i] * 3 * (Py_ssize_t)sizeof(float), "levels") < 0)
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
    if (pgv_check_size(&out_b, sum_h * sum_w * (Py_ssize_t)sizeof(float), "out") < 0)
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
            resize_area3(resized, hc, wc, planes, sum_h, sum_w, rows);
        }
    }
    /* N(.) of every feature plane; the conspicuity of each channel, pair after pair. */
    for (Py_ssize_t q = 0; q < 3 * n_pairs; q++)
        pgv_map_maxima(features + q * plane, sum_h, sum_w, threshold, none + 1, found + 3 * q);
    for (int ch = 0; ch < 3; ch++) {
        float *cons = conspicuity + ch * plane;
        for (Py_ssize_t k = 0; k < n_pairs; k++) {
            const float f = pgv_normalization_factor(found + 3 * (3 * k + ch));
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
        pgv_map_maxima(conspicuity + ch * plane, sum_h, sum_w, threshold, none + 1, found);
        factor[ch] = pgv_normalization_factor(found);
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

