import numpy as np
import pytest

from cppr_solver.sqp import SQPOptions, minimize_equality_sqp
from ctr_models.results import SolverStatus


def problem_circle():
    """min (x - 2)^2 + (y - 1)^2 on the unit circle: the minimizer is (2, 1)/sqrt(5)."""
    def fg(v):
        return float((v[0] - 2) ** 2 + (v[1] - 1) ** 2), np.array([v @ v - 1.0])

    def grad(v):
        f, g = fg(v)
        return f, np.array([2 * (v[0] - 2), 2 * (v[1] - 1)]), g, 2 * v.reshape(1, 2)

    def hess(v, lam):
        return (2 + 2 * lam[0]) * np.eye(2)

    return fg, grad, hess


@pytest.mark.parametrize('mode', ['bfgs', 'exact'])
def test_sqp_finds_the_constrained_minimum(mode):
    fg, grad, hess = problem_circle()
    res = minimize_equality_sqp(fg, grad, np.array([-0.3, 0.9]), hess=hess,
                                options=SQPOptions(hessian=mode))
    assert res.success and res.status == SolverStatus.CONVERGED
    np.testing.assert_allclose(res.x, np.array([2.0, 1.0]) / np.sqrt(5), atol=1e-9)
    # Lagrange multiplier: grad f + lam grad g = 0 -> lam = sqrt(5) - 1.
    assert res.multipliers[0] == pytest.approx(np.sqrt(5) - 1, rel=1e-7)
    assert res.feasibility < 1e-11


def test_exact_mode_does_not_stop_at_the_maximum():
    """(-2, -1)/sqrt(5) is a KKT point (the constrained maximum): the Hessian shift on the
    null space of J turns Newton away from it."""
    fg, grad, hess = problem_circle()
    start = np.array([-2.0, -1.0]) / np.sqrt(5) + np.array([1e-3, -1e-3])
    res = minimize_equality_sqp(fg, grad, start, hess=hess, options=SQPOptions(hessian='exact'))
    assert res.success
    np.testing.assert_allclose(res.x, np.array([2.0, 1.0]) / np.sqrt(5), atol=1e-8)


def test_non_convergence_is_reported_not_raised():
    fg, grad, hess = problem_circle()
    res = minimize_equality_sqp(fg, grad, np.array([-0.3, 0.9]), hess=hess,
                                options=SQPOptions(max_iterations=1, hessian='bfgs'))
    assert not res.success and res.status == SolverStatus.ITERATION_LIMIT
    assert 'iteration limit' in res.message


def test_non_finite_model_is_reported():
    def fg(v):
        return float('nan'), np.array([0.0])

    def grad(v):
        return float('nan'), np.zeros(2), np.zeros(1), np.ones((1, 2))

    res = minimize_equality_sqp(fg, grad, np.zeros(2))
    assert not res.success and res.status == SolverStatus.NUMERICAL_FAILURE


def test_invalid_mode_raises():
    fg, grad, _ = problem_circle()
    with pytest.raises(ValueError, match="options.hessian"):
        minimize_equality_sqp(fg, grad, np.zeros(2), options=SQPOptions(hessian='sr1'))
