"""Timing statistics and machine description for the project's benchmarks.

Benchmarks print median, p99 and max of per-call wall times together with the
machine they ran on; timed assertions are not used anywhere (shared machines
are noisy).
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
import os
import platform
import time

import numpy as np


@dataclass(frozen=True)
class TimingSummary:
    """Statistics of a set of wall-time samples, in seconds."""

    count: int
    median: float
    p99: float
    max: float
    mean: float

    def format(self, label: str, unit: str = 'ms') -> str:
        """Return one aligned report line, times in ``unit`` ('ms' or 'us')."""
        scale = {'ms': 1e3, 'us': 1e6, 's': 1.0}[unit]
        return (f'{label:<44s} n={self.count:<7d} median {self.median * scale:9.4f} {unit}'
                f'  p99 {self.p99 * scale:9.4f} {unit}  max {self.max * scale:9.4f} {unit}')

    def as_dict(self) -> dict[str, float]:
        """Return the statistics as a plain dict (for JSON output)."""
        return {'count': self.count, 'median_s': self.median, 'p99_s': self.p99,
                'max_s': self.max, 'mean_s': self.mean}


def summarize(samples_s: Sequence[float]) -> TimingSummary:
    """Summarize wall-time samples given in seconds."""
    a = np.asarray(samples_s, dtype=float)
    if a.size == 0:
        raise ValueError('summarize() needs at least one sample')
    return TimingSummary(count=int(a.size), median=float(np.median(a)),
                         p99=float(np.percentile(a, 99)), max=float(a.max()),
                         mean=float(a.mean()))


def time_calls(func: Callable[[], object], repeats: int, warmup: int = 3) -> TimingSummary:
    """Call ``func`` ``warmup`` + ``repeats`` times and summarize the timed calls."""
    for _ in range(warmup):
        func()
    samples = np.empty(repeats)
    clock = time.perf_counter
    for i in range(repeats):
        t0 = clock()
        func()
        samples[i] = clock() - t0
    return summarize(samples)


def machine_description() -> str:
    """Describe the machine a benchmark ran on (CPU model, cores, Python, numpy)."""
    cpu = platform.processor() or platform.machine()
    try:
        with open('/proc/cpuinfo', encoding='utf-8') as f:
            for line in f:
                if line.startswith('model name'):
                    cpu = line.split(':', 1)[1].strip()
                    break
    except OSError:
        pass
    return (f'{cpu}; {os.cpu_count()} cores; {platform.system()} {platform.release()}; '
            f'Python {platform.python_version()}; numpy {np.__version__}')
