"""The robot in PyBullet: loading, wheel actuation, link states (the URDF rendered by
:func:`apf_explorer.robotgeometry.render_xacro`, re-exported here).

The URDF comes from urdf/robot.urdf.xacro rendered with the *true* wheel geometry (which
may differ from the nominal one on purpose, to reproduce systematic odometry errors,
report ch. 4). Links without an <inertial> (robot_footprint, camera_link_optical, imu)
would get PyBullet's default of 1 kg; PyBullet is given them with a massless-like
<inertial> (with_frameless_inertials) so the robot weighs its 9 kg.

With ``merge_fixed_links`` (the default) the links on fixed joints are lumped into the
link they hang from, as Gazebo lumps a URDF's fixed joints: PyBullet then integrates the
body, two wheels and two casters instead of nine links (about a sixth less time per
step). The casters are kept as links of their own, on swivel joints (vertical axes, held
by PyBullet's default joint motor as the fixed joints held them: :func:`with_swivel_casters`):
their soft contacts (below) must not become the whole body's, which made a lumped
robot jitter at rest. A lumped link (the chassis, camera, lidar, IMU) keeps its frame:
its pose is the pose of the link it was lumped into composed with the URDF's fixed
origins (:func:`fixed_frames`), its velocity that of that point of the rigid body.
"""
import os
import tempfile

import pybullet as pb

from apf_explorer.robotgeometry import render_xacro  # noqa: F401 (re-exported)
from apf_explorer.sim.cmd_vel import WHEEL_JOINTS

FRAMELESS_MASS = 1e-4  # [kg] for links that carry no inertial in the URDF


def links_without_inertial(urdf_text):
    """Names of the URDF's links that have no <inertial> element."""
    import xml.etree.ElementTree as ET
    return [el.get("name") for el in ET.fromstring(urdf_text).findall("link")
            if el.find("inertial") is None]


def with_frameless_inertials(urdf_text):
    """The URDF with a FRAMELESS_MASS <inertial> in every link that has none, for
    PyBullet only (robot_state_publisher keeps the URDF as it is): PyBullet would give
    such a link 1 kg and print a warning without a line end for each, which runs into
    the next line another node writes to the terminal."""
    import xml.etree.ElementTree as ET
    root = ET.fromstring(urdf_text)
    for link in root.findall("link"):
        if link.find("inertial") is None:
            inertial = ET.SubElement(link, "inertial")
            ET.SubElement(inertial, "mass", value=repr(FRAMELESS_MASS))
            d = repr(FRAMELESS_MASS * 1e-4)
            ET.SubElement(inertial, "inertia", ixx=d, iyy=d, izz=d, ixy="0", ixz="0", iyz="0")
    return ET.tostring(root, encoding="unicode")


def _origin(joint):
    """(xyz, quaternion xyzw) of a URDF <joint>'s <origin> (identity if absent)."""
    el = joint.find("origin")
    xyz = [float(v) for v in (el.get("xyz", "0 0 0") if el is not None else "0 0 0").split()]
    rpy = [float(v) for v in (el.get("rpy", "0 0 0") if el is not None else "0 0 0").split()]
    return tuple(xyz), tuple(pb.getQuaternionFromEuler(rpy))


def with_swivel_casters(urdf_text, casters):
    """The URDF with the fixed joints of the ``casters`` links turned into continuous
    joints about their vertical axis (for PyBullet only, so that lumping the fixed
    links keeps each caster a link of its own)."""
    import xml.etree.ElementTree as ET
    root = ET.fromstring(urdf_text)
    for joint in root.findall("joint"):
        if joint.find("child").get("link") in casters and joint.get("type") == "fixed":
            joint.set("type", "continuous")
            axis = joint.find("axis")
            if axis is None:
                axis = ET.SubElement(joint, "axis")
            axis.set("xyz", "0 0 1")
    return ET.tostring(root, encoding="unicode")


def root_link(urdf_text):
    """The name of the URDF's root link (the one no joint has as its child)."""
    import xml.etree.ElementTree as ET
    root = ET.fromstring(urdf_text)
    children = {j.find("child").get("link") for j in root.findall("joint")}
    names = [el.get("name") for el in root.findall("link") if el.get("name") not in children]
    if len(names) != 1:
        raise ValueError("robot description: %d root links (%s), need one"
                         % (len(names), ", ".join(names)))
    return names[0]


def fixed_frames(urdf_text, kept):
    """{link: (kept ancestor, xyz, quaternion xyzw)} for every link of the URDF that hangs
    from a link of ``kept`` through fixed joints only: its frame in that ancestor's frame
    (the composition of the joints' origins)."""
    import xml.etree.ElementTree as ET
    parent_of = {}
    for joint in ET.fromstring(urdf_text).findall("joint"):
        parent_of[joint.find("child").get("link")] = (joint.find("parent").get("link"),
                                                     joint.get("type"), _origin(joint))
    frames = {}
    for link in parent_of:
        if link in kept:
            continue
        pos, quat, at = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0), link
        while at not in kept and at in parent_of:
            parent, kind, (xyz, q) = parent_of[at]
            if kind != "fixed":
                break
            pos, quat = pb.multiplyTransforms(xyz, q, pos, quat)
            at = parent
        if at in kept:
            frames[link] = (at, tuple(pos), tuple(quat))
    return frames


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _point_velocity(lin, ang, origin, point):
    """Velocity of ``point`` of a rigid body moving at ``lin`` at ``origin`` and ``ang``."""
    w = _cross(ang, (point[0] - origin[0], point[1] - origin[1], point[2] - origin[2]))
    return (lin[0] + w[0], lin[1] + w[1], lin[2] + w[2])


class _Quiet:
    """Sends this process's C-level stdout and stderr to /dev/null for a while: PyBullet's
    link merging prints a line per link ("merge chassis into robot_footprint!")."""

    def __enter__(self):
        import sys
        for stream in (sys.stdout, sys.stderr):
            stream.flush()
        self._saved = [os.dup(1), os.dup(2)]
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, 1)
        os.dup2(null, 2)
        os.close(null)
        return self

    def __exit__(self, *exc):
        for fd, saved in zip((1, 2), self._saved):
            os.dup2(saved, fd)
            os.close(saved)
        return False


class PyBulletRobot:
    """A URDF robot in a PyBullet client, wheels under torque control.

    wheel_friction: lateral friction of the driven wheels; every other link (casters,
    chassis) is frictionless so the casters are passive, as swivel casters are.
    casters, caster_stiffness [N/m], caster_damping [N s/m]: soft caster contacts.
    merge_fixed_links: lump the links on fixed joints into their parents (module doc).
    """

    def __init__(self, client, urdf_text, position, yaw, wheel_friction=1.0,
                 casters=("front_caster", "back_caster"), caster_stiffness=2e4,
                 caster_damping=500.0, merge_fixed_links=True):
        self.client = client
        text = with_frameless_inertials(urdf_text)
        if merge_fixed_links:
            text = with_swivel_casters(text, casters)
        fd, self._urdf_path = tempfile.mkstemp(prefix="apf_robot_", suffix=".urdf")
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        flags = pb.URDF_USE_INERTIA_FROM_FILE | pb.URDF_USE_IMPLICIT_CYLINDER
        if merge_fixed_links:
            flags |= pb.URDF_MERGE_FIXED_LINKS
        try:
            with _Quiet():
                self.body = pb.loadURDF(self._urdf_path, position,
                                        pb.getQuaternionFromEuler((0.0, 0.0, yaw)),
                                        flags=flags, physicsClientId=client)
        finally:
            os.unlink(self._urdf_path)
        self.base_name = root_link(text)
        self.link_index = {self.base_name: -1}
        self.joint_index = {}
        for j in range(pb.getNumJoints(self.body, physicsClientId=client)):
            info = pb.getJointInfo(self.body, j, physicsClientId=client)
            self.joint_index[info[1].decode()] = j
            self.link_index[info[12].decode()] = j
        #: lumped links: name -> (link it was lumped into, xyz, quaternion in that frame)
        self.lumped = fixed_frames(text, set(self.link_index)) if merge_fixed_links else {}
        # the base link's frame against its inertial frame: PyBullet's base pose is its
        # centre of mass, which with lumped links is not the base link's origin (None:
        # the same frame)
        dyn = pb.getDynamicsInfo(self.body, -1, physicsClientId=client)
        self._link_to_com = self._com_to_link = None
        if any(abs(v) > 0.0 for v in dyn[3]) or tuple(dyn[4]) != (0.0, 0.0, 0.0, 1.0):
            self._link_to_com = (tuple(dyn[3]), tuple(dyn[4]))
            self._com_to_link = pb.invertTransform(dyn[3], dyn[4])

        missing = [n for n in WHEEL_JOINTS if n not in self.joint_index]
        if missing:
            raise ValueError("robot description lacks joints %s" % ", ".join(missing))
        self.wheels = [self.joint_index[n] for n in WHEEL_JOINTS]
        if self._com_to_link is not None:     # loaded with its centre of mass at position
            self.reset(position, yaw)
        for link in range(-1, pb.getNumJoints(self.body, physicsClientId=client)):
            if link in self.wheels:
                pb.changeDynamics(self.body, link, lateralFriction=wheel_friction,
                                  rollingFriction=0.0, spinningFriction=0.0,
                                  physicsClientId=client)
            else:
                pb.changeDynamics(self.body, link, lateralFriction=0.0, rollingFriction=0.0,
                                  spinningFriction=0.0, physicsClientId=client)
        # Rigid casters touching the ground with rigid wheels make the load split
        # indeterminate, and PyBullet put 90 % of the weight on the casters: the wheels
        # then slipped on every acceleration and the robot coasted after a stop. Soft
        # caster contacts (a spring [N/m] and damper [N s/m], like a sprung swivel caster)
        # leave the weight on the driven wheels; the casters only catch the pitch.
        for name in casters:
            if name in self.link_index and caster_stiffness > 0:
                pb.changeDynamics(self.body, self.link_index[name],
                                  contactStiffness=caster_stiffness,
                                  contactDamping=caster_damping, physicsClientId=client)
        # PyBullet's default joint motors would hold the wheels: disable them.
        pb.setJointMotorControlArray(self.body, self.wheels, pb.VELOCITY_CONTROL,
                                     forces=[0.0, 0.0], physicsClientId=client)
        self.total_mass = sum(pb.getDynamicsInfo(self.body, link, physicsClientId=client)[0]
                              for link in range(-1, pb.getNumJoints(self.body, physicsClientId=client)))
        self.wheel_inertia = [pb.getDynamicsInfo(self.body, w, physicsClientId=client)[2][2]
                              for w in self.wheels]

    def wheel_states(self):
        """([pos_l, pos_r] [rad], [vel_l, vel_r] [rad/s])."""
        (pl, vl, _, _), (pr, vr, _, _) = pb.getJointStates(self.body, self.wheels,
                                                           physicsClientId=self.client)
        return [pl, pr], [vl, vr]

    def apply_torques(self, torques):
        """Joint torques [N m] (left, right), in one call for both wheels."""
        pb.setJointMotorControlArray(self.body, self.wheels, pb.TORQUE_CONTROL,
                                     forces=torques, physicsClientId=self.client)

    def base_state(self):
        """(position, quaternion xyzw, linear velocity world, angular velocity world) of
        the base link's frame (robot_footprint)."""
        pos, quat = pb.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
        lin, ang = pb.getBaseVelocity(self.body, physicsClientId=self.client)
        if self._com_to_link is None:
            return pos, quat, lin, ang
        com = pos
        pos, quat = pb.multiplyTransforms(com, quat, *self._com_to_link)
        return pos, quat, _point_velocity(lin, ang, com, pos), ang

    def link_state(self, name, velocity=False):
        """World pose (and velocity if asked) of a link's frame."""
        if name in self.lumped:
            parent, xyz, q = self.lumped[name]
            st = self.link_state(parent, velocity=velocity)
            pos, quat = pb.multiplyTransforms(st[0], st[1], xyz, q)
            if velocity:
                return pos, quat, _point_velocity(st[2], st[3], st[0], pos), st[3]
            return pos, quat
        idx = self.link_index[name]
        if idx == -1:
            pos, quat, lin, ang = self.base_state()
            return (pos, quat, lin, ang) if velocity else (pos, quat)
        st = pb.getLinkState(self.body, idx, computeLinkVelocity=int(velocity),
                             computeForwardKinematics=1, physicsClientId=self.client)
        if velocity:
            return st[4], st[5], st[6], st[7]
        return st[4], st[5]

    def reset(self, position, yaw, keep_wheel_angles=False):
        """At ``position`` and ``yaw`` [rad] at rest; every joint at angle 0, or the
        wheels at their angles with ``keep_wheel_angles`` (a teleport, not a reset)."""
        angles = self.wheel_states()[0] if keep_wheel_angles else (0.0, 0.0)
        quat = pb.getQuaternionFromEuler((0.0, 0.0, yaw))
        if self._com_to_link is not None:        # PyBullet places the centre of mass
            position, quat = pb.multiplyTransforms(position, quat, *self._link_to_com)
        pb.resetBasePositionAndOrientation(self.body, position, quat, physicsClientId=self.client)
        pb.resetBaseVelocity(self.body, [0, 0, 0], [0, 0, 0], physicsClientId=self.client)
        for j in self.joint_index.values():
            angle = angles[self.wheels.index(j)] if j in self.wheels else 0.0
            pb.resetJointState(self.body, j, angle, 0.0, physicsClientId=self.client)
        pb.setJointMotorControlArray(self.body, self.wheels, pb.VELOCITY_CONTROL,
                                     forces=[0.0, 0.0], physicsClientId=self.client)
