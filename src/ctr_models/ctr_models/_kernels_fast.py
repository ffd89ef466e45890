"""Compiled (numba) kernel of the fast Euler-angle model (seed 000 eqs 8-17).

Private module: :mod:`ctr_models.fast_model` is the public interface and documents the model.

State vector (length 6 + 2n): theta_1, theta_2, x, y, z, theta_f3, u_z[0..n-1], theta_3[0..n-1].
theta_f3 is the third Euler angle of the backbone frame used by the mechanics model (tube 1's
material frame while tube 1 is present, twist-free after it), carried along so that both
models report the same tip frame.
"""
from __future__ import annotations

import math

from numba import njit
import numpy as np

from ctr_models._kernels import build_intervals, tube1_presence

STATUS_OK = 0
STATUS_SINGULAR = 1
STATUS_NOT_FINITE = 2


@njit(cache=True)
def _derivatives(y, ux, uy, kb, ratio, tube1_present, n, d1, d2):
    """First (d1) and second (d2) arc-length derivatives of the state at y.

    d1 is the model of eqs (6), (10), (11), (13); d2 = d/ds d1 along the solution, the
    coefficient b of the linear model of eq (15).
    """
    theta1, theta2 = y[0], y[1]
    c1, s1 = math.cos(theta1), math.sin(theta1)
    c2, s2 = math.cos(theta2), math.sin(theta2)
    total = 0.0
    for j in range(n):
        total += kb[j]
    # Eq (13) (derived; the text's R_z^T(theta_i3 - theta_i3) is garbled): the bending
    # curvature in the shared Euler frame E = Rx(theta_1) Ry(theta_2) is
    # u^E = sum_j K_j Rz(theta_j3) u*_j / sum_j K_j, and in tube i's frame
    # u_i = Rz(theta_i3)^T u^E = (sum K)^-1 sum_j Rz(theta_j3 - theta_i3) K_j u*_j.
    uex = 0.0
    uey = 0.0
    for j in range(n):
        cj, sj = math.cos(y[6 + n + j]), math.sin(y[6 + n + j])
        uex += kb[j] * (cj * ux[j] - sj * uy[j])
        uey += kb[j] * (sj * ux[j] + cj * uy[j])
    uex /= total
    uey /= total
    # Eq (11): theta_1' = u^E_x / cos(theta_2), theta_2' = u^E_y (the tube-i forms of eq 11
    # reduce to these because u_i = Rz(theta_i3)^T u^E).
    d1[0] = uex / c2
    d1[1] = uey
    # Eq (10)
    d1[2] = s2
    d1[3] = -s1 * c2
    d1[4] = c1 * c2
    common = d1[0] * s2                       # theta_1' sin(theta_2)
    d1[5] = tube1_present * y[6] - common
    for i in range(n):
        ci, si = math.cos(y[6 + n + i]), math.sin(y[6 + n + i])
        uix = ci * uex + si * uey
        uiy = -si * uex + ci * uey
        d1[6 + i] = ratio[i] * (uix * uy[i] - uiy * ux[i])     # eq (6)
        d1[6 + n + i] = y[6 + i] - common                       # eq (11)
    # Second derivatives: d/ds Rz(theta_j3) u*_j = theta_j3' J Rz(theta_j3) u*_j with
    # J = [[0, -1], [1, 0]].
    duex = 0.0
    duey = 0.0
    for j in range(n):
        cj, sj = math.cos(y[6 + n + j]), math.sin(y[6 + n + j])
        wx = cj * ux[j] - sj * uy[j]
        wy = sj * ux[j] + cj * uy[j]
        duex -= kb[j] * d1[6 + n + j] * wy
        duey += kb[j] * d1[6 + n + j] * wx
    duex /= total
    duey /= total
    d2[0] = duex / c2 + uex * s2 * d1[1] / (c2 * c2)
    d2[1] = duey
    d2[2] = c2 * d1[1]
    d2[3] = -c1 * c2 * d1[0] + s1 * s2 * d1[1]
    d2[4] = -s1 * c2 * d1[0] - c1 * s2 * d1[1]
    dcommon = d2[0] * s2 + d1[0] * c2 * d1[1]
    for i in range(n):
        ci, si = math.cos(y[6 + n + i]), math.sin(y[6 + n + i])
        rate = d1[6 + n + i]
        ax = duex + rate * uey                 # u_i' = Rz(theta_i3)^T (u^E' - theta_i3' J u^E)
        ay = duey - rate * uex
        duix = ci * ax + si * ay
        duiy = -si * ax + ci * ay
        d2[6 + i] = ratio[i] * (duix * uy[i] - duiy * ux[i])
        d2[6 + n + i] = d1[6 + i] - dcommon
    d2[5] = tube1_present * d1[6] - dcommon


@njit(cache=True)
def evaluate(y0, s_break, nsteps, ux, uy, kb, ratio, tube1_present, min_cos_theta2, record,
             out_s, out_y):
    """March the piecewise-linear closed form (eq 16) over every segment.

    On each segment of length h starting at s0 the derivative is the linear model of eq (15),
    y' = a + b (s - s0) with a = d1(y0), b = d2(y0), whose solution is the quadratic
    y(s0 + h) = y0 + a h + b h^2 / 2. Stops with STATUS_SINGULAR when |cos(theta_2)| falls
    below min_cos_theta2 (eq 11 divides by cos(theta_2)).
    Returns (status, segment index where it stopped, final y).
    """
    size = y0.shape[0]
    n = (size - 6) // 2
    y = y0.copy()
    d1 = np.empty(size)
    d2 = np.empty(size)
    node = 0
    if record:
        out_s[0] = s_break[0]
        out_y[0, :] = y
    for k in range(nsteps.shape[0]):
        h = (s_break[k + 1] - s_break[k]) / nsteps[k]
        for step in range(nsteps[k]):
            if abs(math.cos(y[1])) < min_cos_theta2:
                return STATUS_SINGULAR, node, y
            _derivatives(y, ux[k], uy[k], kb[k], ratio[k], tube1_present[k], n, d1, d2)
            for j in range(size):
                y[j] += h * d1[j] + 0.5 * h * h * d2[j]
            node += 1
            if record:
                out_s[node] = s_break[k] + (step + 1) * h
                out_y[node, :] = y
        if record:
            out_s[node] = s_break[k + 1]
    for j in range(size):
        if not abs(y[j]) < 1e300:
            return STATUS_NOT_FINITE, node, y
    if abs(math.cos(y[1])) < min_cos_theta2:
        return STATUS_SINGULAR, node, y
    return STATUS_OK, node, y


@njit(cache=True)
def euler_rotation_into(theta1, theta2, theta3, out):
    """Write Rx(theta1) Ry(theta2) Rz(theta3) (eq 8) into out."""
    c1, s1 = math.cos(theta1), math.sin(theta1)
    c2, s2 = math.cos(theta2), math.sin(theta2)
    c3, s3 = math.cos(theta3), math.sin(theta3)
    out[0, 0] = c2 * c3
    out[0, 1] = -c2 * s3
    out[0, 2] = s2
    out[1, 0] = s1 * s2 * c3 + c1 * s3
    out[1, 1] = c1 * c3 - s1 * s2 * s3
    out[1, 2] = -s1 * c2
    out[2, 0] = s1 * s3 - c1 * s2 * c3
    out[2, 1] = c1 * s2 * s3 + s1 * c3
    out[2, 2] = c1 * c2


@njit(cache=True)
def run(beta, alpha, torques, sec_ends, sec_counts, sec_curv, bending, torsional,
        segment_length, min_cos_theta2):
    """Whole evaluation: grid, initial conditions (eqs 14, 17), march, outputs.

    Returns (status, s, states, rotations, torsion, theta3, tip_material_rotation).
    """
    n = beta.shape[0]
    s_break, nsteps, ux, uy, kb, ratio, tube_end, tip = build_intervals(
        beta, sec_ends, sec_counts, sec_curv, bending, torsional, segment_length)
    present = tube1_presence(kb)
    y0 = np.zeros(6 + 2 * n)
    for i in range(n):
        uz0 = torques[i] / torsional[i]                  # eq (14)
        y0[6 + i] = uz0
        y0[6 + n + i] = alpha[i] - beta[i] * uz0         # eq (17) for n tubes, l_i = -beta_i
    y0[5] = y0[6 + n]
    nodes = int(nsteps.sum()) + 1
    out_s = np.empty(nodes)
    out_y = np.empty((nodes, y0.shape[0]))
    status, node, y = evaluate(y0, s_break, nsteps, ux, uy, kb, ratio, present,
                               min_cos_theta2, True, out_s, out_y)
    count = node + 1
    rotations = np.empty((count, 3, 3))
    torsion = np.empty((n, count))
    theta3 = np.empty((n, count))
    for k in range(count):
        euler_rotation_into(out_y[k, 0], out_y[k, 1], out_y[k, 5], rotations[k])
        for i in range(n):
            ended = out_s[k] > tube_end[i] + 1e-12
            torsion[i, k] = np.nan if ended else out_y[k, 6 + i]
            theta3[i, k] = np.nan if ended else out_y[k, 6 + n + i]
    tip_tube = 0
    for i in range(n):
        if tube_end[i] >= tip - 1e-12:
            tip_tube = i
    tip_material = np.empty((3, 3))
    euler_rotation_into(y[0], y[1], y[6 + n + tip_tube], tip_material)
    return status, out_s[:count], out_y[:count], rotations, torsion, theta3, tip_material
