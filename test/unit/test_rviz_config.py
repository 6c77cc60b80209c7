"""rviz/mission.rviz as a user opens it (issue 17 item 7): a Time panel (simulated time
and its rate), the detected-marker display beside the camera's result image, and the
displays on the topics the nodes publish. rviz itself loads it in
test/integration/test_rviz.py."""
import os

import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
CONFIG = os.path.join(ROOT, "rviz", "mission.rviz")


def _config():
    with open(CONFIG) as fh:
        return yaml.safe_load(fh)


def _displays():
    return {d["Name"]: d for d in _config()["Visualization Manager"]["Displays"]}


def test_the_time_panel_is_shown():
    cfg = _config()
    assert "rviz/Time" in [p["Class"] for p in cfg["Panels"]]
    assert cfg["Window Geometry"]["Time"]["collapsed"] is False


def test_the_detected_marker_is_displayed():
    shown = _displays()["Detected marker"]
    # the ArUco node's ~markers: a cube and an 'ArUco <id>' label per detection
    assert shown["Class"] == "rviz/MarkerArray" and shown["Enabled"] is True
    assert shown["Marker Topic"] == "/aruco_marker_publisher/markers"


def test_every_display_listens_where_the_mission_publishes():
    topics = {name: d.get("Topic") or d.get("Marker Topic") or d.get("Image Topic")
              for name, d in _displays().items()}
    assert topics["Map"] == "/map" and topics["LaserScan"] == "/scan"
    assert topics["World"] == "/sim/world_markers"
    assert topics["Navigation"] == "/navigation/markers"
    assert topics["ArUco result"] == "/aruco_marker_publisher/result"
    assert topics["Odometry path"] == "/paths/odom"
    assert topics["Ground-truth path"] == "/paths/ground_truth"
    assert _config()["Visualization Manager"]["Global Options"]["Fixed Frame"] == "map"
