"""Integration: the aruco_marker_publisher node, on the simulator and alone.

With sim.launch + aruco.launch and the robot spawned 1.5 m in front of each marker
(robot_footprint 1.7 m from the marker centre, facing it), /aruco_marker_publisher/
markers_list contains its id within 1 simulated second (issue 4) and keeps reading it;
facing a bare wall it stays empty. Then the node alone, fed by this test: it reads ids
before camera_info arrives (and warns, naming the topic), skips unsupported or malformed
images without dying, accepts bgr8 / mono8, and refuses bad parameters with one line.
"""
import math
import subprocess

import cv2
import numpy as np
import pytest
import rospy
from sensor_msgs.msg import CameraInfo, Image
from std_msgs.msg import Header, UInt32MultiArray
from visualization_msgs.msg import MarkerArray

from apf_explorer.testing.probe import TopicLog, wait_sim, wait_until

NODE = "/aruco_marker_publisher"
FIRST_READ_WITHIN = 1.0  # [s] simulated, issue 4: the id is in markers_list within 1 s
READ_FRACTION = 0.9      # issue 4's "9 of 10 frames": share of frames that must read it after
POSE_TOLERANCE = 0.05    # issue 4: pose within 5 %
STANDOFF = 1.7           # [m] robot_footprint to marker centre (camera 0.2 m ahead: 1.5 m)
CAMERA_HEIGHT = 0.1      # [m] of the camera above the ground (URDF)

# marker id -> (centre x, y, z, normal x, y) from worlds/rooms.world
MARKERS = {582: (7.5, -9.898, 0.2, 0.0, 1.0), 26: (-7.5, -9.898, 0.2, 0.0, 1.0),
           8: (5.102, 3.0, 0.17, 1.0, 0.0)}


def facing(marker_id):
    x, y, _, nx, ny = MARKERS[marker_id]
    return dict(x="%.4f" % (x + STANDOFF * nx), y="%.4f" % (y + STANDOFF * ny),
                yaw="%.6f" % math.atan2(-ny, -nx))


def run_scene(env, start_sim, name, sim_args, aruco_args=None):
    """Start sim.launch then aruco.launch; returns (sim, aruco) Popens."""
    sim, _ = start_sim(name, **sim_args)
    aruco = env.launch("aruco.launch", log_name=name + "_aruco.log", **(aruco_args or {}))
    return sim, aruco


def stop(env, *procs):
    for p in procs:
        env.terminate(p)


def wait_lists(lists, aruco, n=1):
    wait_until(lambda: aruco.poll() is not None or lists.count >= n, 120,
               "%d markers_list messages (log %s)" % (n, aruco.log_path))
    assert aruco.poll() is None, open(aruco.log_path).read()[-3000:]


@pytest.mark.parametrize("marker_id,reference_frame", [
    (582, ""), (26, ""), (8, "robot_footprint")])
def test_reads_each_marker_from_1_5_m(ros_env, start_sim, marker_id, reference_frame):
    sim, aruco = None, None
    lists = TopicLog(NODE + "/markers_list", UInt32MultiArray)
    markers = TopicLog(NODE + "/markers", MarkerArray)
    processed = TopicLog(NODE + "/processed", Header)
    result = TopicLog(NODE + "/result", Image) if marker_id == 26 else None
    debug = TopicLog(NODE + "/debug", Image) if marker_id == 26 else None
    try:
        sim, aruco = run_scene(ros_env, start_sim, "aruco_%d" % marker_id, facing(marker_id),
                               dict(reference_frame=reference_frame))
        wait_lists(lists, aruco)
        t_first = lists.times()[0]
        wait_sim(FIRST_READ_WITHIN + 2.0)
        items = list(zip(lists.times(), lists.messages()))
        read = [t for t, m in items if marker_id in m.data]
        assert read and read[0] - t_first <= FIRST_READ_WITHIN, [list(m.data) for _, m in items]
        later = [m for t, m in items if t > t_first + FIRST_READ_WITHIN]
        assert len(later) >= 10       # 10 Hz camera: ~20 frames in 2 s
        assert sum(list(m.data) == [marker_id] for m in later) >= READ_FRACTION * len(later)
        assert all(set(m.data) <= {marker_id} for _, m in items)   # never another id

        # ~processed: the header of each image, a camera frame's stamp (10 Hz), once its
        # markers_list is out
        done = [m.stamp.to_sec() for m in processed.messages()]
        assert len(done) >= len(items) - 1 and done == sorted(set(done))
        assert all(abs(10 * t - round(10 * t)) < 1e-6 for t in done), done[:5]
        assert {m.frame_id for m in processed.messages()} == {"camera_link_optical"}

        poses = [mk for msg in markers.messages() for mk in msg.markers]
        assert poses and {mk.id for mk in poses} == {marker_id}
        mk = poses[-1]
        p = np.array([mk.pose.position.x, mk.pose.position.y, mk.pose.position.z])
        mx, my, mz, nx, ny = MARKERS[marker_id]
        if reference_frame:
            # robot_footprint: x ahead, z up
            assert mk.header.frame_id == reference_frame
            expected = np.array([STANDOFF, 0.0, mz])
        else:
            # optical frame: z ahead, y down; the marker is above the lens
            assert mk.header.frame_id == "camera_link_optical"
            expected = np.array([0.0, -(mz - CAMERA_HEIGHT), STANDOFF - 0.2])
        assert np.linalg.norm(p - expected) < POSE_TOLERANCE * np.linalg.norm(expected), p
        assert mk.ns == "aruco" and mk.text == str(marker_id)
        assert mk.scale.x == pytest.approx(0.09)

        if result is not None:
            wait_until(lambda: result.count and debug.count, 60, "result and debug images")
            img = result.last
            assert (img.encoding, img.width, img.height) == ("rgb8", 640, 480)
            rgb = np.frombuffer(img.data, np.uint8).reshape(480, 640, 3)
            outline = (rgb[:, :, 1] > 200) & (rgb[:, :, 0] < 60) & (rgb[:, :, 2] < 60)
            assert outline.sum() > 50      # the green outline; the scene has no green
            dbg = debug.last
            assert (dbg.encoding, dbg.width, dbg.height) == ("mono8", 640, 480)
            assert set(np.unique(np.frombuffer(dbg.data, np.uint8))) == {0, 255}
    finally:
        for log in (lists, markers, processed, result, debug):
            if log is not None:
                log.unregister()
        stop(ros_env, *[p for p in (aruco, sim) if p is not None])


def test_bare_wall_stays_empty(ros_env, start_sim):
    # south wall 2 (x -3.75..3.75, face at y = -9.9) has no marker
    lists = TopicLog(NODE + "/markers_list", UInt32MultiArray)
    markers = TopicLog(NODE + "/markers", MarkerArray)
    sim, aruco = None, None
    try:
        sim, aruco = run_scene(ros_env, start_sim, "aruco_wall",
                               dict(x="0.0", y="%.3f" % (-9.9 + STANDOFF), yaw=str(-math.pi / 2)))
        wait_lists(lists, aruco)
        wait_sim(3.0)
        msgs = lists.messages()
        assert len(msgs) >= 15
        assert all(list(m.data) == [] for m in msgs)
        assert markers.count == 0
    finally:
        lists.unregister()
        markers.unregister()
        stop(ros_env, *[p for p in (aruco, sim) if p is not None])


# -- the node alone ------------------------------------------------------------------------

WIDTH, HEIGHT = 640, 480
FX = (WIDTH / 2.0) / math.tan(1.047 / 2.0)


def marker_picture(marker_id=582, side_px=98):
    """RGB 640 x 480: grey background, white plate, the marker upright in the middle."""
    rng = np.random.default_rng(marker_id)
    grey = np.clip(128 + 14 * cv2.GaussianBlur(rng.standard_normal((HEIGHT, WIDTH)), (0, 0), 3)
                   / 0.1, 0, 255).astype(np.uint8)
    plate = int(side_px * 0.2 / 0.09)
    top, left = (HEIGHT - plate) // 2, (WIDTH - plate) // 2
    grey[top:top + plate, left:left + plate] = 255
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_ARUCO_ORIGINAL)
    top, left = (HEIGHT - side_px) // 2, (WIDTH - side_px) // 2
    grey[top:top + side_px, left:left + side_px] = cv2.aruco.generateImageMarker(
        dictionary, marker_id, side_px)
    return np.repeat(grey[:, :, None], 3, axis=2)


def image_msg(array, encoding, stamp, data=None, step=None):
    h, w = array.shape[:2]
    channels = 1 if array.ndim == 2 else array.shape[2]
    msg = Image(height=h, width=w, encoding=encoding, is_bigendian=0,
                step=step if step is not None else w * channels,
                data=data if data is not None else array.tobytes())
    msg.header.stamp = stamp
    msg.header.frame_id = "test_camera"
    return msg


def camera_info_msg(stamp):
    cx, cy = (WIDTH - 1) / 2.0, (HEIGHT - 1) / 2.0
    info = CameraInfo(width=WIDTH, height=HEIGHT, distortion_model="plumb_bob", D=[0.0] * 5,
                      K=[FX, 0, cx, 0, FX, cy, 0, 0, 1], R=[1, 0, 0, 0, 1, 0, 0, 0, 1],
                      P=[FX, 0, cx, 0, 0, FX, cy, 0, 0, 0, 1, 0])
    info.header.stamp = stamp
    info.header.frame_id = "test_camera"
    return info


def rosrun_node(env, name, *args):
    return env.run(["rosrun", "apf_explorer", "aruco_marker_publisher", "__name:=" + name]
                   + list(args), name + ".log")


def test_node_alone_survives_bad_images_and_waits_for_camera_info(ros_env):
    ns = "/aruco_alone"
    node = rosrun_node(ros_env, "aruco_alone", "image:=%s/image" % ns,
                       "camera_info:=%s/camera_info" % ns, "_warn_period:=0.5")
    image_pub = rospy.Publisher(ns + "/image", Image, queue_size=10)
    info_pub = rospy.Publisher(ns + "/camera_info", CameraInfo, queue_size=1)
    lists = TopicLog("/aruco_alone/markers_list", UInt32MultiArray)
    markers = TopicLog("/aruco_alone/markers", MarkerArray)
    try:
        wait_until(lambda: node.poll() is not None or (
            image_pub.get_num_connections() and lists.sub.get_num_connections()), 60,
            "the node to connect (log %s)" % node.log_path)
        assert node.poll() is None, open(node.log_path).read()[-3000:]
        picture = marker_picture()
        stamp = rospy.Time(1.0)

        def send_and_wait(msg, expect):
            n = lists.count
            image_pub.publish(msg)
            wait_until(lambda: lists.count > n or node.poll() is not None, 30,
                       "markers_list after a %s image" % msg.encoding)
            assert node.poll() is None
            assert list(lists.last.data) == expect

        # no camera_info yet: ids are read, but no poses
        send_and_wait(image_msg(picture, "rgb8", stamp), [582])
        # unsupported encoding and malformed images: skipped (no markers_list), node alive
        n = lists.count

        def log_has(text):
            return text in open(node.log_path).read()

        image_pub.publish(image_msg(picture[:, :, 0], "yuv422", stamp, step=2 * WIDTH,
                                    data=bytes(2 * WIDTH * HEIGHT)))
        wait_until(lambda: log_has("unsupported encoding 'yuv422'"), 30, "the encoding warning")
        image_pub.publish(image_msg(picture, "rgb8", stamp, data=picture.tobytes()[:-10]))
        wait_until(lambda: log_has("skipping malformed image"), 30, "the malformed-image warning")
        image_pub.publish(image_msg(picture, "rgb8", stamp, step=10))
        # the next good frames are still read: bgr8, mono8 and an empty view
        send_and_wait(image_msg(picture[:, :, ::-1].copy(), "bgr8", stamp), [582])
        assert lists.count == n + 1          # the three bad ones produced nothing
        send_and_wait(image_msg(np.ascontiguousarray(picture[:, :, 0]), "mono8", stamp), [582])
        send_and_wait(image_msg(np.full_like(picture, 128), "rgb8", stamp), [])
        assert markers.count == 0
        wait_until(lambda: log_has("waiting for camera_info on %s/camera_info" % ns), 30,
                   "the camera_info warning")
        # with camera_info: poses in the image's frame (98 px marker: 0.09 * FX / 98 m away)
        wait_until(lambda: info_pub.get_num_connections() > 0, 30, "camera_info connection")
        info_pub.publish(camera_info_msg(stamp))
        wait_until(lambda: log_has("camera_info received"), 30, "camera_info to be taken")
        send_and_wait(image_msg(picture, "rgb8", stamp), [582])
        wait_until(lambda: markers.count > 0, 30, "a markers message")
        label, mk = markers.last.markers          # the 'ArUco <id>' text, then the cube
        assert mk.header.frame_id == "test_camera" and mk.id == 582 and mk.ns == "aruco"
        assert mk.pose.position.z == pytest.approx(0.09 * FX / 98, rel=POSE_TOLERANCE)
        assert (label.ns, label.id, label.text) == ("aruco_label", 582, "ArUco 582")
        assert label.header.frame_id == "test_camera"
        # 0.3 m out of the printed face, which faces the camera: 0.3 m nearer
        assert label.pose.position.z == pytest.approx(mk.pose.position.z - 0.3, abs=0.05)
        assert "Traceback" not in open(node.log_path).read()
    finally:
        for log in (lists, markers):
            log.unregister()
        image_pub.unregister()
        info_pub.unregister()
        ros_env.terminate(node)


@pytest.mark.parametrize("args,name", [
    (["_corner_refinement:=FAST"], "corner_refinement"),
    (["_marker_size:=-1.0"], "marker_size"),
    (["_adaptive_thresh_win_size_min:=41", "_adaptive_thresh_win_size_max:=11"],
     "adaptive_thresh_win_size_min"),
    (["_dictionary:=DICT_NOPE"], "dictionary"),
    (["_reference_frame:=/map"], "reference_frame"),
])
def test_bad_parameter_is_one_line_error(ros_env, args, name):
    # a node name of its own: rosrun leaves the _private:=values on the master
    proc = subprocess.run(["rosrun", "apf_explorer", "aruco_marker_publisher",
                           "__name:=aruco_bad_" + name] + args, env=ros_env.env, capture_output=True,
                          text=True, timeout=120)
    lines = [l for l in proc.stderr.splitlines() if l.strip()]
    assert proc.returncode == 2 and len(lines) == 1, proc.stderr
    assert name in lines[0] and "Traceback" not in proc.stderr
