"""friction_identification node against a stand-in robot whose drives have known friction."""
from __future__ import annotations

import math

import numpy as np
import pytest

from ctr_control.friction_identification import load_friction

pytestmark = pytest.mark.ros

HOLDING = np.array([0.004, -0.011, 0.007])
COULOMB = np.array([0.002, 0.0015, 0.0025])
VISCOUS = np.array([0.001, 0.0005, 0.002])


def _run(ros, tmp_path, follow=True, wrong_sign=False, **overrides):
    """Run one identification; the stand-in joints follow the goals (ideal teleop, driver)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState
    from std_srvs.srv import Trigger

    from ctr_control.friction_identification_node import FrictionIdentificationNode

    params = dict(friction_file=str(tmp_path / 'friction.yaml'), reload_service='',
                  sweep_deg=30.0, settle_s=0.05, move_timeout_s=5.0, min_samples=20)
    params.update(overrides)
    node = FrictionIdentificationNode(context=ros, parameter_overrides=[
        Parameter(k, value=v) for k, v in params.items()])
    robot = rclpy.create_node('stand_in_robot', context=ros)
    state = {'q': np.array([0.3, 2.0, -0.5, 0.01, 0.05]), 'goal': None, 'last': None}
    names = node.joint_names
    pub = robot.create_publisher(JointState, '/ctr/joint_states', 10)
    rng = np.random.default_rng(0)
    sign = -1.0 if wrong_sign else 1.0

    def on_goal(msg):
        state['goal'] = np.array(msg.position)

    def tick():
        now = robot.get_clock().now().nanoseconds * 1e-9
        previous = state['q'].copy()
        if follow and state['goal'] is not None:
            state['q'] = state['goal'].copy()
        dt = 0.004 if state['last'] is None else max(now - state['last'], 1e-4)
        state['last'] = now
        v = (state['q'] - previous) / dt
        e = HOLDING + sign * (COULOMB * np.sign(v[:3]) + VISCOUS * v[:3]) \
            + rng.normal(0.0, 2e-4, 3)
        pub.publish(JointState(name=names, position=[float(x) for x in state['q']],
                               velocity=[float(x) for x in v],
                               effort=[float(x) for x in e] + [math.nan, math.nan]))

    robot.create_subscription(JointState, '/teleop/joint_goal', on_goal, 10)
    robot.create_timer(1.0 / 250.0, tick)
    client = robot.create_client(Trigger, '/friction_identification/identify')
    executor = SingleThreadedExecutor(context=ros)
    executor.add_node(node)
    executor.add_node(robot)
    try:
        assert client.wait_for_service(timeout_sec=5.0)
        future = client.call_async(Trigger.Request())
        executor.spin_until_future_complete(future, timeout_sec=90.0)
        assert future.done(), 'the identification did not answer'
        return future.result(), node
    finally:
        executor.shutdown()
        node.destroy_node()
        robot.destroy_node()


def test_identifies_the_stand_in_drives_friction_and_saves_it(rclpy_context, tmp_path):
    response, node = _run(rclpy_context, tmp_path)
    assert response.success, response.message
    assert 'saved to' in response.message
    coulomb, viscous, data = load_friction(tmp_path / 'friction.yaml', node.rotation_names)
    # the stand-in's velocities are finite differences of a 200 Hz goal stream sampled at
    # 250 Hz (ripple): the regression still finds its friction
    np.testing.assert_allclose(coulomb, COULOMB, atol=2e-4)
    np.testing.assert_allclose(viscous, VISCOUS, atol=2.5e-4)
    np.testing.assert_allclose(data['holding_torque'], HOLDING, atol=2e-4)
    assert data['speeds'] == [0.2, 0.5, 1.0]


def test_a_wrong_effort_sign_is_refused_and_nothing_saved(rclpy_context, tmp_path):
    response, _ = _run(rclpy_context, tmp_path, wrong_sign=True)
    assert not response.success
    assert 'negative' in response.message
    assert not (tmp_path / 'friction.yaml').exists()


def test_a_robot_that_does_not_move_fails_and_says_so(rclpy_context, tmp_path):
    response, _ = _run(rclpy_context, tmp_path, follow=False, move_timeout_s=0.5)
    assert not response.success
    assert 'start not reached' in response.message
    assert not (tmp_path / 'friction.yaml').exists()


def test_speeds_above_the_drives_velocity_max_are_refused(rclpy_context):
    from rclpy.parameter import Parameter

    from ctr_common.params import ParameterError
    from ctr_control.friction_identification_node import FrictionIdentificationNode

    with pytest.raises(ParameterError, match='velocity_max'):
        FrictionIdentificationNode(context=rclpy_context, parameter_overrides=[
            Parameter('speeds', value=[0.5, 4.0])])
