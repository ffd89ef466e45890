"""Curvature limits of a slotted tube (seed 001, sec. III-D): slot closure and material strain."""
from __future__ import annotations

import numpy as np

__all__ = ['slot_closure_curvature', 'strain_limit_curvature']


def slot_closure_curvature(kerf: float, pitch: float, overlap_angle: float, outer_radius: float,
                           offset):
    """Eq. (38): kappa_max = lambda / (h |x| + r_o h cos(psi/2) - |x| lambda)  (1/m).

    ``kerf`` lambda, ``pitch`` h and ``outer_radius`` r_o in m, ``overlap_angle`` psi in rad,
    ``offset`` x_i in m (float or array). Slots close first at the edges of the overlap region,
    at distance |x| + r_o cos(psi/2) from the stiffness center.
    """
    x = np.abs(np.asarray(offset, dtype=float))
    return kerf / (pitch * x + outer_radius * pitch * np.cos(0.5 * overlap_angle) - x * kerf)


def strain_limit_curvature(strain_limit: float, outer_radius: float, offset):
    """Eq. (39): kappa_max = eps_max / (r_o - |x|)  (1/m): strain at the fiber farthest from it.

    (r_o - |x| is the distance from the stiffness center to the tube wall on the backbone side.)
    """
    x = np.abs(np.asarray(offset, dtype=float))
    return strain_limit / (outer_radius - x)
