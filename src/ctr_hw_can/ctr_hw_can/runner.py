"""Run the motor loop on its own thread at a fixed rate, with timing statistics.

The loop is scheduled on absolute deadlines t0 + k T (no drift); a cycle that starts more
than one period late skips the missed slots instead of bursting to catch up, and counts
them as overruns, as does a cycle whose own compute time exceeds the period.
"""
from __future__ import annotations

from collections.abc import Callable
import math
import threading
import time

from ctr_common.loop_stats import LoopStatistics
from ctr_hw_can.driver import JointSample, MotorDriver

TIMING_WINDOW = 20_000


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
        self.timing = LoopStatistics(self.period_s, timing_window)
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
