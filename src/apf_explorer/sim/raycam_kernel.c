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
 */
#include <stdint.h>
#include <string.h>

int paint_runs(const int64_t *run_index, const int64_t *run_lengths, int64_t n_runs,
               const float *depth_a, const float *depth_b,
               const float *v0, const float *v1,
               const int32_t *base, const int32_t *tw,
               const float *inv_slope_row, const float *slope_row,
               int64_t w, int64_t h,
               const void *atlas, int64_t atlas_len, int esize,
               void *image, float *depth)
{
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
