"""MechanicsModel.integrate: eqs (4)-(7) as an initial value problem from given base torques."""
from pathlib import Path

import numpy as np
import pytest

from ctr_models.mechanics import MechanicsError, MechanicsModel
from ctr_models.tubeset import load_tubeset

TUBES = Path(__file__).resolve().parents[3] / 'config' / 'tubesets' / 'seed002_three_tube.yaml'


@pytest.fixture(scope='module')
def model():
    return MechanicsModel(load_tubeset(TUBES), step=1e-3)


def test_the_equilibrium_torques_retrace_the_solution(model):
    beta = np.array([-0.001, -0.002, 0.04 - 0.08939])       # L_3 = 40 mm
    alpha = np.array([0.0, 2.0, 1.0])
    solved = model.solve(beta, alpha)
    assert solved.success
    ivp = model.integrate(beta, alpha, solved.base_torques)
    assert ivp.success and ivp.residual < 1e-8
    assert ivp.tip_position == pytest.approx(solved.tip_position, abs=1e-9)
    assert ivp.positions.shape == solved.positions.shape
    assert ivp.base_torques == pytest.approx(solved.base_torques, abs=1e-15)
    # other torques: no longer an equilibrium, so the tube ends keep their torsion
    off = model.integrate(beta, alpha, solved.base_torques + [0.002, -0.001, -0.001])
    assert off.success and off.residual > 1e-2
    assert np.linalg.norm(off.tip_position - solved.tip_position) > 2e-4   # 0.42 mm


def test_bad_torques_are_named(model):
    beta = np.array([-0.001, -0.002, -0.2])
    with pytest.raises(MechanicsError, match=r'base_torques\[1\]: must be finite'):
        model.integrate(beta, np.zeros(3), [0.0, np.nan, 0.0])
    with pytest.raises(MechanicsError, match='base_torques: expected 3 values'):
        model.integrate(beta, np.zeros(3), [0.0, 0.0])
