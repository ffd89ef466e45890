"""PeriodicThread: absolute deadlines, missed slots skipped and counted, errors kept."""
from __future__ import annotations

import pytest

from ctr_common import periodic
from ctr_common.periodic import PeriodicThread


class FakeTime:
    """A clock that only sleeping and the cycles themselves move."""

    def __init__(self):
        self.now = 100.0
        self.sleeps: list[float] = []

    def clock(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.sleeps.append(seconds)
        self.now += seconds


def _run(loop: PeriodicThread) -> None:
    loop._running.set()
    loop._run()                  # on this thread: deterministic with the fake clock


def test_cycles_keep_absolute_deadlines_and_skip_missed_slots(monkeypatch):
    fake = FakeTime()
    monkeypatch.setattr(periodic.time, 'sleep', fake.sleep)
    durations = [0.2e-3, 0.3e-3, 3.5e-3, 0.1e-3, 0.1e-3]     # the third overruns 3.5 periods
    starts: list[float] = []

    def cycle():
        starts.append(fake.now)
        fake.now += durations[len(starts) - 1]
        if len(starts) == len(durations):
            loop._running.clear()
    loop = PeriodicThread(cycle, 1e-3, 'test', clock=fake.clock)
    _run(loop)
    # on the grid t0 + k T: no drift from the cycles' own durations; the long cycle ends at
    # 5.5 ms: slots 3 and 4 are skipped (no burst), slot 5's cycle starts at once (late) and
    # the next is back on the grid at 6 ms
    assert [round((s - 100.0) * 1e3, 9) for s in starts] == [0.0, 1.0, 2.0, 5.5, 6.0]
    assert loop.stats.cycles == 5
    summary = loop.stats.summary()
    assert summary.overruns == 3          # the long cycle itself and the two skipped slots
    assert summary.late_starts == 1       # slot 5's cycle, 3.5 ms after the one before


def test_an_exception_ends_the_loop_and_is_kept_and_reported(monkeypatch):
    fake = FakeTime()
    monkeypatch.setattr(periodic.time, 'sleep', fake.sleep)
    reported = []
    calls = []

    def cycle():
        calls.append(1)
        if len(calls) == 3:
            raise RuntimeError('publisher gone')
    loop = PeriodicThread(cycle, 1e-3, 'test', clock=fake.clock, on_error=reported.append)
    with pytest.raises(RuntimeError, match='publisher gone'):     # re-raised: its traceback
        _run(loop)
    assert len(calls) == 3
    assert isinstance(loop.error, RuntimeError) and reported == [loop.error]


def test_a_period_that_is_not_positive_is_refused():
    with pytest.raises(ValueError, match='period_s must be positive'):
        PeriodicThread(lambda: None, 0.0, 'test')


def test_the_thread_runs_calls_setup_on_itself_and_stops():
    import threading

    seen = {}
    ran = threading.Event()

    def setup():
        seen['thread'] = threading.current_thread().name

    loop = PeriodicThread(ran.set, 1e-3, 'servo-under-test', thread_setup=setup)
    loop.start()
    try:
        assert ran.wait(10.0)
        assert loop.running and seen['thread'] == 'servo-under-test'
    finally:
        loop.stop()
    assert not loop.running
