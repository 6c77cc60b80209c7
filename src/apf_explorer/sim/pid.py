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

    def torque_pair(self, ref_left, ref_right, meas_left, meas_right, dt):
        """:meth:`torque` for two joints in plain floats: (tau_left, tau_right) [N m].

        The same maths without numpy, which costs more than the arithmetic on arrays of
        two (about 9 us against 2 us a call; the simulator calls it every 1 ms step).
        """
        if len(self.integral) != 2:
            raise ValueError("torque_pair needs a PID for 2 joints")
        p, i, lim = self.p, self.i, self.torque_limit
        scale = self.inertia / (self.inertia + p * dt + self.d)
        integral = self.integral
        e0, e1 = ref_left - meas_left, ref_right - meas_right
        a0, a1 = integral[0] + e0 * dt, integral[1] + e1 * dt
        if i > 0:
            bound = self.i_clamp / i
            a0 = -bound if a0 < -bound else (bound if a0 > bound else a0)
            a1 = -bound if a1 < -bound else (bound if a1 > bound else a1)
        integral[0], integral[1] = a0, a1
        t0, t1 = scale * (p * e0 + i * a0), scale * (p * e1 + i * a1)
        return (-lim if t0 < -lim else (lim if t0 > lim else t0),
                -lim if t1 < -lim else (lim if t1 > lim else t1))
