"""Deadline-loop statistics count overruns and late starts exactly."""
from __future__ import annotations

import pytest

from ctr_common.loop_stats import LoopStatistics, RateLimiter


def test_overruns_and_late_starts_counted():
    stats = LoopStatistics(period_s=0.001, window=8)
    starts = [0.000, 0.001, 0.002, 0.0045, 0.0055]   # the 4th starts 2.5 periods late
    durations = [0.0002, 0.0015, 0.0003, 0.0002, 0.0002]   # the 2nd overruns
    for start, duration in zip(starts, durations):
        stats.record(start, start + duration)
    summary = stats.summary().diagnostics()
    assert summary['cycles'] == 5
    assert summary['overruns'] == 1
    assert summary['late_starts'] == 1
    assert summary['duration_max_s'] == pytest.approx(0.0015)
    assert summary['period_max_s'] == pytest.approx(0.0025)
    assert summary['rate_configured_hz'] == pytest.approx(1000.0)


def test_ring_buffer_keeps_recent_window_only():
    stats = LoopStatistics(period_s=1.0, window=4)
    for i in range(10):
        stats.record(float(i), float(i) + (5.0 if i == 0 else 0.1))
    summary = stats.summary()
    assert summary.cycles == 10 and summary.overruns == 1
    assert summary.duration_max_s == pytest.approx(0.1)   # the overrun left the window


def test_invalid_period_rejected():
    with pytest.raises(ValueError, match='period_s'):
        LoopStatistics(0.0)


def test_rate_limiter_passes_a_jittered_stream_of_its_own_rate_whole():
    # 240 Hz with samples alternately 3 and 5.33 ms apart: "1 / rate since the last one"
    # would drop every 3 ms one (half of them); the token bucket passes all
    limiter = RateLimiter(240.0)
    t, passed = 0.0, 0
    for k in range(2400):
        t += 0.003 if k % 2 else 2 / 240 - 0.003
        passed += limiter.allow(t)
    assert passed == 2400


def test_rate_limiter_caps_a_faster_stream_at_its_rate():
    limiter = RateLimiter(100.0)
    passed = sum(limiter.allow(k / 1000.0) for k in range(10_000))     # 1 kHz for 10 s
    assert passed == pytest.approx(1000, abs=3)


def test_rate_limiter_refuses_bad_settings():
    with pytest.raises(ValueError, match='rate_hz'):
        RateLimiter(0.0)
    with pytest.raises(ValueError, match='burst'):
        RateLimiter(10.0, burst=0.5)


def test_a_rate_not_yet_measured_is_not_ok():
    from ctr_common.diagnostics import ERROR, OK, WARN, rate_diagnostic

    assert rate_diagnostic(float('nan'), 250.0) == (
        WARN, 'rate not measured yet (configured 250 Hz)')
    assert rate_diagnostic(249.0, 250.0) == (OK, '249 of 250 Hz')
    assert rate_diagnostic(230.0, 250.0)[0] == WARN
    assert rate_diagnostic(190.0, 250.0)[0] == ERROR


def test_reset_starts_a_new_window_in_the_same_object():
    stats = LoopStatistics(period_s=0.001, window=8)
    for i in range(4):
        stats.record(i * 0.001, i * 0.001 + 0.002)    # four overruns
    stats.reset()
    for i in range(10, 13):
        stats.record(i * 0.001, i * 0.001 + 0.0002)
    summary = stats.summary()
    assert summary.cycles == 3 and summary.overruns == 0
    assert summary.achieved_rate_hz == pytest.approx(1000.0)
    assert summary.duration_max_s == pytest.approx(0.0002)   # the old cycles are gone
