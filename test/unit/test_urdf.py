"""The robot description: dimensions from the report's table, frames, true-geometry args."""
import xml.etree.ElementTree as ET

import pytest

from apf_explorer.sim.robot import links_without_inertial, render_xacro


def joint(root, name):
    return [j for j in root.findall("joint") if j.get("name") == name][0]


def floats(text):
    return [float(v) for v in text.split()]


def test_nominal_geometry_and_frames(robot_xacro):
    root = ET.fromstring(render_xacro(robot_xacro))
    links = {l.get("name") for l in root.findall("link")}
    assert {"robot_footprint", "chassis", "left_wheel", "right_wheel", "camera",
            "camera_link_optical", "hokuyo", "imu"} <= links
    for side, y in (("left", 0.2), ("right", -0.2)):
        j = joint(root, "%s_wheel_hinge" % side)
        assert j.get("type") == "continuous"
        assert floats(j.find("axis").get("xyz")) == [0, 1, 0]
        assert floats(j.find("origin").get("xyz")) == pytest.approx([0, y, 0])
    assert floats(joint(root, "robot_footprint_joint").find("origin").get("xyz")) == pytest.approx([0, 0, 0.1])
    assert floats(joint(root, "camera_joint").find("origin").get("xyz")) == pytest.approx([0.2, 0, 0])
    assert floats(joint(root, "hokuyo_joint").find("origin").get("xyz")) == pytest.approx([0.15, 0, 0.1])
    assert floats(joint(root, "camera_optical_joint").find("origin").get("rpy")) == pytest.approx(
        [-1.5707963, 0, -1.5707963])
    chassis = [l for l in root.findall("link") if l.get("name") == "chassis"][0]
    assert floats(chassis.find("collision/geometry/box").get("size")) == pytest.approx([0.4, 0.2, 0.1])
    mass = sum(float(l.find("inertial/mass").get("value")) for l in root.findall("link")
               if l.find("inertial") is not None)
    assert mass == pytest.approx(9.0, abs=0.01)
    wheel = [l for l in root.findall("link") if l.get("name") == "left_wheel"][0]
    cyl = wheel.find("collision/geometry/cylinder")
    assert (float(cyl.get("radius")), float(cyl.get("length"))) == (0.1, 0.05)
    assert set(links_without_inertial(render_xacro(robot_xacro))) == {"robot_footprint", "camera_link_optical", "imu"}


def test_true_geometry_arguments(robot_xacro):
    root = ET.fromstring(render_xacro(robot_xacro, {"wheel_separation": 0.42, "left_wheel_radius": 0.099}))
    assert floats(joint(root, "left_wheel_hinge").find("origin").get("xyz")) == pytest.approx([0, 0.21, -0.001])
    assert floats(joint(root, "right_wheel_hinge").find("origin").get("xyz")) == pytest.approx([0, -0.21, 0])


def test_pybullet_gets_every_link_with_an_inertial_the_frames_nearly_massless(robot_xacro):
    import xml.etree.ElementTree as ET
    from apf_explorer.sim.robot import FRAMELESS_MASS, with_frameless_inertials
    text = render_xacro(robot_xacro)
    filled = with_frameless_inertials(text)
    assert links_without_inertial(filled) == []
    masses = {l.get("name"): float(l.find("inertial/mass").get("value"))
              for l in ET.fromstring(filled).findall("link")}
    for name in links_without_inertial(text):
        assert masses[name] == FRAMELESS_MASS
    original = {l.get("name"): float(l.find("inertial/mass").get("value"))
                for l in ET.fromstring(text).findall("link") if l.find("inertial") is not None}
    assert all(masses[n] == m for n, m in original.items())    # the others unchanged
