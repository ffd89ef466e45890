"""Deadline-loop statistics count overruns and late starts exactly."""
from __future__ import annotations

import pytest

from ctr_common.loop_stats import LoopStatistics


def test_overruns_and_late_starts_counted():
    stats = LoopStatistics(period_s=0.001, window=8)
    starts = [0.000, 0.001, 0.002, 0.0045, 0.0055]   # the 4th starts 2.5 periods late
    durations = [0.0002, 0.0015, 0.0003, 0.0002, 0.0002]   # the 2nd overruns
    for start, duration in zip(starts, durations):
        stats.record(start, start + duration)
    summary = stats.summary()
    assert summary['cycles'] == 5
    assert summary['overruns'] == 1
    assert summary['late_starts'] == 1
    assert summary['duration_max_s'] == pytest.approx(0.0015)
    assert summary['period_max_s'] == pytest.approx(0.0025)


def test_ring_buffer_keeps_recent_window_only():
    stats = LoopStatistics(period_s=1.0, window=4)
    for i in range(10):
        stats.record(float(i), float(i) + (5.0 if i == 0 else 0.1))
    summary = stats.summary()
    assert summary['cycles'] == 10 and summary['overruns'] == 1
    assert summary['duration_max_s'] == pytest.approx(0.1)   # the overrun left the window


def test_invalid_period_rejected():
    with pytest.raises(ValueError, match='period_s'):
        LoopStatistics(0.0)
