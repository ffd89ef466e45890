"""Tests of the Fourier kinematic model (seed 002, eqs 1-3) and its offline fit."""
from types import SimpleNamespace

import numpy as np

from ctr_models.fourier import (
    FitSettings,
    FourierModel,
    basis_size,
    fit_fourier_model,
)
from ctr_models.joints import JointMap

# ---------------------------------------------------------------------------------------------
# Fixtures shared with test_ik / test_rls / test_cli_fourier (imported from this module).

SEED_LENGTHS = (0.150, 0.150, 0.150 + 0.08639)
SEED_GROUPS = ((0, 1), (2,))


class ArcMechanics:
    """Torsionally rigid, piecewise-constant-curvature CTR (a stand-in for the mechanics model).

    Tubes: (EI, [(section length, curvature about material x... as (u_x, u_y))]) outermost
    first. Where tubes overlap, the curvature is the EI-weighted mean of the tubes'
    precurvatures rotated by their alpha; the backbone is a chain of circular arcs.
    Same call shape as ``MechanicsModel.solve_batch``.
    """

    def __init__(self, tubes=None):
        self.tubes = tubes or [
            (1.0, [(0.150, (4.348, 0.0))]),
            (1.0, [(0.150, (4.348, 0.0))]),
            (0.286, [(0.150, (0.0, 0.0)), (0.08639, (18.182, 0.0))]),
        ]
        self.calls = 0

    def _curvature_pieces(self, beta, alpha):
        """Breakpoints s >= 0 and the curvature (u_x, u_y) on each piece."""
        starts, pieces = [], []
        for i, (_, sections) in enumerate(self.tubes):
            s = beta[i]
            for length, k in sections:
                pieces.append((i, s, s + length, k))
                starts += [s, s + length]
        tip = max(end for _, _, end, _ in pieces)
        points = sorted({min(max(p, 0.0), tip) for p in starts} | {0.0})
        out = []
        for a, b in zip(points[:-1], points[1:], strict=False):
            if b - a <= 0:
                continue
            mid = 0.5 * (a + b)
            num = np.zeros(2)
            den = 0.0
            for i, s0, s1, k in pieces:
                if s0 <= mid < s1:
                    ei = self.tubes[i][0]
                    c, s = np.cos(alpha[i]), np.sin(alpha[i])
                    num += ei * np.array([c * k[0] - s * k[1], s * k[0] + c * k[1]])
                    den += ei
            if den > 0:
                out.append((b - a, num / den))
        return out

    def solve(self, beta, alpha):
        rot = np.eye(3)
        pos = np.zeros(3)
        for length, (ux, uy) in self._curvature_pieces(beta, alpha):
            kappa = np.hypot(ux, uy)
            if kappa < 1e-12:
                pos = pos + rot @ np.array([0.0, 0.0, length])
                continue
            axis = np.array([ux, uy, 0.0]) / kappa
            angle = kappa * length
            a_cross_e3 = np.array([axis[1], -axis[0], 0.0])
            local = (np.sin(angle) / kappa * np.array([0.0, 0.0, 1.0])
                     + (1 - np.cos(angle)) / kappa * a_cross_e3)
            pos = pos + rot @ local
            k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]],
                          [-axis[1], axis[0], 0]])
            rot = rot @ (np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k)
        return pos, rot

    def solve_batch(self, betas, alphas):
        self.calls += 1
        results = [self.solve(b, a) for b, a in zip(betas, alphas, strict=False)]
        return SimpleNamespace(tip_positions=np.array([r[0] for r in results]),
                               tip_rotations=np.array([r[1] for r in results]),
                               success=np.ones(len(results), dtype=bool))


def seed_joint_map(**limits):
    return JointMap(SEED_LENGTHS, SEED_GROUPS, limits or {'z': (-0.05, 0.05)})


def random_model(order=2, seed=1, joint_map=None):
    """A model with random coefficients whose direction rows dominate (well-defined direction)."""
    jm = joint_map or seed_joint_map()
    rng = np.random.default_rng(seed)
    c = 0.01 * rng.standard_normal((6, basis_size(order, jm.n_variables)))
    c[3:, 0] = (0.1, -0.2, 1.0)
    c[2, 0] = 0.2
    n_ext = jm.n_variables - jm.n_rotation_variables
    lam = [2 * np.pi] * jm.n_rotation_variables + [0.2] * n_ext
    return FourierModel(c, order, lam, jm)


def fitted_arc_model(grid=10, order=2, cache_dir=None, holdout=50):
    jm = seed_joint_map()
    result = fit_fourier_model(ArcMechanics(), jm, FitSettings(grid=grid, order=order,
                                                                holdout=holdout),
                               'arc-fixture', cache_dir=cache_dir)
    return result
