"""Inverse kinematics on the Fourier model: goal tip position + direction -> joints.

The seed-002 teleoperation loop inverts the Fourier model "as a root finding problem"
at 1 kHz.  The goal fixes 5 quantities: the tip position (3) and the tip direction (2;
a unit vector).  The residual is written with 6 components,

    r(u) = [ p(u) - p_goal ;  w (d(u) - d_goal) ],

whose direction part has only 2 independent components to first order near a root
(|d| = |d_goal| = 1), so a reachable goal is a zero of a square 5 x 5 system; the
6-component form has no spurious root at d = -d_goal, unlike a projection of d onto
the plane normal to d_goal.  ``w`` (m per rad) trades position against direction
when the goal is unreachable: the solver then returns the configuration minimizing
|r|^2 within the joint limits (the "nearest reachable configuration").

Solver: Levenberg-Marquardt with Marquardt's diagonal scaling and Nielsen's damping
update, the analytic Jacobian of :func:`ctr_models.fourier.model_outputs`, box limits
on the coordinates ``u = (theta, z, v)`` by an active set (a coordinate at a bound whose
gradient points outward is frozen) and projection.  The whole iteration runs in one
numba kernel on preallocated arrays; the Python wrapper only checks the wall-clock cap
between batches of iterations, so results are deterministic unless that cap is hit.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import math
import time

import numba
import numpy as np

from ctr_models._linalg import solve_in_place
from ctr_models.errors import CtrInputError
from ctr_models.fourier import FourierModel, model_outputs
from ctr_models.results import SolverResult, SolverStatus

# the kernels return plain integers of the shared vocabulary (ctr_models.results)
CONVERGED = int(SolverStatus.CONVERGED)
ITERATION_LIMIT = int(SolverStatus.ITERATION_LIMIT)   # also: a batch of the kernel ended
STALLED = int(SolverStatus.STALLED)
SINGULAR = int(SolverStatus.SINGULAR)
DEGENERATE = int(SolverStatus.NUMERICAL_FAILURE)
_STATUSES = tuple(SolverStatus)   # by value: a lookup is cheaper than SolverStatus(value)


class IKInputError(CtrInputError):
    """Invalid goal or initial guess; ``field`` names the culprit."""

    def __init__(self, field: str, reason: str):
        super().__init__(f'{field}: {reason}')
        self.field = field
        self.reason = reason


_STATUS_TEXT = {
    SolverStatus.CONVERGED: 'converged',
    SolverStatus.STALLED: 'goal not reached (unreachable within the joint limits or a local '
                          'minimum); nearest configuration found',
    SolverStatus.SINGULAR: 'singular damped normal equations; nearest configuration found',
    SolverStatus.ITERATION_LIMIT: 'iteration limit reached',
    SolverStatus.NUMERICAL_FAILURE: 'the model direction vanishes at the start configuration',
    SolverStatus.TIME_LIMIT: 'time limit reached',
}


@dataclass(frozen=True)
class IKResult(SolverResult):
    """Outcome of one IK solve (:class:`ctr_models.results.SolverResult`).

    ``joints`` is the solution, or for an unreachable goal the nearest reachable
    configuration found (``success`` False, ``status`` STALLED); residuals are at ``joints``.
    """

    success: bool
    status: SolverStatus
    joints: np.ndarray
    position_residual: float       # m, |p(joints) - p_goal|
    direction_residual: float      # rad, angle between d(joints) and d_goal
    nit: int                       # LM iterations (all cold-start attempts together)
    nfev: int                      # model evaluations
    elapsed_s: float

    @property
    def message(self) -> str:
        """Human-readable outcome (built on demand: the 1 kHz loop rarely needs it)."""
        return (f'{_STATUS_TEXT[self.status]}: position residual '
                f'{self.position_residual * 1e3:.3g} mm, direction residual '
                f'{math.degrees(self.direction_residual):.3g} deg after {self.nit} '
                f'iterations')


@numba.njit(cache=True)
def _residual(position, direction, goal_p, goal_d, weight, r):  # pragma: no cover - jit
    cost = 0.0
    for a in range(3):
        r[a] = position[a] - goal_p[a]
        r[3 + a] = weight * (direction[a] - goal_d[a])
    for a in range(6):
        cost += r[a] * r[a]
    return 0.5 * cost


@numba.njit(cache=True)
def _position_error(position, goal_p):  # pragma: no cover - jit
    # scaled by the largest component: a finite goal far away (1e160 m) gives a finite
    # distance, not the overflow of its square
    dx = abs(position[0] - goal_p[0])
    dy = abs(position[1] - goal_p[1])
    dz = abs(position[2] - goal_p[2])
    big = max(dx, dy, dz)
    if big == 0.0 or not math.isfinite(big):
        return big
    return big * math.sqrt((dx / big) ** 2 + (dy / big) ** 2 + (dz / big) ** 2)


@numba.njit(cache=True)
def _direction_angle(direction, goal_d):  # pragma: no cover - jit
    cx = direction[1] * goal_d[2] - direction[2] * goal_d[1]
    cy = direction[2] * goal_d[0] - direction[0] * goal_d[2]
    cz = direction[0] * goal_d[1] - direction[1] * goal_d[0]
    dot = direction[0] * goal_d[0] + direction[1] * goal_d[1] + direction[2] * goal_d[2]
    return math.atan2(math.sqrt(cx * cx + cy * cy + cz * cz), dot)


@numba.njit(cache=True)
def _solve_free(mat, rhs, free, delta):  # pragma: no cover - jit
    """Solve mat[free, free] delta[free] = rhs[free] in place; delta is 0 where not free."""
    k = rhs.shape[0]
    for i in range(k):
        if not free[i]:
            for j in range(k):
                mat[i, j] = 0.0
                mat[j, i] = 0.0
            mat[i, i] = 1.0
            rhs[i] = 0.0
    return solve_in_place(mat, rhs, delta, 0.0)   # singular only for an exactly zero pivot


def work_layout(m, width, size):
    """Offsets of the IK work arrays in one flat buffer (plain Python, also compiled).

    m model variables, k = 2 + m coordinates, ``width`` = 2q + 1, ``size`` = P.  Order:
    h, dh (m, width); phi (P); dphi (m, P); local (6); dlocal (6, m); position,
    direction (3); jac_p, jac_d (3, k); trial_u (k); trial position, direction (3);
    trial jac_p, jac_d (3, k); r, trial_r (6); jtj (k, k); grad (k); mat (k, k);
    rhs, delta (k).  Returns the 23 boundaries (the last is the buffer length).
    """
    k = 2 + m
    sizes = (m * width, m * width, size, m * size, 6, 6 * m, 3, 3, 3 * k, 3 * k, k, 3, 3,
             3 * k, 3 * k, 6, 6, k * k, k, k * k, k, k)
    bounds = [0]
    for n in sizes:
        bounds.append(bounds[-1] + n)
    return bounds


_work_layout_jit = numba.njit(cache=True)(work_layout)


@numba.njit(cache=True)
def lm_solve(coefficients, order, omegas, u, limits, goal, settings, max_iterations, state,
             work, free):  # pragma: no cover - jit
    """Entry point with a packed workspace (few arguments: numba's dispatch costs ~0.3 us each).

    limits (3, k) = lower, upper, step limit; goal (6,) = position, unit direction;
    settings = (direction weight, position tolerance, direction tolerance); ``work``
    is laid out by :func:`work_layout`.  Runs :func:`lm_iterate` and stores the
    residuals at ``u`` in state[2:4] (m, rad).
    """
    m = omegas.shape[0]
    k = 2 + m
    width = 2 * order + 1
    size = coefficients.shape[1]
    b = _work_layout_jit(m, width, size)
    h = work[b[0]:b[1]].reshape((m, width))
    dh = work[b[1]:b[2]].reshape((m, width))
    phi = work[b[2]:b[3]]
    dphi = work[b[3]:b[4]].reshape((m, size))
    local = work[b[4]:b[5]]
    dlocal = work[b[5]:b[6]].reshape((6, m))
    position = work[b[6]:b[7]]
    direction = work[b[7]:b[8]]
    jac_p = work[b[8]:b[9]].reshape((3, k))
    jac_d = work[b[9]:b[10]].reshape((3, k))
    trial_u = work[b[10]:b[11]]
    trial_position = work[b[11]:b[12]]
    trial_direction = work[b[12]:b[13]]
    trial_jac_p = work[b[13]:b[14]].reshape((3, k))
    trial_jac_d = work[b[14]:b[15]].reshape((3, k))
    r = work[b[15]:b[16]]
    trial_r = work[b[16]:b[17]]
    jtj = work[b[17]:b[18]].reshape((k, k))
    grad = work[b[18]:b[19]]
    mat = work[b[19]:b[20]].reshape((k, k))
    rhs = work[b[20]:b[21]]
    delta = work[b[21]:b[22]]
    goal_p = goal[:3]
    goal_d = goal[3:]
    result = lm_iterate(coefficients, order, omegas, u, limits[0], limits[1], limits[2],
                        goal_p, goal_d, settings[0], max_iterations, settings[1], settings[2],
                        state, h, dh, phi, dphi, local, dlocal, position, direction, jac_p,
                        jac_d, trial_u, trial_position, trial_direction, trial_jac_p,
                        trial_jac_d, r, trial_r, jtj, grad, mat, rhs, delta, free)
    state[2] = _position_error(position, goal_p)
    state[3] = _direction_angle(direction, goal_d)
    return result


@numba.njit(cache=True)
def lm_iterate(coefficients, order, omegas, u, lower, upper, step_limit, goal_p, goal_d,
             weight, max_iterations, tol_position, tol_direction, state,
             h, dh, phi, dphi, local, dlocal, position, direction, jac_p, jac_d,
             trial_u, trial_position, trial_direction, trial_jac_p, trial_jac_d,
             r, trial_r, jtj, grad, mat, rhs, delta, free):  # pragma: no cover - jit
    """Run up to ``max_iterations`` LM iterations from ``u`` (updated in place).

    ``step_limit`` caps each coordinate's step (the step is scaled as a whole);
    ``state`` = [mu, nu, ...] carries the damping between calls.  Returns
    (status, iterations, evaluations).
    """
    k = u.shape[0]
    norm = model_outputs(coefficients, order, omegas, u, h, dh, phi, dphi, local, dlocal,
                         position, direction, jac_p, jac_d)
    evaluations = 1
    if norm == 0.0:
        return DEGENERATE, 0, evaluations
    cost = _residual(position, direction, goal_p, goal_d, weight, r)
    for iteration in range(max_iterations):
        if (_position_error(position, goal_p) <= tol_position
                and _direction_angle(direction, goal_d) <= tol_direction):
            return CONVERGED, iteration, evaluations
        # Gauss-Newton normal equations with J = [jac_p; weight * jac_d]
        for i in range(k):
            g = 0.0
            for a in range(3):
                g += jac_p[a, i] * r[a] + weight * jac_d[a, i] * r[3 + a]
            grad[i] = g
            for j in range(k):
                s = 0.0
                for a in range(3):
                    s += jac_p[a, i] * jac_p[a, j] + weight * weight * jac_d[a, i] * jac_d[a, j]
                jtj[i, j] = s
        any_free = False
        for i in range(k):
            at_lower = u[i] <= lower[i] and grad[i] > 0.0
            at_upper = u[i] >= upper[i] and grad[i] < 0.0
            free[i] = not (at_lower or at_upper)
            any_free = any_free or free[i]
        if not any_free:
            return STALLED, iteration, evaluations
        # Marquardt scaling keeps the damping independent of the coordinates' units.
        diag_max = 0.0
        for i in range(k):
            diag_max = max(diag_max, jtj[i, i])
        accepted = False
        while not accepted:
            mu = state[0]
            for i in range(k):
                for j in range(k):
                    mat[i, j] = jtj[i, j]
                mat[i, i] += mu * max(jtj[i, i], 1e-12 * diag_max + 1e-300)
                rhs[i] = -grad[i]
            if not _solve_free(mat, rhs, free, delta):
                return SINGULAR, iteration, evaluations
            # keep the step inside a box (rotations wrap: a huge step only lands on an alias)
            shrink = 1.0
            for i in range(k):
                if abs(delta[i]) * shrink > step_limit[i]:
                    shrink = step_limit[i] / abs(delta[i])
            for i in range(k):
                delta[i] *= shrink
            step_norm = 0.0
            for i in range(k):
                trial_u[i] = min(max(u[i] + delta[i], lower[i]), upper[i])
                step_norm = max(step_norm, abs(trial_u[i] - u[i]) / (1.0 + abs(u[i])))
            if step_norm < 1e-15:
                return STALLED, iteration, evaluations
            norm = model_outputs(coefficients, order, omegas, trial_u, h, dh, phi, dphi,
                                 local, dlocal, trial_position, trial_direction,
                                 trial_jac_p, trial_jac_d)
            evaluations += 1
            trial_cost = (_residual(trial_position, trial_direction, goal_p, goal_d, weight,
                                    trial_r) if norm > 0.0 else np.inf)
            # predicted decrease of the quadratic model: 0.5 * delta^T (mu D delta - grad)
            predicted = 0.0
            for i in range(k):
                d_i = trial_u[i] - u[i]
                predicted += d_i * (mu * max(jtj[i, i], 1e-12 * diag_max + 1e-300) * d_i
                                    - grad[i])
            predicted *= 0.5
            if trial_cost < cost and predicted > 0.0:
                rho = (cost - trial_cost) / predicted
                state[0] = mu * max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
                state[1] = 2.0
                accepted = True
            else:
                state[0] = mu * state[1]
                state[1] *= 2.0
                if state[0] > 1e16:
                    return STALLED, iteration, evaluations
        for i in range(k):
            u[i] = trial_u[i]
        for a in range(3):
            position[a] = trial_position[a]
            direction[a] = trial_direction[a]
            for j in range(k):
                jac_p[a, j] = trial_jac_p[a, j]
                jac_d[a, j] = trial_jac_d[a, j]
        for a in range(6):
            r[a] = trial_r[a]
        relative_decrease = (cost - trial_cost) / max(cost, 1e-300)
        cost = trial_cost
        if relative_decrease < 1e-14:
            return STALLED, iteration + 1, evaluations
    if (_position_error(position, goal_p) <= tol_position
            and _direction_angle(direction, goal_d) <= tol_direction):
        return CONVERGED, max_iterations, evaluations
    return ITERATION_LIMIT, max_iterations, evaluations


class IKSolver:
    """Damped-Newton (Levenberg-Marquardt) IK on a :class:`FourierModel`, warm-started.

    ``direction_weight`` (m/rad) scales direction errors against position errors;
    ``time_limit_s`` caps the wall time of a solve, a cold start's attempts together
    (checked every ``iterations_per_call`` iterations and between attempts); tolerances
    are in m and rad.
    """

    def __init__(self, model: FourierModel, max_iterations: int = 50,
                 time_limit_s: float = 1e-3, position_tolerance: float = 1e-7,
                 direction_tolerance: float = 1e-6, direction_weight: float = 0.02,
                 iterations_per_call: int = 8, initial_mu: float = 1e-6,
                 cold_start_attempts: int = 8):
        checks = (('max_iterations', max_iterations >= 1), ('time_limit_s', time_limit_s > 0),
                  ('position_tolerance', position_tolerance > 0),
                  ('direction_tolerance', direction_tolerance > 0),
                  ('direction_weight', direction_weight > 0),
                  ('iterations_per_call', iterations_per_call >= 1),
                  ('initial_mu', initial_mu > 0),
                  ('cold_start_attempts', cold_start_attempts >= 1))
        for name, ok in checks:
            if not ok:
                raise IKInputError(name, f'invalid value {locals()[name]!r}')
        self.max_iterations = int(max_iterations)
        self.time_limit_s = float(time_limit_s)
        self.position_tolerance = float(position_tolerance)
        self.direction_tolerance = float(direction_tolerance)
        self.direction_weight = float(direction_weight)
        self.iterations_per_call = int(iterations_per_call)
        self.initial_mu = float(initial_mu)
        self.cold_start_attempts = int(cold_start_attempts)
        self._model = model
        self._joint_map = model.joint_map
        self._coefficients = model.coefficients.copy()
        self._lower, self._upper = (np.ascontiguousarray(b) for b in
                                    self._joint_map.coordinate_bounds())
        self._step_limit = self._default_step_limit()
        self._allocate(model)
        self._last_u: np.ndarray | None = None

    def _default_step_limit(self) -> np.ndarray:
        """Largest step per coordinate: 0.5 rad for rotations, a quarter of the travel or 20 mm."""
        limit = np.full(self._joint_map.n_joints, 0.5)
        for i in range(2 + self._joint_map.n_rotation_variables, limit.size):
            limit[i] = 0.02
        limit[1] = 0.02
        travel = self._upper - self._lower
        finite = np.isfinite(travel) & (travel > 0)
        limit[finite] = np.minimum(limit[finite], 0.25 * travel[finite])
        limit[travel == 0] = 1.0   # a fixed coordinate never moves; any positive cap works
        return limit

    def _allocate(self, model: FourierModel) -> None:
        jm = self._joint_map
        k, m = jm.n_joints, jm.n_variables
        bounds = work_layout(m, 2 * model.order + 1, model.n_coefficients)
        self._work = np.zeros(bounds[-1])
        self._position = self._work[bounds[6]:bounds[7]]     # views of the accepted point
        self._direction = self._work[bounds[7]:bounds[8]]
        self._u = np.empty(k)
        self._limits = np.ascontiguousarray(np.stack([self._lower, self._upper,
                                                      self._step_limit]))
        self._goal = np.empty(6)
        self._goal_p = self._goal[:3]
        self._goal_d = self._goal[3:]
        self._settings = np.empty(3)
        self._state = np.zeros(4)   # mu, nu, position residual, direction residual
        self._free = np.empty(k, dtype=np.bool_)

    @property
    def model(self) -> FourierModel:
        """The model being inverted."""
        return self._model

    def set_model(self, model: FourierModel) -> None:
        """Swap in new coefficients (e.g. from the RLS estimator) without reallocating.

        The new model must have the same order, wavelengths and joint map.
        """
        same_map = model.joint_map is self._joint_map or model.joint_map == self._joint_map
        if (model.order != self._model.order or not same_map
                or not np.array_equal(model.wavelengths, self._model.wavelengths)):
            raise IKInputError('model', 'order, wavelengths and joint map must match the '
                                        'solver\'s model; build a new IKSolver instead')
        np.copyto(self._coefficients, model.coefficients)
        self._model = model

    def reset(self) -> None:
        """Forget the warm start."""
        self._last_u = None

    def warm_up(self) -> None:
        """Compile the numba kernels (first call: seconds; later loads come from the cache)."""
        position = self._model.evaluate(self._joint_map.coordinates_to_joints(
            self.default_coordinates())).position
        self.solve(position, (0.0, 0.0, 1.0))
        self.reset()

    def default_coordinates(self, attempt: int = 0) -> np.ndarray:
        """Cold-start coordinates number ``attempt``: no assembly rotation, mid travel.

        The relative rotations start at quarter turns; later attempts step them through
        a deterministic sequence of other quarter/half-turn combinations.
        """
        lower, upper = self._lower, self._upper
        u = np.zeros(self._joint_map.n_joints)
        for i in range(u.size):
            if np.isfinite(lower[i]) and np.isfinite(upper[i]):
                u[i] = 0.5 * (lower[i] + upper[i])
            else:
                u[i] = min(max(0.0, lower[i]), upper[i])
        n_rot = self._joint_map.n_rotation_variables
        rotations = 0.5 * np.pi * np.arange(1, n_rot + 1)
        for i in range(n_rot):   # attempt's base-4 digits turn tube i+2 by further quarter turns
            rotations[i] += 0.5 * np.pi * ((attempt // 4 ** i) % 4)
        u[2:2 + n_rot] = rotations
        if attempt % 2 == 1:     # odd attempts also try the other half of each extension travel
            for i in range(2 + n_rot, u.size):
                if np.isfinite(lower[i]) and np.isfinite(upper[i]):
                    u[i] = lower[i] + 0.25 * (upper[i] - lower[i]) * (1 + 2 * ((attempt // 2) % 2))
        return np.clip(u, lower, upper)

    def _check_goal(self, goal_position, goal_direction) -> None:
        try:
            px, py, pz = (float(x) for x in goal_position)
        except (TypeError, ValueError):
            raise IKInputError('goal_position',
                               f'expected 3 finite values, got {goal_position!r}') from None
        if not (math.isfinite(px) and math.isfinite(py) and math.isfinite(pz)):
            raise IKInputError('goal_position', f'expected 3 finite values, got {goal_position!r}')
        try:
            dx, dy, dz = (float(x) for x in goal_direction)
        except (TypeError, ValueError):
            dx = dy = dz = math.nan
        norm = math.sqrt(dx * dx + dy * dy + dz * dz)
        if not (math.isfinite(norm) and norm > 1e-12):
            raise IKInputError('goal_direction',
                               f'expected a non-zero finite 3-vector, got {goal_direction!r}')
        goal_p, goal_d = self._goal_p, self._goal_d
        goal_p[0], goal_p[1], goal_p[2] = px, py, pz
        goal_d[0], goal_d[1], goal_d[2] = dx / norm, dy / norm, dz / norm

    def solve(self, goal_position: Sequence[float], goal_direction: Sequence[float],
              initial_joints: Sequence[float] | None = None) -> IKResult:
        """Solve for joints reaching ``goal_position`` (m) with tip ``goal_direction``.

        Starts from ``initial_joints`` if given, else from the last solution, else
        (cold start) from up to ``cold_start_attempts`` of :meth:`default_coordinates`,
        keeping the best.  Raises :class:`IKInputError` on invalid input.
        """
        start = time.perf_counter()
        self._check_goal(goal_position, goal_direction)
        if initial_joints is not None:
            try:
                u0 = self._joint_map.joints_to_coordinates(initial_joints)
            except ValueError as error:
                raise IKInputError('initial_joints', str(error)) from None
        elif self._last_u is not None:
            u0 = self._last_u
        else:
            return self._cold_start(start)
        np.clip(u0, self._lower, self._upper, out=self._u)
        status, iterations, evaluations = self._iterate(start)
        if self._last_u is None:
            self._last_u = self._u.copy()
        else:
            self._last_u[:] = self._u
        return self._result(status, iterations, evaluations, time.perf_counter() - start)

    def _cold_start(self, start: float) -> IKResult:
        """Up to ``cold_start_attempts`` starts, all within one ``time_limit_s`` (per solve)."""
        best, best_cost = None, math.inf
        total_iterations = total_evaluations = 0
        for attempt in range(self.cold_start_attempts):
            self._u[:] = self.default_coordinates(attempt)
            status, iterations, evaluations = self._iterate(start)
            total_iterations += iterations
            total_evaluations += evaluations
            cost = self._weighted_cost()
            # the first attempt is kept even when its cost is not finite (a goal so far away
            # that the squared distance overflows): the result then reports the residuals
            if best is None or cost < best_cost:
                best, best_cost = (self._u.copy(), status), cost
            if status == CONVERGED:
                break
            if attempt + 1 < self.cold_start_attempts \
                    and time.perf_counter() - start > self.time_limit_s:
                best = (best[0], SolverStatus.TIME_LIMIT)   # attempts left untried
                break
        self._u[:] = self._wrapped_rotations(best[0])
        self._run_kernel(0)   # re-evaluate the model (and residuals) at the chosen coordinates
        self._last_u = self._u.copy()
        return self._result(best[1], total_iterations, total_evaluations,
                            time.perf_counter() - start)

    def _wrapped_rotations(self, u: np.ndarray) -> np.ndarray:
        """Wrap theta and the relative rotations into [-pi, pi) where the limits allow.

        The model is 2 pi-periodic in them, so this changes no output; it keeps a cold
        start from commanding whole turns of the motors.
        """
        out = u.copy()
        for i in [0] + list(range(2, 2 + self._joint_map.n_rotation_variables)):
            wrapped = (out[i] + np.pi) % (2.0 * np.pi) - np.pi
            if self._lower[i] <= wrapped <= self._upper[i]:
                out[i] = wrapped
        return out

    def _weighted_cost(self) -> float:
        with np.errstate(over='ignore'):   # inf for a goal whose squared distance overflows
            position = np.sum((self._position - self._goal_p) ** 2)
            return float(position + self.direction_weight ** 2
                         * np.sum((self._direction - self._goal_d) ** 2))

    def _iterate(self, start: float) -> tuple[int, int, int]:
        """Iterate from self._u in batches until done, the iteration cap or the time cap."""
        self._state[0] = self.initial_mu
        self._state[1] = 2.0
        settings = self._settings
        settings[0] = self.direction_weight
        settings[1] = self.position_tolerance
        settings[2] = self.direction_tolerance
        iterations = evaluations = 0
        status = ITERATION_LIMIT
        while status == ITERATION_LIMIT and iterations < self.max_iterations:
            batch = min(self.iterations_per_call, self.max_iterations - iterations)
            status, n_iter, n_eval = self._run_kernel(batch)
            iterations += n_iter
            evaluations += n_eval
            if status == ITERATION_LIMIT and time.perf_counter() - start > self.time_limit_s:
                return int(SolverStatus.TIME_LIMIT), iterations, evaluations
        return status, iterations, evaluations

    def _run_kernel(self, iterations: int) -> tuple[int, int, int]:
        return lm_solve(self._coefficients, self._model.order, self._model.omegas, self._u,
                        self._limits, self._goal, self._settings, iterations, self._state,
                        self._work, self._free)

    def _result(self, status: int, iterations: int, evaluations: int,
                elapsed: float) -> IKResult:
        # state[2:4] hold the residuals at self._u (the last accepted evaluation)
        jm = self._joint_map
        joints = jm.joints_from_coordinates_matrix @ (self._u - jm.coordinates_from_joints_offset)
        return IKResult(status == CONVERGED, _STATUSES[status], joints, float(self._state[2]),
                        float(self._state[3]), iterations, evaluations, elapsed)
