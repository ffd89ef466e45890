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


def _run_in_a_process(script: str, domain_offset: int) -> subprocess.CompletedProcess:
    """Run ``script`` with ``python -c`` on a ROS domain of its own; return what it did."""
    pytest.importorskip('rclpy', reason='rclpy not importable: source env.sh')
    env = dict(os.environ, ROS_DOMAIN_ID=str(101 + (os.getpid() + domain_offset) % 100))
    return subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                          timeout=60, env=env)


TALKER = textwrap.dedent('''
    import sys, threading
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
''')

TWO_NODES = TALKER + textwrap.dedent('''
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
    done = _run_in_a_process(TWO_NODES, domain_offset=7)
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


def test_nodes_are_grouped_by_their_executor_thread_and_the_main_group_always_exists():
    from ctr_common.node_runner import executor_groups

    class Main:
        pass

    class Chain:
        EXECUTOR_THREAD = 'chain'

    a, b, c = Main(), Chain(), Chain()
    assert executor_groups([('a', a), ('b', b), ('c', c)]) == {'': [a], 'chain': [b, c]}
    # nodes of one named group only (a container of the chain alone): the main thread
    assert executor_groups([('b', b), ('c', c)]) == {'': [b, c]}


SIDE_THREAD = TALKER + textwrap.dedent('''
    class Chain(Node):
        NODE_NAME = 'chain'
        PARAMETERS = ()
        EXECUTOR_THREAD = 'chain'

        def __init__(self, **kwargs):
            super().__init__(self.NODE_NAME, **kwargs)
            self.create_subscription(Int32, 'numbers', self._on_number, 10)
            self.heard = 0

        def _on_number(self, msg):
            self.heard += 1
            if self.heard == 5:
                print(f'chain on {threading.current_thread().name}, main thread: '
                      f'{threading.current_thread() is threading.main_thread()}', flush=True)
                raise RuntimeError('boom on the chain thread')

        def on_shutdown(self):
            print(f'chain shut down on the main thread: '
                  f'{threading.current_thread() is threading.main_thread()}', flush=True)

    sys.exit(run_nodes([NodeSpec(Talker, ('--ros-args',)), NodeSpec(Chain, ('--ros-args',))],
                       ['container']))
''')


def test_a_side_executor_thread_runs_its_nodes_and_its_exception_stops_the_process():
    """A node of another EXECUTOR_THREAD spins on its own thread; its failure stops all."""
    done = _run_in_a_process(SIDE_THREAD, domain_offset=13)
    assert done.returncode == 1, done.stderr
    assert done.stdout.splitlines() == [
        'chain on ctr-chain, main thread: False',
        'chain shut down on the main thread: True',      # newest first, after the thread
        '/talker shut down'], done.stdout
    assert 'RuntimeError: boom on the chain thread' in done.stderr
    assert 'stopped after an exception in a callback' in done.stderr
