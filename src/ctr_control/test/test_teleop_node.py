"""teleop node in-process: its control status tells the tip error as it is."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

pytestmark = pytest.mark.ros

Q0 = np.array([0.0, np.pi, 0.0, 0.0, 0.015])
GOAL = np.array([0.0, 0.0, 0.2])


def _tip(stamp_s: float, xyz) -> SimpleNamespace:
    stamp = SimpleNamespace(sec=int(stamp_s), nanosec=int((stamp_s % 1) * 1e9))
    x, y, z = xyz
    return SimpleNamespace(header=SimpleNamespace(stamp=stamp),
                           pose=SimpleNamespace(position=SimpleNamespace(x=x, y=y, z=z)))


def _control_status(node):
    return next(s for s in node._diagnostics() if s.name == 'teleop')


def test_a_brief_large_tip_error_is_warn_with_its_figure_then_ok_again(rclpy_context):
    from rclpy.parameter import Parameter

    from ctr_control.teleop_node import TeleopNode

    node = TeleopNode(context=rclpy_context, parameter_overrides=[
        Parameter('tracking_error_limit', value=0.01),
        Parameter('tracking_warn_after_s', value=10.0)])
    try:
        node.controller.set_measured_joints(Q0)
        assert node.controller.engage() is None
        node._haptic_time = node._now()
        node._goals.append((100.0, GOAL))
        # one tip sample 15 mm off (far beyond the 2 mm tolerance but for far less than the
        # 10 s after which a lasting error is WARN): WARN at once, naming the figure
        node._on_tip(_tip(100.01, GOAL + [0.015, 0.0, 0.0]))
        node._on_tip(_tip(100.02, GOAL + [0.0005, 0.0, 0.0]))
        status = _control_status(node)
        assert status.level == b'\x01'
        assert 'tip up to 15.00 mm from the goal' in status.message
        assert 'limit 10.00 mm' in status.message
        values = {kv.key: kv.value for kv in status.values}
        assert float(values['tip_error_max_in_window_m']) == pytest.approx(0.015)
        # the next window has only small errors: OK, with the error of now
        node._haptic_time = node._now()
        node._on_tip(_tip(100.03, GOAL + [0.0004, 0.0, 0.0]))
        status = _control_status(node)
        assert status.level == b'\x00', status.message
        assert 'tip error 0.40 mm' in status.message
    finally:
        node.destroy_node()
