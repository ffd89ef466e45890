from dataclasses import replace
import math

import pytest

from ctr_hw_can.config import seed002_joints
from ctr_hw_can.position_loop import (
    clip_setpoint,
    guard_position_limits,
    loop_delay,
    ramp_to_zero,
    velocity_command,
)

JOINT = replace(seed002_joints()[0], position_min=-1.0, position_max=1.0, velocity_max=2.0,
                acceleration_max=10.0, position_gain=20.0)


def test_clip_setpoint_drops_feedforward_at_limits():
    assert clip_setpoint(JOINT, 0.5, 0.3) == (0.5, 0.3, False)
    assert clip_setpoint(JOINT, 1.5, 0.3) == (1.0, 0.0, True)
    assert clip_setpoint(JOINT, -7.0, -0.3) == (-1.0, 0.0, True)


def test_proportional_region_is_kp_times_error_plus_feedforward():
    # error 0.01: kp e = 0.2 < sqrt(2 a e) = 0.447; rate limit 10 * 0.1 = 1 not active
    v = velocity_command(JOINT, 0.51, 0.1, 0.5, 0.2, dt=0.1)
    assert v == pytest.approx(0.1 + 20 * 0.01)


def test_correction_bounded_by_braking_curve():
    # error 0.1: kp e = 2.0 > sqrt(2 * 10 * 0.1) = 1.414 (v_max 2 not binding)
    v = velocity_command(JOINT, 0.6, 0.0, 0.5, 1.414, dt=0.002)
    assert v == pytest.approx(math.sqrt(2.0))
    # and the rate limit (10 * 0.002 = 0.02) applies on top of it
    v = velocity_command(JOINT, 0.6, 0.0, 0.5, 1.0, dt=0.002)
    assert v == pytest.approx(1.02)


def test_velocity_limit_and_rate_limit():
    assert velocity_command(JOINT, 1.0, 5.0, -1.0, 2.0, dt=0.1) == pytest.approx(2.0)
    # from rest, one cycle can add at most a_max * dt
    assert velocity_command(JOINT, 1.0, 0.0, 0.0, 0.0, dt=0.002) == pytest.approx(0.02)


def test_prediction_uses_delay_and_extrapolates_setpoint():
    d, age = loop_delay(0.002, 0.004), 0.002
    assert d == pytest.approx(0.007)
    # perfect tracking: q + v_ff * T = q_set and v_prev = v_ff -> zero correction
    v_ff, q = 0.5, 0.2
    q_set = q + v_ff * age
    assert velocity_command(JOINT, q_set, v_ff, q, v_ff, 0.002, d, age) == pytest.approx(v_ff)


def test_position_limit_guard_only_lets_joint_back_inside():
    assert guard_position_limits(JOINT, 1.0, 0.5) == 0.0
    assert guard_position_limits(JOINT, 1.0, -0.5) == -0.5
    assert guard_position_limits(JOINT, -1.2, -0.1) == 0.0
    assert velocity_command(JOINT, 0.0, 0.0, 1.05, -0.1, 0.002) < 0


def test_ramp_to_zero():
    assert ramp_to_zero(JOINT, 1.0, 0.01) == pytest.approx(0.9)
    assert ramp_to_zero(JOINT, -1.0, 0.01) == pytest.approx(-0.9)
    assert ramp_to_zero(JOINT, 0.05, 0.01) == 0.0
