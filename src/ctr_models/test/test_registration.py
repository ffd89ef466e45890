"""Tests of the circle-fit (seed 002) and point-set (Kabsch/Umeyama) registrations."""
import numpy as np
import pytest

from ctr_models.registration import (
    RegistrationInputError,
    fit_circle_3d,
    register_by_rotation_circle,
    rigid_registration,
)


def random_rotation(rng):
    q = rng.standard_normal(4)
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def rotation_angle(a, b):
    return np.arccos(np.clip((np.trace(a.T @ b) - 1) / 2, -1, 1))


RADIUS, D = 0.040, 0.150


def circle_samples(rng, angles, noise=0.0):
    """Tip positions of seed 002 Fig. 2b: (r cos t, r sin t, d) in the robot frame."""
    rotation, translation = random_rotation(rng), rng.uniform(-0.3, 0.3, 3)
    robot = np.column_stack([RADIUS * np.cos(angles), RADIUS * np.sin(angles),
                             np.full_like(angles, D)])
    tracker = robot @ rotation.T + translation + noise * rng.standard_normal(robot.shape)
    return robot, tracker, rotation, translation


@pytest.mark.parametrize('span', [2 * np.pi, np.radians(120)])
def test_circle_registration_is_exact_without_noise(span):
    rng = np.random.default_rng(1)
    angles = np.linspace(0, span, 25, endpoint=span < 2 * np.pi) - 0.3
    robot, tracker, rotation, translation = circle_samples(rng, angles)
    result = register_by_rotation_circle(tracker, D, rotation_angles=angles)
    assert result.success, result.message
    np.testing.assert_allclose(result.rotation, rotation, atol=1e-10)
    np.testing.assert_allclose(result.translation, translation, atol=1e-10)
    assert result.circle.radius == pytest.approx(RADIUS, abs=1e-12)
    np.testing.assert_allclose(result.to_robot(tracker), robot, atol=1e-10)


def test_circle_registration_with_tracker_noise():
    rng = np.random.default_rng(2)
    angles = np.radians(np.arange(0, 360, 10.0))
    noise = 0.1e-3   # 0.1 mm per axis, EM-tracker-like
    errors_r, errors_t = [], []
    for _ in range(20):
        _, tracker, rotation, translation = circle_samples(rng, angles, noise)
        result = register_by_rotation_circle(tracker, D, rotation_angles=angles)
        assert result.success
        errors_r.append(rotation_angle(result.rotation, rotation))
        errors_t.append(np.linalg.norm(result.translation - translation))
        assert result.circle.rms_radial == pytest.approx(noise, rel=0.5)
    # normal error ~ noise / (r sqrt(N / 2)) ~ 6e-4 rad; the origin is d away: ~0.1 mm
    assert np.median(errors_r) < 1.5e-3 and max(errors_r) < 5e-3
    assert np.median(errors_t) < 0.25e-3 and max(errors_t) < 1e-3


def test_rotation_sense_fixes_the_z_axis():
    rng = np.random.default_rng(3)
    angles = np.linspace(0, 2 * np.pi, 30, endpoint=False)
    _, tracker, rotation, translation = circle_samples(rng, angles)
    reversed_order = register_by_rotation_circle(tracker[::-1], D,
                                                 rotation_angles=angles[::-1])
    np.testing.assert_allclose(reversed_order.rotation, rotation, atol=1e-10)
    # the same points with the opposite commanded sense are the mirror set-up: z flips
    flipped = register_by_rotation_circle(tracker, D, rotation_angles=-angles)
    np.testing.assert_allclose(flipped.rotation[:, 2], -rotation[:, 2], atol=1e-10)
    assert np.linalg.det(flipped.rotation) == pytest.approx(1.0)


def test_axis_hint_and_first_sample_as_zero():
    rng = np.random.default_rng(4)
    angles = np.linspace(0, 1.5 * np.pi, 20)
    _, tracker, rotation, translation = circle_samples(rng, angles)
    hint = rotation[:, 2] + 0.3 * rng.standard_normal(3)   # a rough guess of robot z
    result = register_by_rotation_circle(tracker, D, axis_hint=hint)
    assert result.success and np.isnan(result.rms_angle)
    np.testing.assert_allclose(result.rotation, rotation, atol=1e-10)
    np.testing.assert_allclose(result.translation, translation, atol=1e-10)


def test_short_arc_is_reported_not_trusted():
    rng = np.random.default_rng(5)
    angles = np.radians(np.linspace(0, 30, 10))
    _, tracker, _, _ = circle_samples(rng, angles)
    result = register_by_rotation_circle(tracker, D, rotation_angles=angles)
    assert not result.success and 'span' in result.message


def test_circle_fit_geometry():
    rng = np.random.default_rng(6)
    angles = rng.uniform(0, 2 * np.pi, 50)
    _, tracker, rotation, translation = circle_samples(rng, angles)
    circle = fit_circle_3d(tracker)
    np.testing.assert_allclose(circle.center, rotation @ [0, 0, D] + translation, atol=1e-12)
    assert abs(circle.normal @ rotation[:, 2]) == pytest.approx(1.0)
    assert circle.rms_out_of_plane < 1e-12 and circle.rms_radial < 1e-12


def test_circle_registration_bad_input():
    with pytest.raises(RegistrationInputError) as info:
        register_by_rotation_circle(np.zeros((5, 2)), D, rotation_angles=np.zeros(5))
    assert info.value.field == 'points_tracker'
    points = np.random.default_rng(7).standard_normal((6, 3))
    with pytest.raises(RegistrationInputError) as info:
        register_by_rotation_circle(points, D)
    assert info.value.field == 'rotation_angles'
    with pytest.raises(RegistrationInputError) as info:
        register_by_rotation_circle(points, D, rotation_angles=np.zeros(4))
    assert info.value.field == 'rotation_angles'
    with pytest.raises(RegistrationInputError) as info:
        register_by_rotation_circle(points, np.nan, rotation_angles=np.zeros(6))
    assert info.value.field == 'offset_d'


def test_rigid_registration_exact_and_proper():
    rng = np.random.default_rng(8)
    source = rng.uniform(-0.1, 0.1, (12, 3))
    source[:, 2] = 0.0   # planar points: a naive SVD solution can return a reflection
    rotation, translation = random_rotation(rng), rng.uniform(-1, 1, 3)
    target = source @ rotation.T + translation
    result = rigid_registration(source, target)
    assert result.success
    np.testing.assert_allclose(result.rotation, rotation, atol=1e-12)
    np.testing.assert_allclose(result.translation, translation, atol=1e-12)
    assert np.linalg.det(result.rotation) == pytest.approx(1.0)
    assert result.scale == 1.0 and result.rms_error < 1e-12
    np.testing.assert_allclose(result.apply(source), target, atol=1e-12)


def test_similarity_registration_recovers_scale():
    rng = np.random.default_rng(9)
    source = rng.standard_normal((20, 3))
    rotation, translation = random_rotation(rng), rng.standard_normal(3)
    target = 1.7 * source @ rotation.T + translation
    result = rigid_registration(source, target, with_scale=True)
    assert result.scale == pytest.approx(1.7, rel=1e-12)
    np.testing.assert_allclose(result.rotation, rotation, atol=1e-12)


def test_rigid_registration_with_noise_and_weights():
    rng = np.random.default_rng(10)
    source = rng.uniform(-0.05, 0.05, (200, 3))
    rotation, translation = random_rotation(rng), rng.uniform(-0.2, 0.2, 3)
    noise = 0.2e-3
    target = source @ rotation.T + translation + noise * rng.standard_normal(source.shape)
    target[0] += 0.05   # one gross outlier, weighted out
    weights = np.ones(200)
    weights[0] = 0.0
    result = rigid_registration(source, target, weights=weights)
    assert rotation_angle(result.rotation, rotation) < 3e-3
    assert np.linalg.norm(result.translation - translation) < 1e-4
    unweighted = rigid_registration(source, target)
    assert (np.linalg.norm(unweighted.translation - translation)
            > np.linalg.norm(result.translation - translation))


def test_rigid_registration_degenerate_and_bad_input():
    line = np.outer(np.linspace(0, 1, 5), [1.0, 2.0, 3.0])
    result = rigid_registration(line, line + 1.0)
    assert not result.success and 'collinear' in result.message
    with pytest.raises(RegistrationInputError) as info:
        rigid_registration(np.zeros((4, 3)), np.zeros((5, 3)))
    assert info.value.field == 'target'
    with pytest.raises(RegistrationInputError) as info:
        rigid_registration(np.zeros((4, 3)), np.zeros((4, 3)), weights=[1, 1, 1, -1])
    assert info.value.field == 'weights'
