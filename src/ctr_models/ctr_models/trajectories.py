"""Tip-goal trajectories of seed 002's experiments (no ROS imports).

Seed 002, section III: "a square ... 40 mm on a side, perpendicular to the z axis
and centered at {0, 0, 210} [mm] ... desired tip orientation {0, 0, 1} ... traced
at 16 mm/s". Positions here are in metres in the robot base frame.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def _check_path(size_name: str, size: float, speed: float, center, direction) -> None:
    """Check a path's parameters; raise ValueError naming the bad one.

    Refused: a non-positive size or speed, a centre that is not 3 finite numbers, a zero
    direction.
    """
    if not (size > 0 and speed > 0):
        raise ValueError(f'{size_name} and speed must be > 0, got {size_name}={size!r}, '
                         f'speed={speed!r}')
    if len(center) != 3 or not np.all(np.isfinite(center)):
        raise ValueError(f'center must be 3 finite numbers, got {center!r}')
    norm = float(np.linalg.norm(direction))
    if not np.isfinite(norm) or norm < 1e-9:
        raise ValueError(f'direction must be a non-zero vector, got {direction!r}')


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
        _check_path('side', self.side, self.speed, self.center, self.direction)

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


@dataclass(frozen=True)
class CircleTrajectory:
    """A circle in a plane x = const, traced at constant speed (seed 002, section III-B).

    "a 40 mm diameter circle at a velocity of 14 mm/sec (40 deg/s) ... normal to the x axis
    and centered at {-35, 0, 180} ... desired tip orientation ... {-sin 60, 0, cos 60}".
    ``position(t)`` starts at the top (centre + radius e_z) and turns about +x.
    """

    center: tuple[float, float, float] = (-0.035, 0.0, 0.180)
    radius: float = 0.020
    speed: float = 0.014
    direction: tuple[float, float, float] = field(
        default=(-float(np.sin(np.radians(60.0))), 0.0, float(np.cos(np.radians(60.0)))))

    def __post_init__(self):
        _check_path('radius', self.radius, self.speed, self.center, self.direction)

    @property
    def period(self) -> float:
        """Time for one traversal of the circle (s)."""
        return 2.0 * np.pi * self.radius / self.speed

    def angle(self, t: float) -> float:
        """Angle (rad) of the goal on the circle at time ``t``, from the top, about +x."""
        return (t * self.speed / self.radius) % (2.0 * np.pi)

    def position(self, t: float) -> np.ndarray:
        """Goal tip position at time ``t`` (s), metres."""
        phi = self.angle(t)
        cx, cy, cz = self.center
        return np.array([cx, cy - self.radius * np.sin(phi), cz + self.radius * np.cos(phi)])

    def unit_direction(self) -> np.ndarray:
        """Goal tip direction (unit z axis of the tip frame)."""
        d = np.asarray(self.direction, dtype=float)
        return d / np.linalg.norm(d)

    def errors(self, position) -> tuple[float, float]:
        """(e_r, e_p) of a tip position: in-plane radial and out-of-plane distance (m)."""
        p = np.asarray(position, dtype=float) - np.asarray(self.center)
        return float(np.hypot(p[1], p[2]) - self.radius), float(p[0])


def square_errors(square: SquareTrajectory, position) -> tuple[float, float, float]:
    """Geometric error of a tip position against a square path (seed 002, Fig. 6).

    Returns (perimeter coordinate of the nearest point of the outline, m, from the start
    corner in the tracing direction; in-plane error, the signed distance to the outline in
    the square's plane, positive outwards; out-of-plane error, the distance from the plane).
    """
    p = np.asarray(position, dtype=float) - np.asarray(square.center)
    half = 0.5 * square.side
    corners = ((-half, -half), (half, -half), (half, half), (-half, half))
    best = (np.inf, 0.0, 0.0)
    for edge in range(4):
        (x0, y0), (x1, y1) = corners[edge], corners[(edge + 1) % 4]
        ex, ey = (x1 - x0) / square.side, (y1 - y0) / square.side
        along = float(np.clip((p[0] - x0) * ex + (p[1] - y0) * ey, 0.0, square.side))
        nx, ny = x0 + along * ex, y0 + along * ey
        distance = float(np.hypot(p[0] - nx, p[1] - ny))
        if distance < best[0]:
            outward = (p[0] - nx) * ey - (p[1] - ny) * ex    # counter-clockwise: normal (ey, -ex)
            best = (distance, edge * square.side + along, float(np.sign(outward)) * distance)
    return best[1], best[2], float(p[2])
