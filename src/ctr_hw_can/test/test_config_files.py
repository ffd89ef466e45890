"""The shipped parameter files validate and give the library's seed-002 configuration."""
from dataclasses import replace
from pathlib import Path

import pytest

from ctr_hw_can.config import (
    SEED002_SIM_START,
    DriverConfig,
    driver_config_from_parameters,
    dynamics_from_parameters,
    seed002_dynamics,
    seed002_joints,
    sim_joints_from_parameters,
)

params = pytest.importorskip('ctr_common.params')
from ctr_hw_can.ros_parameters import DRIVER_PARAMETERS, SIM_AMPLIFIER_PARAMETERS  # noqa: E402

CONFIG = Path(__file__).resolve().parents[3] / 'config'


def test_driver_file_matches_library_defaults():
    """The shipped file is the seed-002 robot with the simulation settings it documents."""
    values = params.check_parameter_files([CONFIG / 'can_motor_driver.yaml'],
                                          'can_motor_driver', DRIVER_PARAMETERS)
    config = driver_config_from_parameters(values)
    # Rotations: +-1000 rad (no cable wrap; a path around the axis winds the rotation).
    joints = tuple(replace(j, position_min=-1000.0, position_max=1000.0)
                   if j.kind == 'rotation' else j for j in seed002_joints())
    assert config.joints == joints
    # Simulation on a shared 2-core machine: 250 Hz loop and relaxed timeouts.
    assert config == DriverConfig(joints=joints, auto_enable=True, motor_loop_rate_hz=250.0,
                                  command_timeout_s=0.1, heartbeat_timeout_s=1.0,
                                  feedback_timeout_s=0.2)
    assert dynamics_from_parameters(values, config.joints) == seed002_dynamics(
        config.joints, SEED002_SIM_START)
    assert values['simulate_amplifiers'] is True


def test_sim_file_matches_driver_scaling():
    values = params.check_parameter_files([CONFIG / 'sim_amplifier.yaml'], 'sim_amplifier',
                                          SIM_AMPLIFIER_PARAMETERS)
    joints = sim_joints_from_parameters(values)
    assert [(j.node_id, j.counts_per_unit) for j in joints] == [
        (j.node_id, j.counts_per_unit) for j in seed002_joints()]


def test_unknown_or_mistyped_parameter_is_named(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('can_motor_driver:\n  ros__parameters:\n    motor_loop_hz: 500.0\n')
    with pytest.raises(params.ParameterError) as info:
        params.check_parameter_files([bad], 'can_motor_driver', DRIVER_PARAMETERS)
    assert info.value.field == 'motor_loop_hz'
    bad.write_text('can_motor_driver:\n  ros__parameters:\n    node_ids: [1, 2, 300]\n')
    with pytest.raises(params.ParameterError) as info:
        params.check_parameter_files([bad], 'can_motor_driver', DRIVER_PARAMETERS)
    assert info.value.field == 'node_ids[2]'
