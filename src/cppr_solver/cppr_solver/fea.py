"""Tube parameters from finite-element or bench measurements (seed 001, sec. III-B and III-C).

Eqs. (34)-(37) turn a three-point bending test and three FEA load cases into the model's
parameters: Young's modulus E, flexural rigidities (EI)_x, (EI)_y, torsional rigidity GJ and the
stiffness-center offset x_i. For tapered patterns (Case 2, eq. 40) the paper fits the FEA sweep
over the backbone angle phi with polynomials and composes them with the taper phi(s_i); the
helpers below do the same and return case-file profiles (polynomials in s_i).

:func:`backbone_arc_sweep` stands in for Fig. 16, whose data are not in the text: it scales
measured (Case 1) values by a thin-walled-arc model of the uncut backbone (see
docs/cppr_solver.md, "Case 2").
"""
from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

__all__ = ['FeaTubeParameters', 'backbone_arc_sweep', 'bend_angle', 'fea_tube_parameters',
           'fit_backbone_sweep', 'flexural_rigidity', 'second_moment_of_area',
           'stiffness_center_offset', 'taper_profile', 'torsional_rigidity', 'twist_angle',
           'youngs_modulus_three_point']


def second_moment_of_area(outer_radius: float, inner_radius: float) -> float:
    """I = pi (r_o^4 - r_i^4) / 4 of a round tube (m^4)."""
    return math.pi * (outer_radius ** 4 - inner_radius ** 4) / 4.0


def youngs_modulus_three_point(deflections, forces, span: float, outer_radius: float,
                               inner_radius: float) -> tuple[float, float]:
    """Eq. (34): E from a simply supported three-point bending test; returns (E, R^2).

    delta = (1/E) F L^3 / (48 I): a linear fit of the deflections (m) against
    F L^3 / (48 I) (forces in N, span L in m) has slope 1/E (the paper's procedure).
    """
    delta = np.asarray(deflections, dtype=float)
    load = np.asarray(forces, dtype=float) * span ** 3 / (
        48.0 * second_moment_of_area(outer_radius, inner_radius))
    if delta.shape != load.shape or delta.size < 2:
        raise ValueError('deflections, forces: need two or more paired samples')
    slope, intercept = np.polyfit(load, delta, 1)
    if slope <= 0:
        raise ValueError(f'deflections: fitted compliance 1/E = {slope:g} is not positive')
    predicted = slope * load + intercept
    r2 = 1.0 - np.sum((delta - predicted) ** 2) / np.sum((delta - delta.mean()) ** 2)
    return 1.0 / slope, float(r2)


def bend_angle(z_max: float, z_min: float, outer_radius: float) -> float:
    """Small-angle bend from the tip z-displacements: theta = (Z_max - Z_min) / (2 r_o)."""
    return (z_max - z_min) / (2.0 * outer_radius)


def twist_angle(u_max: float, outer_radius: float) -> float:
    """Tip twist from the largest resultant displacement: theta_z = U_max / OD."""
    return u_max / (2.0 * outer_radius)


def flexural_rigidity(moment: float, length: float, angle: float) -> float:
    """Eq. (35): (EI) = M L_FEA / theta (N m^2)."""
    return moment * length / angle


def torsional_rigidity(torque: float, length: float, angle: float) -> float:
    """Eq. (36): (GJ) = M_z L_FEA / theta_z (N m^2)."""
    return torque * length / angle


def stiffness_center_offset(outer_radius: float, z_max: float, z_min: float) -> float:
    """Eq. (37): x_i = r_o - 2 r_o / (1 + |Z_max / Z_min|), from the (EI)_y load case (m).

    Equal and opposite tip displacements (|Z_max| = |Z_min|) mean the neutral axis is the
    tube axis (x_i = 0); Z_min -> 0 puts it at the wall (x_i -> r_o).
    """
    return outer_radius - 2.0 * outer_radius / (1.0 + abs(z_max / z_min))


@dataclass(frozen=True)
class FeaTubeParameters:
    """The model parameters of one uniform pattern (SI)."""

    ei_x: float
    ei_y: float
    gj: float
    offset: float


def fea_tube_parameters(length: float, outer_radius: float, point_force: float,
                        x_test: tuple[float, float], y_test: tuple[float, float],
                        torsion_u_max: float, torsion_torque: float) -> FeaTubeParameters:
    """Eqs. (35)-(37) from the three FEA load cases of Fig. 11.

    ``x_test`` and ``y_test`` are (Z_max, Z_min) of the bending cases, whose tip moments are
    made of two forces ``point_force`` one outer diameter apart (M = 2 F r_o);
    ``torsion_u_max`` is U_max of the torsion case under ``torsion_torque``.
    """
    moment = 2.0 * point_force * outer_radius
    return FeaTubeParameters(
        ei_x=flexural_rigidity(moment, length, bend_angle(*x_test, outer_radius)),
        ei_y=flexural_rigidity(moment, length, bend_angle(*y_test, outer_radius)),
        gj=torsional_rigidity(torsion_torque, length, twist_angle(torsion_u_max, outer_radius)),
        offset=stiffness_center_offset(outer_radius, *y_test))


def _arc_factors(backbone_angle: float) -> dict[str, float]:
    """Thin-walled arc of angle phi (half-angle a): second moments and centroid (per r^3 t)."""
    a = 0.5 * backbone_angle
    return {'EI_x': a - math.sin(a) * math.cos(a),
            'EI_y': a + math.sin(a) * math.cos(a) - 2.0 * math.sin(a) ** 2 / a,
            'GJ': a,
            'offset': math.sin(a) / a}


def backbone_arc_sweep(reference: dict[str, float], reference_angle: float,
                       angles) -> dict[str, np.ndarray]:
    """Properties over backbone angles, scaled from measured ones at ``reference_angle``.

    Model: the uncut backbone as a thin arc of angle phi. Its second moments about the axes
    through its centroid (I_x ~ a - sin a cos a, I_y ~ a + sin a cos a - 2 sin^2 a / a with
    a = phi / 2), its open-section torsion constant (~ a) and its centroid distance
    (r sin a / a) give each property's dependence on phi; ``reference`` (keys EI_x, EI_y, GJ,
    offset, in SI) fixes the scale at ``reference_angle`` (rad).
    """
    ref = _arc_factors(reference_angle)
    out = {key: [] for key in ('EI_x', 'EI_y', 'GJ', 'offset')}
    for angle in np.asarray(angles, dtype=float):
        factors = _arc_factors(float(angle))
        for key in out:
            out[key].append(reference[key] * factors[key] / ref[key])
    return {key: np.asarray(values) for key, values in out.items()}


def fit_backbone_sweep(angles, values, degree: int) -> tuple[np.ndarray, float]:
    """Polynomial fit of a sweep against phi (rad), as in sec. IV-C; returns (coeffs, R^2).

    ``coeffs`` ascend in powers of phi. The paper used degree 2 for rigidities and 1 for the
    offsets, all with R^2 > 0.98.
    """
    angles = np.asarray(angles, dtype=float)
    values = np.asarray(values, dtype=float)
    coeffs = np.polynomial.polynomial.polyfit(angles, values, degree)
    predicted = np.polynomial.polynomial.polyval(angles, coeffs)
    r2 = 1.0 - np.sum((values - predicted) ** 2) / np.sum((values - values.mean()) ** 2)
    return coeffs, float(r2)


def taper_profile(coeffs, phi_start: float, phi_end: float, s_start: float,
                  pattern_length: float) -> list[float]:
    """Compose a fit P(phi) with the taper of eq. (40); return ascending coefficients in s_i.

    Eq. (40) is phi_i(s_i) = (phi_f - phi_o) / L_i * s_i + phi_o with s_i counted from the start
    of the pattern; here the pattern starts at ``s_start`` (= L - L_i in the model's s_i, which
    is zero at the base of the bending section), so phi(s_i) = phi_o + (phi_f - phi_o)
    (s_i - s_start) / L_i.
    """
    rate = (phi_end - phi_start) / pattern_length
    phi_of_s = np.array([phi_start - rate * s_start, rate])
    out = np.zeros(1)
    for c in np.asarray(coeffs, dtype=float)[::-1]:
        out = np.polynomial.polynomial.polyadd(
            np.polynomial.polynomial.polymul(out, phi_of_s), [c])
    return [float(c) for c in out]
