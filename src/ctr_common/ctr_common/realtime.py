"""Real-time settings of a loop thread, as ros2_control's controller_manager has them (no rclpy).

A node with a deadline loop declares :data:`REALTIME_PARAMETERS` and calls
:func:`apply_realtime` *from the loop thread itself* (Linux schedules threads, so the
priority and the CPU set apply to the calling thread only; the node's other threads, DDS's
among them, keep the normal scheduler):

- ``thread_priority`` > 0: SCHED_FIFO at that priority (1-99) for the loop thread, unless
  the thread already runs at a higher one (nodes sharing a thread, in a container);
- ``cpu_affinity``: the CPUs the loop thread may run on (empty: all);
- ``lock_memory``: ``mlockall(MCL_CURRENT | MCL_FUTURE)`` for the process, so no page fault
  stalls the loop on memory that was swapped out;
- ``process_nice`` < 0: every thread of the process (DDS's receive threads too) at that nice
  value of the normal scheduler (:func:`apply_process_nice`). For an event-driven chain
  that must keep up with its stream but whose work is not a deadline loop (seed 002's 240 Hz
  ingest and estimator): it then wins the CPU from the machine's other normally scheduled
  work, yet stays below every SCHED_FIFO loop, which it cannot delay.

Where the system refuses (no CAP_SYS_NICE / ``rtprio`` limit, no ``memlock`` limit, a CPU
that does not exist), each refused setting is returned as one line naming what is missing;
the node logs it once as a WARN and the loop runs anyway with what was granted.
"""
from __future__ import annotations

from collections.abc import Sequence
import ctypes
import os
import threading

from ctr_common.params import ParameterSpec

REALTIME_PARAMETERS = (
    ParameterSpec('thread_priority', 0, 'SCHED_FIFO priority of the loop thread (1-99; 0: '
                  'the normal scheduler).', min=0, max=99),
    ParameterSpec('cpu_affinity', [-1], 'CPUs the loop thread may run on ([-1]: all).',
                  length=-1, min=-1),
    ParameterSpec('lock_memory', False, 'Lock the process memory (mlockall) so that no page '
                  'fault stalls the loop.'),
    ParameterSpec('process_nice', 0, 'Nice value of all the process threads under the normal '
                  "scheduler (-20..0; 0: leave them as started): ahead of the machine's other "
                  'normal work, below every SCHED_FIFO loop.', min=-20, max=0),
)

_MCL_CURRENT, _MCL_FUTURE = 1, 2
_PR_SET_NAME = 15
# Threads whose OS name starts with this run simulated devices (drives, the truth stream):
# the stack benchmark counts their CPU to the simulators, not to the robot PC.
SIMULATOR_THREAD_PREFIX = 'sim-'


def name_os_thread(name: str) -> bool:
    """Give the calling thread ``name`` (at most 15 bytes) as its OS name; True if it took.

    Python 3.11 names its threads for itself only; the OS name is what ``top -H``,
    ``/proc/PID/task/TID/comm`` and the stack benchmark see.
    """
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(_PR_SET_NAME, name.encode()[:15], 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def apply_realtime(priority: int = 0, cpus: Sequence[int] = (), lock_memory: bool = False,
                   nice: int = 0) -> list[str]:
    """Apply the settings to the calling thread (and, for memory and nice, the process).

    Returns one line per setting that the system refused (empty: all granted).
    """
    problems = []
    cpus = [int(c) for c in cpus if int(c) >= 0]
    if cpus:
        try:
            os.sched_setaffinity(0, cpus)
        except (OSError, ValueError) as exc:
            problems.append(f'CPU affinity {cpus} refused ({exc}); the loop runs on any CPU')
    if priority > _fifo_priority_of_this_thread():
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(priority)))
        except (OSError, AttributeError) as exc:
            problems.append(f'SCHED_FIFO priority {priority} refused ({exc}): needs '
                            'CAP_SYS_NICE or an rtprio limit (docs/architecture.md, '
                            '"Real-time settings"); the loop runs with the normal scheduler')
    if lock_memory:
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.mlockall(_MCL_CURRENT | _MCL_FUTURE) != 0:
            err = ctypes.get_errno()
            problems.append(f'mlockall refused ({os.strerror(err)}): needs CAP_IPC_LOCK or a '
                            'memlock limit; memory stays pageable')
    return problems + apply_process_nice(nice)


def apply_process_nice(nice: int) -> list[str]:
    """Give every thread of this process the nice value ``nice`` (0: change nothing).

    Linux keeps a nice value per thread, and a new thread inherits its creator's: DDS's
    threads exist before a node reads its parameters, so each is set through
    ``/proc/self/task``; threads started later inherit the value. A thread that already runs
    at a lower (more favourable) value keeps it, as a shared loop thread keeps the highest
    SCHED_FIFO priority asked for. Returns one line if the system refused (lowering the nice
    value needs CAP_SYS_NICE or an ``RLIMIT_NICE``, e.g. ``@ctr - nice -10`` in
    /etc/security/limits.d).
    """
    if nice == 0:
        return []
    refused = []
    for tid in _threads_of_this_process():
        try:
            if os.getpriority(os.PRIO_PROCESS, tid) > nice:
                os.setpriority(os.PRIO_PROCESS, tid, int(nice))
        except ProcessLookupError:        # the thread ended meanwhile
            continue
        except OSError as exc:
            refused.append(exc)
    if refused:
        return [f'nice {nice} refused for {len(refused)} thread(s) ({refused[0]}): needs '
                'CAP_SYS_NICE or a nice limit (docs/architecture.md, "Real-time settings"); '
                'they keep their nice value']
    return []


def _threads_of_this_process() -> list[int]:
    try:
        return [int(tid) for tid in os.listdir('/proc/self/task')]
    except OSError:                       # no /proc: the calling thread alone
        return [threading.get_native_id()]


def _fifo_priority_of_this_thread() -> int:
    """Return the calling thread's SCHED_FIFO priority (0 under any other policy).

    A thread that already runs at a higher priority keeps it: in a container
    (:mod:`ctr_common.container`) several nodes' loops share one thread, which then runs
    at the highest priority any of them asks for.
    """
    try:
        if os.sched_getscheduler(0) == os.SCHED_FIFO:
            return os.sched_getparam(0).sched_priority
    except (OSError, AttributeError):
        pass
    return 0


def describe_current_thread() -> str:
    """Say how the calling thread is scheduled (policy, priority, CPUs) for diagnostics."""
    policy = os.sched_getscheduler(0)
    name = {os.SCHED_OTHER: 'SCHED_OTHER', os.SCHED_FIFO: 'SCHED_FIFO',
            os.SCHED_RR: 'SCHED_RR'}.get(policy, str(policy))
    priority = os.sched_getparam(0).sched_priority
    cpus = sorted(os.sched_getaffinity(0))
    nice = os.getpriority(os.PRIO_PROCESS, threading.get_native_id())
    niceness = f', nice {nice}' if nice and policy == os.SCHED_OTHER else ''
    return f'{name} {priority}{niceness}, CPUs {cpus}'
