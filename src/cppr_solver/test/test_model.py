import math

import casadi as ca
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cppr_solver.model import (
    CpprModel,
    LoadStructure,
    legendre_basis,
    legendre_to_monomial,
    relative_tip_angle,
    tilt_constraint_kinds,
)
from cppr_solver.so3 import hat, log_so3, rot_x, rot_z


def literal_eq12_13(rot, rot_i, u, x):
    """Seed 001 eqs. (12)-(13) as printed, for a constant offset x (r_i' = 0)."""
    e2, e3 = np.array([0, 1.0, 0]), np.array([0, 0, 1.0])
    t = rot @ e3
    r = np.array([x, 0.0, 0.0])
    lever = 1.0 - e3 @ hat(u) @ rot.T @ rot_i @ r
    along = t @ rot_i @ e3
    ds_dsi = along / lever
    u_iy = (1.0 - (e3 @ rot_i.T @ t) * along / lever) / x
    u_iz = (e2 @ rot_i.T @ t) * along / (x * lever)
    return ds_dsi, u_iy, u_iz


def test_reduced_states_reproduce_literal_eqs_12_13(case1):
    """sigma_i, u_iy, u_iz of model._local equal eqs. (12)-(13) with R_i = R Rz(theta) Rx(phi)."""
    model = CpprModel(case1)
    n = 2
    zj = ca.SX.sym('z', model.n_basis * 4)
    y = ca.SX.sym('y', 3 * n)
    s1 = ca.SX.sym('s')
    local = model._local(0, zj, s1, y, False)[1]
    outputs = [local['ux'], local['uy']]
    for t in local['tubes']:
        outputs += [t['sigma'], t['uiy'], t['uiz']]
    f = ca.Function('f', [zj, y, s1], outputs)
    rng = np.random.default_rng(3)
    for _ in range(5):
        z = rng.normal(scale=0.5, size=zj.shape[0])
        theta = rng.uniform(-1, 1, n)
        phi = rng.uniform(-0.05, 0.05, n)
        state = np.concatenate([theta, phi, [0.001, 0.0]])   # theta, phi, s_2, energy
        s_val = rng.uniform(0, 0.03)
        out = [float(v) for v in f(z, state, s_val)]
        u = np.array([out[0], out[1], 0.0])
        rot = Rotation.random(random_state=rng).as_matrix()
        for i, x in enumerate((-1.09e-3, 0.94e-3)):
            rot_i = rot @ rot_z(theta[i]) @ rot_x(phi[i])
            # The concentricity condition (9) holds by construction: R_i e1 is normal to t.
            assert abs((rot @ [0, 0, 1]) @ rot_i @ [1, 0, 0]) < 1e-15
            expected = literal_eq12_13(rot, rot_i, u, x)
            np.testing.assert_allclose(out[2 + 3 * i:5 + 3 * i], expected, rtol=1e-10,
                                       atol=1e-12)


def test_legendre_coefficients_convert_to_eq14_monomials():
    rng = np.random.default_rng(0)
    z = rng.normal(size=5)
    length = 0.03
    a = legendre_to_monomial(z, length)
    for s in (0.0, 0.007, 0.021, 0.03):
        via_basis = sum(c * b for c, b in zip(z, legendre_basis(4, s / length))) / length
        assert np.polynomial.polynomial.polyval(s, a) == pytest.approx(via_basis, rel=1e-12)


def test_legendre_basis_is_orthogonal_on_unit_interval():
    nodes, weights = np.polynomial.legendre.leggauss(8)
    s_hat = 0.5 * (nodes + 1)
    basis = np.array(legendre_basis(4, s_hat))
    gram = (basis * 0.5 * weights) @ basis.T
    np.testing.assert_allclose(gram, np.diag(1.0 / (2 * np.arange(5) + 1)), atol=1e-14)


def test_tilt_constraints_follow_the_tip_angle(case1, case3):
    assert tilt_constraint_kinds(case1.segments[0]) == [('same', 1)]
    assert tilt_constraint_kinds(case3.segments[0]) == [('zero', 1), ('zero', 2), ('zero', 0)]
    seg = case3.segments[0]
    assert relative_tip_angle(seg, 2) == pytest.approx(math.radians(240))


def test_minimal_tip_constraints_are_regular_where_eq28_is_not(case1, case3):
    """At the straight shape J of the minimal set has full row rank; the 3 components of
    eq. (28) for glued parallel frames (beta = 0) only rank 2 (XZX gimbal lock)."""
    for case in (case1, case3):
        model = CpprModel(case)
        nlp = model.nlp(LoadStructure())
        _, _, g, jac = nlp.grad(np.zeros(model.n_vars),
                                model.pack_parameters(np.zeros(model.n_actuations)))
        assert np.linalg.matrix_rank(jac) == g.size == model.n_constraints
    # Eq. (28) on R_1^T R_2 = Rx(-phi1) Rz(dtheta) Rx(phi2) near the identity:
    def residual(v):
        return log_so3(rot_x(-v[0]) @ rot_z(v[1]) @ rot_x(v[2]))
    h = 1e-7
    jac28 = np.array([(residual(np.eye(3)[k] * h) - residual(-np.eye(3)[k] * h)) / (2 * h)
                      for k in range(3)]).T
    assert np.linalg.matrix_rank(jac28, tol=1e-6) == 2


def test_nlp_at_zero_is_straight_and_stationary(case1):
    model = CpprModel(case1)
    nlp = model.nlp(LoadStructure())
    f, grad, g, _ = nlp.grad(np.zeros(model.n_vars), model.pack_parameters([0.0, 0.0]))
    assert f == 0.0
    np.testing.assert_array_equal(grad, 0.0)
    np.testing.assert_allclose(g, 0.0, atol=1e-15)
    shape = model.shape(np.zeros(model.n_vars), model.pack_parameters([0.0, 0.0]))
    np.testing.assert_allclose(shape['p_tip'].ravel(), [0, 0, 0.033], atol=1e-15)
