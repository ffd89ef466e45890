"""Statistics of a periodic (deadline) loop: period, duration, overruns (no rclpy)."""
from __future__ import annotations

import numpy as np

from ctr_models.timing import summarize


class LoopStatistics:
    """Count overruns and keep recent periods and durations of a periodic loop.

    ``record(start_s, end_s)`` is called once a cycle with the cycle's start and
    end times (any monotonic clock, seconds). An overrun is a cycle whose work
    took longer than the period; a late start is a cycle that started more than
    half a period after its nominal time. Samples live in fixed ring buffers, so
    recording allocates nothing.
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
        self._last_start: float | None = None

    def record(self, start_s: float, end_s: float) -> None:
        """Record one cycle."""
        duration = end_s - start_s
        i = self.cycles % self._window
        self._durations[i] = duration
        if self._last_start is not None:
            period = start_s - self._last_start
            self._periods[i] = period
            if period > 1.5 * self.period_s:
                self.late_starts += 1
        else:
            self._periods[i] = self.period_s
        if duration > self.period_s:
            self.overruns += 1
        self._last_start = start_s
        self.cycles += 1

    def summary(self) -> dict[str, float]:
        """Return counts and median/p99/max of recent durations and periods (s)."""
        n = min(self.cycles, self._window)
        out: dict[str, float] = {'cycles': self.cycles, 'overruns': self.overruns,
                                 'late_starts': self.late_starts,
                                 'period_target_s': self.period_s,
                                 'period_window': self._window}
        if n == 0:
            return out
        for label, buf in (('duration', self._durations), ('period', self._periods)):
            stats = summarize(buf[:n])
            out[f'{label}_median_s'] = stats.median
            out[f'{label}_p99_s'] = stats.p99
            out[f'{label}_max_s'] = stats.max
        return out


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

    NaN (no window yet) is 'ok': the first reading cannot judge.
    """
    if not achieved_hz >= RATE_WARN_FRACTION * configured_hz:
        if achieved_hz != achieved_hz:          # NaN
            return 'ok'
        return 'error' if achieved_hz < RATE_ERROR_FRACTION * configured_hz else 'warn'
    return 'ok'
