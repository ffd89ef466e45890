"""Multi-segment robots (sec. II-J): segments in series, carried by the previous tip frame."""
import dataclasses

import numpy as np
import pytest

from conftest import CONFIG
from cppr_solver.case import CaseSpec, load_case
from cppr_solver.solver import CpprSolver


@pytest.fixture(scope='module')
def dual():
    return load_case(CONFIG / 'dual_segment.yaml')


@pytest.fixture(scope='module')
def dual_solver(dual):
    return CpprSolver(dual)


def single(dual, index, transmission=0.0):
    seg = dataclasses.replace(dual.segments[index], transmission_bending_stiffness=0.0)
    return CpprSolver(CaseSpec(name='one', segments=(seg,),
                               polynomial_order=dual.polynomial_order,
                               integration_steps=dual.integration_steps))


def test_unloaded_segments_solve_independently_and_compose(dual, dual_solver):
    q = [0.0, 1e-3, 0.0, -0.5e-3]
    both = dual_solver.solve(q, warm_start=None)
    prox = single(dual, 0).solve(q[:2], warm_start=None)
    dist = single(dual, 1).solve(q[2:], warm_start=None)
    assert both.success and prox.success and dist.success
    # The distal base is the proximal tip: position after the tip section, Bishop frame.
    k = dual.integration_steps + 1
    base_p, base_r = prox.tip_position, prox.rotations[k - 1]   # theta_1 = alpha_1 here
    np.testing.assert_allclose(both.positions[:k], prox.positions, atol=1e-12)
    np.testing.assert_allclose(both.positions[k:], dist.positions @ base_r.T + base_p,
                               atol=1e-12)
    np.testing.assert_allclose(both.tip_position, base_p + base_r @ dist.tip_position,
                               atol=1e-12)
    # The distal transmission bends with the proximal centerline: + 1/2 EI_t kappa^2 ell
    # (constant curvature kappa = z_b0 / L over the arc length ell = L / (1 + x_1 kappa)).
    seg = dual.segments[0]
    kappa = prox.coefficients.reshape(-1, dual.polynomial_order + 1)[1, 0] / seg.length
    ell = seg.length / (1 + seg.tubes[0].offset(0.0) * kappa)
    extra = 0.5 * dual.segments[1].transmission_bending_stiffness * kappa ** 2 * ell
    assert extra > 1e-3 * both.energy
    assert both.energy == pytest.approx(prox.energy + dist.energy + extra, rel=1e-9)


def test_tip_load_on_the_distal_segment_bends_both_as_a_stepped_cantilever(dual,
                                                                           dual_solver):
    """q = 0, small out-of-plane tip force: each segment is a plain cantilever (no length
    constraint acts), the proximal one stiffened by the distal transmission; rigid tip
    sections. delta = F int M(s) (l - s) / EI(s) ds over the flexible parts."""
    force = 0.005
    res = dual_solver.solve([0.0] * 4, tip_force=[0, force, 0], warm_start=None)
    assert res.success
    p_seg, d_seg = dual.segments
    ei_p = sum(t.ei_x(0.0) for t in p_seg.tubes) + d_seg.transmission_bending_stiffness
    ei_d = sum(t.ei_x(0.0) for t in d_seg.tubes)
    total = p_seg.full_length() + d_seg.full_length()
    pieces = [(0.0, p_seg.length, ei_p),
              (p_seg.full_length(), p_seg.full_length() + d_seg.length, ei_d)]
    delta = 0.0
    for a, b, ei in pieces:
        s = np.linspace(a, b, 2001)
        delta += np.trapezoid((total - s) ** 2, s) / ei
    assert res.tip_position[1] == pytest.approx(force * delta, rel=1e-4)
