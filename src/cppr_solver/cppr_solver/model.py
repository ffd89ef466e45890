"""The CPPR kinetostatic model of seed 001 as symbolic casadi functions (fast solver).

State reduction (derivation in docs/cppr_solver.md, sec. "Reduced states"). Write each tube's
stiffness-center frame relative to the centerline Bishop frame, R_i = R Q_i. The concentricity
constraint (9) says Q_i e1 is orthogonal to e3, so Q_i = Rz(theta_i) Rx(phi_i): theta_i is the
rotation of tube i about the centerline and phi_i the tilt of its frame about its own x axis.
With v = Rz(-theta_i) u = (v1, v2, 0) the centerline curvature seen by tube i, eqs. (12)-(13)
become

    sigma_i = ds/ds_i  = cos(phi_i) / (1 + x_i v2)                                   (12)
    u_iy = cos(phi_i) sigma_i v2 + sin(phi_i)^2 / x_i                                (13)
    u_iz = -sin(phi_i) sigma_i v2 + sin(phi_i) cos(phi_i) / x_i                      (13)
    d theta_i / ds_i = sin(phi_i) / x_i,   d phi_i / ds_i = u_ix - sigma_i v1

(identical to eqs. 12-13 after substituting R^T R_i = Rz(theta_i) Rx(phi_i); checked
numerically against the literal equations in the tests). The tube positions follow from eq. (4),
p_i = p - R_i r_i, so the integrated states are theta_i, phi_i, s_i (eq. 18), the energy
(eq. 19) and, when loads need positions, the centerline quaternion and position (eq. 30).

The free curvatures (eqs. 14-15) are polynomials of order N in s_1, written in the shifted
Legendre basis: u(s_1) = (1/L) sum_k z_k P_k(2 s_1/L - 1). This spans exactly the polynomials
of eq. (14)-(15), so the minimizer is the same; the basis is only better conditioned.
Integration is fixed-step RK4 over s_1, differentiated exactly by casadi.
"""
from __future__ import annotations

from dataclasses import dataclass
import math

import casadi as ca
import numpy as np

from cppr_solver.case import CaseSpec, SegmentSpec

__all__ = ['CpprModel', 'LoadStructure', 'NlpFunctions', 'legendre_basis',
           'legendre_to_monomial', 'tilt_constraint_kinds']

#: |sin(beta)| below this: tubes i and 1 glued with parallel (0) or antiparallel (pi) frames.
_PARALLEL_TOL = 1e-9


def legendre_basis(order: int, s_hat):
    """Shifted Legendre polynomials P_0..P_order at s_hat in [0, 1] (floats or casadi)."""
    t = 2.0 * s_hat - 1.0
    values = [1.0 + 0.0 * t, t]
    for k in range(1, order):
        values.append(((2 * k + 1) * t * values[k] - k * values[k - 1]) / (k + 1))
    return values[:order + 1]


def legendre_to_monomial(coeffs, length: float) -> np.ndarray:
    """Convert z (Legendre, scaled by 1/L) to a_k of eq. (14): u = sum_k a_k s_1^k (SI)."""
    from numpy.polynomial import legendre, polynomial

    in_t = legendre.leg2poly(np.asarray(coeffs, dtype=float))
    # Substitute t = 2 s_1 / L - 1 (Horner on polynomials) and apply the 1/L scale.
    out = np.zeros(1)
    for c in in_t[::-1]:
        out = polynomial.polyadd(polynomial.polymul(out, [-1.0, 2.0 / length]), [c])
    return np.asarray(out) / length


def tilt_constraint_kinds(seg: SegmentSpec) -> list[tuple[str, int]]:
    """Minimal form of the tip orientation constraint (27)-(28) on the tilts phi_i.

    R_1^T R_i = Rz(beta_i) with R_i = R Rz(theta_i) Rx(phi_i) holds iff theta_i - theta_1 =
    beta_i and: phi_i = phi_1 (beta_i = 0), phi_i = -phi_1 (beta_i = pi), or phi_i = phi_1 = 0
    (any other beta_i). The three components of eq. (28) have a rank-2 Jacobian in the first two
    cases (XZX Euler angles at gimbal lock), so the minimal set keeps the KKT system regular.
    """
    kinds: list[tuple[str, int]] = []
    tube1_zero = False
    for i in range(1, seg.n_tubes):
        beta = seg.tubes[i].beta - seg.tubes[0].beta
        if abs(math.sin(beta)) < _PARALLEL_TOL:
            kinds.append(('same' if math.cos(beta) > 0 else 'opposite', i))
        else:
            kinds.append(('zero', i))
            tube1_zero = True
    if tube1_zero:
        kinds.append(('zero', 0))
    return kinds


def relative_tip_angle(seg: SegmentSpec, i: int) -> float:
    """beta_i relative to tube 1 on the 2 pi branch nearest alpha_i - alpha_1."""
    beta = seg.tubes[i].beta - seg.tubes[0].beta
    alpha = seg.tubes[i].alpha - seg.tubes[0].alpha
    return beta + 2.0 * math.pi * round((alpha - beta) / (2.0 * math.pi))


@dataclass(frozen=True)
class LoadStructure:
    """Which load terms the symbolic energy contains (structural, not values).

    ``point_step`` in [0, M): the point force acts inside RK4 step k of segment
    ``point_segment`` (the step is split there); ``point_step == M``: on the rigid tip section.
    """

    point_force: bool = False
    point_segment: int = -1
    point_step: int = -1
    distributed: bool = False

    @property
    def needs_pose(self) -> bool:
        """Whether positions (and so the centerline frame) must be integrated."""
        return self.point_force or self.distributed


class FastFunction:
    """A casadi Function called through its zero-copy buffer interface.

    ``Function.__call__`` converts every argument and result between numpy and casadi types,
    which costs far more than evaluating these small functions; the buffer interface reads
    and writes preallocated numpy arrays directly. All outputs are packed into one vector.
    """

    def __init__(self, function: ca.Function):
        self.function = function
        self._inputs = [np.zeros(function.nnz_in(k)) for k in range(function.n_in())]
        self._output = np.zeros(function.nnz_out(0))
        self._buffer, self._trigger = function.buffer()
        for k, array in enumerate(self._inputs):
            self._buffer.set_arg(k, memoryview(array))
        self._buffer.set_res(0, memoryview(self._output))

    def __call__(self, *args) -> np.ndarray:
        """Evaluate; returns a fresh array (the packed outputs)."""
        for array, value in zip(self._inputs, args):
            array[:] = value
        self._trigger()
        return self._output.copy()


def packed_function(name: str, inputs, outputs) -> FastFunction:
    flat = ca.vertcat(*[ca.vec(ca.densify(out)) for out in outputs])
    return FastFunction(ca.Function(name, inputs, [flat]))


class NlpFunctions:
    """The NLP of one load structure: f, g and their exact derivatives as fast functions.

    ``fg(z, P) -> (f, g)``, ``grad(z, P) -> (f, grad f, g, J)``, ``hess(z, lambda, P)`` is the
    Hessian of f + lambda^T g (built on first use: it is large).
    """

    def __init__(self, z, p, f, g):
        self.n, self.m = z.shape[0], g.shape[0]
        self._fg = packed_function('cppr_fg', [z, p], [f, g])
        self._grad = packed_function('cppr_grad', [z, p],
                                     [f, ca.gradient(f, z), g, ca.jacobian(g, z)])
        self._symbols = (z, p, f, g)
        self._hess = None

    def fg(self, z, p) -> tuple[float, np.ndarray]:
        """Objective and constraints."""
        out = self._fg(z, p)
        return float(out[0]), out[1:]

    def grad(self, z, p):
        """Objective, its gradient, constraints and their Jacobian (m x n)."""
        n, m = self.n, self.m
        out = self._grad(z, p)
        jac = out[1 + n + m:].reshape(n, m).T   # casadi stores column-major
        return float(out[0]), out[1:1 + n], out[1 + n:1 + n + m], jac

    def build_hessian(self) -> None:
        """Build the Hessian function now (it is built on first use otherwise)."""
        if self._hess is None:
            z_sym, p_sym, f, g = self._symbols
            lam_sym = ca.SX.sym('lam', self.m)
            hess = ca.hessian(f + ca.dot(lam_sym, g), z_sym)[0]
            self._hess = packed_function('cppr_hess', [z_sym, lam_sym, p_sym], [hess])

    def hess(self, z, lam, p) -> np.ndarray:
        """Hessian of the Lagrangian f + lambda^T g with respect to z (symmetrized)."""
        self.build_hessian()
        h = self._hess(z, lam, p).reshape(self.n, self.n)
        return 0.5 * (h + h.T)


class CpprModel:
    """Symbolic model of one case: the NLP of eq. (33) per load structure, and the shape."""

    def __init__(self, case: CaseSpec):
        self.case = case
        self.order = case.polynomial_order
        self.n_basis = self.order + 1
        self.steps = case.integration_steps
        self.var_slices: list[slice] = []
        start = 0
        for seg in case.segments:
            size = (seg.n_tubes + 2) * self.n_basis
            self.var_slices.append(slice(start, start + size))
            start += size
        self.n_vars = start
        self.n_actuations = case.n_actuations
        self.n_params = self.n_actuations + 7
        self.energy_scale = sum(
            sum(float(t.ei_y(seg.length)) for t in seg.tubes) / seg.length
            for seg in case.segments)
        self.carried_ei = [sum(s.transmission_bending_stiffness for s in case.segments[j + 1:])
                           for j in range(len(case.segments))]
        self.tilt_kinds = [tilt_constraint_kinds(seg) for seg in case.segments]
        self.n_constraints = sum(2 * (seg.n_tubes - 1) + len(kinds)
                                 for seg, kinds in zip(case.segments, self.tilt_kinds))
        self._nlp_cache: dict[LoadStructure, NlpFunctions] = {}
        self._shape = None

    # ----------------------------------------------------------------- parameters
    def pack_parameters(self, q, force=(0.0, 0.0, 0.0), distributed=(0.0, 0.0, 0.0),
                        force_local_s: float = 0.0) -> np.ndarray:
        """P = [q, F, f, s_F (local s_1 of the point force in its segment)]."""
        return np.concatenate([np.asarray(q, float), np.asarray(force, float),
                               np.asarray(distributed, float), [float(force_local_s)]])

    def _split_parameters(self, p):
        na = self.n_actuations
        return p[:na], p[na:na + 3], p[na + 3:na + 6], p[na + 6]

    # ----------------------------------------------------------------- local model
    def _local(self, j: int, zj, s1, y, pose: bool):
        """Return the derivatives of the reduced states at s_1 and the per-tube quantities."""
        seg = self.case.segments[j]
        n, nb, length = seg.n_tubes, self.n_basis, seg.length
        basis = legendre_basis(self.order, s1 / length)

        def poly(k):
            return sum(zj[k * nb + m] * basis[m] for m in range(nb)) / length

        ux, uy = poly(0), poly(1)
        tubes = []
        for i, tube in enumerate(seg.tubes):
            theta, phi = y[i], y[n + i]
            s_i = s1 if i == 0 else y[2 * n + i - 1]
            ct, st = ca.cos(theta), ca.sin(theta)
            v1, v2 = ct * ux + st * uy, -st * ux + ct * uy
            cp, sp = ca.cos(phi), ca.sin(phi)
            x_i = tube.offset.symbolic(s_i)
            sigma = cp / (1.0 + x_i * v2)                                    # eq. (12)
            tubes.append(dict(v1=v1, v2=v2, cp=cp, sp=sp, x=x_i, sigma=sigma, s=s_i,
                              uix=poly(2 + i)))
        ds = tubes[0]['sigma']                                               # ds/ds_1
        d_theta, d_phi, d_s = [], [], []
        d_energy = 0.5 * self.carried_ei[j] * (ux * ux + uy * uy) * ds        # sec. II-J
        for i, (tube, t) in enumerate(zip(seg.tubes, tubes)):
            dsi = ds / t['sigma']                                            # eq. (18)
            t['uiy'] = t['cp'] * t['sigma'] * t['v2'] + t['sp'] * t['sp'] / t['x']   # eq. (13)
            t['uiz'] = -t['sp'] * t['sigma'] * t['v2'] + t['sp'] * t['cp'] / t['x']  # eq. (13)
            t['dsi'] = dsi
            d_theta.append(t['sp'] / t['x'] * dsi)
            d_phi.append((t['uix'] - t['sigma'] * t['v1']) * dsi)
            if i > 0:
                d_s.append(dsi)
            d_energy += 0.5 * (tube.ei_x.symbolic(t['s']) * t['uix'] ** 2            # eq. (16)
                               + tube.ei_y.symbolic(t['s']) * t['uiy'] ** 2          # eq. (19)
                               + tube.gj.symbolic(t['s']) * t['uiz'] ** 2) * dsi
        deriv = d_theta + d_phi + d_s + [d_energy]
        if pose:
            w, a, b, c = y[3 * n], y[3 * n + 1], y[3 * n + 2], y[3 * n + 3]
            wx, wy = 0.5 * ux * ds, 0.5 * uy * ds                            # eq. (30)
            deriv += [-a * wx - b * wy, w * wx - c * wy, w * wy + c * wx, a * wy - b * wx]
            tangent = _quat_e3(w, a, b, c)
            deriv += [tangent[k] * ds for k in range(3)]                      # eq. (30)
        return deriv, dict(ux=ux, uy=uy, ds=ds, tubes=tubes)

    def _rhs(self, j, zj, s1, y, pose: bool, distributed: bool):
        deriv, local = self._local(j, zj, s1, y, pose)
        if pose and distributed:
            deriv += self._load_point(j, y, local)                           # eq. (20)
        return ca.vertcat(*deriv)

    def _load_point(self, j, y, local):
        """Where loads act: the centerline p, or tube 1's stiffness center p_1 (eqs. 20-21)."""
        n = self.case.segments[j].n_tubes
        p = y[3 * n + 4:3 * n + 7]
        if self.case.load_point == 'centerline':
            return [p[k] for k in range(3)]
        rot = _quat_matrix(y[3 * n], y[3 * n + 1], y[3 * n + 2], y[3 * n + 3])
        theta1 = y[0]
        x1 = local['tubes'][0]['x']
        radial = ca.mtimes(rot, ca.vertcat(ca.cos(theta1), ca.sin(theta1), 0.0))
        return [p[k] - x1 * radial[k] for k in range(3)]                     # eq. (4)

    # ----------------------------------------------------------------- integration
    def _initial_state(self, j, qj, pose: bool, distributed: bool):
        seg = self.case.segments[j]
        y0 = [t.alpha for t in seg.tubes] + [0.0] * seg.n_tubes                # eq. (24)
        y0 += [qj[i] - qj[0] for i in range(1, seg.n_tubes)]                  # eq. (23)
        y0 += [0.0]
        if pose:
            y0 += [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, -qj[0]]                       # eq. (26)
            if distributed:
                y0 += [0.0, 0.0, 0.0]
        return ca.vertcat(*y0)

    def _grid(self, j, structure: LoadStructure | None, s_force):
        """Node list along s_1 (floats, plus s_F where a point force splits a step)."""
        seg = self.case.segments[j]
        h = seg.length / self.steps
        nodes = [k * h for k in range(self.steps + 1)]
        split = None
        if (structure is not None and structure.point_force and structure.point_segment == j
                and structure.point_step < self.steps):
            k = structure.point_step
            nodes.insert(k + 1, s_force)
            split = k + 1
        return nodes, split

    def _integrate(self, j, zj, qj, structure, s_force, pose, distributed, record=False):
        nodes, split = self._grid(j, structure, s_force)
        y = self._initial_state(j, qj, pose, distributed)
        states = [y]
        y_split = None
        for k in range(len(nodes) - 1):
            a, b = nodes[k], nodes[k + 1]
            y = _rk4(lambda s, yy: self._rhs(j, zj, s, yy, pose, distributed), a, b - a, y)
            if record:
                states.append(y)
            if split is not None and k + 1 == split:
                y_split = y
        return y, states, nodes, y_split

    # ----------------------------------------------------------------- the NLP
    def nlp(self, structure: LoadStructure = LoadStructure()) -> NlpFunctions:
        """Return (building on first use) the NLP functions for a load structure."""
        cached = self._nlp_cache.get(structure)
        if cached is None:
            cached = self._build_nlp(structure)
            self._nlp_cache[structure] = cached
        return cached

    def _build_nlp(self, structure: LoadStructure) -> NlpFunctions:
        z = ca.SX.sym('z', self.n_vars)
        p = ca.SX.sym('P', self.n_params)
        q, force, dist, s_force = self._split_parameters(p)
        pose = structure.needs_pose
        energy = 0.0
        constraints = []
        base_p = ca.DM.zeros(3)
        base_r = ca.DM.eye(3)
        q_slices = self.case.actuation_slices()
        for j, seg in enumerate(self.case.segments):
            zj, qj = z[self.var_slices[j]], q[q_slices[j]]
            y_end, _, _, y_split = self._integrate(j, zj, qj, structure, s_force, pose,
                                                   structure.distributed)
            n = seg.n_tubes
            energy += y_end[3 * n - 1]                                       # eqs. (19), (22)
            constraints += self._tip_constraints(j, y_end)
            if not pose:
                continue
            tip = self._tip_frames(j, y_end)
            p_l, tangent = tip['p'], tip['axis']
            tip_local = p_l + seg.tip_length * tangent
            if structure.distributed:                                        # eq. (20)
                integral = y_end[3 * n + 7:3 * n + 10]
                ext = seg.tip_length * p_l + 0.5 * seg.tip_length ** 2 * tangent
                energy -= ca.dot(dist, (seg.length + seg.tip_length) * base_p
                                 + ca.mtimes(base_r, integral + ext))
            if structure.point_force and structure.point_segment == j:        # eq. (21)
                if structure.point_step < self.steps:
                    local = self._local(j, zj, s_force, y_split, True)[1]
                    where = ca.vertcat(*self._load_point(j, y_split, local))
                else:
                    where = p_l + (s_force - seg.length) * tangent
                energy -= ca.dot(force, base_p + ca.mtimes(base_r, where))
            base_p = base_p + ca.mtimes(base_r, tip_local)
            base_r = ca.mtimes(base_r, tip['next_base'])
        return NlpFunctions(z, p, energy / self.energy_scale, ca.vertcat(*constraints))

    def _tip_frames(self, j, y_end):
        """Frames at s_1 = L of segment j (local coordinates).

        The glued, uncut tip section is a rigid body attached to the tube cross-sections, so
        it follows the material frame R_1(L) = R Rz(theta_1) Rx(phi_1), not the centerline
        tangent: with a common tilt phi_1 = phi_2 (allowed by eq. 28 for beta = 0) the
        tangent could otherwise turn at the very tip at no energy cost, a mechanism that a
        moment on the tip section (a force beyond L) would drive without bound as N grows.
        ``body`` = R_1(L) Rz(-alpha_1) (the tip frame), ``axis`` its z axis, ``next_base``
        the Bishop frame turned minimally (about tube 1's x axis) onto that axis: the base of
        the next segment, whose transmission is torsionally rigid (sec. II-J).
        """
        seg = self.case.segments[j]
        n = seg.n_tubes
        rot = _quat_matrix(*[y_end[3 * n + k] for k in range(4)])
        theta1, phi1 = y_end[0], y_end[n]
        tilt = ca.mtimes(ca.mtimes(_rz(theta1), _rx(phi1)), _rz(-theta1))
        body = ca.mtimes(ca.mtimes(rot, ca.mtimes(_rz(theta1), _rx(phi1))),
                         _rz(-seg.tubes[0].alpha))
        return {'p': y_end[3 * n + 4:3 * n + 7], 'body': body, 'axis': body[:, 2],
                'next_base': ca.mtimes(rot, tilt)}

    def _tip_constraints(self, j, y_end):
        """Eqs. (28)-(29) in minimal form (see tilt_constraint_kinds), scaled to O(1)."""
        seg = self.case.segments[j]
        n, length = seg.n_tubes, seg.length
        out = []
        for i in range(1, n):
            out.append((y_end[2 * n + i - 1] - length) / length)             # eq. (29)
            out.append(y_end[i] - y_end[0] - relative_tip_angle(seg, i))      # eq. (28)
        for kind, i in self.tilt_kinds[j]:                                    # eq. (28)
            if kind == 'same':
                out.append(y_end[n + i] - y_end[n])
            elif kind == 'opposite':
                out.append(y_end[n + i] + y_end[n])
            else:
                out.append(y_end[n + i])
        return out

    # ----------------------------------------------------------------- the shape
    def shape(self, z, p) -> dict[str, np.ndarray]:
        """Node data of every segment and the tip pose at coefficients z, parameters P.

        Keys (segment j): P{j} (3, K) positions, R{j} (9, K) Bishop frames (column-major),
        TH{j}, PH{j}, SI{j} (n, K) theta_i, phi_i, s_i, U{j} (3n, K) tube curvatures,
        UC{j} (2, K) centerline curvature, SIG{j} (n, K) sigma_i; p_tip, R_tip, E_elastic.
        """
        if self._shape is None:
            self._shape = self._build_shape()
        function, layout = self._shape
        flat = function(z, p)
        return {key: flat[start:start + rows * cols].reshape(cols, rows).T
                for key, (start, rows, cols) in layout.items()}

    def _build_shape(self):
        z = ca.SX.sym('z', self.n_vars)
        p = ca.SX.sym('P', self.n_params)
        q = p[:self.n_actuations]
        outputs, names = [], []
        base_p = ca.DM.zeros(3)
        base_r = ca.DM.eye(3)
        energy = 0.0
        for j, (seg, sl) in enumerate(zip(self.case.segments, self.case.actuation_slices())):
            zj = z[self.var_slices[j]]
            _, states, nodes, _ = self._integrate(j, zj, q[sl], None, 0.0, True, False,
                                                  record=True)
            n = seg.n_tubes
            cols = {key: [] for key in ('P', 'R', 'TH', 'PH', 'SI', 'U', 'UC', 'SIG')}
            for s1, y in zip(nodes, states):
                local = self._local(j, zj, s1, y, True)[1]
                rot = ca.mtimes(base_r, _quat_matrix(*[y[3 * n + k] for k in range(4)]))
                cols['P'].append(base_p + ca.mtimes(base_r, y[3 * n + 4:3 * n + 7]))
                cols['R'].append(ca.reshape(rot, 9, 1))
                cols['TH'].append(y[0:n])
                cols['PH'].append(y[n:2 * n])
                cols['SI'].append(ca.vertcat(s1, y[2 * n:3 * n - 1]))
                cols['U'].append(ca.vertcat(*[ca.vertcat(t['uix'], t['uiy'], t['uiz'])
                                              for t in local['tubes']]))
                cols['UC'].append(ca.vertcat(local['ux'], local['uy']))
                cols['SIG'].append(ca.vertcat(*[t['sigma'] for t in local['tubes']]))
            y_end = states[-1]
            energy += y_end[3 * n - 1]
            for key, col in cols.items():
                outputs.append(ca.horzcat(*col))
                names.append(f'{key}{j}')
            tip = self._tip_frames(j, y_end)
            tip_local = tip['p'] + seg.tip_length * tip['axis']
            tip_rot = ca.mtimes(base_r, tip['body'])
            base_p = base_p + ca.mtimes(base_r, tip_local)
            base_r = ca.mtimes(base_r, tip['next_base'])
        outputs += [base_p, ca.reshape(tip_rot, 9, 1), energy]
        names += ['p_tip', 'R_tip', 'E_elastic']
        layout, start = {}, 0
        for name, out in zip(names, outputs):
            rows, cols = out.shape
            layout[name] = (start, rows, cols)
            start += rows * cols
        return packed_function('cppr_shape', [z, p], outputs), layout


def _rk4(rhs, s, h, y):
    k1 = rhs(s, y)
    k2 = rhs(s + 0.5 * h, y + 0.5 * h * k1)
    k3 = rhs(s + 0.5 * h, y + 0.5 * h * k2)
    k4 = rhs(s + h, y + h * k3)
    return y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def _quat_e3(w, a, b, c):
    """Third column of the rotation of the (not necessarily unit) quaternion (w, a, b, c)."""
    norm = w * w + a * a + b * b + c * c
    return [2.0 * (a * c + w * b) / norm, 2.0 * (b * c - w * a) / norm,
            (w * w - a * a - b * b + c * c) / norm]


def _quat_matrix(w, a, b, c):
    norm = w * w + a * a + b * b + c * c
    return ca.vertcat(
        ca.horzcat(w * w + a * a - b * b - c * c, 2 * (a * b - w * c), 2 * (a * c + w * b)),
        ca.horzcat(2 * (a * b + w * c), w * w - a * a + b * b - c * c, 2 * (b * c - w * a)),
        ca.horzcat(2 * (a * c - w * b), 2 * (b * c + w * a), w * w - a * a - b * b + c * c),
    ) / norm


def _rx(angle):
    c, s = ca.cos(angle), ca.sin(angle)
    return ca.vertcat(ca.horzcat(1.0, 0.0, 0.0), ca.horzcat(0.0, c, -s), ca.horzcat(0.0, s, c))


def _rz(angle):
    c, s = ca.cos(angle), ca.sin(angle)
    return ca.vertcat(ca.horzcat(c, -s, 0.0), ca.horzcat(s, c, 0.0), ca.horzcat(0.0, 0.0, 1.0))
