/* The tracker's one-to-one assignment (pgv.perceptibility.assignment). */
#include "kernels.h"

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
PyObject *pgv_assignment(PyObject *self, PyObject *args) {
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
    if (pgv_check_size(&cost_b, nr * nc * (Py_ssize_t)sizeof(double), "cost") < 0 ||
        pgv_check_size(&out_b, nr * (Py_ssize_t)sizeof(int64_t), "col4row") < 0)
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

