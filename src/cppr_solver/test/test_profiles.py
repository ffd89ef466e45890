import casadi as ca
import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from cppr_solver.profiles import ProfileError, parse_profile


def symbolic_values(profile, s_values):
    s = ca.SX.sym('s')
    f = ca.Function('f', [s], [profile.symbolic(s)])
    return np.array([float(f(v)) for v in s_values])


def test_constant_and_shorthand_agree():
    a = parse_profile('offset', -1.09e-3)
    b = parse_profile('offset', {'constant': -1.09e-3})
    assert a.is_constant and b.is_constant
    assert a(0.02) == b(0.02) == -1.09e-3


def test_linear_profile_hand_values_and_extrapolation():
    prof = parse_profile('x', {'linear': {'s': [0.0, 0.03], 'values': [-1.2e-3, -0.9e-3]}})
    assert prof(0.015) == pytest.approx(-1.05e-3, abs=1e-15)
    # Extrapolated with the same line beyond the table: slope 1e-2 per metre.
    assert prof(-0.005) == pytest.approx(-1.25e-3, abs=1e-15)
    assert prof.derivative(0.01) == pytest.approx(0.01)


def test_polynomial_is_in_powers_of_s():
    prof = parse_profile('EI_y', {'polynomial': [1.0, 2.0, 3.0]})
    assert prof(0.5) == pytest.approx(1.0 + 1.0 + 0.75)
    assert prof.derivative(0.5) == pytest.approx(2.0 + 3.0)


def test_tabulated_linear_and_cubic_match_reference_interpolants():
    s = [0.0, 0.01, 0.02, 0.03]
    v = [1.0, 3.0, 2.0, 5.0]
    lin = parse_profile('GJ', {'table': {'s': s, 'values': v}})
    query = np.array([0.0, 0.004, 0.012, 0.025, 0.03])
    np.testing.assert_allclose(lin(query), np.interp(query, s, v), rtol=1e-13)
    cub = parse_profile('GJ', {'table': {'s': s, 'values': v, 'interpolation': 'cubic'}})
    np.testing.assert_allclose(cub(query), CubicSpline(s, v, bc_type='natural')(query),
                               rtol=1e-12)


@pytest.mark.parametrize('spec', [
    0.5, {'linear': {'s': [0, 1], 'values': [1, 2]}}, {'polynomial': [1, -2, 3]},
    {'table': {'s': [0, 0.4, 1], 'values': [1, 2, 0], 'interpolation': 'cubic'}},
])
def test_symbolic_evaluation_equals_numpy(spec):
    prof = parse_profile('p', spec)
    query = np.array([-0.2, 0.0, 0.3, 0.4, 0.7, 1.0, 1.3])
    np.testing.assert_allclose(symbolic_values(prof, query), prof(query), rtol=1e-13)


@pytest.mark.parametrize('spec, message', [
    ('abc', "p: expected a number or a mapping"),
    ({'spline': [1]}, "unknown profile kind 'spline'"),
    ({'table': {'s': [0, 0], 'values': [1, 2]}}, 'p.table.s: must be strictly increasing'),
    ({'table': {'s': [0, 1, 2], 'values': [1, 2]}}, 's has 3 entries but values has 2'),
    ({'linear': {'s': [0, 1, 2], 'values': [1, 2, 3]}}, 'takes exactly two points'),
    ({'polynomial': [1, float('nan')]}, 'p.polynomial[1]: expected a finite number'),
    ({'table': {'s': [0, 1], 'values': [1, 2], 'interpolation': 'akima'}},
     'interpolation: must be linear or cubic'),
])
def test_invalid_profiles_name_the_field(spec, message):
    with pytest.raises(ProfileError, match=message.replace('[', r'\[').replace(']', r'\]')):
        parse_profile('p', spec)
