"""Integration: the camera decodes marker 582 from 1.5 m; bad worlds and parameters end the
simulator with a one-line error and a non-zero status."""
import os
import subprocess

import numpy as np
import pytest
import rospy
from sensor_msgs.msg import Image

from apf_explorer.testing.probe import TopicLog, wait_until

# Marker 582 is centred at (7.5, -9.9, 0.2) facing +y; the camera sits 0.2 m ahead of
# robot_footprint, so the robot stands at y = -9.9 + 1.5 + 0.2 facing -y.
VIEW_582 = dict(x="7.5", y=str(-9.9 + 1.5 + 0.2), yaw=str(-np.pi / 2))


def decode(img_msg):
    import cv2
    rgb = np.frombuffer(img_msg.data, np.uint8).reshape(img_msg.height, img_msg.width, 3)
    gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
    detector = cv2.aruco.ArucoDetector(
        cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_ARUCO_ORIGINAL),
        cv2.aruco.DetectorParameters())
    _, ids, _ = detector.detectMarkers(gray)
    return [] if ids is None else sorted(int(i) for i in ids.ravel())


def test_camera_frame_decodes_582_from_1_5_m(ros_env, start_sim):
    launch, _ = start_sim("sim_view_582", **VIEW_582)
    try:
        images = TopicLog("/camera/rgb/image_raw", Image)
        wait_until(lambda: images.count >= 3, 120, "three camera frames")
        assert all(decode(m) == [582] for m in images.messages()[-3:])
        images.unregister()
    finally:
        ros_env.terminate(launch)


def run_sim_node(ros_env, tmp_path, *params):
    """Run the sim node alone (rosrun) with private params; return (status, stderr)."""
    proc = subprocess.run(["rosrun", "apf_explorer", "sim"] + list(params), env=ros_env.env,
                          capture_output=True, text=True, timeout=120)
    return proc.returncode, proc.stderr.strip()


@pytest.mark.parametrize("content,expected", [
    (None, "no such world file"),
    ("<sdf version='1.6'><world name='w'><model name='m'>", "line"),
    ("<sdf version='1.6'><world name='w'><include><uri>model://x</uri></include></world></sdf>",
     "include"),
])
def test_bad_world_is_one_line_error(ros_env, tmp_path, content, expected):
    path = tmp_path / "bad.world"
    if content is not None:
        path.write_text(content)
    status, err = run_sim_node(ros_env, tmp_path, "_world:=%s" % path)
    assert status != 0
    lines = [l for l in err.splitlines() if l.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err and str(path) in lines[0] and expected in lines[0]


def test_bad_parameter_is_one_line_error(ros_env, tmp_path):
    status, err = run_sim_node(ros_env, tmp_path, "_scan_rate:=-5")
    assert status != 0
    lines = [l for l in err.splitlines() if l.strip()]
    assert len(lines) == 1 and "scan_rate" in lines[0], err
