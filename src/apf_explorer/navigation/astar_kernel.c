/* A* on an 8-connected grid of cell costs: the compiled kernel of
 * apf_explorer.navigation.global_planner (which has the same search in Python as a
 * fallback and as the oracle of its unit tests).
 *
 * cost: h*w floats, row-major; a cell's cost per metre of travel (>= min_cost), or
 * INFINITY (not enterable). The edge a->b costs step * (cost[a] + cost[b]) / 2, step 1 or
 * sqrt(2) cells; the heuristic is the octile distance times min_cost (admissible and
 * consistent). Ties are broken toward larger g (deeper nodes first).
 * path: room for h*w cell indices; returns the number of cells written (start first),
 * 0 when the goal cannot be reached, -1 when memory runs out.
 */
#include <math.h>
#include <stdlib.h>

typedef struct { float f; float g; int idx; } item;

static void push(item *heap, int *n, item it) {
    int i = (*n)++;
    while (i > 0) {
        int p = (i - 1) / 2;
        if (heap[p].f < it.f || (heap[p].f == it.f && heap[p].g >= it.g)) break;
        heap[i] = heap[p];
        i = p;
    }
    heap[i] = it;
}

static item pop(item *heap, int *n) {
    item top = heap[0];
    item last = heap[--(*n)];
    int i = 0;
    for (;;) {
        int l = 2 * i + 1, r = l + 1, m = i;
        item *best = &last;
        if (l < *n && (heap[l].f < best->f || (heap[l].f == best->f && heap[l].g > best->g))) {
            m = l; best = &heap[l];
        }
        if (r < *n && (heap[r].f < best->f || (heap[r].f == best->f && heap[r].g > best->g))) {
            m = r; best = &heap[r];
        }
        if (m == i) break;
        heap[i] = heap[m];
        i = m;
    }
    if (*n > 0) heap[i] = last;
    return top;
}

static float octile(int r, int c, int gr, int gc) {
    int dr = abs(r - gr), dc = abs(c - gc);
    int lo = dr < dc ? dr : dc, hi = dr < dc ? dc : dr;
    return (float)(hi - lo) + 1.41421356f * (float)lo;
}

int astar_grid(const float *cost, int h, int w, int start, int goal, float min_cost,
               int *path, int *expanded) {
    static const int DR[8] = {-1, 1, 0, 0, -1, -1, 1, 1};
    static const int DC[8] = {0, 0, -1, 1, -1, 1, -1, 1};
    static const float STEP[8] = {1, 1, 1, 1, 1.41421356f, 1.41421356f, 1.41421356f,
                                  1.41421356f};
    int n = h * w, count = 0, size = 0, cap = 8 * n + 1, result = 0;
    float *g = malloc(sizeof(float) * n);
    int *parent = malloc(sizeof(int) * n);
    unsigned char *closed = calloc(n, 1);
    item *heap = malloc(sizeof(item) * cap);
    int gr = goal / w, gc = goal % w;
    *expanded = 0;
    if (!g || !parent || !closed || !heap) { result = -1; goto done; }
    for (int i = 0; i < n; i++) { g[i] = INFINITY; parent[i] = -1; }
    if (!isfinite(cost[start]) || !isfinite(cost[goal])) goto done;
    g[start] = 0.0f;
    push(heap, &size, (item){min_cost * octile(start / w, start % w, gr, gc), 0.0f, start});
    while (size > 0) {
        item it = pop(heap, &size);
        int a = it.idx;
        if (closed[a]) continue;
        closed[a] = 1;
        count++;
        if (a == goal) break;
        int r = a / w, c = a % w;
        for (int k = 0; k < 8; k++) {
            int rr = r + DR[k], cc = c + DC[k];
            if (rr < 0 || rr >= h || cc < 0 || cc >= w) continue;
            int b = rr * w + cc;
            if (closed[b] || !isfinite(cost[b])) continue;
            if (k >= 4 && (!isfinite(cost[r * w + cc]) || !isfinite(cost[rr * w + c])))
                continue;                         /* no corner cutting */
            float ng = g[a] + STEP[k] * 0.5f * (cost[a] + cost[b]);
            if (ng < g[b]) {
                g[b] = ng;
                parent[b] = a;
                if (size >= cap) { result = -1; goto done; }
                push(heap, &size, (item){ng + min_cost * octile(rr, cc, gr, gc), ng, b});
            }
        }
    }
    *expanded = count;
    if (closed[goal]) {
        int len = 0;
        for (int v = goal; v != -1; v = parent[v]) path[len++] = v;
        for (int i = 0; i < len / 2; i++) {
            int t = path[i]; path[i] = path[len - 1 - i]; path[len - 1 - i] = t;
        }
        result = len;
    }
done:
    free(g); free(parent); free(closed); free(heap);
    return result;
}
