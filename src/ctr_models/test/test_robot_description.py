"""The joint part of a robot description: the shipped file, and bad files named by field."""
from pathlib import Path

import pytest

from ctr_models.robot_description import (
    DescriptionError,
    load_robot_joints,
    parse_robot_joints,
)

ROBOT_FILE = Path(__file__).resolve().parents[3] / 'config' / 'robot' / 'seed002.yaml'
JOINT = ('{name: a, kind: rotation, position_limits: [-1.0, 1.0], velocity_max: 1.0, '
         'acceleration_max: 2.0, gear_ratio: 19.0}')


def test_shipped_file():
    robot = load_robot_joints(ROBOT_FILE)
    assert robot.name == 'seed002' and robot.path == str(ROBOT_FILE)
    assert robot.joint_names == ('tube1_rotation', 'tube2_rotation', 'tube3_rotation',
                                 'outer_translation', 'tube3_translation')
    assert [j.kind for j in robot.joints] == ['rotation'] * 3 + ['translation'] * 2
    outer = robot.joint('outer_translation')
    assert (outer.position_min, outer.position_max, outer.velocity_max,
            outer.acceleration_max) == (-0.05, 0.1, 0.02, 0.2)
    assert [j.velocity_max for j in robot.joints] == [3.0, 3.0, 3.0, 0.02, 0.02]
    # the drive part is kept for its reader (ctr_hw_can.description), as written
    assert outer.drive['lead_screw_pitch_m'] == 0.002
    assert 'velocity_max' not in outer.drive
    with pytest.raises(DescriptionError, match="no joint 'tube4_rotation'"):
        robot.joint('tube4_rotation')


def test_the_drive_part_is_left_to_its_reader(tmp_path):
    path = tmp_path / 'robot.yaml'
    path.write_text(f'robot: {{name: r, joints: [{JOINT}]}}')
    assert load_robot_joints(path).joints[0].drive == {'gear_ratio': 19.0}


@pytest.mark.parametrize('text, field, reason', [
    ('robot: {joints: []}', 'robot.joints', 'at least one'),
    ('joints: []', 'robot', "needs a mapping 'robot'"),
    ('robot: [1, 2', 'robot', 'invalid YAML'),
    (f'robot: {{joints: [{JOINT.replace("rotation", "swivel")}]}}', 'robot.joints[0].kind',
     'must be one of'),
    (f'robot: {{joints: [{JOINT.replace("[-1.0, 1.0]", "[1.0, -1.0]")}]}}',
     'robot.joints[0].position_limits', 'below'),
    (f'robot: {{joints: [{JOINT.replace("[-1.0, 1.0]", "[1.0]")}]}}',
     'robot.joints[0].position_limits', '[min, max]'),
    (f'robot: {{joints: [{JOINT.replace("[-1.0, 1.0]", "[-1.0, .inf]")}]}}',
     'robot.joints[0].position_limits[1]', 'finite'),
    (f'robot: {{joints: [{JOINT.replace("velocity_max: 1.0", "velocity_max: 0")}]}}',
     'robot.joints[0].velocity_max', '> 0'),
    (f'robot: {{joints: [{JOINT.replace("acceleration_max: 2.0, ", "")}]}}',
     'robot.joints[0].acceleration_max', 'missing'),
    (f'robot: {{joints: [{JOINT.replace("name: a", "name: 3")}]}}', 'robot.joints[0].name',
     'must be a name'),
    (f'robot: {{joints: [{JOINT}, {JOINT}]}}', 'robot.joints', 'duplicate'),
    (f'robot: {{name: [x], joints: [{JOINT}]}}', 'robot.name', 'must be a name'),
])
def test_bad_file_names_file_and_field(tmp_path, text, field, reason):
    path = tmp_path / 'robot.yaml'
    path.write_text(text)
    with pytest.raises(DescriptionError) as info:
        load_robot_joints(path)
    assert info.value.field == field and reason in info.value.reason
    assert str(info.value).startswith(f'{path}: {field}: ')


def test_missing_file_is_named(tmp_path):
    with pytest.raises(DescriptionError, match='cannot read the file') as info:
        load_robot_joints(tmp_path / 'none.yaml')
    assert info.value.path == str(tmp_path / 'none.yaml')


def test_parse_without_a_file_names_the_given_path():
    robot = parse_robot_joints('memory.yaml', {'joints': [
        {'name': 'a', 'kind': 'translation', 'position_limits': [0, 1], 'velocity_max': 1,
         'acceleration_max': 1}]})
    assert robot.name == 'memory' and robot.joints[0].position_max == 1.0
