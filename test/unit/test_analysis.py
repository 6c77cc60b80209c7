"""apf_explorer.analysis (issue 7): bags written here with rosbags, known motion in them.

The robot drives a circle of radius R = 1 m at w = 0.8 rad/s for 10 s (8 rad, so the
yaw wraps): ground truth at 100 Hz, odometry at 200 Hz with a known error, IMU yaw with
a constant 0.01 rad offset at 150 Hz, encoders and joint_states with the wheel speeds
of eqs. 44-45, wheel commands (header-less, bag receive times) non-zero from 0.5 s to
9.5 s, a constant tracking error, contacts counting up to 3. Every expected value below
is derived by hand from these definitions, not by re-running the analyser's code.
"""
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from apf_explorer.analysis import bag as B
from apf_explorer.analysis import metrics as M
from apf_explorer.analysis.cli import analyse, labels_for
from apf_explorer.mapping.mapfile import save_map

from bagtools import BagBuilder, noetic_typestore

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
NODE = os.path.join(ROOT, "nodes", "analyze_bag")

R, W, T = 1.0, 0.8, 10.0              # [m], [rad/s], [s]
WHEEL_R, WHEEL_D = 0.1, 0.4           # [m] urdf
V = R * W                             # [m/s]
W_LEFT = (V - WHEEL_D * W / 2) / WHEEL_R    # eq. 44: 6.4 rad/s
W_RIGHT = (V + WHEEL_D * W / 2) / WHEEL_R   # eq. 45: 9.6 rad/s
OFFSET = (0.03, -0.04)                # [m] imu bag: constant odometry error, norm 0.05
RAMP = 0.02                           # [m/s] passive bag: x error = RAMP * t
YAW_OFFSET = 0.01                     # [rad] imu yaw - truth
TRACK = (0.3, 0.4)                    # [m] tracking error, norm 0.5
LATENCY = 0.003                       # [s] receive time - stamp for stamped topics

ALL = ("gt", "odom", "imu", "enc", "js", "cmd", "track", "contacts", "rtf", "markers",
       "scan", "status", "map")


def circle(t):
    """Ground truth on the circle: x, y [m], yaw [rad] at time t [s]."""
    a = W * np.asarray(t, dtype=float)
    return R * np.sin(a), R * (1.0 - np.cos(a)), a


def mission_bag(path, topics=ALL, odom_error=lambda t: (np.full_like(t, OFFSET[0]),
                                                        np.full_like(t, OFFSET[1])),
                start=0.0):
    """The circle mission described in the module docstring, written to ``path``."""
    b = BagBuilder()
    if "gt" in topics:
        t = start + np.arange(0, int(T * 100) + 1) / 100.0
        x, y, yaw = circle(t - start)
        for k in range(len(t)):
            b.add(t[k] + LATENCY, "/ground_truth/odom", "nav_msgs/msg/Odometry",
                  b.odometry(t[k], x[k], y[k], yaw[k], V, W, frame="map"))
    if "odom" in topics:
        t = start + np.arange(0, int(T * 200) + 1) / 200.0
        x, y, yaw = circle(t - start)
        ex, ey = odom_error(t - start)
        for k in range(len(t)):
            b.add(t[k] + LATENCY, "/odom", "nav_msgs/msg/Odometry",
                  b.odometry(t[k], x[k] + ex[k], y[k] + ey[k], yaw[k], V, W))
    if "imu" in topics:
        t = start + np.arange(0, int(T * 150) + 1) / 150.0
        for k in range(len(t)):
            b.add(t[k] + LATENCY, "/imu", "sensor_msgs/msg/Imu",
                  b.imu(t[k], W * (t[k] - start) + YAW_OFFSET, W))
    if "enc" in topics:
        for k in range(int(T * 200) + 1):
            b.add(start + k / 200.0, "/diff_wheels/vel", "std_msgs/msg/Float32MultiArray",
                  b.float32_array([W_LEFT, W_RIGHT]))
    if "js" in topics:
        JS = b.T("sensor_msgs/msg/JointState")
        for k in range(int(T * 50) + 1):
            t = start + k / 50.0
            b.add(t + LATENCY, "/joint_states", "sensor_msgs/msg/JointState",
                  JS(header=b.header(t, ""), name=["left_wheel_hinge", "right_wheel_hinge"],
                     position=np.array([W_LEFT * t, W_RIGHT * t]),
                     velocity=np.array([W_LEFT, W_RIGHT]), effort=np.zeros(2)))
    if "cmd" in topics:
        F64 = b.T("std_msgs/msg/Float64")
        for k in range(int(T * 100) + 1):
            on = 50 <= k <= 950
            t = start + k / 100.0
            b.add(t, "/left_wheel_velocity_controller/command", "std_msgs/msg/Float64",
                  F64(data=W_LEFT if on else 0.0))
            b.add(t, "/right_wheel_velocity_controller/command", "std_msgs/msg/Float64",
                  F64(data=W_RIGHT if on else 0.0))
    if "track" in topics:
        PS = b.T("geometry_msgs/msg/PointStamped")
        for k in range(int(T * 100) + 1):
            t = start + k / 100.0
            b.add(t + LATENCY, "/navigation/tracking_error",
                  "geometry_msgs/msg/PointStamped",
                  PS(header=b.header(t, "odom"),
                     point=b.vec(TRACK[0], TRACK[1], 0.0, "geometry_msgs/msg/Point")))
    if "track_norm" in topics:        # the tracking error as its norm only (Float64)
        for k in range(int(T * 100) + 1):
            b.add(start + k / 100.0, "/navigation/tracking_error",
                  "std_msgs/msg/Float64", b.T("std_msgs/msg/Float64")(data=math.hypot(*TRACK)))
    if "contacts" in topics:
        U32 = b.T("std_msgs/msg/UInt32")
        for k in range(int(T * 10) + 1):
            b.add(start + k / 10.0, "/sim/contacts", "std_msgs/msg/UInt32",
                  U32(data=min(3, k // 30)))
    if "rtf" in topics:
        for k in range(1, int(T) + 1):
            b.add(start + k, "/sim/real_time_factor", "std_msgs/msg/Float64",
                  b.T("std_msgs/msg/Float64")(data=2.0))
    if "markers" in topics:
        for k in range(int(T * 10) + 1):
            b.add(start + k / 10.0, "/aruco_marker_publisher/markers_list",
                  "std_msgs/msg/UInt32MultiArray", b.uint32_array([582] if k >= 40 else []))
    if "scan" in topics:
        LS = b.T("sensor_msgs/msg/LaserScan")
        for k in range(int(T * 40) + 1):
            t = start + k / 40.0
            b.add(t + LATENCY, "/scan", "sensor_msgs/msg/LaserScan",
                  LS(header=b.header(t, "hokuyo"), angle_min=-1.57, angle_max=1.57,
                     angle_increment=3.14 / 719, time_increment=0.0, scan_time=0.025,
                     range_min=0.1, range_max=30.0, ranges=np.full(720, 2.0, np.float32),
                     intensities=np.zeros(0, np.float32)))
    if "status" in topics:
        b.add(start + 9.9, "/mission/status", "std_msgs/msg/String",
              b.T("std_msgs/msg/String")(data="done room=room3: found marker 8"))
    if "map" in topics:
        G = b.T
        info = G("nav_msgs/msg/MapMetaData")(
            map_load_time=G("builtin_interfaces/msg/Time")(sec=0, nanosec=0), resolution=0.05,
            width=40, height=20,
            origin=G("geometry_msgs/msg/Pose")(
                position=b.vec(-1, -0.5, 0, "geometry_msgs/msg/Point"), orientation=b.quat(0.0)))
        cells = np.zeros(800, np.int8)
        cells[:40] = 100
        b.add(start + 5.0, "/map", "nav_msgs/msg/OccupancyGrid",
              G("nav_msgs/msg/OccupancyGrid")(header=b.header(start + 5.0, "map"), info=info,
                                              data=cells))
    return b.write(path)


@pytest.fixture(scope="module")
def imu_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("run_imu")
    path = mission_bag(str(folder / "imu.bag"))
    with open(folder / "result.json", "w") as fh:
        json.dump({"outcome": "found", "marker_id": 8, "room": "room3", "sim_time": 9.5,
                   "local_minima": 2, "path_length": 7.9,
                   "minima": [{"x": 0.5, "y": 0.2}, {"x": -0.3, "y": 1.5}]}, fh)
    grid = np.full((30, 50), -1, np.int8)
    grid[5:25, 5:45] = 0
    grid[5, 5:45] = 100
    save_map(str(folder / "map"), grid.ravel().tolist(), 50, 30, 0.05, -1.2, -0.4, 0.0)
    return path


@pytest.fixture(scope="module")
def passive_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("run_passive")
    return mission_bag(str(folder / "passive.bag"),
                       odom_error=lambda t: (RAMP * t, np.zeros_like(t)))


# ------------------------------------------------------------------------ reading


def test_fast_decoders_agree_with_rosbags():
    b = BagBuilder()
    rng = np.random.default_rng(7)
    cases = [
        ("nav_msgs/msg/Odometry", b.odometry(12.345678, *rng.normal(size=3), 0.7, -0.3,
                                             frame="a_long_frame_name")),
        ("sensor_msgs/msg/Imu", b.imu(3.25, 2.9, -0.45)),
        ("geometry_msgs/msg/PointStamped", b.T("geometry_msgs/msg/PointStamped")(
            header=b.header(1.5, "odom"), point=b.vec(0.1, -0.2, 0.3, "geometry_msgs/msg/Point"))),
        ("std_msgs/msg/Float64", b.T("std_msgs/msg/Float64")(data=-6.25)),
        ("std_msgs/msg/UInt32", b.T("std_msgs/msg/UInt32")(data=4000000000)),
        ("std_msgs/msg/Float32MultiArray", b.float32_array([1.5, -2.25, 3.0])),
    ]
    for msgtype, msg in cases:
        raw = bytes(b.ts.serialize_ros1(msg, msgtype))
        fast = B.fast_decode(msgtype, raw)
        ref = b.ts.deserialize_ros1(raw, msgtype)
        if msgtype == "nav_msgs/msg/Odometry":
            q = ref.pose.pose.orientation
            assert fast["x"] == ref.pose.pose.position.x and fast["y"] == ref.pose.pose.position.y
            assert fast["yaw"] == pytest.approx(math.atan2(2 * (q.w * q.z + q.x * q.y),
                                                           1 - 2 * (q.y ** 2 + q.z ** 2)))
            assert (fast["v"], fast["w"]) == (0.7, -0.3)
            assert B.header_stamp(raw)[0] == pytest.approx(12.345678, abs=1e-9)
        elif msgtype == "sensor_msgs/msg/Imu":
            assert fast["yaw"] == pytest.approx(2.9) and fast["wz"] == -0.45
        elif msgtype == "geometry_msgs/msg/PointStamped":
            assert (fast["x"], fast["y"], fast["z"]) == (0.1, -0.2, 0.3)
        elif msgtype == "std_msgs/msg/Float32MultiArray":
            assert fast["data"] == tuple(ref.data)
        else:
            assert fast["data"] == ref.data


def test_chunk_scanner_matches_the_reader_api(imu_run):
    reader = B.open_reader(imu_run)
    try:
        conns = list(reader.connections)
        fast = sorted((c, t, bytes(raw)) for c, t, raw in B.records(reader, conns))
        slow = sorted((c, t, bytes(raw)) for c, t, raw in B.records(reader, conns, fast=False))
    finally:
        reader.close()
    assert len(fast) == sum(c.msgcount for c in conns) > 10000
    assert fast == slow


def test_rosbag_cpp_record_header():
    """rosbag (C++) writes message-data headers as conn, op, time (std::map order)."""
    import struct
    header = (struct.pack("<I", 9) + b"conn=" + struct.pack("<I", 7)
              + struct.pack("<I", 4) + b"op=" + bytes([2])
              + struct.pack("<I", 13) + b"time=" + struct.pack("<II", 12, 345000000))
    assert len(header) == 38
    f = B._ROSBAG_CPP_MSGDATA.unpack_from(header, 0)
    assert (f[1], f[4], f[7]) == (b"conn=", b"op=", b"time=") and (f[2], f[5]) == (7, 2)
    assert B._record_fields(header) == (2, 7, 12345000000)


def test_header_detection_from_definitions():
    ts = noetic_typestore()
    assert B.starts_with_header(ts.generate_msgdef("sensor_msgs/msg/Imu")[0])
    assert not B.starts_with_header(ts.generate_msgdef("std_msgs/msg/UInt32MultiArray")[0])
    assert B.starts_with_header("# comment\n\nstd_msgs/Header header\nfloat64 x\n")
    assert B.starts_with_header("uint8 A=1\nHeader header\n")
    assert not B.starts_with_header("float64 data\n")
    assert not B.starts_with_header("geometry_msgs/TransformStamped[] transforms\n"
                                    "MSG: std_msgs/Header\nuint32 seq\n")


def test_read_bag_series(imu_run):
    bag = B.read_bag(imu_run)
    odom = bag.get("/odom")
    assert odom.msgtype == "nav_msgs/Odometry" and odom.stamped and odom.count == 2001
    assert odom.t[0] == pytest.approx(0.0, abs=1e-9)            # the stamp, not receive time
    assert odom.t_recv[0] == pytest.approx(LATENCY, abs=1e-9)
    assert odom["x"][0] == pytest.approx(OFFSET[0]) and odom["y"][0] == pytest.approx(OFFSET[1])
    cmd = bag.get("/left_wheel_velocity_controller/command")
    assert not cmd.stamped and cmd.count == 1001 and cmd["data"][500] == W_LEFT
    enc = bag.get("/diff_wheels/vel")
    assert enc["data"].shape == (2001, 2)
    assert enc["data"][0] == pytest.approx([W_LEFT, W_RIGHT], rel=1e-6)
    js = bag.get("/joint_states")
    assert js["velocity:right_wheel_hinge"][3] == W_RIGHT
    assert bag.get("/aruco_marker_publisher/markers_list")["data"][40] == (582,)
    assert bag.get("/map").last["width"] == 40
    assert bag.get("/scan").stamped and bag.get("/scan").fields == {}
    assert bag.get("/mission/status")["data"][-1] == "done room=room3: found marker 8"


# ------------------------------------------------------------------------ metrics


def test_metrics_basics():
    assert M.path_length([0, 3, 3], [0, 4, 0]) == pytest.approx(9.0)
    assert M.wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert M.topic_rate(np.arange(101) / 50.0) == pytest.approx(50.0)
    assert M.topic_rate([1.0]) is None
    v = M.interpolate([0.0, 1.0], [0.0, 10.0], [-0.5, 0.25, 1.5])
    assert np.isnan(v[0]) and v[1] == pytest.approx(2.5) and np.isnan(v[2])
    # angle interpolation across the +-pi seam stays near pi, not 0
    a = M.interpolate_angle([0.0, 1.0], [math.pi - 0.1, -math.pi + 0.1], [0.5])
    assert abs(abs(a[0]) - math.pi) < 1e-9
    assert M.mission_time([0, 1, 2, 3], [0, 1, 1, 0], [0, 1, 2, 3], [0, 0, 2, 0]) == (1.0, 2.0)
    assert M.mission_time([0, 1], [0, 0], [0, 1], [0, 0]) is None


def test_align_to_start():
    t = np.linspace(0, 5, 501)
    # truth spawned at (2, 1) facing +y, driving straight at 0.4 m/s; odometry from zero
    gx, gy, gyaw = np.full_like(t, 2.0), 1.0 + 0.4 * t, np.full_like(t, math.pi / 2)
    x, y, yaw = M.align_to_start(t, 0.4 * t, np.zeros_like(t), np.zeros_like(t), t, gx, gy, gyaw)
    assert np.max(np.hypot(x - gx, y - gy)) < 1e-9
    assert np.max(np.abs(M.wrap_angle(yaw - gyaw))) < 1e-9


def test_reset_keeps_the_last_segment(tmp_path):
    b = BagBuilder()
    F64 = b.T("std_msgs/msg/Float64")
    for k in range(300):        # 3 s at 100 Hz, then time back to 0 and 2 s more
        t = k / 100.0
        b.add(100.0 + t, "/odom", "nav_msgs/msg/Odometry", b.odometry(t, 1.0, 0, 0, 0, 0))
        b.add(100.0 + t, "/left_wheel_velocity_controller/command", "std_msgs/msg/Float64",
              F64(data=1.0))
    for k in range(201):
        t = k / 100.0
        b.add(200.0 + t, "/odom", "nav_msgs/msg/Odometry", b.odometry(t, 2.0, 0, 0, 0, 0))
    bag = B.read_bag(b.write(str(tmp_path / "reset.bag")))
    odom = bag.get("/odom")
    assert odom.resets == 1 and odom.total == 501 and odom.count == 201
    assert set(odom["x"]) == {2.0}
    assert M.topic_rate(odom.t) == pytest.approx(100.0)


# ------------------------------------------------------------------------ the analyser


def test_known_metrics_and_every_figure(imu_run, tmp_path):
    out = str(tmp_path / "out")
    report, figures, (run,) = analyse([imu_run], out=out)
    # ground truth: 1000 chords of the R = 1 m circle over 8 rad: 2000 sin(0.004) m
    assert run.path_length_truth == pytest.approx(2000 * math.sin(0.004), abs=1e-9)
    assert run.path_length_truth == pytest.approx(R * W * T, rel=1e-4)
    e = run.odom_error.stats
    assert e.n == 2001                                          # every odom sample compared
    assert e.mean == pytest.approx(0.05, abs=1e-4) and e.max == pytest.approx(0.05, abs=1e-4)
    assert np.mean(run.odom_error.ex) == pytest.approx(OFFSET[0], abs=1e-4)
    assert np.mean(run.odom_error.ey) == pytest.approx(OFFSET[1], abs=1e-4)
    assert run.yaw.stats.mean == pytest.approx(YAW_OFFSET, abs=1e-5)
    assert run.yaw.stats.max == pytest.approx(YAW_OFFSET, abs=1e-5)
    assert run.yaw.truth[-1] == pytest.approx(W * T, abs=1e-3)  # unwrapped past 2 pi
    assert run.tracking.stats.mean == pytest.approx(0.5)
    assert run.tracking.stats.max == pytest.approx(0.5)
    assert run.wheel_diff[0].max < 1e-5 and run.wheel_diff[1].max < 1e-5
    assert run.mission_time == 9.5 and run.mission_time_source == "navigation node"
    assert run.contacts == 3 and run.local_minima == 2 and run.rtf == pytest.approx(2.0)
    assert run.markers_seen == {582: pytest.approx(4.0)}
    rates = {r.topic: r for r in run.rates}
    for topic, hz in (("/odom", 200), ("/ground_truth/odom", 100), ("/imu", 150),
                      ("/joint_states", 50), ("/scan", 40), ("/diff_wheels/vel", 200),
                      ("/left_wheel_velocity_controller/command", 100),
                      ("/navigation/tracking_error", 100), ("/sim/contacts", 10)):
        assert rates[topic].rate == pytest.approx(hz, rel=1e-6), topic
        assert rates[topic].nominal == hz
    assert rates["/odom"].basis == "header stamps"
    assert rates["/sim/contacts"].basis == "receive times"
    assert not run.missing
    names = sorted(os.path.basename(f) for f in figures)
    assert names == ["fig08_error_norm.png", "fig15_wheel_speeds.png", "fig16_map.png",
                     "fig17_path.png", "fig18_xy_error.png", "fig19_yaw.png",
                     "fig20_tracking_error.png", "fig21_wheel_commands.png"]
    for path in figures:
        with open(path, "rb") as fh:
            assert fh.read(8) == b"\x89PNG\r\n\x1a\n"
        assert os.path.getsize(path) > 5000
        assert os.path.getsize(path[:-4] + ".svg") > 5000      # the SVG beside each PNG
    text = open(report).read()
    for name in names:
        assert "](%s)" % name in text and "[SVG](%s.svg)" % name[:-4] in text
    assert "| Outcome | found |" in text and "| Local minima | 2 |" in text
    assert "| Contacts | 3 |" in text
    assert "0.050 / 0.050" in text                              # error mean / max
    assert "map file map.yaml" in text
    summary = json.load(open(os.path.join(out, "analysis.json")))
    key = summary["runs"][0]["key_figures"]
    assert key["Path length, ground truth [m]"] == pytest.approx(8.0, rel=1e-4)
    assert key["Odometry error norm, mean / max [m]"]["max"] == pytest.approx(0.05, abs=1e-4)


def test_map_from_the_bag_when_no_map_file(passive_run, tmp_path):
    report, figures, (run,) = analyse([passive_run], out=str(tmp_path))
    assert any(f.endswith("fig16_map.png") for f in figures)
    text = open(report).read()
    assert "last /map in the bag" in text
    assert "| Outcome | not recorded |" in text and "| Local minima | not recorded |" in text
    # no result.json: mission time from the wheel commands, 0.5 s to 9.5 s
    assert run.mission_time == pytest.approx(9.0)


def test_missing_topics_are_reported_not_fatal(tmp_path):
    path = mission_bag(str(tmp_path / "partial.bag"), topics=("odom", "imu"))
    report, figures, (run,) = analyse([path], out=str(tmp_path / "out"), world="none")
    assert set(run.missing) == {"/ground_truth/odom", "/diff_wheels/vel", "/joint_states",
                                "/left_wheel_velocity_controller/command",
                                "/right_wheel_velocity_controller/command",
                                "/navigation/tracking_error", "/sim/contacts",
                                "/scan"}
    assert [os.path.basename(f) for f in figures] == ["fig17_path.png"]   # odometry only
    text = open(report).read()
    assert "`/ground_truth/odom` is not in the bag" in text
    assert "`/navigation/tracking_error` is not in the bag" in text
    assert "Fig. 20" in text and "**missing**" in text
    assert "| Contacts | not recorded |" in text


def test_tracking_error_recorded_as_its_norm(tmp_path):
    path = mission_bag(str(tmp_path / "norm.bag"), topics=("odom", "track_norm"))
    report, figures, (run,) = analyse([path], out=str(tmp_path / "out"), world="none")
    assert run.tracking.stats.mean == pytest.approx(0.5) and run.tracking.stats.n == 1001
    assert "/navigation/tracking_error" not in run.missing
    assert any(f.endswith("fig20_tracking_error.png") for f in figures)
    assert "norm of the tracking error only" in open(report).read()


def test_empty_bag_gives_a_report(tmp_path):
    from rosbags.rosbag1 import Writer
    path = str(tmp_path / "empty.bag")
    with Writer(path):
        pass
    report, figures, (run,) = analyse([path], out=str(tmp_path / "out"))
    assert figures == [] and "/odom" in run.missing
    assert "not in the bag" in open(report).read()


def test_two_bags_share_the_error_norm_plot(imu_run, passive_run, tmp_path):
    out = str(tmp_path / "cmp")
    report, figures, (imu, passive) = analyse([imu_run, passive_run], out=out,
                                              labels=["imu", "passive"])
    # passive: x error = 0.02 t over 0..10 s at 200 Hz: mean 0.1 m, max 0.2 m
    assert passive.odom_error.stats.mean == pytest.approx(RAMP * T / 2, abs=1e-4)
    assert passive.odom_error.stats.max == pytest.approx(RAMP * T, abs=1e-4)
    assert imu.odom_error.stats.max == pytest.approx(0.05, abs=1e-4)
    assert os.path.join(out, "fig08_error_norm_compared.png") in figures
    assert os.path.join(out, "passive_fig17_path.png") in figures
    text = open(report).read()
    assert "imu versus passive" in text and "| | imu | passive |" in text
    assert "0.100 / 0.200" in text


def test_labels_from_bag_names():
    assert labels_for(["a/imu.bag", "b/passive.bag"]) == ["imu", "passive"]
    assert labels_for(["r1/mission.bag", "r2/mission.bag"]) == ["r1/mission", "r2/mission"]


# ------------------------------------------------------------------------ command line


def _run_node(*args):
    return subprocess.run([sys.executable, NODE] + list(args), capture_output=True,
                          text=True, timeout=300)


def test_not_a_bag_is_a_one_line_error(tmp_path):
    junk = tmp_path / "notes.txt"
    junk.write_text("this is not a bag\n" * 20)
    for target in (str(junk), str(tmp_path / "absent.bag"), str(tmp_path)):
        proc = _run_node(target, "--out", str(tmp_path / "out"))
        assert proc.returncode == 2, proc.stderr
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("analyze_bag: error: "), proc.stderr
        assert target in lines[0]
        assert "Traceback" not in proc.stderr


def test_bad_world_is_a_one_line_error(imu_run, tmp_path):
    proc = _run_node(imu_run, "--out", str(tmp_path), "--world", str(tmp_path / "no.world"))
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1, proc.stderr


def test_command_line_writes_the_report(imu_run, tmp_path):
    proc = _run_node(imu_run, "--out", str(tmp_path / "cli"), "__name:=analyze")
    assert proc.returncode == 0, proc.stderr
    assert os.path.exists(tmp_path / "cli" / "report.md")
    assert "wrote %s" % (tmp_path / "cli" / "report.md") in proc.stdout


def test_record_list_covers_what_the_analysis_reads():
    from apf_explorer.analysis.report import NEEDED, MAP, RTF, MARKERS_LIST, STATUS
    path = os.path.join(ROOT, "config", "record.yaml")
    topics = B.record_topics(path)
    from apf_explorer.analysis.report import MISSION_RESULT
    assert set(NEEDED) | {MAP, RTF, MARKERS_LIST, STATUS, MISSION_RESULT} <= set(topics)
    assert "/clock" not in topics and not any("image" in t for t in topics)
    assert "/tf" not in topics                # read by no analysis: record_tf:=true adds it
    assert {"/tf", "/tf_static"} <= set(B.record_topics(path, tf=True))
    with_images = B.record_topics(path, images=True)
    assert {"/camera/rgb/image_raw", "/aruco_marker_publisher/result"} <= set(with_images)


def test_record_rates_are_checked_and_only_for_high_rate_recorded_topics(tmp_path):
    from apf_explorer.analysis.report import NOMINAL_RATES
    path = os.path.join(ROOT, "config", "record.yaml")
    rates = B.record_rates(path)
    topics = set(B.record_topics(path))
    assert rates and set(rates) <= topics
    for topic, hz in rates.items():     # thinned, never above what the topic carries
        assert 0 < hz < NOMINAL_RATES[topic], topic
    assert "/mission/status" not in rates and "/map" not in rates
    bad = tmp_path / "record.yaml"
    for text in ("rates: [1, 2]\n", "rates: {odom: 50}\n", "rates: {/odom: -1}\n",
                 "rates: {/odom: true}\n"):
        bad.write_text("topics: [/odom]\n" + text)
        with pytest.raises(ValueError):
            B.record_rates(str(bad))


def test_a_thinned_bag_is_judged_against_the_rates_it_was_recorded_at(tmp_path):
    """The mission's recorder takes /odom at 50 of its 200 Hz: the bag says so on
    /mission/record_rates and the rate table compares with 50, naming both."""
    b = BagBuilder()
    String = b.T("std_msgs/msg/String")
    b.add(0.0, "/mission/record_rates", "std_msgs/msg/String",
          String(data=json.dumps({"/odom": 50.0})))
    for k in range(501):
        t = k / 50.0
        b.add(t, "/odom", "nav_msgs/msg/Odometry", b.odometry(t, 0.01 * k, 0.0, 0.0, 0.5, 0.0))
        b.add(t, "/imu", "sensor_msgs/msg/Imu", b.imu(t, 0.0, 0.0))   # 50 of 150: no entry
    path = b.write(str(tmp_path / "thin.bag"))
    out = str(tmp_path / "out")
    report, _, (run,) = analyse([path], out=out)
    rates = {r.topic: r for r in run.rates}
    assert rates["/odom"].nominal == 50.0 and rates["/odom"].published == 200.0
    assert rates["/odom"].rate == pytest.approx(50.0)
    assert rates["/imu"].nominal == 150.0 and rates["/imu"].published is None
    text = open(report).read()
    assert "| 50 of 200 | 1.000 |" in text
    assert json.load(open(os.path.join(out, "analysis.json")))["runs"][0]["rates"]["/odom"][
        "published_hz"] == 200.0


def test_thinning_keeps_peaks_and_order():
    from apf_explorer.analysis.figures import MAX_POINTS, thin
    t = np.arange(100001) / 200.0
    y = np.zeros_like(t)
    y[54321], y[777] = 5.0, -3.0
    tt, yy = thin(t, y)
    assert len(tt) <= MAX_POINTS + 100 and np.all(np.diff(tt) > 0)
    assert yy.max() == 5.0 and yy.min() == -3.0 and tt[-1] == t[-1]
    short_t, short_y = thin(t[:10], y[:10])
    assert len(short_t) == 10


# ------------------------------------------------------------------------ mission events


ROOMS_ENTERED = [{"t": 2.0, "room": "room1"}, {"t": 7.5, "room": "room2"}]
MINIMA = [{"t": 6.25, "x": 0.5, "y": 0.2, "trigger": "eq35", "escape": "bracket"}]


def _events_of(out):
    return [(e["kind"], e["t"], e["label"])
            for e in json.load(open(os.path.join(out, "analysis.json")))["runs"][0]["events"]]


def test_the_report_marks_rooms_markers_and_minima_at_their_times(tmp_path):
    folder = tmp_path / "run"
    folder.mkdir()
    path = mission_bag(str(folder / "mission.bag"))
    with open(folder / "result.json", "w") as fh:
        json.dump({"outcome": "found", "target_id": 582, "rooms_entered": ROOMS_ENTERED,
                   "minima": MINIMA, "rooms_visited": ["room1", "room2"]}, fh)
    out = str(tmp_path / "out")
    report, figures, (run,) = analyse([path], out=out, world="none")
    # 582 first in markers_list at 4.0 s (the bag's 10 Hz list, from frame 40 on)
    assert _events_of(out) == [("room", 2.0, "room1"), ("marker", 4.0, "id 582"),
                               ("minimum", 6.25, ""), ("room", 7.5, "room2")]
    text = open(report).read()
    for key in ("fig17", "fig18", "fig08", "fig19", "fig15", "fig20", "fig21", "fig16"):
        from apf_explorer.analysis.figures import title_of
        assert "### %s" % title_of(key).split(" (report")[0] in text, key
    assert "(report Fig. 17)" in text and "eq. 46, point B" not in text
    assert not any("rooms_entered" in n for n in run.notes)


def test_an_older_result_without_room_times_says_so(imu_run, tmp_path):
    folder = tmp_path / "old"
    folder.mkdir()
    path = mission_bag(str(folder / "mission.bag"), topics=("gt", "odom", "markers"))
    with open(folder / "result.json", "w") as fh:
        json.dump({"outcome": "found", "rooms_visited": ["room1"]}, fh)
    out = str(tmp_path / "out")
    _, _, (run,) = analyse([path], out=out, world="none")
    assert _events_of(out) == [("marker", 4.0, "id 582")]
    assert any("no rooms_entered" in n for n in run.notes)


def test_without_result_json_the_bags_mission_result_is_read(tmp_path):
    path = str(tmp_path / "mission.bag")
    b = BagBuilder()
    for k in range(101):
        t = k / 10.0
        b.add(t, "/odom", "nav_msgs/msg/Odometry", b.odometry(t, 0.1 * k, 0.0, 0.0, 1.0, 0.0))
    b.add(9.9, "/mission/result", "std_msgs/msg/String", b.T("std_msgs/msg/String")(
        data=json.dumps({"outcome": "found", "target_id": 582, "rooms_entered":
                         ROOMS_ENTERED, "minima": MINIMA})))
    b.write(path)
    out = str(tmp_path / "out")
    report, _, (run,) = analyse([path], out=out, world="none")
    assert run.result["outcome"] == "found" and run.result_note == "/mission/result in the bag"
    assert [k for k, _, _ in _events_of(out)] == ["room", "minimum", "room"]
    assert "| Outcome | found |" in open(report).read()
