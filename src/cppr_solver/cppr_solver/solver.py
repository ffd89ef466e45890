"""Fast solver of the CPPR kinetostatic model (seed 001, eq. 33) and its result object.

:class:`CpprSolver` builds the symbolic model of a case once (casadi, exact derivatives of a
fixed-step RK4 integration), then each :meth:`CpprSolver.solve` runs the equality-constrained
SQP of :mod:`cppr_solver.sqp` warm-started from the previous solution (along a sweep) or from
the paper's initial guess x = 0. Results are :class:`CpprResult` objects in the manner of scipy's
OptimizeResult; a solve that does not converge, or whose constraint residual exceeds the stated
tolerance, has ``success`` False and says why in ``message``.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
import math
import time

import numpy as np

from cppr_solver.case import CaseError, CaseSpec
from cppr_solver.initial_guess import ConstantCurvatureGuess
from cppr_solver.limits import slot_closure_curvature, strain_limit_curvature
from cppr_solver.model import CpprModel, LoadStructure, legendre_to_monomial, relative_tip_angle
from cppr_solver.so3 import log_so3, rot_x, rot_z
from cppr_solver.sqp import SQPOptions, SQPResult, minimize_equality_sqp
from ctr_models.results import SolverResult, SolverStatus

__all__ = ['CpprResult', 'CpprSolver', 'SolveRequestError', 'TubeResult', 'WarmStart']


#: A warm start that has not converged after this many iterations is abandoned for a cold
#: start (which converges in 2-15 iterations on the paper's cases).
WARM_MAX_ITERATIONS = 15


class SolveRequestError(CaseError):
    """Invalid solve request (actuation, loads, options); the message names the field."""


@dataclass
class WarmStart:
    """What a later solve reuses: coefficients, multipliers and the BFGS Hessian."""

    coefficients: np.ndarray
    multipliers: np.ndarray
    hessian: np.ndarray | None = None
    structure: LoadStructure | None = None
    q: np.ndarray | None = None


@dataclass
class TubeResult:
    """Per-tube part of a solution, at the integration nodes of its segment."""

    name: str
    segment: int
    s: np.ndarray                 # s_i at the nodes (m), s_i(0) first, s_i(L) last
    theta: np.ndarray             # rotation about the centerline, rad
    phi: np.ndarray               # tilt about the tube's x axis, rad
    curvature: np.ndarray         # (K, 3) u_i = (u_ix, u_iy, u_iz), 1/m
    bending_curvature: np.ndarray  # |(u_ix, u_iy)|, 1/m
    strain_limit_curvature: np.ndarray          # eq. (39), 1/m
    slot_closure_curvature: np.ndarray | None   # eq. (38), 1/m (None: no slot data)

    @property
    def s_tip(self) -> float:
        """s_i(L): must equal L (eq. 29)."""
        return float(self.s[-1])

    @property
    def max_bending_curvature(self) -> float:
        """Largest |(u_ix, u_iy)| along the tube (1/m)."""
        return float(np.max(self.bending_curvature))

    @property
    def exceeds_strain_limit(self) -> bool:
        """Whether the bending curvature exceeds eq. (39) anywhere."""
        return bool(np.any(self.bending_curvature > self.strain_limit_curvature))

    @property
    def exceeds_slot_closure(self) -> bool:
        """Whether the bending curvature exceeds eq. (38) anywhere (slots would touch)."""
        if self.slot_closure_curvature is None:
            return False
        return bool(np.any(self.bending_curvature > self.slot_closure_curvature))

    def summary(self) -> dict:
        """JSON-ready summary."""
        slot = (None if self.slot_closure_curvature is None
                else float(np.min(self.slot_closure_curvature)))
        return {'name': self.name, 'segment': self.segment, 's_base': float(self.s[0]),
                's_tip': self.s_tip, 'max_bending_curvature': self.max_bending_curvature,
                'slot_closure_curvature': slot,
                'strain_limit_curvature': float(np.min(self.strain_limit_curvature)),
                'exceeds_slot_closure': self.exceeds_slot_closure,
                'exceeds_strain_limit': self.exceeds_strain_limit,
                'tip_twist': float(self.theta[-1] - self.theta[0]),
                'tip_tilt': float(self.phi[-1])}


@dataclass(slots=True)
class CpprResult(SolverResult):
    """Solution of eq. (33) for one actuation and load (:class:`ctr_models.results.SolverResult`).

    ``status`` is the SQP's, or INFEASIBLE (converged, but the constraint residual exceeds
    ``constraint_tolerance``) or NONPHYSICAL (a tube folded over its stiffness center).
    ``nit``, ``nfev``, ``ngev``, ``nhev``: SQP iterations and evaluations of (f, g), gradients
    and Hessians, over every attempt of the solve (warm, cold, exact-Hessian retry).
    """

    success: bool
    status: SolverStatus
    message: str
    nit: int
    nfev: int
    ngev: int
    nhev: int
    solve_time_s: float            # wall time of the solve, building excluded
    energy: float                  # total potential energy E of eq. (22), J
    elastic_energy: float          # J
    constraint_residual: float     # max(|eq. 28| rad, |eq. 29| / L)
    constraint_tolerance: float
    length_residual_m: float       # max |s_i(L) - L|
    orientation_residual_rad: float
    optimality: float              # KKT residual (scaled units)
    coefficients: np.ndarray       # z: Legendre coefficients (see model.py)
    multipliers: np.ndarray
    s: np.ndarray                  # (K,) s_1 along the robot, segments concatenated, m
    positions: np.ndarray          # (K, 3) centerline, m
    rotations: np.ndarray          # (K, 3, 3) centerline frames (z along the tangent)
    tip_position: np.ndarray       # (3,) end of the rigid tip section, m
    tip_rotation: np.ndarray       # (3, 3) tip frame (tube 1 material frame)
    tubes: list[TubeResult]
    q: np.ndarray
    tip_force: np.ndarray
    force_at: float | None         # s_1 where the point force acted (m); None: no point force
    distributed_force: np.ndarray
    warm_start: WarmStart | None = None
    build_time_s: float = 0.0      # symbolic building done by this call (first use only)

    @property
    def fun(self) -> float:
        """scipy-style alias of ``energy``."""
        return self.energy

    @property
    def x(self) -> np.ndarray:
        """scipy-style alias of ``coefficients``."""
        return self.coefficients

    @property
    def curvature_limit_exceeded(self) -> bool:
        """Whether any tube exceeds its slot-closure or strain-limit curvature."""
        return any(t.exceeds_slot_closure or t.exceeds_strain_limit for t in self.tubes)

    @property
    def tip_bend_angle(self) -> float:
        """Angle between the base and tip tangents (rad)."""
        return float(math.acos(max(-1.0, min(1.0, self.tip_rotation[2, 2]))))

    def to_dict(self, centerline: bool = True) -> dict:
        """JSON-ready dict (keys of the CLI's --json output)."""
        out = {**self.summary(), 'solve_time_s': self.solve_time_s,
               'energy': self.energy, 'elastic_energy': self.elastic_energy,
               'constraint_residual': self.constraint_residual,
               'constraint_tolerance': self.constraint_tolerance,
               'tip_position': self.tip_position.tolist(),
               'tip_rotation': self.tip_rotation.tolist(),
               'tip_bend_angle_deg': math.degrees(self.tip_bend_angle),
               'q': self.q.tolist(), 'tip_force': self.tip_force.tolist(),
               'force_at': self.force_at, 'distributed_force': self.distributed_force.tolist(),
               'curvature_limit_exceeded': self.curvature_limit_exceeded,
               'tubes': [t.summary() for t in self.tubes]}
        if centerline:
            out['centerline'] = {'s': self.s.tolist(), 'positions': self.positions.tolist(),
                                 'rotations': self.rotations.tolist()}
        return out


@dataclass(frozen=True)
class _Attempt:
    """One SQP run of a solve, with what it was run for."""

    sqp: SQPResult
    structure: LoadStructure
    q: np.ndarray
    mode: str              # 'bfgs' or 'exact'


def _vector3(field_name: str, value) -> np.ndarray:
    if value is None:
        return np.zeros(3)
    v = np.asarray(value, dtype=float).ravel()
    if v.size != 3:
        raise SolveRequestError(f'{field_name}: expected 3 components (N), got {v.size}')
    if not np.all(np.isfinite(v)):
        raise SolveRequestError(f'{field_name}: components must be finite, got {v.tolist()}')
    return v


#: Largest point force (N) and distributed force (N/m) a request may carry. The paper's loads
#: are 50 g (0.49 N) at the tip; on Case 1 0.5 N already bends the tubes past their strain
#: limit, 5 N still converges (folded), 20 N no longer does within 40 iterations. Beyond these
#: limits a request is refused instead of running to the iteration limit (a load of 1e3 to
#: 1e300 N did). Both are per-solver settings (``max_force``, ``max_distributed_force``).
MAX_FORCE_N = 10.0
MAX_DISTRIBUTED_FORCE_N_PER_M = 100.0


def _force_location(force: np.ndarray, force_at: float | None, robot_length: float
                    ) -> float | None:
    """Where the point force acted (s_1, m): None without one; the tip for None/negative."""
    if not np.any(force != 0):
        return None
    return robot_length if force_at is None or force_at < 0 else float(force_at)


def _check_magnitude(field_name: str, value: np.ndarray, limit: float, unit: str) -> None:
    largest = float(np.max(np.abs(value)))
    # scaled so that 1e300 N does not overflow to inf in the sum of squares
    magnitude = largest * float(np.linalg.norm(value / largest)) if largest > 0 else 0.0
    if magnitude > limit:
        raise SolveRequestError(f'{field_name}: magnitude {magnitude:.6g} {unit} exceeds the '
                                f"solver's limit of {limit:g} {unit} (max_force / "
                                'max_distributed_force)')


class CpprSolver:
    """Solve the CPPR kinetostatic model of one case, fast, with warm starts."""

    def __init__(self, case: CaseSpec, hessian: str = 'auto', max_iterations: int = 40,
                 tol_optimality: float = 1e-7, tol_feasibility: float = 1e-11,
                 constraint_tolerance: float = 1e-8, max_force: float = MAX_FORCE_N,
                 max_distributed_force: float = MAX_DISTRIBUTED_FORCE_N_PER_M):
        if hessian not in ('auto', 'bfgs', 'exact'):
            raise ValueError(f"hessian: must be 'auto', 'bfgs' or 'exact', got {hessian!r}")
        if constraint_tolerance <= 0:
            raise ValueError(f'constraint_tolerance: must be > 0, got {constraint_tolerance!r}')
        self.case = case
        self.model = CpprModel(case)
        self.guess = ConstantCurvatureGuess(self.model)
        self.hessian = hessian
        self.options = SQPOptions(tol_optimality=tol_optimality,
                                  tol_feasibility=tol_feasibility,
                                  max_iterations=max_iterations)
        self.constraint_tolerance = constraint_tolerance
        if not (max_force > 0 and max_distributed_force > 0):
            raise ValueError(f'max_force and max_distributed_force must be > 0, got '
                             f'{max_force!r}, {max_distributed_force!r}')
        self.max_force = float(max_force)
        self.max_distributed_force = float(max_distributed_force)
        self._last: WarmStart | None = None
        self._reference_hessian: np.ndarray | None = None

    # ------------------------------------------------------------------ requests
    def _check_load_point(self, structure: LoadStructure) -> None:
        """Refuse what the case's ``load_point`` cannot honour.

        ``stiffness_center`` (eqs. 20-21) places a force at tube 1's stiffness center, which
        is defined along the patterned sections only; on the glued, uncut tip section (the
        tip itself included) no such point exists, and placing the force on the centerline
        there instead would silently change the request.
        """
        if (self.case.load_point == 'stiffness_center' and structure.point_force
                and structure.point_step >= self.model.steps):
            seg = self.case.segments[structure.point_segment]
            raise SolveRequestError(
                "force_at: with load_point 'stiffness_center' a point force must act on the "
                f'patterned section of segment {structure.point_segment} (s_1 < L = '
                f'{seg.length:.6g} m from its base), not on its rigid tip section or the tip; '
                "use load_point 'centerline' for a force at the tip")

    def load_structure(self, force_at: float | None, has_force: bool,
                       has_distributed: bool) -> tuple[LoadStructure, float]:
        """Map a force location (s_1 along the robot, None/negative: tip) to the structure."""
        if not has_force:
            return LoadStructure(distributed=has_distributed), 0.0
        total = self.case.robot_length
        if force_at is None or force_at < 0:
            force_at = total
        if not math.isfinite(force_at) or force_at > total * (1 + 1e-12):
            raise SolveRequestError(f'force_at: must be in [0, {total:.6g}] m (s_1 along the '
                                    f'robot, tip sections included), got {force_at!r}')
        start = 0.0
        for j, seg in enumerate(self.case.segments):
            end = start + seg.full_length()
            if force_at <= end * (1 + 1e-12) or j == len(self.case.segments) - 1:
                local = min(max(force_at - start, 0.0), seg.full_length())
                if local < seg.length:
                    step = min(int(local / (seg.length / self.model.steps)), self.model.steps - 1)
                else:
                    step = self.model.steps
                return LoadStructure(True, j, step, has_distributed), local
            start = end
        raise AssertionError('unreachable')

    def prepare(self, structure: LoadStructure | None = None) -> float:
        """Build the symbolic functions a solve with this load structure needs.

        Returns the seconds spent (0 when already built). :meth:`solve` calls it before
        starting its clock, so ``solve_time_s`` never includes building.
        """
        t0 = time.perf_counter()
        structure = LoadStructure() if structure is None else structure
        self.reference_hessian()
        self.model.shape(np.zeros(self.model.n_vars),
                         self.model.pack_parameters(np.zeros(self.model.n_actuations)))
        nlp = self.model.nlp(structure)
        if self.hessian != 'bfgs':
            nlp.build_hessian()
        return time.perf_counter() - t0

    def reference_hessian(self) -> np.ndarray:
        """Exact Hessian at the straight, unloaded configuration (BFGS start for cold solves)."""
        if self._reference_hessian is None:
            nlp = self.model.nlp(LoadStructure())
            params = self.model.pack_parameters(np.zeros(self.model.n_actuations))
            self._reference_hessian = nlp.hess(np.zeros(self.model.n_vars),
                                               np.zeros(self.model.n_constraints), params)
        return self._reference_hessian

    def reset_warm_start(self):
        """Forget the last solution: the next solve starts cold."""
        self._last = None

    def solve(self, q, tip_force=None, force_at: float | None = None, distributed=None,
              warm_start: WarmStart | str | None = 'auto') -> CpprResult:
        """Solve eq. (33) for actuation ``q`` (m, one per tube, proximal segment first).

        ``tip_force`` (N, base frame) acts at s_1 = ``force_at`` along the robot (None or
        negative: the tip); ``distributed`` is a force per unit s_1 (N/m) on the whole robot.
        ``warm_start``: 'auto' (the last converged solve of this solver, used under load),
        None (cold: the constant-curvature shape, through the unloaded solution under load)
        or an explicit :class:`WarmStart` (tried first in any case; e.g. zeros for the
        paper's x = 0). Raises SolveRequestError (a ValueError) on invalid input only.
        """
        q = self._check_q(q)
        force = _vector3('tip_force', tip_force)
        dist = _vector3('distributed', distributed)
        _check_magnitude('tip_force', force, self.max_force, 'N')
        _check_magnitude('distributed', dist, self.max_distributed_force, 'N/m')
        if force_at is not None and not math.isfinite(force_at):
            raise SolveRequestError(f'force_at: must be finite, got {force_at!r}')
        structure, local_s = self.load_structure(force_at, bool(np.any(force != 0)),
                                                 bool(np.any(dist != 0)))
        self._check_load_point(structure)
        build_time = self.prepare(structure)
        t0 = time.perf_counter()
        start = self._last if warm_start == 'auto' else warm_start
        if isinstance(start, str) or not (start is None or isinstance(start, WarmStart)):
            raise SolveRequestError(f"warm_start: must be 'auto', None or a WarmStart, "
                                    f'got {start!r}')
        loads = (structure, q, force, dist, local_s)
        counts = {'nit': 0, 'nfev': 0, 'ngev': 0, 'nhev': 0}
        notes = []
        attempt = None
        explicit = isinstance(warm_start, WarmStart)
        if start is not None and (structure != LoadStructure() or explicit):
            # Under load the previous shape is the best start. Unloaded, the constant-
            # curvature shape is better (exact for constant tubes, feasible, twist-free) and
            # the previous solve only lends its BFGS matrix.
            attempt = self._attempt(loads, self._predict(start, loads), start, None, counts,
                                    max_iterations=WARM_MAX_ITERATIONS)
            if not attempt.sqp.success:
                notes.append(f'warm start failed ({attempt.sqp.message}); restarted cold')
        if attempt is None or not attempt.sqp.success:
            attempt = self._cold(loads, None, counts, start)
        if not attempt.sqp.success and attempt.mode == 'bfgs':
            notes.append(f'BFGS failed ({attempt.sqp.message}); retried with exact Hessians')
            attempt = self._cold(loads, 'exact', counts)
        message = attempt.sqp.message
        if notes and attempt.sqp.success:
            message = f"{message} ({'; '.join(notes)})"
        # the counts of every attempt of this solve, not only of the last one
        attempt = dataclasses.replace(attempt, sqp=dataclasses.replace(
            attempt.sqp, message=message, **counts))
        result = self._make_result(attempt, q, force, force_at, dist, t0)
        result.build_time_s = build_time
        if result.success:
            self._last = result.warm_start
        return result

    def _predict(self, start: WarmStart, loads) -> np.ndarray:
        """Return the warm start: the previous coefficients, or them shifted.

        The shift is the change of the constant-curvature guess; the candidate that violates
        the constraints at the new q less is used. The shift is exact for planar unloaded
        sweeps but, on a twisted (loaded, 3D) shape, it changes u_ix against the local v1 and
        so the tilts, which the tip-twist constraints amplify by 1/x_i.
        """
        z_prev = np.array(start.coefficients, dtype=float)
        q = loads[1]
        if start.q is None or np.shape(start.q) != np.shape(q):
            return z_prev
        z_shift = z_prev + self.guess(q) - self.guess(start.q)
        nlp = self.model.nlp(loads[0])
        params = self.model.pack_parameters(q, loads[2], loads[3], loads[4])
        violation = [float(np.max(np.abs(nlp.fg(z, params)[1]))) for z in (z_prev, z_shift)]
        return z_shift if violation[1] < violation[0] else z_prev

    def _cold(self, loads, hessian, counts, start=None):
        """From the constant-curvature shape; under load, through the unloaded solution."""
        structure, q = loads[0], loads[1]
        z0 = self.guess(q)
        unloaded = LoadStructure()
        first = (unloaded, q, np.zeros(3), np.zeros(3), 0.0)
        h0 = self.reference_hessian()
        if start is not None and start.structure == unloaded and start.hessian is not None:
            h0 = start.hessian
        attempt = self._attempt(first, z0, None, hessian, counts, h0)
        if structure == unloaded or not attempt.sqp.success:
            return attempt
        warm = WarmStart(attempt.sqp.x, attempt.sqp.multipliers, None, unloaded, q)
        return self._attempt(loads, attempt.sqp.x, warm, hessian, counts)

    def _attempt(self, loads, z0, start, hessian, counts, hessian0=None,
                 max_iterations=None) -> _Attempt:
        structure, q, force, dist, local_s = loads
        nlp = self.model.nlp(structure)
        params = self.model.pack_parameters(q, force, dist, local_s)
        lam0 = None if start is None else start.multipliers
        if hessian0 is None and start is not None and start.structure == structure:
            # A BFGS matrix learnt under other load terms is a poor model of this Hessian:
            # then the exact one is computed at the start point instead.
            hessian0 = start.hessian
        mode = hessian or self.hessian
        if mode == 'auto':
            # Measured on the paper's cases: BFGS needs 0-4 iterations for unloaded two-tube
            # segments (planar), but 9-18 for three tubes and under load, where Newton needs
            # 2-4 and wins despite the Hessian's cost.
            planar = all(seg.n_tubes == 2 for seg in self.case.segments)
            mode = 'bfgs' if structure == LoadStructure() and planar else 'exact'

        def fg(z):
            return nlp.fg(z, params)

        def grad(z):
            return nlp.grad(z, params)

        def hess(z, lam):
            return nlp.hess(z, lam, params)

        options = dataclasses.replace(self.options, hessian=mode)
        if max_iterations is not None:
            options = dataclasses.replace(options, max_iterations=min(
                max_iterations, options.max_iterations))
        sqp = minimize_equality_sqp(fg, grad, z0, hess=hess, lam0=lam0, hessian0=hessian0,
                                    options=options)
        for key in counts:
            counts[key] += getattr(sqp, key)
        return _Attempt(sqp, structure, q, mode)

    def paper_coefficients(self, result: CpprResult) -> list[dict]:
        """Return the solution as the monomial coefficients of eqs. (14)-(15) (SI).

        ``a``, ``b``: u_x, u_y = sum_k a_k s_1^k (1/m^(k+1)); ``c[i]``: u_ix of tube i.
        """
        model, out = self.model, []
        for j, seg in enumerate(self.case.segments):
            zj = result.coefficients[model.var_slices[j]].reshape(-1, model.n_basis)
            monomial = [legendre_to_monomial(row, seg.length).tolist() for row in zj]
            out.append({'a': monomial[0], 'b': monomial[1], 'c': monomial[2:]})
        return out

    def _check_q(self, q) -> np.ndarray:
        try:
            return self.case.check_actuation(q)
        except CaseError as exc:
            raise SolveRequestError(str(exc)) from None

    # ------------------------------------------------------------------ results
    def _make_result(self, attempt: _Attempt, q, force, force_at, dist, t0) -> CpprResult:
        model, case, sqp = self.model, self.case, attempt.sqp
        shape = model.shape(sqp.x, model.pack_parameters(q))
        s_all, p_all, r_all, tubes = [], [], [], []
        length_res, orient_res = 0.0, 0.0
        offset = 0.0
        physical = True
        for j, seg in enumerate(case.segments):
            nodes = np.linspace(0.0, seg.length, model.steps + 1)
            s_all.append(offset + nodes)
            p_all.append(shape[f'P{j}'].T)
            rb = shape[f'R{j}'].T.reshape(-1, 3, 3).transpose(0, 2, 1)  # column-major
            theta1 = shape[f'TH{j}'][0]
            r_all.append(np.einsum('kab,kbc->kac', rb, _rz_stack(theta1 - seg.tubes[0].alpha)))
            offset += seg.full_length()
            tip_frames = []
            for i, tube in enumerate(seg.tubes):
                s_i = shape[f'SI{j}'][i]
                u_i = shape[f'U{j}'][3 * i:3 * i + 3].T
                bend = np.hypot(u_i[:, 0], u_i[:, 1])
                x_i = np.asarray(tube.offset(s_i)) * np.ones_like(s_i)
                slot = None
                if tube.slots is not None:
                    slot = slot_closure_curvature(tube.slots.kerf, tube.slots.pitch,
                                                  tube.slots.overlap_angle, tube.outer_radius,
                                                  x_i)
                tubes.append(TubeResult(
                    name=tube.name, segment=j, s=s_i, theta=shape[f'TH{j}'][i],
                    phi=shape[f'PH{j}'][i], curvature=u_i, bending_curvature=bend,
                    strain_limit_curvature=strain_limit_curvature(seg.strain_limit,
                                                                  tube.outer_radius, x_i),
                    slot_closure_curvature=slot))
                theta, phi = shape[f'TH{j}'][i][-1], shape[f'PH{j}'][i][-1]
                tip_frames.append(rb[-1] @ rot_z(theta) @ rot_x(phi))          # R_i(L)
                if i > 0:
                    length_res = max(length_res, abs(s_i[-1] - seg.length))     # eq. (29)
            for i in range(1, seg.n_tubes):                                    # eq. (28)
                rel = rot_z(relative_tip_angle(seg, i)).T @ tip_frames[0].T @ tip_frames[i]
                orient_res = max(orient_res, float(np.max(np.abs(log_so3(rel)))))
            physical = physical and bool(np.all(shape[f'SIG{j}'] > 0))
        residual = max(orient_res, max(length_res / seg.length for seg in case.segments))
        success, status, message = sqp.success, sqp.status, sqp.message
        finite = bool(np.isfinite(residual) and np.all(np.isfinite(shape['p_tip'])))
        if success and not (finite and residual <= self.constraint_tolerance):
            success, status = False, SolverStatus.INFEASIBLE
            message = (f'constraint residual {residual:.3g} exceeds the tolerance '
                       f'{self.constraint_tolerance:.3g}')
        if success and not physical:
            success, status = False, SolverStatus.NONPHYSICAL
            message = 'solution folds a tube over its stiffness center (1 + x_i v2 <= 0)'
        energy = float(sqp.fun) * model.energy_scale
        return CpprResult(
            success=success, status=status, message=message, nit=sqp.nit, nfev=sqp.nfev,
            ngev=sqp.ngev, nhev=sqp.nhev, solve_time_s=time.perf_counter() - t0,
            energy=energy, elastic_energy=float(shape['E_elastic'][0, 0]),
            constraint_residual=float(residual), constraint_tolerance=self.constraint_tolerance,
            length_residual_m=float(length_res), orientation_residual_rad=float(orient_res),
            optimality=sqp.optimality, coefficients=sqp.x.copy(),
            multipliers=sqp.multipliers.copy(), s=np.concatenate(s_all),
            positions=np.concatenate(p_all), rotations=np.concatenate(r_all),
            tip_position=shape['p_tip'].ravel(),
            tip_rotation=shape['R_tip'].reshape(3, 3).T, tubes=tubes, q=q, tip_force=force,
            force_at=_force_location(force, force_at, self.case.robot_length),
            distributed_force=dist,
            warm_start=WarmStart(sqp.x.copy(), sqp.multipliers.copy(), sqp.hessian.copy(),
                                 attempt.structure, q.copy()))


def _rz_stack(angles) -> np.ndarray:
    angles = np.asarray(angles, dtype=float)
    c, s = np.cos(angles), np.sin(angles)
    out = np.zeros((angles.size, 3, 3))
    out[:, 0, 0], out[:, 0, 1], out[:, 1, 0], out[:, 1, 1], out[:, 2, 2] = c, -s, s, c, 1.0
    return out
