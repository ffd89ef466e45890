"""Tip-goal trajectories of seed 002's experiments (no ROS imports).

Seed 002, section III: "a square ... 40 mm on a side, perpendicular to the z axis
and centered at {0, 0, 210} [mm] ... desired tip orientation {0, 0, 1} ... traced
at 16 mm/s". Positions here are in metres in the robot base frame.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class SquareTrajectory:
    """A square in a plane z = const, traced at constant speed, starting at a corner.

    ``position(t)`` is periodic with period ``4 * side / speed``; the corners are
    visited counter-clockwise seen from +z, starting at (-side/2, -side/2).
    """

    center: tuple[float, float, float] = (0.0, 0.0, 0.210)
    side: float = 0.040
    speed: float = 0.016
    direction: tuple[float, float, float] = field(default=(0.0, 0.0, 1.0))

    def __post_init__(self):
        if not (self.side > 0 and self.speed > 0):
            raise ValueError(f'side and speed must be > 0, got side={self.side!r}, '
                             f'speed={self.speed!r}')
        if len(self.center) != 3 or not np.all(np.isfinite(self.center)):
            raise ValueError(f'center must be 3 finite numbers, got {self.center!r}')
        norm = float(np.linalg.norm(self.direction))
        if not np.isfinite(norm) or norm < 1e-9:
            raise ValueError(f'direction must be a non-zero vector, got {self.direction!r}')

    @property
    def period(self) -> float:
        """Time for one traversal of the square (s)."""
        return 4.0 * self.side / self.speed

    def position(self, t: float) -> np.ndarray:
        """Goal tip position at time ``t`` (s), metres."""
        half = 0.5 * self.side
        corners = ((-half, -half), (half, -half), (half, half), (-half, half))
        distance = (t * self.speed) % (4.0 * self.side)
        edge = int(distance // self.side) % 4
        frac = (distance - edge * self.side) / self.side
        (x0, y0), (x1, y1) = corners[edge], corners[(edge + 1) % 4]
        cx, cy, cz = self.center
        return np.array([cx + x0 + frac * (x1 - x0), cy + y0 + frac * (y1 - y0), cz])

    def unit_direction(self) -> np.ndarray:
        """Goal tip direction (unit z axis of the tip frame)."""
        d = np.asarray(self.direction, dtype=float)
        return d / np.linalg.norm(d)
