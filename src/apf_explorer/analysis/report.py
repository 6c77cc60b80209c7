"""The analysis of one or two mission bags: metrics, figures and ``report.md``.

Report chapter 8 ("Simulation example") analysed the worst-case mission from a rosbag;
:func:`analyse_run` computes the same quantities from a bag read by :mod:`.bag` with
:mod:`.metrics`, and :func:`write_report` draws the figures with :mod:`.figures`
(Figs. 8, 15-21, PNG and SVG, the mission's events on the time plots:
:func:`mission_events`) and writes ``report.md`` (images and key figures: outcome, mission
time, path length, odometry error, contacts, local minima, topic rates against their
nominal rates) plus ``analysis.json`` (the same key figures, machine-readable).

The run folder is the bag's folder: a ``result.json`` there (written by the navigation
node) gives outcome, marker id, room, mission time, local minima and the navigation
node's path length, and the times of the rooms entered and the local minima (without
it, the bag's /mission/result); a map_server map (NAME.yaml + NAME.pgm) there gives Fig. 16, else
the last /map in the bag does. Given the world (:class:`.map_scores.TrueWorld`), that
map is scored against its true surfaces along the bag's ground-truth path (precision,
wall recall, false-occupied rate, displacement: :mod:`.map_scores`, the scores
bench/mission and bench/map_accuracy print). Whatever is missing is said in the report,
never a crash.

Frames: the ground truth is in the world frame, the odometry in ``odom``, which starts
at the spawn pose; they coincide when the robot spawns at the world origin (the
original's set-up, and the default). ``align='start'`` moves the odometry onto the
ground truth at its first sample, for runs spawned elsewhere.
"""
import datetime
import json
import math
import os
import re
from dataclasses import dataclass, field
from typing import Dict, List, Optional

import numpy as np

from apf_explorer.analysis import metrics as M
from apf_explorer.analysis.bag import RECORD_RATES_TOPIC, read_bag

ODOM = "/odom"
GROUND_TRUTH = "/ground_truth/odom"
IMU = "/imu"
ENCODERS = "/diff_wheels/vel"
JOINT_STATES = "/joint_states"
SCAN = "/scan"
LEFT_COMMAND = "/left_wheel_velocity_controller/command"
RIGHT_COMMAND = "/right_wheel_velocity_controller/command"
TRACKING = "/navigation/tracking_error"
CONTACTS = "/sim/contacts"
RTF = "/sim/real_time_factor"
MARKERS_LIST = "/aruco_marker_publisher/markers_list"
STATUS = "/mission/status"
MISSION_RESULT = "/mission/result"   # std_msgs/String: the result record (JSON), latched
MAP = "/map"
CAMERA = "/camera/rgb/image_raw"
ARUCO_RESULT = "/aruco_marker_publisher/result"

LEFT_JOINT, RIGHT_JOINT = "left_wheel_hinge", "right_wheel_hinge"   # urdf/robot.urdf.xacro

# Nominal rates [Hz, simulated time]: config/sim.yaml (sensors), config/odometry.yaml
# (odom), the report's 100 Hz controller (commands, tracking error), the camera rate for
# the ArUco outputs.
NOMINAL_RATES = {
    ODOM: 200.0, SCAN: 40.0, IMU: 150.0, JOINT_STATES: 50.0, CAMERA: 10.0,
    GROUND_TRUTH: 100.0, LEFT_COMMAND: 100.0, RIGHT_COMMAND: 100.0, ENCODERS: 200.0,
    TRACKING: 100.0, CONTACTS: 10.0, RTF: 1.0, MARKERS_LIST: 10.0, ARUCO_RESULT: 10.0,
}

# What the analysis reads each topic for (a missing one is reported with this).
NEEDED = {
    ODOM: "Figs. 17, 18, 8 (odometry path and error)",
    GROUND_TRUTH: "Figs. 17, 18, 8, 19 (reference path, path length, errors)",
    IMU: "Fig. 19 (yaw)",
    ENCODERS: "Fig. 15 (wheel speeds)",
    JOINT_STATES: "Fig. 15 (wheel speeds)",
    LEFT_COMMAND: "Figs. 15, 21 (wheel commands), mission time",
    RIGHT_COMMAND: "Figs. 15, 21 (wheel commands), mission time",
    TRACKING: "Fig. 20 (controller tracking error)",
    CONTACTS: "contact count",
    SCAN: "its rate",
}

RESULT_FILE = "result.json"
REPORT_FILE = "report.md"
JSON_FILE = "analysis.json"
START_MISMATCH = 0.05    # [m] odometry and ground truth further apart at the start: a note

# result.json keys: the brief's names first, then the navigation node's alternatives
RESULT_KEYS = {
    "outcome": ("outcome",),
    "marker_id": ("marker_id", "target_id"),
    "room": ("room", "found_in_room"),
    "sim_time": ("sim_time", "sim_time_s"),
    "local_minima": ("local_minima",),
    "path_length": ("path_length", "path_length_m"),
}


@dataclass
class Figure:
    key: str          # 'fig17' ...
    title: str
    file: str         # PNG file name in the output folder (the SVG beside it)

    @property
    def svg(self):
        return os.path.splitext(self.file)[0] + ".svg"


@dataclass
class RateRow:
    topic: str
    msgtype: str
    count: int
    rate: Optional[float]
    nominal: Optional[float]   # the rate the bag should hold it at
    basis: str        # 'header stamps' | 'receive times' | ''
    published: Optional[float] = None   # the topic's own rate, when recorded thinned


@dataclass
class RunAnalysis:
    """Everything computed from one bag (see :func:`analyse_run`)."""
    label: str
    bag: object
    result: Optional[dict] = None
    result_note: str = "not recorded"
    odom_xy: Optional[tuple] = None        # (t, x, y) as compared (after alignment)
    truth_xy: Optional[tuple] = None       # (t, x, y)
    truth_yaw: Optional[np.ndarray] = None  # [rad] at truth_xy's times
    map_scores: Optional[object] = None    # map_scores.MapScores of the run's map
    odom_error: Optional[M.PoseError] = None
    yaw: Optional[M.YawComparison] = None
    tracking: Optional[M.TrackingError] = None
    encoders: Optional[tuple] = None       # (t, left, right)
    joint_states: Optional[tuple] = None   # (t, left, right)
    commands: Dict[str, tuple] = field(default_factory=dict)   # 'left'/'right' -> (t, v)
    path_length_truth: Optional[float] = None
    path_length_odom: Optional[float] = None
    mission_time: Optional[float] = None
    mission_time_source: str = ""
    contacts: Optional[int] = None
    rtf: Optional[float] = None
    markers_seen: Dict[int, float] = field(default_factory=dict)
    last_status: Optional[str] = None
    wheel_diff: Optional[tuple] = None     # (Stats left, Stats right) [rad/s]
    rates: List[RateRow] = field(default_factory=list)
    missing: Dict[str, str] = field(default_factory=dict)
    notes: List[str] = field(default_factory=list)
    figures: List[Figure] = field(default_factory=list)

    def result_lookup(self, key):
        """(present, value) of a result.json key (under any of its spellings)."""
        for name in RESULT_KEYS[key]:
            if self.result and name in self.result:
                return True, self.result[name]
        return False, None

    def result_value(self, key):
        return self.result_lookup(key)[1]

    @property
    def local_minima(self):
        value = self.result_value("local_minima")
        return len(value) if isinstance(value, list) else value

    @property
    def minima_positions(self):
        items = (self.result or {}).get("minima")
        out = []
        if isinstance(items, list):
            for item in items:
                if isinstance(item, dict) and _number(item.get("x")) and _number(item.get("y")):
                    out.append((float(item["x"]), float(item["y"])))
        return out


def _number(value):
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def read_result(folder):
    """(dict or None, note) from ``folder``/result.json."""
    path = os.path.join(folder, RESULT_FILE)
    if not os.path.exists(path):
        return None, "not recorded (no %s next to the bag)" % RESULT_FILE
    try:
        with open(path) as fh:
            doc = json.load(fh)
    except (OSError, ValueError) as err:
        return None, "not recorded (%s unreadable: %s)" % (RESULT_FILE, str(err).splitlines()[0])
    if not isinstance(doc, dict):
        return None, "not recorded (%s is not a JSON object)" % RESULT_FILE
    return doc, RESULT_FILE


def result_in_bag(bag):
    """The last result record on the bag's /mission/result (a dict), or None."""
    s = bag.get(MISSION_RESULT)
    if s is None or "data" not in s.fields or not len(s["data"]):
        return None
    try:
        doc = json.loads(str(s["data"][-1]))
    except ValueError:
        return None
    return doc if isinstance(doc, dict) else None


def mission_events(run):
    """The events the time plots mark (figures.Event, in time order): each room entered
    (the result's ``rooms_entered``), each ArUco id at its first reading
    (/aruco_marker_publisher/markers_list) and each local minimum (the result's
    ``minima``); a record without times gives no event."""
    from apf_explorer.analysis.figures import Event
    out = []
    result = run.result or {}
    for item in result.get("rooms_entered") or ():
        if isinstance(item, dict) and _number(item.get("t")):
            out.append(Event(float(item["t"]), "room", str(item.get("room", ""))))
    for marker, t in run.markers_seen.items():
        out.append(Event(float(t), "marker", "id %d" % marker))
    for item in result.get("minima") or ():
        if isinstance(item, dict) and _number(item.get("t")):
            out.append(Event(float(item["t"]), "minimum"))
    return sorted(out, key=lambda e: (e.t, e.kind))


def _wheel_pair(series, left_joint, right_joint):
    """(t, left, right) of joint_states velocities, or None if the joints are absent."""
    kl, kr = "velocity:" + left_joint, "velocity:" + right_joint
    if kl not in series.fields or kr not in series.fields:
        return None
    return series.t, series.fields[kl], series.fields[kr]


def analyse_run(bag_path, label=None, align="none", left_joint=LEFT_JOINT,
                right_joint=RIGHT_JOINT):
    """Read ``bag_path`` and compute every metric; a :class:`RunAnalysis`.

    Raises bag.BagError (one line) for a file that is not a readable ROS 1 bag; a bag
    lacking topics gives a RunAnalysis whose ``missing`` says what and what for.
    """
    bag = read_bag(bag_path)
    run = RunAnalysis(label or bag.name, bag)
    run.result, run.result_note = read_result(os.path.dirname(os.path.abspath(bag_path)))
    if run.result is None:
        recorded = result_in_bag(bag)
        if recorded is not None:
            run.result, run.result_note = recorded, "%s in the bag" % MISSION_RESULT
    if run.result is not None and run.result.get("rooms_visited") \
            and "rooms_entered" not in run.result:
        run.notes.append("the result has no rooms_entered (a run before it was recorded): "
                         "the time plots do not mark the rooms")

    for topic, use in NEEDED.items():
        if not bag.has(topic):
            run.missing[topic] = use
    for s in bag.series.values():
        if s.resets:
            run.notes.append("%s: %d simulation reset(s) in the bag; only the part after "
                             "the last one is analysed" % (s.topic, s.resets))
        if s.malformed:
            run.notes.append("%s: %d message(s) could not be decoded and were skipped"
                             % (s.topic, s.malformed))

    odom, truth = bag.get(ODOM), bag.get(GROUND_TRUTH)
    if truth is not None and "x" in truth.fields:
        run.truth_xy = (truth.t, truth["x"], truth["y"])
        run.truth_yaw = truth.fields.get("yaw")
        run.path_length_truth = M.path_length(truth["x"], truth["y"])
    if odom is not None and "x" in odom.fields:
        x, y, yaw = odom["x"], odom["y"], odom["yaw"]
        if align == "start" and run.truth_xy is not None:
            x, y, yaw = M.align_to_start(odom.t, x, y, yaw, truth.t, truth["x"], truth["y"],
                                         truth["yaw"])
            run.notes.append("odometry aligned to the ground truth at its first sample "
                             "(--align start)")
        run.odom_xy = (odom.t, x, y)
        run.path_length_odom = M.path_length(x, y)
        if run.truth_xy is not None:
            run.odom_error = M.odometry_error(odom.t, x, y, truth.t, truth["x"], truth["y"])
            if len(run.odom_error.t) == 0:
                run.notes.append("/odom and /ground_truth/odom do not overlap in time: no "
                                 "odometry error")
                run.odom_error = None
            elif align == "none" and run.odom_error.norm[0] > START_MISMATCH:
                run.notes.append(
                    "odometry and ground truth are %.2f m apart at the start: the robot "
                    "probably did not spawn at the world origin (use --align start)"
                    % run.odom_error.norm[0])

    imu = bag.get(IMU)
    if imu is not None and truth is not None and "yaw" in imu.fields:
        run.yaw = M.yaw_comparison(imu.t, imu["yaw"], truth.t, truth["yaw"])
        if len(run.yaw.t) == 0:
            run.yaw = None
            run.notes.append("/imu and /ground_truth/odom do not overlap in time: no yaw plot")

    enc, js = bag.get(ENCODERS), bag.get(JOINT_STATES)
    if enc is not None and "data" in enc.fields and enc["data"].ndim == 2 \
            and enc["data"].shape[1] >= 2:
        run.encoders = (enc.t, enc["data"][:, 0], enc["data"][:, 1])
    elif enc is not None:
        run.notes.append("%s has no [left, right] data" % ENCODERS)
    if js is not None:
        run.joint_states = _wheel_pair(js, left_joint, right_joint)
        if run.joint_states is None:
            run.notes.append("%s has no velocities of the joints %s and %s"
                             % (JOINT_STATES, left_joint, right_joint))
    if run.encoders is not None and run.joint_states is not None:
        run.wheel_diff = tuple(M.wheel_speed_difference(run.encoders[0], run.encoders[k],
                                                        run.joint_states[0],
                                                        run.joint_states[k])
                               for k in (1, 2))

    tracking = bag.get(TRACKING)
    if tracking is not None and "x" in tracking.fields:          # geometry_msgs/PointStamped
        run.tracking = M.tracking_error(tracking.t, tracking["x"], tracking["y"])
    elif tracking is not None and "data" in tracking.fields:     # std_msgs/Float64: |e|
        nan = np.full(tracking.count, np.nan)
        run.tracking = M.TrackingError(tracking.t, nan, nan.copy(),
                                       np.abs(tracking["data"]))
        run.notes.append("%s is a %s: the norm of the tracking error only, no x/y "
                         "components" % (TRACKING, tracking.msgtype))
    elif tracking is not None:
        run.notes.append("%s has an unexpected type %s: not used" % (TRACKING,
                                                                  tracking.msgtype))

    for side, topic in (("left", LEFT_COMMAND), ("right", RIGHT_COMMAND)):
        s = bag.get(topic)
        if s is not None and "data" in s.fields:
            run.commands[side] = (s.t, s["data"])

    span = None
    if run.commands:
        left = run.commands.get("left", (np.array([]), np.array([])))
        right = run.commands.get("right", (np.array([]), np.array([])))
        span = M.mission_time(left[0], left[1], right[0], right[1])
    nav_time = run.result_value("sim_time")
    if _number(nav_time):
        run.mission_time, run.mission_time_source = float(nav_time), "navigation node"
    elif span is not None:
        run.mission_time = span[1] - span[0]
        run.mission_time_source = "first to last non-zero wheel command"

    contacts = bag.get(CONTACTS)
    if contacts is not None and "data" in contacts.fields:
        run.contacts = int(contacts["data"][-1])
    rtf = bag.get(RTF)
    if rtf is not None and "data" in rtf.fields:
        values = rtf["data"][np.isfinite(rtf["data"])]
        run.rtf = float(np.mean(values)) if len(values) else None
    seen = bag.get(MARKERS_LIST)
    if seen is not None and "data" in seen.fields:
        for t, ids in zip(seen.t, seen["data"]):
            for marker in ids or ():
                run.markers_seen.setdefault(int(marker), float(t))
    status = bag.get(STATUS)
    if status is not None and "data" in status.fields:
        run.last_status = str(status["data"][-1])

    recorded = recorded_rates(bag, run.notes)
    topics = sorted(set(bag.types) | set(NEEDED))
    for topic in topics:
        s = bag.series.get(topic)
        nominal, published = NOMINAL_RATES.get(topic), None
        if topic in recorded:
            nominal, published = recorded[topic], nominal
        if s is None or s.count == 0:
            if topic in NEEDED:
                run.rates.append(RateRow(topic, bag.types.get(topic, "-"), 0, None,
                                         nominal, "", published))
            continue
        run.rates.append(RateRow(topic, s.msgtype, s.count, M.topic_rate(s.t),
                                 nominal, "header stamps" if s.stamped else "receive times",
                                 published))
    return run


def recorded_rates(bag, notes):
    """{topic: Hz} the mission's recorder took topics at (its latched
    /mission/record_rates, apf_explorer.simrate.Thinning); {} for a bag without it
    (every message recorded)."""
    s = bag.get(RECORD_RATES_TOPIC)
    if s is None or "data" not in s.fields or not len(s["data"]):
        return {}
    try:
        rates = json.loads(str(s["data"][-1]))
        return {str(t): float(r) for t, r in rates.items()}
    except (ValueError, TypeError, AttributeError):
        notes.append("%s is not a JSON {topic: Hz} table: rates compared with the "
                     "topics' own" % RECORD_RATES_TOPIC)
        return {}


# --------------------------------------------------------------------------- drawing


def find_map(folder):
    """The map_server YAML in ``folder`` (map.yaml first, then any NAME.yaml with an
    image, resolution and origin), or None."""
    if not os.path.isdir(folder):
        return None
    names = sorted(n for n in os.listdir(folder) if n.endswith((".yaml", ".yml")))
    names.sort(key=lambda n: n not in ("map.yaml", "map.yml"))
    import yaml
    for name in names:
        path = os.path.join(folder, name)
        try:
            with open(path) as fh:
                doc = yaml.safe_load(fh)
        except (OSError, yaml.YAMLError):
            continue
        if isinstance(doc, dict) and {"image", "resolution", "origin"} <= set(doc):
            return path
    return None


def _slug(text):
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_") or "run"


def draw_run(run, out_dir, footprints, markers, map_yaml=None, prefix="", truth=None):
    """Draw every figure ``run`` has data for into ``out_dir``; fills ``run.figures``, and
    ``run.map_scores`` when the world's ``truth`` (map_scores.TrueWorld) is given."""
    from apf_explorer.analysis import figures as F
    from apf_explorer.mapping.mapfile import MapFileError, load_map

    def add(key, name, draw, detail=""):
        file = prefix + name
        F.save(draw(), os.path.join(out_dir, file))
        run.figures.append(Figure(key, F.title_of(key, detail), file))

    events = mission_events(run)
    paths = []
    if run.odom_xy is not None:
        paths.append(("odometry (/odom)", run.odom_xy[1], run.odom_xy[2]))
    if run.truth_xy is not None:
        paths.append(("ground truth", run.truth_xy[1], run.truth_xy[2]))
    if paths:
        add("fig17", "fig17_path.png",
            lambda: F.path_figure(paths, footprints, markers, run.minima_positions,
                                  detail=run.label))
    if run.odom_error is not None:
        add("fig18", "fig18_xy_error.png",
            lambda: F.xy_error_figure(run.odom_error, events))
        add("fig08", "fig08_error_norm.png",
            lambda: F.error_norm_figure([(run.label, run.odom_error)], events))
    if run.yaw is not None:
        add("fig19", "fig19_yaw.png",
            lambda: F.yaw_figure(run.yaw, events=events))
    if run.encoders is not None or run.joint_states is not None:
        add("fig15", "fig15_wheel_speeds.png",
            lambda: F.wheel_speeds_figure(run.encoders, run.joint_states, run.commands,
                                          events))
    if run.tracking is not None:
        add("fig20", "fig20_tracking_error.png",
            lambda: F.tracking_error_figure(run.tracking, events))
    if run.commands:
        add("fig21", "fig21_wheel_commands.png",
            lambda: F.wheel_commands_figure(run.commands.get("left"),
                                            run.commands.get("right"), events))

    folder = os.path.dirname(run.bag.path)
    source = map_yaml or find_map(folder)
    grid = None
    if source is not None:
        try:
            loaded = load_map(source)
            grid = (loaded.data, loaded.resolution, loaded.origin,
                    "map file %s" % os.path.basename(source))
        except (MapFileError, OSError, ValueError) as err:
            run.notes.append("map %s not drawn: %s" % (source, str(err).splitlines()[0]))
    if grid is None:
        s = run.bag.series.get(MAP)
        if s is not None and s.last is not None and s.last["width"] * s.last["height"] > 0:
            m = s.last
            grid = (m["data"].reshape(m["height"], m["width"]), m["resolution"], m["origin"],
                    "last %s in the bag" % MAP)
    if grid is not None:
        data, resolution, origin, what = grid
        overlay = ("odometry", run.odom_xy[1], run.odom_xy[2]) if run.odom_xy else None
        add("fig16", "fig16_map.png", lambda: F.map_figure(data, resolution, origin, overlay),
            what)
        if truth is not None:
            score_run_map(run, truth, data, resolution, origin)
    else:
        run.notes.append("no map: neither a map_server NAME.yaml in %s nor %s in the bag"
                         % (folder, MAP))


def score_run_map(run, truth, data, resolution, origin):
    """``run.map_scores`` of the map (data rows x cols) against the world, the lidar
    seeing the walls from the ground-truth path; a note instead when it cannot be."""
    from apf_explorer.analysis import map_scores
    from apf_explorer.errors import UserError
    path = None
    if run.truth_xy is not None and run.truth_yaw is not None:
        path = np.column_stack((run.truth_xy[1], run.truth_xy[2], run.truth_yaw))
    try:
        run.map_scores = map_scores.score_map(np.asarray(data), float(resolution),
                                              tuple(origin), truth, path=path,
                                              view=map_scores.lidar_view_from_config())
    except UserError as err:
        run.notes.append("map not scored: %s" % str(err).splitlines()[0])
        return
    if path is None:
        run.notes.append("no ground truth in the bag: the map's wall recall is not measured")


def _map_rows(run):
    """Key-figure rows of the map scores (issue 15), each against its goal."""
    from apf_explorer.analysis import map_scores
    s = run.map_scores
    if s is None:
        return [("Map scores", "not measured (no map or no world)", None)]
    rows = []
    keys = ("precision", "recall", "false_occupied", "displacement_m")
    for key, (name, measured, met) in zip(keys, map_scores.check(s)):
        rows.append(("Map %s" % name[4:], "%s (%s)" % (measured, "met" if met else "MISSED"),
                     getattr(s, key)))
    rows.append(("Map wall displacement max [m]", _fmt(s.displacement_max_m),
                 s.displacement_max_m))
    return rows


# --------------------------------------------------------------------------- writing


def _fmt(value, digits=3, unit=""):
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    if isinstance(value, float):
        return ("%." + str(digits) + "f%s") % (value, unit)
    return "%s%s" % (value, unit)


def key_figures(run):
    """Ordered (name, text, machine value) rows of the key figures of a run."""
    def stat(stats, scale=1.0, digits=3):
        if stats is None or stats.n == 0:
            return "-", None
        return ("%s / %s" % (_fmt(stats.mean * scale, digits), _fmt(stats.max * scale, digits)),
                {"mean": stats.mean * scale, "max": stats.max * scale,
                 "final": stats.final * scale, "rms": stats.rms * scale})

    rows = []
    note = run.result_note

    def from_result(name, key):
        present, value = run.result_lookup(key)
        if not present:
            rows.append((name, "not recorded", None))
        else:
            rows.append((name, "none" if value is None else str(value), value))

    from_result("Outcome", "outcome")
    from_result("Marker id", "marker_id")
    from_result("Room", "room")
    if run.mission_time is not None:
        rows.append(("Mission time [s]", "%.1f (%s)" % (run.mission_time,
                                                         run.mission_time_source),
                     run.mission_time))
    else:
        rows.append(("Mission time [s]", "not recorded", None))
    rows.append(("Recorded span [s, simulated]", _fmt(run.bag.duration, 1), run.bag.duration))
    rows.append(("Path length, ground truth [m]", _fmt(run.path_length_truth),
                 run.path_length_truth))
    rows.append(("Path length, odometry [m]", _fmt(run.path_length_odom), run.path_length_odom))
    nav_length = run.result_value("path_length")
    rows.append(("Path length, navigation node [m]",
                 _fmt(float(nav_length)) if _number(nav_length) else "not recorded",
                 nav_length if _number(nav_length) else None))
    err = run.odom_error
    text, value = stat(err.stats if err else None)
    rows.append(("Odometry error norm, mean / max [m]", text, value))
    rows.append(("Odometry error at the end [m]", _fmt(err.stats.final) if err else "-",
                 err.stats.final if err else None))
    text, value = stat(err.stats_x if err else None)
    rows.append(("abs x error, mean / max [m]", text, value))
    text, value = stat(err.stats_y if err else None)
    rows.append(("abs y error, mean / max [m]", text, value))
    text, value = stat(run.yaw.stats if run.yaw else None, 180.0 / math.pi, 3)
    rows.append(("abs IMU yaw error, mean / max [deg]", text, value))
    if run.tracking is not None:
        text, value = stat(run.tracking.stats)
    else:
        text, value = "not recorded (no %s in the bag)" % TRACKING, None
    rows.append(("Tracking error norm, mean / max [m]", text, value))
    if run.wheel_diff is not None:
        rows.append(("abs encoder - joint_states, mean left / right [rad/s]",
                     "%s / %s" % (_fmt(run.wheel_diff[0].mean, 4), _fmt(run.wheel_diff[1].mean, 4)),
                     [run.wheel_diff[0].mean, run.wheel_diff[1].mean]))
    rows.append(("Contacts", "not recorded" if run.contacts is None else str(run.contacts),
                 run.contacts))
    minima = run.local_minima
    rows.append(("Local minima", "not recorded" if minima is None else str(minima), minima))
    rows.append(("Real-time factor, mean", _fmt(run.rtf, 2), run.rtf))
    rows += _map_rows(run)
    if run.markers_seen:
        rows.append(("ArUco ids seen (first time [s])",
                     ", ".join("%d (%.1f)" % (k, v) for k, v in sorted(run.markers_seen.items(),
                                                                       key=lambda kv: kv[1])),
                     {str(k): v for k, v in run.markers_seen.items()}))
    if run.last_status:
        rows.append(("Last mission status", run.last_status.replace("|", "/"), run.last_status))
    rows.append(("Result file", note, None))
    return rows


def _rate_table(run):
    lines = ["| topic | type | messages | rate [Hz] | nominal [Hz] (recorded of published) "
             "| rate / nominal | time base |",
             "|---|---|---:|---:|---:|---:|---|"]
    for row in run.rates:
        if row.count == 0:
            lines.append("| `%s` | %s | 0 | **missing** | %s | - | - |"
                         % (row.topic, row.msgtype, _fmt(row.nominal, 0)))
            continue
        ratio = row.rate / row.nominal if row.rate and row.nominal else None
        nominal = _fmt(row.nominal, 0)
        if row.published is not None:
            nominal += " of %s" % _fmt(row.published, 0)
        lines.append("| `%s` | %s | %d | %s | %s | %s | %s |"
                     % (row.topic, row.msgtype, row.count, _fmt(row.rate, 2),
                        nominal, _fmt(ratio, 3), row.basis))
    return lines


def _run_json(run):
    return {
        "label": run.label,
        "bag": run.bag.path,
        "key_figures": {name: value for name, _, value in key_figures(run)},
        "rates": {r.topic: {"type": r.msgtype, "messages": r.count, "rate_hz": r.rate,
                            "nominal_hz": r.nominal, "published_hz": r.published,
                            "time_base": r.basis} for r in run.rates},
        "missing": run.missing,
        "figures": [f.file for f in run.figures],
        "figures_svg": [f.svg for f in run.figures],
        "events": [{"t": e.t, "kind": e.kind, "label": e.label} for e in mission_events(run)],
        "notes": run.notes,
        "result": run.result,
        "map_scores": run.map_scores.as_dict() if run.map_scores is not None else None,
    }


def write_report(runs, out_dir, footprints=(), markers=(), map_yaml=None, world_note="",
                 truth=None):
    """Draw the figures of ``runs`` (RunAnalysis list, first = main) into ``out_dir`` and
    write report.md and analysis.json there (the maps scored against ``truth``, a
    map_scores.TrueWorld, when given). Returns (report path, [figure paths])."""
    from apf_explorer.analysis import figures as F
    os.makedirs(out_dir, exist_ok=True)
    for i, run in enumerate(runs):
        prefix = "" if i == 0 else _slug(run.label) + "_"
        draw_run(run, out_dir, footprints, markers, map_yaml if i == 0 else None, prefix,
                 truth)
    combined = None
    with_error = [r for r in runs if r.odom_error is not None]
    if len(runs) > 1 and with_error:
        versus = " versus ".join(r.label for r in with_error)
        combined = Figure("fig08", F.title_of("fig08", versus), "fig08_error_norm_compared.png")
        F.save(F.error_norm_figure([(r.label, r.odom_error) for r in with_error],
                                   detail=versus), os.path.join(out_dir, combined.file))

    main = runs[0]
    lines = ["# Mission analysis: %s" % " versus ".join(r.label for r in runs), ""]
    for run in runs:
        lines.append("- `%s`: %d topics, %d messages, %.1f s of simulated time recorded"
                     % (run.bag.path, len(run.bag.types),
                        sum(s.count for s in run.bag.series.values()), run.bag.duration))
    lines += ["", "Written by `analyze_bag` on %s. Times are simulated seconds; rates are "
              "measured in simulated time." % datetime.datetime.now().strftime("%Y-%m-%d %H:%M"),
              ""]

    lines += ["## Key figures", ""]
    tables = [key_figures(r) for r in runs]
    lines.append("| | " + " | ".join(r.label for r in runs) + " |")
    lines.append("|---|" + "---|" * len(runs))
    for name, _, _ in tables[0]:
        cells = []
        for table in tables:
            match = [text for n, text, _ in table if n == name]
            cells.append(match[0] if match else "-")
        lines.append("| %s | %s |" % (name, " | ".join(cells)))
    lines.append("")

    any_missing = any(r.missing for r in runs)
    lines += ["## Missing data", ""]
    if not any_missing:
        lines += ["Every topic the analysis uses is in the bag%s."
                  % ("s" if len(runs) > 1 else ""), ""]
    for run in runs:
        for topic, use in run.missing.items():
            lines.append("- %s: `%s` is not in the bag (or has no messages); needed for %s."
                         % (run.label, topic, use))
    if any_missing:
        lines.append("")
    if main.tracking is None:
        lines += ["The controller's tracking error (Fig. 20) is not drawn: the bag has no "
                  "`%s` (geometry_msgs/PointStamped with x and y of eq. 46 on the point "
                  "B, or std_msgs/Float64 with its norm)." % TRACKING, ""]

    lines += ["## Figures", ""]
    if combined is not None:
        lines += ["### %s" % combined.title, "", "![%s](%s)" % (combined.title, combined.file),
                  "", "[SVG](%s)" % combined.svg, ""]
    for run in runs:
        if len(runs) > 1:
            lines += ["### Run %s" % run.label, ""]
        for fig in run.figures:                      # in the order of chapter 8
            lines += ["#### %s" % fig.title if len(runs) > 1 else "### %s" % fig.title, "",
                      "![%s](%s)" % (fig.title, fig.file), "",
                      "[SVG](%s)" % fig.svg, ""]
        drawn = {f.key for f in run.figures}
        absent = [k for k in ("fig08", "fig15", "fig16", "fig17", "fig18", "fig19", "fig20",
                              "fig21") if k not in drawn]
        if absent:
            lines += ["Not drawn for %s (no data): %s." % (
                run.label, ", ".join("Fig. %d" % int(k[3:]) for k in absent)), ""]

    lines += ["## Topic rates (simulated time)", ""]
    for run in runs:
        if len(runs) > 1:
            lines += ["### %s" % run.label, ""]
        lines += _rate_table(run) + [""]

    notes = [n for r in runs for n in (["%s: %s" % (r.label, x) for x in r.notes]
                                       if len(runs) > 1 else r.notes)]
    if world_note:
        notes.append(world_note)
    if notes:
        lines += ["## Notes", ""] + ["- %s" % n for n in notes] + [""]

    report = os.path.join(out_dir, REPORT_FILE)
    with open(report, "w") as fh:
        fh.write("\n".join(lines))
    with open(os.path.join(out_dir, JSON_FILE), "w") as fh:
        json.dump({"runs": [_run_json(r) for r in runs],
                   "combined_figure": combined.file if combined else None},
                  fh, indent=1, default=_json_default)
    figures = [os.path.join(out_dir, f.file) for r in runs for f in r.figures]
    if combined is not None:
        figures.append(os.path.join(out_dir, combined.file))
    return report, figures


def _json_default(value):
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.floating,)):
        return float(value)
    if isinstance(value, np.ndarray):
        return value.tolist()
    return str(value)
