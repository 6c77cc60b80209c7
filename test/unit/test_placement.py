"""sim/placement.py: what gazebo/set_model_state accepts (issue 17, item 4)."""
import math

import pytest

from apf_explorer.sim.placement import PlacementError, planar_pose

ROBOT, WORLD = "pioneer2dx_apf", "map"
ZERO = (0.0,) * 6


def yaw_quat(yaw):
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


def place(name=ROBOT, position=(1.0, 2.0, 0.0), quaternion=yaw_quat(0.5), twist=ZERO,
          frame=""):
    return planar_pose(name, position, quaternion, twist, frame, ROBOT, WORLD)


def test_a_planar_pose_gives_x_y_yaw():
    assert place() == pytest.approx((1.0, 2.0, 0.5))


@pytest.mark.parametrize("frame", ["", "world", "map"])
def test_the_world_frame_by_any_of_its_names(frame):
    assert place(frame=frame) == pytest.approx((1.0, 2.0, 0.5))


def test_z_is_ignored_the_robot_is_set_on_the_ground():
    assert place(position=(1.0, 2.0, 3.0)) == pytest.approx((1.0, 2.0, 0.5))


def test_an_unnormalised_quaternion_within_tolerance_is_normalised():
    q = tuple(1.05 * c for c in yaw_quat(-2.0))
    assert place(quaternion=q)[2] == pytest.approx(-2.0)


@pytest.mark.parametrize("kwargs, match", [
    (dict(name="box"), "no such model"),
    (dict(frame="odom"), "only the world frame"),
    (dict(position=(math.nan, 0.0, 0.0)), "not finite"),
    (dict(quaternion=(0.0, 0.0, 0.0, 0.0)), "unit quaternion"),
    (dict(quaternion=(math.sin(0.1), 0.0, 0.0, math.cos(0.1))), "tilted"),
    (dict(twist=(0.5, 0, 0, 0, 0, 0)), "zero twist"),
])
def test_refusals_are_one_line(kwargs, match):
    with pytest.raises(PlacementError, match=match) as err:
        place(**kwargs)
    assert "\n" not in str(err.value)
