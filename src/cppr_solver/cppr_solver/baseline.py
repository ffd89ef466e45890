"""A straightforward solver built like the paper's (sec. II-I): the reference for the fast one.

The paper minimizes eq. (33) with MATLAB fmincon (finite-difference gradients) over ode45. Here:
scipy ``minimize(method='SLSQP')`` with finite-difference gradients (central: forward ones are
biased enough to move the optimum by hundredths of a millimetre) over ``solve_ivp`` (RK45,
adaptive) of the paper's full state vector y = {p, R, p_1, R_1, ..., p_n, R_n, s_2..s_n}
(eqs. 30-31), with u_iy, u_iz from eq. (13), ds/ds_i from eq. (12) and ds_i/ds_1 from eq. (18):
nothing of the reduced formulation of :mod:`cppr_solver.model` is used, so agreement between
the two checks the reduction, the discretization and the fast solver at once.

Constraints: eq. (29), and eq. (28) in its corrected body-frame form
[log(Rz(beta_i)^T R_1(L)^T R_i(L))]^vee = 0 (the printed eq. 27 multiplies Rz(beta_i) on the
left, in the global frame, which does not describe tips glued together once the robot bends).
For beta_i = 0 or pi the three components of eq. (28) have a rank-2 Jacobian (docs, "Tip
constraints"); SLSQP's least-squares subproblem tolerates this. The curvature polynomials use
the same shifted-Legendre basis as the fast solver (the same polynomial space as eqs. 14-15).
"""
from __future__ import annotations

from dataclasses import dataclass
import math
import time

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import minimize

from cppr_solver._baseline_kernels import full_state_rhs, pack_profiles
from cppr_solver.case import CaseSpec
from cppr_solver.model import legendre_basis, relative_tip_angle, tilt_constraint_kinds
from cppr_solver.so3 import log_so3, rot_z
from ctr_models.results import SolverResult, SolverStatus

__all__ = ['BaselineResult', 'BaselineSolver']

_E3 = np.array([0.0, 0.0, 1.0])
_E2 = np.array([0.0, 1.0, 0.0])


#: scipy SLSQP's exit modes in the shared vocabulary (ctr_models.results); any other mode
#: (inconsistent or oversized subproblems) is a numerical failure of the method.
_SLSQP_STATUS = {0: SolverStatus.CONVERGED, 9: SolverStatus.ITERATION_LIMIT,
                 8: SolverStatus.STALLED, 5: SolverStatus.SINGULAR, 6: SolverStatus.SINGULAR,
                 7: SolverStatus.SINGULAR}


@dataclass(slots=True)
class BaselineResult(SolverResult):
    """Outcome of a baseline solve (:class:`ctr_models.results.SolverResult`).

    ``status`` is SLSQP's exit mode by name, or INFEASIBLE when SLSQP converged but the
    constraint residual exceeds 1e-7.
    """

    success: bool
    status: SolverStatus
    message: str
    nit: int
    nfev: int
    solve_time_s: float
    energy: float
    constraint_residual: float
    coefficients: np.ndarray
    tip_position: np.ndarray
    tip_rotation: np.ndarray


def _central_jacobian(fun, z, step):
    """D fun / d z by central differences (2 n evaluations)."""
    columns = []
    for k in range(z.size):
        dz = np.zeros_like(z)
        dz[k] = step
        columns.append((fun(z + dz) - fun(z - dz)) / (2.0 * step))
    # C order: scipy's SLSQP reads the constraint Jacobian as a C-ordered buffer (an F-ordered
    # transpose was taken for a different matrix).
    return np.ascontiguousarray(np.array(columns).T)


class BaselineSolver:
    """Paper-style solver of one-segment cases (SLSQP + FD gradients + RK45)."""

    def __init__(self, case: CaseSpec, rtol: float = 1e-9, atol: float = 1e-12,
                 ftol: float = 1e-10, max_iterations: int = 100, fd_step: float = 1e-6,
                 constraints: str = 'minimal'):
        if len(case.segments) != 1:
            raise ValueError(f'case: the baseline handles one segment, '
                             f'got {len(case.segments)}')
        if constraints not in ('minimal', 'eq28'):
            raise ValueError(f"constraints: must be 'minimal' or 'eq28', got {constraints!r}")
        self.constraints = constraints
        self.case = case
        self.seg = case.segments[0]
        self.n = self.seg.n_tubes
        self.order = case.polynomial_order
        self.n_basis = self.order + 1
        self.rtol, self.atol, self.ftol = rtol, atol, ftol
        self.max_iterations, self.fd_step = max_iterations, fd_step
        self.energy_scale = sum(float(t.ei_y(self.seg.length)) for t in self.seg.tubes) \
            / self.seg.length
        self._packed = pack_profiles(self.seg.tubes)

    # ------------------------------------------------------------------ the ODE (30)-(31)
    def _unpack(self, y):
        n = self.n
        p, rot = y[0:3], y[3:12].reshape(3, 3)
        tubes = [(y[12 + 12 * i:15 + 12 * i], y[15 + 12 * i:24 + 12 * i].reshape(3, 3))
                 for i in range(n)]
        s_rest = y[12 + 12 * n:11 + 13 * n]
        return p, rot, tubes, s_rest

    def _rhs(self, s1, y, z, with_pose_integral):
        """dy/ds_1 of the full state (compiled: :mod:`cppr_solver._baseline_kernels`)."""
        basis = np.array(legendre_basis(self.order, s1 / self.seg.length))
        curv = z.reshape(self.n + 2, self.n_basis) @ basis / self.seg.length   # eqs. 14-15
        return full_state_rhs(s1, y, curv, self.n, with_pose_integral,
                              self.case.load_point == 'centerline', *self._packed)

    def _load_point(self, p, p_1):
        return p if self.case.load_point == 'centerline' else p_1

    def _initial_state(self, q, with_pose_integral):
        seg = self.seg
        y = [np.array([0.0, 0.0, -q[0]]), np.eye(3).ravel()]                  # eq. (26)
        for i, tube in enumerate(seg.tubes):
            s0 = q[i] - q[0]                                                  # eq. (23)
            rz = rot_z(tube.alpha)
            r0 = np.array([float(tube.offset(s0)), 0.0, 0.0])
            y += [-rz @ r0 - np.array([0.0, 0.0, q[0]]), rz.ravel()]           # eq. (24)
        y += [np.array(q[1:]) - q[0], np.zeros(1)]
        if with_pose_integral:
            y.append(np.zeros(3))
        return np.concatenate(y)

    def integrate(self, z, q, force_at_local=None, with_pose_integral=False):
        """Integrate eqs. (18), (30), (31) over [0, L]; return (y(L), y(s_F) or None)."""
        y0 = self._initial_state(q, with_pose_integral)
        fun = lambda s, y: self._rhs(s, y, z, with_pose_integral)  # noqa: E731
        length = self.seg.length
        kw = dict(method='RK45', rtol=self.rtol, atol=self.atol)
        if force_at_local is not None and 0.0 < force_at_local < length:
            first = solve_ivp(fun, (0.0, force_at_local), y0, **kw)
            y_force = first.y[:, -1]
            second = solve_ivp(fun, (force_at_local, length), y_force, **kw)
            return second.y[:, -1], y_force
        sol = solve_ivp(fun, (0.0, length), y0, **kw)
        return sol.y[:, -1], (y0 if force_at_local == 0.0 else None)

    # ------------------------------------------------------------------ energy, constraints
    def _evaluate(self, z, q, force, force_at, dist):
        seg = self.seg
        with_integral = bool(np.any(dist != 0))
        inside = force_at is not None and force_at <= seg.length
        y_end, y_force = self.integrate(z, q, force_at if inside else None, with_integral)
        p, rot, tubes, s_rest = self._unpack(y_end)
        n = self.n
        energy = y_end[11 + 13 * n]                                           # eq. (22)
        tangent = tubes[0][1] @ _E3     # the rigid tip section follows R_1(L) (model.py)
        if with_integral:
            integral = y_end[12 + 13 * n:15 + 13 * n]
            energy -= dist @ (integral + seg.tip_length * p
                              + 0.5 * seg.tip_length ** 2 * tangent)         # eq. (20)
        if np.any(force != 0):                                                # eq. (21)
            if inside:
                pf, _, tubes_f, _ = self._unpack(y_force)
                where = self._load_point(pf, tubes_f[0][0])
            else:
                where = p + (force_at - seg.length) * tangent
            energy -= force @ where
        cons = []
        for i in range(1, n):
            cons.append((s_rest[i - 1] - seg.length) / seg.length)           # eq. (29)
            if self.constraints == 'eq28':
                rel = rot_z(relative_tip_angle(seg, i)).T @ tubes[0][1].T @ tubes[i][1]
                cons.extend(log_so3(rel))                                     # eq. (28)
        if self.constraints == 'minimal':
            cons.extend(self._minimal_orientation(rot, tubes))
        return energy, np.array(cons), y_end

    def _minimal_orientation(self, rot, tubes):
        """Eq. (28) in the regular minimal form (model.tilt_constraint_kinds).

        R^T R_i = Rz(theta_i) Rx(phi_i) (eq. 9 holds along the integration), so theta_i and
        phi_i are read from the integrated frames; R_1^T R_i = Rz(beta_i) iff theta_i -
        theta_1 = beta_i and the tilts satisfy the listed conditions.
        """
        seg = self.seg
        angles = []
        for _, rot_i in tubes:
            q = rot.T @ rot_i
            angles.append((math.atan2(q[1, 0], q[0, 0]), math.atan2(q[2, 1], q[2, 2])))
        out = []
        for i in range(1, self.n):
            diff = angles[i][0] - angles[0][0] - relative_tip_angle(seg, i)
            out.append(math.atan2(math.sin(diff), math.cos(diff)))
        for kind, i in tilt_constraint_kinds(seg):
            if kind == 'same':
                out.append(angles[i][1] - angles[0][1])
            elif kind == 'opposite':
                out.append(angles[i][1] + angles[0][1])
            else:
                out.append(angles[i][1])
        return out

    def solve(self, q, tip_force=None, force_at=None, distributed=None, x0=None):
        """Solve eq. (33) from x0 (default 0, as the paper); force_at is s_1 (None: tip)."""
        t0 = time.perf_counter()
        q = self.case.check_actuation(q)
        force = np.zeros(3) if tip_force is None else np.asarray(tip_force, float)
        dist = np.zeros(3) if distributed is None else np.asarray(distributed, float)
        if force_at is None or force_at < 0:
            force_at = self.seg.full_length()
        cache: dict[bytes, tuple] = {}

        def evaluate(z):
            # SLSQP differences the objective and the constraints separately at the same
            # points: keep one finite-difference sweep of integrations.
            key = z.tobytes()
            if key not in cache:
                if len(cache) > 8 * z.size:
                    cache.clear()
                cache[key] = self._evaluate(z, q, force, force_at, dist)
            return cache[key]

        def values(z):
            energy, cons, _ = evaluate(z)
            return np.concatenate([[energy / self.energy_scale], cons])

        def jacobian(z):
            # Central differences: forward ones carry a bias h/2 f'' that, with Hessian
            # eigenvalues from 0.05 to ~600 (scaled), moved the optimum by ~0.03 mm at 85 deg.
            key = z.tobytes()
            if key not in jac_cache:
                jac_cache.clear()
                jac_cache[key] = _central_jacobian(values, z, self.fd_step)
            return jac_cache[key]

        jac_cache: dict[bytes, np.ndarray] = {}
        z0 = np.zeros((self.n + 2) * self.n_basis) if x0 is None else np.asarray(x0, float)
        res = minimize(lambda z: values(z)[0], z0, jac=lambda z: jacobian(z)[0].copy(),
                       method='SLSQP',
                       constraints=[{'type': 'eq', 'fun': lambda z: values(z)[1:],
                                     'jac': lambda z: np.ascontiguousarray(jacobian(z)[1:])}],
                       options={'ftol': self.ftol, 'maxiter': self.max_iterations})
        energy, cons, y_end = self._evaluate(res.x, q, force, force_at, dist)
        p, rot, tubes, _ = self._unpack(y_end)
        tip = p + self.seg.tip_length * tubes[0][1] @ _E3
        residual = float(np.max(np.abs(cons), initial=0.0))
        status = _SLSQP_STATUS.get(int(res.status), SolverStatus.NUMERICAL_FAILURE)
        message = str(res.message)
        if status == SolverStatus.CONVERGED and residual > 1e-7:
            status = SolverStatus.INFEASIBLE
            message = f'{message}; constraint residual {residual:.3g} exceeds 1e-07'
        return BaselineResult(
            success=status == SolverStatus.CONVERGED, status=status, message=message,
            nit=int(res.nit), nfev=int(res.nfev),
            solve_time_s=time.perf_counter() - t0, energy=float(energy),
            constraint_residual=residual, coefficients=res.x, tip_position=tip,
            tip_rotation=tubes[0][1] @ rot_z(-self.seg.tubes[0].alpha))
