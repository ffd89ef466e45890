"""Pairing tip measurements with the joints they were taken at (no ROS imports).

The EM tracker samples the tip at 240 Hz; the driver publishes joint states at its own
motor-loop rate. RLS (seed 002, eqs 5-7) needs the joints *at the instant of each tip
sample*: :class:`JointHistory` keeps the recent joint samples in a ring buffer and
interpolates linearly at the tip sample's time stamp. A tip sample older than the buffer
or newer than the newest joints by more than ``max_extrapolation_s`` is refused with a
:class:`JointHistoryError` (it would pair a tip with the wrong configuration).
"""
from __future__ import annotations

import math

import numpy as np

from ctr_models.errors import CtrInputError


class JointHistoryError(CtrInputError):
    """No joints known at the asked time (none yet, or outside the history); says why."""


class JointHistory:
    """Ring buffer of (time, joints) with linear interpolation at a given time."""

    def __init__(self, n_joints: int, capacity: int = 512, max_extrapolation_s: float = 0.01,
                 max_gap_s: float = math.inf):
        if n_joints < 1 or capacity < 2:
            raise JointHistoryError('need n_joints >= 1 and capacity >= 2')
        self._t = np.full(capacity, -np.inf)
        self._q = np.zeros((capacity, n_joints))
        self._next = 0
        self._count = 0
        self.capacity = capacity
        self.max_extrapolation_s = max_extrapolation_s
        self.max_gap_s = max_gap_s      # joints farther apart are not interpolated between

    def __len__(self) -> int:
        return self._count

    def add(self, t: float, joints) -> bool:
        """Append a sample; False (and nothing stored) if out of order or not finite."""
        q = np.asarray(joints, dtype=float)
        newest = self._t[(self._next - 1) % self.capacity] if self._count else -np.inf
        if not (np.isfinite(t) and np.all(np.isfinite(q))) or t <= newest:
            return False
        self._t[self._next] = t
        self._q[self._next] = q
        self._next = (self._next + 1) % self.capacity
        self._count = min(self._count + 1, self.capacity)
        return True

    def at(self, t: float) -> np.ndarray:
        """Return the joints at time ``t`` (interpolated); JointHistoryError when not known."""
        if self._count == 0:
            raise JointHistoryError('no joint samples yet')
        order = (np.arange(self._count) + self._next - self._count) % self.capacity
        times = self._t[order]
        if t < times[0]:
            raise JointHistoryError(f'tip sample {times[0] - t:.4f} s older than the joint '
                                    'history')
        if t >= times[-1]:
            if t - times[-1] > self.max_extrapolation_s:
                raise JointHistoryError(f'tip sample {t - times[-1]:.4f} s newer than the '
                                        'newest joints')
            return self._q[order[-1]].copy()
        k = int(np.searchsorted(times, t, side='right'))
        t0, t1 = times[k - 1], times[k]
        if t1 - t0 > self.max_gap_s:     # samples lost between: the motion there is unknown
            raise JointHistoryError(f'tip sample falls in a {t1 - t0:.4f} s gap of the joint '
                                    f'history (at most {self.max_gap_s:g} s is interpolated)')
        w = (t - t0) / (t1 - t0)
        return (1.0 - w) * self._q[order[k - 1]] + w * self._q[order[k]]
