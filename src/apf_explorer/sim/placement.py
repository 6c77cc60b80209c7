"""Checking a set_model_state request, without ROS (issue 17, item 4).

The simulator's ``gazebo/set_model_state`` (apf_explorer/SetModelState, the fields of
gazebo_msgs/SetModelState) puts the robot at a pose. The robot drives on the ground, so
a pose is a planar one: (x, y, yaw) is taken from it, z is ignored (the robot is set
down on its wheels), and an orientation tilted by more than :data:`TILT_TOLERANCE` is
refused, as is a non-zero twist (the wheels hold the robot: it is put down at rest), a
model other than the robot (the world's models are static) and a reference frame other
than the world's. Each refusal is one line, :class:`PlacementError`.
"""
import math

from apf_explorer.transforms import quaternion_yaw

TILT_TOLERANCE = 0.01   # [rad] largest tilt of the body's z axis from the vertical accepted
QUATERNION_TOLERANCE = 0.1   # [-] a quaternion whose norm is farther from 1 is refused


class PlacementError(ValueError):
    """A set_model_state request the simulator cannot carry out."""


def planar_pose(model_name, position, quaternion, twist, reference_frame, robot_name,
                world_frame):
    """(x [m], y [m], yaw [rad]) of a set_model_state request: ``position`` (x, y, z),
    ``quaternion`` (x, y, z, w), ``twist`` (six numbers), ``reference_frame`` ('' or
    'world' or ``world_frame``) for the model ``robot_name``; else PlacementError."""
    if model_name != robot_name:
        raise PlacementError("model_name %r: no such model to move (the robot is %r; the "
                             "world's models are static)" % (model_name, robot_name))
    if reference_frame not in ("", "world", world_frame):
        raise PlacementError("reference_frame %r: only the world frame is supported ('', "
                             "'world' or %r)" % (reference_frame, world_frame))
    values = list(position) + list(quaternion) + list(twist)
    if not all(math.isfinite(v) for v in values):
        raise PlacementError("pose or twist not finite: %r" % (values,))
    norm = math.sqrt(sum(q * q for q in quaternion))
    if abs(norm - 1.0) > QUATERNION_TOLERANCE:
        raise PlacementError("orientation %r: norm %.3f, expected a unit quaternion"
                             % (tuple(quaternion), norm))
    qx, qy, qz, qw = [q / norm for q in quaternion]
    # the body's z axis against the vertical: cos(tilt) is the rotation matrix's R_zz
    tilt = math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (qx * qx + qy * qy))))
    if tilt > TILT_TOLERANCE:
        raise PlacementError("orientation tilted by %.3f rad: the robot can only be put "
                             "upright on the ground (a rotation about z)" % tilt)
    yaw = quaternion_yaw((qx, qy, qz, qw))
    if any(v != 0.0 for v in twist):
        raise PlacementError("twist %r: only a zero twist is supported (the robot is put "
                             "down at rest)" % (tuple(twist),))
    return float(position[0]), float(position[1]), yaw
