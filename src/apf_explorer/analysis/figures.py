"""The report's chapter 8 figures, drawn with matplotlib's Agg canvas, saved as PNG and SVG.

One function per figure; each takes arrays (from :mod:`.metrics` and :mod:`.bag`) and
returns a ``matplotlib.figure.Figure``; :func:`save` writes it as ``NAME.png`` and
``NAME.svg`` side by side. No pyplot: every figure is a ``Figure`` on a
``FigureCanvasAgg``, so nothing needs a display and no global state is shared.

Titles say in plain words what is shown, with the technical report's figure number in
brackets. Every time plot marks the mission's events (:class:`Event`: a room entered,
an ArUco id first seen, a local minimum met) as vertical lines.

- :func:`path_figure` - Fig. 17, the path by odometry and by ground truth over the world
  (obstacles from the SDF via :func:`apf_explorer.worlds.derived.footprints_2d`, ArUco
  markers), start and end marked, arrows in the direction of travel;
- :func:`xy_error_figure` - Fig. 18, odometry error in x and y over time;
- :func:`error_norm_figure` - Fig. 8, norm of the position error (several runs on one
  plot: imu versus passive odometry);
- :func:`yaw_figure` - Fig. 19, IMU yaw versus ground truth;
- :func:`wheel_speeds_figure` - Fig. 15, each wheel's commanded and measured speed and
  their difference;
- :func:`tracking_error_figure` - Fig. 20, the controller's tracking error, eq. (46);
- :func:`wheel_commands_figure` - Fig. 21, the commanded wheel speeds (eqs. 44-45);
- :func:`map_figure` - Fig. 16, the saved occupancy grid, with a legend;
- :func:`distributions_figure`, :func:`sweep_figure` - the campaign report's (issue 18).
"""
import os
from dataclasses import dataclass

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Patch, Polygon
from matplotlib.transforms import blended_transform_factory
import numpy as np

from apf_explorer.analysis.metrics import held

DPI = 110
WIDE = (8.0, 4.5)            # [in] time plots
SQUARE = (7.5, 7.5)          # [in] plan views
COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple")
TITLE_SIZE = 11
FORMATS = ("png", "svg")     # what :func:`save` writes, side by side


MAX_POINTS = 4000          # per plotted line; longer series are thinned (min/max kept)


@dataclass(frozen=True)
class Event:
    """A moment of the mission drawn on the time plots: ``t`` [s, simulated], ``kind`` one
    of :data:`EVENT_STYLES`' keys, ``label`` the short text written by its line."""
    t: float
    kind: str
    label: str = ""


# kind -> (legend text, colour, line style)
EVENT_STYLES = {
    "room": ("room entered", "tab:green", "-"),
    "marker": ("ArUco id first seen", "tab:red", "--"),
    "minimum": ("local minimum met", "tab:purple", ":"),
}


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


def _figure(size=WIDE, rows=1, sharex=True, heights=None):
    fig = Figure(figsize=size, dpi=DPI, layout="constrained")   # one draw, no tight_layout
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, 1, sharex=sharex, squeeze=False,
                        gridspec_kw={"height_ratios": heights} if heights else None)[:, 0]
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


# key -> (what the figure shows, in plain words; the technical report's figure number)
TITLES = {
    "fig17": ("Where the robot drove, by odometry and by ground truth", 17),
    "fig18": ("Odometry error in x and in y", 18),
    "fig08": ("How far the odometry is from the true position", 8),
    "fig19": ("Heading: IMU against ground truth", 19),
    "fig15": ("Wheel speeds: commanded, measured, and the difference", 15),
    "fig20": ("How far the robot trails the setpoint it is steered to", 20),
    "fig21": ("Wheel speeds the controller commanded", 21),
    "fig16": ("Map the robot built", 16),
}


def title_of(key, detail=""):
    """The title of figure ``key``: its plain words, ``detail`` after a colon, then the
    report's figure number in brackets."""
    text, number = TITLES[key]
    return "%s%s (report Fig. %d)" % (text, ": " + detail if detail else "", number)


def _title(target, key, detail=""):
    """:func:`title_of` as the title of an axes or a figure (``suptitle``)."""
    full = title_of(key, detail)
    if isinstance(target, Figure):
        target.suptitle(full, fontsize=TITLE_SIZE)
    else:
        target.set_title(full, fontsize=TITLE_SIZE)


def draw_events(axes, events):
    """Each :class:`Event` as a vertical line on every axes of ``axes`` (a list sharing
    the time axis); on the first, its label by the line and one legend entry per kind
    (the entries come first in that axes' legend). Returns the lines drawn on the first."""
    events = sorted(events, key=lambda e: e.t)
    first = []
    for n, ax in enumerate(axes):
        labelled = set()
        for ev in events:
            text, colour, style = EVENT_STYLES[ev.kind]
            legend = text if n == 0 and ev.kind not in labelled else "_nolegend_"
            labelled.add(ev.kind)
            line = ax.axvline(ev.t, color=colour, linestyle=style, linewidth=1.0, alpha=0.8,
                              label=legend, zorder=1)
            line.set_gid("event-%s" % ev.kind)
            if n == 0:
                first.append(line)
                if ev.label:
                    ax.text(ev.t, 0.98, " " + ev.label, transform=blended_transform_factory(
                        ax.transData, ax.transAxes), rotation=90, va="top", ha="right",
                        fontsize=7, color=colour, clip_on=True)
    return first


def _legend(ax):
    """A time plot's legend, outside on the right so it hides neither a curve nor an
    event's label, the event entries after the data's (when there is anything)."""
    handles, labels = ax.get_legend_handles_labels()
    kinds = {v[0] for v in EVENT_STYLES.values()}
    order = [i for i, l in enumerate(labels) if l not in kinds] + \
            [i for i, l in enumerate(labels) if l in kinds]
    if order:
        ax.legend([handles[i] for i in order], [labels[i] for i in order],
                  loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0,
                  fontsize=8)


def save(fig, path):
    """``fig`` written as ``path`` (a PNG) and the same name with .svg next to it; the PNG's
    path is returned."""
    base = os.path.splitext(path)[0]
    for fmt in FORMATS:
        fig.savefig("%s.%s" % (base, fmt), dpi=DPI, format=fmt)
    return base + ".png"


def svg_of(path):
    """The SVG written next to the PNG ``path`` by :func:`save`."""
    return os.path.splitext(path)[0] + ".svg"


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
    for n, m in enumerate(markers):
        x, y = m.position[0], m.position[1]
        ax.plot([x], [y], marker="s", color="black", markersize=5, linestyle="none",
                label="ArUco marker" if n == 0 else None, zorder=4)
        ax.annotate("id %d" % m.id, (x, y), xytext=(x + 0.3 * m.normal[0] + 0.15,
                                                    y + 0.3 * m.normal[1] + 0.15),
                    fontsize=8, zorder=4)


START_STYLE = dict(marker="o", markersize=15, markerfacecolor="none", markeredgewidth=2.2,
                   color="tab:green", linestyle="none", zorder=6)   # a ring: what is under shows
END_STYLE = dict(marker="X", markersize=8, markeredgecolor="black", markeredgewidth=0.6,
                 linestyle="none", zorder=7)
ARROWS = 12                  # arrows of the direction of travel along a path, about
ARROW_MIN_SPACING = 0.5      # [m] of path between two arrows at least


def draw_start_end(ax, paths):
    """The first drawn path's first point as a green ring and every path's last point as
    a cross in its colour, drawn above the ring, so a mission that ends where it began
    shows both. ``paths``: (label, x, y). Returns (start line or None, [end lines])."""
    drawn = [(i, np.asarray(x, dtype=float), np.asarray(y, dtype=float))
             for i, (_, x, y) in enumerate(paths) if len(x)]
    if not drawn:
        return None, []
    _, x0, y0 = drawn[0]
    (start,) = ax.plot([x0[0]], [y0[0]], label="start", **START_STYLE)
    ends = []
    for n, (i, x, y) in enumerate(drawn):
        label = "end" if len(drawn) == 1 else "end (%s)" % paths[i][0]
        (end,) = ax.plot([x[-1]], [y[-1]], color=COLOURS[i % len(COLOURS)], label=label,
                         **END_STYLE)
        ends.append(end)
    return start, ends


def direction_arrows(ax, x, y, colour, count=ARROWS):
    """Arrows along the path (x, y) pointing the way it was driven, evenly spaced by
    distance; returns the arrows (matplotlib Annotations, gid 'direction')."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    if len(x) < 2:
        return []
    s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
    if s[-1] < 2 * ARROW_MIN_SPACING:
        return []
    spacing = max(s[-1] / (count + 1), ARROW_MIN_SPACING)
    arrows = []
    for at in np.arange(spacing, s[-1] - 0.5 * spacing, spacing):
        k = int(np.searchsorted(s, at))
        j = int(np.searchsorted(s, at + min(0.2, 0.3 * spacing)))   # a point a bit ahead
        k, j = min(k, len(x) - 2), min(max(j, k + 1), len(x) - 1)
        arrow = ax.annotate("", xy=(x[j], y[j]), xytext=(x[k], y[k]), zorder=5,
                            arrowprops=dict(arrowstyle="-|>", color=colour, lw=1.2,
                                            mutation_scale=14, shrinkA=0, shrinkB=0))
        arrow.set_gid("direction")
        arrows.append(arrow)
    return arrows


def path_figure(paths, footprints=(), markers=(), minima=(), detail="", arrows_on=0):
    """Fig. 17. ``paths``: (label, x, y) per line; ``minima``: (x, y) of local minima;
    the direction of travel is marked on path ``arrows_on``; ``detail`` follows the
    title (e.g. the run's label)."""
    fig, (ax,) = _figure(SQUARE)
    draw_world(ax, footprints, markers)
    for i, (label, x, y) in enumerate(paths):
        ax.plot(x, y, color=COLOURS[i % len(COLOURS)], linewidth=1.2, label=label, zorder=3)
    if 0 <= arrows_on < len(paths):
        _, x, y = paths[arrows_on]
        if direction_arrows(ax, x, y, COLOURS[arrows_on % len(COLOURS)]):
            ax.plot([], [], marker=r"$\rightarrow$", markersize=12, linestyle="none",
                    color=COLOURS[arrows_on % len(COLOURS)], label="direction of travel")
    draw_start_end(ax, paths)
    if len(minima):
        mx, my = zip(*minima)
        ax.plot(mx, my, marker="x", color="purple", markersize=8, linestyle="none",
                label="local minima (%d)" % len(minima), zorder=5)
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    _zoom_on_small_paths(ax, paths, footprints)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    _title(ax, "fig17", detail)
    ax.legend(loc="best", fontsize=8)
    return fig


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


def xy_error_figure(error, events=()):
    """Fig. 18: ``error`` a metrics.PoseError."""
    fig, (ax,) = _figure()
    _line(ax, error.t, error.ex, label="x error", color=COLOURS[0], linewidth=1.0)
    _line(ax, error.t, error.ey, label="y error", color=COLOURS[1], linewidth=1.0)
    ax.axhline(0.0, color="0.4", linewidth=0.6)
    _readable_y(ax, np.concatenate([error.ex, error.ey, [0.0]]), 0.01)
    draw_events([ax], events)
    ax.set_xlabel("simulated time [s]")
    ax.set_ylabel("odometry - ground truth [m]")
    _title(ax, "fig18")
    _legend(ax)
    return fig


def error_norm_figure(runs, events=(), detail=""):
    """Fig. 8: ``runs`` a list of (label, metrics.PoseError)."""
    fig, (ax,) = _figure()
    for i, (label, error) in enumerate(runs):
        _line(ax, error.t, error.norm, label=label, color=COLOURS[i % len(COLOURS)],
              linewidth=1.0)
    ax.set_xlabel("simulated time [s]")
    ax.set_ylabel("distance odometry - ground truth [m]")
    _title(ax, "fig08", detail)
    peak = max([float(np.nanmax(e.norm)) for _, e in runs if len(e.norm)] or [0.0])
    ax.set_ylim(0.0, max(1.15 * peak, 0.01))
    ax.ticklabel_format(axis="y", useOffset=False, style="plain")
    draw_events([ax], events)
    _legend(ax)
    return fig


def yaw_figure(comparison, label="IMU", events=()):
    """Fig. 19: ``comparison`` a metrics.YawComparison; the error below in degrees."""
    fig, (ax, ax_err) = _figure((8.0, 6.0), rows=2)
    _line(ax, comparison.t, comparison.truth, label="ground truth", color=COLOURS[1],
          linewidth=2.2, alpha=0.7)
    _line(ax, comparison.t, comparison.yaw, label=label, color=COLOURS[0], linewidth=1.0)
    ax.set_ylabel("heading, unwrapped [rad]")
    _title(ax, "fig19")
    _line(ax_err, comparison.t, np.degrees(comparison.error), color=COLOURS[2], linewidth=0.8)
    _readable_y(ax_err, np.degrees(comparison.error), 1.0)
    ax_err.set_ylabel("%s - truth [deg]" % label)
    ax_err.set_xlabel("simulated time [s]")
    draw_events([ax, ax_err], events)
    _legend(ax)
    return fig


def wheel_speeds_figure(encoder, joint_states=None, commands=None, events=()):
    """Fig. 15: for each wheel the commanded speed and the measured one, below them the
    measured minus the commanded (the command held until the next, as the simulator
    applies it). ``encoder`` and ``joint_states`` are (t, left, right) [s, rad/s], the
    measurement the encoders' (the joint_states' when there are no encoder readings: the
    two are the same speed); ``commands`` {'left'|'right': (t, command)}."""
    commands = commands or {}
    measured, source = ((encoder, "measured (/diff_wheels/vel)") if encoder is not None
                        else (joint_states, "measured (/joint_states)"))
    with_diff = measured is not None and bool(commands)
    fig, axes = _figure((8.0, 7.5 if with_diff else 6.0), rows=3 if with_diff else 2,
                        heights=(1.0, 1.0, 0.8) if with_diff else None)
    diffs = []
    for ax, side, k in ((axes[0], "left", 1), (axes[1], "right", 2)):
        values = []
        command = commands.get(side)
        if command is not None:
            _line(ax, command[0], command[1], label="commanded", color="black",
                  linewidth=0.8, drawstyle="steps-post", zorder=3)   # thin, on top
            values.append(np.asarray(command[1], dtype=float))
        if measured is not None:
            _line(ax, measured[0], measured[k], label=source,
                  color=COLOURS[0] if side == "left" else COLOURS[1], linewidth=2.2, alpha=0.6,
                  zorder=2)
            values.append(np.asarray(measured[k], dtype=float))
            if command is not None:
                diffs.append((side, measured[0], np.asarray(measured[k], dtype=float)
                              - held(command[0], command[1], measured[0]), k))
        ax.set_ylabel("%s wheel [rad/s]" % side)
        _readable_y(ax, np.concatenate(values or [np.zeros(0)]), 0.5)
    if with_diff:
        ax = axes[2]
        for side, t, d, k in diffs:
            _line(ax, t, d, label="%s wheel" % side, linewidth=0.9,
                  color=COLOURS[0] if side == "left" else COLOURS[1])
        ax.axhline(0.0, color="0.4", linewidth=0.6)
        _readable_y(ax, np.concatenate([d for _, _, d, _ in diffs] + [np.zeros(1)]), 0.2)
        ax.set_ylabel("measured - commanded\n[rad/s]")
    axes[-1].set_xlabel("simulated time [s]")
    draw_events(list(axes), events)
    _legend(axes[0])
    if with_diff:
        _legend(axes[2])
    _title(fig, "fig15")
    return fig


def tracking_error_figure(error, events=()):
    """Fig. 20: ``error`` a metrics.TrackingError (eq. 46 on the point B)."""
    fig, (ax,) = _figure()
    for values, label, colour in ((error.ex, "in x", COLOURS[0]),
                                  (error.ey, "in y", COLOURS[1])):
        if np.isfinite(values).any():         # a norm-only recording has no components
            _line(ax, error.t, values, label=label, color=colour, linewidth=1.0)
    _line(ax, error.t, error.norm, label="distance", color="0.2", linewidth=0.8, alpha=0.7)
    ax.axhline(0.0, color="0.4", linewidth=0.6)
    _readable_y(ax, np.concatenate([error.ex, error.ey, error.norm, [0.0]]), 0.1)
    draw_events([ax], events)
    ax.set_xlabel("simulated time [s]")
    ax.set_ylabel("setpoint - robot [m]")
    _title(fig, "fig20")
    ax.set_title("measured at the point the controller steers, just ahead of the wheel "
                 "axle (report eq. 46, point B)", fontsize=8, color="0.35")
    _legend(ax)
    return fig


def wheel_commands_figure(left, right, events=()):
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
    draw_events([ax], events)
    _title(ax, "fig21")
    _legend(ax)
    return fig


MAP_SHADES = (("free", 1.0), ("occupied", 0.0), ("unknown", 0.80))   # grey level


def map_figure(data, resolution, origin, overlay=None):
    """Fig. 16: ``data`` int8 cells (row 0 at the bottom; -1 unknown, 0..100), cell size
    ``resolution`` [m], ``origin`` (x, y, yaw) of cell (0, 0); ``overlay`` an optional
    (label, x, y) path drawn on top, with its start and end. A legend names free,
    occupied and unknown cells. A rotated origin (yaw != 0) is drawn unrotated and said
    so in the title."""
    data = np.asarray(data)
    height, width = data.shape
    shade = np.full(data.shape, dict(MAP_SHADES)["unknown"])
    known = data >= 0
    shade[known] = 1.0 - np.clip(data[known], 0, 100) / 100.0   # free white, occupied black
    fig, (ax,) = _figure(SQUARE)
    ax.grid(False)
    ax.set_facecolor(str(dict(MAP_SHADES)["unknown"]))  # outside the grid: unknown too
    x0, y0 = origin[0], origin[1]
    ax.imshow(shade, cmap="gray", vmin=0.0, vmax=1.0, origin="lower", interpolation="nearest",
              extent=(x0, x0 + width * resolution, y0, y0 + height * resolution))
    handles = [Patch(facecolor=str(level), edgecolor="0.3", linewidth=0.6,
                     label="%s cell" % name) for name, level in MAP_SHADES]
    xs, ys = [], []
    seen = np.argwhere(known)
    if len(seen):                                       # zoom on what was seen...
        (r0, c0), (r1, c1) = seen.min(axis=0), seen.max(axis=0)
        xs += [x0 + c0 * resolution, x0 + (c1 + 1) * resolution]
        ys += [y0 + r0 * resolution, y0 + (r1 + 1) * resolution]
    if overlay is not None:
        label, x, y = overlay
        (line,) = ax.plot(x, y, color=COLOURS[0], linewidth=0.9, alpha=0.8, label=label)
        handles.append(line)
        start, ends = draw_start_end(ax, [overlay])
        handles += ([start] if start is not None else []) + ends
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        if np.isfinite(x).any():                        # ...and on the path
            xs += [np.nanmin(x), np.nanmax(x)]
            ys += [np.nanmin(y), np.nanmax(y)]
    ax.legend(handles=handles, loc="best", fontsize=8, framealpha=0.9)
    if xs:
        pad = max(0.5, 0.03 * max(max(xs) - min(xs), max(ys) - min(ys)))
        ax.set_xlim(min(xs) - pad, max(xs) + pad)
        ax.set_ylim(min(ys) - pad, max(ys) + pad)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    note = "" if abs(origin[2]) < 1e-9 else ", origin yaw %.3f rad not drawn" % origin[2]
    _title(ax, "fig16", "%d x %d cells of %.3f m%s" % (width, height, resolution, note))
    return fig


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
    return save(fig, path)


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
    return save(fig, path)
