"""Real-time settings of a loop thread: applied to the calling thread only, refusals named."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import threading

import pytest

from ctr_common.realtime import apply_process_nice, apply_realtime, describe_current_thread


def _in_thread(func):
    """Run ``func`` on a fresh thread (never change the test runner's own scheduling)."""
    out = {}
    thread = threading.Thread(target=lambda: out.update(value=func()))
    thread.start()
    thread.join()
    return out['value']


def _fifo_permitted() -> bool:
    def probe():
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
            return True
        except OSError:
            return False
    return _in_thread(probe)


def test_nothing_requested_changes_nothing():
    before = describe_current_thread()
    assert _in_thread(lambda: (apply_realtime(), describe_current_thread())) == ([], before)


@pytest.mark.skipif(not _fifo_permitted(), reason='SCHED_FIFO not permitted for this user')
def test_priority_and_affinity_apply_to_the_calling_thread_only():
    main_before = describe_current_thread()
    problems, described = _in_thread(lambda: (apply_realtime(7, [0]), describe_current_thread()))
    assert problems == []
    assert described == 'SCHED_FIFO 7, CPUs [0]'
    assert describe_current_thread() == main_before      # this thread untouched


@pytest.mark.skipif(not _fifo_permitted(), reason='SCHED_FIFO not permitted for this user')
def test_a_thread_shared_by_loops_keeps_the_highest_priority_asked_for():
    """In a container several nodes' loops share one thread: a later, lower request keeps it."""
    def ask(*priorities):
        return [(apply_realtime(p), describe_current_thread().split(',')[0])
                for p in priorities]
    assert _in_thread(lambda: ask(70, 80, 60)) == [([], 'SCHED_FIFO 70'), ([], 'SCHED_FIFO 80'),
                                                   ([], 'SCHED_FIFO 80')]


def test_a_cpu_that_does_not_exist_is_refused_by_name():
    cpu = os.cpu_count() + 100
    problems = _in_thread(lambda: apply_realtime(0, [cpu]))
    assert len(problems) == 1 and f'CPU affinity [{cpu}] refused' in problems[0]
    assert 'runs on any CPU' in problems[0]


@pytest.mark.skipif(shutil.which('setpriv') is None, reason='setpriv (util-linux) not found')
def test_refused_priority_and_memory_lock_are_named_with_the_fix():
    """Without CAP_SYS_NICE and CAP_IPC_LOCK (dropped from the bounding set by setpriv)."""
    code = ('from ctr_common.realtime import apply_realtime; '
            'print("\\n".join(apply_realtime(50, lock_memory=True, nice=-5)))')
    result = subprocess.run(['setpriv', '--bounding-set', '-sys_nice,-ipc_lock',
                             sys.executable, '-c', code], capture_output=True, text=True,
                            timeout=60)
    if result.returncode != 0 and 'setpriv' in result.stderr:
        pytest.skip(f'setpriv cannot drop capabilities here: {result.stderr.strip()}')
    assert result.returncode == 0, result.stderr
    problems = result.stdout.strip().splitlines()
    assert len(problems) == 3, result.stdout
    assert 'SCHED_FIFO priority 50 refused' in problems[0] and 'CAP_SYS_NICE' in problems[0]
    assert 'mlockall refused' in problems[1] and 'CAP_IPC_LOCK' in problems[1]
    assert problems[2].startswith('nice -5 refused') and 'CAP_SYS_NICE' in problems[2]


def _nice_permitted() -> bool:
    def probe():
        try:
            os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), -1)
            return True
        except OSError:
            return False
    return _in_thread(probe)


_NICE_CHILD = '''
import json, os, threading
from ctr_common.realtime import apply_process_nice, describe_current_thread
def nice():
    return os.getpriority(os.PRIO_PROCESS, threading.get_native_id())
release, seen = threading.Event(), {}
def early():                  # started before: set through /proc/self/task
    release.wait(); seen['early'] = nice()
def favoured():               # already more favourable than asked: keeps its value
    os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), -7)
    release.wait(); seen['favoured'] = nice()
threads = [threading.Thread(target=early), threading.Thread(target=favoured)]
for t in threads: t.start()
problems = apply_process_nice(-3)
late = threading.Thread(target=lambda: seen.update(late=nice()))   # inherits
threads.append(late); late.start(); release.set()
for t in threads: t.join()
print(json.dumps(dict(problems=problems, main=nice(), described=describe_current_thread(),
                      **seen)))
'''


@pytest.mark.skipif(not _nice_permitted(), reason='lowering the nice value not permitted')
def test_process_nice_reaches_every_thread_before_and_after_and_keeps_a_lower_one():
    """In a child process: the test runner's own threads keep their nice value."""
    result = subprocess.run([sys.executable, '-c', _NICE_CHILD], capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    got = json.loads(result.stdout)
    assert got['problems'] == []
    assert (got['main'], got['early'], got['late'], got['favoured']) == (-3, -3, -3, -7)
    assert got['described'].startswith('SCHED_OTHER 0, nice -3, CPUs [')


def test_process_nice_zero_changes_no_thread():
    before = os.getpriority(os.PRIO_PROCESS, threading.get_native_id())
    assert apply_process_nice(0) == []
    assert os.getpriority(os.PRIO_PROCESS, threading.get_native_id()) == before
