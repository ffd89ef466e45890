"""A loop on a thread of its own, on absolute deadlines, with timing statistics (no rclpy).

A device's servo loop (a haptic master's 1 kHz clock) keeps its own time: it should not
wait for whatever callback the executor runs at that moment, as an rclpy timer does, least
of all when other nodes share the executor's thread (``ctr_common.container``). The loop
runs on deadlines t0 + k T (no drift); a cycle that starts more than one period late skips
the missed slots instead of bursting to catch up and counts them as overruns
(:class:`ctr_common.loop_stats.LoopStatistics`), as the CAN driver's motor loop does
(``ctr_hw_can.runner``).

Python threads share the GIL: a process with such a thread lowers the interpreter's switch
interval (``sys.setswitchinterval``, 0.5 ms, as the driver does), or the waking loop may
wait up to 5 ms behind another thread's Python code.
"""
from __future__ import annotations

from collections.abc import Callable
import math
import sys
import threading
import time

from ctr_common.loop_stats import LoopStatistics
from ctr_common.realtime import name_os_thread

SWITCH_INTERVAL_S = 5e-4


class PeriodicThread:
    """Call ``cycle()`` every ``period_s`` on a daemon thread named ``name`` (its OS name too).

    The statistics time ``cycle()`` alone; ``after_cycle(result)``, if given, gets its
    return value right after, untimed (publishing what the cycle produced).
    ``thread_setup`` runs first on that thread (its real-time settings: they apply to the
    calling thread only). An exception ends the loop: it is kept in ``error``, passed to
    ``on_error`` (from the loop thread) and re-raised there (the thread's traceback).
    """

    def __init__(self, cycle: Callable[[], object], period_s: float, name: str,
                 stats: LoopStatistics | None = None,
                 thread_setup: Callable[[], None] | None = None,
                 on_error: Callable[[BaseException], None] | None = None,
                 clock: Callable[[], float] = time.monotonic,
                 after_cycle: Callable[[object], None] | None = None):
        if not period_s > 0:
            raise ValueError(f'period_s must be positive, got {period_s!r}')
        self.cycle = cycle
        self.period_s = period_s
        self.name = name
        self.stats = stats if stats is not None else LoopStatistics(period_s)
        self.thread_setup = thread_setup
        self.on_error = on_error
        self.after_cycle = after_cycle
        self.clock = clock
        self.error: BaseException | None = None
        self._running = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        """Start the loop (and lower the switch interval of the interpreter to 0.5 ms)."""
        if self._thread is not None:
            return
        if sys.getswitchinterval() > SWITCH_INTERVAL_S:
            sys.setswitchinterval(SWITCH_INTERVAL_S)
        self._running.set()
        self._thread = threading.Thread(target=self._run, name=self.name, daemon=True)
        self._thread.start()

    def stop(self, timeout_s: float = 1.0) -> None:
        """Stop the loop and wait for its thread (at most ``timeout_s``)."""
        self._running.clear()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=timeout_s)
        self._thread = None

    @property
    def running(self) -> bool:
        """True while the loop thread runs."""
        return self._thread is not None and self._thread.is_alive()

    def _run(self) -> None:
        name_os_thread(self.name)
        if self.thread_setup is not None:
            self.thread_setup()
        clock, period = self.clock, self.period_s
        deadline = clock()
        try:
            while self._running.is_set():
                start = clock()
                result = self.cycle()
                self.stats.record(start, clock())
                if self.after_cycle is not None:
                    self.after_cycle(result)
                deadline += period
                late = clock() - deadline
                if late > period:
                    missed = math.floor(late / period)
                    self.stats.add_missed(missed)
                    deadline += missed * period
                delay = deadline - clock()
                if delay > 0:
                    time.sleep(delay)
        except BaseException as error:
            self.error = error
            if self.on_error is not None:
                self.on_error(error)
            raise
