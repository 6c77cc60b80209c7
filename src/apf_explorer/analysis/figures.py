"""The report's chapter 8 figures as PNG files, drawn with matplotlib's Agg canvas.

One function per figure; each takes arrays (from :mod:`.metrics` and :mod:`.bag`) and
the output path, writes one PNG and returns its path. No pyplot: every figure is a
``matplotlib.figure.Figure`` on a ``FigureCanvasAgg``, so nothing needs a display and
no global state is shared between calls.

- :func:`path_figure` - Fig. 17, the path by odometry and by ground truth over the world
  (obstacles from the SDF via :func:`apf_explorer.worlds.derived.footprints_2d`, ArUco
  markers);
- :func:`xy_error_figure` - Fig. 18, odometry error in x and y over time;
- :func:`error_norm_figure` - Fig. 8, norm of the position error (several runs on one
  plot: imu versus passive odometry);
- :func:`yaw_figure` - Fig. 19, IMU yaw versus ground truth;
- :func:`wheel_speeds_figure` - Fig. 15, /diff_wheels/vel versus /joint_states;
- :func:`tracking_error_figure` - Fig. 20, the controller's tracking error, eq. (46);
- :func:`wheel_commands_figure` - Fig. 21, the commanded wheel speeds (eqs. 44-45);
- :func:`map_figure` - Fig. 16, the saved occupancy grid;
- :func:`distributions_figure`, :func:`sweep_figure` - the campaign report's (issue 18).
"""
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon
import numpy as np

DPI = 110
WIDE = (8.0, 4.5)            # [in] time plots
SQUARE = (7.5, 7.5)          # [in] plan views
COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple")


MAX_POINTS = 4000          # per plotted line; longer series are thinned (min/max kept)


def thin(t, y, max_points=MAX_POINTS):
    """(t, y) reduced to about ``max_points`` samples for drawing: per bucket of
    consecutive samples the minimum and the maximum of y, in time order, so peaks stay."""
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    n = len(t)
    if n <= max_points:
        return t, y
    size = int(np.ceil(n / (max_points / 2.0)))
    whole = (n // size) * size
    buckets = np.where(np.isfinite(y[:whole]), y[:whole], 0.0).reshape(-1, size)
    base = np.arange(0, whole, size)
    lo, hi = base + np.argmin(buckets, axis=1), base + np.argmax(buckets, axis=1)
    idx = np.unique(np.concatenate([lo, hi, np.arange(whole, n)]))   # sorted, no repeats
    return t[idx], y[idx]


def _line(ax, t, y, **style):
    return ax.plot(*thin(t, y), **style)


def _figure(size=WIDE, rows=1, sharex=True):
    fig = Figure(figsize=size, dpi=DPI, layout="constrained")   # one draw, no tight_layout
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, 1, sharex=sharex, squeeze=False)[:, 0]
    for ax in axes:
        ax.grid(True, alpha=0.3)
    return fig, axes


def _readable_y(ax, values, min_span):
    """No offset notation, and at least ``min_span`` of y range (a constant signal would
    otherwise be magnified into its rounding noise)."""
    ax.ticklabel_format(axis="y", useOffset=False, style="plain")
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if len(v) and float(np.max(v) - np.min(v)) < min_span:
        mid = 0.5 * float(np.max(v) + np.min(v))
        ax.set_ylim(mid - min_span / 2.0, mid + min_span / 2.0)


def _save(fig, path):
    fig.savefig(path, dpi=DPI)
    return path


def draw_world(ax, footprints, markers=()):
    """Obstacles (worlds.derived.Footprint) in grey and ArUco markers
    (worlds.derived.ArucoMarker) with ids."""
    for fp in footprints:
        if fp.kind == "circle":
            ax.add_patch(Circle(fp.centre, fp.radius, facecolor="0.75", edgecolor="0.35",
                                linewidth=0.6, zorder=1))
        else:
            ax.add_patch(Polygon(np.asarray(fp.points), closed=True, facecolor="0.75",
                                 edgecolor="0.35", linewidth=0.6, zorder=1))
    for m in markers:
        x, y = m.position[0], m.position[1]
        ax.plot([x], [y], marker="s", color="black", markersize=5, zorder=4)
        ax.annotate("id %d" % m.id, (x, y), xytext=(x + 0.3 * m.normal[0] + 0.15,
                                                    y + 0.3 * m.normal[1] + 0.15),
                    fontsize=8, zorder=4)


def path_figure(path, paths, footprints=(), markers=(), minima=(), title=None):
    """Fig. 17. ``paths``: (label, x, y) per line; ``minima``: (x, y) of local minima."""
    fig, (ax,) = _figure(SQUARE)
    draw_world(ax, footprints, markers)
    for i, (label, x, y) in enumerate(paths):
        ax.plot(x, y, color=COLOURS[i % len(COLOURS)], linewidth=1.2, label=label, zorder=3)
    drawn = [(i, x, y) for i, (_, x, y) in enumerate(paths) if len(x)]
    if drawn:
        ax.plot(drawn[0][1][0], drawn[0][2][0], marker="o", color="green", markersize=7,
                linestyle="none", label="start", zorder=5)
    for n, (i, x, y) in enumerate(drawn):     # each path's end, in its colour
        ax.plot(x[-1], y[-1], marker="X", color=COLOURS[i % len(COLOURS)], markersize=9,
                markeredgecolor="black", linestyle="none", label="end" if n == 0 else None,
                zorder=5)
    if len(minima):
        mx, my = zip(*minima)
        ax.plot(mx, my, marker="x", color="purple", markersize=8, linestyle="none",
                label="local minima (%d)" % len(minima), zorder=5)
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    _zoom_on_small_paths(ax, paths, footprints)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title or "Robot path: odometry and ground truth")
    ax.legend(loc="best", fontsize=8)
    return _save(fig, path)


ZOOM_FRACTION = 1.0 / 3.0   # a path spanning less than this of the world: zoom on it
ZOOM_MARGIN = 1.0           # [m] at least this much world around a zoomed path


def _zoom_on_small_paths(ax, paths, footprints):
    xs = np.concatenate([np.asarray(x, dtype=float) for _, x, _ in paths] or [np.zeros(0)])
    ys = np.concatenate([np.asarray(y, dtype=float) for _, _, y in paths] or [np.zeros(0)])
    ok = np.isfinite(xs) & np.isfinite(ys)
    if not ok.any() or not len(footprints):
        return
    xs, ys = xs[ok], ys[ok]
    corners = np.array([p for fp in footprints for p in (
        fp.points if fp.kind == "polygon" else
        [(fp.centre[0] - fp.radius, fp.centre[1] - fp.radius),
         (fp.centre[0] + fp.radius, fp.centre[1] + fp.radius)])])
    world_span = float(np.max(np.ptp(corners, axis=0)))
    span = max(float(np.ptp(xs)), float(np.ptp(ys)))
    if span >= ZOOM_FRACTION * world_span:
        return
    margin = max(ZOOM_MARGIN, 0.2 * span)
    ax.set_xlim(xs.min() - margin, xs.max() + margin)
    ax.set_ylim(ys.min() - margin, ys.max() + margin)


def xy_error_figure(path, error):
    """Fig. 18: ``error`` a metrics.PoseError."""
    fig, (ax,) = _figure()
    _line(ax, error.t, error.ex, label="x error", color=COLOURS[0], linewidth=1.0)
    _line(ax, error.t, error.ey, label="y error", color=COLOURS[1], linewidth=1.0)
    ax.axhline(0.0, color="0.4", linewidth=0.6)
    _readable_y(ax, np.concatenate([error.ex, error.ey, [0.0]]), 0.01)
    ax.set_xlabel("simulated time [s]")
    ax.set_ylabel("odometry - ground truth [m]")
    ax.set_title("Error on the x and y coordinates")
    ax.legend(loc="best", fontsize=8)
    return _save(fig, path)


def error_norm_figure(path, runs):
    """Fig. 8: ``runs`` a list of (label, metrics.PoseError)."""
    fig, (ax,) = _figure()
    for i, (label, error) in enumerate(runs):
        _line(ax, error.t, error.norm, label=label, color=COLOURS[i % len(COLOURS)],
              linewidth=1.0)
    ax.set_xlabel("simulated time [s]")
    ax.set_ylabel("position error norm [m]")
    ax.set_title("Norm of the position error (ground truth as reference)")
    peak = max([float(np.nanmax(e.norm)) for _, e in runs if len(e.norm)] or [0.0])
    ax.set_ylim(0.0, max(1.15 * peak, 0.01))
    ax.ticklabel_format(axis="y", useOffset=False, style="plain")
    ax.legend(loc="best", fontsize=8)
    return _save(fig, path)


def yaw_figure(path, comparison, label="IMU"):
    """Fig. 19: ``comparison`` a metrics.YawComparison; the error below in degrees."""
    fig, (ax, ax_err) = _figure((8.0, 6.0), rows=2)
    _line(ax, comparison.t, comparison.truth, label="ground truth", color=COLOURS[1],
          linewidth=2.2, alpha=0.7)
    _line(ax, comparison.t, comparison.yaw, label=label, color=COLOURS[0], linewidth=1.0)
    ax.set_ylabel("yaw (unwrapped) [rad]")
    ax.set_title("Yaw: %s versus ground truth" % label)
    ax.legend(loc="best", fontsize=8)
    _line(ax_err, comparison.t, np.degrees(comparison.error), color=COLOURS[2], linewidth=0.8)
    _readable_y(ax_err, np.degrees(comparison.error), 1.0)
    ax_err.set_ylabel("%s - truth [deg]" % label)
    ax_err.set_xlabel("simulated time [s]")
    return _save(fig, path)


def wheel_speeds_figure(path, encoder, joint_states):
    """Fig. 15: ``encoder`` and ``joint_states`` are (t, left, right) [s, rad/s]."""
    fig, axes = _figure((8.0, 6.0), rows=2)
    for ax, side, k in ((axes[0], "left", 1), (axes[1], "right", 2)):
        if encoder is not None:
            _line(ax, encoder[0], encoder[k], label="/diff_wheels/vel", color=COLOURS[0],
                  linewidth=2.2, alpha=0.7)
        if joint_states is not None:
            _line(ax, joint_states[0], joint_states[k], label="/joint_states",
                  color=COLOURS[1], linewidth=1.0, linestyle="--")
        ax.set_ylabel("%s wheel [rad/s]" % side)
        _readable_y(ax, np.concatenate([np.asarray(src[k], dtype=float)
                                        for src in (encoder, joint_states) if src is not None]),
                    0.5)
        ax.legend(loc="best", fontsize=8)
    axes[0].set_title("Wheel speeds: encoder plugin versus joint_states")
    axes[1].set_xlabel("simulated time [s]")
    return _save(fig, path)


def tracking_error_figure(path, error):
    """Fig. 20: ``error`` a metrics.TrackingError (eq. 46 on the point B)."""
    fig, (ax,) = _figure()
    for values, label, colour in ((error.ex, "e_x", COLOURS[0]), (error.ey, "e_y", COLOURS[1])):
        if np.isfinite(values).any():         # a norm-only recording has no components
            _line(ax, error.t, values, label=label, color=colour, linewidth=1.0)
    _line(ax, error.t, error.norm, label="|e|", color="0.2", linewidth=0.8, alpha=0.7)
    ax.axhline(0.0, color="0.4", linewidth=0.6)
    _readable_y(ax, np.concatenate([error.ex, error.ey, error.norm, [0.0]]), 0.1)
    ax.set_xlabel("simulated time [s]")
    ax.set_ylabel("tracking error on B [m]")
    ax.set_title("Controller tracking error e = q_local_goal - q_robot (eq. 46)")
    ax.legend(loc="best", fontsize=8)
    return _save(fig, path)


def wheel_commands_figure(path, left, right):
    """Fig. 21: ``left``, ``right`` are (t, command) [s, rad/s] or None."""
    fig, (ax,) = _figure()
    for (label, series), colour in zip((("left", left), ("right", right)), COLOURS):
        if series is not None:
            _line(ax, series[0], series[1], label="%s wheel" % label, color=colour,
                  linewidth=0.9)
    ax.set_xlabel("simulated time [s]")
    ax.set_ylabel("commanded wheel speed [rad/s]")
    _readable_y(ax, np.concatenate([np.asarray(v[1], dtype=float) for v in (left, right)
                                    if v is not None] or [np.zeros(0)]), 0.5)
    ax.set_title("Commanded wheel angular velocities")
    ax.legend(loc="best", fontsize=8)
    return _save(fig, path)


def map_figure(path, data, resolution, origin, overlay=None, title=None):
    """Fig. 16: ``data`` int8 cells (row 0 at the bottom; -1 unknown, 0..100), cell size
    ``resolution`` [m], ``origin`` (x, y, yaw) of cell (0, 0); ``overlay`` an optional
    (label, x, y) path drawn on top. A rotated origin (yaw != 0) is drawn unrotated and
    said so in the title."""
    data = np.asarray(data)
    height, width = data.shape
    shade = np.full(data.shape, 0.80)                   # unknown: light grey
    known = data >= 0
    shade[known] = 1.0 - np.clip(data[known], 0, 100) / 100.0   # free white, occupied black
    fig, (ax,) = _figure(SQUARE)
    ax.grid(False)
    ax.set_facecolor("0.80")                            # outside the grid: unknown too
    x0, y0 = origin[0], origin[1]
    ax.imshow(shade, cmap="gray", vmin=0.0, vmax=1.0, origin="lower", interpolation="nearest",
              extent=(x0, x0 + width * resolution, y0, y0 + height * resolution))
    xs, ys = [], []
    seen = np.argwhere(known)
    if len(seen):                                       # zoom on what was seen...
        (r0, c0), (r1, c1) = seen.min(axis=0), seen.max(axis=0)
        xs += [x0 + c0 * resolution, x0 + (c1 + 1) * resolution]
        ys += [y0 + r0 * resolution, y0 + (r1 + 1) * resolution]
    if overlay is not None:
        label, x, y = overlay
        ax.plot(x, y, color=COLOURS[0], linewidth=0.9, alpha=0.8, label=label)
        ax.legend(loc="best", fontsize=8)
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        if np.isfinite(x).any():                        # ...and on the path
            xs += [np.nanmin(x), np.nanmax(x)]
            ys += [np.nanmin(y), np.nanmax(y)]
    if xs:
        pad = max(0.5, 0.03 * max(max(xs) - min(xs), max(ys) - min(ys)))
        ax.set_xlim(min(xs) - pad, max(xs) + pad)
        ax.set_ylim(min(ys) - pad, max(ys) + pad)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    note = "" if abs(origin[2]) < 1e-9 else " (origin yaw %.3f rad not drawn)" % origin[2]
    ax.set_title((title or "Generated map (%d x %d cells, %.3f m)" % (width, height, resolution))
                 + note)
    return _save(fig, path)


def distributions_figure(path, series):
    """Campaign report: histograms of the runs' mission time [s simulated] and path length
    [m]; ``series``: [(label, times, lengths)], one colour per label (e.g. world kind)."""
    fig, axes = _figure(size=(8.0, 6.0), rows=2, sharex=False)
    for ax, k, name in ((axes[0], 1, "mission time [s simulated]"),
                        (axes[1], 2, "path length [m]")):
        values = [np.asarray(s[k], dtype=float) for s in series]
        everything = np.concatenate(values) if values else np.zeros(0)
        if len(everything):
            bins = np.histogram_bin_edges(everything, bins=min(20, max(5, len(everything))))
            for (label, *_), v, colour in zip(series, values, COLOURS * 10):
                if len(v):
                    ax.hist(v, bins=bins, alpha=0.6, color=colour, label="%s (%d)" % (label, len(v)))
            ax.legend(loc="upper right")
        ax.set_xlabel(name)
        ax.set_ylabel("runs")
    return _save(fig, path)


def sweep_figure(path, name, labels, rates, intervals, times):
    """Campaign report, one swept parameter: the success rate with its 95 % interval per
    value (top) and each run's mission time per value (bottom, successful runs filled)."""
    fig, axes = _figure(size=(8.0, 6.0), rows=2, sharex=True)
    x = np.arange(len(labels))
    rate = np.asarray([np.nan if r is None else 100.0 * r for r in rates])
    lo = np.asarray([np.nan if c is None else 100.0 * c[0] for c in intervals])
    hi = np.asarray([np.nan if c is None else 100.0 * c[1] for c in intervals])
    axes[0].errorbar(x, rate, yerr=[rate - lo, hi - rate], fmt="o", capsize=6,
                     color=COLOURS[0])
    axes[0].set_ylim(-5, 105)
    axes[0].set_ylabel("success [%] (95 % interval)")
    axes[0].set_title(name)
    for i, runs in enumerate(times):
        for t, ok in runs:
            axes[1].plot(i, t, "o", color=COLOURS[0] if ok else COLOURS[3],
                         fillstyle="full" if ok else "none")
    axes[1].set_ylabel("mission time [s simulated]")
    axes[1].set_xticks(x, labels)
    axes[1].set_xlabel(name)
    return _save(fig, path)
