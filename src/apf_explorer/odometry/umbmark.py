"""UMBmark: measurement and correction of systematic odometry errors.

J. Borenstein and L. Feng, "Measurement and correction of systematic odometry errors in
mobile robots", IEEE Trans. Robotics and Automation 12(5), 1996 (the technical report's
reference 2). rospy-free; the square runs themselves are driven by a separate tool.

Procedure
---------
The robot drives an L x L square n times clockwise (cw) and n times counter-clockwise
(ccw), using its odometry to steer, and stops where its odometry says it started. For
each run the *return position error* is::

    eps_x = x_abs - x_calc,   eps_y = y_abs - y_calc          (paper, eq. 1)

"abs" is the true (ground-truth) position, "calc" the odometry's, both at the end of
the run: error = actual - computed. :func:`return_error` builds it.

Frame and direction conventions (the formulas below depend on them)
--------------------------------------------------------------------
Errors are expressed in the **start frame**: x along the robot's heading at the start,
y to its left (REP 103). Both runs start at the same corner with the same heading and
the first leg goes straight ahead along +x; the ccw run then turns left (its square lies
on the +y side), the cw run turns right (square on the -y side). "Left"/"right" wheel
are as seen by the robot looking forward; a positive angle is counter-clockwise seen
from above.

Error model (first order, as in the paper)
------------------------------------------
* Type A, wheelbase error E_b = b_actual / b_nominal: every nominal 90 deg on-the-spot
  turn is actually 90 deg - alpha in both directions, alpha = (pi/2)(1 - 1/E_b),
  i.e. alpha > 0 means the robot turns too little (b_actual > b_nominal).
* Type B, unequal wheel diameters E_d = D_R / D_L (actual right over actual left, the
  odometry assuming them equal): a nominally straight leg is an arc that turns the
  robot by beta; beta > 0 means it curves to the left (ccw), which is what a larger
  right wheel does. The mean diameter is assumed right (it is not observable here).

Summing the heading errors leg by leg (leg k of 4 starts with heading error k(beta -
alpha) in ccw runs and k(beta + alpha) in cw runs; the half-leg beta/2 terms cancel)::

    eps_ccw = 2 L (beta - alpha) * ( 1, -1)
    eps_cw  = 2 L (beta + alpha) * (-1, -1)

hence, with the start-frame convention above, exactly the paper's relations::

    alpha = (x_cg,cw + x_cg,ccw) / (-4 L)       beta = (x_cg,cw - x_cg,ccw) / (-4 L)

(in radians; the paper prints them in degrees) and, as a consistency check from y::

    alpha = (y_cg,cw - y_cg,ccw) / (-4 L)       beta = (y_cg,cw + y_cg,ccw) / (-4 L)

Correction
----------
::

    E_b = (pi/2) / (pi/2 - alpha)           b_actual = E_b * b_nominal
    R   = (L/2) / sin(beta/2)               signed radius of the curved leg, > 0 left
    E_d = D_R / D_L = (R + b/2) / (R - b/2) (the right wheel is the outer one if R > 0)

For b this module uses the *corrected* wheelbase E_b * b_nominal (the curvature is
produced by the actual wheelbase); the paper writes b. The difference is second order.

The corrected wheel radii keep the mean radius and give the odometry the measured
ratio D_R / D_L = E_d::

    c_R = 2 E_d / (E_d + 1) = 2 / ((1/E_d) + 1)      r_R = c_R * r_nominal
    c_L = 2 / (E_d + 1)                              r_L = c_L * r_nominal

These formulas are first order in alpha and beta; their error grows with the square
of the heading errors (about 10 % of E_b - 1 for a 3 % wheelbase error on a 4 m
square, after which E_max,syst still drops 8-10x; a second round with the corrected
odometry, merged by :func:`combine`, shrinks the remainder again).
``correction(..., exact=True)`` starts from them and fits E_b, E_d by least squares to
the four centre-of-gravity coordinates with :func:`square_return_error`, the same error
model (stop-and-turn square, mean radius right) without the small-angle approximation.

Note on the paper's c_L, c_R: the formulas as usually quoted, c_L = 2/((1/E_d)+1) and
c_R = 2/(E_d+1), are these two with the left/right labels exchanged (their ratio is
c_R/c_L = 1/E_d). Read with E_d = D_R/D_L they are the ratio by which one would scale the
wheel *commands* to make the robot drive straight (omega_R / omega_L = D_L / D_R);
applied to the odometry's diameters they double the diameter error instead of
removing it. The kinematic simulation in test/unit/test_umbmark.py confirms the
assignment used here (E_max,syst falls by more than 5x after correction, and grows
again with the labels exchanged). In this module E_d is always D_R / D_L of the real
robot, and c_L, c_R always multiply the odometry's left and right radius.

Calibration file (read by the odometry node's ``~calibration_file``)
--------------------------------------------------------------------
A YAML mapping; the three factors are required, ``umbmark`` is informational::

    wheelbase_factor: 1.03        # E_b: effective wheelbase = E_b * wheel_separation
    left_radius_factor: 0.998     # c_L: left wheel radius = c_L * wheel_radius
    right_radius_factor: 1.002    # c_R: right wheel radius = c_R * wheel_radius
    umbmark: {side_length: 4.0, runs_cw: 5, runs_ccw: 5, alpha: ..., beta: ...,
              diameter_ratio: ..., e_max_syst_before: ...}
"""
import collections
import math
import os
import tempfile

from apf_explorer.errors import UserError
from apf_explorer.params import ParamError, check_value

CALIBRATION_KEYS = ('wheelbase_factor', 'left_radius_factor', 'right_radius_factor')
# A factor outside this range is a mistake, not a calibration (the original robot's
# worst case, wheels at +-0.15 m against a nominal 0.4 m separation, is E_b = 0.75).
FACTOR_MIN = 0.5
FACTOR_MAX = 2.0


class CalibrationError(UserError):
    """A calibration file is missing or malformed."""


UMBmarkResult = collections.namedtuple('UMBmarkResult', [
    'x_cg_cw', 'y_cg_cw', 'x_cg_ccw', 'y_cg_ccw',   # centres of gravity [m] (eq. 2)
    'r_cg_cw', 'r_cg_ccw',                           # their distances from the origin [m]
    'e_max_syst',                                    # max(r_cg_cw, r_cg_ccw) [m]
])

Correction = collections.namedtuple('Correction', [
    'alpha', 'beta',            # [rad] type A / type B angles from x (the paper's formulas)
    'alpha_y', 'beta_y',        # [rad] the same from y, a consistency check
    'radius',                   # [m] signed radius of the curved legs (inf if straight)
    'wheelbase_factor',         # E_b = b_actual / b_nominal
    'diameter_ratio',           # E_d = D_R / D_L
    'left_radius_factor',       # c_L
    'right_radius_factor',      # c_R
    'method',                   # 'paper' (first order) or 'exact' (fitted model)
    'residual',                 # [m] RMS misfit of the 4 centre-of-gravity coordinates
])                              #     by the exact error model with these E_b, E_d


def return_error(actual_xy, computed_xy, start_yaw=0.0):
    """(eps_x, eps_y) = actual - computed end position, rotated into the start frame.

    ``actual_xy``, ``computed_xy``: (x, y) [m] in any common world frame;
    ``start_yaw`` [rad]: the robot's heading in that frame at the start of the run.
    """
    dx = actual_xy[0] - computed_xy[0]
    dy = actual_xy[1] - computed_xy[1]
    c, s = math.cos(start_yaw), math.sin(start_yaw)
    return c * dx + s * dy, -s * dx + c * dy


def _centre(errors, label):
    errors = [tuple(e) for e in errors]
    if not errors:
        raise ValueError("UMBmark needs at least one %s run" % label)
    for e in errors:
        if len(e) != 2 or not all(math.isfinite(v) for v in e):
            raise ValueError("UMBmark %s error %r: expected (eps_x, eps_y), finite" % (label, e))
    n = float(len(errors))
    return sum(e[0] for e in errors) / n, sum(e[1] for e in errors) / n


def evaluate(errors_cw, errors_ccw):
    """Centres of gravity and E_max,syst of the return errors (paper eqs. 2-5).

    ``errors_cw``, ``errors_ccw``: sequences of (eps_x, eps_y) [m], start frame.
    """
    x_cw, y_cw = _centre(errors_cw, 'cw')
    x_ccw, y_ccw = _centre(errors_ccw, 'ccw')
    r_cw = math.hypot(x_cw, y_cw)
    r_ccw = math.hypot(x_ccw, y_ccw)
    return UMBmarkResult(x_cw, y_cw, x_ccw, y_ccw, r_cw, r_ccw, max(r_cw, r_ccw))


def radius_factors(diameter_ratio):
    """(c_L, c_R) for E_d = D_R / D_L, keeping the mean radius: c_R / c_L = E_d."""
    return 2.0 / (diameter_ratio + 1.0), 2.0 * diameter_ratio / (diameter_ratio + 1.0)


def square_return_error(direction, side_length, wheel_separation, wheelbase_factor,
                        diameter_ratio):
    """Exact return error (start frame) of one noise-free run of the error model.

    The odometry assumes equal wheels and wheelbase ``wheel_separation``; the robot
    steers by it through 4 legs of ``side_length`` and 4 on-the-spot turns of 90 deg
    (left for 'ccw', right for 'cw'), while its real wheelbase is E_b times larger and
    its real wheel radii are c_L, c_R (:func:`radius_factors`) times the nominal one.
    Returns (eps_x, eps_y) = actual - computed, the computed end being the start.
    """
    if direction not in ('cw', 'ccw'):
        raise ValueError("direction must be 'cw' or 'ccw', not %r" % (direction,))
    sign = 1.0 if direction == 'ccw' else -1.0
    c_l, c_r = radius_factors(diameter_ratio)
    b_actual = wheelbase_factor * wheel_separation
    turn = sign * 0.25 * math.pi * wheel_separation   # each wheel's nominal arc in a turn
    x = y = th = 0.0
    for _ in range(4):
        for s_left, s_right in ((side_length, side_length), (-turn, turn)):
            s_left *= c_l
            s_right *= c_r
            d = 0.5 * (s_left + s_right)
            dth = (s_right - s_left) / b_actual
            chord = d if dth == 0.0 else 2.0 * d / dth * math.sin(0.5 * dth)
            x += chord * math.cos(th + 0.5 * dth)
            y += chord * math.sin(th + 0.5 * dth)
            th += dth
    return x, y


def _model_residuals(result, side_length, wheel_separation, e_b, e_d):
    x_cw, y_cw = square_return_error('cw', side_length, wheel_separation, e_b, e_d)
    x_ccw, y_ccw = square_return_error('ccw', side_length, wheel_separation, e_b, e_d)
    return (x_cw - result.x_cg_cw, y_cw - result.y_cg_cw,
            x_ccw - result.x_cg_ccw, y_ccw - result.y_cg_ccw)


def _rms(values):
    return math.sqrt(sum(v * v for v in values) / len(values))


def _fit_exact(result, side_length, wheel_separation, e_b, e_d, iterations=30):
    """Gauss-Newton least squares of (E_b, E_d) on the 4 centre-of-gravity coordinates."""
    h = 1e-7
    for _ in range(iterations):
        r0 = _model_residuals(result, side_length, wheel_separation, e_b, e_d)
        rb = _model_residuals(result, side_length, wheel_separation, e_b + h, e_d)
        rd = _model_residuals(result, side_length, wheel_separation, e_b, e_d + h)
        jb = [(a - b) / h for a, b in zip(rb, r0)]
        jd = [(a - b) / h for a, b in zip(rd, r0)]
        # normal equations, 2 x 2
        a11 = sum(v * v for v in jb)
        a12 = sum(u * v for u, v in zip(jb, jd))
        a22 = sum(v * v for v in jd)
        g1 = sum(u * v for u, v in zip(jb, r0))
        g2 = sum(u * v for u, v in zip(jd, r0))
        det = a11 * a22 - a12 * a12
        if not det > 0.0:
            raise ValueError("UMBmark: the exact fit is degenerate")
        step_b = -(a22 * g1 - a12 * g2) / det
        step_d = -(a11 * g2 - a12 * g1) / det
        e_b += step_b
        e_d += step_d
        if not (FACTOR_MIN < e_b < FACTOR_MAX and FACTOR_MIN < e_d < FACTOR_MAX):
            raise ValueError("UMBmark: the exact fit left the plausible range "
                             "(E_b=%.3f, E_d=%.3f)" % (e_b, e_d))
        if abs(step_b) < 1e-12 and abs(step_d) < 1e-12:
            break
    return e_b, e_d


def correction(result, side_length, wheel_separation, exact=False):
    """Correction factors from an :func:`evaluate` result.

    ``side_length`` L [m] of the square, ``wheel_separation`` b_nominal [m]: the
    wheelbase the odometry used during the runs (for a second iteration, the already
    corrected one; then :func:`combine` the factors).

    ``exact=False``: the paper's first-order formulas (module docstring). Their error
    grows with the square of the heading errors (about 10 % of E_b - 1 for a 3 %
    wheelbase error on a 4 m square); the paper iterates the procedure instead.
    ``exact=True``: start from those values and fit E_b, E_d by least squares to the
    four centre-of-gravity coordinates with :func:`square_return_error`, the same error
    model without the small-angle approximations.

    Raises ValueError when the errors are too large for the model.
    """
    if not side_length > 0.0 or not wheel_separation > 0.0:
        raise ValueError("side_length and wheel_separation must be > 0")
    k = -4.0 * side_length
    alpha = (result.x_cg_cw + result.x_cg_ccw) / k
    beta = (result.x_cg_cw - result.x_cg_ccw) / k
    alpha_y = (result.y_cg_cw - result.y_cg_ccw) / k
    beta_y = (result.y_cg_cw + result.y_cg_ccw) / k
    if not abs(alpha) < math.pi / 4 or not abs(beta) < math.pi / 4:
        raise ValueError("UMBmark: alpha=%.3f rad, beta=%.3f rad are too large for the "
                         "first-order correction" % (alpha, beta))
    e_b = (math.pi / 2.0) / (math.pi / 2.0 - alpha)
    b = e_b * wheel_separation
    if beta == 0.0:
        radius = math.inf
        e_d = 1.0
    else:
        radius = (side_length / 2.0) / math.sin(beta / 2.0)
        if abs(radius) <= b / 2.0:
            raise ValueError("UMBmark: curved-leg radius %.3f m is not larger than half "
                             "the wheelbase" % radius)
        e_d = (radius + b / 2.0) / (radius - b / 2.0)
    method = 'paper'
    if exact:
        e_b, e_d = _fit_exact(result, side_length, wheel_separation, e_b, e_d)
        c_l, c_r = radius_factors(e_d)
        leg_turn = (c_r - c_l) * side_length / (e_b * wheel_separation)
        radius = math.inf if leg_turn == 0.0 else side_length / leg_turn
        method = 'exact'
    c_left, c_right = radius_factors(e_d)
    residual = _rms(_model_residuals(result, side_length, wheel_separation, e_b, e_d))
    return Correction(alpha, beta, alpha_y, beta_y, radius, e_b, e_d, c_left, c_right,
                      method, residual)


def combine(old, new):
    """Factors after applying ``new`` (measured with ``old`` in use) on top of ``old``.

    Both are dicts with CALIBRATION_KEYS; a second UMBmark iteration measures the
    residual error of a robot already corrected by ``old``. The mean radius factor is
    kept at its old value.
    """
    e_b = old['wheelbase_factor'] * new['wheelbase_factor']
    left = old['left_radius_factor'] * new['left_radius_factor']
    right = old['right_radius_factor'] * new['right_radius_factor']
    mean_old = 0.5 * (old['left_radius_factor'] + old['right_radius_factor'])
    scale = mean_old / (0.5 * (left + right))
    return {'wheelbase_factor': e_b, 'left_radius_factor': left * scale,
            'right_radius_factor': right * scale}


def _check_factor(path, key, value):
    try:
        return check_value(key, value, float, minimum=FACTOR_MIN, maximum=FACTOR_MAX)
    except ParamError as err:
        raise CalibrationError("calibration file %s: %s" % (path, err))


def write_calibration_yaml(path, wheelbase_factor, left_radius_factor, right_radius_factor,
                           **umbmark):
    """Write a calibration file (format in the module docstring); atomically.

    Extra keyword arguments (numbers or strings: side_length, alpha, ...) go under the
    informational ``umbmark`` key.
    """
    import yaml
    factors = {}
    for key, value in zip(CALIBRATION_KEYS,
                          (wheelbase_factor, left_radius_factor, right_radius_factor)):
        factors[key] = _check_factor(path, key, value)
    lines = [
        "# apf_explorer odometry calibration (UMBmark, Borenstein & Feng 1996).",
        "# Used by the odometry node as ~calibration_file; see apf_explorer.odometry.umbmark.",
        "wheelbase_factor: %r     # E_b: effective wheelbase = E_b * wheel_separation"
        % factors['wheelbase_factor'],
        "left_radius_factor: %r   # c_L: left wheel radius = c_L * wheel_radius"
        % factors['left_radius_factor'],
        "right_radius_factor: %r  # c_R: right wheel radius = c_R * wheel_radius"
        % factors['right_radius_factor'],
    ]
    text = "\n".join(lines) + "\n"
    if umbmark:
        clean = {k: (float(v) if isinstance(v, (int, float)) and not isinstance(v, bool)
                     else v) for k, v in umbmark.items()}
        text += "# How the factors were measured (informational, [m] and [rad]):\n"
        text += yaml.safe_dump({'umbmark': clean}, default_flow_style=False, sort_keys=True)
    directory = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix='.calibration-', suffix='.yaml', dir=directory)
    try:
        with os.fdopen(fd, 'w') as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def load_calibration_yaml(path):
    """Read a calibration file; return a dict of the three CALIBRATION_KEYS factors.

    Raises CalibrationError (a UserError: one line, exit 2) if the file is missing,
    not YAML, not a mapping, lacks a factor, or a factor is not a number in
    [FACTOR_MIN, FACTOR_MAX].
    """
    import yaml
    try:
        with open(path) as f:
            data = yaml.safe_load(f)
    except OSError as err:
        raise CalibrationError("calibration file %s: cannot read it: %s"
                               % (path, err.strerror or err))
    except yaml.YAMLError as err:
        mark = getattr(err, 'problem_mark', None)
        where = " (line %d)" % (mark.line + 1) if mark is not None else ""
        raise CalibrationError("calibration file %s: not valid YAML%s" % (path, where))
    if not isinstance(data, dict):
        raise CalibrationError("calibration file %s: expected a mapping with keys %s"
                               % (path, ", ".join(CALIBRATION_KEYS)))
    missing = [k for k in CALIBRATION_KEYS if k not in data]
    if missing:
        raise CalibrationError("calibration file %s: missing %s" % (path, ", ".join(missing)))
    return {k: _check_factor(path, k, data[k]) for k in CALIBRATION_KEYS}
