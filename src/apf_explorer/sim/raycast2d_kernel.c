/* The lidar's ray-segment and ray-circle stage (raycast2d.PlanarRaycaster.cast) in C.
 *
 * The same arithmetic as the numpy version, operation for operation and in the same
 * order (built with -ffp-contract=off: no fused multiply-add), so both give the same bits:
 * for every ray i (unit direction dx, dy) the least t >= t_min over the segments
 * (w = start - origin, e = end - start) with |denom| > 1e-12 and 0 <= s <= 1, and over
 * the circles (c = centre - origin, radius r: the near root, or the far one from inside).
 * best[i] = INFINITY where nothing is met. */
#include <math.h>
#include <stdint.h>

void cast_rays(int64_t n, const double *dirs, int64_t m, const double *wx, const double *wy,
               const double *ex, const double *ey, int64_t c, const double *cx,
               const double *cy, const double *r, double t_min, double *best)
{
    for (int64_t i = 0; i < n; ++i) {
        const double dx = dirs[2 * i], dy = dirs[2 * i + 1];
        double b_t = INFINITY;
        for (int64_t j = 0; j < m; ++j) {
            const double denom = dx * ey[j] - dy * ex[j];
            if (!(fabs(denom) > 1e-12))
                continue;
            const double t = (wx[j] * ey[j] - wy[j] * ex[j]) / denom;
            const double s = (wx[j] * dy - wy[j] * dx) / denom;
            if (s >= 0.0 && s <= 1.0 && t >= t_min && t < b_t)
                b_t = t;
        }
        for (int64_t k = 0; k < c; ++k) {
            const double b = dx * cx[k] + dy * cy[k];
            const double disc = b * b - ((cx[k] * cx[k] + cy[k] * cy[k]) - r[k] * r[k]);
            if (!(disc >= 0.0))
                continue;
            const double root = sqrt(disc);
            const double near = b - root, far = b + root;
            const double t = near >= t_min ? near : far;
            if (t >= t_min && t < b_t)
                b_t = t;
        }
        best[i] = b_t;
    }
}
