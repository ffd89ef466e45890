"""cppr_shape_service in-process: a real answer, invalid requests refused, still serving."""
from __future__ import annotations

import math
import time

import numpy as np
import pytest

from conftest import CONFIG

pytestmark = pytest.mark.ros
rclpy = pytest.importorskip('rclpy', reason='rclpy not importable: source env.sh')
try:
    from ctr_interfaces.srv import SolveCpprShape
except ImportError as exc:  # pragma: no cover - depends on the colcon build
    pytest.skip(f'ctr_interfaces not importable ({exc}): source env.sh', allow_module_level=True)


@pytest.fixture
def ros():
    context = rclpy.Context()
    rclpy.init(context=context)
    yield context
    context.try_shutdown()


def _spin_until(executor, future_or_predicate, timeout_s=60.0):
    done = (future_or_predicate.done if hasattr(future_or_predicate, 'done')
            else future_or_predicate)
    deadline = time.monotonic() + timeout_s
    while not done() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.01)
    return done()


def test_service_answers_refuses_bad_requests_and_keeps_serving(ros):
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import Path
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from cppr_solver.shape_service_node import SHAPE_QOS, CpprShapeServiceNode

    node = CpprShapeServiceNode(context=ros, parameter_overrides=[
        Parameter('case_file', value=str(CONFIG / 'case1.yaml')),
        Parameter('max_point_force', value=1.0),
        Parameter('prebuild_tip_load', value=False),
        Parameter('diagnostics_period', value=0.2)])
    client_node = rclpy.create_node('cppr_client', context=ros)
    executor = SingleThreadedExecutor(context=ros)
    executor.add_node(node)
    executor.add_node(client_node)
    client = client_node.create_client(SolveCpprShape, '/cppr/solve_shape')
    diagnostics = []
    client_node.create_subscription(DiagnosticArray, '/diagnostics', diagnostics.append, 10)
    try:
        assert client.wait_for_service(timeout_sec=10.0)

        def call(actuation, force=(0.0, 0.0, 0.0), at=-1.0):
            request = SolveCpprShape.Request()
            request.actuation = [float(v) for v in actuation]
            request.point_force.x, request.point_force.y, request.point_force.z = force
            request.point_force_arc_length = at
            future = client.call_async(request)
            assert _spin_until(executor, future)
            return future.result()

        # A real answer: the closed-form arc of Case 1 (see test_solver_physics).
        dq, x1, x2, length = 1e-3, -1.09e-3, 0.94e-3, 0.030
        theta = dq / (x1 - x2)
        kappa = theta / (length - x1 * theta)
        answer = call([0.0, dq])
        assert answer.success, answer.message
        tip = answer.tip_pose.position
        expected = np.array([(1 - math.cos(theta)) / kappa + 0.003 * math.sin(theta), 0.0,
                             math.sin(theta) / kappa + 0.003 * math.cos(theta)])
        np.testing.assert_allclose([tip.x, tip.y, tip.z], expected, atol=5e-8)
        assert len(answer.centerline.poses) == 13 and answer.iterations >= 0
        assert answer.constraint_residual < 1e-8 and answer.energy > 0
        assert answer.centerline.header.frame_id == 'cppr_base'
        # Tip orientation: rotated by theta about y (quaternion (0, sin(t/2), 0, cos(t/2))).
        q = answer.tip_pose.orientation
        assert abs(q.y) == pytest.approx(abs(math.sin(theta / 2)), abs=1e-6)

        # The last shape is latched on /cppr/shape for late subscribers.
        shapes = []
        client_node.create_subscription(Path, '/cppr/shape', shapes.append, SHAPE_QOS)
        assert _spin_until(executor, lambda: bool(shapes), 10.0)
        assert shapes[-1].poses[-1].pose.position.z == pytest.approx(expected[2], abs=5e-8)

        # Invalid requests: success False with the field named, no crash.
        bad = call([0.0, 1e-3, 0.0])
        assert not bad.success and 'actuation: expected 2 values' in bad.message
        bad = call([0.0, float('nan')])
        assert not bad.success and 'finite' in bad.message
        bad = call([0.0, 0.0], force=(0.0, 2.0, 0.0))
        assert not bad.success and 'exceeds max_point_force' in bad.message
        bad = call([0.0, -9e-3 + 5e-3])     # within max_actuation, fine
        assert bad.success
        bad = call([0.0, 0.0], force=(0.1, 0.0, 0.0), at=0.5)
        assert not bad.success and 'point_force_arc_length' in bad.message

        # Still serving, now under a load.
        loaded = call([0.0, 0.0], force=(0.49, 0.0, 0.0))
        assert loaded.success and loaded.tip_pose.position.x == pytest.approx(3.504e-3,
                                                                              abs=1e-6)
        assert node.rejected == 4 and node.requests == 7

        def service_statuses():
            return [{kv.key: kv.value for kv in st.values} for d in diagnostics
                    for st in d.status if st.name.startswith('cppr_shape_service')]

        assert _spin_until(executor, lambda: any(
            v['rejected'] == '4' for v in service_statuses()), 5.0)
        values = service_statuses()[-1]
        assert values['case'] == 'case1' and values['requests'] == '7'
        assert float(values['solve_median_s']) > 0

        # A bug inside the solve is an internal error, not an invalid request; it keeps serving.
        def broken_solve(*_args, **_kwargs):
            raise RuntimeError('a bug')
        real_solve, node.solver.solve = node.solver.solve, broken_solve
        broken = call([0.0, 0.0])
        node.solver.solve = real_solve
        assert not broken.success and broken.message.startswith('internal error while solving')
        assert 'invalid request' not in broken.message
        assert node.internal_errors == 1 and node.rejected == 4
        assert call([0.0, 0.0]).success
        level = next(st.level for st in node._status())
        assert level == b'\x02'
    finally:
        executor.shutdown()
        node.destroy_node()
        client_node.destroy_node()


def test_bad_case_file_is_a_parameter_error(ros, tmp_path):
    from rclpy.parameter import Parameter

    from cppr_solver.shape_service_node import CpprShapeServiceNode
    from ctr_common.params import ParameterError

    bad = tmp_path / 'bad.yaml'
    bad.write_text('name: x\ntubes: []\n')
    with pytest.raises(ParameterError, match=r'case_file: bad.yaml: .*tubes'):
        CpprShapeServiceNode(context=ros, parameter_overrides=[
            Parameter('case_file', value=str(bad))])


@pytest.mark.parametrize('text, expected', [
    ('cppr_shape_service:\n  ros__parameters:\n    max_point_force: -1.0\n',
     'max_point_force: must be >= 0.0'),
    ('cppr_shape_service:\n  ros__parameters:\n    hessian: newton\n',
     "hessian: must be one of ['auto', 'bfgs', 'exact']"),
    ('cppr_shape_service:\n  ros__parameters:\n    case_fle: x.yaml\n',
     'case_fle: unknown parameter'),
])
def test_bad_parameter_file_exits_2_naming_the_field(tmp_path, text, expected):
    import os
    import subprocess
    import sys

    path = tmp_path / 'params.yaml'
    path.write_text(text)
    env = dict(os.environ)   # the source tree as pytest sees it (pytest.ini pythonpath)
    env['PYTHONPATH'] = os.pathsep.join(p for p in sys.path if p)
    result = subprocess.run(
        [sys.executable, '-m', 'cppr_solver.shape_service_node', '--ros-args',
         '--params-file', str(path)], capture_output=True, text=True, timeout=60, env=env)
    assert result.returncode == 2, result.stderr
    assert str(path) in result.stderr and expected in result.stderr


def test_shipped_parameter_file_is_valid():
    from cppr_solver.shape_service_node import CpprShapeServiceNode
    from ctr_common.params import check_parameter_files

    values = check_parameter_files([str(CONFIG.parent / 'cppr_shape_service.yaml')],
                                   'cppr_shape_service', CpprShapeServiceNode.PARAMETERS)
    assert values['case_file'] == 'cppr/case1.yaml'
    assert (CONFIG.parent / values['case_file']).exists()
