"""Robot and bus descriptions: the shipped files, and bad input named by file and field."""
import pytest

from ctr_hw_can.config import default_eds_path
from ctr_hw_can.description import (
    DescriptionError,
    described_joints,
    joints_from_descriptions,
    load_bus_description,
    load_robot_description,
    resolve,
)

pytest.importorskip('ctr_models')

GOOD_JOINT = ('{name: a, kind: rotation, position_limits: [-1.0, 1.0], velocity_max: 1.0, '
              'acceleration_max: 1.0, encoder_counts_per_rev: 4096, gear_ratio: 1.0, '
              'lead_screw_pitch_m: 0.0}')


def test_shipped_descriptions_join():
    robot = load_robot_description('robot/seed002.yaml')
    bus = load_bus_description('bus/seed002.yaml')
    assert robot.joint_names == ('tube1_rotation', 'tube2_rotation', 'tube3_rotation',
                                 'outer_translation', 'tube3_translation')
    joints, drives = joints_from_descriptions(robot, bus, [25.0] * 5)
    assert [j.node_id for j in joints] == [1, 2, 3, 4, 5]
    assert joints[3].position_min == -0.05 and joints[3].counts_per_unit == 2.048e6
    assert drives[0].eds == str(default_eds_path()) and drives[0].feedback[2] == 0x6077
    assert bus.master_node_id == 127


@pytest.mark.parametrize('text, field, reason', [
    ('robot: {joints: []}', 'robot.joints', 'at least one'),
    (f'robot: {{joints: [{GOOD_JOINT.replace("rotation", "swivel")}]}}', 'robot.joints[0].kind',
     'must be one of'),
    (f'robot: {{joints: [{GOOD_JOINT.replace("[-1.0, 1.0]", "[1.0, -1.0]")}]}}',
     'robot.joints[0].position_limits', 'below'),
    (f'robot: {{joints: [{GOOD_JOINT.replace("gear_ratio: 1.0", "gear_ratio: -2")}]}}',
     'robot.joints[0].gear_ratio', '> 0'),
    (f'robot: {{joints: [{GOOD_JOINT.replace("name: a,", "name: a, colour: red,")}]}}',
     'robot.joints[0].colour', 'unknown key'),
    (f'robot: {{joints: [{GOOD_JOINT}, {GOOD_JOINT}]}}', 'robot.joints', 'duplicate'),
    (f'robot: {{joints: [{GOOD_JOINT.replace("encoder_counts_per_rev: 4096, ", "")}]}}',
     'robot.joints[0].encoder_counts_per_rev', 'missing'),
    (f'robot: {{joints: [{GOOD_JOINT.replace("kind: rotation", "kind: translation")}]}}',
     'robot.joints[0].lead_screw_pitch_m', 'for a translation'),
    (f'robot: {{joints: [{GOOD_JOINT.replace("velocity_max: 1.0, ", "")}]}}',
     'robot.joints[0].velocity_max', 'missing'),
    ('robot: [1, 2', 'robot', 'invalid YAML'),
])
def test_bad_robot_description_names_file_and_field(tmp_path, text, field, reason):
    path = tmp_path / 'robot.yaml'
    path.write_text(text)
    with pytest.raises(DescriptionError) as info:
        load_robot_description(path)
    assert info.value.field == field and reason in info.value.reason
    assert str(path) in str(info.value)


def test_the_joint_part_is_ctr_models_reading():
    """One reading of the file: the joint part is ctr_models.robot_description's."""
    from ctr_models.robot_description import load_robot_joints

    robot = load_robot_description('robot/seed002.yaml')
    shared = load_robot_joints(resolve('robot/seed002.yaml'))
    assert (robot.name, robot.path, robot.joint_names) == (shared.name, shared.path,
                                                           shared.joint_names)
    keys = ('name', 'kind', 'position_min', 'position_max', 'velocity_max', 'acceleration_max')
    assert [[getattr(j, k) for k in keys] for j in robot.joints] == [
        [getattr(j, k) for k in keys] for j in shared.joints]
    assert [j.following_error_window for j in robot.joints] == [0.0] * 5   # optional keys


@pytest.mark.parametrize('text, field, reason', [
    ('bus: {drives: [{joint: a, node_id: 128}]}', 'bus.drives[0].node_id', '1..127'),
    ('bus: {drives: [{joint: a, node_id: 1}, {joint: b, node_id: 1}]}', 'bus.drives',
     'collide'),
    ('bus: {master_node_id: 1, drives: [{joint: a, node_id: 1}]}', 'bus.drives', 'collide'),
    ('bus: {drives: [{joint: a, node_id: 1, device: nowhere.eds}]}', 'bus.drives[0].device',
     'no such file'),
    ('bus: {drives: [{joint: a, node_id: 1, feedback: [0x6064, 0x6041]}]}',
     'bus.drives[0].feedback', 'must start with'),
    ('bus: {drives: [{joint: a, node_id: 1, velocity_unit: furlong/fortnight}]}',
     'bus.drives[0].velocity_unit', 'must be one of'),
])
def test_bad_bus_description_names_file_and_field(tmp_path, text, field, reason):
    path = tmp_path / 'bus.yaml'
    path.write_text(text)
    with pytest.raises(DescriptionError) as info:
        load_bus_description(path)
    assert info.value.field == field and reason in info.value.reason


def test_robot_and_bus_must_agree(tmp_path):
    robot = tmp_path / 'robot.yaml'
    robot.write_text(f'robot: {{joints: [{GOOD_JOINT}]}}')
    bus = tmp_path / 'bus.yaml'
    bus.write_text('bus: {drives: [{joint: b, node_id: 1}]}')
    with pytest.raises(DescriptionError, match="unknown joint 'b'"):
        joints_from_descriptions(load_robot_description(robot), load_bus_description(bus), [1])
    bus.write_text('bus: {drives: [{joint: a, node_id: 1}]}')
    joints, _ = joints_from_descriptions(load_robot_description(robot),
                                         load_bus_description(bus), [2.0])
    assert joints[0].position_gain == 2.0 and joints[0].node_id == 1


def test_arrays_beside_a_description_are_refused():
    values = {'robot_description': 'robot/seed002.yaml', 'bus_description': 'bus/seed002.yaml',
              'node_ids': [1, 2, 3, 4, 6]}
    with pytest.raises(DescriptionError) as info:
        described_joints(values, {'node_ids': [1, 2, 3, 4, 5]})
    assert info.value.field == 'node_ids' and 'remove node_ids' in info.value.reason
    values.pop('node_ids')
    values.pop('bus_description')
    with pytest.raises(DescriptionError, match='needs a bus_description'):
        described_joints(values, {})
