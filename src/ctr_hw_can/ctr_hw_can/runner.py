"""Run the motor loop on its own thread at a fixed rate, with timing statistics.

The loop is scheduled on absolute deadlines t0 + k T (no drift); a cycle that starts more
than one period late skips the missed slots instead of bursting to catch up, and counts
them as overruns, as does a cycle whose own compute time exceeds the period.
"""
from __future__ import annotations

import collections
from collections.abc import Callable
from dataclasses import dataclass
import math
import threading
import time

from ctr_hw_can.driver import JointSample, MotorDriver

TIMING_WINDOW = 20_000


def _percentile(values: list[float], q: float) -> float:
    if not values:
        return math.nan
    ordered = sorted(values)
    rank = q / 100.0 * (len(ordered) - 1)
    low = math.floor(rank)
    high = min(low + 1, len(ordered) - 1)
    return ordered[low] + (ordered[high] - ordered[low]) * (rank - low)


@dataclass(frozen=True)
class LoopSummary:
    """Motor-loop timing over a window (seconds)."""

    configured_rate_hz: float
    achieved_rate_hz: float
    cycles: int
    overruns: int
    period_median_s: float
    period_p99_s: float
    period_max_s: float
    cycle_median_s: float
    cycle_p99_s: float
    cycle_max_s: float


class LoopTiming:
    """Periods between cycle starts and cycle compute times, with overrun counting."""

    def __init__(self, period_s: float, window: int = TIMING_WINDOW):
        self.period_s = period_s
        self.periods: collections.deque[float] = collections.deque(maxlen=window)
        self.cycle_times: collections.deque[float] = collections.deque(maxlen=window)
        self.cycles = 0
        self.overruns = 0
        self._first_start: float | None = None
        self._last_start: float | None = None
        self._lock = threading.Lock()       # recorded on the loop thread, read by others

    def record(self, start_s: float, end_s: float) -> None:
        """Record one cycle that ran from ``start_s`` to ``end_s``."""
        with self._lock:
            if self._last_start is not None:
                self.periods.append(start_s - self._last_start)
            else:
                self._first_start = start_s
            self._last_start = start_s
            self.cycle_times.append(end_s - start_s)
            self.cycles += 1
            if end_s - start_s > self.period_s:
                self.overruns += 1

    def add_missed(self, slots: int) -> None:
        """Count ``slots`` skipped deadlines as overruns."""
        with self._lock:
            self.overruns += slots

    def summary(self) -> LoopSummary:
        """Return the statistics so far."""
        with self._lock:
            periods, cycles = list(self.periods), list(self.cycle_times)
        elapsed = (self._last_start - self._first_start) if self.cycles > 1 else 0.0
        return LoopSummary(
            configured_rate_hz=1.0 / self.period_s,
            achieved_rate_hz=(self.cycles - 1) / elapsed if elapsed > 0 else math.nan,
            cycles=self.cycles, overruns=self.overruns,
            period_median_s=_percentile(periods, 50), period_p99_s=_percentile(periods, 99),
            period_max_s=max(periods, default=math.nan),
            cycle_median_s=_percentile(cycles, 50), cycle_p99_s=_percentile(cycles, 99),
            cycle_max_s=max(cycles, default=math.nan))


class MotorLoopRunner:
    """Call ``driver.step()`` every period on a background thread.

    ``on_sample`` gets every fresh :class:`JointSample` (from the loop thread);
    ``thread_setup`` runs first on the loop thread (real-time priority, CPU affinity:
    :func:`ctr_common.realtime.apply_realtime` applies to the calling thread only).
    """

    def __init__(self, driver: MotorDriver,
                 on_sample: Callable[[JointSample], None] | None = None,
                 clock: Callable[[], float] = time.monotonic,
                 thread_setup: Callable[[], None] | None = None,
                 timing_window: int = TIMING_WINDOW):
        self.driver = driver
        self.on_sample = on_sample
        self.thread_setup = thread_setup
        self.clock = clock
        self.period_s = driver.config.period_s
        self.timing = LoopTiming(self.period_s, timing_window)
        self.error: BaseException | None = None
        self._running = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        """Start the loop thread."""
        if self._thread is not None:
            return
        self._running.set()
        self._thread = threading.Thread(target=self._run, name='motor-loop', daemon=True)
        self._thread.start()

    def stop(self, timeout_s: float = 1.0) -> None:
        """Stop the loop thread and wait for it."""
        self._running.clear()
        if self._thread is not None:
            self._thread.join(timeout=timeout_s)
            self._thread = None

    @property
    def running(self) -> bool:
        """True while the loop thread runs."""
        return self._thread is not None and self._thread.is_alive()

    def _run(self) -> None:
        if self.thread_setup is not None:
            self.thread_setup()
        clock, period = self.clock, self.period_s
        deadline = clock()
        try:
            while self._running.is_set():
                start = clock()
                sample = self.driver.step()
                end = clock()
                self.timing.record(start, end)
                if sample is not None and self.on_sample is not None:
                    self.on_sample(sample)
                deadline += period
                late = clock() - deadline
                if late > period:
                    missed = math.floor(late / period)
                    self.timing.add_missed(missed)
                    deadline += missed * period
                delay = deadline - clock()
                if delay > 0:
                    time.sleep(delay)
        except BaseException as error:   # reported by the owner (node logs it, bench raises)
            self.error = error
            raise
