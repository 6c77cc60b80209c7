"""Every launch file parses with roslaunch (args resolved, robot_description rendered)."""
import glob
import os

import pytest
import roslaunch.config

LAUNCH_DIR = os.path.join(os.path.dirname(__file__), "..", "..", "launch")
LAUNCH_FILES = sorted(glob.glob(os.path.join(LAUNCH_DIR, "*.launch")))


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=os.path.basename)
def test_launch_file_parses(path):
    config = roslaunch.config.load_config_default([path], None, verbose=False)
    for node in config.nodes:
        assert node.package and node.type, node


def test_sim_launch_contents():
    config = roslaunch.config.load_config_default(
        [os.path.join(LAUNCH_DIR, "sim.launch")], None, verbose=False)
    names = {n.name for n in config.nodes}
    assert {"sim", "robot_state_publisher"} <= names
    assert config.params["/use_sim_time"].value is True
    urdf = config.params["/robot_description"].value
    for link in ("robot_footprint", "chassis", "left_wheel", "right_wheel", "camera",
                 "camera_link_optical", "hokuyo"):
        assert '<link name="%s"' % link in urdf
    for arg in ("world", "gui", "x", "y", "yaw", "real_time_factor", "seed"):
        assert "/sim/" + {"world": "world"}.get(arg, arg) in config.params
