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


def _model_message(model, **changes):
    from ctr_interfaces.msg import FourierModel as FourierModelMsg

    fields = model.to_message_fields()
    fields.update(changes)
    return FourierModelMsg(**fields)


def test_model_messages_newer_are_taken_older_ignored_bad_refused_by_field(rclpy_context):
    from ctr_control.teleop_node import TeleopNode
    from ctr_models.fourier import FourierModel

    node = TeleopNode(context=rclpy_context)
    try:
        offline = node.controller.model
        moved = FourierModel(offline.coefficients + 0.001, offline.order, offline.wavelengths,
                             offline.joint_map, offline.version + 5, 'rls')
        node._on_model(_model_message(moved))
        assert node.controller.model.version == offline.version + 5
        np.testing.assert_allclose(node.controller.model.coefficients, moved.coefficients)
        # an older estimate (a late message) does not replace a newer one
        older = FourierModel(offline.coefficients, offline.order, offline.wavelengths,
                             offline.joint_map, offline.version + 2, 'rls')
        node._on_model(_model_message(older))
        assert node.controller.model.version == offline.version + 5
        # malformed models are refused, counted, named by field; the model in use stays
        for changes, field in (
                ({'variable_names': ['a', 'b', 'c']}, 'variable_names'),
                ({'coefficients': [0.0] * 7}, 'coefficients'),
                ({'output_names': ['x']}, 'output_names')):
            rejected = node.rejected_models
            node._on_model(_model_message(moved, version=moved.version + 10, **changes))
            assert node.rejected_models == rejected + 1
            assert field in node.controller.counters.last_problem
            assert node.controller.model.version == offline.version + 5
        # non-finite coefficients must not reach the IK either
        bad = list(moved.coefficients.reshape(-1))
        bad[3] = float('nan')
        node._on_model(_model_message(moved, version=moved.version + 20, coefficients=bad))
        assert node.controller.model.version == offline.version + 5
        assert np.all(np.isfinite(node.controller.model.coefficients))
    finally:
        node.destroy_node()
