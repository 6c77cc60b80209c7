"""UMBmark (Borenstein & Feng 1996): return-error statistics and the correction.

The known-answer tests drive a small kinematic robot around the square: the robot
steers by its odometry model (nominal geometry), while its real wheels have another
wheelbase and unequal diameters, and slip a little at random. Bounds, and where they
come from:
- PAPER_FACTOR_TOL 1 %, PAPER_DEVIATION_TOL 30 %: the paper's formulas are first order
  in alpha and beta; with the errors used here (alpha up to 4 deg, beta up to 3 deg per
  leg, heading errors up to 3 (alpha + beta) on the last leg) the neglected terms are
  10-25 % of (E_b - 1) and (E_d - 1), i.e. well under 1 % of the factors themselves.
- EXACT_DEVIATION_TOL 3 %: the exact fit only suffers from the random slip (5e-5 of
  each wheel's travel per manoeuvre, averaged over 5 + 5 runs).
- REDUCTION 5 (paper) and 50 (exact): the paper reports a 10- to 20-fold reduction of
  E_max,syst on real robots; the first-order remainder here leaves 8-10x.
"""
import math

import numpy as np
import pytest

from apf_explorer.errors import UserError
from apf_explorer.odometry import umbmark

PAPER_FACTOR_TOL = 0.01
PAPER_DEVIATION_TOL = 0.30
EXACT_DEVIATION_TOL = 0.03
REDUCTION = 5.0
EXACT_REDUCTION = 50.0
SLIP = 5e-5

L = 4.0          # [m] the paper's 4 x 4 m square
R_NOM = 0.1      # [m] nominal wheel radius (URDF)
B_NOM = 0.4      # [m] nominal wheelbase (URDF)


def arc(pose, s_left, s_right, b):
    """Exact pose after the wheels roll s_left, s_right [m] at a constant ratio."""
    x, y, th = pose
    d = 0.5 * (s_left + s_right)
    dth = (s_right - s_left) / b
    if abs(dth) < 1e-12:
        return x + d * math.cos(th), y + d * math.sin(th), th
    chord = 2.0 * d / dth * math.sin(0.5 * dth)
    return (x + chord * math.cos(th + 0.5 * dth), y + chord * math.sin(th + 0.5 * dth),
            th + dth)


def drive_square(direction, actual, model, rng=None, noise=0.0, start=(0.0, 0.0, 0.0)):
    """One UMBmark run; returns (eps_x, eps_y) in the start frame.

    ``actual``, ``model``: dicts r_left, r_right [m], b [m]. The robot turns its wheels
    so that its *model* drives 4 legs of L and 4 on-the-spot turns of 90 deg (left for
    'ccw', right for 'cw'); the real pose follows the *actual* geometry. ``noise`` is a
    relative, per-wheel, per-manoeuvre random slip (non-systematic, unseen by the odometry).
    """
    sign = 1.0 if direction == 'ccw' else -1.0
    true_pose, odo_pose = start, start

    def move(arc_left, arc_right):
        nonlocal true_pose, odo_pose
        # wheel angles [rad] the robot turns to make its model move these arcs
        phi_l = arc_left / model['r_left']
        phi_r = arc_right / model['r_right']
        odo_pose = arc(odo_pose, phi_l * model['r_left'], phi_r * model['r_right'],
                       model['b'])
        slip_l = slip_r = 1.0
        if rng is not None and noise:      # what the encoders do not see
            slip_l += noise * rng.standard_normal()
            slip_r += noise * rng.standard_normal()
        true_pose = arc(true_pose, phi_l * actual['r_left'] * slip_l,
                        phi_r * actual['r_right'] * slip_r, actual['b'])

    for _ in range(4):
        move(L, L)
        half_turn = 0.5 * math.pi / 2.0 * model['b']        # arc of each wheel for 90 deg
        move(-sign * half_turn, sign * half_turn)
    return umbmark.return_error(true_pose[:2], odo_pose[:2], start[2])


def run_benchmark(actual, model, n=5, noise=SLIP, seed=1, start=(0.0, 0.0, 0.0)):
    rng = np.random.default_rng(seed)
    cw = [drive_square('cw', actual, model, rng, noise, start) for _ in range(n)]
    ccw = [drive_square('ccw', actual, model, rng, noise, start) for _ in range(n)]
    return umbmark.evaluate(cw, ccw)


def robot(e_b, e_d):
    """Actual geometry with wheelbase factor e_b and D_R / D_L = e_d, mean radius R_NOM."""
    return {'r_left': 2.0 * R_NOM / (e_d + 1.0), 'r_right': 2.0 * R_NOM * e_d / (e_d + 1.0),
            'b': e_b * B_NOM}


NOMINAL = {'r_left': R_NOM, 'r_right': R_NOM, 'b': B_NOM}


def corrected_model(corr):
    return {'r_left': corr.left_radius_factor * R_NOM,
            'r_right': corr.right_radius_factor * R_NOM,
            'b': corr.wheelbase_factor * B_NOM}


def test_statistics_known_answer():
    cw = [(-0.2, -0.2), (-0.4, -0.2)]
    ccw = [(0.1, -0.1), (0.1, -0.1)]
    r = umbmark.evaluate(cw, ccw)
    assert (r.x_cg_cw, r.y_cg_cw) == pytest.approx((-0.3, -0.2))
    assert (r.x_cg_ccw, r.y_cg_ccw) == pytest.approx((0.1, -0.1))
    assert r.r_cg_cw == pytest.approx(math.hypot(0.3, 0.2))
    assert r.r_cg_ccw == pytest.approx(math.hypot(0.1, 0.1))
    assert r.e_max_syst == pytest.approx(r.r_cg_cw)
    c = umbmark.correction(r, 4.0, 0.4)
    assert c.alpha == pytest.approx((-0.3 + 0.1) / -16.0)
    assert c.beta == pytest.approx((-0.3 - 0.1) / -16.0)
    e_b = (math.pi / 2) / (math.pi / 2 - c.alpha)
    radius = 2.0 / math.sin(c.beta / 2)
    e_d = (radius + e_b * 0.2) / (radius - e_b * 0.2)
    assert c.wheelbase_factor == pytest.approx(e_b)
    assert c.radius == pytest.approx(radius)
    assert c.diameter_ratio == pytest.approx(e_d)
    assert c.right_radius_factor == pytest.approx(2 / ((1 / e_d) + 1))
    assert c.left_radius_factor == pytest.approx(2 / (e_d + 1))


def test_return_error_is_actual_minus_computed_in_the_start_frame():
    assert umbmark.return_error((1.0, 2.0), (0.5, 2.5)) == pytest.approx((0.5, -0.5))
    # a start heading of +90 deg: world +x is the start frame's -y
    assert umbmark.return_error((1.0, 0.0), (0.0, 0.0), math.pi / 2) == pytest.approx((0.0, -1.0))


def test_perfect_robot_has_no_error():
    r = run_benchmark(NOMINAL, NOMINAL, noise=0.0)
    assert r.e_max_syst < 1e-12
    c = umbmark.correction(r, L, B_NOM)
    assert c.wheelbase_factor == pytest.approx(1.0) and c.diameter_ratio == pytest.approx(1.0)


def test_signs_wheelbase_error_alone():
    r = run_benchmark(robot(1.03, 1.0), NOMINAL, noise=0.0)
    c = umbmark.correction(r, L, B_NOM)
    assert c.alpha > 0.0                   # wider real wheelbase: the robot under-turns
    assert abs(c.beta) < 0.02 * c.alpha
    assert c.wheelbase_factor > 1.0 and c.diameter_ratio == pytest.approx(1.0, abs=1e-3)


def test_signs_diameter_error_alone():
    r = run_benchmark(robot(1.0, 1.004), NOMINAL, noise=0.0)
    c = umbmark.correction(r, L, B_NOM)
    assert c.beta > 0.0                    # bigger right wheel: legs curve left
    assert abs(c.alpha) < 0.1 * c.beta       # second-order crosstalk only
    assert c.diameter_ratio > 1.0
    assert c.right_radius_factor > 1.0 > c.left_radius_factor


CASES = [
    (1.03, 1.004, (0.0, 0.0, 0.0)),
    (0.97, 0.995, (2.0, -1.0, 2.5)),      # narrower wheelbase, bigger left wheel, any pose
    (1.05, 1.002, (0.0, 0.0, -1.0)),
]


@pytest.mark.parametrize('e_b,e_d,start', CASES)
def test_paper_formulas_recover_known_factors_and_remove_the_error(e_b, e_d, start):
    actual = robot(e_b, e_d)
    before = run_benchmark(actual, NOMINAL, start=start)
    corr = umbmark.correction(before, L, B_NOM)
    assert corr.method == 'paper'
    assert corr.wheelbase_factor == pytest.approx(e_b, rel=PAPER_FACTOR_TOL)
    assert corr.diameter_ratio == pytest.approx(e_d, rel=PAPER_FACTOR_TOL)
    assert corr.wheelbase_factor - 1.0 == pytest.approx(e_b - 1.0, rel=PAPER_DEVIATION_TOL)
    assert corr.diameter_ratio - 1.0 == pytest.approx(e_d - 1.0, rel=PAPER_DEVIATION_TOL)
    # the y relations agree in sign (their size differs by the second-order terms)
    assert corr.alpha_y * corr.alpha > 0.0 and corr.beta_y * corr.beta > 0.0
    # mean radius kept
    assert 0.5 * (corr.left_radius_factor + corr.right_radius_factor) == pytest.approx(1.0)

    after = run_benchmark(actual, corrected_model(corr), seed=2, start=start)
    assert after.e_max_syst * REDUCTION < before.e_max_syst

    # The c_L / c_R formulas with the labels as usually quoted from the paper
    # (c_L = 2/((1/E_d)+1), c_R = 2/(E_d+1)) applied to the odometry make the
    # diameter part of the error worse: this pins down which wheel is which.
    swapped = corrected_model(corr)
    swapped['r_left'], swapped['r_right'] = swapped['r_right'], swapped['r_left']
    worse = run_benchmark(actual, swapped, seed=2, start=start)
    assert worse.e_max_syst > 3.0 * after.e_max_syst


@pytest.mark.parametrize('e_b,e_d,start', CASES + [(1.05, 1.01, (0.0, 0.0, 0.0)),
                                                   (0.8, 1.0, (0.0, 0.0, 0.0))])
def test_exact_fit_recovers_known_factors(e_b, e_d, start):
    actual = robot(e_b, e_d)
    before = run_benchmark(actual, NOMINAL, start=start)
    corr = umbmark.correction(before, L, B_NOM, exact=True)
    assert corr.method == 'exact'
    assert corr.wheelbase_factor - 1.0 == pytest.approx(e_b - 1.0, rel=EXACT_DEVIATION_TOL)
    if e_d != 1.0:
        assert corr.diameter_ratio - 1.0 == pytest.approx(e_d - 1.0, rel=EXACT_DEVIATION_TOL)
    assert corr.residual < 0.01 * before.e_max_syst
    paper = umbmark.correction(before, L, B_NOM)
    assert corr.residual < paper.residual
    after = run_benchmark(actual, corrected_model(corr), seed=2, start=start)
    assert after.e_max_syst * EXACT_REDUCTION < before.e_max_syst


def test_exact_model_matches_the_first_order_formulas_for_small_errors():
    alpha, beta = 1e-4, -2e-4
    e_b = (math.pi / 2) / (math.pi / 2 - alpha)
    # a leg turning by beta: (c_R - c_L) L / (E_b b) = beta
    q = beta * e_b * B_NOM / (2 * L)          # (E_d - 1) / (E_d + 1)
    e_d = (1 + q) / (1 - q)
    x_cw, y_cw = umbmark.square_return_error('cw', L, B_NOM, e_b, e_d)
    x_ccw, y_ccw = umbmark.square_return_error('ccw', L, B_NOM, e_b, e_d)
    assert (x_ccw, y_ccw) == pytest.approx((2 * L * (beta - alpha), -2 * L * (beta - alpha)),
                                           rel=1e-3)
    assert (x_cw, y_cw) == pytest.approx((-2 * L * (alpha + beta), -2 * L * (alpha + beta)),
                                         rel=1e-3)


def test_second_iteration_combines_factors():
    actual = robot(1.05, 1.004)
    first = umbmark.correction(run_benchmark(actual, NOMINAL, noise=0.0), L, B_NOM)
    old = {'wheelbase_factor': first.wheelbase_factor,
           'left_radius_factor': first.left_radius_factor,
           'right_radius_factor': first.right_radius_factor}
    model = corrected_model(first)
    second = umbmark.correction(run_benchmark(actual, model, noise=0.0), L, model['b'])
    both = umbmark.combine(old, {'wheelbase_factor': second.wheelbase_factor,
                                 'left_radius_factor': second.left_radius_factor,
                                 'right_radius_factor': second.right_radius_factor})
    assert both['wheelbase_factor'] == pytest.approx(1.05, rel=1e-3)
    ratio = both['right_radius_factor'] / both['left_radius_factor']
    assert ratio - 1.0 == pytest.approx(0.004, rel=0.02)


def test_bad_inputs():
    with pytest.raises(ValueError):
        umbmark.evaluate([], [(0.0, 0.0)])
    with pytest.raises(ValueError):
        umbmark.evaluate([(0.0, float('nan'))], [(0.0, 0.0)])
    with pytest.raises(ValueError):        # errors far beyond a first-order model
        umbmark.correction(umbmark.evaluate([(-20.0, 0.0)], [(-20.0, 0.0)]), 4.0, 0.4)


# -- calibration files ---------------------------------------------------------------------

def test_calibration_yaml_round_trip(tmp_path):
    path = str(tmp_path / 'odometry_calibration.yaml')
    umbmark.write_calibration_yaml(path, 1.03, 0.998, 1.002, side_length=4.0, runs_cw=5,
                                   alpha=0.04, note='test')
    text = open(path).read()
    assert text.startswith('#') and 'umbmark:' in text
    assert umbmark.load_calibration_yaml(path) == {
        'wheelbase_factor': 1.03, 'left_radius_factor': 0.998, 'right_radius_factor': 1.002}
    import yaml
    assert yaml.safe_load(text)['umbmark']['side_length'] == 4.0


@pytest.mark.parametrize('content,fragment', [
    ('wheelbase_factor: [1.0\n', 'not valid YAML'),
    ('- 1.0\n- 2.0\n', 'expected a mapping'),
    ('wheelbase_factor: 1.0\nleft_radius_factor: 1.0\n', 'missing right_radius_factor'),
    ('wheelbase_factor: abc\nleft_radius_factor: 1.0\nright_radius_factor: 1.0\n',
     'wheelbase_factor'),
    ('wheelbase_factor: 1.0\nleft_radius_factor: -1.0\nright_radius_factor: 1.0\n',
     'left_radius_factor'),
    ('', 'expected a mapping'),
])
def test_malformed_calibration_files(tmp_path, content, fragment):
    path = tmp_path / 'bad.yaml'
    path.write_text(content)
    with pytest.raises(umbmark.CalibrationError) as err:
        umbmark.load_calibration_yaml(str(path))
    assert fragment in str(err.value) and '\n' not in str(err.value)
    assert isinstance(err.value, UserError)


def test_missing_calibration_file(tmp_path):
    with pytest.raises(umbmark.CalibrationError) as err:
        umbmark.load_calibration_yaml(str(tmp_path / 'nope.yaml'))
    assert 'nope.yaml' in str(err.value) and 'cannot read' in str(err.value)


def test_writer_refuses_nonsense_factors(tmp_path):
    with pytest.raises(umbmark.CalibrationError):
        umbmark.write_calibration_yaml(str(tmp_path / 'x.yaml'), 0.0, 1.0, 1.0)
    assert not (tmp_path / 'x.yaml').exists()
