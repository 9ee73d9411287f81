/*
 * The compiled per-frame passes of pgv's method (pgv.perceptibility._kernels), declared for module.c; one source
 * file per topic: superpixels.c (SLIC's local k-means), maxima.c (the local maxima of Itti's N(.) and its factor),
 * saliency.c (the centre-surround pass of the saliency map), assignment.c (the tracker's linear assignment),
 * matching.c (the tracker's gated matching cost), hull.c (the hull of the FOAs and its centre), classify.c (the
 * perceptibilities of the rot2 classification).
 */
#ifndef PGV_KERNELS_H
#define PGV_KERNELS_H

#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

/* Version of the module's interface, checked by pgv.perceptibility.kernels. */
#define PGV_KERNELS_VERSION 6

/* 0 when the buffer holds exactly `expected` bytes; else -1 with a ValueError naming it. */
int pgv_check_size(const Py_buffer *buffer, Py_ssize_t expected, const char *name);

/* maxima.c: what N(.) needs of one (h, w) map, and its factor (used by saliency.c too). */
void pgv_map_maxima(const float *map, Py_ssize_t h, Py_ssize_t w, double threshold, const float *none, double *out);
float pgv_normalization_factor(const double *found);

PyObject *pgv_local_kmeans(PyObject *self, PyObject *args);
PyObject *pgv_normalization_sums(PyObject *self, PyObject *args);
PyObject *pgv_centre_surround(PyObject *self, PyObject *args);
PyObject *pgv_assignment(PyObject *self, PyObject *args);
PyObject *pgv_gated_cost(PyObject *self, PyObject *args);
PyObject *pgv_hull(PyObject *self, PyObject *args);
PyObject *pgv_classify_rot2(PyObject *self, PyObject *args);

#endif
