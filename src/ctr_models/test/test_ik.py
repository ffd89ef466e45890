"""Tests of the Levenberg-Marquardt inverse kinematics on the Fourier model."""
import numpy as np
import pytest
from test_fourier import fitted_arc_model, random_model

from ctr_models.ik import IKInputError, IKSolver
from ctr_models.results import SolverStatus


@pytest.fixture(scope='module')
def model():
    return fitted_arc_model(grid=10, order=2, holdout=0).model


@pytest.fixture(scope='module')
def solver(model):
    # correctness, not speed: a generous wall-time cap, so that a loaded machine cannot fail
    # a solve (the benchmark measures the time)
    ik = IKSolver(model, time_limit_s=1.0)
    ik.warm_up()
    return ik


def random_joints(model, rng):
    jm = model.joint_map
    lower, upper = jm.coordinate_bounds()
    u = np.array([rng.uniform(-np.pi, np.pi), rng.uniform(lower[1], upper[1]),
                  rng.uniform(-np.pi, np.pi), rng.uniform(-np.pi, np.pi),
                  rng.uniform(lower[4], upper[4])])
    return jm.coordinates_to_joints(u)


def angle_between(a, b):
    return np.arctan2(np.linalg.norm(np.cross(a, b)), np.dot(a, b))


def test_round_trip_recovers_the_tip(model, solver):
    """joints -> Fourier FK -> IK (cold start) -> Fourier FK: tip within 0.01 mm."""
    rng = np.random.default_rng(11)
    for _ in range(40):
        joints = random_joints(model, rng)
        goal = model.evaluate(joints)
        solver.reset()
        result = solver.solve(goal.position, goal.direction)
        assert result.success, result.message
        reached = model.evaluate(result.joints)
        assert np.linalg.norm(reached.position - goal.position) < 1e-5
        assert angle_between(reached.direction, goal.direction) < 1e-5
        assert result.position_residual == pytest.approx(
            np.linalg.norm(reached.position - goal.position), abs=1e-12)
        assert model.joint_map.violated_limits(result.joints) == []


def test_warm_start_tracks_a_1khz_path_in_few_iterations(model, solver):
    """A goal moving at 16 mm/s sampled at 1 kHz: one or two Newton steps each."""
    jm = model.joint_map
    u0 = np.array([0.2, 0.01, 1.0, 2.0, 0.04])
    u1 = np.array([0.9, 0.03, 1.6, 2.5, 0.06])
    path = [jm.coordinates_to_joints(u0 + (u1 - u0) * t) for t in np.linspace(0, 1, 400)]
    goals = [model.evaluate(q) for q in path]
    steps = [np.linalg.norm(b.position - a.position) for a, b in zip(goals, goals[1:],
                                                                        strict=False)]
    assert max(steps) < 0.2e-3     # a slow path: under 0.2 mm per sample
    solver.solve(goals[0].position, goals[0].direction, initial_joints=path[0])
    iterations = []
    for goal in goals[1:]:
        result = solver.solve(goal.position, goal.direction)
        assert result.success, result.message
        iterations.append(result.nit)
    assert max(iterations) <= 3


def test_unreachable_goal_returns_the_nearest_configuration(model):
    ik = IKSolver(model, time_limit_s=1.0)
    jm = model.joint_map
    goal_p, goal_d = np.array([0.0, 0.0, 0.6]), np.array([0.0, 0.0, 1.0])
    result = ik.solve(goal_p, goal_d)
    assert not result.success
    assert result.status != SolverStatus.CONVERGED
    assert 'not reached' in result.message or 'limit' in result.message
    u = jm.joints_to_coordinates(result.joints)
    lower, upper = jm.coordinate_bounds()
    assert np.all(u >= lower - 1e-12) and np.all(u <= upper + 1e-12)
    assert u[1] == pytest.approx(upper[1])   # fully inserted towards the far goal

    def cost(joints):
        ev = model.evaluate(joints)
        return (np.sum((ev.position - goal_p) ** 2)
                + ik.direction_weight ** 2 * np.sum((ev.direction - goal_d) ** 2))

    rng = np.random.default_rng(12)
    sampled = min(cost(random_joints(model, rng)) for _ in range(3000))
    assert cost(result.joints) <= sampled + 1e-12
    assert result.position_residual > 0.3   # the tip cannot get closer than ~0.33 m


def test_solutions_are_deterministic(model):
    goal = model.evaluate(random_joints(model, np.random.default_rng(13)))
    first, second = IKSolver(model, time_limit_s=1.0), IKSolver(model, time_limit_s=1.0)
    a = first.solve(goal.position, goal.direction)
    b = second.solve(goal.position, goal.direction)
    first.reset()
    c = first.solve(goal.position, goal.direction)
    np.testing.assert_array_equal(a.joints, b.joints)
    np.testing.assert_array_equal(a.joints, c.joints)
    assert a.nit == b.nit == c.nit


def test_time_limit_is_reported(model):
    ik = IKSolver(model, time_limit_s=1e-12, iterations_per_call=1)
    ik.warm_up()
    goal = model.evaluate(random_joints(model, np.random.default_rng(14)))
    far = model.joint_map.coordinates_to_joints([2.0, -0.04, -2.0, 0.5, 0.01])
    result = ik.solve(goal.position, goal.direction, initial_joints=far)
    assert result.status == SolverStatus.TIME_LIMIT and not result.success
    assert 'time limit' in result.message and result.nit == 1


def test_set_model_swaps_coefficients(model):
    other = random_model(order=2, seed=3, joint_map=model.joint_map)
    other = type(other)(other.coefficients, 2, model.wavelengths, model.joint_map)
    ik = IKSolver(model, time_limit_s=1.0)
    target = other.evaluate([0.3, 1.0, 2.0, 0.0, 0.0])
    ik.set_model(other)
    result = ik.solve(target.position, target.direction,
                      initial_joints=[0.25, 1.1, 1.9, 0.0, 0.0])
    assert result.success
    np.testing.assert_allclose(other.evaluate(result.joints).position, target.position,
                               atol=1e-6)
    with pytest.raises(IKInputError, match='model'):
        ik.set_model(random_model(order=1, joint_map=model.joint_map))


@pytest.mark.parametrize('goal_p, goal_d, field', [
    ((0.0, 0.0, np.nan), (0.0, 0.0, 1.0), 'goal_position'),
    ((0.0, 0.0), (0.0, 0.0, 1.0), 'goal_position'),
    ((0.0, 0.0, 0.1), (0.0, 0.0, 0.0), 'goal_direction'),
    ((0.0, 0.0, 0.1), (0.0, np.inf, 1.0), 'goal_direction'),
])
def test_bad_goals_name_the_field(model, goal_p, goal_d, field):
    with pytest.raises(IKInputError) as info:
        IKSolver(model, time_limit_s=1.0).solve(goal_p, goal_d)
    assert info.value.field == field


def test_bad_settings_and_initial_guess(model):
    with pytest.raises(IKInputError) as info:
        IKSolver(model, max_iterations=0)
    assert info.value.field == 'max_iterations'
    with pytest.raises(IKInputError) as info:
        IKSolver(model, time_limit_s=1.0).solve((0, 0, 0.1), (0, 0, 1), initial_joints=[0.0, 0.0])
    assert info.value.field == 'initial_joints'


def test_cold_start_on_a_goal_whose_squared_distance_overflows(model):
    """A finite goal 1e160 m away: an unsuccessful result with a finite residual, no TypeError."""
    ik = IKSolver(model, time_limit_s=1.0)
    result = ik.solve((1e160, 0.0, 0.0), (0.0, 0.0, 1.0))
    assert not result.success
    assert result.position_residual == pytest.approx(1e160, rel=1e-6)
    assert np.all(np.isfinite(result.joints))


def test_time_limit_holds_per_solve_for_a_cold_start(model):
    """All cold-start attempts share one time budget (it was applied per attempt)."""
    import time
    ik = IKSolver(model, time_limit_s=2e-4, max_iterations=10 ** 6, iterations_per_call=1,
                  cold_start_attempts=64)
    ik.warm_up()
    ik.reset()
    start = time.perf_counter()
    result = ik.solve((5.0, 0.0, 0.0), (0.0, 0.0, 1.0))      # unreachable
    elapsed = time.perf_counter() - start
    assert result.status == SolverStatus.TIME_LIMIT and not result.success
    # one attempt alone may run up to the cap: 64 capped attempts would take >= 12.8 ms
    assert elapsed < 5e-3
