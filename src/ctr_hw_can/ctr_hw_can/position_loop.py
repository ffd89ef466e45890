"""The driver's per-joint position loop and limits (joint units, pure functions).

The drives run in profile velocity mode, so position is closed in the driver:

    e = (q_set + v_ff * (D - T)) - (q + v_prev * D)
    v = v_ff + sat_b(kp * e),   b = sqrt(2 * a_max * |e|)

``q`` is the position sampled at the previous SYNC and the command acts from the next SYNC
through the drive's velocity lag, so the error is taken at the predicted position
``q + v_prev * D`` with the loop delay D = 1.5 periods + drive lag (see
:func:`loop_delay`); without it a 0.5 rad step overshoots by about 3.7 % on the
simulated drives (docs/ctr_hw_can.md). The set point, meant for now (the driver has
already moved the received one on by its feed-forward for its age), is extrapolated by
its feed-forward to the same instant (D - T later than now: the sample is T old), so a
joint tracking perfectly (v_prev = v_ff, q + v_ff T = q_set) has e = 0.

``sat_b`` bounds the correction by the speed from which the joint can still stop within
the remaining error at ``a_max`` (a step in set point brakes instead of overshooting); the
result is clipped to +-v_max and rate limited to a_max * dt, and a joint at or beyond a
position limit may only move back inside.
"""
from __future__ import annotations

import math

from ctr_hw_can.config import JointConfig


def _clamp(value: float, low: float, high: float) -> float:
    return low if value < low else high if value > high else value


def clip_setpoint(joint: JointConfig, setpoint: float, feedforward: float
                  ) -> tuple[float, float, bool]:
    """Clip a set point to the joint's position limits.

    Returns (set point, feed-forward, clipped). The feed-forward is dropped when the set
    point is clipped, so it cannot push the joint into the limit.
    """
    if setpoint > joint.position_max:
        return joint.position_max, 0.0, True
    if setpoint < joint.position_min:
        return joint.position_min, 0.0, True
    return setpoint, feedforward, False


def guard_position_limits(joint: JointConfig, position: float, velocity: float) -> float:
    """Return ``velocity``, or 0 when it would drive a joint further past a limit."""
    if position >= joint.position_max and velocity > 0.0:
        return 0.0
    if position <= joint.position_min and velocity < 0.0:
        return 0.0
    return velocity


def loop_delay(period_s: float, drive_lag_s: float) -> float:
    """Return D: measurement age (1 period) + half the command hold + the drive's lag."""
    return 1.5 * period_s + drive_lag_s


def velocity_command(joint: JointConfig, setpoint: float, feedforward: float,
                     position: float, previous_command: float, dt: float,
                     delay_s: float = 0.0, sample_age_s: float = 0.0) -> float:
    """Return the velocity command of one joint (see the module docstring).

    ``delay_s`` is D, ``sample_age_s`` is T (the age of ``position``); both 0 disable the
    prediction.
    """
    error = (setpoint + feedforward * (delay_s - sample_age_s)
             - (position + previous_command * delay_s))
    brake = math.sqrt(2.0 * joint.acceleration_max * abs(error))
    correction = _clamp(joint.position_gain * error, -brake, brake)
    command = _clamp(feedforward + correction, -joint.velocity_max, joint.velocity_max)
    step = joint.acceleration_max * dt
    command = _clamp(command, previous_command - step, previous_command + step)
    return guard_position_limits(joint, position, command)


def ramp_to_zero(joint: JointConfig, previous_command: float, dt: float) -> float:
    """Return the previous velocity command moved toward zero by ``a_max * dt``."""
    step = joint.acceleration_max * dt
    if previous_command > step:
        return previous_command - step
    if previous_command < -step:
        return previous_command + step
    return 0.0
