"""Wheel velocity PID producing a joint torque (the original's ros_control set-up, ch. 6.2.1).

The original commanded each wheel through a velocity PID (P 100, I 0.01, D 10, from the
Gazebo ros_control tutorial). Discretised explicitly at a 1 ms physics step, those gains
are unstable on a 0.05 kg m^2 wheel: the P term alone has a loop gain P*dt/J of about 2,
and a finite-difference D term reacts one step late to an acceleration it causes, with a
gain D/J of about 200. We therefore use the *stable PID* form (after Tan, Liu and Turk,
"Stable Proportional-Derivative Controllers", IEEE CG&A 2011): the P and D terms act on
the velocity at the *end* of the step, predicted from the joint's effective inertia J,

    tau = P e(k+1) + I sum(e) dt + D de/dt(k+1),   e(k+1) = e(k) - dt tau / J,
    de/dt(k+1) = -tau / J  (derivative on the measurement, no kick on setpoint steps)

which solves to tau = J (P e + I E) / (J + P dt + D). In continuous time this is exactly
the PID's closed loop, (J + D) w' = P e + I E: D behaves as the added inertia it is, the
time constant is (J + D) / P (about 0.1 s with the original gains), and the discrete loop
is stable for any gains. The torque is clamped to the motor's limit, and the integral is
clamped (anti-windup).
"""
import numpy as np


class WheelPID:
    """Velocity PID for N joints at once (arrays of length N).

    p, i, d: gains [N m / (rad/s)], [N m / rad], [N m s / (rad/s)]
    effective_inertia: J seen by each wheel [kg m^2]
    torque_limit: |tau| bound [N m]
    i_clamp: bound on the integral term's torque [N m]
    """

    def __init__(self, p, i, d, effective_inertia, torque_limit, i_clamp, n=2):
        if effective_inertia <= 0 or torque_limit <= 0 or min(p, i, d) < 0 or i_clamp < 0:
            raise ValueError("PID gains must be >= 0, inertia and torque limit > 0")
        self.p, self.i, self.d = float(p), float(i), float(d)
        self.inertia = float(effective_inertia)
        self.torque_limit = float(torque_limit)
        self.i_clamp = float(i_clamp)
        self.integral = np.zeros(n)

    def reset(self):
        self.integral[:] = 0.0

    def torque(self, reference, measured, dt):
        """Torques [N m] driving ``measured`` [rad/s] toward ``reference`` over a step ``dt`` [s]."""
        error = np.asarray(reference, dtype=float) - np.asarray(measured, dtype=float)
        self.integral += error * dt
        if self.i > 0:
            bound = self.i_clamp / self.i
            np.clip(self.integral, -bound, bound, out=self.integral)
        scale = self.inertia / (self.inertia + self.p * dt + self.d)
        tau = scale * (self.p * error + self.i * self.integral)
        return np.clip(tau, -self.torque_limit, self.torque_limit)
