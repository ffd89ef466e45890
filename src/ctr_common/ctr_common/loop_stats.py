"""Statistics of a periodic (deadline) loop: period, duration, overruns (no rclpy).

One type for every loop of the stack (teleop, the haptic master, the CAN motor loop) and one
set of diagnostics keys, in SI units (:meth:`LoopSummary.diagnostics`).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
import math
import threading

import numpy as np


@dataclass(frozen=True)
class LoopSummary:
    """A loop's counters and its recent periods and durations (seconds)."""

    configured_rate_hz: float
    achieved_rate_hz: float         # cycles over the time since the first one (NaN: < 2)
    cycles: int
    overruns: int                   # cycles longer than the period, plus missed slots
    late_starts: int                # cycles that started more than half a period late
    period_window: int              # how many recent cycles the figures below cover
    period_median_s: float
    period_p99_s: float
    period_max_s: float
    duration_median_s: float        # the work of a cycle
    duration_p99_s: float
    duration_max_s: float

    def diagnostics(self) -> dict[str, float]:
        """Return the stack's diagnostics keys of a loop (``rate_configured_hz``, ...)."""
        out = asdict(self)
        out['rate_configured_hz'] = out.pop('configured_rate_hz')
        out['rate_achieved_hz'] = out.pop('achieved_rate_hz')
        return out


class LoopStatistics:
    """Count overruns and keep recent periods and durations of a periodic loop.

    ``record(start_s, end_s)`` is called once a cycle with the cycle's start and
    end times (any monotonic clock, seconds). An overrun is a cycle whose work
    took longer than the period, or a deadline slot the loop skipped
    (``add_missed``); a late start is a cycle that started more than half a period
    after its nominal time. Samples live in fixed ring buffers, so recording
    allocates nothing; recording and reading may happen on different threads.
    """

    def __init__(self, period_s: float, window: int = 4096):
        if not period_s > 0:
            raise ValueError(f'period_s must be > 0, got {period_s!r}')
        self.period_s = float(period_s)
        self._durations = np.zeros(window)
        self._periods = np.zeros(window)
        self._window = window
        self.cycles = 0
        self.overruns = 0
        self.late_starts = 0
        self._first_start: float | None = None
        self._last_start: float | None = None
        self._lock = threading.Lock()

    def record(self, start_s: float, end_s: float) -> None:
        """Record one cycle."""
        duration = end_s - start_s
        with self._lock:
            i = self.cycles % self._window
            self._durations[i] = duration
            if self._last_start is not None:
                period = start_s - self._last_start
                self._periods[i] = period
                if period > 1.5 * self.period_s:
                    self.late_starts += 1
            else:
                self._periods[i] = self.period_s
                self._first_start = start_s
            if duration > self.period_s:
                self.overruns += 1
            self._last_start = start_s
            self.cycles += 1

    def reset(self) -> None:
        """Forget every recorded cycle (a measurement window starts now).

        The object stays the one the loop records into: replacing it would leave the loop
        recording into the old one (the CAN bench's real-time window measured nothing that
        way).
        """
        with self._lock:
            self.cycles = self.overruns = self.late_starts = 0
            self._first_start = self._last_start = None

    def add_missed(self, slots: int) -> None:
        """Count ``slots`` skipped deadlines as overruns."""
        with self._lock:
            self.overruns += slots

    def summary(self) -> LoopSummary:
        """Return the counters and median/p99/max of the recent periods and durations."""
        with self._lock:
            n = min(self.cycles, self._window)
            durations, periods = self._durations[:n].copy(), self._periods[:n].copy()
            cycles, overruns, late = self.cycles, self.overruns, self.late_starts
            elapsed = (self._last_start - self._first_start) if cycles > 1 else 0.0

        def stats(values):
            if values.size == 0:
                return math.nan, math.nan, math.nan
            return (float(np.median(values)), float(np.percentile(values, 99)),
                    float(values.max()))
        return LoopSummary(1.0 / self.period_s,
                           (cycles - 1) / elapsed if elapsed > 0 else math.nan,
                           cycles, overruns, late, self._window, *stats(periods),
                           *stats(durations))


class RateWindow:
    """Achieved rate of a counter between two readings (e.g. one per diagnostics period).

    ``update(count, now_s)`` returns (count - previous count) / (now_s - previous now_s),
    or NaN on the first reading (there is no window yet).
    """

    def __init__(self):
        self._count: float | None = None
        self._time: float | None = None
        self.rate_hz = float('nan')

    def update(self, count: float, now_s: float) -> float:
        """Take a reading; return the rate since the previous one (1/s)."""
        if self._time is not None and now_s > self._time:
            self.rate_hz = (count - self._count) / (now_s - self._time)
        self._count, self._time = count, now_s
        return self.rate_hz


RATE_WARN_FRACTION = 0.95
RATE_ERROR_FRACTION = 0.80


class RateLimiter:
    """A token bucket: at most ``rate_hz`` events per second on average, bursts of ``burst``.

    Unlike "at least 1 / rate since the last one", it does not drop events of a stream that
    has the same average rate but jitters (two tracker samples 3 ms apart at 240 Hz): the
    adaptive estimator's publications were halved that way (135 of 240 Hz).
    """

    def __init__(self, rate_hz: float, burst: float = 2.0):
        if not (rate_hz > 0.0 and burst >= 1.0):
            raise ValueError(f'need rate_hz > 0 and burst >= 1, got {rate_hz}, {burst}')
        self.rate_hz, self.burst = rate_hz, burst
        self._tokens = burst
        self._last: float | None = None

    def allow(self, now: float) -> bool:
        """Return whether an event at ``now`` (s, monotonic) passes; it then uses a token."""
        if self._last is not None:
            self._tokens = min(self.burst, self._tokens + (now - self._last) * self.rate_hz)
        self._last = now
        if self._tokens >= 1.0:
            self._tokens -= 1.0
            return True
        return False


def rate_level(achieved_hz: float, configured_hz: float) -> str:
    """Say how a loop keeps its rate: 'ok', 'warn' (below 95 %) or 'error' (below 80 %).

    NaN (no window yet: the first reading) is 'warn': a rate not yet measured is not OK.
    """
    if not achieved_hz >= RATE_WARN_FRACTION * configured_hz:
        if achieved_hz != achieved_hz:          # NaN
            return 'warn'
        return 'error' if achieved_hz < RATE_ERROR_FRACTION * configured_hz else 'warn'
    return 'ok'
