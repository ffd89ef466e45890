"""run_node in a process of its own: an exception in a callback stops motion first, exit 1."""
from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest

pytestmark = pytest.mark.ros

NODE = textwrap.dedent('''
    import sys
    from rclpy.node import Node
    from ctr_common.node_runner import run_node

    class Failing(Node):
        NODE_NAME = 'failing'
        PARAMETERS = ()

        def __init__(self):
            super().__init__(self.NODE_NAME)
            self.ticks = 0
            self.create_timer(0.01, self._tick)

        def _tick(self):
            self.ticks += 1
            if self.ticks == 5:
                raise RuntimeError('boom in tick 5')

        def on_shutdown(self):
            print(f'on_shutdown after {self.ticks} ticks', flush=True)

    sys.exit(run_node(Failing, ['failing']))
''')


def test_an_exception_in_a_callback_stops_the_node_via_on_shutdown_with_status_1():
    pytest.importorskip('rclpy', reason='rclpy not importable: source env.sh')
    env = dict(os.environ, ROS_DOMAIN_ID=str(101 + os.getpid() % 100))
    done = subprocess.run([sys.executable, '-c', NODE], capture_output=True, text=True,
                          timeout=60, env=env)
    assert done.returncode == 1, done.stderr
    assert done.stdout.strip() == 'on_shutdown after 5 ticks'      # at once, not later
    assert 'failing: error: stopped after an exception in a callback' in done.stderr
    assert 'RuntimeError: boom in tick 5' in done.stderr
