"""Starting points for the solver: the constant-curvature, twist-free shape of each segment.

With constant offsets and rigidities, no load, and no twist or tilt (theta_i = alpha_i,
phi_i = 0), a segment bent with constant centerline curvature u = (u_x, u_y) has, for tube i,
v_i = Rz(-alpha_i) u, sigma_i = 1 / (1 + x_i v2_i) (eq. 12) and u_ix = sigma_i v1_i (no tilt),
and the tip constraint (29) reduces to

    h_i(u) = q_i - q_1 + L (sigma_1 / sigma_i - 1) = 0,            i = 2..n   (eqs. 18, 23, 29)

with energy density (eqs. 16, 19) e(u) = sum_i 1/2 sigma_1 sigma_i (EI_x,i v1_i^2 + EI_y,i v2_i^2).
The starting point is argmin L e(u) subject to h(u) = 0 (for two tubes, one constraint; for three,
two constraints fix u), solved by a few Newton steps on its KKT system. It is the exact solution of
the full model for two constant tubes (the closed form in docs/cppr_solver.md) and a close one
otherwise; from z = 0, Newton's linearization at the straight shape misses the second-order
tilt sigma_i v1_i - v1_i that drives twist through 1/x_i, and its first steps are poor.
Rigidities and offsets are taken at the middle of the bent part of each tube.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from cppr_solver.model import CpprModel, packed_function

__all__ = ['ConstantCurvatureGuess']


class ConstantCurvatureGuess:
    """Constant-curvature starting coefficients z for every segment of a model."""

    def __init__(self, model: CpprModel):
        self.model = model
        self._kkt = [self._build(j) for j in range(len(model.case.segments))]

    def _build(self, j: int):
        seg = self.model.case.segments[j]
        n, length = seg.n_tubes, seg.length
        u = ca.SX.sym('u', 2)
        dq = ca.SX.sym('dq', n - 1)          # q_i - q_1
        props = ca.SX.sym('props', 4 * n)    # x_i, EI_x,i, EI_y,i, alpha_i
        sig, v1s, v2s = [], [], []
        for i in range(n):
            x_i, alpha = props[4 * i], props[4 * i + 3]
            v1s.append(ca.cos(alpha) * u[0] + ca.sin(alpha) * u[1])
            v2s.append(-ca.sin(alpha) * u[0] + ca.cos(alpha) * u[1])
            sig.append(1.0 / (1.0 + x_i * v2s[i]))                          # eq. (12)
        energy = 0.0
        for i in range(n):                                                   # eqs. (16), (19)
            eix, eiy = props[4 * i + 1], props[4 * i + 2]
            energy += 0.5 * sig[0] * sig[i] * (eix * v1s[i] ** 2 + eiy * v2s[i] ** 2) * length
        h = ca.vertcat(*[(dq[i - 1] + length * (sig[0] / sig[i] - 1.0)) / length
                         for i in range(1, n)])
        scale = sum(float(t.ei_y(0.5 * length)) for t in seg.tubes) / length
        energy = energy / scale
        mu = ca.SX.sym('mu', n - 1)
        if n - 1 <= 2:
            residual = ca.vertcat(ca.gradient(energy + ca.dot(mu, h), u), h)
            unknowns = ca.vertcat(u, mu)
        else:  # more constraints than curvature components: least squares on h
            residual = ca.jacobian(h, u).T @ h
            unknowns = u
        kkt = packed_function('cc_kkt', [unknowns, dq, props],
                      [residual, ca.jacobian(residual, unknowns)])
        coeffs = packed_function('cc_coeffs', [u, props],
                         [ca.vertcat(u * length, *[sig[i] * v1s[i] * length for i in range(n)])])
        return kkt, coeffs, unknowns.shape[0]

    def _properties(self, j: int, qj: np.ndarray) -> np.ndarray:
        seg = self.model.case.segments[j]
        props = []
        for i, tube in enumerate(seg.tubes):
            s_mid = 0.5 * ((qj[i] - qj[0]) + seg.length)
            props += [float(tube.offset(s_mid)), float(tube.ei_x(s_mid)),
                      float(tube.ei_y(s_mid)), tube.alpha]
        return np.array(props)

    def __call__(self, q) -> np.ndarray:
        """Return z for actuation q (zeros for a segment whose small problem fails)."""
        model = self.model
        z = np.zeros(model.n_vars)
        for j, (seg, sl) in enumerate(zip(model.case.segments, model.case.actuation_slices())):
            qj = np.asarray(q, dtype=float)[sl]
            kkt, coeffs, size = self._kkt[j]
            props = self._properties(j, qj)
            dq = qj[1:] - qj[0]
            w = np.zeros(size)
            converged = False
            for _ in range(12):
                out = kkt(w, dq, props)
                res, jac = out[:size], out[size:].reshape(size, size).T
                if np.max(np.abs(res)) < 1e-13:
                    converged = True
                    break
                step = np.linalg.lstsq(jac, -res, rcond=None)[0]
                w = w + step
                if not np.all(np.isfinite(w)):
                    break
            if not converged:
                continue
            basis = np.zeros((seg.n_tubes + 2, model.n_basis))
            basis[:, 0] = coeffs(w[:2], props)   # P_0 = 1: the constant terms
            z[model.var_slices[j]] = basis.ravel()
        return z
