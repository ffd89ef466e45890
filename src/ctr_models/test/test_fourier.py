"""Tests of the Fourier kinematic model (seed 002, eqs 1-3) and its offline fit."""
from types import SimpleNamespace

import numpy as np
import pytest

from ctr_models.fourier import FourierModel, FourierModelError, basis_size, design_matrix
from ctr_models.fourier_fit import FitSettings, fit_fourier_model, grid_variables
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


class KnownSeriesMechanics:
    """Returns tip outputs that are an exact order-q series in the seed variables."""

    def __init__(self, joint_map, coefficients, order, wavelengths, fail_every=0):
        self.joint_map = joint_map
        self.coefficients = coefficients
        self.order = order
        self.omegas = 2 * np.pi / np.asarray(wavelengths)
        self.fail_every = fail_every
        self.calls = 0

    def solve_batch(self, betas, alphas):
        self.calls += 1
        jm = self.joint_map
        alphas = np.asarray(alphas)
        shift = np.asarray(betas) - jm.reference_beta
        v = np.column_stack([alphas[:, 1] - alphas[:, 0], alphas[:, 2] - alphas[:, 0],
                             shift[:, 2] - shift[:, 0]])
        y = design_matrix(v, self.order, self.omegas) @ self.coefficients.T
        rotations = np.zeros((len(v), 3, 3))
        rotations[:, :, 2] = y[:, 3:]
        success = np.ones(len(v), dtype=bool)
        if self.fail_every:
            success[::self.fail_every] = False
            y[::self.fail_every] = np.nan
        return SimpleNamespace(tip_positions=y[:, :3], tip_rotations=rotations, success=success)


def rz(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def test_basis_order_hand_values():
    from ctr_models.fourier import basis_1d
    h = basis_1d(np.array([0.3]), 2, 2.0)[0]
    np.testing.assert_allclose(h, [1, np.cos(0.6), np.sin(0.6), np.cos(1.2), np.sin(1.2)])
    assert basis_size(2, 3) == 125 and basis_size(3, 3) == 343


def test_design_matrix_is_the_kronecker_product():
    from ctr_models.fourier import basis_1d
    v = np.array([[0.4, -1.3, 0.02]])
    omegas = [1.0, 1.0, 2 * np.pi / 0.17]
    expected = np.kron(basis_1d(v[:, 0], 2, omegas[0])[0],
                       np.kron(basis_1d(v[:, 1], 2, omegas[1])[0],
                               basis_1d(v[:, 2], 2, omegas[2])[0]))
    np.testing.assert_allclose(design_matrix(v, 2, omegas)[0], expected, rtol=1e-14)


def test_numba_basis_matches_numpy_and_its_gradient():
    from ctr_models.fourier import tensor_basis_and_gradient
    order, omegas = 3, np.array([1.0, 1.0, 2 * np.pi / 0.17])
    v = np.array([0.4, -1.3, 0.02])
    h, dh = np.empty((3, 7)), np.empty((3, 7))
    phi, dphi = np.empty(343), np.empty((3, 343))
    tensor_basis_and_gradient(v, order, omegas, h, dh, phi, dphi)
    np.testing.assert_allclose(phi, design_matrix(v[None], order, omegas)[0], rtol=1e-13)
    for j in range(3):
        e = np.zeros(3)
        e[j] = 1e-6
        numeric = (design_matrix((v + e)[None], order, omegas)[0]
                   - design_matrix((v - e)[None], order, omegas)[0]) / 2e-6
        np.testing.assert_allclose(dphi[j], numeric, atol=1e-6 * np.abs(dphi[j]).max())


def test_fit_recovers_an_exact_series():
    jm = seed_joint_map()
    truth = random_model(order=2, seed=4, joint_map=jm)
    mech = KnownSeriesMechanics(jm, truth.coefficients, 2, truth.wavelengths)
    # the fit's extension wavelength (factor x travel) is set equal to the truth's, 0.2 m
    settings = FitSettings(grid=6, order=2, holdout=40, wavelength_factor=0.2 / 0.08639)
    result = fit_fourier_model(mech, jm, settings, 'known-series')
    assert result.success, result.message
    np.testing.assert_allclose(result.model.wavelengths, truth.wavelengths, rtol=1e-12)
    np.testing.assert_allclose(result.model.coefficients, truth.coefficients, atol=1e-11)
    assert result.holdout_errors.max_position_mm < 1e-8
    assert result.holdout_errors.max_direction_deg < 1e-6
    assert result.grid_points == 216 and result.failed_grid_points == 0


def test_failed_mechanics_points_are_left_out():
    jm = seed_joint_map()
    truth = random_model(order=1, seed=5, joint_map=jm)
    mech = KnownSeriesMechanics(jm, truth.coefficients, 1, truth.wavelengths, fail_every=7)
    settings = FitSettings(grid=5, order=1, holdout=20, wavelength_factor=0.2 / 0.08639)
    result = fit_fourier_model(mech, jm, settings, 'known-series-failing')
    assert result.success
    assert result.failed_grid_points == len(range(0, 125, 7))
    assert result.holdout_errors.failed_mechanics == len(range(0, 20, 7))
    np.testing.assert_allclose(result.model.coefficients, truth.coefficients, atol=1e-11)


def test_jacobian_matches_finite_differences():
    model = random_model(order=2, seed=6)
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = np.concatenate([rng.uniform(-3, 3, 3), [0.01, 0.05]])
        ev = model.evaluate_with_jacobian(q)
        for j in range(5):
            e = np.zeros(5)
            e[j] = 1e-6
            a, b = model.evaluate(q + e), model.evaluate(q - e)
            np.testing.assert_allclose(ev.jacobian_position[:, j],
                                       (a.position - b.position) / 2e-6, atol=1e-7)
            np.testing.assert_allclose(ev.jacobian_direction[:, j],
                                       (a.direction - b.direction) / 2e-6, atol=1e-6)
        assert np.linalg.norm(ev.direction) == pytest.approx(1.0)


def test_assembly_rotation_and_insertion_act_rigidly():
    model = random_model(order=2, seed=7)
    jm = model.joint_map
    v = np.array([0.7, -2.0, 0.03])
    local = model.local_outputs(v[None])[0]
    for theta, z in [(0.0, 0.0), (1.1, 0.02), (-2.5, -0.04)]:
        ev = model.evaluate(jm.coordinates_to_joints(np.concatenate([[theta, z], v])))
        np.testing.assert_allclose(ev.position, rz(theta) @ local[:3] + [0, 0, z], atol=1e-15)
        np.testing.assert_allclose(ev.direction,
                                   rz(theta) @ local[3:] / np.linalg.norm(local[3:]), atol=1e-15)


@pytest.mark.parametrize('suffix', ['.json', '.npz'])
def test_save_load_round_trip(tmp_path, suffix):
    model = random_model(order=2, seed=8)
    path = model.save(tmp_path / f'model{suffix}')
    again = FourierModel.load(path)
    np.testing.assert_array_equal(again.coefficients, model.coefficients)
    np.testing.assert_array_equal(again.wavelengths, model.wavelengths)
    assert again.joint_map == model.joint_map and again.order == 2
    q = [0.1, 0.2, 0.3, 0.01, 0.02]
    np.testing.assert_array_equal(again.evaluate(q).position, model.evaluate(q).position)


def test_message_fields_round_trip():
    model = random_model(order=2, seed=9)
    fields = model.to_message_fields()
    assert fields['coefficients_per_output'] == 125
    assert len(fields['coefficients']) == 6 * 125
    assert fields['variable_names'] == ['alpha_2', 'alpha_3', 'l_3']
    assert fields['output_names'] == ['x', 'y', 'z', 'dx', 'dy', 'dz']
    assert fields['wavelengths'][:2] == [2 * np.pi, 2 * np.pi]
    # row-major: row 1 (y) starts at index 125
    assert fields['coefficients'][125] == model.coefficients[1, 0]
    again = FourierModel.from_message_fields(fields, model.joint_map)
    np.testing.assert_array_equal(again.coefficients, model.coefficients)
    bad = dict(fields, coefficients=fields['coefficients'][:-1])
    with pytest.raises(FourierModelError, match='coefficients'):
        FourierModel.from_message_fields(bad, model.joint_map)


def test_dataset_cache_is_reused(tmp_path):
    jm = seed_joint_map()
    truth = random_model(order=1, seed=10, joint_map=jm)
    mech = KnownSeriesMechanics(jm, truth.coefficients, 1, truth.wavelengths)
    settings = FitSettings(grid=5, order=1, holdout=10, chunk=50)
    first = fit_fourier_model(mech, jm, settings, 'cache-test', cache_dir=tmp_path)
    calls = mech.calls
    assert calls == 3 + 1 and not first.dataset_from_cache   # 125 grid points in chunks of 50
    second = fit_fourier_model(mech, jm, settings, 'cache-test', cache_dir=tmp_path)
    assert mech.calls == calls and second.dataset_from_cache
    np.testing.assert_array_equal(first.model.coefficients, second.model.coefficients)
    # another grid, or another mechanics identity, is another dataset
    fit_fourier_model(mech, jm, FitSettings(grid=6, order=1, holdout=10), 'cache-test',
                      cache_dir=tmp_path)
    assert mech.calls > calls
    calls = mech.calls
    fit_fourier_model(mech, jm, settings, 'other-tubes', cache_dir=tmp_path)
    assert mech.calls > calls
    calls = mech.calls   # same lengths, another reference configuration: another dataset
    shifted = JointMap(SEED_LENGTHS, SEED_GROUPS, {'z': (-0.05, 0.05)},
                       reference_beta=[-0.01, -0.01, -0.09639])
    fit_fourier_model(mech, shifted, settings, 'cache-test', cache_dir=tmp_path)
    assert mech.calls > calls


def test_arc_model_fidelity_improves_with_order():
    q2 = fitted_arc_model(grid=10, order=2, holdout=100)
    q3 = fitted_arc_model(grid=10, order=3, holdout=100)
    # piecewise-circular backbone: smooth in the variables, so the truncation error drops fast
    assert q2.holdout_errors.max_position_mm < 1.0
    assert q3.holdout_errors.rms_position_mm < 0.5 * q2.holdout_errors.rms_position_mm
    assert q3.holdout_errors.max_direction_deg < q2.holdout_errors.max_direction_deg


def test_grid_layout():
    jm = seed_joint_map()
    grid = grid_variables(jm, 4)
    assert grid.shape == (64, 3)
    np.testing.assert_allclose(np.unique(grid[:, 0]), [0, np.pi / 2, np.pi, 3 * np.pi / 2])
    np.testing.assert_allclose(np.unique(grid[:, 2]), np.linspace(0, 0.08639, 4))
    assert np.all(grid[:16, 0] == 0)   # first variable slowest


def test_bad_inputs_name_the_field(tmp_path):
    jm = seed_joint_map()
    with pytest.raises(FourierModelError) as info:
        FourierModel(np.zeros((6, 124)), 2, [6.28, 6.28, 0.2], jm)
    assert info.value.field == 'coefficients'
    with pytest.raises(FourierModelError) as info:
        FourierModel(np.zeros((6, 125)), 2, [6.28, 0.2], jm)
    assert info.value.field == 'wavelengths'
    with pytest.raises(FourierModelError) as info:
        FitSettings(grid=4, order=2)
    assert info.value.field == 'grid'
    unbounded = JointMap(SEED_LENGTHS, SEED_GROUPS, {'l_3': (0.0, np.inf)})
    with pytest.raises(FourierModelError) as info:
        fit_fourier_model(ArcMechanics(), unbounded, FitSettings(grid=5, order=1), 'x')
    assert info.value.field == 'limits.l_3'
    bad_file = tmp_path / 'broken.json'
    bad_file.write_text('{"format": 1, "order": 2')
    with pytest.raises(FourierModelError, match='broken.json'):
        FourierModel.load(bad_file)
    missing = tmp_path / 'missing.json'
    missing.write_text('{"format": 1, "order": 2}')
    with pytest.raises(FourierModelError, match='wavelengths'):
        FourierModel.load(missing)
    model = random_model()
    with pytest.raises(FourierModelError, match='joints'):
        model.evaluate([0.0, 0.0, 0.0])


@pytest.mark.slow
def test_fit_against_the_mechanics_model_is_consistent():
    """Whole chain on the seed tube set: joint map -> mechanics -> fit -> rigid composition."""
    from pathlib import Path

    from ctr_models.fourier_fit import fit_from_tubeset
    from ctr_models.joints import seed002_joint_map
    from ctr_models.mechanics import MechanicsModel
    from ctr_models.tubeset import load_tubeset
    tubeset = load_tubeset(Path(__file__).resolve().parents[3]
                           / 'config/tubesets/seed002_three_tube.yaml')
    jm = seed002_joint_map(tubeset)
    result = fit_from_tubeset(tubeset, jm, FitSettings(grid=6, order=2, holdout=20))
    assert result.success, result.message
    assert result.grid_points == 216
    model = result.model
    mechanics = MechanicsModel(tubeset)
    grid = grid_variables(jm, 6)
    fit_residual = np.linalg.norm(
        model.local_outputs(grid)[:, :3] - _mechanics_tips(mechanics, jm, grid), axis=1)
    checked = 0
    for index in (7, 100, 171, 200):
        theta, z = 0.8, 0.03
        joints = jm.coordinates_to_joints(np.concatenate([[theta, z], grid[index]]))
        beta, alpha, z_out = jm.to_mechanics(joints)
        solved = mechanics.solve(beta, alpha)
        if not solved.success:
            continue
        expected = solved.tip_position + [0.0, 0.0, z_out]
        error = np.linalg.norm(model.evaluate(joints).position - expected)
        # a rigid motion leaves the fit residual unchanged
        assert error == pytest.approx(fit_residual[index], abs=1e-9)
        checked += 1
    assert checked >= 2


def _mechanics_tips(mechanics, jm, variables):
    betas, alphas = jm.variables_to_mechanics_batch(variables)
    return mechanics.solve_batch(betas, alphas).tip_positions
