"""Tests of the fast Euler-angle model (seed 000 eqs 8-17) against the mechanics model."""
from pathlib import Path

import numpy as np
import pytest

from ctr_models import _kernels_fast
from ctr_models.fast_model import FastModel, FastModelError, euler_rotation
from ctr_models.mechanics import MechanicsModel
from ctr_models.tubeset import Section, Tube, TubeSet, load_tubeset

# the first, bistable seed-002 tube set (transmissions 100/150/200 mm; see the file)
SEED002 = Path(__file__).resolve().parent / 'data' / 'seed002_bistable_three_tube.yaml'
SEED002_BETA = np.array([-0.100, -0.150, 0.050 - 0.28639])
# Configurations whose tips stay well away from the x axis (theta_2 = 90 deg).
ALPHAS = [np.array([0.0, 2.2, -1.0]), np.array([0.0, 1.0, 2.5]), np.array([0.0, np.pi, 1.6])]


def single_tube(precurvature, curved_length=0.12):
    sections = (Section(0.05, (0.0, 0.0)), Section(curved_length, precurvature))
    return TubeSet('one', (Tube('t', 0.02, 0.015, sections),))


@pytest.fixture(scope='module')
def seed002_tubes():
    return load_tubeset(SEED002)


@pytest.fixture(scope='module')
def mechanics_solutions(seed002_tubes):
    model = MechanicsModel(seed002_tubes)
    return [model.solve(SEED002_BETA, alpha) for alpha in ALPHAS]


def test_fed_mechanics_base_torques_it_matches_the_mechanics_tip(seed002_tubes,
                                                                 mechanics_solutions):
    # The fast model solves the same equations as an initial value problem; the only error
    # is the piecewise-linear closed form, a second-order Taylor step per segment (local
    # error O(h^3), global O(h^2)). The paper reports about 0.1 mm for 16 segments of 10 mm on
    # tube pairs; this robot is more curved (18/m), so the stated tolerance is 0.5 mm at
    # 10 mm (about 0.3 mm measured) and 6 um at 1 mm, and halving h must cut the error ~4x.
    errors = {}
    for segment in (0.01, 0.005, 0.001):
        model = FastModel(seed002_tubes, segment_length=segment)
        errors[segment] = []
        for alpha, mech in zip(ALPHAS, mechanics_solutions, strict=True):
            assert mech.success
            fast = model.evaluate(SEED002_BETA, alpha, mech.base_torques)
            assert fast.success, fast.message
            errors[segment].append(np.linalg.norm(fast.tip_position - mech.tip_position))
            # the tip direction (frame-independent) agrees as well
            assert np.dot(fast.tip_rotation[:, 2], mech.tip_rotation[:, 2]) > 1 - 1e-4
    assert max(errors[0.01]) < 5e-4
    assert max(errors[0.001]) < 6e-6
    for e10, e5 in zip(errors[0.01], errors[0.005], strict=True):
        assert 3.0 < e10 / e5 < 5.0


def test_fast_model_frames_match_mechanics_at_fine_segments(seed002_tubes,
                                                            mechanics_solutions):
    mech = mechanics_solutions[1]
    fast = FastModel(seed002_tubes, segment_length=5e-4).evaluate(
        SEED002_BETA, ALPHAS[1], mech.base_torques)
    assert fast.success, fast.message
    # Same frame convention: R(0) = Rz(theta_13(0)) = tube 1's material frame at s = 0.
    assert np.allclose(fast.rotations[0], mech.rotations[0], atol=1e-14)
    assert np.allclose(fast.tip_rotation, mech.tip_rotation, atol=2e-5)
    assert np.allclose(fast.tip_material_rotation, mech.tip_material_rotation, atol=2e-5)
    # Eq (14) seeds u_iz(0) from the torques; integrating forward, each tube's torsion then
    # meets the mechanics model's distal condition u_iz(end) = 0 without having imposed it.
    assert np.allclose(fast.torsion[:, 0], mech.shooting_variables, atol=1e-14)
    for i in range(3):
        last = fast.torsion[i][~np.isnan(fast.torsion[i])][-1]
        assert abs(last) < 1e-5
        assert np.nanmax(np.abs(fast.torsion[i])) > 0.1      # while it did twist on the way


def test_second_derivative_of_linear_model_is_derivative_along_the_flow():
    # b of eq (15) must equal d/ds of a = f(y) along the solution: compare with a central
    # difference of f along f at a random state of a three-tube interval.
    rng = np.random.default_rng(7)
    n = 3
    y = np.concatenate([rng.uniform(-0.5, 0.5, 2), rng.uniform(-0.1, 0.1, 3), [0.3],
                        rng.uniform(-3, 3, n), rng.uniform(-np.pi, np.pi, n)])
    ux, uy = rng.uniform(-10, 10, n), rng.uniform(-10, 10, n)
    kb = np.array([0.05, 0.04, 0.01])
    ratio = kb / np.array([0.035, 0.03, 0.008])
    d1, d2 = np.empty(y.size), np.empty(y.size)
    _kernels_fast._derivatives(y, ux, uy, kb, ratio, 1.0, n, d1, d2)
    eps = 1e-6
    plus, minus, scratch = np.empty(y.size), np.empty(y.size), np.empty(y.size)
    _kernels_fast._derivatives(y + eps * d1, ux, uy, kb, ratio, 1.0, n, plus, scratch)
    _kernels_fast._derivatives(y - eps * d1, ux, uy, kb, ratio, 1.0, n, minus, scratch)
    numeric = (plus - minus) / (2 * eps)
    assert np.allclose(d2, numeric, rtol=1e-6, atol=1e-6)
    # and eq (10): position rates are the third column of R = Rx Ry Rz (eq 8)
    assert np.allclose(d1[2:5], euler_rotation(y[0], y[1], 0.0)[:, 2], atol=1e-15)


def test_single_tube_converges_to_the_exact_arc():
    tubes = single_tube((6.0, 0.0))                   # bends in the y-z plane
    alpha = 0.4
    exact_local = np.array([0.0, -(1 - np.cos(6 * 0.12)) / 6, np.sin(6 * 0.12) / 6])
    c, s = np.cos(alpha), np.sin(alpha)
    exact = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ exact_local
    errors = []
    for segment in (0.02, 0.01):
        fast = FastModel(tubes, segment_length=segment).evaluate([-0.05], [alpha], [0.0])
        assert fast.success, fast.message
        errors.append(np.linalg.norm(fast.tip_position - exact))
    assert errors[1] < 1e-4
    assert 3.0 < errors[0] / errors[1] < 5.0          # second order in the segment length


def test_base_torque_sign_convention_is_eq_17_for_a_pair():
    tubes = TubeSet('pair', (
        Tube('outer', 0.03, 0.02, (Section(0.10, (0, 0)), Section(0.1, (0.0, 5.0)))),
        Tube('inner', 0.03, 0.025, (Section(0.20, (0, 0)), Section(0.1, (0.0, 5.0))))))
    torque, angle = 0.004, 1.2
    fast = FastModel(tubes).evaluate([-0.10, -0.20], [0.0, angle], [torque, -torque])
    assert fast.success, fast.message
    # eq (17): theta_13(0) = Torque l_1 / k_1z, theta_23(0) = Angle - Torque l_2 / k_2z
    assert fast.theta3[0, 0] == pytest.approx(torque * 0.10 / 0.02, rel=1e-14)
    assert fast.theta3[1, 0] == pytest.approx(angle - torque * 0.20 / 0.025, rel=1e-14)
    # eq (14): u_iz(0) = Torque / k_iz
    assert np.allclose(fast.torsion[:, 0], [torque / 0.02, -torque / 0.025], rtol=1e-14)


def test_theta2_singularity_is_reported_not_returned():
    # A 120 deg arc bending towards +x passes theta_2 = 90 deg: eq (11) is singular there.
    tubes = single_tube((0.0, 10.0), curved_length=2.0 * np.pi / 3 / 10.0)
    fast = FastModel(tubes).evaluate([-0.05], [0.0], [0.0])
    assert not fast.success and fast.singular
    assert 'singular' in fast.message and 'theta_2' in fast.message
    assert np.all(np.isnan(fast.tip_position)) and np.all(np.isnan(fast.tip_rotation))
    assert abs(np.degrees(fast.euler_angles[-1, 1])) > 85.0
    # The same arc turned to bend towards y never approaches theta_2 = 90 deg.
    turned = FastModel(tubes).evaluate([-0.05], [np.pi / 2], [0.0])
    assert turned.success, turned.message
    # A 60 deg arc towards +x is fine too.
    short = FastModel(single_tube((0.0, 10.0), curved_length=np.pi / 3 / 10.0))
    assert short.evaluate([-0.05], [0.0], [0.0]).success


def test_euler_rotation_is_rx_ry_rz():
    angles = (0.3, -0.7, 1.9)
    c = [np.cos(a) for a in angles]
    s = [np.sin(a) for a in angles]
    rx = np.array([[1, 0, 0], [0, c[0], -s[0]], [0, s[0], c[0]]])
    ry = np.array([[c[1], 0, s[1]], [0, 1, 0], [-s[1], 0, c[1]]])
    rz = np.array([[c[2], -s[2], 0], [s[2], c[2], 0], [0, 0, 1]])
    assert np.allclose(euler_rotation(*angles), rx @ ry @ rz, atol=1e-15)
    batch = euler_rotation(np.array([0.3, 0.0]), np.array([-0.7, 0.0]), np.array([1.9, 0.0]))
    assert batch.shape == (2, 3, 3) and np.allclose(batch[1], np.eye(3))


@pytest.mark.parametrize('kwargs, field', [
    ({'beta': [-0.1, -0.15], 'alpha': [0, 0, 0], 'base_torques': [0, 0, 0]}, 'beta'),
    ({'beta': [-0.1, 0.2, -0.2], 'alpha': [0, 0, 0], 'base_torques': [0, 0, 0]}, 'beta[1]'),
    ({'beta': [-0.1, -0.15, -0.2], 'alpha': [0, 0, 0], 'base_torques': [0, np.nan, 0]},
     'base_torques[1]'),
    ({'beta': [-0.1, -0.15, -0.2], 'alpha': [0, 0], 'base_torques': [0, 0, 0]}, 'alpha'),
])
def test_invalid_input_names_the_field(seed002_tubes, kwargs, field):
    with pytest.raises(FastModelError) as error:
        FastModel(seed002_tubes).evaluate(**kwargs)
    assert str(error.value).startswith(field)


def test_invalid_settings_name_the_field(seed002_tubes):
    with pytest.raises(FastModelError, match='^segment_length'):
        FastModel(seed002_tubes, segment_length=-0.01)
    with pytest.raises(FastModelError, match='^singularity_margin'):
        FastModel(seed002_tubes, singularity_margin=2.0)
