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


def _dock_areas(state_hex):
    """{dock area index: [panel names]} of a QMainWindow State (Qt 5 saveState: marker
    0xff, version, 0xfd, the areas, each a sequence of named dock widgets)."""
    import struct
    data = bytes.fromhex(state_hex)
    pos = 8
    assert data[pos] == 0xfd
    (count,) = struct.unpack_from(">i", data, pos + 1)
    pos += 5
    areas = {}
    for _ in range(count):
        area, _, _ = struct.unpack_from(">iii", data, pos)
        pos += 12
        assert data[pos] == 0xfc                     # a sequence, not tabs
        (n,) = struct.unpack_from(">i", data, pos + 2)
        pos += 6
        names = []
        for _ in range(n):
            assert data[pos] == 0xfb
            (length,) = struct.unpack_from(">I", data, pos + 1)
            names.append(data[pos + 5:pos + 5 + length].decode("utf-16-be"))
            pos += 5 + length + 1 + 16               # flags, pos, size, min, max
        areas[area] = names
    return areas


def test_the_time_panel_spans_the_bottom_and_the_rest_stay_left():
    geometry = _config()["Window Geometry"]
    # Qt's dock areas: 0 left, 3 bottom; without a state rviz stacks the Time panel on
    # the left and its width squeezes the 3D view
    assert _dock_areas(geometry["QMainWindow State"]) == {
        0: ["ArUco result", "Displays", "Views"], 3: ["Time"]}


def test_the_readme_names_every_display_with_the_topic_it_shows():
    """README 'What you see': one bullet per display (a bullet may name two), in
    italics as rviz/mission.rviz names it, with the topics that display listens to."""
    import re
    text = open(os.path.join(ROOT, "README.md")).read()
    section = text[text.index("## What you see"):text.index("## Using it by hand")]
    displays = _displays()
    named = set()
    for bullet in re.findall(r"^- (.*?)(?=^- |^\n|\Z)", section, re.M | re.S):
        names = set(re.findall(r"\*([A-Z][\w -]*?)\*", bullet)) - {"Time"}
        assert names <= set(displays), sorted(names - set(displays))
        topics = set(re.findall(r"`(/[a-z_/]+)`", bullet))
        shown = {displays[n].get("Topic") or displays[n].get("Marker Topic")
                 or displays[n].get("Image Topic") for n in names} - {None}
        assert topics == shown, (sorted(names), sorted(topics), sorted(shown))
        named |= names
    assert named == {n for n, d in displays.items() if n != "Grid"}
