"""Friction identification from the drives' efforts while the whole tube set turns."""
from __future__ import annotations

import math

import numpy as np
import pytest

from ctr_control.friction_identification import (
    FrictionPlan,
    fit_friction,
    load_friction,
    save_friction,
)

NAMES = ['tube1_rotation', 'tube2_rotation', 'tube3_rotation']
HOLDING = np.array([0.004, -0.011, 0.007])        # the tubes' torques on the drives
COULOMB = np.array([0.002, 0.0015, 0.0025])
VISCOUS = np.array([0.001, 0.0005, 0.002])


def _sweeps(speeds=(0.2, 0.5, 1.0), n=400, noise=5e-4, sign=1.0, seed=0):
    """Efforts of drives turned back and forth at ``speeds`` (velocity ripple 20 %)."""
    rng = np.random.default_rng(seed)
    v = []
    for s in speeds:
        for direction in (1.0, -1.0):
            v.append(direction * s * (1.0 + 0.2 * rng.standard_normal((n, 3))))
    v = np.concatenate(v)
    e = HOLDING + sign * (COULOMB * np.sign(v) + VISCOUS * v) + rng.normal(0.0, noise, v.shape)
    return v, np.round(e / 1e-4) * 1e-4      # quantized like 0x6077 (per mille of 0.1 N m)


def test_plan_sweeps_forward_and_back_at_each_speed():
    plan = FrictionPlan((0.0, math.pi, 0.0, 0.0, 0.02), (0, 1, 2), speeds=(0.2, 0.5),
                        sweep=1.0)
    assert plan.segments == [(0.2, 0.0, 1.0), (-0.2, 1.0, 0.0), (0.5, 0.0, 1.0),
                             (-0.5, 1.0, 0.0)]
    np.testing.assert_allclose(plan.turned(plan.joints, 0.5) - plan.joints,
                               [0.5, 0.5, 0.5, 0.0, 0.0])
    with pytest.raises(ValueError, match='speeds'):
        FrictionPlan((0.0,) * 5, (0, 1, 2), speeds=(0.2, -0.1))


def test_fit_recovers_coulomb_and_viscous_friction_and_the_holding_torque():
    v, e = _sweeps()
    result = fit_friction(v, e, NAMES)
    assert result.success, result.message
    for value, truth, std in ((result.coulomb, COULOMB, result.coulomb_std),
                              (result.viscous, VISCOUS, result.viscous_std)):
        assert np.all(np.abs(value - truth) < 4 * std)
        np.testing.assert_allclose(value, truth, rtol=0.1)
    np.testing.assert_allclose(result.holding, HOLDING, atol=1e-4)
    assert np.all(result.residual_rms < 7e-4)
    assert result.message.startswith('tube1_rotation: Coulomb 1.9')


@pytest.mark.parametrize('case, expected', [
    ('one_direction', 'samples turning forward'), ('one_speed', 'too alike'),
    ('wrong_sign', 'negative'), ('shape', 'must both be')])
def test_unidentifiable_data_is_refused_with_the_reason(case, expected):
    v, e = _sweeps()
    if case == 'one_direction':
        keep = v[:, 0] > 0
        v, e = v[keep], e[keep]
    elif case == 'one_speed':
        v, e = _sweeps(speeds=(0.5,))
        v = np.sign(v) * 0.5             # no ripple either
    elif case == 'wrong_sign':
        v, e = _sweeps(sign=-1.0)
    else:
        e = e[:, :2]
    result = fit_friction(v, e, NAMES)
    assert not result.success
    assert expected in result.message
    with pytest.raises(ValueError, match='only a successful'):
        save_friction('/nonexistent/friction.yaml', result)


def test_friction_file_round_trip_and_bad_files_named(tmp_path):
    v, e = _sweeps()
    result = fit_friction(v, e, NAMES)
    path = save_friction(tmp_path / 'sub' / 'friction.yaml', result, {'speeds': [0.2, 0.5]})
    coulomb, viscous, data = load_friction(path, NAMES)
    np.testing.assert_allclose(coulomb, result.coulomb)
    np.testing.assert_allclose(viscous, result.viscous)
    assert data['speeds'] == [0.2, 0.5]
    with pytest.raises(ValueError, match='joint_names'):
        load_friction(path, ['a', 'b', 'c'])
    path.write_text('joint_names: [tube1_rotation, tube2_rotation, tube3_rotation]\n'
                    'coulomb_friction: [0.1, -0.1, 0.0]\nviscous_friction: [0, 0, 0]\n')
    with pytest.raises(ValueError, match='coulomb_friction: expected 3 finite numbers >= 0'):
        load_friction(path, NAMES)
    with pytest.raises(ValueError, match='cannot be read'):
        load_friction(tmp_path / 'absent.yaml', NAMES)
