"""ctr-bringup and a lifecycle node whose configure is refused: the bring-up stops, naming it.

The CAN driver (simulated amplifiers) with a bus description that expects another product on
node 3: its configure transition is refused (identity 0x1018), the node stays unconfigured
with nothing enabled, and ctr-bringup stops every node and exits non-zero naming the node.
"""
from __future__ import annotations

from pathlib import Path
import subprocess

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
CONFIG = REPO_ROOT / 'config'

pytestmark = pytest.mark.ros


def test_refused_configure_stops_the_bringup_naming_the_node(node_env, tmp_path):
    bus = tmp_path / 'bus.yaml'
    bus.write_text((CONFIG / 'bus' / 'seed002.yaml').read_text().replace(
        'device: devices/', f'device: {CONFIG}/devices/').replace(
        '{joint: tube3_rotation, node_id: 3}',
        '{joint: tube3_rotation, node_id: 3, product_code: 0x7777}'))
    overlay = tmp_path / 'driver.yaml'
    overlay.write_text(f'can_motor_driver:\n  ros__parameters:\n    bus_description: {bus}\n')
    bringup = tmp_path / 'bringup.yaml'
    bringup.write_text(
        'nodes:\n'
        f'  - {{name: can_motor_driver, executable: can_motor_driver, params_files: '
        f'[{CONFIG / "can_motor_driver.yaml"}, {CONFIG / "can_motor_driver_sim.yaml"}, '
        f'{overlay}], stop_last: true, lifecycle: true}}\n')
    result = subprocess.run(['ctr-bringup', '--config', str(bringup)], env=node_env,
                            capture_output=True, text=True, timeout=180,
                            stdin=subprocess.DEVNULL)
    text = result.stdout + result.stderr
    assert result.returncode == 1, text[-3000:]
    assert '[bringup] can_motor_driver: lifecycle configure' in text
    assert 'node can_motor_driver: lifecycle configure refused (now unconfigured' in text, \
        text[-3000:]
    # the node's own reason: the drive, the object
    assert 'configure failed' in text and 'tube3_rotation (node 3)' in text and '0x1018' in text
    assert 'lifecycle activate' not in text and 'enabling drives' not in text
    assert '[bringup] can_motor_driver exited with status 0 (clean)' in text, text[-3000:]
