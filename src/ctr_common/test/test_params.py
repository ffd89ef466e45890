"""Parameter specs and parameter-file validation (no ROS needed)."""
from __future__ import annotations

import pytest

from ctr_common.params import (
    ParameterError,
    ParameterSpec,
    check_parameter_files,
    check_parameters,
    load_parameter_file,
)

SPECS = (
    ParameterSpec('rate_hz', 240.0, 'rate', min=1.0, max=1000.0),
    ParameterSpec('channel', 'vcan0', 'CAN channel'),
    ParameterSpec('node_ids', [1, 2, 3], 'ids', min=1, max=127, length=-1),
    ParameterSpec('gains', [1.0, 0.1], 'gains', length=2),
    ParameterSpec('enabled', True, 'flag'),
    ParameterSpec('mode', 'velocity', 'mode', choices=('velocity', 'position')),
    ParameterSpec('limits.max_velocity', 0.5, 'nested', min=0.0),
)


def test_integer_accepted_for_float_and_coerced():
    assert check_parameters({'rate_hz': 100}, SPECS) == {'rate_hz': 100.0}
    assert isinstance(check_parameters({'rate_hz': 100}, SPECS)['rate_hz'], float)


@pytest.mark.parametrize('values, field, reason', [
    ({'rate_hz': 'fast'}, 'rate_hz', "expected float, got 'fast'"),
    ({'rate_hz': 0.5}, 'rate_hz', 'must be >= 1.0'),
    ({'rate_hz': float('nan')}, 'rate_hz', 'must be finite'),
    ({'rate_hz': True}, 'rate_hz', 'expected float'),
    ({'node_ids': [1, 200]}, 'node_ids[1]', 'must be <= 127'),
    ({'node_ids': []}, 'node_ids', 'must not be empty'),
    ({'gains': [1.0]}, 'gains', 'expected 2 values, got 1'),
    ({'enabled': 'yes'}, 'enabled', 'expected true or false'),
    ({'mode': 'torque'}, 'mode', "must be one of ['velocity', 'position']"),
    ({'chanel': 'can0'}, 'chanel', 'unknown parameter'),
])
def test_invalid_values_name_field_and_reason(values, field, reason):
    with pytest.raises(ParameterError) as info:
        check_parameters(values, SPECS, source='x.yaml')
    assert info.value.field == field
    assert reason in info.value.reason
    assert str(info.value).startswith(f'x.yaml: {field}: ')


def test_file_for_this_node_nested_and_wildcard(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text('/**:\n  ros__parameters:\n    enabled: false\n'
                    'driver:\n  ros__parameters:\n    rate_hz: 500.0\n'
                    '    limits:\n      max_velocity: 0.25\n'
                    'other_node:\n  ros__parameters:\n    whatever: 1\n')
    values = check_parameter_files([str(path)], 'driver', SPECS)
    assert values == {'enabled': False, 'rate_hz': 500.0, 'limits.max_velocity': 0.25}
    # The other node's unknown key does not concern this node.
    assert load_parameter_file(path, 'other_node') == {'enabled': False, 'whatever': 1}


def test_later_file_overrides_earlier(tmp_path):
    a, b = tmp_path / 'a.yaml', tmp_path / 'b.yaml'
    a.write_text('driver:\n  ros__parameters:\n    rate_hz: 500.0\n    channel: can0\n')
    b.write_text('driver:\n  ros__parameters:\n    rate_hz: 250.0\n')
    assert check_parameter_files([str(a), str(b)], 'driver', SPECS) == {
        'rate_hz': 250.0, 'channel': 'can0'}


def test_error_names_the_file_of_the_bad_value(tmp_path):
    good, bad = tmp_path / 'good.yaml', tmp_path / 'bad.yaml'
    good.write_text('driver:\n  ros__parameters:\n    rate_hz: 500.0\n')
    bad.write_text('driver:\n  ros__parameters:\n    gains: [1.0, 2.0, 3.0]\n')
    with pytest.raises(ParameterError) as info:
        check_parameter_files([str(good), str(bad)], 'driver', SPECS)
    assert info.value.source == str(bad) and info.value.field == 'gains'


@pytest.mark.parametrize('text, needle', [
    ('driver: [1, 2\n', 'invalid YAML at line'),
    ('- a\n- b\n', 'expected a mapping of node names'),
    ('driver:\n  rate_hz: 1.0\n', "'ros__parameters'"),
    ('driver:\n  ros__parameters: 3\n', 'driver.ros__parameters: expected a mapping'),
])
def test_malformed_files(tmp_path, text, needle):
    path = tmp_path / 'f.yaml'
    path.write_text(text)
    with pytest.raises(ParameterError) as info:
        load_parameter_file(path, 'driver')
    assert needle in str(info.value) and str(path) in str(info.value)


def test_array_spec_needs_typed_default():
    spec = ParameterSpec('x', [], 'empty')
    with pytest.raises(TypeError, match='array default must not be empty'):
        _ = spec.element_type


def test_yaml_1_2_numbers_are_floats_as_for_ros(tmp_path):
    """65e9 and 1.2e-3 are doubles for rcl's parser; PyYAML's YAML 1.1 reads them as text."""
    path = tmp_path / 'p.yaml'
    path.write_text('n:\n  ros__parameters:\n    rate_hz: 2.4e2\n    gains: [1e-3, 65e9]\n')
    values = check_parameter_files([path], 'n', SPECS)
    assert values['rate_hz'] == 240.0
    assert values['gains'] == [1e-3, 65e9]
