"""Tests of the torsionally compliant mechanics model against closed forms and identities."""
from pathlib import Path
import re

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm
from scipy.optimize import fsolve

from ctr_models.mechanics import MechanicsError, MechanicsModel, MechanicsResult
from ctr_models.tubeset import Section, Tube, TubeSet, load_tubeset

# the first, bistable seed-002 tube set (transmissions 100/150/200 mm; see the file): the
# snapping, continuation and branch tests need several equilibria
SEED002 = Path(__file__).resolve().parent / 'data' / 'seed002_bistable_three_tube.yaml'
# Nominal seed-002 configuration (see the YAML comments): curved parts of tubes 1-2 start at
# s = 0, tube 3 extended L_3 = 50 mm beyond them.
SEED002_BETA = np.array([-0.100, -0.150, 0.050 - 0.28639])


def rot_z(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def hat(u):
    return np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])


def constant_curvature_chain(rotation0, pieces):
    """Closed form of R' = R u^, p' = R e3 for piecewise-constant u: exp of the 4x4 twist."""
    g = np.eye(4)
    g[:3, :3] = rotation0
    for length, u in pieces:
        twist = np.zeros((4, 4))
        twist[:3, :3] = hat(u)
        twist[2, 3] = 1.0
        g = g @ expm(length * twist)
    return g[:3, 3], g[:3, :3]


def tube(name, ei, gj, sections, od=None, idia=None):
    return Tube(name=name, bending_stiffness=ei, torsional_stiffness=gj,
                sections=tuple(Section(length, tuple(curv)) for length, curv in sections),
                outer_diameter=od, inner_diameter=idia)


@pytest.fixture(scope='module')
def seed002():
    return MechanicsModel(load_tubeset(SEED002))


# ---------------------------------------------------------------------------------------------
# Closed forms

def test_single_tube_is_exact_piecewise_circular_arc():
    # Two curved sections in different directions: a single tube has u = u* (eq 5) and no
    # torsion (eq 6 right side vanishes), so the backbone is the product of two arcs.
    sections = [(0.10, (0.0, 0.0)), (0.06, (0.0, 12.0)), (0.05, (-8.0, 5.0))]
    tubes = TubeSet('one', (tube('t', 0.02, 0.015, sections),))
    model = MechanicsModel(tubes, step=5e-4)
    alpha = 0.7
    result = model.solve([-0.10], [alpha])
    assert result.success, result.message
    assert np.allclose(result.base_torques, 0.0, atol=1e-14)
    assert np.allclose(result.torsion[0], 0.0, atol=1e-12)
    expected_p, expected_r = constant_curvature_chain(
        rot_z(alpha), [(0.06, (0.0, 12.0, 0.0)), (0.05, (-8.0, 5.0, 0.0))])
    # RK4 global error at h = 0.5 mm and |u| <= 12/m is about L (h|u|)^4 |u| / 100 ~ 1e-10 m.
    assert np.allclose(result.tip_position, expected_p, atol=1e-9)
    assert np.allclose(result.tip_rotation, expected_r, atol=1e-9)
    # Every sample of the first arc lies on the circle of radius 1/12 in the rotated plane.
    first = result.s <= 0.06 + 1e-12
    local = (rot_z(alpha).T @ result.positions[first].T).T
    s = result.s[first]
    assert np.allclose(local[:, 0], (1 - np.cos(12 * s)) / 12, atol=1e-9)
    assert np.allclose(local[:, 1], 0.0, atol=1e-12)
    assert np.allclose(local[:, 2], np.sin(12 * s) / 12, atol=1e-9)


def test_two_identical_curved_tubes_half_a_turn_apart_are_straight():
    sections_outer = [(0.10, (0.0, 0.0)), (0.12, (0.0, 10.0))]
    sections_inner = [(0.20, (0.0, 0.0)), (0.12, (0.0, 10.0))]
    tubes = TubeSet('pair', (tube('outer', 0.03, 0.02, sections_outer),
                             tube('inner', 0.03, 0.02, sections_inner)))
    result = MechanicsModel(tubes).solve([-0.10, -0.20], [0.4, 0.4 + np.pi])
    assert result.success, result.message
    assert np.allclose(result.tip_position, [0.0, 0.0, 0.12], atol=1e-12)
    assert np.allclose(result.positions[:, :2], 0.0, atol=1e-12)
    assert np.allclose(result.tip_rotation[:, 2], [0.0, 0.0, 1.0], atol=1e-12)
    assert np.allclose(result.base_torques, 0.0, atol=1e-14)


def test_very_large_torsional_stiffness_approaches_torsionally_rigid_closed_form():
    def build(gj_scale):
        return TubeSet('rigid', (
            tube('t1', 0.05, 0.035 * gj_scale, [(0.10, (0, 0)), (0.10, (0.0, 5.0))]),
            tube('t2', 0.04, 0.030 * gj_scale, [(0.15, (0, 0)), (0.12, (3.0, 6.0))]),
            tube('t3', 0.01, 0.008 * gj_scale, [(0.25, (0, 0)), (0.09, (0.0, 15.0))])))

    beta = np.array([-0.10, -0.15, -0.22])
    alpha = np.array([0.3, 2.0, -1.1])
    # Torsionally rigid: psi_i = alpha_i everywhere; in tube 1's frame (R(0) = Rz(alpha_1))
    # the curvature on each interval is eq (5) with the actuator angles.
    kb = np.array([0.05, 0.04, 0.01])
    pre = [np.array([0.0, 5.0]), np.array([3.0, 6.0]), np.array([0.0, 15.0])]

    def mean_curvature(tubes_present, with_pre):
        total = sum(kb[i] for i in tubes_present)
        u = sum(kb[i] * rot_z(alpha[i] - alpha[0])[:2, :2] @ (pre[i] * with_pre[i])
                for i in tubes_present) / total
        return np.array([u[0], u[1], 0.0])

    # Breakpoints: tube 1 curved on [0, 0.10]; tube 2 straight on [0, 0.0], curved [0, 0.12];
    # tube 3 straight until 0.03, curved on [0.03, 0.12].
    pieces = [(0.03, mean_curvature([0, 1, 2], [True, True, False])),
              (0.07, mean_curvature([0, 1, 2], [True, True, True])),
              (0.02, mean_curvature([1, 2], [False, True, True]))]
    expected, _ = constant_curvature_chain(rot_z(alpha[0]), pieces)
    errors = {}
    for scale in (1e3, 1e5):
        result = MechanicsModel(build(scale), step=5e-4).solve(beta, alpha)
        assert result.success, result.message
        errors[scale] = np.linalg.norm(result.tip_position - expected)
    # The torsional deformation, hence the departure from the rigid model, falls as 1/GJ.
    assert errors[1e5] < 2e-6
    assert 50 < errors[1e3] / errors[1e5] < 200


def test_small_tip_force_on_straight_tube_matches_euler_bernoulli_cantilever():
    ei, length = 0.02, 0.12
    tubes = TubeSet('straight', (tube('t', ei, 0.015, [(0.05, (0, 0)), (length, (0, 0))]),))
    model = MechanicsModel(tubes)
    force = 1e-4 * 3 * ei / length ** 2        # tip deflection 1e-4 L: nonlinearity ~1e-8
    result = model.solve([-0.05], [0.0], tip_force=[force, 0.0, 0.0])
    assert result.success, result.message
    deflection = force * length ** 3 / (3 * ei)
    slope = force * length ** 2 / (2 * ei)
    assert result.tip_position[0] == pytest.approx(deflection, rel=1e-6)
    assert result.tip_position[1] == pytest.approx(0.0, abs=1e-15)
    assert result.tip_rotation[0, 2] == pytest.approx(np.sin(slope), rel=1e-6)


def test_tip_moment_bends_straight_tube_into_exact_arc_and_twists_it():
    ei, gj, length, trans = 0.02, 0.015, 0.10, 0.06
    tubes = TubeSet('straight', (tube('t', ei, gj, [(trans, (0, 0)), (length, (0, 0))]),))
    model = MechanicsModel(tubes)
    # A moment about the global y axis stays normal to the bending plane: exact arc M/EI.
    moment_y = 0.004
    result = model.solve([-trans], [0.0], tip_moment=[0.0, moment_y, 0.0])
    assert result.success, result.message
    kappa = moment_y / ei
    expected = [(1 - np.cos(kappa * length)) / kappa, 0.0, np.sin(kappa * length) / kappa]
    assert np.allclose(result.tip_position, expected, atol=1e-10)
    # A moment about z: uniform torsion M/GJ through transmission and robot, base reads M.
    moment_z = 0.002
    twisted = model.solve([-trans], [0.3], tip_moment=[0.0, 0.0, moment_z])
    assert twisted.success, twisted.message
    assert twisted.base_torques[0] == pytest.approx(moment_z, rel=1e-9)
    assert twisted.twist[0, -1] == pytest.approx(0.3 + moment_z / gj * (trans + length),
                                                 rel=1e-9)


def test_tip_compliance_is_symmetric_for_curved_three_tube_robot(seed002):
    # Maxwell-Betti: for a conservative elastic structure under dead tip loads, the tip
    # compliance dp/dF is symmetric. A sign or frame error in the load terms breaks this.
    alpha = np.array([0.0, 1.0, 2.5])
    base = seed002.solve(SEED002_BETA, alpha)
    eps = 1e-3
    compliance = np.empty((3, 3))
    for j in range(3):
        force = np.zeros(3)
        force[j] = eps
        plus = seed002.solve(SEED002_BETA, alpha, tip_force=force, warm_start=base)
        minus = seed002.solve(SEED002_BETA, alpha, tip_force=-force, warm_start=base)
        assert plus.success and minus.success
        compliance[:, j] = (plus.tip_position - minus.tip_position) / (2 * eps)
    scale = np.abs(compliance).max()
    assert scale > 1e-3                      # m/N: the robot does deflect
    assert np.allclose(compliance, compliance.T, atol=1e-5 * scale)


# ---------------------------------------------------------------------------------------------
# Identities and an independent implementation

def test_rotating_every_alpha_rotates_the_tip_about_z(seed002):
    alpha = np.array([0.2, 1.3, -2.0])
    first = seed002.solve(SEED002_BETA, alpha)
    delta = 0.9
    turned = seed002.solve(SEED002_BETA, alpha + delta)
    assert first.success and turned.success
    assert np.allclose(turned.tip_position, rot_z(delta) @ first.tip_position, atol=1e-12)
    assert np.allclose(turned.tip_rotation, rot_z(delta) @ first.tip_rotation, atol=1e-12)
    assert np.allclose(turned.base_torques, first.base_torques, atol=1e-14)


def test_unloaded_torques_balance_and_transmission_twists(seed002):
    alpha = np.array([0.0, 2.0, 0.5])
    result = seed002.solve(SEED002_BETA, alpha)
    assert result.success, result.message
    gj = seed002.tubeset.torsional_stiffnesses()
    assert np.allclose(result.base_torques, gj * result.shooting_variables)
    assert abs(result.base_torques.sum()) < 1e-14
    assert abs(result.base_torques[0]) > 1e-3        # the tubes do twist here
    # psi_i(0) = alpha_i - beta_i u_iz(0): the straight transmission's twist.
    assert np.allclose(result.twist[:, 0], alpha - SEED002_BETA * result.shooting_variables)
    assert np.allclose(result.rotations[0], rot_z(result.twist[0, 0]))
    # u_iz = 0 at every distal end, NaN after it.
    for i, end in enumerate(result.tube_ends):
        inside = result.s <= end + 1e-12
        assert abs(result.torsion[i, inside][-1]) < 1e-9
        assert np.all(np.isnan(result.torsion[i, ~inside]))
    assert result.s[0] == 0.0 and result.s[-1] == pytest.approx(result.tube_ends.max())


def reference_two_tube_tip(ei, gj, sections, beta, alpha):
    """Independent scipy implementation (Rucker-style: tube 1 frame, relative angle theta)."""
    tube_end = [beta[i] + sum(length for length, _ in sections[i]) for i in range(2)]

    def precurvature(i, s):
        start = beta[i]
        for length, curv in sections[i]:
            if s < start + length:
                return np.array(curv, float)
            start += length
        return None

    breaks = sorted({0.0, *[b for i in range(2) for b in np.cumsum(
        [length for length, _ in sections[i]]) + beta[i] if b > 0]})

    def rhs(s, y):
        # s: the middle of the current interval (tubes and sections are constant on it)
        u1z, u2z, theta = y[0], y[1], y[2]
        rot = y[6:15].reshape(3, 3)
        present = [i for i in range(2) if s < tube_end[i]]
        pre = {i: precurvature(i, s) for i in present}
        rz = rot_z(theta)[:2, :2]
        terms = {0: pre.get(0), 1: rz @ pre[1] if 1 in pre else None}
        total = sum(ei[i] for i in present)
        bend = sum(ei[i] * terms[i] for i in present) / total
        du = [0.0, 0.0]
        if 0 in present:
            du[0] = ei[0] / gj[0] * (bend[0] * pre[0][1] - bend[1] * pre[0][0])
        if 1 in present:
            local = rz.T @ bend
            du[1] = ei[1] / gj[1] * (local[0] * pre[1][1] - local[1] * pre[1][0])
        twist = u1z if 0 in present else 0.0
        u = np.array([bend[0], bend[1], twist])
        return np.concatenate([du, [u2z - u1z], rot[:, 2], (rot @ hat(u)).ravel()])

    def shoot(x):
        psi0 = alpha - beta * x
        y = np.concatenate([x, [psi0[1] - psi0[0]], np.zeros(3), rot_z(psi0[0]).ravel()])
        for a, b in zip(breaks[:-1], breaks[1:], strict=True):
            mid = 0.5 * (a + b)
            y = solve_ivp(lambda s, state, mid=mid: rhs(mid, state), (a, b), y, rtol=1e-12,
                          atol=1e-13, method='DOP853').y[:, -1]
        return y

    def residual(x):
        # Once a tube has ended its u_z no longer changes, so the final state holds u_iz(end).
        return shoot(x)[0:2]

    x = fsolve(residual, np.zeros(2), xtol=1e-13)
    return shoot(x)[3:6], x


def test_matches_independent_scipy_implementation_for_two_tubes():
    sections = [[(0.08, (0.0, 0.0)), (0.10, (0.0, 9.0))],
                [(0.15, (0.0, 0.0)), (0.05, (0.0, 0.0)), (0.09, (4.0, 11.0))]]
    ei, gj = np.array([0.04, 0.02]), np.array([0.03, 0.015])
    beta, alpha = np.array([-0.08, -0.15]), np.array([0.1, 2.4])
    tubes = TubeSet('pair', tuple(tube(f't{i}', ei[i], gj[i], sections[i]) for i in range(2)))
    result = MechanicsModel(tubes, step=5e-4).solve(beta, alpha)
    assert result.success, result.message
    expected_tip, expected_x = reference_two_tube_tip(ei, gj, sections, beta, alpha)
    assert abs(expected_x[0]) > 0.5                       # 1/m: a strongly twisted case
    assert np.allclose(result.shooting_variables, expected_x, atol=1e-8)
    assert np.allclose(result.tip_position, expected_tip, atol=1e-9)


def test_halving_the_step_changes_tip_less_than_ten_nanometres(seed002):
    alpha = np.array([0.0, 2.2, -1.0])
    tips = []
    for step in (4e-3, 2e-3, 1e-3):
        model = MechanicsModel(seed002.tubeset, step=step)
        result = model.solve(SEED002_BETA, alpha)
        assert result.success, result.message
        tips.append(result.tip_position)
    coarse = np.linalg.norm(tips[0] - tips[1])
    fine = np.linalg.norm(tips[1] - tips[2])
    # Stated tolerance: 10 nm from 2 mm to 1 mm steps (measured about 0.7 nm here).
    assert fine < 1e-8
    assert coarse / fine > 10               # fourth-order RK4: about 16


def test_warm_start_gives_the_cold_start_answer(seed002):
    alpha = np.array([0.0, 1.0, 0.5])
    start = seed002.solve(SEED002_BETA, alpha)
    moved_beta = SEED002_BETA + np.array([0.0, 0.0, -0.004])
    moved_alpha = alpha + np.array([0.0, 0.05, -0.03])
    warm = seed002.solve(moved_beta, moved_alpha, warm_start=start)
    warm_vector = seed002.solve(moved_beta, moved_alpha, warm_start=start.shooting_variables)
    cold = seed002.solve(moved_beta, moved_alpha)
    for result in (warm, warm_vector, cold):
        assert result.success, result.message
        assert result.residual <= seed002.tol
    assert warm.nfev < cold.nfev
    assert np.allclose(warm.tip_position, cold.tip_position, atol=1e-11)
    assert np.allclose(warm_vector.tip_position, cold.tip_position, atol=1e-11)
    assert np.allclose(warm.shooting_variables, cold.shooting_variables, atol=1e-9)


def test_warm_start_leaves_the_previous_result_unchanged(seed002):
    # The solve hands the previous result's arrays to the kernels without copying them
    # (speed); the kernels must only read them.
    start = seed002.solve(SEED002_BETA, np.array([0.0, 1.0, 0.5]))
    shooting = start.shooting_variables.copy()
    jacobian = start.jacobian.copy()
    tip = start.tip_position.copy()
    warm = seed002.solve(SEED002_BETA, np.array([0.0, 1.1, 0.4]), warm_start=start)
    assert warm.success
    assert np.array_equal(start.shooting_variables, shooting)
    assert np.array_equal(start.jacobian, jacobian)
    assert np.array_equal(start.tip_position, tip)
    assert warm.shooting_variables is not start.shooting_variables


@pytest.mark.parametrize('warm_start, text', [
    ([0.1, float('nan'), 0.2], 'warm_start: shooting variables must be finite'),
    ([0.1, 0.2], 'warm_start: expected 3 or 5 shooting variables, got 2'),
])
def test_invalid_warm_start_is_refused(seed002, warm_start, text):
    with pytest.raises(MechanicsError, match='^' + re.escape(text)):
        seed002.solve(SEED002_BETA, np.zeros(3), warm_start=warm_start)


def test_batch_matches_single_solves(seed002):
    rng = np.random.default_rng(3)
    alphas = np.column_stack([np.zeros(5), rng.uniform(-np.pi, np.pi, (5, 2))])
    betas = np.tile(SEED002_BETA, (5, 1))
    betas[:, 2] += rng.uniform(-0.05, 0.03, 5)
    batch = seed002.solve_batch(betas, alphas)
    assert batch.success.all()
    for k in range(5):
        single = seed002.solve(betas[k], alphas[k])
        assert np.allclose(batch.tip_positions[k], single.tip_position, atol=1e-12)
        assert np.allclose(batch.tip_rotations[k], single.tip_rotation, atol=1e-12)


def test_snapping_configuration_converges_through_continuation(seed002):
    # A point of the 40^3 seed-002 grid (tube 3 nearly retracted, tubes 1-2 nearly
    # anti-aligned) where Newton from zero and the precurvature continuation both fail; the
    # rotation-path continuation finds an equilibrium.
    beta = np.array([-0.100, -0.150, -0.28639 + 0.08639 / 39])
    alpha = np.array([0.0, -np.pi + 3 * np.pi / 20, -np.pi + 29 * np.pi / 20])
    result = seed002.solve(beta, alpha)
    assert result.success, result.message
    assert result.residual <= seed002.tol
    assert result.nfev > 100                   # it did need the fallback paths
    for i, end in enumerate(result.tube_ends):
        assert abs(result.torsion[i, result.s <= end + 1e-12][-1]) < 1e-9
    assert abs(result.base_torques.sum()) < 1e-12


def test_bistable_configuration_has_two_equilibria_and_warm_starts_keep_their_branch(seed002):
    # Past the bifurcation (see docs/ctr_models_mechanics.md) two equilibria coexist; starting
    # near each one, the solver converges to it (as a moving robot stays on its branch).
    beta = np.array([-0.100, -0.150, -0.28639])
    alpha = np.array([0.0, -np.pi + 5 * np.pi / 20, -np.pi + 31 * np.pi / 20])
    first = seed002.solve(beta, alpha, warm_start=[-1.4, 2.7, -4.6])
    second = seed002.solve(beta, alpha, warm_start=[-2.2, 0.9, 4.5])
    for result in (first, second):
        assert result.success and result.residual <= seed002.tol
        assert abs(result.base_torques.sum()) < 1e-12
    assert np.abs(first.shooting_variables - second.shooting_variables).max() > 1.0
    assert np.linalg.norm(first.tip_position - second.tip_position) > 1e-3


# ---------------------------------------------------------------------------------------------
# Invalid input and failures

@pytest.mark.parametrize('beta, alpha, field', [
    ([-0.1, 0.01, -0.2], [0, 0, 0], 'beta[1]'),
    ([-0.1, -0.15], [0, 0, 0], 'beta'),
    ([-0.1, -0.15, -0.2], [0, float('nan'), 0], 'alpha[1]'),
    ([-0.1, -0.15, -0.2], 'abc', 'alpha'),
    ([-0.3, -0.4, -0.5], [0, 0, 0], 'beta'),          # no tube reaches past s = 0
])
def test_invalid_configuration_names_the_field(seed002, beta, alpha, field):
    with pytest.raises(MechanicsError, match='^' + re.escape(field)):
        seed002.solve(beta, alpha)


def test_invalid_batch_names_row_and_column(seed002):
    betas = np.tile(SEED002_BETA, (4, 1))
    alphas = np.zeros((4, 3))
    betas[2, 1] = 0.01
    with pytest.raises(MechanicsError, match=re.escape('betas[2, 1]: must be <= 0')):
        seed002.solve_batch(betas, alphas)
    with pytest.raises(MechanicsError, match='^alphas: expected shape'):
        seed002.solve_batch(betas, alphas[:, :2])
    with pytest.raises(MechanicsError, match='^warm_chain'):
        seed002.solve_batch(np.tile(SEED002_BETA, (4, 1)), alphas, warm_chain=-1)


def test_warm_chained_batch_matches_cold_batch_where_the_solution_is_unique(seed002):
    # Tube 3 far out: its curved part is outside tubes 1-2, no bistability there.
    ext = np.linspace(0.06, 0.086, 6)
    betas = np.tile(SEED002_BETA, (6, 1))
    betas[:, 2] = ext - 0.28639
    alphas = np.tile([0.0, 1.1, -0.4], (6, 1))
    cold = seed002.solve_batch(betas, alphas)
    warm = seed002.solve_batch(betas, alphas, warm_chain=6)
    assert cold.success.all() and warm.success.all()
    assert np.allclose(warm.tip_positions, cold.tip_positions, atol=1e-11)
    assert warm.nit[1:].sum() < cold.nit[1:].sum()


def test_invalid_loads_and_settings_name_the_field(seed002):
    with pytest.raises(MechanicsError, match='^tip_force'):
        seed002.solve(SEED002_BETA, [0, 0, 0], tip_force=[1.0, 2.0])
    with pytest.raises(MechanicsError, match=r'^tip_moment\[2\]'):
        seed002.solve(SEED002_BETA, [0, 0, 0], tip_moment=[0, 0, float('inf')])
    with pytest.raises(MechanicsError, match='^warm_start'):
        seed002.solve(SEED002_BETA, [0, 0, 0], warm_start=[1.0])
    with pytest.raises(MechanicsError, match='^step'):
        MechanicsModel(seed002.tubeset, step=0.0)
    with pytest.raises(MechanicsError, match='^max_iterations'):
        MechanicsModel(seed002.tubeset, max_iterations=0)


def test_non_convergence_is_reported_not_raised(seed002):
    model = MechanicsModel(seed002.tubeset, max_iterations=1)
    result = model.solve(SEED002_BETA, [0.0, 3.0, -3.0])
    assert isinstance(result, MechanicsResult)
    assert not result.success
    assert 'maximum number of Newton iterations' in result.message
    assert result.residual > model.tol
