/* Dijkstra's algorithm on the 8-connected grid of free cells, from one source cell.
 *
 * The compiled half of agents/planner/grid_dijkstra.py (read its docstring first). The
 * graph is the one agents/planner/wavefront.py's free_graph() builds for SciPy, walked in
 * place instead of stored: an edge joins two free cells that are neighbours (8-connected)
 * and weighs len_res (one cell, or sqrt(2) cells, in metres, computed by the caller) or,
 * with a slowness per cell, len_res * (0.5 * (s_a + s_b)), the same operations in the same
 * order as free_graph(). Every distance is then the same double as SciPy's: with positive
 * weights the fixed point d[v] = min over neighbours u of (d[u] + w(u, v)) in floating point
 * is unique, and both algorithms end on it whatever the order they settle cells in.
 *
 * Compile without -ffast-math and with -ffp-contract=off (no fused multiply-add), so that
 * each addition and product is rounded as in NumPy.
 */

#include <math.h>

/* An indexed binary min-heap of cells keyed by dist[]; pos[v] is v's slot or -1. */
static void sift_up(int *heap, int *pos, const double *dist, int k) {
    int v = heap[k];
    double d = dist[v];
    while (k > 0) {
        int p = (k - 1) / 2;
        if (dist[heap[p]] <= d) break;
        heap[k] = heap[p];
        pos[heap[k]] = k;
        k = p;
    }
    heap[k] = v;
    pos[v] = k;
}

static void sift_down(int *heap, int *pos, const double *dist, int size, int k) {
    int v = heap[k];
    double d = dist[v];
    for (;;) {
        int c = 2 * k + 1;
        if (c >= size) break;
        if (c + 1 < size && dist[heap[c + 1]] < dist[heap[c]]) c++;
        if (dist[heap[c]] >= d) break;
        heap[k] = heap[c];
        pos[heap[k]] = k;
        k = c;
    }
    heap[k] = v;
    pos[v] = k;
}

/* free: h*w bytes (1 = free) of a grid whose border cells (first and last row and column)
 * are not free, so that no neighbour falls off it; slow: h*w factors or NULL; dist: h*w
 * doubles, filled (inf where unreached); heap, pos: h*w ints of scratch. Returns the number
 * of cells settled, or -1 when the source is off the grid or not free. */
int grid_dijkstra(const unsigned char *free, const double *slow, int h, int w, int src,
                  double straight, double diagonal, double *dist, int *heap, int *pos) {
    const int n = h * w;
    const int off[8] = {-w - 1, -w, -w + 1, -1, 1, w - 1, w, w + 1};
    const double len_res[8] = {diagonal, straight, diagonal, straight,
                               straight, diagonal, straight, diagonal};
    int size = 0, settled = 0;
    for (int v = 0; v < n; v++) {
        dist[v] = INFINITY;
        pos[v] = -1;
    }
    if (src < 0 || src >= n || !free[src]) return -1;
    dist[src] = 0.0;
    heap[0] = src;
    pos[src] = 0;
    size = 1;
    while (size > 0) {
        int u = heap[0];
        size--;
        pos[u] = -2; /* settled */
        if (size > 0) {
            heap[0] = heap[size];
            pos[heap[0]] = 0;
            sift_down(heap, pos, dist, size, 0);
        }
        settled++;
        const double du = dist[u];
        for (int t = 0; t < 8; t++) {
            const int v = u + off[t];
            if (!free[v] || pos[v] == -2) continue;
            double wt = len_res[t];
            if (slow) {
                const double mean = 0.5 * (slow[u] + slow[v]);
                wt = wt * mean;
            }
            const double nd = du + wt;
            if (nd < dist[v]) {
                dist[v] = nd;
                if (pos[v] < 0) {
                    heap[size] = v;
                    pos[v] = size;
                    size++;
                }
                sift_up(heap, pos, dist, pos[v]);
            }
        }
    }
    return settled;
}
