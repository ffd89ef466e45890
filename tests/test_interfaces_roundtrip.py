"""ctr_interfaces messages and services round-trip through rclpy (publish/subscribe, call)."""
from __future__ import annotations

import pytest

pytestmark = pytest.mark.ros


def test_fourier_model_message_round_trip(rclpy_context, spin_until):
    _spin_until = spin_until
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, QoSProfile

    from ctr_interfaces.msg import FourierModel

    qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    node = rclpy.create_node('fourier_roundtrip', context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    sent = FourierModel(version=7, order=2, variable_names=['alpha_2', 'alpha_3', 'l_3'],
                        wavelengths=[6.283185307179586, 6.283185307179586, 0.3],
                        output_names=['x', 'y', 'z'], coefficients_per_output=125,
                        coefficients=[0.001 * i for i in range(375)], source='offline_fit')
    sent.header.frame_id = 'ctr_base'
    publisher = node.create_publisher(FourierModel, '/test/kinematic_model', qos)
    publisher.publish(sent)  # before the subscriber exists: transient-local must deliver it
    received = []
    node.create_subscription(FourierModel, '/test/kinematic_model', received.append, qos)
    try:
        assert _spin_until(executor, lambda: received)
        got = received[0]
        assert got.version == 7 and got.order == 2 and got.source == 'offline_fit'
        assert list(got.variable_names) == ['alpha_2', 'alpha_3', 'l_3']
        assert list(got.wavelengths) == pytest.approx(sent.wavelengths, abs=0)
        assert len(got.coefficients) == 375
        assert list(got.coefficients) == pytest.approx(sent.coefficients, abs=0)
        assert got.header.frame_id == 'ctr_base'
    finally:
        executor.shutdown()
        node.destroy_node()


def test_cppr_shape_service_round_trip(rclpy_context, spin_until):
    _spin_until = spin_until
    from geometry_msgs.msg import Pose
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from ctr_interfaces.srv import SolveCpprShape

    server_node = rclpy.create_node('cppr_roundtrip_server', context=rclpy_context)
    client_node = rclpy.create_node('cppr_roundtrip_client', context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(server_node)
    executor.add_node(client_node)

    def handle(request, response):
        # Echo the request into the response so both directions are checked.
        response.success = True
        response.message = f'{len(request.actuation)} actuations'
        response.energy = sum(request.actuation)
        response.tip_pose.position.x = request.point_force.x
        response.tip_pose.position.z = request.point_force_arc_length
        response.iterations = 3
        for value in request.actuation:
            pose = Pose()
            pose.position.z = value
            response.centerline.poses.append(pose)
        return response

    server_node.create_service(SolveCpprShape, '/test/solve_shape', handle)
    client = client_node.create_client(SolveCpprShape, '/test/solve_shape')
    try:
        assert _spin_until(executor, client.service_is_ready)
        request = SolveCpprShape.Request(actuation=[-0.003, 0.001])
        request.point_force.x = 0.49
        request.point_force_arc_length = 0.05
        future = client.call_async(request)
        assert _spin_until(executor, future.done)
        response = future.result()
        assert response.success and response.message == '2 actuations'
        assert response.energy == pytest.approx(-0.002)
        assert response.tip_pose.position.x == pytest.approx(0.49)
        assert response.tip_pose.position.z == pytest.approx(0.05)
        assert response.iterations == 3
        assert [p.position.z for p in response.centerline.poses] == pytest.approx([-0.003, 0.001])
        # The request's default for the force location means "at the tip".
        assert SolveCpprShape.Request().point_force_arc_length == -1.0
    finally:
        executor.shutdown()
        server_node.destroy_node()
        client_node.destroy_node()
