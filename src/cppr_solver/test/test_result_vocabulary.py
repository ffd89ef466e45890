"""The solvers of both packages speak one result vocabulary (ctr_models.results).

A converged IK, mechanics solve, SQP and CPPR solve report the same status value, and so do
their iteration-limit cases; results take no undeclared attributes; JSON prints the name.
"""
import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from cppr_solver.solver import CpprResult, CpprSolver
from cppr_solver.sqp import SQPOptions, SQPResult, minimize_equality_sqp
from ctr_models.fourier import FourierModel
from ctr_models.ik import IKResult, IKSolver
from ctr_models.mechanics import MechanicsModel, MechanicsResult
from ctr_models.results import SolverResult, SolverStatus
from ctr_models.tubeset import load_tubeset

CONFIG = Path(__file__).resolve().parents[3] / 'config'


def circle_problem():
    """min (x - 2)^2 + (y - 1)^2 on the unit circle."""
    def fg(v):
        return float((v[0] - 2) ** 2 + (v[1] - 1) ** 2), np.array([v @ v - 1.0])

    def grad(v):
        f, g = fg(v)
        return f, np.array([2 * (v[0] - 2), 2 * (v[1] - 1)]), g, 2 * v.reshape(1, 2)

    def hess(v, lam):
        return (2.0 + 2.0 * lam[0]) * np.eye(2)

    return fg, grad, hess


@pytest.fixture(scope='module')
def ik_setup():
    model = FourierModel.load(CONFIG / 'models' / 'seed002_fourier_q2.json')
    joint_map = model.joint_map
    lower, upper = joint_map.coordinate_bounds()
    middle = 0.5 * (np.where(np.isfinite(lower), lower, 0.0)
                    + np.where(np.isfinite(upper), upper, 0.0))
    goal = model.evaluate(joint_map.coordinates_to_joints(middle))
    return model, goal


@pytest.fixture(scope='module')
def results(ik_setup, case1):
    """(converged, iteration-limit) results of each of the four solvers."""
    model, goal = ik_setup
    ik = IKSolver(model, time_limit_s=10.0)       # no wall-clock cap in a test
    ik.warm_up()
    ik_converged = ik.solve(goal.position, goal.direction)
    ik_capped = IKSolver(model, max_iterations=1, time_limit_s=10.0).solve(
        goal.position, goal.direction,
        initial_joints=model.joint_map.coordinates_to_joints(ik.default_coordinates(3)))
    tubes = load_tubeset(CONFIG / 'tubesets' / 'seed002_three_tube.yaml')
    beta = [-0.1, -0.15, -0.2]
    mech_converged = MechanicsModel(tubes).solve(beta, [0.0, 1.0, -2.0])
    mech_capped = MechanicsModel(tubes, max_iterations=1).solve(beta, [0.0, 2.5, -2.0])
    fg, grad, hess = circle_problem()
    sqp_converged = minimize_equality_sqp(fg, grad, [1.0, 0.5], hess=hess)
    sqp_capped = minimize_equality_sqp(fg, grad, [1.0, 0.5], hess=hess,
                                       options=SQPOptions(max_iterations=1))
    cppr_converged = CpprSolver(case1).solve([0.0, 1e-3])
    cppr_capped = CpprSolver(case1, max_iterations=1).solve([0.0, 3e-3],
                                                            tip_force=[0.3, 0.0, 0.0])
    return {'ik': (ik_converged, ik_capped), 'mechanics': (mech_converged, mech_capped),
            'sqp': (sqp_converged, sqp_capped), 'cppr': (cppr_converged, cppr_capped)}


@pytest.mark.parametrize('solver', ['ik', 'mechanics', 'sqp', 'cppr'])
def test_converged_and_iteration_limit_mean_the_same_in_every_solver(results, solver):
    converged, capped = results[solver]
    assert converged.success and converged.status == SolverStatus.CONVERGED == 0
    assert isinstance(converged.status, SolverStatus)
    assert not capped.success and capped.status == SolverStatus.ITERATION_LIMIT == 1
    assert isinstance(capped.status, SolverStatus)
    assert 'iteration' in capped.message and capped.nit >= 1


@pytest.mark.parametrize('solver', ['ik', 'mechanics', 'sqp', 'cppr'])
def test_results_take_no_undeclared_attributes(results, solver):
    result = results[solver][0]
    assert isinstance(result, SolverResult)
    with pytest.raises(AttributeError):
        result.mode = 'bfgs'       # what the CPPR solver used to attach to SQP results
    assert not hasattr(result, 'mode')


@pytest.mark.parametrize('cls', [IKResult, MechanicsResult, SQPResult, CpprResult])
def test_every_result_declares_the_common_fields(cls):
    names = {f.name for f in dataclasses.fields(cls)}
    assert {'success', 'status', 'nit', 'nfev'} <= names
    # the IK builds its message on demand (the 1 kHz loop seldom reads it)
    assert 'message' in names or isinstance(getattr(cls, 'message', None), property)


def test_summary_is_strict_json_with_the_status_name(results):
    for converged, capped in results.values():
        for result in (converged, capped):
            text = json.dumps(result.summary(), allow_nan=False)
            assert json.loads(text)['status'] == result.status.name
    assert results['cppr'][1].to_dict(centerline=False)['status'] == 'ITERATION_LIMIT'


def test_status_numbers_are_fixed():
    # compiled kernels return these integers and numba caches their code: never renumber
    assert {s.name: int(s) for s in SolverStatus} == {
        'CONVERGED': 0, 'ITERATION_LIMIT': 1, 'TIME_LIMIT': 2, 'STALLED': 3, 'SINGULAR': 4,
        'NUMERICAL_FAILURE': 5, 'INFEASIBLE': 6, 'NONPHYSICAL': 7}
