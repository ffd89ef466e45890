import math

import numpy as np
import pytest

from cppr_solver.fea import (
    backbone_arc_sweep,
    bend_angle,
    fea_tube_parameters,
    fit_backbone_sweep,
    second_moment_of_area,
    stiffness_center_offset,
    taper_profile,
    youngs_modulus_three_point,
)
from cppr_solver.limits import slot_closure_curvature, strain_limit_curvature


def test_eq38_slot_closure_case1_tube1_by_hand():
    # lambda 0.15 mm, h 1.5 mm, psi 120 deg, r_o 1.25 mm, x 1.09 mm:
    # 0.15 / (1.5*1.09 + 1.25*1.5*cos 60 - 1.09*0.15) = 0.15 / 2.409 mm = 62.27 1/m
    kappa = slot_closure_curvature(0.15e-3, 1.5e-3, math.radians(120), 1.25e-3, -1.09e-3)
    assert kappa == pytest.approx(0.15 / 2.409e-3, rel=1e-12)


def test_eq39_strain_limit_by_hand():
    assert strain_limit_curvature(0.06, 1.25e-3, -1.09e-3) == pytest.approx(0.06 / 0.16e-3)


def test_eq34_recovers_a_known_modulus():
    r_o, r_i, span, modulus = 1.25e-3, 1.18e-3, 0.09, 56.27e9
    forces = np.linspace(0.0, 0.5, 21)
    inertia = second_moment_of_area(r_o, r_i)
    deflections = forces * span ** 3 / (48 * modulus * inertia)
    e_fit, r2 = youngs_modulus_three_point(deflections, forces, span, r_o, r_i)
    assert e_fit == pytest.approx(modulus, rel=1e-10) and r2 == pytest.approx(1.0)


def test_eqs35_37_from_synthetic_fea_displacements():
    """Displacements made from known EI, GJ and x_i give them back."""
    r_o, length, force = 1.25e-3, 0.02, 0.01
    moment = 2 * force * r_o
    ei_x, ei_y, gj, x_true = 17.83e-4, 1.25e-4, 1.08e-4, 0.5e-3
    theta_x, theta_y = moment * length / ei_x, moment * length / ei_y
    # Bending about the stiffness center at x: the two tube sides at -r_o and +r_o move by
    # theta (r_o + x) and -theta (r_o - x): Z_max / Z_min = -(r_o + x) / (r_o - x).
    z_max, z_min = theta_y * (r_o + x_true), -theta_y * (r_o - x_true)
    assert bend_angle(z_max, z_min, r_o) == pytest.approx(theta_y)
    assert stiffness_center_offset(r_o, z_max, z_min) == pytest.approx(x_true, rel=1e-12)
    theta_z = moment * length / gj
    params = fea_tube_parameters(length, r_o, force, (theta_x * r_o, -theta_x * r_o),
                                 (z_max, z_min), theta_z * 2 * r_o, moment)
    assert params.ei_x == pytest.approx(ei_x) and params.ei_y == pytest.approx(ei_y)
    assert params.gj == pytest.approx(gj) and params.offset == pytest.approx(x_true)


def test_backbone_arc_sweep_reproduces_reference_and_centroid():
    ref = {'EI_x': 2.0, 'EI_y': 1.0, 'GJ': 3.0, 'offset': -1.0e-3}
    sweep = backbone_arc_sweep(ref, math.radians(90), [math.radians(90), math.radians(120)])
    assert {k: v[0] for k, v in sweep.items()} == pytest.approx(ref)
    # Centroid of an arc of half-angle a is r sin(a)/a.
    ratio = (math.sin(math.radians(60)) / math.radians(60)) / (
        math.sin(math.radians(45)) / math.radians(45))
    assert sweep['offset'][1] == pytest.approx(-1.0e-3 * ratio)
    assert sweep['EI_y'][1] > 1.0 and sweep['offset'][1] > -1.0e-3  # wider backbone


def test_fit_and_eq40_taper_compose_exactly():
    angles = np.linspace(1.3, 2.1, 7)
    coeffs, r2 = fit_backbone_sweep(angles, 1.0 + 2.0 * angles + 3.0 * angles ** 2, 2)
    np.testing.assert_allclose(coeffs, [1, 2, 3], rtol=1e-9)
    assert r2 == pytest.approx(1.0)
    # phi(s) = 1.3 + (2.1 - 1.3) (s + 0.005) / 0.035 over s in [-0.005, 0.030]
    profile = taper_profile(coeffs, 1.3, 2.1, -0.005, 0.035)
    for s in (-0.005, 0.01, 0.03):
        phi = 1.3 + 0.8 * (s + 0.005) / 0.035
        assert np.polynomial.polynomial.polyval(s, profile) == pytest.approx(
            1 + 2 * phi + 3 * phi ** 2, rel=1e-12)
