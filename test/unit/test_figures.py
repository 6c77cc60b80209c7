"""The analysis figures (apf_explorer.analysis.figures) as a user reads them (issue 17
item 7): start and end both visible and told apart, the direction of travel, the wheel
figure's command, measurement and difference, the mission's events on every time plot
at their times, plain titles with the report's figure number, a legend on the map, and
every figure also written as SVG. Checked on the drawn artists, not on pixels."""
import os
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from apf_explorer.analysis import figures as F
from apf_explorer.analysis import metrics as M

EVENTS = (F.Event(2.0, "room", "room1"), F.Event(4.5, "marker", "id 582"),
          F.Event(6.25, "minimum"), F.Event(8.0, "room", "room2"))
T = np.linspace(0.0, 10.0, 1001)


def _event_lines(ax):
    return [(ln.get_gid()[len("event-"):], float(ln.get_xdata()[0])) for ln in ax.lines
            if (ln.get_gid() or "").startswith("event-")]


def _by_label(ax, label):
    found = [ln for ln in ax.lines if ln.get_label() == label]
    assert len(found) == 1, [ln.get_label() for ln in ax.lines]
    return found[0]


def _legend_texts(ax):
    legend = ax.get_legend()
    return [] if legend is None else [t.get_text() for t in legend.get_texts()]


def _error():
    return M.PoseError(T, 0.01 * np.sin(T), 0.02 * np.cos(T), 0.02 * np.ones_like(T))


def _time_figures():
    """Every time plot of the report, drawn with EVENTS: key -> Figure."""
    wheels = (T, np.full_like(T, 3.0), np.full_like(T, 4.0))
    commands = {"left": (T[::2], np.full(len(T[::2]), 3.0)),
                "right": (T[::2], np.full(len(T[::2]), 4.0))}
    yaw = M.YawComparison(T, 0.5 * T, 0.5 * T + 0.01, np.full_like(T, 0.01))
    tracking = M.TrackingError(T, 0.03 * np.ones_like(T), 0.04 * np.ones_like(T),
                               0.05 * np.ones_like(T))
    return {
        "fig18": F.xy_error_figure(_error(), EVENTS),
        "fig08": F.error_norm_figure([("imu", _error())], EVENTS),
        "fig19": F.yaw_figure(yaw, events=EVENTS),
        "fig15": F.wheel_speeds_figure(wheels, None, commands, EVENTS),
        "fig20": F.tracking_error_figure(tracking, EVENTS),
        "fig21": F.wheel_commands_figure(commands["left"], commands["right"], EVENTS),
    }


def test_every_time_plot_marks_each_event_at_its_time_on_every_axes():
    want = sorted((e.kind, e.t) for e in EVENTS)
    for key, fig in _time_figures().items():
        for ax in fig.axes:
            assert sorted(_event_lines(ax)) == want, key
        top = fig.axes[0]
        labels = {t.get_text().strip() for t in top.texts}
        assert {"room1", "room2", "id 582"} <= labels, key
        legend = _legend_texts(top)
        # one entry per kind of event, after the data's entries
        assert legend[-3:] == ["room entered", "ArUco id first seen", "local minimum met"], key
        lo, hi = top.get_xlim()
        assert lo <= 2.0 and hi >= 8.0, key


def test_time_plots_without_events_have_no_event_lines():
    fig = F.xy_error_figure(_error())
    assert _event_lines(fig.axes[0]) == []
    assert "room entered" not in _legend_texts(fig.axes[0])


def test_titles_are_plain_words_with_the_reports_figure_number():
    for key, fig in _time_figures().items():
        title = fig._suptitle.get_text() if fig._suptitle is not None \
            else fig.axes[0].get_title()
        assert title == F.title_of(key), key
        assert title.endswith("(report Fig. %d)" % F.TITLES[key][1])
        assert "eq." not in title and "e_x" not in title and "point B" not in title
    assert F.title_of("fig17", "mission 8") == \
        "Where the robot drove, by odometry and by ground truth: mission 8 (report Fig. 17)"


def test_tracking_error_explains_point_b_in_words():
    tracking = M.TrackingError(T, np.zeros_like(T), np.zeros_like(T), np.zeros_like(T))
    fig = F.tracking_error_figure(tracking)
    notes = fig.axes[0].get_title()
    assert "ahead of the wheel axle" in notes and "eq. 46" in notes


def test_a_closed_path_shows_start_and_end_both_and_distinct():
    a = np.linspace(0.0, 2 * np.pi, 400)            # a circle back to where it began
    x, y = np.sin(a), 1.0 - np.cos(a)
    fig = F.path_figure([("odometry", x, y), ("ground truth", x, y)])
    ax = fig.axes[0]
    start = _by_label(ax, "start")
    ends = [_by_label(ax, "end (odometry)"), _by_label(ax, "end (ground truth)")]
    assert (start.get_xdata()[0], start.get_ydata()[0]) == (x[0], y[0])
    for end in ends:
        assert end.get_xdata()[0] == pytest.approx(start.get_xdata()[0], abs=1e-9)
        assert end.get_marker() != start.get_marker()
        # the start a hollow ring larger than the end cross drawn above it: both show
        assert start.get_markerfacecolor() == "none"
        assert start.get_markersize() > end.get_markersize()
        assert end.get_zorder() > start.get_zorder()
    assert {"start", "end (odometry)", "end (ground truth)"} <= set(_legend_texts(ax))


def test_one_path_has_one_plain_end():
    x = np.linspace(0.0, 5.0, 50)
    ax = F.path_figure([("odometry", x, 0 * x)]).axes[0]
    assert _by_label(ax, "end").get_xdata()[0] == 5.0


def test_arrows_point_the_way_the_robot_drove():
    # east 4 m, then north 4 m
    x = np.concatenate([np.linspace(0, 4, 200), np.full(200, 4.0)])
    y = np.concatenate([np.zeros(200), np.linspace(0, 4, 200)])
    ax = F.path_figure([("odometry", x, y)]).axes[0]
    arrows = [c for c in ax.get_children() if c.get_gid() == "direction"]
    assert len(arrows) >= 6
    for arrow in arrows:
        (hx, hy), (tx, ty) = arrow.xy, arrow.xyann
        d = np.array([hx - tx, hy - ty])
        assert np.linalg.norm(d) > 0
        along = np.array([1.0, 0.0]) if ty < 1e-9 and hx < 4.0 - 1e-9 else np.array([0.0, 1.0])
        assert d @ along > 0.9 * np.linalg.norm(d)       # with the travel, never against
    assert "direction of travel" in _legend_texts(ax)


def test_wheel_figure_shows_command_measured_and_their_difference():
    # commands step 0 -> 5 rad/s at 1 s; the wheel follows 0.2 s late
    tc = np.arange(0.0, 3.0, 0.02)
    command = np.where(tc >= 1.0, 5.0, 0.0)
    tm = np.arange(0.0, 3.0, 0.005)
    measured = np.where(tm >= 1.2, 5.0, 0.0)
    fig = F.wheel_speeds_figure((tm, measured, measured), None,
                                {"left": (tc, command), "right": (tc, command)})
    left, right, diff = fig.axes
    for ax in (left, right):
        assert _by_label(ax, "commanded").get_drawstyle() == "steps-post"
        assert np.array_equal(_by_label(ax, "measured (/diff_wheels/vel)").get_ydata(),
                              measured)
    d = _by_label(diff, "left wheel").get_ydata()
    lag = (tm >= 1.0) & (tm < 1.2)
    assert np.all(d[lag] == -5.0) and np.all(d[~lag] == 0.0)
    assert diff.get_ylabel().startswith("measured - commanded")
    assert {"commanded", "measured (/diff_wheels/vel)"} <= set(_legend_texts(left))


def test_wheel_figure_without_commands_shows_the_measurement_only():
    fig = F.wheel_speeds_figure(None, (T, np.ones_like(T), np.ones_like(T)))
    assert len(fig.axes) == 2
    _by_label(fig.axes[0], "measured (/joint_states)")


def test_the_map_has_a_legend_of_its_cells_and_the_path():
    grid = np.full((20, 30), -1, np.int8)
    grid[2:18, 2:28] = 0
    grid[2, 2:28] = 100
    x = np.linspace(-0.5, 0.5, 20)
    fig = F.map_figure(grid, 0.1, (-1.5, -1.0, 0.0), ("odometry", x, 0 * x))
    texts = _legend_texts(fig.axes[0])
    assert texts[:3] == ["free cell", "occupied cell", "unknown cell"]
    assert {"odometry", "start", "end"} <= set(texts)
    assert fig.axes[0].get_title() == F.title_of("fig16", "30 x 20 cells of 0.100 m")


def test_save_writes_an_svg_next_to_the_png(tmp_path):
    path = F.save(F.xy_error_figure(_error(), EVENTS), str(tmp_path / "fig18_xy_error.png"))
    assert path == str(tmp_path / "fig18_xy_error.png")
    with open(path, "rb") as fh:
        assert fh.read(8) == b"\x89PNG\r\n\x1a\n"
    svg = F.svg_of(path)
    assert svg == str(tmp_path / "fig18_xy_error.svg") and os.path.getsize(svg) > 5000
    root = ET.parse(svg).getroot()
    assert root.tag == "{http://www.w3.org/2000/svg}svg"
    # the event lines carry their gid into the SVG
    ids = {el.get("id") for el in root.iter() if el.get("id")}
    assert {"event-room", "event-marker", "event-minimum"} <= ids
