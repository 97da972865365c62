/* The excess time of every candidate of one expansion across surfaces.
 *
 * The compiled half of agents/planner/excess_time.py (read its docstring first): the same
 * numbers as its NumPy reference, bit for bit. For each row r (a rotation count and a
 * translation gait) of n samples, and each cycle end c (every step-th sample):
 *
 *     out[r, c] = sum over k <= c*step + step-1 of max(slow[cells[r, k]] - s0, 0) * ds[r, k]
 *
 * summed in sample order, as numpy.cumsum does (the first term itself, then one addition
 * per sample), each difference, product and sum rounded once. A cell's slowness is one of
 * a few levels: max(level - s0, 0) is formed once per level, the same double as per cell.
 * Compile without -ffast-math and with -ffp-contract=off (no fused multiply-add), so that
 * each is rounded as in NumPy.
 * Four rows are summed side by side: their additions do not wait on each other.
 */

#include <math.h>
#include <stdint.h>

/* max(v, 0) as numpy.maximum (a NaN stays NaN); the sign of a zero never reaches a score:
 * C_go + 0.0 and C_go + -0.0 are both C_go. */
static inline double rate(double v) { return (v > 0.0 || v != v) ? v : 0.0; }

/* cells: rows*n flat indices into the padded cost-map grid; level_of: each cell's slowness
 * as an index into levels (one byte a cell, not eight: an expansion reads ~1700 cells of
 * a region ~57 cells wide, and the denser table leaves fewer cache lines to miss after a
 * full plan); ds: rows*n distances; out: rows*(n/step) sums. In one struct, so that a call
 * from Python passes two arguments (ctypes converts each, ~0.05 us apiece). */
struct excess_args {
    const intptr_t *cells;
    const unsigned char *level_of;
    const double *levels;
    int nlevels;
    const double *ds;
    double *out;
    int rows, n, step;
    /* the padded grid, for excess_time_at: whether a slower cell is within the samples'
     * reach of each cell (1 byte a cell), its origin, cell size and shape (unpadded) */
    const unsigned char *near;
    double ox, oy, res;
    int w, h;
};

/* Returns the number of rows with a term that is not 0. */
int excess_time(const struct excess_args *args, double s0) {
    const intptr_t *cells = args->cells;
    const unsigned char *lv = args->level_of;
    const double *ds = args->ds;
    double *out = args->out;
    const int rows = args->rows, n = args->n, step = args->step;
    const int ends = n / step;
    /* max(s - s0, 0) of each level: the value NumPy forms for every cell of that level */
    double rt[256];
    for (int l = 0; l < args->nlevels && l < 256; l++) rt[l] = rate(args->levels[l] - s0);
    int touched = 0;
    int r = 0;
    for (; r + 4 <= rows; r += 4) {
        const intptr_t *c0 = cells + (intptr_t)r * n, *c1 = c0 + n, *c2 = c1 + n, *c3 = c2 + n;
        const double *d0 = ds + (intptr_t)r * n, *d1 = d0 + n, *d2 = d1 + n, *d3 = d2 + n;
        double *o0 = out + (intptr_t)r * ends, *o1 = o0 + ends, *o2 = o1 + ends, *o3 = o2 + ends;
        double a0 = rt[lv[c0[0]]] * d0[0], a1 = rt[lv[c1[0]]] * d1[0];
        double a2 = rt[lv[c2[0]]] * d2[0], a3 = rt[lv[c3[0]]] * d3[0];
        int nz0 = a0 != 0.0, nz1 = a1 != 0.0, nz2 = a2 != 0.0, nz3 = a3 != 0.0;
        for (int k = 1; k <= n; k++) {
            if (k % step == 0) {
                const int e = k / step - 1;
                o0[e] = a0, o1[e] = a1, o2[e] = a2, o3[e] = a3;
            }
            if (k == n) break;
            const double p0 = rt[lv[c0[k]]] * d0[k];
            const double p1 = rt[lv[c1[k]]] * d1[k];
            const double p2 = rt[lv[c2[k]]] * d2[k];
            const double p3 = rt[lv[c3[k]]] * d3[k];
            nz0 |= p0 != 0.0, nz1 |= p1 != 0.0, nz2 |= p2 != 0.0, nz3 |= p3 != 0.0;
            a0 = a0 + p0, a1 = a1 + p1, a2 = a2 + p2, a3 = a3 + p3;
        }
        touched += nz0 + nz1 + nz2 + nz3;
    }
    for (; r < rows; r++) {
        const intptr_t *c = cells + (intptr_t)r * n;
        const double *d = ds + (intptr_t)r * n;
        double *o = out + (intptr_t)r * ends;
        double a = rt[lv[c[0]]] * d[0];
        int nz = a != 0.0;
        for (int k = 1; k <= n; k++) {
            if (k % step == 0) o[k / step - 1] = a;
            if (k == n) break;
            const double p = rt[lv[c[k]]] * d[k];
            nz |= p != 0.0;
            a = a + p;
        }
        touched += nz;
    }
    return touched;
}

/* The sums of an expansion from (gx, gy): -1 when no slower cell is within reach of its
 * cell (nothing summed: every sum is 0), -2 for a position that is not a number, else as
 * excess_time with s0 its cell's slowness. Its cell as agents/planner/expansion.py finds
 * it: floor((g - origin) / res) clipped to one cell off the grid, in the padded grid. */
int excess_time_at(const struct excess_args *args, double gx, double gy) {
    double col = floor((gx - args->ox) / args->res);
    double row = floor((gy - args->oy) / args->res);
    if (col != col || row != row) return -2;
    col = col < -1.0 ? -1.0 : (col > args->w ? args->w : col);
    row = row < -1.0 ? -1.0 : (row > args->h ? args->h : row);
    const intptr_t at = ((intptr_t)row + 1) * (args->w + 2) + (intptr_t)col + 1;
    if (!args->near[at]) return -1;
    return excess_time(args, args->levels[args->level_of[at]]);
}
