"""Simulator side of fault injection (apf_explorer.faults.schedule): the windows the
simulator applies itself, at its own simulated time, so they start and end on the exact
physics step.

``Simulation.faults`` is None unless a schedule arrived (sim/node.py sets it from the
latched topic ``faults/schedule``), so a run without faults pays one ``is None`` test per
physics step. With a :class:`SimFaults` set:

- ``scan_loss``: :meth:`scan_lost` tells the node not to publish /scan;
- ``lidar_noise``: the lidar model's noise sd is the window's ``sd`` (else its own);
- ``imu_drift``: the reported yaw drifts at ``rate`` [rad/s] during the window and keeps
  the error reached at its end (the gyro's z reads the drift rate on top, while it lasts);
- ``wheel_slip``: the lateral friction coefficient of the wheel(s) is the window's
  ``friction`` (else the configured ``wheel_friction``), set with changeDynamics only
  when it changes.
"""
import math

from apf_explorer.faults.schedule import SIM_KINDS


def rotate_yaw(quaternion, angle):
    """(x, y, z, w) of the rotation ``angle`` [rad] about the world z, then ``quaternion``."""
    x, y, z, w = quaternion
    s, c = math.sin(angle / 2.0), math.cos(angle / 2.0)
    return (c * x - s * y, c * y + s * x, c * z + s * w, c * w - s * z)


def set_wheel_friction(sim, wheel, friction):
    """Lateral friction coefficient of wheel 0 (left) or 1 (right) of ``sim``'s robot."""
    import pybullet as pb
    pb.changeDynamics(sim.robot.body, sim.robot.wheels[wheel], lateralFriction=friction,
                      physicsClientId=sim.client)


class SimFaults:
    """The simulator's windows of a Schedule, applied to a Simulation."""

    def __init__(self, schedule, base_noise_sd, base_friction):
        self.scan_loss = schedule.of('scan_loss')
        self.noise = schedule.of('lidar_noise')
        self.drift = schedule.of('imu_drift')
        self.slip = schedule.of('wheel_slip')
        self.base_noise_sd = float(base_noise_sd)
        self.base_friction = float(base_friction)
        self.count = len(schedule.of(SIM_KINDS))
        self._friction = [self.base_friction, self.base_friction]   # as last set [left, right]

    # -- queries ---------------------------------------------------------------------
    def scan_lost(self, t):
        return any(f.active(t) for f in self.scan_loss)

    def noise_sd(self, t):
        for f in self.noise:
            if f.active(t):
                return f.options['sd']
        return self.base_noise_sd

    def wheel_friction(self, t):
        """[left, right] lateral friction coefficients at time ``t``."""
        out = [self.base_friction, self.base_friction]
        for f in self.slip:
            if f.active(t):
                wheel = f.options['wheel']
                for i, name in enumerate(('left', 'right')):
                    if wheel in (name, 'both'):
                        out[i] = f.options['friction']
        return out

    def yaw_drift(self, t):
        """(yaw error [rad], drift rate [rad/s]) of the imu_drift windows at ``t``."""
        error, rate = 0.0, 0.0
        for f in self.drift:
            if t >= f.start:
                error += f.options['rate'] * (min(t, f.end) - f.start)
                if f.active(t):
                    rate += f.options['rate']
        return error, rate

    # -- hooks called by the engine -----------------------------------------------------
    def before_step(self, sim):
        """Apply noise and friction for the step about to run at ``sim.time``."""
        t = sim.time
        if self.noise:
            sim.lidar.noise_sd = self.noise_sd(t)
        if self.slip:
            wanted = self.wheel_friction(t)
            for i in (0, 1):
                if wanted[i] != self._friction[i]:
                    set_wheel_friction(sim, i, wanted[i])
                    self._friction[i] = wanted[i]

    def restore(self, sim):
        """Back to the configured noise and friction (the schedule is replaced)."""
        sim.lidar.noise_sd = self.base_noise_sd
        for i in (0, 1):
            if self._friction[i] != self.base_friction:
                set_wheel_friction(sim, i, self.base_friction)
                self._friction[i] = self.base_friction

    def imu(self, t, quaternion, gyro):
        """The IMU reading's orientation and gyro with the yaw drift of time ``t``."""
        if not self.drift:
            return quaternion, gyro
        error, rate = self.yaw_drift(t)
        if error:
            quaternion = rotate_yaw(quaternion, error)
        if rate:
            gyro = gyro.copy()
            gyro[2] += rate
        return quaternion, gyro


def install(sim, faults):
    """Make ``faults`` (a SimFaults, or None) the simulation's, undoing the previous
    schedule's noise and friction first; call it from the thread that steps ``sim``."""
    if sim.faults is not None:
        sim.faults.restore(sim)
    sim.faults = faults if faults is not None and faults.count else None
    return sim.faults
