"""The hop benchmark measures each placement with messages actually delivered."""
from __future__ import annotations

import os
import re
import subprocess
import sys

import pytest

pytestmark = pytest.mark.ros


def test_each_placement_delivers_and_reports_its_cpu():
    pytest.importorskip('rclpy', reason='rclpy not importable: source env.sh')
    env = dict(os.environ, ROS_DOMAIN_ID=str(150 + (os.getpid() + 11) % 50))
    done = subprocess.run([sys.executable, '-m', 'ctr_common.hop_bench', '--seconds', '1',
                           '--rate', '200'], capture_output=True, text=True, timeout=120,
                          env=env)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith('machine: ')
    rows = re.findall(r'^(processes \(two\)|threads \(one process\)|executor \(one thread\)'
                      r'|processes, bytes)\s+([\d.]+)\s+([\d.]+)$', done.stdout, re.MULTILINE)
    assert [r[0] for r in rows] == ['processes (two)', 'threads (one process)',
                                    'executor (one thread)', 'processes, bytes'], done.stdout
    for _, cpu, hz in rows:
        assert float(cpu) > 0.0
        assert 100.0 < float(hz) < 250.0, done.stdout   # about the 200 Hz published
