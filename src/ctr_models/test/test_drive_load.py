"""Tests of the drives' load from the mechanics model (ctr_models.drive_load)."""
from pathlib import Path

import numpy as np
import pytest

from ctr_models.drive_load import DriveLoadError, DriveLoadModel, drive_torques
from ctr_models.joints import seed002_joint_map
from ctr_models.mechanics import MechanicsModel
from ctr_models.tubeset import load_tubeset

TRUTH = (Path(__file__).resolve().parents[3]
         / 'config/tubesets/seed002_three_tube_simulated_truth.yaml')
# the drives' order of the shipped configuration differs from nothing; a reversed order
# checks that positions are taken by name
DRIVES = ['tube3_translation', 'outer_translation', 'tube3_rotation', 'tube2_rotation',
          'tube1_rotation']


@pytest.fixture(scope='module')
def robot():
    tubes = load_tubeset(TRUTH)
    return MechanicsModel(tubes, step=2e-3), seed002_joint_map(tubes)


def by_drives(joints):
    """Map-ordered joints (tube1..3 rotations, outer, tube3 translations) in DRIVES order."""
    names = ['tube1_rotation', 'tube2_rotation', 'tube3_rotation', 'outer_translation',
             'tube3_translation']
    return [joints[names.index(n)] for n in DRIVES]


def test_loads_are_the_drive_torques_of_a_cold_solve_at_the_same_joints(robot):
    mechanics, joint_map = robot
    model = DriveLoadModel(mechanics, joint_map, DRIVES)
    path = [np.array([0.1 * k, 2.0 + 0.05 * k, -0.3 * k, 0.002 * k, 0.02]) for k in range(6)]
    for joints in path:
        loads = model.loads(by_drives(joints))
        beta, alpha, _ = joint_map.to_mechanics(joints)
        reference = drive_torques(mechanics.solve(beta, alpha))
        assert loads.success, loads.message
        assert list(loads.efforts) == ['tube1_rotation', 'tube2_rotation', 'tube3_rotation']
        np.testing.assert_allclose(list(loads.efforts.values()), reference, atol=1e-9)
    # a configuration with elastic torque (alpha_2 - alpha_1 near 2 rad): not all zero
    assert max(abs(v) for v in loads.efforts.values()) > 5e-3
    # sign: the drive holds what the tube exerts on its base, opposite to base_torques
    np.testing.assert_allclose(reference, -model.last.base_torques)
    assert model.solves == 6 and model.failures == 0


def test_turning_the_whole_set_changes_no_load(robot):
    model = DriveLoadModel(*robot, DRIVES)
    a = model.loads(by_drives([0.0, 2.0, 0.5, 0.0, 0.02])).efforts
    b = model.loads(by_drives([1.3, 3.3, 1.8, 0.0, 0.02])).efforts
    np.testing.assert_allclose(list(a.values()), list(b.values()), atol=1e-7)


def test_a_failed_solve_is_reported_and_keeps_the_warm_start(robot):
    model = DriveLoadModel(*robot, DRIVES)
    good = model.loads(by_drives([0.0, 2.0, 0.5, 0.0, 0.02]))
    kept = model.last
    # tube 3 pushed out so far that its proximal end is behind the entry point (beta_3 > 0)
    bad = model.loads(by_drives([0.0, 2.0, 0.5, 0.0, 0.5]))
    assert good.success and not bad.success and bad.efforts == {}
    assert 'beta[2]' in bad.message
    assert model.last is kept and model.failures == 1 and model.solves == 2


def test_drives_without_a_joint_of_the_map_are_refused(robot):
    with pytest.raises(DriveLoadError, match='tube3_translation'):
        DriveLoadModel(*robot, DRIVES[1:])


def test_solve_base_torques_matches_the_full_solve_cold_and_warm(robot):
    mechanics, joint_map = robot
    beta, alpha, _ = joint_map.to_mechanics([0.0, 2.0, 0.5, 0.0, 0.02])
    full = mechanics.solve(beta, alpha)
    lean = mechanics.solve_base_torques(beta, alpha)
    assert lean.success and lean.status == 0 and 'converged' in lean.message
    np.testing.assert_allclose(lean.base_torques, full.base_torques, rtol=0, atol=1e-12)
    assert lean.nit == full.nit and lean.nfev == full.nfev   # the same shooting problem
    # warm from either result type, at a neighbouring configuration: the same torques as a
    # cold full solve, in fewer evaluations than from a cold start
    beta2, alpha2, _ = joint_map.to_mechanics([0.0, 2.01, 0.49, 0.0, 0.02])
    reference = mechanics.solve(beta2, alpha2).base_torques
    cold = mechanics.solve_base_torques(beta2, alpha2)
    for warm in (lean, full, lean.shooting_variables):
        again = mechanics.solve_base_torques(beta2, alpha2, warm_start=warm)
        assert again.success
        np.testing.assert_allclose(again.base_torques, reference, rtol=0, atol=1e-10)
        assert again.nfev < cold.nfev
    # and a full solve takes the lean result as its warm start
    assert mechanics.solve(beta2, alpha2, warm_start=lean).success


def test_solve_base_torques_refuses_bad_input(robot):
    from ctr_models.mechanics import MechanicsError
    mechanics, _ = robot
    with pytest.raises(MechanicsError, match='beta'):
        mechanics.solve_base_torques([0.01, -0.1, -0.2], [0.0, 0.0, 0.0])
    with pytest.raises(MechanicsError, match='warm_start'):
        mechanics.solve_base_torques([-0.01, -0.1, -0.2], [0.0, 0.0, 0.0],
                                     warm_start=[0.0, np.nan, 0.0])
