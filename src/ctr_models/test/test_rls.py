"""Tests of recursive least squares (seed 002, eqs 4-7) and the model estimator."""
import numpy as np
import pytest
from test_fourier import random_model

from ctr_models.fourier import design_matrix
from ctr_models.rls import FourierModelEstimator, RecursiveLeastSquares, RLSInputError

P = 125


def regressors(count, seed=0):
    """Fourier regressors phi(v) of random seed-002 variables (the estimator's real input)."""
    rng = np.random.default_rng(seed)
    v = np.column_stack([rng.uniform(-np.pi, np.pi, count), rng.uniform(-np.pi, np.pi, count),
                         rng.uniform(0.0, 0.08639, count)])
    return design_matrix(v, 2, [1.0, 1.0, 2 * np.pi / 0.17278])


def batch_solution(phis, ys, kappa, sigma, c0):
    """Closed-form minimizer of eq 4 plus the prior of M_0 = sigma I.

    sum_i kappa^(k-i) |c^T phi_i - y_i|^2 + kappa^k |c - c0|^2 / sigma
    """
    k = len(phis)
    weights = kappa ** (k - 1 - np.arange(k))
    prior = kappa ** k / sigma
    normal = (phis.T * weights) @ phis + prior * np.eye(phis.shape[1])
    rhs = (phis.T * weights) @ ys + prior * c0.T
    return np.linalg.solve(normal, rhs).T


@pytest.mark.parametrize('kappa', [1.0, 0.99])
def test_equals_batch_weighted_least_squares(kappa):
    rng = np.random.default_rng(1)
    phis = regressors(400, seed=2)
    truth = rng.standard_normal((3, P)) * 0.01
    ys = phis @ truth.T + 1e-4 * rng.standard_normal((400, 3))
    c0 = truth + 0.003 * rng.standard_normal((3, P))
    rls = RecursiveLeastSquares(c0, sigma=0.1, forgetting=kappa, trace_limit=1e9)
    for phi, y in zip(phis, ys, strict=True):
        assert rls.update(phi, y)
    expected = batch_solution(phis, ys, kappa, 0.1, c0)
    np.testing.assert_allclose(rls.coefficients, expected, atol=1e-9 * np.abs(expected).max())
    # and M is the inverse of the weighted information matrix
    weights = kappa ** (399 - np.arange(400))
    information = (phis.T * weights) @ phis + kappa ** 400 / 0.1 * np.eye(P)
    np.testing.assert_allclose(rls.covariance @ information, np.eye(P), atol=1e-7)
    assert rls.stats.updates == 400 and rls.stats.trace_clamps == 0


def test_exact_recovery_from_noise_free_data():
    rng = np.random.default_rng(3)
    truth = rng.standard_normal((3, P)) * 0.02
    phis = regressors(10 * P, seed=4)
    # sigma large: the prior term |c - c0|^2 / sigma is negligible (bias ~ |c| / sigma)
    rls = RecursiveLeastSquares(np.zeros((3, P)), sigma=1e9)
    for phi in phis:
        rls.update(phi, truth @ phi)
    np.testing.assert_allclose(rls.coefficients, truth, atol=1e-9)
    fresh = regressors(50, seed=5)
    np.testing.assert_allclose(fresh @ rls.coefficients.T, fresh @ truth.T, atol=1e-9)


def test_forgetting_tracks_a_step_change():
    rng = np.random.default_rng(6)
    before = rng.standard_normal((3, P)) * 0.01
    after = before.copy()
    after[:, 0] += 0.005           # a 5 mm offset appears (e.g. a tool is inserted)
    phis = regressors(4000, seed=7)
    trackers = {kappa: RecursiveLeastSquares(before, sigma=0.1, forgetting=kappa)
                for kappa in (1.0, 0.995)}
    for k, phi in enumerate(phis):
        truth = before if k < 1000 else after
        for rls in trackers.values():
            rls.update(phi, truth @ phi)
    probe = regressors(200, seed=8)
    error = {kappa: np.abs(probe @ (rls.coefficients - after).T).max()
             for kappa, rls in trackers.items()}
    assert error[0.995] < 1e-5                # converged to the new model within 0.01 mm
    assert error[1.0] > 1e-3                  # equal weighting still remembers the old one
    assert trackers[0.995].stats.trace_clamps == 0   # the wind-up guard stayed out of the way


def test_covariance_stays_symmetric_and_bounded_without_excitation():
    phi = regressors(1, seed=9)[0]           # the robot holds still: one regressor repeated
    c0 = np.zeros((3, P))
    guarded = RecursiveLeastSquares(c0, sigma=0.1, forgetting=0.95)
    unguarded = RecursiveLeastSquares(c0, sigma=0.1, forgetting=0.95, trace_limit=1e300)
    limit = 100 * 0.1 * P
    for _ in range(500):
        guarded.update(phi, np.zeros(3))
        unguarded.update(phi, np.zeros(3))
    m = guarded.covariance
    np.testing.assert_array_equal(m, m.T)
    assert guarded.trace_limit == pytest.approx(limit)
    assert np.trace(m) <= limit * (1 + 1e-12)
    assert guarded.stats.trace_clamps > 0
    assert np.trace(unguarded.covariance) > 1e6 * limit   # wind-up: ~0.95^-500
    assert np.all(np.linalg.eigvalsh(m) > 0)


def test_innovation_gate_skips_and_counts_outliers():
    phis = regressors(30, seed=10)
    truth = np.random.default_rng(11).standard_normal((3, P)) * 0.01
    rls = RecursiveLeastSquares(truth, sigma=0.1, innovation_gate=0.01)
    for phi in phis[:10]:
        assert rls.update(phi, truth @ phi + 1e-4)
    before_c, before_m = rls.coefficients.copy(), rls.covariance.copy()
    assert not rls.update(phis[10], truth @ phis[10] + [0.05, 0.0, 0.0])   # a 50 mm glitch
    np.testing.assert_array_equal(rls.coefficients, before_c)
    np.testing.assert_array_equal(rls.covariance, before_m)
    assert rls.stats.rejected == 1 and rls.stats.updates == 10
    assert rls.last_innovation[0] == pytest.approx(0.05, abs=1e-3)


def test_reset_returns_to_the_offline_model():
    c0 = np.random.default_rng(12).standard_normal((3, P))
    rls = RecursiveLeastSquares(c0, sigma=0.1)
    for phi in regressors(20, seed=13):
        rls.update(phi, np.zeros(3))
    assert not np.allclose(rls.coefficients, c0)
    rls.reset()
    np.testing.assert_array_equal(rls.coefficients, c0)
    np.testing.assert_array_equal(rls.covariance, 0.1 * np.eye(P))
    assert rls.stats.updates == 0 and rls.stats.resets == 1


def test_bad_inputs_change_nothing():
    rls = RecursiveLeastSquares(np.zeros((3, P)))
    for phi, y, field in [(np.zeros(P - 1), np.zeros(3), 'phi'),
                          (np.full(P, np.nan), np.zeros(3), 'phi'),
                          (np.ones(P), [0.0, np.inf, 0.0], 'y')]:
        with pytest.raises(RLSInputError) as info:
            rls.update(phi, y)
        assert info.value.field == field
    np.testing.assert_array_equal(rls.covariance, 0.1 * np.eye(P))
    assert rls.stats.updates == 0
    for kwargs, field in [({'sigma': 0.0}, 'sigma'), ({'forgetting': 1.5}, 'forgetting'),
                          ({'innovation_gate': -1.0}, 'innovation_gate')]:
        with pytest.raises(RLSInputError) as info:
            RecursiveLeastSquares(np.zeros((3, P)), **kwargs)
        assert info.value.field == field


def test_estimator_learns_a_rigidly_displaced_robot():
    """Measurements of a robot whose tip is offset by 3 mm in tube 1's frame."""
    model = random_model(order=2, seed=14)
    jm = model.joint_map
    offset = np.array([0.003, -0.002, 0.001])
    estimator = FourierModelEstimator(model, sigma=0.1)
    rng = np.random.default_rng(15)
    lower, upper = jm.coordinate_bounds()
    for _ in range(1000):     # about 4 s of EM-tracker samples at 240 Hz
        u = np.array([rng.uniform(-3, 3), rng.uniform(lower[1], upper[1]), rng.uniform(-3, 3),
                      rng.uniform(-3, 3), rng.uniform(lower[4], upper[4])])
        joints = jm.coordinates_to_joints(u)
        c, s = np.cos(u[0]), np.sin(u[0])
        rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
        measured = model.evaluate(joints).position + rot @ offset   # offset rides with tube 1
        assert estimator.update(joints, measured)
    adapted = estimator.current_model()
    assert adapted.source == 'rls' and adapted.version == model.version + 1000
    coefficients, source, version = estimator.current_coefficients()   # the same, unbuilt
    np.testing.assert_array_equal(coefficients, adapted.coefficients)
    assert (source, version) == (adapted.source, adapted.version)
    for theta in (0.5, -2.0):
        joints = jm.coordinates_to_joints([theta, 0.01, 1.0, -1.0, 0.03])
        rot = np.array([[np.cos(theta), -np.sin(theta), 0], [np.sin(theta), np.cos(theta), 0],
                        [0, 0, 1]])
        expected = model.evaluate(joints).position + rot @ offset
        # the seed's sigma = 0.1 prior still pulls a little: 3.7 mm of error down to < 0.3 mm
        assert np.linalg.norm(adapted.evaluate(joints).position - expected) < 0.3e-3
    # the direction rows were not adapted
    np.testing.assert_array_equal(adapted.coefficients[3:], model.coefficients[3:])
    estimator.reset()
    again = estimator.current_model()
    np.testing.assert_array_equal(again.coefficients, model.coefficients)
    assert again.version > adapted.version and again.source == 'offline_fit'


def test_estimator_rejects_bad_settings():
    model = random_model(order=2, seed=16)
    with pytest.raises(RLSInputError) as info:
        FourierModelEstimator(model, outputs=('x', 'roll'))
    assert info.value.field == 'outputs'
    estimator = FourierModelEstimator(model, outputs=('x', 'y', 'z', 'dz'))
    with pytest.raises(RLSInputError) as info:
        estimator.update([0.0] * 5, [0.0, 0.0, 0.1])
    assert info.value.field == 'tip_direction'
    position_only = FourierModelEstimator(model)
    for joints, tip, field in [([0.0] * 4, [0.0, 0.0, 0.1], 'joints'),
                               ([0.0] * 5, [0.0, 0.1], 'tip_position'),
                               ([0.0] * 5, [0.0, np.nan, 0.1], 'tip_position')]:
        with pytest.raises(RLSInputError) as info:
            position_only.update(joints, tip)
        assert info.value.field == field
    assert position_only.rls.stats.updates == 0 and position_only.version == model.version
