"""Every launch file parses with roslaunch (args resolved, robot_description rendered)."""
import glob
import os
import re
import shlex
import subprocess

import pytest
import roslaunch.config
import yaml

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


README = os.path.join(LAUNCH_DIR, "..", "README.md")
CONFIG_DIR = os.path.join(LAUNCH_DIR, "..", "config")


def readme_config_example():
    """The README's "Configuration from the launch" example: (overlay path, its text, the
    roslaunch command)."""
    text = open(README).read()
    section = text[text.index("### Configuration from the launch"):]
    block = section[section.index("```\n") + 4:]
    block = block[:block.index("```")]
    match = re.search(r"cat > (\S+) <<'EOF'\n(.*?\n)EOF\n(roslaunch .*)\n", block, re.S)
    assert match, block
    return match.group(1), match.group(2), match.group(3)


def test_readme_overlay_changes_the_apf_gain_and_a_bad_key_is_refused(tmp_path):
    """The README's command with --dump-params appended: roslaunch resolves everything,
    the overlay check included, and prints the parameters instead of starting nodes."""
    path, overlay, command = readme_config_example()
    mine = str(tmp_path / os.path.basename(path))
    with open(mine, "w") as fh:
        fh.write(overlay)
    defaults = yaml.safe_load(open(os.path.join(CONFIG_DIR, "navigation.yaml")))
    gain = yaml.safe_load(overlay)["mobile_navigation_node"]["k_a"]
    assert gain != defaults["k_a"]
    argv = shlex.split(command.replace(path, mine)) + ["--dump-params"]
    out = subprocess.run(argv, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    params = yaml.safe_load(out.stdout)
    assert params["/mobile_navigation_node/k_a"] == gain
    assert params["/mobile_navigation_node/k_r"] == defaults["k_r"]   # the rest unchanged
    assert params["/apf_explorer/config"] == mine
    with open(mine, "w") as fh:
        fh.write(overlay.replace("k_a:", "k_aa:"))
    out = subprocess.run(argv, capture_output=True, text=True, timeout=120)
    lines = [line for line in out.stderr.splitlines() if line.startswith("config: error:")]
    assert len(lines) == 1 and "'k_aa' (did you mean 'k_a'?); accepted: " in lines[0], \
        out.stderr
    assert "/mobile_navigation_node/k_a" not in out.stdout
