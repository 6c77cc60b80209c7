"""The launch files' config:= overlay (apf_explorer.launchconfig): what it accepts is read
from the launch files, and anything else is refused in one line naming it."""
import glob
import os
import re

import pytest
import yaml

from apf_explorer.launchconfig import ConfigError, check_file, check_overlay, read_launch

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
LAUNCH = os.path.join(ROOT, "launch")
#: node name -> the module that reads its private parameters
NODE_MODULES = {
    "sim": "sim/node.py", "odometry": "odometry/node.py", "slam_gmapping": "mapping/node.py",
    "aruco_marker_publisher": "vision/node.py", "mobile_navigation_node": "navigation/node.py",
    "mission_supervisor": "supervisor.py", "path_publisher": "viz/paths.py",
    "fault_injector": "faults/node.py"}
#: a parameter read through the getter: checked(get, '~name', ...), pos(g, '~name', ...),
#: or declared in the node's schema: Param('name', ...)
READ = re.compile(r"(?:\((?:get|get_param|g), *['\"]~|Param\(['\"])([A-Za-z_]\w*)['\"]")


def nodes(name):
    return read_launch(os.path.join(LAUNCH, name), ROOT)


def test_mission_launch_starts_every_node_of_the_package():
    assert set(NODE_MODULES) | {"robot_state_publisher", "rviz"} == set(nodes("mission.launch"))
    assert set(nodes("mission_core.launch")) == {"sim", "robot_state_publisher", "odometry",
                                                 "mobile_navigation_node"}


@pytest.mark.parametrize("node", sorted(NODE_MODULES))
def test_every_parameter_a_node_reads_is_declared_by_its_launch(node):
    """The overlay accepts what the launch files declare (config/*.yaml, <param>): every
    parameter the node's code reads must be among them, or the overlay could not set it."""
    source = open(os.path.join(ROOT, "src", "apf_explorer", NODE_MODULES[node])).read()
    read = set(READ.findall(source))
    assert read, "no parameter reads found in %s" % NODE_MODULES[node]
    assert read <= set(nodes("mission.launch")[node]), sorted(read - set(nodes("mission.launch")[node]))


@pytest.mark.parametrize("path", sorted(glob.glob(os.path.join(LAUNCH, "*.launch"))),
                         ids=os.path.basename)
def test_the_defaults_themselves_are_a_valid_overlay(path):
    found = read_launch(path, ROOT)
    overlay = {n: {k: v for k, v in p.items() if v is not None} for n, p in found.items()}
    check_overlay(overlay, found, os.path.basename(path))


def test_an_apf_gain_a_nested_pid_gain_and_a_profile_entry_are_accepted():
    check_overlay({"mobile_navigation_node": {"k_a": 1.2, "profiles": {"report": {"k_a": 1.5}}},
                   "sim": {"scan_rate": 20.0, "wheel_pid": {"p": 50.0}}},
                  nodes("mission_core.launch"), "mission_core.launch")


@pytest.mark.parametrize("overlay, message", [
    ({"mobile_navigation_node": {"k_aa": 1.2}},
     "node 'mobile_navigation_node' has no parameter 'k_aa' (did you mean 'k_a'?); accepted: "
     "arrive_speed, "),
    ({"slam_gmapping": {"delta": 0.1}},
     "mission_core.launch starts no node 'slam_gmapping'; accepted: mobile_navigation_node, "
     "odometry, robot_state_publisher, sim"),
    ({"sim": {"wheel_pid": {"pp": 1.0}}},
     "node 'sim' parameter 'wheel_pid' has no parameter 'pp' (did you mean 'p'?); accepted: d, "
     "effective_inertia, i, i_clamp, p, torque_limit"),
    ({"mobile_navigation_node": {"profiles": {"report": {"k_z": 1.0}}}},
     "node 'mobile_navigation_node' profile 'report' has no parameter 'k_z'"),
    ({"sim": 3}, "node 'sim': expected a dict of its parameters, got 3"),
    ([1, 2], "expected a YAML mapping of node names to parameter dicts, got list"),
])
def test_an_unknown_node_or_parameter_is_refused_in_one_line_naming_it(overlay, message):
    with pytest.raises(ConfigError) as err:
        check_overlay(overlay, nodes("mission_core.launch"), "mission_core.launch")
    text = str(err.value)
    assert text.startswith(message) and "\n" not in text, text


def test_the_overlay_file_must_be_absolute_and_valid_yaml(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("sim: {scan_rate: [\n")
    with pytest.raises(ConfigError, match=r"config:=.*bad.yaml: not valid YAML \(line 2\)"):
        check_file("sim.launch", str(bad), ROOT)
    with pytest.raises(ConfigError, match="expected an absolute path"):
        check_file("sim.launch", "bad.yaml", ROOT)
    with pytest.raises(ConfigError, match="No such file"):
        check_file("sim.launch", str(tmp_path / "none.yaml"), ROOT)
    good = tmp_path / "good.yaml"
    good.write_text(yaml.safe_dump({"sim": {"x": 1.0}}))
    assert check_file("sim.launch", str(good), ROOT) == {"sim": {"x": 1.0}}


def test_an_empty_overlay_changes_nothing(tmp_path):
    empty = tmp_path / "empty.yaml"
    empty.write_text("# nothing\n")
    assert check_file("mission.launch", str(empty), ROOT) is None
