"""Rotation helpers in numpy: hat map, elementary rotations (eq. 25), SO(3) logarithm (eq. 28)."""
from __future__ import annotations

import math

import numpy as np

__all__ = ['hat', 'log_so3', 'rot_x', 'rot_z']


def hat(u) -> np.ndarray:
    """Return the hat map of u (sec. II-B: R^3 -> so(3))."""
    x, y, z = u
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def rot_z(angle: float) -> np.ndarray:
    """Eq. (25): rotation about z by ``angle`` (rad)."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_x(angle: float) -> np.ndarray:
    """Rotation about x by ``angle`` (rad)."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def log_so3(rot) -> np.ndarray:
    """[log(R)]^vee: the rotation vector of R (eq. 28), accurate near the identity."""
    rot = np.asarray(rot, dtype=float)
    skew = np.array([rot[2, 1] - rot[1, 2], rot[0, 2] - rot[2, 0], rot[1, 0] - rot[0, 1]])
    cos_angle = max(-1.0, min(1.0, 0.5 * (np.trace(rot) - 1.0)))
    sin_angle = 0.5 * float(np.linalg.norm(skew))
    angle = math.atan2(sin_angle, cos_angle)
    if angle < 1e-8:
        return 0.5 * skew
    if math.pi - angle < 1e-6:
        # Near pi: the axis from the largest diagonal entry of (R + I) / 2.
        sym = 0.5 * (rot + np.eye(3))
        k = int(np.argmax(np.diag(sym)))
        axis = sym[:, k] / math.sqrt(max(sym[k, k], 1e-300))
        return angle * axis / np.linalg.norm(axis)
    return angle / (2.0 * sin_angle) * skew
