"""Bring-up files: the shipped one is complete and ordered; bad ones name the field."""
from pathlib import Path
import re

import pytest

from ctr_control.bringup import BringupError, load_bringup

CONFIG = Path(__file__).resolve().parents[3] / 'config'


def test_shipped_bringup_lists_the_loop_with_the_driver_last():
    nodes, checks, tracking, diagnostics_ok, rates = load_bringup(CONFIG / 'bringup.yaml')
    names = [n.name for n in nodes]
    assert names[-1] == 'can_motor_driver'
    assert {'haptic_sim', 'teleop', 'sim_robot', 'sensor_ingest', 'adaptive_estimator',
            'cppr_shape_service'} <= set(names)
    assert all(n.params_files and all(p.is_file() for p in n.params_files) for n in nodes)
    assert set(diagnostics_ok) <= set(names)
    kinds = {c.kind for c in checks}
    assert kinds == {'topic', 'service'}
    # relative names: /sim/tip_pose and /haptic/measured_cp in the root namespace
    assert tracking == {'actual': 'sim/tip_pose', 'goal': 'haptic/measured_cp',
                        'within_m': 0.005, 'hold_s': 3.0}


@pytest.mark.parametrize('smoke, needle', [
    ('  tracking: {actual: /a, goal: /b}\n', 'smoke.tracking'),
    ('  topics:\n    - {name: /x}\n', 'smoke.topics[0]'),
])
def test_bad_smoke_section_named(tmp_path, smoke, needle):
    path = tmp_path / 'b.yaml'
    path.write_text('nodes:\n  - {name: a, executable: a}\nsmoke:\n' + smoke)
    with pytest.raises(BringupError, match=needle.replace('[', r'\[').replace(']', r'\]')):
        load_bringup(path)


def test_shipped_bringup_stops_the_driver_last():
    nodes, *_ = load_bringup(CONFIG / 'bringup.yaml')
    assert [n.name for n in nodes if n.stop_last] == ['can_motor_driver']


def test_stop_last_must_be_a_boolean(tmp_path):
    path = tmp_path / 'b.yaml'
    path.write_text('nodes:\n  - {name: a, executable: a, stop_last: yes please}\n')
    with pytest.raises(BringupError, match=r'nodes\[0\]\.stop_last'):
        load_bringup(path)


def test_shipped_rate_check_names_loop_statuses_of_listed_nodes():
    nodes, _, _, _, rates = load_bringup(CONFIG / 'bringup.yaml')
    names = {n.name for n in nodes}
    assert rates is not None and rates.min_fraction == 0.95
    assert {s.split(':')[0] for s in rates.statuses} <= names


@pytest.mark.parametrize('rates, needle', [
    ('  rates: {statuses: []}\n', "smoke.rates: needs a non-empty 'statuses' list"),
    ("  rates: {statuses: ['a: loop'], min_fraction: 1.5}\n", 'smoke.rates.min_fraction'),
    ("  rates: {statuses: ['a: loop'], enforce: maybe}\n", 'smoke.rates.enforce'),
])
def test_bad_rate_check_named(tmp_path, rates, needle):
    path = tmp_path / 'b.yaml'
    path.write_text('nodes:\n  - {name: a, executable: a}\nsmoke:\n' + rates)
    with pytest.raises(BringupError, match=re.escape(needle)):
        load_bringup(path)


def test_parameter_files_in_order_and_named_when_missing(tmp_path):
    (tmp_path / 'robot.yaml').write_text('x: {ros__parameters: {}}\n')
    (tmp_path / 'sim.yaml').write_text('x: {ros__parameters: {}}\n')
    path = tmp_path / 'b.yaml'
    path.write_text('nodes:\n  - {name: x, executable: x, params_files: [robot.yaml, sim.yaml]}\n')
    nodes, *_ = load_bringup(path)
    assert nodes[0].params_files == (tmp_path / 'robot.yaml', tmp_path / 'sim.yaml')
    path.write_text('nodes:\n  - {name: x, executable: x, params_files: [robot.yaml, no.yaml]}\n')
    with pytest.raises(BringupError, match=r'nodes\[0\]\.params_files: .*no\.yaml does not exist'):
        load_bringup(path)
    path.write_text('nodes:\n  - {name: x, executable: x, params_file: robot.yaml, '
                    'params_files: [sim.yaml]}\n')
    with pytest.raises(BringupError, match='not both'):
        load_bringup(path)
