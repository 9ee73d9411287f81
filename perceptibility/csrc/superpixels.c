/* SLIC's local k-means (pgv.perceptibility.superpixels): see local_kmeans below. */
#include "kernels.h"

/* Columns of the per-superpixel sums: x, y, count, l, alpha, beta, saliency (superpixels._X ... _SALIENCY). */
#define N_VALUES 7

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
PyObject *pgv_local_kmeans(PyObject *self, PyObject *args) {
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
    if (pgv_check_size(&lab_b, n_pix * 3 * (Py_ssize_t)sizeof(float), "lab") < 0 ||
        pgv_check_size(&sal_b, n_pix * (Py_ssize_t)sizeof(float), "saliency") < 0 ||
        pgv_check_size(&sums_b, k * N_VALUES * (Py_ssize_t)sizeof(double), "sums") < 0 ||
        (have_labels && pgv_check_size(&labels_b, n_pix * (Py_ssize_t)sizeof(int64_t), "labels") < 0) ||
        pgv_check_size(&work_b, n_pix * 11 * (Py_ssize_t)sizeof(float), "work") < 0)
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

