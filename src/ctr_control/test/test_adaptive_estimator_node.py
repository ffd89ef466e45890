"""adaptive_estimator node in-process: a tip sample waits for the joints after its instant."""
from __future__ import annotations

import pytest

pytestmark = pytest.mark.ros


def test_tip_newer_than_the_joints_is_paired_once_the_next_joints_arrive(rclpy_context,
                                                                         spin_until):
    ros = rclpy_context
    from geometry_msgs.msg import PoseStamped
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState

    from ctr_control.adaptive_estimator_node import AdaptiveEstimatorNode

    node = AdaptiveEstimatorNode(context=ros)
    probe = rclpy.create_node('probe', context=ros)
    executor = SingleThreadedExecutor(context=ros)
    executor.add_node(node)
    executor.add_node(probe)
    joints = probe.create_publisher(JointState, '/ctr/joint_states', qos_profile_sensor_data)
    tips = probe.create_publisher(PoseStamped, '/ctr/tip_measured', 10)

    def joint_msg(sec, nanosec, q):
        msg = JointState(name=list(node.joint_names), position=q)
        msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
        return msg

    start = [0.0, 3.14159, 0.0, 0.0, 0.015]
    model = node.offline.evaluate(start).position
    try:
        assert spin_until(executor, lambda: joints.get_subscription_count() > 0
                          and tips.get_subscription_count() > 0)
        joints.publish(joint_msg(100, 0, start))
        assert spin_until(executor, lambda: len(node.history) == 1)
        updates = node.estimator.rls.stats.updates
        tip = PoseStamped()
        tip.header.stamp.sec, tip.header.stamp.nanosec = 100, 2_000_000   # 2 ms after
        tip.pose.position.x, tip.pose.position.y, tip.pose.position.z = (float(v) for v in model)
        tips.publish(tip)
        assert spin_until(executor, lambda: len(node._pending) == 1)
        assert node.estimator.rls.stats.updates == updates       # waiting, not paired yet
        joints.publish(joint_msg(100, 4_000_000, start))         # the joints after it
        assert spin_until(executor, lambda: node.estimator.rls.stats.updates == updates + 1)
        assert len(node._pending) == 0 and node.unpaired == 0
    finally:
        executor.shutdown()
        node.destroy_node()
        probe.destroy_node()
