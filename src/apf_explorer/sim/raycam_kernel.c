/* The per-pixel stage of apf_explorer.sim.raycam.RayCamera._draw, in C.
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

/* One mip level's bilinear sample of channel ch (esize 1 or 4), or -1 outside. */
static inline int sample_level(const int32_t *q, const float *g, int slot, float ty,
                               const void *atlas, int64_t atlas_len, int esize,
                               float out[3])
{
    const int64_t width = q[1 + 4 * slot], left = q[2 + 4 * slot];
    const int64_t right = q[3 + 4 * slot], last = q[4 + 4 * slot];
    const float wx = g[2 * slot], scale = g[2 * slot + 1];
    float y = ty * scale;
    y = y - 0.5f;
    const float fl = floorf(y);
    const float wy = y - fl;
    const int64_t row = (int64_t)fl;
    int64_t r0 = row < 0 ? 0 : (row > last ? last : row);
    int64_t r1 = row + 1 < 0 ? 0 : (row + 1 > last ? last : row + 1);
    r0 *= width;
    r1 *= width;
    const int64_t i[4] = {left + r0, right + r0, left + r1, right + r1};
    for (int m = 0; m < 4; m++)
        if (i[m] < 0 || i[m] >= atlas_len)
            return -1;
    const int channels = esize == 1 ? 1 : 3;
    for (int ch = 0; ch < channels; ch++) {
        float t[4];
        for (int m = 0; m < 4; m++)
            t[m] = esize == 1 ? (float)((const uint8_t *)atlas)[i[m]]
                              : (float)((((const uint32_t *)atlas)[i[m]] >> (8 * ch)) & 0xFFu);
        const float top = t[0] + wx * (t[1] - t[0]);
        const float bottom = t[2] + wx * (t[3] - t[2]);
        out[ch] = top + wy * (bottom - top);
    }
    return 0;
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
            for (int64_t j = 0; j < n; j++, p++) {
                const float dterm = db * inv_slope_row[row];
                depth[p] = da + dterm;
                const float vterm = a1 * slope_row[row];
                const float ty = a0 + vterm;
                float v[3], v1[3];
                if (sample_level(q, g, 0, ty, atlas, atlas_len, esize, v) != 0)
                    return -1;
                if (lt != 0.0f) {
                    if (sample_level(q, g, 1, ty, atlas, atlas_len, esize, v1) != 0)
                        return -1;
                    for (int ch = 0; ch < (esize == 1 ? 1 : 3); ch++)
                        v[ch] = v[ch] + lt * (v1[ch] - v[ch]);
                }
                if (esize == 1) {
                    float o = v[0] + 0.5f;
                    ((uint8_t *)image)[p] = (uint8_t)(o > 255.0f ? 255.0f : o);
                } else {
                    uint32_t px = 0xFF000000u;
                    for (int ch = 0; ch < 3; ch++) {
                        float o = v[ch] + 0.5f;
                        px |= (uint32_t)(uint8_t)(o > 255.0f ? 255.0f : o) << (8 * ch);
                    }
                    ((uint32_t *)image)[p] = px;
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
