"""Planar ray casting against the static world, in numpy (the lidar's fast path).

The worlds of our SDF subset are static; when every obstacle is an upright prism (a box
or cylinder whose axis is vertical), a horizontal lidar ray at height z meets exactly
the 2D footprints of the obstacles whose height range contains z. This casts all rays
against those segments and circles at once: 720 rays in well under a millisecond, where
PyBullet's rayTestBatch takes about 3 ms in the rooms world. `supports(world)` tells
whether a world qualifies; the engine falls back to PyBullet's ray casts otherwise (and
a parameter selects PyBullet's always).
"""
import numpy as np

from apf_explorer.sim import sdf

UPRIGHT_TOLERANCE = 1e-6


def supports(world):
    """True when every non-ground collision shape is an upright box or cylinder."""
    for placed in world.placed_shapes():
        shape = placed.shape
        if not shape.collision or shape.kind == "plane":
            continue
        if shape.kind not in ("box", "cylinder"):
            return False
        if abs(placed.rotation[2, 2] - 1.0) > UPRIGHT_TOLERANCE:
            return False
    return True


class PlanarRaycaster:
    """Cast rays in the horizontal plane at a given height against the world's footprints."""

    def __init__(self, world):
        self.footprints = sdf.footprints_2d(world)
        self._cache = {}

    def _geometry(self, z):
        key = round(z, 3)
        if key not in self._cache:
            starts, ends, centres, radii = [], [], [], []
            for fp in self.footprints:
                if not fp.zmin <= z <= fp.zmax:
                    continue
                if fp.kind == "circle":
                    centres.append(fp.centre)
                    radii.append(fp.radius)
                else:
                    pts = np.asarray(fp.points, dtype=float)
                    starts.append(pts)
                    ends.append(np.roll(pts, -1, axis=0))
            seg_p = np.concatenate(starts) if starts else np.zeros((0, 2))
            seg_e = (np.concatenate(ends) - seg_p) if ends else np.zeros((0, 2))
            self._cache[key] = (seg_p, seg_e, np.asarray(centres, dtype=float).reshape(-1, 2),
                                np.asarray(radii, dtype=float))
        return self._cache[key]

    def cast(self, origin, directions, t_min, t_max):
        """Distances [m] along unit ``directions`` (N x 2) from ``origin`` (x, y, z) to the
        first obstacle with t_min <= t <= t_max; inf where there is none."""
        ox, oy, oz = origin
        seg_p, seg_e, centres, radii = self._geometry(oz)
        d = np.asarray(directions, dtype=float)
        best = np.full(len(d), np.inf)
        if len(seg_p):
            wx, wy = seg_p[:, 0] - ox, seg_p[:, 1] - oy            # (M,)
            ex, ey = seg_e[:, 0], seg_e[:, 1]
            dx, dy = d[:, 0:1], d[:, 1:2]                          # (N, 1)
            denom = dx * ey - dy * ex                              # (N, M)
            with np.errstate(divide="ignore", invalid="ignore"):
                t = (wx * ey - wy * ex) / denom
                s = (wx * dy - wy * dx) / denom
            ok = (np.abs(denom) > 1e-12) & (s >= 0.0) & (s <= 1.0) & (t >= t_min)
            best = np.minimum(best, np.where(ok, t, np.inf).min(axis=1))
        if len(radii):
            cx, cy = centres[:, 0] - ox, centres[:, 1] - oy        # origin -> centre (C,)
            b = d[:, 0:1] * cx + d[:, 1:2] * cy                    # (N, C)
            disc = b * b - (cx * cx + cy * cy - radii * radii)
            with np.errstate(invalid="ignore"):
                root = np.sqrt(disc)
            near, far = b - root, b + root
            t = np.where(near >= t_min, near, far)                 # from inside: the far side
            ok = (disc >= 0.0) & (t >= t_min)
            best = np.minimum(best, np.where(ok, t, np.inf).min(axis=1))
        best[best > t_max] = np.inf
        return best
