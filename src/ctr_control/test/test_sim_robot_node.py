"""sim_robot node in-process: the tracker samples on its own clock, from moving true joints."""
from __future__ import annotations

import math

import pytest

pytestmark = pytest.mark.ros


def test_tracker_samples_on_its_clock_and_extrapolates_at_most_two_periods(rclpy_context,
                                                                          spin_until):
    ros = rclpy_context
    from geometry_msgs.msg import PoseStamped
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState

    from ctr_control.messages import stamp_nanoseconds
    from ctr_control.sim_robot_node import SimRobotNode

    rate = 200.0
    node = SimRobotNode(context=ros, parameter_overrides=[
        Parameter('em_rate_hz', value=rate), Parameter('em_position_std', value=0.0),
        Parameter('joint_timeout_s', value=5.0)])
    probe = rclpy.create_node('probe', context=ros)
    executor = SingleThreadedExecutor(context=ros)
    executor.add_node(node)
    executor.add_node(probe)
    truth: list = []
    probe.create_subscription(PoseStamped, '/sim/tip_pose', truth.append, 100)
    joints = probe.create_publisher(JointState, '/sim/true_joint_states', qos_profile_sensor_data)
    try:
        assert spin_until(executor, lambda: joints.get_subscription_count() > 0)
        # one truth message only: tube 1 turning at 1 rad/s, everything else still
        msg = JointState(name=list(node.joint_names),
                         position=[0.0, math.pi, 0.0, 0.0, 0.015],
                         velocity=[1.0, 0.0, 0.0, 0.0, 0.0])
        msg.header.stamp = node.get_clock().now().to_msg()
        joints_ns = stamp_nanoseconds(msg.header.stamp)
        joints.publish(msg)
        assert spin_until(executor, lambda: len(truth) >= 8, timeout_s=20.0)
    finally:
        executor.shutdown()
        node.destroy_node()
        probe.destroy_node()
    # several samples from one truth message (the tracker does not wait for fresh truth)...
    ahead = [(stamp_nanoseconds(m.header.stamp) - joints_ns) * 1e-9 for m in truth]
    assert len(truth) >= 8
    # ... stamped no further than two tracker periods past the joints they extrapolate
    assert all(0.0 <= a <= 2.0 / rate + 1e-9 for a in ahead), ahead
    # and the later ones, extrapolated the full two periods, show tube 1 turned by 10 mrad:
    # the tip has moved about the axis against the first sample
    assert ahead[-1] == pytest.approx(2.0 / rate, abs=1e-9)
    first, last = truth[0].pose.position, truth[-1].pose.position
    moved = math.hypot(last.x - first.x, last.y - first.y)
    assert moved > 1e-5
