"""The robot in PyBullet: loading, wheel actuation, link states (the URDF rendered by
:func:`apf_explorer.robotgeometry.render_xacro`, re-exported here).

The URDF comes from urdf/robot.urdf.xacro rendered with the *true* wheel geometry (which
may differ from the nominal one on purpose, to reproduce systematic odometry errors,
report ch. 4). Links without an <inertial> (robot_footprint, camera_link_optical, imu)
would get PyBullet's default of 1 kg; PyBullet is given them with a massless-like
<inertial> (with_frameless_inertials) so the robot weighs its 9 kg.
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


class PyBulletRobot:
    """A URDF robot in a PyBullet client, wheels under torque control.

    wheel_friction: lateral friction of the driven wheels; every other link (casters,
    chassis) is frictionless so the casters are passive, as swivel casters are.
    casters, caster_stiffness [N/m], caster_damping [N s/m]: soft caster contacts.
    """

    def __init__(self, client, urdf_text, position, yaw, wheel_friction=1.0,
                 casters=("front_caster", "back_caster"), caster_stiffness=2e4,
                 caster_damping=500.0):
        self.client = client
        fd, self._urdf_path = tempfile.mkstemp(prefix="apf_robot_", suffix=".urdf")
        with os.fdopen(fd, "w") as fh:
            fh.write(with_frameless_inertials(urdf_text))
        flags = pb.URDF_USE_INERTIA_FROM_FILE | pb.URDF_USE_IMPLICIT_CYLINDER
        quat = pb.getQuaternionFromEuler((0.0, 0.0, yaw))
        self.body = pb.loadURDF(self._urdf_path, position, quat, flags=flags,
                                physicsClientId=client)
        os.unlink(self._urdf_path)
        self.link_index = {"robot_footprint": -1}
        self.joint_index = {}
        for j in range(pb.getNumJoints(self.body, physicsClientId=client)):
            info = pb.getJointInfo(self.body, j, physicsClientId=client)
            self.joint_index[info[1].decode()] = j
            self.link_index[info[12].decode()] = j
        missing = [n for n in WHEEL_JOINTS if n not in self.joint_index]
        if missing:
            raise ValueError("robot description lacks joints %s" % ", ".join(missing))
        self.wheels = [self.joint_index[n] for n in WHEEL_JOINTS]
        for link in range(-1, pb.getNumJoints(self.body, physicsClientId=client)):
            mass = pb.getDynamicsInfo(self.body, link, physicsClientId=client)[0]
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
        """(position, quaternion xyzw, linear velocity world, angular velocity world)."""
        pos, quat = pb.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
        lin, ang = pb.getBaseVelocity(self.body, physicsClientId=self.client)
        return pos, quat, lin, ang

    def link_state(self, name, velocity=False):
        """World pose (and velocity if asked) of a link's frame."""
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
        pb.resetBasePositionAndOrientation(self.body, position, quat, physicsClientId=self.client)
        pb.resetBaseVelocity(self.body, [0, 0, 0], [0, 0, 0], physicsClientId=self.client)
        for j in self.joint_index.values():
            angle = angles[self.wheels.index(j)] if j in self.wheels else 0.0
            pb.resetJointState(self.body, j, angle, 0.0, physicsClientId=self.client)
        pb.setJointMotorControlArray(self.body, self.wheels, pb.VELOCITY_CONTROL,
                                     forces=[0.0, 0.0], physicsClientId=self.client)
