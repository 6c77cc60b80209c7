"""sim/cmd_vel.py: a Twist -> the two wheel commands with the URDF's geometry (issue 17,
item 1). Expected values from report eqs. (1)-(2): v = r (wr + wl) / 2, w = r (wr - wl) / d."""
import math
import os

import pytest

from apf_explorer.kinematics import wheels_to_unicycle
from apf_explorer.sim.cmd_vel import GeometryError, twist_problem, wheel_geometry

PKG = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
XACRO = os.path.join(PKG, "urdf", "robot.urdf.xacro")


def _render(**mappings):
    import xacro
    return xacro.process_file(XACRO, mappings={k: str(v) for k, v in mappings.items()}).toxml()


def test_geometry_read_from_the_package_urdf_is_the_nominal_robot():
    g = wheel_geometry(_render())
    assert g.radius == pytest.approx(0.1) and g.separation == pytest.approx(0.4)


def test_geometry_follows_the_urdf_not_a_constant():
    g = wheel_geometry(_render(wheel_separation=0.5, left_wheel_radius=0.08,
                               right_wheel_radius=0.12))
    assert g.separation == pytest.approx(0.5)
    assert g.radius == pytest.approx(0.10)      # the mean of the two cylinders


@pytest.mark.parametrize("v, w", [(0.5, 0.0), (0.0, 1.0), (0.3, -0.7), (-0.2, 0.4)])
def test_twist_to_wheels_inverts_eqs_1_2(v, w):
    g = wheel_geometry(_render())
    left, right = g.wheels(v, w)
    assert wheels_to_unicycle(left, right, 0.1, 0.4) == pytest.approx((v, w))


def test_pure_forward_speed_gives_equal_wheels_v_over_r():
    left, right = wheel_geometry(_render()).wheels(0.5, 0.0)
    assert left == pytest.approx(5.0) and right == pytest.approx(5.0)


def test_turning_left_speeds_up_the_right_wheel():
    left, right = wheel_geometry(_render()).wheels(0.0, 1.0)
    assert right == pytest.approx(2.0) and left == pytest.approx(-2.0)  # d w / (2 r)


def test_a_urdf_without_the_wheel_joints_is_one_line():
    with pytest.raises(GeometryError, match="no joint 'left_wheel_hinge'") as err:
        wheel_geometry('<robot name="r"><link name="a"/></robot>')
    assert "\n" not in str(err.value)


def test_a_wheel_without_a_cylinder_is_refused():
    urdf = ('<robot name="r"><link name="base"/><link name="l"/><link name="rw"/>'
            '<joint name="left_wheel_hinge" type="continuous"><parent link="base"/>'
            '<child link="l"/><origin xyz="0 0.2 0"/></joint>'
            '<joint name="right_wheel_hinge" type="continuous"><parent link="base"/>'
            '<child link="rw"/><origin xyz="0 -0.2 0"/></joint></robot>')
    with pytest.raises(GeometryError, match="no cylinder"):
        wheel_geometry(urdf)


def test_finite_twist_has_no_problem():
    assert twist_problem((0.1, 0.0, 0.0), (0.0, 0.0, -0.3)) is None


@pytest.mark.parametrize("linear, angular, named", [
    ((math.nan, 0, 0), (0, 0, 0), "linear.x=nan"),
    ((0, 0, 0), (0, 0, math.inf), "angular.z=inf"),
    ((0, -math.inf, 0), (0, 0, 0), "linear.y=-inf"),   # an unused field: refused too
])
def test_non_finite_twist_is_refused_naming_the_field(linear, angular, named):
    problem = twist_problem(linear, angular)
    assert problem is not None and named in problem
