"""The shipped parameter files validate and give the library's seed-002 configuration."""
from dataclasses import replace
from pathlib import Path

import pytest

from ctr_hw_can.config import (
    SEED002_SIM_START,
    DriveDescription,
    DriverConfig,
    driver_config_from_parameters,
    dynamics_from_parameters,
    seed002_dynamics,
    seed002_joints,
)
from ctr_hw_can.description import described_joints
from ctr_models.joints import SEED002_OPERATING_LIMITS, seed002_operating_limits
from ctr_models.robot_description import load_robot_joints

params = pytest.importorskip('ctr_common.params')
from ctr_hw_can.ros_parameters import (  # noqa: E402
    DRIVER_DEFAULTS,
    DRIVER_PARAMETERS,
    SIM_AMPLIFIER_PARAMETERS,
)

CONFIG = Path(__file__).resolve().parents[3] / 'config'


def test_driver_file_matches_library_defaults():
    """The shipped file is the seed-002 robot with the simulation settings it documents."""
    values = params.check_parameter_files([CONFIG / 'can_motor_driver.yaml'],
                                          'can_motor_driver', DRIVER_PARAMETERS)
    assert values['robot_description'] == 'robot/seed002.yaml'
    joints, drives, master = described_joints(values, DRIVER_DEFAULTS)
    config = replace(driver_config_from_parameters(values), joints=joints, drives=drives,
                     master_node_id=master).validate()
    # Rotations: +-1000 rad (no cable wrap; a path around the axis winds the rotation);
    # insertion over the operating range z in [-0.05, 0.1] m (ctr_models.joints), tube 3's
    # carriage z + l_3 with l_3 in [0.015, 0.08639] m
    ranges = {'rotation': (-1000.0, 1000.0), 'outer_translation': (-0.05, 0.1),
              'tube3_translation': (-0.035, 0.18639)}
    expected = tuple(replace(j, position_min=ranges.get(j.name, ranges['rotation'])[0],
                             position_max=ranges.get(j.name, ranges['rotation'])[1],
                             following_error_window=0.2 if j.kind == 'rotation' else 0.002)
                     for j in seed002_joints())
    assert joints == expected
    assert drives == tuple(DriveDescription(eds=str(CONFIG / 'devices' /
                                                    'cia402_velocity_drive.eds'))
                           for _ in joints)
    # the joint map's operating limits (teleop's IK) are derived from the same description
    # (ctr_models/test/test_joints.py): z the driver's outer_translation range, l_3 the
    # difference of tube3_translation's and outer_translation's
    assert SEED002_OPERATING_LIMITS['z'] == (joints[3].position_min, joints[3].position_max)
    robot = load_robot_joints(CONFIG / values['robot_description'])
    assert seed002_operating_limits(robot) == SEED002_OPERATING_LIMITS
    # Simulation on a shared 2-core machine: 250 Hz loop and relaxed timeouts. A lifecycle
    # node that ctr-bringup configures and activates: auto_enable off.
    assert config == DriverConfig(joints=joints, drives=drives, auto_enable=False,
                                  motor_loop_rate_hz=250.0,
                                  command_timeout_s=0.1, heartbeat_timeout_s=1.0,
                                  feedback_timeout_s=0.2, master_heartbeat_timeout_s=2.0,
                                  startup_timeout_s=3.0, runaway_window_s=0.2,
                                  runaway_relative_tolerance=1.0,
                                  sdo_timeout_s=2.0)
    assert dynamics_from_parameters(values, config.joints) == seed002_dynamics(
        config.joints, SEED002_SIM_START)
    assert values['simulate_amplifiers'] is True
    assert values['sim_factory_defaults'] is True      # the stack exercises the configuration


def test_sim_file_matches_driver_scaling():
    values = params.check_parameter_files([CONFIG / 'sim_amplifier.yaml'], 'sim_amplifier',
                                          SIM_AMPLIFIER_PARAMETERS)
    joints, _, _ = described_joints(values, DRIVER_DEFAULTS)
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
