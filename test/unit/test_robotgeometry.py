"""The wheel geometry every node takes from ``robot_description``, once at start-up, through
apf_explorer.robotgeometry.robot_geometry (issue 16, item 4): a set ~wheel_radius /
~wheel_separation overrides it, the package URDF stands in when there is none, and a
description whose wheels cannot be read is one line. No master: the nodes' read_params
get plain get_param functions."""
import pytest

from apf_explorer.errors import UserError, run_main
from apf_explorer.navigation import node as navnode
from apf_explorer.navigation.controller import IoLinController
from apf_explorer.odometry import node as odonode
from apf_explorer.odometry.integrator import OdometryIntegrator
from apf_explorer.params import ParamError
from apf_explorer.robotgeometry import (NOMINAL, ROBOT_DESCRIPTION, WheelGeometry,
                                        package_geometry, render_xacro, robot_geometry,
                                        urdf_geometry)

from navconfig import yaml_store

#: xacro arguments of a robot with other wheels than the package's (0.1 m, 0.4 m)
OTHER = {"wheel_separation": 0.5, "left_wheel_radius": 0.12, "right_wheel_radius": 0.12}
BAD = {
    "no wheel joints": ('<robot name="r"><link name="a"/></robot>',
                        "no joint 'left_wheel_hinge'"),
    "not XML": ("<robot name='r'>", "not XML"),
    "empty": ("  ", "is empty: expected the robot's URDF"),
    "not a string": (42, "expected a string"),
}


@pytest.fixture(scope="module")
def other(robot_xacro):
    """The URDF of OTHER, as robot_description.launch would load it."""
    return render_xacro(robot_xacro, OTHER)


def getter(values):
    return lambda name, default=None: values.get(name, default)


def odometry(description=None, **private):
    values = {"~" + k: v for k, v in private.items()}
    if description is not None:
        values[ROBOT_DESCRIPTION] = description
    return odonode.read_params(getter(values))


def navigation(description=None, **private):
    """read_params over config/navigation.yaml (wheel_radius, wheel_separation: 0)."""
    store = yaml_store(**private)

    def get_param(name, default=None):
        if name == ROBOT_DESCRIPTION and description is not None:
            return description
        return store(name, default)
    return navnode.read_params(get_param)


def wheels(cfg):
    """(radius, separation) the navigation's controller is built with."""
    c = IoLinController(**cfg["controller"])
    return c.wheel_radius, c.wheel_separation


def test_the_odometry_takes_the_wheels_of_robot_description(other):
    p = odometry(other)
    assert (p["wheel_radius"], p["wheel_separation"]) == pytest.approx((0.12, 0.5))
    integ = OdometryIntegrator(**{k: p[k] for k in odonode._INTEGRATOR_KEYS})
    assert (integ.wheel_radius, integ.wheel_separation) == pytest.approx((0.12, 0.5))
    assert p["wheel_geometry_origin"] == ("wheel geometry of robot_description: radius "
                                          "0.12 m, separation 0.5 m")


def test_the_navigation_s_controller_takes_the_wheels_of_robot_description(other):
    cfg = navigation(other)
    assert wheels(cfg) == pytest.approx((0.12, 0.5))
    assert cfg["wheel_geometry_origin"].startswith("wheel geometry of robot_description:")


def test_the_simulator_s_cmd_vel_takes_the_wheels_of_robot_description(other):
    geometry, origin = robot_geometry(getter({ROBOT_DESCRIPTION: other}),
                                      fallback=(NOMINAL, "/its/robot.urdf.xacro"))
    assert (geometry.radius, geometry.separation) == pytest.approx((0.12, 0.5))
    assert geometry.wheels(0.0, 1.0) == pytest.approx((-0.5 / 0.24, 0.5 / 0.24))


def test_the_shipped_config_leaves_the_geometry_to_robot_description(robot_xacro):
    """The default stack: config/*.yaml's 0 and the package URDF give the numbers the
    nodes had before (0.1 m, 0.4 m)."""
    package = render_xacro(robot_xacro)
    p = odometry(package, wheel_radius=0.0, wheel_separation=0.0)
    assert (p["wheel_radius"], p["wheel_separation"]) == pytest.approx((0.1, 0.4))
    assert wheels(navigation(package)) == pytest.approx((0.1, 0.4))


def test_a_set_wheel_radius_overrides_robot_description_and_says_so(other):
    p = odometry(other, wheel_radius=0.098)
    assert (p["wheel_radius"], p["wheel_separation"]) == pytest.approx((0.098, 0.5))
    assert p["wheel_geometry_origin"] == (
        "wheel geometry of robot_description: radius 0.098 m (~wheel_radius set: "
        "overrides its 0.12 m), separation 0.5 m")


def test_a_set_wheel_separation_overrides_it_for_the_controller(other):
    """As the config:= overlay sets it: over the YAML's 0."""
    cfg = navigation(other, wheel_separation=0.41)
    assert wheels(cfg) == pytest.approx((0.12, 0.41))
    assert "~wheel_separation set: overrides its 0.5 m" in cfg["wheel_geometry_origin"]


def test_both_set_the_robot_description_is_not_read():
    asked = []

    def get_param(name, default=None):
        asked.append(name)
        return {"~wheel_radius": 0.098, "~wheel_separation": 0.41}.get(name, default)
    p = odonode.read_params(get_param)
    assert (p["wheel_radius"], p["wheel_separation"]) == (0.098, 0.41)
    assert ROBOT_DESCRIPTION not in asked
    assert "set by ~wheel_radius and ~wheel_separation" in p["wheel_geometry_origin"]


def test_without_robot_description_the_package_urdf_and_one_line_saying_so():
    urdf = package_geometry()
    p = odometry()
    assert (p["wheel_radius"], p["wheel_separation"]) == (urdf.radius, urdf.separation)
    line = p["wheel_geometry_origin"]
    assert line.startswith("wheel geometry of the package URDF ") and "\n" not in line
    assert "urdf/robot.urdf.xacro (no robot_description parameter: a node run alone)" in line
    cfg = navigation()
    assert wheels(cfg) == (urdf.radius, urdf.separation)
    assert cfg["wheel_geometry_origin"] == line


def test_without_robot_description_the_simulator_keeps_its_own_xacro_s():
    geometry, origin = robot_geometry(getter({}), fallback=(WheelGeometry(0.2, 0.6),
                                                            "/its/robot.urdf.xacro"))
    assert (geometry.radius, geometry.separation) == (0.2, 0.6)
    assert origin.startswith("wheel geometry of /its/robot.urdf.xacro (no robot_description")


@pytest.mark.parametrize("text, named", BAD.values(), ids=list(BAD))
def test_a_robot_description_without_readable_wheels_is_one_line(text, named):
    for read in (odometry, navigation):
        with pytest.raises(ParamError) as err:
            read(text)
        message = str(err.value)
        assert isinstance(err.value, UserError)
        assert message.startswith("parameter robot_description") and named in message
        assert "\n" not in message


def test_a_cylinder_radius_that_is_not_a_number_is_named(other):
    text = other.replace('radius="0.12"', 'radius="abc"')
    with pytest.raises(ParamError, match=r"^parameter robot_description: link \w+: "
                                         r"cylinder radius='abc' is not a number$"):
        odometry(text)


def test_the_simulator_s_own_xacro_without_wheels_is_named_by_its_path():
    with pytest.raises(ParamError, match=r"^/its/robot.urdf.xacro: no joint 'left_wheel_hinge'"):
        urdf_geometry(BAD["no wheel joints"][0], "/its/robot.urdf.xacro")


def test_a_bad_robot_description_ends_the_node_with_one_line_and_status_2(capsys):
    def main():
        odometry(BAD["no wheel joints"][0])
    with pytest.raises(SystemExit) as ex:
        run_main(main, "odometry")
    assert ex.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("odometry: error: parameter robot_description: no joint "
                          "'left_wheel_hinge'") and err.count("\n") == 1
