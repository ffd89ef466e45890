"""Session-wide test setup: a DDS domain of its own, and no shared-memory leftovers.

Node tests (in-process rclpy and node subprocesses) would otherwise see the traffic of a
stack, or of another test run, on the same machine and the default domain 0.

Fast DDS (rmw_fastrtps_cpp, the default RMW) keeps shared-memory segments and ports in
/dev/shm; a process that is killed (as the tests' failure paths and a crashed node do) leaves
them behind, and Fast DDS documents such zombies as a cause of stalled or lost delivery.
``fastdds shm clean`` removes only those no live process holds, so it is safe beside a
running stack; the session starts with it.

The tests' nodes also talk over UDP only (``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``, Fast DDS
>= 2.13). In 3 of about 160 stack runs of the suite on a loaded machine (load 10-16) the
supervisor stopped receiving ``/diagnostics`` while every process sat idle in its executor's
wait (py-spy dumps of all of them: nothing blocked), which fits Fast DDS's shared-memory
transport giving up on a reader whose process stalled. Suspected, not proven;
docs/architecture.md ("Open problems") has the figures and what UDP-only runs showed.
"""
import os
import shutil
import subprocess
import time

import pytest

os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
os.environ.setdefault('FASTDDS_BUILTIN_TRANSPORTS', 'UDPv4')


def pytest_sessionstart(session):
    """Remove Fast DDS shared-memory segments and ports that no live process holds."""
    fastdds = shutil.which('fastdds')
    if fastdds is not None:
        subprocess.run([fastdds, 'shm', 'clean'], capture_output=True, timeout=60,
                       check=False)


@pytest.fixture
def rclpy_context():
    """An initialised rclpy context of its own, shut down after the test."""
    rclpy = pytest.importorskip('rclpy', reason='rclpy not importable: source env.sh')
    try:
        import ctr_interfaces.msg  # noqa: F401
    except ImportError as exc:
        pytest.skip(f'ctr_interfaces not built ({exc}): run tools/bootstrap.sh, source env.sh')
    context = rclpy.Context()
    rclpy.init(context=context)
    yield context
    context.try_shutdown()


@pytest.fixture
def spin_until():
    """Return ``spin(executor, predicate, timeout_s=5.0) -> bool``: spin until it holds."""
    def spin(executor, predicate, timeout_s=5.0):
        deadline = time.monotonic() + timeout_s
        while not predicate() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
        return predicate()
    return spin
