"""cmd_vel (geometry_msgs/Twist) -> the two wheel commands, without ROS (issue 17, item 1).

As diff_drive_controller (and the original project's commented-out Gazebo diff-drive
plugin): the forward speed ``linear.x`` [m/s] and the yaw rate ``angular.z`` [rad/s] of
a Twist become the left and right wheel speeds [rad/s] with the inverse of report eqs.
(1)-(2) (eqs. 44-45, :func:`apf_explorer.kinematics.unicycle_to_wheels`); the other four
components cannot be driven by a differential drive and are ignored. The wheel radius
and separation are read from the robot's URDF (:func:`wheel_geometry`), the nominal one
that robot_state_publisher gets, as diff_drive_controller reads them from
``robot_description`` (the simulator node through
:func:`apf_explorer.robotgeometry.robot_geometry`, as every node that needs them): a
simulator built with other true wheels (``true_wheel_*`` parameters, report ch. 4)
drives off a cmd_vel as a real robot with such wheels would.
A Twist with a non-finite component is refused whole (:func:`twist_problem`).
"""
import math
import xml.etree.ElementTree as ET

from apf_explorer.kinematics import unicycle_to_wheels

#: the driven wheels' joints in the URDF, (left, right)
WHEEL_JOINTS = ("left_wheel_hinge", "right_wheel_hinge")


class GeometryError(ValueError):
    """The URDF does not describe two driven wheels this module can measure."""


class WheelGeometry:
    """``radius`` [m] of both driven wheels and their ``separation`` [m]."""

    def __init__(self, radius, separation):
        if not (math.isfinite(radius) and radius > 0 and math.isfinite(separation)
                and separation > 0):
            raise GeometryError("wheel radius %r m and separation %r m: expected both > 0"
                                % (radius, separation))
        self.radius = float(radius)
        self.separation = float(separation)

    def wheels(self, v, w):
        """(v [m/s], w [rad/s]) -> (left, right) wheel speeds [rad/s], eqs. (44)-(45)."""
        return unicycle_to_wheels(v, w, self.radius, self.separation)

    def __repr__(self):
        return "WheelGeometry(radius=%r, separation=%r)" % (self.radius, self.separation)


def _xyz(element):
    origin = element.find("origin")
    text = origin.get("xyz", "0 0 0") if origin is not None else "0 0 0"
    try:
        values = [float(v) for v in text.split()]
    except ValueError:
        values = []
    if len(values) != 3:
        raise GeometryError("joint %s: origin xyz=%r is not three numbers"
                            % (element.get("name"), text))
    return values


def _cylinder_radius(link):
    for kind in ("collision", "visual"):
        for part in link.findall(kind):
            cyl = part.find("geometry/cylinder")
            if cyl is not None and cyl.get("radius") is not None:
                try:
                    return float(cyl.get("radius"))
                except ValueError:
                    raise GeometryError("link %s: cylinder radius=%r is not a number"
                                        % (link.get("name"), cyl.get("radius")))
    return None


def wheel_geometry(urdf_text, joints=WHEEL_JOINTS):
    """The :class:`WheelGeometry` of a URDF: the separation is the distance between the
    two wheel joints' origins in the ground plane (x, y of their common parent link,
    whose z is taken to be vertical), the radius the mean of the
    two wheel links' cylinders (collision, else visual). Raises :class:`GeometryError`
    (one line, without saying which URDF: the caller names it) when a joint or cylinder
    is missing or unreadable, or the joints have different parents."""
    try:
        root = ET.fromstring(urdf_text)
    except ET.ParseError as err:
        raise GeometryError("not XML (%s)" % err)
    by_name = {j.get("name"): j for j in root.findall("joint")}
    links = {l.get("name"): l for l in root.findall("link")}
    found = []
    for name in joints:
        joint = by_name.get(name)
        if joint is None:
            raise GeometryError("no joint %r (the driven wheels are %s)"
                                % (name, " and ".join(joints)))
        parent, child = joint.find("parent"), joint.find("child")
        parent = parent.get("link") if parent is not None else None
        child = child.get("link") if child is not None else None
        radius = _cylinder_radius(links[child]) if child in links else None
        if radius is None:
            raise GeometryError("joint %r: its child link %r has no cylinder to take "
                                "the wheel radius from" % (name, child))
        found.append((parent, _xyz(joint), radius))
    (pa, xa, ra), (pb, xb, rb) = found
    if pa != pb:
        raise GeometryError("wheel joints %s have different parents (%s, %s)"
                            % (" and ".join(joints), pa, pb))
    # on the ground plane: wheels of unequal radii have their axles at unequal heights
    separation = math.hypot(xa[0] - xb[0], xa[1] - xb[1])
    return WheelGeometry((ra + rb) / 2.0, separation)


def twist_problem(linear, angular):
    """None if the Twist's ``linear`` and ``angular`` (x, y, z each) are all finite, else
    one line saying which is not."""
    bad = ["%s.%s=%r" % (part, axis, value)
           for part, values in (("linear", linear), ("angular", angular))
           for axis, value in zip("xyz", values) if not math.isfinite(value)]
    return ("non-finite %s" % ", ".join(bad)) if bad else None
