"""Tests of seed 002's goal paths: the square and the circle of section III."""
import math

import numpy as np
import pytest

from ctr_models.trajectories import CircleTrajectory, SquareTrajectory, square_errors


def test_circle_is_the_seeds():
    c = CircleTrajectory()
    assert c.period == pytest.approx(2 * math.pi * 0.020 / 0.014)    # 40 deg/s: 9.0 s
    assert math.degrees(c.speed / c.radius) == pytest.approx(40.1, abs=0.1)
    np.testing.assert_allclose(c.unit_direction(), [-math.sin(math.pi / 3), 0,
                                                    math.cos(math.pi / 3)])
    for t in np.linspace(0, c.period, 17):
        p = c.position(t)
        assert p[0] == pytest.approx(-0.035)                           # normal to x
        assert math.hypot(p[1], p[2] - 0.180) == pytest.approx(0.020)  # 40 mm diameter
    np.testing.assert_allclose(c.position(0.0), [-0.035, 0.0, 0.200])
    np.testing.assert_allclose(c.position(c.period / 4), [-0.035, -0.020, 0.180], atol=1e-15)
    np.testing.assert_allclose(c.position(c.period), c.position(0.0), atol=1e-15)


def test_circle_errors_split_radial_and_out_of_plane():
    c = CircleTrajectory()
    e_r, e_p = c.errors([-0.033, 0.0, 0.203])        # 3 mm outside, 2 mm towards +x
    assert e_r == pytest.approx(0.003) and e_p == pytest.approx(0.002)
    e_r, e_p = c.errors([-0.036, -0.019, 0.180])     # 1 mm inside, 1 mm towards -x
    assert e_r == pytest.approx(-0.001) and e_p == pytest.approx(-0.001)


def test_square_errors_against_the_outline():
    s = SquareTrajectory()
    # on the first edge (y = -20 mm, traced towards +x), 5 mm outside, 1 mm above the plane
    along, in_plane, out = square_errors(s, [0.0, -0.025, 0.211])
    assert (along, in_plane, out) == pytest.approx((0.020, 0.005, 0.001))
    # second edge (x = +20 mm), 1 mm inside
    along, in_plane, out = square_errors(s, [0.019, 0.0, 0.210])
    assert (along, in_plane, out) == pytest.approx((0.060, -0.001, 0.0), abs=1e-12)
    # the commanded path itself has no error, and its perimeter coordinate is speed * t
    for t in np.linspace(0.0, s.period * 0.99, 23):
        along, in_plane, out = square_errors(s, s.position(t))
        assert abs(in_plane) < 1e-12 and abs(out) < 1e-12
        assert along == pytest.approx(s.speed * t, abs=1e-12)


@pytest.mark.parametrize('kwargs', [{'radius': 0.0}, {'speed': -1.0},
                                    {'center': (0.0, math.nan, 0.0)},
                                    {'direction': (0.0, 0.0, 0.0)}])
def test_circle_rejects_bad_parameters(kwargs):
    with pytest.raises(ValueError):
        CircleTrajectory(**kwargs)
