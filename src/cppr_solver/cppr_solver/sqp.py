"""Equality-constrained SQP for the CPPR energy minimization (seed 001, eq. 33).

Problem 33 has equality constraints only (eqs. 28-29), so each SQP step solves the KKT system

    [ H  J^T ] [ d      ]     [ grad f ]
    [ J   0  ] [ lambda ] = - [ g      ]

with H the Hessian of the Lagrangian f + lambda^T g: exact (Newton) or a Powell-damped BFGS
approximation started from a supplied matrix (warm starts along sweeps reuse the last one). The
step is globalized by a backtracking line search on the l1 merit function f + rho |g|_1 with a
second-order correction (against the Maratos effect). In exact mode the Hessian is shifted until
it is positive definite on the null space of J, so every step is a descent direction of the
merit and the point found is a minimum, not a saddle.

The solver never raises on non-convergence: it returns an :class:`SQPResult` whose ``success``
is False and whose ``message`` says why.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ctr_models.results import SolverResult, SolverStatus

__all__ = ['SQPOptions', 'SQPResult', 'minimize_equality_sqp']

FG = Callable[[np.ndarray], tuple[float, np.ndarray]]
GRAD = Callable[[np.ndarray], tuple[float, np.ndarray, np.ndarray, np.ndarray]]
HESS = Callable[[np.ndarray, np.ndarray], np.ndarray]


@dataclass(frozen=True)
class SQPOptions:
    """Stopping and globalization settings (in the scaled units of the problem)."""

    tol_optimality: float = 1e-7
    tol_feasibility: float = 1e-11
    #: Also converged when the full KKT step is below this (and g is feasible): the KKT system
    #: of this problem has a condition number near 1e8, so the optimality measure has a
    #: rounding floor of about 1e-8.
    tol_step: float = 1e-11
    max_iterations: int = 100
    hessian: str = 'bfgs'
    #: In BFGS mode, replace the approximation by the exact Hessian after this many
    #: iterations without convergence and every as many again (and at once when the line
    #: search fails).
    refresh_after: int = 8
    max_step: float = 4.0
    armijo: float = 1e-4
    max_backtracks: int = 30
    #: Chord projections onto g = 0 tried at each line-search trial point.
    projections: int = 3


@dataclass(frozen=True)
class SQPResult(SolverResult):
    """Outcome of :func:`minimize_equality_sqp` (:class:`ctr_models.results.SolverResult`).

    Residuals (scaled units): ``optimality`` = max |grad f + J^T lambda|, ``feasibility`` =
    max |g|. ``nfev`` counts (f, g) evaluations, ``ngev`` gradient and ``nhev`` Hessian ones.
    """

    success: bool
    status: SolverStatus
    message: str
    nit: int
    nfev: int
    ngev: int
    nhev: int
    optimality: float
    feasibility: float
    x: np.ndarray
    multipliers: np.ndarray
    fun: float
    constraints: np.ndarray
    hessian: np.ndarray


STATUS_MESSAGES = {
    SolverStatus.CONVERGED: 'converged: KKT residual and constraint violation below tolerance',
    SolverStatus.ITERATION_LIMIT: 'iteration limit reached before convergence',
    SolverStatus.STALLED: 'line search failed to reduce the merit function',
    SolverStatus.NUMERICAL_FAILURE: 'model evaluation returned non-finite values',
}


def _null_space(jac: np.ndarray) -> np.ndarray:
    m, n = jac.shape
    if m == 0:
        return np.eye(n)
    q, _ = np.linalg.qr(jac.T, mode='complete')
    return q[:, m:]


def _positive_on_null_space(hess: np.ndarray, jac: np.ndarray, floor: float = 1e-8):
    """Return hess + tau I with the reduced Hessian Z^T H Z >= floor (Z spans null(J))."""
    z = _null_space(jac)
    if z.shape[1] == 0:
        return hess
    lowest = float(np.linalg.eigvalsh(z.T @ hess @ z)[0])
    scale = max(1.0, float(np.max(np.abs(np.diag(hess)))))
    if lowest >= floor * scale:
        return hess
    return hess + (floor * scale - lowest + 1e-6 * scale) * np.eye(hess.shape[0])


def _least_squares_multipliers(jac, grad_f):
    """Lambda minimizing |grad f + J^T lambda| (first-order multiplier estimate)."""
    return np.linalg.lstsq(jac.T, -grad_f, rcond=None)[0]


def _solve_kkt(hess, jac, grad_f, cons):
    n, m = hess.shape[0], jac.shape[0]
    kkt = np.zeros((n + m, n + m))
    kkt[:n, :n] = hess
    kkt[:n, n:] = jac.T
    kkt[n:, :n] = jac
    rhs = -np.concatenate([grad_f, cons])
    try:
        sol = np.linalg.solve(kkt, rhs)
    except np.linalg.LinAlgError:
        sol = np.linalg.lstsq(kkt, rhs, rcond=None)[0]
    return sol[:n], sol[n:]


def _bfgs_update(b, s, y):
    """Powell-damped BFGS update keeping b positive definite."""
    bs = b @ s
    sbs = float(s @ bs)
    if sbs <= 1e-300:
        return b
    sy = float(s @ y)
    if sy < 0.2 * sbs:
        theta = 0.8 * sbs / (sbs - sy)
        y = theta * y + (1.0 - theta) * bs
        sy = float(s @ y)
    return b - np.outer(bs, bs) / sbs + np.outer(y, y) / sy


def minimize_equality_sqp(fg: FG, grad: GRAD, x0, hess: HESS | None = None, lam0=None,
                          hessian0=None, options: SQPOptions = SQPOptions(),
                          callback: Callable[[dict], None] | None = None) -> SQPResult:
    """Minimize f(x) subject to g(x) = 0.

    ``fg(x) -> (f, g)``, ``grad(x) -> (f, grad f, g, J)``, ``hess(x, lambda) -> Hessian of
    f + lambda^T g``. ``lam0`` and ``hessian0`` warm-start the multipliers and the BFGS matrix.
    ``callback`` receives a dict per iteration (iteration, f, optimality, feasibility, step).
    """
    x = np.array(x0, dtype=float)
    counts = {'nfev': 0, 'ngev': 1, 'nhev': 0}
    f, gf, c, jac = grad(x)
    if not (np.isfinite(f) and np.all(np.isfinite(gf)) and np.all(np.isfinite(c))
            and np.all(np.isfinite(jac))):
        return _result(x, np.zeros(len(c)), f, c, SolverStatus.NUMERICAL_FAILURE, 0, counts,
                       np.inf, np.eye(x.size))
    if lam0 is not None and len(lam0) == len(c):
        lam = np.array(lam0, dtype=float)
    else:
        lam = _least_squares_multipliers(jac, gf)
    mode = options.hessian
    if mode not in ('bfgs', 'exact'):
        raise ValueError(f"options.hessian: must be 'bfgs' or 'exact', got {mode!r}")
    if mode == 'exact' and hess is None:
        raise ValueError("options.hessian: 'exact' needs the hess function")
    if hessian0 is not None and np.shape(hessian0) == (x.size, x.size):
        b = np.array(hessian0, dtype=float)
    elif hess is not None:
        b = hess(x, _least_squares_multipliers(jac, gf))
        counts['nhev'] += 1
    else:
        b = np.eye(x.size)
    rho = 0.0
    status = SolverStatus.ITERATION_LIMIT
    it = 0
    exact_next = retried = False
    for it in range(options.max_iterations):
        optimality = float(np.max(np.abs(gf + jac.T @ lam), initial=0.0))
        feasibility = float(np.max(np.abs(c), initial=0.0))
        if optimality <= options.tol_optimality and feasibility <= options.tol_feasibility:
            status = SolverStatus.CONVERGED
            break
        refresh = (mode == 'bfgs' and hess is not None and it > 0
                   and it % options.refresh_after == 0)
        if mode == 'exact' or refresh or exact_next:
            # The Hessian is taken at the least-squares multipliers of this iterate, not at
            # the last KKT ones: far from the solution those can be wild (the KKT system
            # inherits them from a poor Hessian) and feed back into the next Hessian.
            b = hess(x, _least_squares_multipliers(jac, gf))
            counts['nhev'] += 1
            exact_next = False
        if not np.all(np.isfinite(b)):
            status = SolverStatus.NUMERICAL_FAILURE
            break
        h = _positive_on_null_space(b, jac)
        d, lam_new = _solve_kkt(h, jac, gf, c)
        step = float(np.max(np.abs(d), initial=0.0))
        if step <= options.tol_step and feasibility <= options.tol_feasibility:
            lam = lam_new
            status = SolverStatus.CONVERGED
            break
        if step > options.max_step:
            d *= options.max_step / step
        accepted = _line_search(fg, x, d, f, gf, c, jac, lam_new, rho, options, counts)
        if accepted is None:
            if mode == 'bfgs' and hess is not None and not retried:
                exact_next = retried = True  # retry this iterate with the exact Hessian
                continue
            status = SolverStatus.STALLED
            break
        retried = False
        x_new, rho = accepted
        if callback is not None:
            callback({'iteration': it, 'f': f, 'optimality': optimality,
                      'feasibility': feasibility, 'step': float(np.max(np.abs(x_new - x))),
                      'full_step': float(np.max(np.abs(d))), 'nfev': counts['nfev'],
                      'max_multiplier': float(np.max(np.abs(lam_new), initial=0.0))})
        f_new, gf_new, c_new, jac_new = grad(x_new)
        counts['ngev'] += 1
        if mode == 'bfgs':
            s = x_new - x
            y = (gf_new + jac_new.T @ lam_new) - (gf + jac.T @ lam_new)
            b = _bfgs_update(b, s, y)
        x, f, gf, c, jac, lam = x_new, f_new, gf_new, c_new, jac_new, lam_new
    else:
        it = options.max_iterations
    optimality = float(np.max(np.abs(gf + jac.T @ lam), initial=0.0))
    return _result(x, lam, f, c, status, it, counts, optimality, b)


def _line_search(fg, x, d, f, gf, c, jac, lam_new, rho, options, counts):
    """Backtracking on the l1 merit with projection; returns (x_new, rho) or None.

    Each trial point x + alpha d is pulled back towards g = 0 by chord iterations
    x <- x - J^T (J J^T)^-1 g(x) with the current J (a second-order correction repeated at
    every trial, not only at alpha = 1): the tip-twist constraints (28) are strongly curved in
    the curvature coefficients (theta_i' = sin(phi_i) / x_i amplifies by 1/x_i ~ 1000 /m), and
    an unprojected trial point would violate them far more than the step gains in energy.
    """
    rho = max(rho, 1.1 * float(np.max(np.abs(lam_new), initial=0.0)) + 1e-8)
    c_norm = float(np.sum(np.abs(c)))
    merit0 = f + rho * c_norm
    slope = float(gf @ d) - rho * c_norm
    if slope >= 0.0:
        # Not a descent direction of the merit for this rho (possible when d is tiny): the
        # step is still accepted if it lowers the merit.
        slope = -1e-12
    # Merit differences below round-off are noise: near the solution the predicted decrease
    # falls under the rounding of f and of the m constraints (angles of a few rad integrated
    # over many steps), and Armijo could never hold.
    noise = 256.0 * np.finfo(float).eps * (1.0 + abs(f) + rho * (len(c) + c_norm))
    try:
        chord = np.linalg.cholesky(jac @ jac.T)
    except np.linalg.LinAlgError:
        chord = None
    alpha = 1.0
    for _ in range(options.max_backtracks):
        x_try = x + alpha * d
        f_try, c_try = fg(x_try)
        counts['nfev'] += 1
        for _ in range(options.projections if chord is not None else 0):
            if not (np.isfinite(f_try) and np.all(np.isfinite(c_try))):
                break
            if rho * float(np.sum(np.abs(c_try))) <= noise:
                break
            y = np.linalg.solve(chord.T, np.linalg.solve(chord, c_try))
            x_proj = x_try - jac.T @ y
            f_proj, c_proj = fg(x_proj)
            counts['nfev'] += 1
            if not (np.isfinite(f_proj) and np.sum(np.abs(c_proj)) < np.sum(np.abs(c_try))):
                break
            x_try, f_try, c_try = x_proj, f_proj, c_proj
        if np.isfinite(f_try) and np.all(np.isfinite(c_try)):
            merit = f_try + rho * float(np.sum(np.abs(c_try)))
            if merit <= merit0 + options.armijo * alpha * slope + noise:
                return x_try, rho
        alpha *= 0.5
    return None


def _result(x, lam, f, c, status, nit, counts, optimality, b):
    feasibility = float(np.max(np.abs(c), initial=0.0))
    return SQPResult(x=x, multipliers=lam, fun=float(f), constraints=np.asarray(c),
                     success=status == SolverStatus.CONVERGED, status=status,
                     message=STATUS_MESSAGES[status],
                     nit=nit, nfev=counts['nfev'], ngev=counts['ngev'], nhev=counts['nhev'],
                     optimality=optimality, feasibility=feasibility, hessian=b)
