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
            import gc
            print(f'on_shutdown after {self.ticks} ticks', flush=True)
            print(f'frozen while running: {gc.get_freeze_count() > 0}', flush=True)

    status = run_node(Failing, ['failing'])
    import gc
    print(f'frozen after: {gc.get_freeze_count()}', flush=True)
    sys.exit(status)
''')


def test_an_exception_in_a_callback_stops_the_node_via_on_shutdown_with_status_1():
    pytest.importorskip('rclpy', reason='rclpy not importable: source env.sh')
    env = dict(os.environ, ROS_DOMAIN_ID=str(101 + os.getpid() % 100))
    done = subprocess.run([sys.executable, '-c', NODE], capture_output=True, text=True,
                          timeout=60, env=env)
    assert done.returncode == 1, done.stderr
    assert done.stdout.splitlines() == [
        'on_shutdown after 5 ticks',                 # at once, not later
        'frozen while running: True',                # start-up objects out of the collector
        'frozen after: 0']                           # and back in it for the teardown
    assert 'failing: error: stopped after an exception in a callback' in done.stderr
    assert 'RuntimeError: boom in tick 5' in done.stderr


TWO_NODES = textwrap.dedent('''
    import sys
    from rclpy.node import Node
    from std_msgs.msg import Int32
    from ctr_common.node_runner import NodeSpec, run_nodes

    class Talker(Node):
        NODE_NAME = 'talker'
        PARAMETERS = ()

        def __init__(self, **kwargs):
            super().__init__(self.NODE_NAME, **kwargs)
            self.count = 0
            self.pub = self.create_publisher(Int32, 'numbers', 10)
            self.create_timer(0.01, self._tick)

        def _tick(self):
            self.count += 1
            self.pub.publish(Int32(data=self.count))

        def on_shutdown(self):
            print(f'{self.get_fully_qualified_name()} shut down', flush=True)

    class Listener(Node):
        NODE_NAME = 'listener'
        PARAMETERS = ()

        def __init__(self, **kwargs):
            super().__init__(self.NODE_NAME, **kwargs)
            self.heard = []
            self.create_subscription(Int32, 'numbers', self._on_number, 10)

        def _on_number(self, msg):
            self.heard.append(msg.data)
            if len(self.heard) == 5:
                raise RuntimeError(f'boom after hearing {self.heard}')

        def on_shutdown(self):
            print(f'{self.get_fully_qualified_name()} shut down', flush=True)

    sys.exit(run_nodes([NodeSpec(Talker, ('--ros-args', '-r', '__node:=talker_a',
                                          '-r', '__ns:=/robot_a')),
                        NodeSpec(Listener, ('--ros-args', '-r', '__ns:=/robot_a'))],
                       ['container']))
''')


def test_nodes_sharing_a_process_talk_and_all_stop_via_on_shutdown_on_one_exception():
    """Each node gets its own --ros-args; one failing callback stops both, newest first."""
    pytest.importorskip('rclpy', reason='rclpy not importable: source env.sh')
    env = dict(os.environ, ROS_DOMAIN_ID=str(101 + (os.getpid() + 7) % 100))
    done = subprocess.run([sys.executable, '-c', TWO_NODES], capture_output=True, text=True,
                          timeout=60, env=env)
    assert done.returncode == 1, done.stderr
    # the remaps applied to one node each; shutdown in reverse order of construction
    assert done.stdout.split('\n')[:2] == ['/robot_a/listener shut down',
                                            '/robot_a/talker_a shut down'], done.stdout
    assert 'talker_a, listener: error: stopped after an exception in a callback' in done.stderr
    assert 'RuntimeError: boom after hearing [' in done.stderr


def test_nodes_needing_different_executors_cannot_share_a_process():
    from ctr_common.node_runner import executor_kind
    from ctr_common.params import ParameterError

    class Events:
        NODE_NAME = 'a'

    class Single:
        NODE_NAME = 'b'
        EXECUTOR = 'single'

    assert executor_kind([Events, Events]) is None
    assert executor_kind([Single]) == 'single'
    with pytest.raises(ParameterError, match='different executors cannot share a process: '
                                             'a events, b single'):
        executor_kind([Events, Single])
