"""Compiled (numba) kernels of the torsionally compliant mechanics model.

Private module: :mod:`ctr_models.mechanics` is the public interface and documents the model.
Everything here works on plain arrays so that numba compiles it once (``cache=True``).

Arc-length grid
    ``build_intervals`` splits [0, tip] at every section transition and tube end; inside an
    interval the set of tubes and their precurvatures are constant, and the interval is
    divided into equal RK4 steps no longer than ``step`` (so steps land exactly on every
    discontinuity).

State vectors
    *Torsion state* (unloaded shooting), length 3n: ``u_z[i]``, ``cos psi_i``, ``sin psi_i``.
    psi_i is tube i's twist angle about z in a twist-free reference; carrying (cos, sin)
    instead of psi keeps trigonometric calls out of the inner loop.

    *Full state*, length ``full_size(n)``: p (3), R row-major (9), internal moment m in the
    global frame (3), then u_z (n), cos psi (n), sin psi (n), cos psi_f, sin psi_f (frame
    angle), psi (n), psi_f (plain quadratures for the output twist).
"""
from __future__ import annotations

import math

from numba import njit, prange
import numpy as np

from ctr_models._linalg import solve_in_place
from ctr_models.results import SolverStatus

# plain integers of the shared vocabulary (ctr_models.results), as numba compiles them
STATUS_CONVERGED = int(SolverStatus.CONVERGED)
STATUS_MAX_ITERATIONS = int(SolverStatus.ITERATION_LIMIT)
STATUS_SINGULAR = int(SolverStatus.SINGULAR)
STATUS_STALLED = int(SolverStatus.STALLED)
STATUS_NOT_FINITE = int(SolverStatus.NUMERICAL_FAILURE)

_FD_RELATIVE_STEP = 1e-7     # forward-difference Jacobian step, relative to 1 + |x|
_MAX_HALVINGS = 12           # backtracking line search on ||r||
_MIN_CONTINUATION_STEP = 1.0 / 64.0
_BREAK_TOL = 1e-12           # m: breakpoints closer than this are merged
_SINGULAR_PIVOT = 1e-13      # shooting Jacobian singular: a pivot below this x its largest entry


# ----------------------------------------------------------------------------------------------
# Arc-length grid

@njit(cache=True)
def build_intervals(beta, sec_ends, sec_counts, sec_curv, bending, torsional, step):
    """Split [0, tip] at transitions; return per-interval tube data.

    sec_ends (n, S): distal end of each section measured from the tube's proximal end.
    Returns (s_break (K+1,), nsteps (K,), ux (K, n), uy (K, n), kb (K, n), ratio (K, n),
    tube_end (n,), tip) with kb = EI of each tube present in the interval (0 when absent),
    ratio = EI/GJ (0 when absent) and tube_end the arc length of each tube's distal end.
    """
    n = beta.shape[0]
    tube_end = np.empty(n)
    tip = 0.0
    for i in range(n):
        tube_end[i] = beta[i] + sec_ends[i, sec_counts[i] - 1]
        tip = max(tip, tube_end[i])
    candidates = np.empty(2 + int(sec_counts.sum()))
    count = 0
    candidates[count] = 0.0
    count += 1
    candidates[count] = tip
    count += 1
    for i in range(n):
        for k in range(sec_counts[i]):
            s = beta[i] + sec_ends[i, k]
            if s > 0.0 and s < tip:
                candidates[count] = s
                count += 1
    points = np.sort(candidates[:count])
    s_break = np.empty(count)
    m = 0
    for j in range(count):
        if m == 0 or points[j] - s_break[m - 1] > _BREAK_TOL:
            s_break[m] = points[j]
            m += 1
    s_break = s_break[:m]
    s_break[m - 1] = tip
    n_intervals = m - 1
    nsteps = np.empty(n_intervals, dtype=np.int64)
    ux = np.zeros((n_intervals, n))
    uy = np.zeros((n_intervals, n))
    kb = np.zeros((n_intervals, n))
    ratio = np.zeros((n_intervals, n))
    for k in range(n_intervals):
        length = s_break[k + 1] - s_break[k]
        nsteps[k] = max(1, int(math.ceil(length / step - 1e-9)))
        mid = 0.5 * (s_break[k] + s_break[k + 1])
        for i in range(n):
            if mid < beta[i] or mid >= tube_end[i]:
                continue
            for sec in range(sec_counts[i]):
                if mid < beta[i] + sec_ends[i, sec]:
                    ux[k, i] = sec_curv[i, sec, 0]
                    uy[k, i] = sec_curv[i, sec, 1]
                    break
            kb[k, i] = bending[i]
            ratio[k, i] = bending[i] / torsional[i]
    return s_break, nsteps, ux, uy, kb, ratio, tube_end, tip


# ----------------------------------------------------------------------------------------------
# Unloaded torsion subsystem: seed 000 eqs (5)-(7) in a twist-free reference frame

@njit(cache=True, inline='always')
def _torsion_rhs(y, ux, uy, kb, ratio, n, dy):
    """d/ds of the torsion state; returns the bending curvature (U_x, U_y) in the reference.

    Eq (5): the shared bending curvature is the stiffness-weighted mean of the precurvatures
    rotated into a common frame, U = sum_j kb_j Rz(psi_j) u*_j / sum_j kb_j.
    Eq (6): u_iz' = (kb_i/GJ_i) (u_ix u*_iy - u_iy u*_ix) with u_i = Rz(psi_i)^T U, written as
    the z component of U x Rz(psi_i) u*_i (a rotation about z leaves it unchanged).
    Eq (7): psi_i' = u_iz (alpha_i of the seed is psi_i - psi_1).
    """
    total = 0.0
    sum_x = 0.0
    sum_y = 0.0
    for i in range(n):
        c = y[n + i]
        s = y[2 * n + i]
        wx = c * ux[i] - s * uy[i]
        wy = s * ux[i] + c * uy[i]
        sum_x += kb[i] * wx
        sum_y += kb[i] * wy
        total += kb[i]
    big_ux = sum_x / total
    big_uy = sum_y / total
    for i in range(n):
        c = y[n + i]
        s = y[2 * n + i]
        wx = c * ux[i] - s * uy[i]
        wy = s * ux[i] + c * uy[i]
        uz = y[i]
        dy[i] = ratio[i] * (big_ux * wy - big_uy * wx)
        dy[n + i] = -s * uz
        dy[2 * n + i] = c * uz
    return big_ux, big_uy


@njit(cache=True)
def _integrate_torsion(y, s_break, nsteps, ux, uy, kb, ratio, work):
    """RK4 of the torsion state over the whole grid, in place; work is (5, 3n)."""
    size = y.shape[0]
    n = size // 3
    k1, k2, k3, k4, tmp = work[0], work[1], work[2], work[3], work[4]
    for k in range(nsteps.shape[0]):
        uxk, uyk, kbk, rk = ux[k], uy[k], kb[k], ratio[k]
        if not _coupled(uxk, uyk, kbk):
            _rotate_uncoupled(y, s_break[k + 1] - s_break[k], n)
            continue
        h = (s_break[k + 1] - s_break[k]) / nsteps[k]
        for _ in range(nsteps[k]):
            _torsion_rhs(y, uxk, uyk, kbk, rk, n, k1)
            for j in range(size):
                tmp[j] = y[j] + 0.5 * h * k1[j]
            _torsion_rhs(tmp, uxk, uyk, kbk, rk, n, k2)
            for j in range(size):
                tmp[j] = y[j] + 0.5 * h * k2[j]
            _torsion_rhs(tmp, uxk, uyk, kbk, rk, n, k3)
            for j in range(size):
                tmp[j] = y[j] + h * k3[j]
            _torsion_rhs(tmp, uxk, uyk, kbk, rk, n, k4)
            for j in range(size):
                y[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])


@njit(cache=True)
def _coupled(ux, uy, kb):
    """Return whether two or more tubes present on the interval have nonzero precurvature.

    Otherwise eq (6) gives u_iz' = 0 for every tube (with one curved tube j the shared
    curvature U is parallel to its rotated precurvature, so U x w_j = 0, and w_i = 0 for the
    others), and the torsion state has a closed form over the interval.
    """
    curved = 0
    for i in range(kb.shape[0]):
        if kb[i] > 0.0 and (ux[i] != 0.0 or uy[i] != 0.0):
            curved += 1
    return curved >= 2


@njit(cache=True)
def _rotate_uncoupled(y, length, n):
    """Advance over an uncoupled interval in closed form: u_iz constant, psi_i += L u_iz."""
    for i in range(n):
        angle = length * y[i]
        c, s = math.cos(angle), math.sin(angle)
        ci, si = y[n + i], y[2 * n + i]
        y[n + i] = c * ci - s * si
        y[2 * n + i] = s * ci + c * si


@njit(cache=True)
def _unloaded_residual(x, beta, alpha, s_break, nsteps, ux, uy, kb, ratio, y, work, r):
    """Residual of the unloaded shooting problem: u_iz at each tube's distal end (must be 0).

    Unknowns x_i = u_iz(0). Over the straight transmission (s in [beta_i, 0]) there is no
    bending, so eq (6) gives constant u_iz and psi_i(0) = alpha_i - beta_i u_iz(0). Once a
    tube has ended its EI entry is 0, eq (6) keeps u_iz constant, so the final state holds
    u_iz(end_i) for every tube.
    """
    n = x.shape[0]
    for i in range(n):
        psi0 = alpha[i] - beta[i] * x[i]
        y[i] = x[i]
        y[n + i] = math.cos(psi0)
        y[2 * n + i] = math.sin(psi0)
    _integrate_torsion(y, s_break, nsteps, ux, uy, kb, ratio, work)
    for i in range(n):
        r[i] = y[i]


# ----------------------------------------------------------------------------------------------
# Full state: position, rotation, internal moment (under load), torsion, twist

@njit(cache=True)
def full_size(n):
    """Length of the full state vector for n tubes."""
    return 17 + 4 * n + 1


@njit(cache=True, inline='always')
def _full_rhs(y, ux, uy, kb, ratio, frame_twists, force, n, dy):
    """d/ds of the full state (seed 000 eqs 1b, 2, 3, 5-7 with a tip wrench).

    The backbone frame R has twist rate u_fz = u_1z while tube 1 is present and 0 after it
    (frame_twists = 1.0 or 0.0). psi_f is its twist angle. In that frame the bending
    curvature is eq (5) plus the load term: U = (R^T m)_xy / sum kb + sum kb_j w_j / sum kb
    with w_j = Rz(psi_j - psi_f) u*_j. R' = R [U_x, U_y, u_fz]^, p' = R e3 (eqs 2, 3 with
    v = e3), m' = -p' x F (eq 1b, no distributed load, n = F constant by eq 1a).
    """
    cf = y[15 + 3 * n]
    sf = y[16 + 3 * n]
    # R^T m, xy part
    mx = y[3] * y[12] + y[6] * y[13] + y[9] * y[14]
    my = y[4] * y[12] + y[7] * y[13] + y[10] * y[14]
    total = 0.0
    sum_x = mx
    sum_y = my
    for i in range(n):
        c = y[15 + n + i] * cf + y[15 + 2 * n + i] * sf     # cos(psi_i - psi_f)
        s = y[15 + 2 * n + i] * cf - y[15 + n + i] * sf     # sin(psi_i - psi_f)
        sum_x += kb[i] * (c * ux[i] - s * uy[i])
        sum_y += kb[i] * (s * ux[i] + c * uy[i])
        total += kb[i]
    big_ux = sum_x / total
    big_uy = sum_y / total
    uzf = frame_twists * y[15]
    for i in range(n):
        c = y[15 + n + i] * cf + y[15 + 2 * n + i] * sf
        s = y[15 + 2 * n + i] * cf - y[15 + n + i] * sf
        wx = c * ux[i] - s * uy[i]
        wy = s * ux[i] + c * uy[i]
        uz = y[15 + i]
        dy[15 + i] = ratio[i] * (big_ux * wy - big_uy * wx)     # eq (6)
        dy[15 + n + i] = -y[15 + 2 * n + i] * uz
        dy[15 + 2 * n + i] = y[15 + n + i] * uz
        dy[17 + 3 * n + i] = uz                                  # psi_i' (eq 7 integrated)
    dy[15 + 3 * n] = -sf * uzf
    dy[16 + 3 * n] = cf * uzf
    dy[17 + 4 * n] = uzf
    # p' = R e3
    dy[0] = y[5]
    dy[1] = y[8]
    dy[2] = y[11]
    # R' = R u^ with u = (U_x, U_y, u_fz)
    for row in range(3):
        r0 = y[3 + 3 * row]
        r1 = y[4 + 3 * row]
        r2 = y[5 + 3 * row]
        dy[3 + 3 * row] = r1 * uzf - r2 * big_uy
        dy[4 + 3 * row] = -r0 * uzf + r2 * big_ux
        dy[5 + 3 * row] = r0 * big_uy - r1 * big_ux
    # m' = -(R e3) x F
    tx, ty, tz = y[5], y[8], y[11]
    dy[12] = -(ty * force[2] - tz * force[1])
    dy[13] = -(tz * force[0] - tx * force[2])
    dy[14] = -(tx * force[1] - ty * force[0])


@njit(cache=True)
def _integrate_full(y, s_break, nsteps, ux, uy, kb, ratio, tube1_present, force, work,
                    record, out_s, out_y):
    """RK4 of the full state in place; with record, every node goes to out_s / out_y."""
    size = y.shape[0]
    n = (size - 18) // 4
    k1, k2, k3, k4, tmp = work[0], work[1], work[2], work[3], work[4]
    node = 0
    if record:
        out_s[0] = s_break[0]
        out_y[0, :] = y
    for k in range(nsteps.shape[0]):
        h = (s_break[k + 1] - s_break[k]) / nsteps[k]
        uxk, uyk, kbk, rk, ft = ux[k], uy[k], kb[k], ratio[k], tube1_present[k]
        for step in range(nsteps[k]):
            _full_rhs(y, uxk, uyk, kbk, rk, ft, force, n, k1)
            for j in range(size):
                tmp[j] = y[j] + 0.5 * h * k1[j]
            _full_rhs(tmp, uxk, uyk, kbk, rk, ft, force, n, k2)
            for j in range(size):
                tmp[j] = y[j] + 0.5 * h * k2[j]
            _full_rhs(tmp, uxk, uyk, kbk, rk, ft, force, n, k3)
            for j in range(size):
                tmp[j] = y[j] + h * k3[j]
            _full_rhs(tmp, uxk, uyk, kbk, rk, ft, force, n, k4)
            for j in range(size):
                y[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
            if record:
                node += 1
                out_s[node] = s_break[k] + (step + 1) * h
                out_y[node, :] = y
        if record:
            out_s[node] = s_break[k + 1]      # land exactly on the breakpoint


@njit(cache=True)
def _full_initial_state(x, beta, alpha, torsional, tube_end, kb0, loaded, y):
    """Fill y with the initial full state for the shooting unknowns x.

    psi_i(0) = alpha_i - beta_i u_iz(0) (straight transmission twist); R(0) = Rz(psi_1(0)),
    tube 1's material frame at the entry point; p(0) = 0. Under load x[n], x[n+1] are the
    bending moment at s = 0 in R(0), divided by the summed EI there (curvature units), and
    the z component is the summed torsional moment of the tubes that pass s = 0.
    """
    n = beta.shape[0]
    y[:] = 0.0
    for i in range(n):
        psi0 = alpha[i] - beta[i] * x[i]
        y[15 + i] = x[i]
        y[15 + n + i] = math.cos(psi0)
        y[15 + 2 * n + i] = math.sin(psi0)
        y[17 + 3 * n + i] = psi0
    psi_f = alpha[0] - beta[0] * x[0]
    c, s = math.cos(psi_f), math.sin(psi_f)
    y[15 + 3 * n] = c
    y[16 + 3 * n] = s
    y[17 + 4 * n] = psi_f
    y[3], y[4], y[5] = c, -s, 0.0
    y[6], y[7], y[8] = s, c, 0.0
    y[9], y[10], y[11] = 0.0, 0.0, 1.0
    if loaded:
        mz = 0.0
        for i in range(n):
            if tube_end[i] > 0.0:
                mz += torsional[i] * x[i]
        mx = kb0 * x[n]
        my = kb0 * x[n + 1]
        y[12] = c * mx - s * my
        y[13] = s * mx + c * my
        y[14] = mz


@njit(cache=True)
def _loaded_residual(x, beta, alpha, torsional, grid, tube1_present, force, moment,
                     torque_tube, y, work, r):
    """Residual under a tip wrench: u_iz(end_i) = 0, and at the tip R^T m = R^T M.

    The torsional part of the tip moment goes to tube ``torque_tube`` (the innermost tube
    ending at the tip). The moment residual is divided by the summed EI at the tip, so all
    residuals are curvatures (1/m).
    """
    s_break, nsteps, ux, uy, kb, ratio, tube_end = grid
    n = beta.shape[0]
    kb0 = kb[0].sum()
    _full_initial_state(x, beta, alpha, torsional, tube_end, kb0, True, y)
    dummy_s = np.empty(1)
    dummy_y = np.empty((1, 1))
    _integrate_full(y, s_break, nsteps, ux, uy, kb, ratio, tube1_present, force, work,
                    False, dummy_s, dummy_y)
    # Tip frame columns: R[:, j] = (y[3+j], y[6+j], y[9+j])
    mloc = np.empty(3)
    mtip = np.empty(3)
    for j in range(3):
        mloc[j] = y[3 + j] * y[12] + y[6 + j] * y[13] + y[9 + j] * y[14]
        mtip[j] = y[3 + j] * moment[0] + y[6 + j] * moment[1] + y[9 + j] * moment[2]
    for i in range(n):
        r[i] = y[15 + i]
    r[torque_tube] -= mtip[2] / torsional[torque_tube]
    kb_tip = kb[kb.shape[0] - 1].sum()
    r[n] = (mloc[0] - mtip[0]) / kb_tip
    r[n + 1] = (mloc[1] - mtip[1]) / kb_tip


# ----------------------------------------------------------------------------------------------
# Newton iteration with forward-difference Jacobian and backtracking

@njit(cache=True)
def _max_abs(v):
    out = 0.0
    for j in range(v.shape[0]):
        a = abs(v[j])
        if not a <= 1e300:      # NaN or inf
            return np.inf
        out = max(out, a)
    return out


@njit(cache=True)
def expand_unknowns(z, loaded, torsional, torque_tube, x):
    """Map the Newton unknowns z to the shooting variables x.

    Under load z = x. Unloaded, the torque balance eliminates one unknown: with m = 0 the
    summed torsional moment sum_i GJ_i u_iz is constant along s (eq 6 summed over the tubes
    gives sum_i EI_i (U x w_i)_z = U x (sum_i EI_i w_i) = 0, a linear invariant that RK4 keeps
    exactly), and it is 0 at the tip, so u_tz(0) = -sum_{i != t} GJ_i u_iz(0) / GJ_t for the
    torque-carrying tip tube t, whose end condition then holds automatically.
    """
    n = torsional.shape[0]
    if loaded:
        x[:] = z
        return
    acc = 0.0
    j = 0
    for i in range(n):
        if i == torque_tube:
            continue
        x[i] = z[j]
        acc += torsional[i] * z[j]
        j += 1
    x[torque_tube] = -acc / torsional[torque_tube]


@njit(cache=True)
def reduce_unknowns(x, loaded, torque_tube, z):
    """Inverse of expand_unknowns (drops the eliminated tube when unloaded)."""
    if loaded:
        z[:] = x
        return
    j = 0
    for i in range(x.shape[0]):
        if i != torque_tube:
            z[j] = x[i]
            j += 1


@njit(cache=True)
def _reduced_residual(z, loaded, beta, alpha, torsional, grid, tube1_present, force, moment,
                      torque_tube, x, r_full, y_torsion, work_torsion, y_full, work_full, r):
    """Residual r of the Newton unknowns z; returns the largest end-condition violation.

    Unloaded, the returned norm includes the eliminated tube's end value (the invariant makes
    it -sum_{i != t} GJ_i r_i / GJ_t, which can exceed the others by the ratio of GJs).
    """
    expand_unknowns(z, loaded, torsional, torque_tube, x)
    if loaded:
        _loaded_residual(x, beta, alpha, torsional, grid, tube1_present, force, moment,
                         torque_tube, y_full, work_full, r)
        return _max_abs(r)
    s_break, nsteps, ux, uy, kb, ratio, tube_end = grid
    _unloaded_residual(x, beta, alpha, s_break, nsteps, ux, uy, kb, ratio, y_torsion,
                       work_torsion, r_full)
    reduce_unknowns(r_full, False, torque_tube, r)
    return _max_abs(r_full)


@njit(cache=True)
def newton_solve(x0, loaded, beta, alpha, torsional, grid, tube1_present, force, moment,
                 torque_tube, tol, max_iterations, jac0):
    """Shooting: Newton-Broyden from x0, then continuation paths if that fails.

    Near the snapping configurations of a robot whose tubes can twist through several
    equilibria, Newton from zero can stall in a local minimum of the residual. Then, in turn
    until one succeeds: (0) the precurvatures and the tip wrench are scaled by t and t is
    raised from 0 (where x = 0 is exact) to 1, following the branch connected to the
    unstrained state; (1) the tubes are rotated from alignment with tube 1 to their target
    angles the short way; (1 + j) the same with tube j rotated the long way round. Each stage
    is warm-started from the previous one; the increment (0.25) halves after a failure (down
    to 1/64) and doubles after a success. Returns (x, residual, iterations, status,
    evaluations, jacobian); iterations and evaluations count every stage.
    """
    x, norm, iterations, status, evaluations, jac = _newton(
        x0, loaded, beta, alpha, torsional, grid, tube1_present, force, moment, torque_tube,
        tol, max_iterations, jac0)
    if status == STATUS_CONVERGED:
        return x, norm, iterations, status, evaluations, jac
    n = beta.shape[0]
    relative = np.empty(n)
    for i in range(n):       # actuator angles relative to tube 1, wrapped into (-pi, pi]
        relative[i] = math.atan2(math.sin(alpha[i] - alpha[0]), math.cos(alpha[i] - alpha[0]))
    # Path 0: scale precurvature and load. Path 1: rotate tubes 2..n from alignment with tube
    # 1 to their targets the short way. Path 1 + j: the same with tube j going the long way
    # round (near a snap the two ways reach the two equilibria).
    for path in range(n + 1):
        if path >= 2:
            j = path - 1
            if relative[j] == 0.0:
                continue
            relative[j] -= math.copysign(2.0 * math.pi, relative[j])
        xc, nc, its, st, evals, jc = _continuation(
            path, x0.shape[0], loaded, beta, alpha, relative, torsional, grid, tube1_present,
            force, moment, torque_tube, tol, max_iterations)
        iterations += its
        evaluations += evals
        if path >= 2:
            relative[path - 1] += math.copysign(2.0 * math.pi, -relative[path - 1])
        if st == STATUS_CONVERGED:
            return xc, nc, iterations, st, evaluations, jc
    return x, norm, iterations, status, evaluations, jac


@njit(cache=True)
def _continuation(path, size, loaded, beta, alpha, relative, torsional, grid, tube1_present,
                  force, moment, torque_tube, tol, max_iterations):
    """Follow one homotopy t: 0 -> 1 (see newton_solve); returns _newton's tuple at t = 1."""
    s_break, nsteps, ux, uy, kb, ratio, tube_end = grid
    x_stage = np.zeros(size)
    jac_stage = np.empty((0, 0))
    stage_alpha = alpha.copy()
    t = 0.0
    increment = 0.25
    iterations = 0
    evaluations = 0
    while True:
        target = min(1.0, t + increment)
        if path == 0:
            stage_grid = (s_break, nsteps, ux * target, uy * target, kb, ratio, tube_end)
            stage_force = force * target
            stage_moment = moment * target
        else:
            stage_grid = grid
            stage_force = force
            stage_moment = moment
            for i in range(alpha.shape[0]):
                stage_alpha[i] = alpha[0] + target * relative[i]
        xt, nt, its, st, evals, jt = _newton(
            x_stage, loaded, beta, stage_alpha, torsional, stage_grid, tube1_present,
            stage_force, stage_moment, torque_tube, tol, max_iterations, jac_stage)
        iterations += its
        evaluations += evals
        if st == STATUS_CONVERGED:
            t = target
            x_stage = xt
            jac_stage = jt
            increment = min(2.0 * increment, 0.5)
            if t >= 1.0:
                return xt, nt, iterations, st, evaluations, jt
        else:
            increment *= 0.5
            if increment < _MIN_CONTINUATION_STEP:
                return xt, nt, iterations, st, evaluations, jt


@njit(cache=True)
def _newton(x0, loaded, beta, alpha, torsional, grid, tube1_present, force, moment,
            torque_tube, tol, max_iterations, jac0):
    """Shooting by a Newton-Broyden iteration.

    The Jacobian of the (reduced) residual starts as ``jac0`` when it has the right shape
    (a warm start) or by forward differences; after each accepted step it gets Broyden's
    rank-one update, and it is recomputed by forward differences whenever a step fails to
    halve the residual. Returns (x, residual, iterations, status, evaluations, jacobian).
    """
    n = beta.shape[0]
    m = n + 2 if loaded else n - 1
    y_torsion = np.empty(3 * n)
    work_torsion = np.empty((5, 3 * n))
    size = full_size(n)
    y_full = np.empty(size)
    work_full = np.empty((5, size))
    x = x0.copy()
    r_full = np.empty(n)
    z = np.empty(m)
    reduce_unknowns(x0, loaded, torque_tube, z)
    expand_unknowns(z, loaded, torsional, torque_tube, x)
    jac = np.empty((m, m))
    if m == 0:
        return x, 0.0, 0, STATUS_CONVERGED, 0, jac
    r = np.empty(m)
    r_trial = np.empty(m)
    z_trial = np.empty(m)
    x_trial = np.empty(n if not loaded else m)
    dz = np.empty(m)
    neg_r = np.empty(m)
    mat = np.empty((m, m))
    norm = _reduced_residual(z, loaded, beta, alpha, torsional, grid, tube1_present, force,
                             moment, torque_tube, x_trial, r_full, y_torsion, work_torsion,
                             y_full, work_full, r)
    evaluations = 1
    if not norm < np.inf:
        return x, norm, 0, STATUS_NOT_FINITE, evaluations, jac
    fresh = False
    if jac0.shape[0] == m and jac0.shape[1] == m:
        jac[:, :] = jac0
    else:
        evaluations += _fd_jacobian(z, r, loaded, beta, alpha, torsional, grid, tube1_present,
                                    force, moment, torque_tube, x_trial, r_full, y_torsion,
                                    work_torsion, y_full, work_full, z_trial, r_trial, jac)
        fresh = True
    iterations = 0
    while norm > tol:
        if iterations >= max_iterations:
            return x, norm, iterations, STATUS_MAX_ITERATIONS, evaluations, jac
        for row in range(m):
            neg_r[row] = -r[row]
            for j in range(m):
                mat[row, j] = jac[row, j]       # the solve overwrites mat and neg_r
        solved = solve_in_place(mat, neg_r, dz, _SINGULAR_PIVOT)
        accepted = False
        step = 1.0
        if solved:
            for _ in range(_MAX_HALVINGS + 1):
                for j in range(m):
                    z_trial[j] = z[j] + step * dz[j]
                trial_norm = _reduced_residual(
                    z_trial, loaded, beta, alpha, torsional, grid, tube1_present, force,
                    moment, torque_tube, x_trial, r_full, y_torsion, work_torsion, y_full,
                    work_full, r_trial)
                evaluations += 1
                if trial_norm < norm:
                    accepted = True
                    break
                if not fresh:       # a stale Jacobian: refresh it before backtracking
                    break
                step *= 0.5
        if not accepted:
            if fresh:
                status = STATUS_STALLED if solved else STATUS_SINGULAR
                return x, norm, iterations, status, evaluations, jac
            evaluations += _fd_jacobian(z, r, loaded, beta, alpha, torsional, grid,
                                        tube1_present, force, moment, torque_tube, x_trial,
                                        r_full, y_torsion, work_torsion, y_full, work_full,
                                        z_trial, r_trial, jac)
            fresh = True
            continue
        iterations += 1
        _broyden_update(jac, step, dz, r, r_trial)
        good = trial_norm <= 0.5 * norm
        for j in range(m):
            z[j] = z_trial[j]
            r[j] = r_trial[j]
        expand_unknowns(z, loaded, torsional, torque_tube, x)
        norm = trial_norm
        fresh = False
        if not good and norm > tol:
            evaluations += _fd_jacobian(z, r, loaded, beta, alpha, torsional, grid,
                                        tube1_present, force, moment, torque_tube, x_trial,
                                        r_full, y_torsion, work_torsion, y_full, work_full,
                                        z_trial, r_trial, jac)
            fresh = True
    expand_unknowns(z, loaded, torsional, torque_tube, x)
    return x, norm, iterations, STATUS_CONVERGED, evaluations, jac


@njit(cache=True)
def _fd_jacobian(z, r, loaded, beta, alpha, torsional, grid, tube1_present, force, moment,
                 torque_tube, x_work, r_full, y_torsion, work_torsion, y_full, work_full,
                 z_trial, r_trial, jac):
    """Forward-difference Jacobian of the reduced residual at z; returns evaluations used."""
    m = z.shape[0]
    for j in range(m):
        h = _FD_RELATIVE_STEP * (1.0 + abs(z[j]))
        z_trial[:] = z
        z_trial[j] += h
        _reduced_residual(z_trial, loaded, beta, alpha, torsional, grid, tube1_present, force,
                          moment, torque_tube, x_work, r_full, y_torsion, work_torsion, y_full,
                          work_full, r_trial)
        for row in range(m):
            jac[row, j] = (r_trial[row] - r[row]) / h
    return m


@njit(cache=True)
def _broyden_update(jac, step, dz, r_old, r_new):
    """Broyden's rank-one update J += (dr - J dz) dz^T / (dz^T dz) for the step taken."""
    m = dz.shape[0]
    denom = 0.0
    for j in range(m):
        denom += (step * dz[j]) ** 2
    if denom == 0.0:
        return
    for row in range(m):
        predicted = 0.0
        for j in range(m):
            predicted += jac[row, j] * step * dz[j]
        mismatch = (r_new[row] - r_old[row]) - predicted
        for j in range(m):
            jac[row, j] += mismatch * step * dz[j] / denom


@njit(cache=True)
def integrate_solution(x, loaded, beta, alpha, torsional, grid, tube1_present, force, record):
    """Integrate the full state for converged unknowns; returns (final y, out_s, out_y)."""
    s_break, nsteps, ux, uy, kb, ratio, tube_end = grid
    n = beta.shape[0]
    size = full_size(n)
    y = np.empty(size)
    _full_initial_state(x, beta, alpha, torsional, tube_end, kb[0].sum(), loaded, y)
    work = np.empty((5, size))
    if record:
        nodes = int(nsteps.sum()) + 1
        out_s = np.empty(nodes)
        out_y = np.empty((nodes, size))
    else:
        out_s = np.empty(1)
        out_y = np.empty((1, 1))
    zero_force = np.zeros(3)
    _integrate_full(y, s_break, nsteps, ux, uy, kb, ratio, tube1_present,
                    force if loaded else zero_force, work, record, out_s, out_y)
    return y, out_s, out_y


@njit(cache=True)
def tube1_presence(kb):
    """1.0 for the intervals where tube 1 is present (the frame twists with it), else 0.0."""
    out = np.empty(kb.shape[0])
    for k in range(kb.shape[0]):
        out[k] = 1.0 if kb[k, 0] > 0.0 else 0.0
    return out


@njit(cache=True)
def shooting_grid(beta, sec_ends, sec_counts, sec_curv, bending, torsional, step, jac0,
                  jac0_tube):
    """Return what the shooting needs: the grid, tube 1's presence, the torque tube, a Jacobian.

    The grid is ``build_intervals``' (without the tip); ``jac0`` (a warm start's shooting
    Jacobian) is kept only when it was built for the same torque-carrying tube ``jac0_tube``
    (the reduced unknowns differ otherwise), else an empty matrix.
    """
    s_break, nsteps, ux, uy, kb, ratio, tube_end, tip = build_intervals(
        beta, sec_ends, sec_counts, sec_curv, bending, torsional, step)
    grid = (s_break, nsteps, ux, uy, kb, ratio, tube_end)
    torque_tube = torque_carrying_tube(tube_end, tip)
    jac_start = jac0 if jac0_tube == torque_tube else np.empty((0, 0))
    return grid, tube1_presence(kb), torque_tube, jac_start


@njit(cache=True)
def solve_one(beta, alpha, x0, sec_ends, sec_counts, sec_curv, bending, torsional, step, tol,
              max_iterations, force, moment, loaded, jac0, jac0_tube, record):
    """Build the grid, shoot and integrate the solution of one configuration.

    ``jac0`` (a warm start's shooting Jacobian) is reused only when it was built for the
    same torque-carrying tube ``jac0_tube``: the reduced unknowns differ otherwise. Returns
    (x, residual, iterations, status, evaluations, jacobian, torque_tube, tube_end, final
    full state, s, recorded states); the last two hold every node with ``record``.
    """
    grid, present, torque_tube, jac_start = shooting_grid(
        beta, sec_ends, sec_counts, sec_curv, bending, torsional, step, jac0, jac0_tube)
    tube_end = grid[6]
    x, res, its, status, evals, jac = newton_solve(
        x0, loaded, beta, alpha, torsional, grid, present, force, moment, torque_tube, tol,
        max_iterations, jac_start)
    y, out_s, out_y = integrate_solution(x, loaded, beta, alpha, torsional, grid, present,
                                         force, record)
    if not loaded:      # the eliminated tube's end condition, checked on the full pass
        res = max(res, end_residual(y, beta.shape[0]))
    return x, res, its, status, evals, jac, torque_tube, tube_end, y, out_s, out_y


@njit(cache=True)
def recorded_outputs(out_s, out_y, tube_end):
    """Split a recorded full-state solution into what a result holds.

    Returns positions (N, 3), rotations (N, 3, 3), torsion u_iz and twist psi_i (n, N) with
    NaN beyond each tube's distal end, and the material frame of the tube that carries the
    tip (the backbone frame turned about its z axis by that tube's twist relative to the
    frame's own twist angle).
    """
    n = tube_end.shape[0]
    nodes = out_s.shape[0]
    positions = np.empty((nodes, 3))
    rotations = np.empty((nodes, 3, 3))
    torsion = np.empty((n, nodes))
    twist = np.empty((n, nodes))
    for k in range(nodes):
        for j in range(3):
            positions[k, j] = out_y[k, j]
            for col in range(3):
                rotations[k, j, col] = out_y[k, 3 + 3 * j + col]
        for i in range(n):
            if out_s[k] > tube_end[i] + 1e-12:
                torsion[i, k] = np.nan
                twist[i, k] = np.nan
            else:
                torsion[i, k] = out_y[k, 15 + i]
                twist[i, k] = out_y[k, 17 + 3 * n + i]
    tip = tube_end.max()
    tip_tube = 0
    for i in range(n):
        if tube_end[i] >= tip - 1e-12:
            tip_tube = i
    relative = out_y[nodes - 1, 17 + 3 * n + tip_tube] - out_y[nodes - 1, 17 + 4 * n]
    c, s = math.cos(relative), math.sin(relative)
    material = np.empty((3, 3))
    for j in range(3):
        r0 = rotations[nodes - 1, j, 0]
        r1 = rotations[nodes - 1, j, 1]
        material[j, 0] = r0 * c + r1 * s
        material[j, 1] = -r0 * s + r1 * c
        material[j, 2] = rotations[nodes - 1, j, 2]
    return positions, rotations, torsion, twist, material


@njit(cache=True)
def solve_recorded(beta, alpha, x0, sec_ends, sec_counts, sec_curv, bending, torsional, step,
                   tol, max_iterations, force, moment, loaded, jac0, jac0_tube):
    """One configuration from grid to recorded solution, in one compiled call.

    What ``MechanicsModel.solve`` needs, without a Python round trip per stage (each numba
    dispatch unboxes its arrays and tuples again: about a fifth of a warm solve). Returns
    (x, residual, iterations, status, evaluations, jacobian, torque_tube, tube_end, s,
    positions (N, 3), rotations (N, 3, 3), torsion (n, N), twist (n, N),
    tip_material_rotation (3, 3)); torsion and twist are NaN beyond each tube's distal end.
    """
    x, res, its, status, evals, jac, torque_tube, tube_end, _, out_s, out_y = solve_one(
        beta, alpha, x0, sec_ends, sec_counts, sec_curv, bending, torsional, step, tol,
        max_iterations, force, moment, loaded, jac0, jac0_tube, True)
    positions, rotations, torsion, twist, material = recorded_outputs(out_s, out_y, tube_end)
    return (x, res, its, status, evals, jac, torque_tube, tube_end, out_s, positions,
            rotations, torsion, twist, material)


@njit(cache=True)
def solve_shooting_unloaded(beta, alpha, x0, sec_ends, sec_counts, sec_curv, bending,
                            torsional, step, tol, max_iterations, jac0, jac0_tube):
    """Solve the unloaded shooting problem only: the converged unknowns, no full pass.

    What ``MechanicsModel.solve_base_torques`` needs (the base torsions u_iz(0), eq 14), in
    one compiled call: the torsion-only residual of the Newton iterations, without the
    backbone's integration that :func:`solve_one` adds (and so without its re-check of the
    eliminated tube's end condition, which the torque balance implies). Returns (x,
    residual, iterations, status, evaluations, jacobian, torque_tube).
    """
    grid, present, torque_tube, jac_start = shooting_grid(
        beta, sec_ends, sec_counts, sec_curv, bending, torsional, step, jac0, jac0_tube)
    zero = np.zeros(3)
    x, res, its, status, evals, jac = newton_solve(
        x0, False, beta, alpha, torsional, grid, present, zero, zero, torque_tube, tol,
        max_iterations, jac_start)
    return x, res, its, status, evals, jac, torque_tube


@njit(cache=True)
def end_residual(y, n_tubes):
    """Largest |u_iz| at the tubes' distal ends from a final full state (unloaded check)."""
    out = 0.0
    for i in range(n_tubes):
        out = max(out, abs(y[15 + i]))
    return out


@njit(cache=True)
def torque_carrying_tube(tube_end, tip):
    """Innermost tube whose distal end is the tip: it takes the tip moment's z part."""
    best = 0
    for i in range(tube_end.shape[0]):
        if tube_end[i] >= tip - _BREAK_TOL:
            best = i
    return best


@njit(cache=True, parallel=True)
def solve_batch_unloaded(betas, alphas, sec_ends, sec_counts, sec_curv, bending, torsional,
                         step, tol, max_iterations, chain, tip_positions, tip_rotations,
                         success, residuals, iterations, shooting):
    """Solve M unloaded configurations in parallel.

    chain <= 1: every row from a cold start (x = 0), independent of the other rows.
    chain > 1: rows are cut into fixed chunks of ``chain`` consecutive rows, chunks run in
    parallel, and inside a chunk each row is warm-started (unknowns and Jacobian) from the
    previous converged row, falling back to a cold start if that fails. The result does not
    depend on the number of threads.
    """
    count = betas.shape[0]
    n = betas.shape[1]
    size = max(chain, 1)
    chunks = (count + size - 1) // size
    zero = np.zeros(3)
    for c in prange(chunks):
        x_prev = np.zeros(n)
        jac_prev = np.empty((0, 0))
        tube_prev = -1
        have_prev = False
        for k in range(c * size, min(count, (c + 1) * size)):
            x, res, its, status, _, jac, tube, _, y, _, _ = solve_one(
                betas[k], alphas[k], x_prev if have_prev else np.zeros(n), sec_ends,
                sec_counts, sec_curv, bending, torsional, step, tol, max_iterations, zero,
                zero, False, jac_prev, tube_prev if have_prev else -1, False)
            if status != STATUS_CONVERGED and have_prev:
                x, res, its2, status, _, jac, tube, _, y, _, _ = solve_one(
                    betas[k], alphas[k], np.zeros(n), sec_ends, sec_counts, sec_curv,
                    bending, torsional, step, tol, max_iterations, zero, zero, False,
                    jac_prev, -1, False)
                its += its2
            have_prev = status == STATUS_CONVERGED and size > 1
            if have_prev:
                x_prev = x
                jac_prev = jac
                tube_prev = tube
            for j in range(3):
                tip_positions[k, j] = y[j]
                for col in range(3):
                    tip_rotations[k, j, col] = y[3 + 3 * j + col]
            success[k] = status == STATUS_CONVERGED
            residuals[k] = res
            iterations[k] = its
            shooting[k, :] = x
