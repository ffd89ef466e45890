"""Registration of a tracker frame to the robot base frame.

* :func:`register_by_rotation_circle` -- seed 002, section III: the whole tube set is
  rotated about its axis (robot z); in the initial configuration the tip is at
  (r, 0, d) in the robot frame, so the measured tip positions lie on a circle of
  radius r in the plane z = d centred at (0, 0, d).  A plane fit gives the robot z
  axis (its normal), a circle fit in that plane gives the centre, the origin is d
  behind the centre along z, and the tip's direction from the centre at zero rotation
  gives x.  (The seed's sentence on the axes is garbled in the text; this is the
  construction its figure and the stated tip coordinates imply.)
* :func:`rigid_registration` -- least-squares rigid (optionally similarity) transform
  between corresponding point sets (Kabsch / Umeyama), for general use.

Both return ``rotation`` R and ``translation`` t with ``p_target = R p_source + t``;
for the circle fit the source is the robot frame and the target the tracker frame.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import math

import numpy as np

from ctr_models.errors import CtrInputError


class RegistrationInputError(CtrInputError):
    """Invalid registration input; ``field`` names the culprit."""

    def __init__(self, field: str, reason: str):
        super().__init__(f'{field}: {reason}')
        self.field = field
        self.reason = reason


def _points(values, field: str, minimum: int) -> np.ndarray:
    p = np.asarray(values, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3:
        raise RegistrationInputError(field, f'expected an (N, 3) array, got shape {p.shape}')
    if p.shape[0] < minimum:
        raise RegistrationInputError(field, f'needs at least {minimum} points, got {p.shape[0]}')
    if not np.all(np.isfinite(p)):
        raise RegistrationInputError(field, 'contains a non-finite value')
    return p


# ------------------------------------------------------------------------------------------
# Plane and circle fits

@dataclass(frozen=True)
class CircleFit:
    """A circle in 3-D: centre (m), unit normal, radius (m) and fit residuals (m)."""

    center: np.ndarray
    normal: np.ndarray
    radius: float
    rms_out_of_plane: float
    rms_radial: float
    basis: np.ndarray      # (2, 3): in-plane unit vectors e1, e2 with e1 x e2 = normal


def fit_plane(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Return ``(centroid, unit normal, singular-value ratio)`` of the total-least-squares plane.

    The ratio (smallest / middle singular value) near 1 means no plane is defined.
    """
    p = _points(points, 'points', 3)
    centroid = p.mean(axis=0)
    _, singular, vt = np.linalg.svd(p - centroid, full_matrices=False)
    ratio = singular[2] / singular[1] if singular[1] > 0 else math.inf
    return centroid, vt[2], float(ratio)


def fit_circle_3d(points: np.ndarray, refine_iterations: int = 20) -> CircleFit:
    """Fit a plane, then a circle in it (algebraic Kasa fit refined by Gauss-Newton)."""
    p = _points(points, 'points', 3)
    centroid, normal, _ = fit_plane(p)
    e1 = np.cross(normal, [1.0, 0.0, 0.0])
    if np.linalg.norm(e1) < 0.5:
        e1 = np.cross(normal, [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(normal, e1)
    rel = p - centroid
    xy = np.stack([rel @ e1, rel @ e2], axis=1)
    # Kasa: x^2 + y^2 + D x + E y + F = 0 in the least-squares sense
    a = np.column_stack([xy, np.ones(len(xy))])
    rhs = -(xy ** 2).sum(axis=1)
    (d_coef, e_coef, f_coef), *_ = np.linalg.lstsq(a, rhs, rcond=None)
    center2 = -0.5 * np.array([d_coef, e_coef])
    radius = math.sqrt(max(center2 @ center2 - f_coef, 0.0))
    for _ in range(refine_iterations):   # geometric fit: residual |xy - c| - r
        diff = xy - center2
        dist = np.linalg.norm(diff, axis=1)
        if np.any(dist == 0):
            break
        residual = dist - radius
        jac = np.column_stack([-diff / dist[:, None], -np.ones(len(xy))])
        step, *_ = np.linalg.lstsq(jac, -residual, rcond=None)
        center2 = center2 + step[:2]
        radius += step[2]
        if np.linalg.norm(step) < 1e-15 * max(1.0, radius):
            break
    dist = np.linalg.norm(xy - center2, axis=1)
    center = centroid + center2[0] * e1 + center2[1] * e2
    return CircleFit(center, normal, float(radius),
                     float(np.sqrt(np.mean((rel @ normal) ** 2))),
                     float(np.sqrt(np.mean((dist - radius) ** 2))), np.stack([e1, e2]))


# ------------------------------------------------------------------------------------------
# Seed 002's circle-fit registration

@dataclass(frozen=True)
class CircleRegistrationResult:
    """Robot base frame in the tracker frame: ``p_tracker = rotation @ p_robot + translation``."""

    success: bool
    message: str
    rotation: np.ndarray
    translation: np.ndarray
    circle: CircleFit
    rms_angle: float          # rad: scatter of (measured - commanded) rotation, nan w/o angles

    def to_robot(self, points_tracker: np.ndarray) -> np.ndarray:
        """Map tracker-frame points (N, 3) into the robot base frame."""
        return (np.asarray(points_tracker, dtype=float) - self.translation) @ self.rotation


def register_by_rotation_circle(points_tracker: np.ndarray, offset_d: float,
                                rotation_angles: Sequence[float] | None = None,
                                axis_hint: Sequence[float] | None = None,
                                min_arc: float = math.radians(60.0)) -> CircleRegistrationResult:
    """Register the tracker to the robot from tip positions measured while rotating the tubes.

    ``offset_d`` (m) is the distance from the robot origin to the circle's plane along
    z (seed 002's d, from the tube design).  ``rotation_angles`` (rad), the commanded
    assembly rotation of each sample, orient z (counter-clockwise about +z as the angle
    grows) and x (the tip's direction at angle 0); without them, ``axis_hint`` (a rough
    robot z in tracker coordinates) orients z and the first sample is taken as angle 0.
    Samples must span at least ``min_arc`` of the circle.
    """
    p = _points(points_tracker, 'points_tracker', 3)
    if not math.isfinite(offset_d):
        raise RegistrationInputError('offset_d', f'must be finite, got {offset_d!r}')
    angles = None
    if rotation_angles is not None:
        angles = np.asarray(rotation_angles, dtype=float)
        if angles.shape != (p.shape[0],) or not np.all(np.isfinite(angles)):
            raise RegistrationInputError('rotation_angles',
                                         f'expected {p.shape[0]} finite angles')
    elif axis_hint is None:
        raise RegistrationInputError('rotation_angles', 'give rotation_angles or axis_hint to '
                                                        'orient the robot z axis')
    circle = fit_circle_3d(p)
    e1, e2 = circle.basis
    rel = p - circle.center
    phase = np.arctan2(rel @ e2, rel @ e1)     # measured angle about the fitted normal
    spread = np.ptp(np.unwrap(phase[np.argsort(angles)] if angles is not None else phase))
    z_axis = circle.normal.copy()
    if angles is not None:
        order = np.argsort(angles)
        turned = np.diff(np.unwrap(phase[order]))
        commanded = np.diff(angles[order])
        if np.sum(turned * commanded) < 0:     # measured sense opposite to +z rotation
            z_axis, e2, phase = -z_axis, -e2, -phase
        offset = np.angle(np.mean(np.exp(1j * (phase - angles))))
        rms_angle = float(np.sqrt(np.mean(np.angle(np.exp(1j * (phase - angles - offset))) ** 2)))
    else:
        if float(np.dot(z_axis, axis_hint)) < 0:
            z_axis, e2, phase = -z_axis, -e2, -phase
        offset = phase[0]
        rms_angle = math.nan
    x_axis = math.cos(offset) * e1 + math.sin(offset) * e2
    y_axis = np.cross(z_axis, x_axis)
    rotation = np.column_stack([x_axis, y_axis, z_axis])
    translation = circle.center - offset_d * z_axis
    if spread < min_arc:
        return CircleRegistrationResult(
            False, f'samples span {math.degrees(spread):.1f} deg of the circle; need at least '
                   f'{math.degrees(min_arc):.0f} deg for a reliable centre', rotation,
            translation, circle, rms_angle)
    return CircleRegistrationResult(
        True, f'circle radius {circle.radius * 1e3:.3f} mm, radial RMS '
              f'{circle.rms_radial * 1e3:.3f} mm, out-of-plane RMS '
              f'{circle.rms_out_of_plane * 1e3:.3f} mm', rotation, translation, circle, rms_angle)


# ------------------------------------------------------------------------------------------
# Point-set registration (Kabsch / Umeyama)

@dataclass(frozen=True)
class RigidRegistrationResult:
    """``target ~ scale * rotation @ source + translation``; residuals in target units."""

    success: bool
    message: str
    rotation: np.ndarray
    translation: np.ndarray
    scale: float
    rms_error: float
    max_error: float

    def apply(self, points: np.ndarray) -> np.ndarray:
        """Map source-frame points (N, 3) into the target frame."""
        return self.scale * np.asarray(points, dtype=float) @ self.rotation.T + self.translation


def rigid_registration(source: np.ndarray, target: np.ndarray,
                       weights: Sequence[float] | None = None,
                       with_scale: bool = False) -> RigidRegistrationResult:
    """Least-squares rotation, translation (and scale) mapping ``source`` onto ``target``.

    Umeyama (1991): with weighted centroids and covariance S = sum w (y - y0)(x - x0)^T,
    S = U D V^T, R = U diag(1, 1, det(U V^T)) V^T (never a reflection).
    """
    x = _points(source, 'source', 3)
    y = _points(target, 'target', 3)
    if x.shape != y.shape:
        raise RegistrationInputError('target', f'shape {y.shape} differs from source {x.shape}')
    w = np.ones(len(x)) if weights is None else np.asarray(weights, dtype=float)
    if w.shape != (len(x),) or not np.all(np.isfinite(w)) or np.any(w < 0) or w.sum() <= 0:
        raise RegistrationInputError('weights', 'expected N finite non-negative weights, '
                                                'not all zero')
    w = w / w.sum()
    x0, y0 = w @ x, w @ y
    xc, yc = x - x0, y - y0
    cov = (yc * w[:, None]).T @ xc
    u, singular, vt = np.linalg.svd(cov)
    sign = np.ones(3)
    sign[2] = 1.0 if np.linalg.det(u @ vt) >= 0 else -1.0
    rotation = (u * sign) @ vt
    variance = float(w @ np.sum(xc ** 2, axis=1))
    scale = float(singular @ sign / variance) if with_scale and variance > 0 else 1.0
    translation = y0 - scale * rotation @ x0
    errors = np.linalg.norm(y - (scale * x @ rotation.T + translation), axis=1)
    rms, worst = float(np.sqrt(np.mean(errors ** 2))), float(errors.max())
    # rank < 2 (coincident or collinear points) leaves a rotation about the line free
    if singular[1] <= 1e-12 * max(singular[0], 1e-300):
        return RigidRegistrationResult(False, 'degenerate: the points are collinear or '
                                              'coincident; the rotation is not determined',
                                       rotation, translation, scale, rms, worst)
    return RigidRegistrationResult(True, f'{len(x)} points, RMS {rms:.3g}, max {worst:.3g}',
                                   rotation, translation, scale, rms, worst)
