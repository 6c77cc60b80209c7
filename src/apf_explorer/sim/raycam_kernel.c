/* The per-pixel stage of apf_explorer.sim.raycam.RayCamera._draw, in C (paint_runs), and
 * the rays against the boxes of RayCamera._slab (slab_rays, at the end).
 *
 * The image is column-major (W x H, row = p % h) and made of runs: run r paints
 * run_lengths[r] consecutive pixels with piece run_index[r]'s attributes. Per pixel,
 * with the numpy version's float32 arithmetic operation for operation (built with
 * -ffp-contract=off: no fused multiply-add):
 *   depth = depth_a + depth_b * inv_slope_row[row]
 *   ty    = v0 + v1 * slope_row[row]
 *   index = base + (int32) ty * tw        (int32, wrapping as numpy's)
 *   image = atlas[index]                  (negative indices from the end, as np.take)
 * Returns 0, or -1 at an index outside the atlas (the caller then runs numpy, which
 * raises as before) or when the runs do not cover exactly w * h pixels.
 *
 * Trilinear pieces (filt_i non-NULL and filt_i[k * 10] != 0; records written by
 * RayCamera._filters): the pixel is instead, per mip level l of the one or two the
 * piece samples (t = filt_f[k * 8 + 4] != 0: two), as RayCamera._filter_numpy,
 *   y = ty * scale_l;  y = y - 0.5;  row = floor(y), wy = y - row
 *   rows row, row + 1 clamped to 0..last_l; columns left_l, right_l (atlas offsets)
 *   top = a + wx (b - a), bottom = c + wx (d - c), v_l = top + wy (bottom - top)
 *   value = v_0 (+ t (v_1 - v_0)), image = (uint8) min(value + 0.5, 255) per channel
 * (esize 1: grey; esize 4: R, G, B packed with alpha 255).
 */
#include <math.h>
#include <stdint.h>
#include <string.h>

#define FILTER_INTS 10
#define FILTER_FLOATS 8

/* floor() of a float within the int32 range, as floorf (no libm call). */
static inline float floor_f(float y)
{
    const float t = (float)(int32_t)y;
    return t > y ? t - 1.0f : t;
}

/* One level's parameters, read once per run; the run's texel indices checked once
 * (rows are clamped to 0..last, so every index lies between lo and hi). */
typedef struct {
    int64_t width, left, right, last;
    float wx, scale;
} level_t;

static inline int load_level(const int32_t *q, const float *g, int slot, int64_t atlas_len,
                             level_t *l)
{
    l->width = q[1 + 4 * slot];
    l->left = q[2 + 4 * slot];
    l->right = q[3 + 4 * slot];
    l->last = q[4 + 4 * slot];
    l->wx = g[2 * slot];
    l->scale = g[2 * slot + 1];
    const int64_t lo = l->left < l->right ? l->left : l->right;
    const int64_t hi = (l->left > l->right ? l->left : l->right) + l->last * l->width;
    return (l->last < 0 || lo < 0 || hi >= atlas_len) ? -1 : 0;
}

/* The two rows' offsets and the row weight of level l at level-0 texel row ty. */
static inline float rows_of(const level_t *l, float ty, int64_t *r0, int64_t *r1)
{
    float y = ty * l->scale;
    y = y - 0.5f;
    const float fl = floor_f(y);
    const int64_t row = (int64_t)fl;
    const int64_t a = row < 0 ? 0 : (row > l->last ? l->last : row);
    const int64_t b = row + 1 < 0 ? 0 : (row + 1 > l->last ? l->last : row + 1);
    *r0 = a * l->width;
    *r1 = b * l->width;
    return y - fl;
}

static inline float bilinear_grey(const uint8_t *atlas, const level_t *l, float ty)
{
    int64_t r0, r1;
    const float wy = rows_of(l, ty, &r0, &r1);
    const float a = (float)atlas[l->left + r0], b = (float)atlas[l->right + r0];
    const float c = (float)atlas[l->left + r1], d = (float)atlas[l->right + r1];
    const float top = a + l->wx * (b - a);
    const float bottom = c + l->wx * (d - c);
    return top + wy * (bottom - top);
}

static inline void bilinear_rgb(const uint32_t *atlas, const level_t *l, float ty, float out[3])
{
    int64_t r0, r1;
    const float wy = rows_of(l, ty, &r0, &r1);
    const uint32_t pa = atlas[l->left + r0], pb = atlas[l->right + r0];
    const uint32_t pc = atlas[l->left + r1], pd = atlas[l->right + r1];
    for (int ch = 0; ch < 3; ch++) {
        const int sh = 8 * ch;
        const float a = (float)((pa >> sh) & 0xFFu), b = (float)((pb >> sh) & 0xFFu);
        const float c = (float)((pc >> sh) & 0xFFu), d = (float)((pd >> sh) & 0xFFu);
        const float top = a + l->wx * (b - a);
        const float bottom = c + l->wx * (d - c);
        out[ch] = top + wy * (bottom - top);
    }
}

static inline uint8_t to_byte(float v)
{
    const float o = v + 0.5f;
    return (uint8_t)(o > 255.0f ? 255.0f : o);
}

int paint_runs(const int64_t *run_index, const int64_t *run_lengths, int64_t n_runs,
               const float *depth_a, const float *depth_b,
               const float *v0, const float *v1,
               const int32_t *base, const int32_t *tw,
               const float *inv_slope_row, const float *slope_row,
               int64_t w, int64_t h,
               const void *atlas, int64_t atlas_len, int esize,
               void *image, float *depth,
               const int32_t *filt_i, const float *filt_f)
{
    if (filt_i != NULL && esize != 1 && esize != 4)
        return -1;
    const int64_t total = w * h;
    int64_t p = 0;
    int64_t row = 0;
    for (int64_t r = 0; r < n_runs; r++) {
        const int64_t k = run_index[r];
        const int64_t n = run_lengths[r];
        if (n < 0 || p + n > total)
            return -1;
        const float da = depth_a[k], db = depth_b[k], a0 = v0[k], a1 = v1[k];
        const uint32_t b = (uint32_t)base[k], t = (uint32_t)tw[k];
        if (filt_i != NULL && filt_i[k * FILTER_INTS] != 0) {
            const int32_t *q = filt_i + k * FILTER_INTS;
            const float *g = filt_f + k * FILTER_FLOATS;
            const float lt = g[4];
            level_t l0, l1;
            if (load_level(q, g, 0, atlas_len, &l0) != 0)
                return -1;
            if (lt != 0.0f && load_level(q, g, 1, atlas_len, &l1) != 0)
                return -1;
            for (int64_t j = 0; j < n; j++, p++) {
                const float dterm = db * inv_slope_row[row];
                depth[p] = da + dterm;
                const float vterm = a1 * slope_row[row];
                const float ty = a0 + vterm;
                if (esize == 1) {
                    const uint8_t *tex = (const uint8_t *)atlas;
                    float v = bilinear_grey(tex, &l0, ty);
                    if (lt != 0.0f) {
                        const float v1 = bilinear_grey(tex, &l1, ty);
                        v = v + lt * (v1 - v);
                    }
                    ((uint8_t *)image)[p] = to_byte(v);
                } else {
                    const uint32_t *tex = (const uint32_t *)atlas;
                    float v[3], v1[3];
                    bilinear_rgb(tex, &l0, ty, v);
                    if (lt != 0.0f) {
                        bilinear_rgb(tex, &l1, ty, v1);
                        for (int ch = 0; ch < 3; ch++)
                            v[ch] = v[ch] + lt * (v1[ch] - v[ch]);
                    }
                    ((uint32_t *)image)[p] = 0xFF000000u | (uint32_t)to_byte(v[0])
                        | ((uint32_t)to_byte(v[1]) << 8) | ((uint32_t)to_byte(v[2]) << 16);
                }
                if (++row == h)
                    row = 0;
            }
            continue;
        }
        for (int64_t j = 0; j < n; j++, p++) {
            const float dterm = db * inv_slope_row[row];
            depth[p] = da + dterm;
            const float vterm = a1 * slope_row[row];
            const float ty = a0 + vterm;
            const int32_t tyi = (int32_t)ty;
            int64_t index = (int32_t)(b + (uint32_t)tyi * t);
            if (index < 0)
                index += atlas_len;
            if (index < 0 || index >= atlas_len)
                return -1;
            if (esize == 4)
                ((uint32_t *)image)[p] = ((const uint32_t *)atlas)[index];
            else if (esize == 1)
                ((uint8_t *)image)[p] = ((const uint8_t *)atlas)[index];
            else
                memcpy((char *)image + p * esize, (const char *)atlas + index * esize,
                       (size_t)esize);
            if (++row == h)
                row = 0;
        }
    }
    return p == total ? 0 : -1;
}

/* numpy's maximum and minimum (a NaN first argument wins, as theirs does) and clip */
static inline double max_np(double a, double b) { return (a >= b || a != a) ? a : b; }
static inline double min_np(double a, double b) { return (a <= b || a != a) ? a : b; }
static inline double clip_np(double x, double lo, double hi)
{
    if (x != x)
        return x;
    return x > lo ? (x < hi ? x : hi) : lo;
}

/* RayCamera._slab in C: rays c (W of them, direction dx[c], dy[c] from (ex, ey)) against
 * n convex polygons k, each the edges e of n . p <= o (normals[(k * edges + e) * 2 + 0/1],
 * offsets[k * edges + e]), Cyrus-Beck, in the numpy version's float64 arithmetic
 * operation for operation: per edge num = o - (nx ex + ny ey), den = dx nx + dy ny,
 * t = num / den; entering (den < 0) edges raise s_in to t (the edge's index kept in
 * face), leaving (den > 0) ones lower s_out to t; a ray parallel to an edge (den == 0)
 * with num < 0 is outside. Writes s_in, s_out, face and hit = s_in <= s_out and not
 * outside, each (W, n) row-major, s_in from -inf and s_out from +inf. */
void slab_rays(const double *normals, const double *offsets, int64_t n, int64_t edges,
               double ex, double ey, const double *dx, const double *dy, int64_t w,
               double *s_in, double *s_out, int64_t *face, uint8_t *hit)
{
    for (int64_t c = 0; c < w; c++) {
        const double rx = dx[c], ry = dy[c];
        for (int64_t k = 0; k < n; k++) {
            double lo = -INFINITY, hi = INFINITY;
            int64_t f = 0;
            int outside = 0;
            for (int64_t e = 0; e < edges; e++) {
                const double nx = normals[(k * edges + e) * 2];
                const double ny = normals[(k * edges + e) * 2 + 1];
                const double num = offsets[k * edges + e] - (nx * ex + ny * ey);
                const double den = rx * nx + ry * ny;
                const double t = num / den;
                if (den < 0 && t > lo) {
                    lo = t;
                    f = e;
                }
                if (den > 0)
                    hi = min_np(hi, t);           /* np.minimum, NaN and all */
                if (den == 0 && num < 0)
                    outside = 1;
            }
            const int64_t i = c * n + k;
            s_in[i] = lo;
            s_out[i] = hi;
            face[i] = f;
            hit[i] = (uint8_t)(lo <= hi && !outside);
        }
    }
}

/* RayCamera._draw's runs in C: per column c of w, the pieces j < n (nearest first) cover
 * rows [p0[c * n + j], p1[c * n + j]) (p0 == p1 == h for none). The column's rows are cut
 * at 0, h and every piece's p0 and p1 (sorted ascending); each stretch of at least one
 * row is a run of the nearest piece covering its first row (run_index c * n + j), or of
 * the background (w * n) where none does. Writes the runs column by column, in row
 * order, into run_index and run_lengths (room for w * (2 n + 1)); returns their number.
 * The numpy version's output exactly. */
int64_t runs_of_pieces(const int64_t *p0, const int64_t *p1, int64_t w, int64_t n, int64_t h,
                       int64_t *bounds, int64_t *run_index, int64_t *run_lengths)
{
    int64_t out = 0;
    const int64_t m = 2 * n + 2;
    for (int64_t c = 0; c < w; c++) {
        const int64_t *a = p0 + c * n, *b = p1 + c * n;
        bounds[0] = 0;
        for (int64_t j = 0; j < n; j++) {
            bounds[1 + j] = a[j];
            bounds[1 + n + j] = b[j];
        }
        bounds[m - 1] = h;
        for (int64_t i = 1; i < m; i++) {           /* insertion sort: m is small */
            const int64_t v = bounds[i];
            int64_t k = i - 1;
            while (k >= 0 && bounds[k] > v) {
                bounds[k + 1] = bounds[k];
                k--;
            }
            bounds[k + 1] = v;
        }
        for (int64_t i = 0; i + 1 < m; i++) {
            const int64_t start = bounds[i], len = bounds[i + 1] - start;
            if (len <= 0)
                continue;
            int64_t owner = w * n;
            for (int64_t j = 0; j < n; j++) {
                if (a[j] <= start && start < b[j]) {
                    owner = c * n + j;
                    break;
                }
            }
            run_index[out] = owner;
            run_lengths[out] = len;
            out++;
        }
    }
    return out;
}

/* RayCamera._draw's pieces in C. Per column c of w and visible primitive k of n (its
 * entry and exit depth s_in, s_out and hit flag (W, n); heights zmin, zmax; ground
 * flag), its three pieces 3 k + kind (front face, top below the eye, bottom above it)
 * cover rows [r0, r1) computed as the numpy version does, in float64 operation for
 * operation; a piece is drawn (ok) when its face is hit within near..far and r1 > r0.
 * Per column the drawn pieces are ordered by depth key (the primitive's max(s_in, near),
 * plus ground_key for the ground), ties in index order, then the undrawn ones in index
 * order (numpy's stable argsort with +inf keys for them). Returns n_vis, the most
 * pieces drawn in one column, and writes order, p0, p1 (W, n_vis: the first n_vis of
 * that order; p0 = p1 = h for an undrawn piece); slots and keys are scratch (3 n each).
 * The caller gives room for W * 3 n in order, p0 and p1, and compacts them to n_vis. */
int64_t pieces_of_columns(const double *s_in, const double *s_out, const uint8_t *hit,
                          const double *zmin, const double *zmax, const uint8_t *ground,
                          int64_t w, int64_t n, double cy, double fy, double ez,
                          double near, double far, double h, double ground_key,
                          int64_t *order, int64_t *p0, int64_t *p1, double *keys,
                          int64_t *slots, double *r0s, double *r1s, uint8_t *oks)
{
    const int64_t m = 3 * n;
    int64_t n_vis = 0;
    /* pass 1: the pieces' rows and drawn flags, the most drawn in one column */
    for (int64_t c = 0; c < w; c++) {
        int64_t count = 0;
        for (int64_t k = 0; k < n; k++) {
            const int64_t i = c * n + k;
            const double si = s_in[i], so = s_out[i];
            const int hk = hit[i] != 0;
            const double lo = max_np(si, near), hi = min_np(so, far);
            const double tz = fy * (ez - zmax[k]), bz = fy * (ez - zmin[k]);
            double *r0 = r0s + c * m + 3 * k, *r1 = r1s + c * m + 3 * k;
            uint8_t *ok = oks + c * m + 3 * k;
            r0[0] = ceil(max_np(cy + tz / si, 0.0));
            r1[0] = floor(min_np(cy + bz / si, h - 1.0)) + 1.0;
            r0[1] = ceil(clip_np(cy + tz / hi, 0.0, h));
            r1[1] = floor(clip_np(cy + tz / lo, -1.0, h - 1.0)) + 1.0;
            r0[2] = ceil(clip_np(cy + bz / lo, 0.0, h));
            r1[2] = floor(clip_np(cy + bz / hi, -1.0, h - 1.0)) + 1.0;
            const int span = hk && hi > lo;
            ok[0] = (uint8_t)(hk && si >= near && si <= far && r1[0] > r0[0]);
            ok[1] = (uint8_t)(span && zmax[k] < ez && r1[1] > r0[1]);
            ok[2] = (uint8_t)(span && zmin[k] > ez && r1[2] > r0[2]);
            count += ok[0] + ok[1] + ok[2];
        }
        if (count > n_vis)
            n_vis = count;
    }
    if (n_vis == 0)
        return 0;
    /* pass 2: per column the stable order, its first n_vis pieces' rows */
    for (int64_t c = 0; c < w; c++) {
        const double *r0 = r0s + c * m, *r1 = r1s + c * m;
        const uint8_t *ok = oks + c * m;
        int64_t drawn = 0;
        for (int64_t j = 0; j < m; j++) {
            if (!ok[j])
                continue;
            const int64_t k = j / 3;
            const double key = max_np(s_in[c * n + k], near) + (ground[k] ? ground_key : 0.0);
            int64_t q = drawn++;                   /* insertion, stable: after equal keys */
            while (q > 0 && keys[q - 1] > key) {
                keys[q] = keys[q - 1];
                slots[q] = slots[q - 1];
                q--;
            }
            keys[q] = key;
            slots[q] = j;
        }
        for (int64_t j = 0; j < m && drawn < n_vis; j++)
            if (!ok[j])
                slots[drawn++] = j;
        for (int64_t q = 0; q < n_vis; q++) {
            const int64_t j = slots[q];
            order[c * n_vis + q] = j;
            if (ok[j]) {
                p0[c * n_vis + q] = (int64_t)r0[j];
                p1[c * n_vis + q] = (int64_t)r1[j];
            } else {
                p0[c * n_vis + q] = p1[c * n_vis + q] = (int64_t)h;
            }
        }
    }
    return n_vis;
}

/* RayCamera._cylinder_sides' per-pixel stage in C: the runs k0..k1 (their first pixel
 * p_start, column-major, row = p % h) of pieces whose red (grey) colour red[k] is >= 0
 * (the cylinder sides; -1 for any other piece) are shaded as the numpy version does,
 * in float32 operation for operation:
 *   q = q0 + q1 * slope_row[row];  inv = 1 / sqrt(1 + q q)
 *   ndotl = (a + lz q) inv;  spec = max(2 ndotl q inv - lz, 0)
 *   value = (diffuse max(ndotl, 0) + specular spec spec) red + ambient red
 * grey (esize 1): min(value, 255) as uint8; colour (esize 4): factor = value /
 * max(red, 1), each channel min(col_ch factor, 255) as uint8, packed R, G, B, 255. */
void cylinder_sides(const int64_t *run_index, const int64_t *run_lengths, int64_t k0,
                    int64_t k1, int64_t p_start, int64_t h, const float *a, const float *q0,
                    const float *q1, const float *red, const float *green, const float *blue,
                    const float *slope_row, float lz, float diffuse, float specular,
                    float ambient, int esize, void *image)
{
    int64_t p = p_start;
    for (int64_t r = k0; r < k1; r++) {
        const int64_t k = run_index[r], n = run_lengths[r];
        const float col = red[k];
        if (!(col >= 0.0f)) {
            p += n;
            continue;
        }
        const float ak = a[k], qa = q0[k], qb = q1[k];
        for (int64_t j = 0; j < n; j++, p++) {
            const float q = qa + qb * slope_row[p % h];
            const float inv = 1.0f / sqrtf(1.0f + q * q);
            const float ndotl = (ak + lz * q) * inv;
            float spec = 2.0f * ndotl * q * inv - lz;
            spec = spec >= 0.0f ? spec : 0.0f;
            const float lit = ndotl >= 0.0f ? ndotl : 0.0f;
            const float value = (diffuse * lit + specular * spec * spec) * col + ambient * col;
            if (esize == 1) {
                ((uint8_t *)image)[p] = (uint8_t)(value <= 255.0f ? value : 255.0f);
            } else {
                const float factor = value / (col >= 1.0f ? col : 1.0f);
                const float cr = col * factor, cg = green[k] * factor, cb = blue[k] * factor;
                const uint32_t vr = (uint8_t)(cr <= 255.0f ? cr : 255.0f);
                const uint32_t vg = (uint8_t)(cg <= 255.0f ? cg : 255.0f);
                const uint32_t vb = (uint8_t)(cb <= 255.0f ? cb : 255.0f);
                ((uint32_t *)image)[p] = vr | (vg << 8) | (vb << 16) | 0xFF000000u;
            }
        }
    }
}
