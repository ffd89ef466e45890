"""sensor_ingest node in-process: registration applied, bad samples dropped, tare service."""
from __future__ import annotations

import time

import numpy as np
import pytest

pytestmark = pytest.mark.ros


def test_em_samples_registered_and_bad_ones_dropped(rclpy_context, spin_until):
    ros = rclpy_context
    _spin = spin_until
    from geometry_msgs.msg import PoseStamped, WrenchStamped
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.qos import qos_profile_sensor_data
    from std_srvs.srv import Trigger

    from ctr_control.sensor_ingest_node import SensorIngestNode

    # Tracker frame rotated 90 deg about z and offset by (0.1, 0, 0) from ctr_base.
    s = np.sqrt(0.5)
    node = SensorIngestNode(context=ros, parameter_overrides=[
        Parameter('em_to_base_translation', value=[0.1, 0.0, 0.0]),
        Parameter('em_to_base_quaternion', value=[0.0, 0.0, s, s]),
        Parameter('ft_tare_samples', value=3)])
    probe = rclpy.create_node('probe', context=ros)
    executor = SingleThreadedExecutor(context=ros)
    executor.add_node(node)
    executor.add_node(probe)
    tips, wrenches = [], []
    probe.create_subscription(PoseStamped, '/ctr/tip_measured', tips.append, 10)
    probe.create_subscription(WrenchStamped, '/ctr/base_wrench', wrenches.append, 10)
    em = probe.create_publisher(PoseStamped, '/em_tracker/raw', qos_profile_sensor_data)
    ft = probe.create_publisher(WrenchStamped, '/ft_sensor/raw', qos_profile_sensor_data)
    tare = probe.create_client(Trigger, '/sensor_ingest/tare')
    try:
        assert _spin(executor, lambda: em.get_subscription_count() > 0)

        def em_processed():
            c = node.tip_filter.counters
            return (c.accepted + c.rejected_outlier + c.rejected_nonfinite
                    + c.rejected_out_of_order)

        def send(k, xyz):
            # Sensor-data QoS keeps only the newest sample: wait until each is processed.
            before = em_processed()
            msg = PoseStamped()
            msg.header.stamp.sec, msg.header.stamp.nanosec = 100, int(k * 1e9 / 240)
            msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = xyz
            msg.pose.orientation.w = 1.0
            em.publish(msg)
            assert _spin(executor, lambda: em_processed() > before)

        for k in range(5):
            send(k, (0.0, -0.02, 0.2))          # tracker frame
        send(5, (np.nan, 0.0, 0.2))             # dropped
        send(6, (0.0, -0.5, 0.2))               # a 480 mm jump: outlier, dropped
        assert _spin(executor, lambda: len(tips) >= 5)
        time.sleep(0.05)
        executor.spin_once(timeout_sec=0.05)
        assert len(tips) == 5
        last = tips[-1].pose.position
        # Rz(90) (0, -0.02, 0.2) + (0.1, 0, 0) = (0.12, 0, 0.2)
        assert [last.x, last.y, last.z] == pytest.approx([0.12, 0.0, 0.2], abs=1e-9)
        o = tips[-1].pose.orientation
        assert [o.x, o.y, o.z, o.w] == pytest.approx([0, 0, s, s], abs=1e-9)
        assert tips[-1].header.frame_id == 'ctr_base'
        c = node.tip_filter.counters
        assert c.rejected_nonfinite == 1 and c.rejected_outlier == 1

        # F/T: the first three samples are the tare; the next comes out bias-free.
        for value in (1.0, 1.0, 1.0, 1.5):
            msg = WrenchStamped()
            msg.wrench.force.z = value
            seen = node.wrench.samples_seen
            ft.publish(msg)
            assert _spin(executor, lambda seen=seen: node.wrench.samples_seen > seen)
        # Nothing is published while taring; the sample completing the tare comes out as 0.
        assert _spin(executor, lambda: len(wrenches) >= 2)
        assert [w.wrench.force.z for w in wrenches] == pytest.approx([0.0, 0.5])
        assert _spin(executor, tare.service_is_ready)
        future = tare.call_async(Trigger.Request())
        assert _spin(executor, future.done) and future.result().success
        assert node.wrench.taring
    finally:
        executor.shutdown()
        node.destroy_node()
        probe.destroy_node()


def test_registration_file_loaded_at_start_and_reloaded_on_request(rclpy_context, spin_until,
                                                                   tmp_path):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from std_srvs.srv import Trigger

    from ctr_common.params import ParameterError
    from ctr_control.sensor_ingest_node import SensorIngestNode

    ros = rclpy_context
    path = tmp_path / 'registration.yaml'
    s = np.sqrt(0.5)
    path.write_text('em_to_base_translation: [0.1, 0.0, 0.0]\n'
                    f'em_to_base_quaternion: [0.0, 0.0, {s}, {s}]\n')
    node = SensorIngestNode(context=ros, parameter_overrides=[
        Parameter('registration_file', value=str(path))])
    probe = rclpy.create_node('probe_reload', context=ros)
    executor = SingleThreadedExecutor(context=ros)
    executor.add_node(node)
    executor.add_node(probe)
    reload = probe.create_client(Trigger, '/sensor_ingest/reload_registration')
    try:
        # the file, not the (identity) parameters
        assert node.registration.apply([0.0, -0.02, 0.2]) == pytest.approx([0.12, 0.0, 0.2])
        assert node.registration_source == str(path)

        def call():
            assert spin_until(executor, reload.service_is_ready)
            future = reload.call_async(Trigger.Request())
            assert spin_until(executor, future.done)
            return future.result()

        path.write_text('em_to_base_translation: [0.0, 0.0, 0.01]\n'
                        'em_to_base_quaternion: [0.0, 0.0, 0.0, 1.0]\n')
        answer = call()
        assert answer.success and 'loaded' in answer.message
        assert node.registration.apply([0.0, 0.0, 0.2]) == pytest.approx([0.0, 0.0, 0.21])
        path.write_text('em_to_base_translation: [0.0, 0.0]\n')       # broken: refused
        answer = call()
        assert not answer.success and 'em_to_base_translation' in answer.message
        assert node.registration.apply([0.0, 0.0, 0.2]) == pytest.approx([0.0, 0.0, 0.21])
    finally:
        executor.shutdown()
        node.destroy_node()
        probe.destroy_node()
    # a file that exists but is invalid stops the node at start, naming the parameter
    with pytest.raises(ParameterError) as info:
        SensorIngestNode(context=ros, parameter_overrides=[
            Parameter('registration_file', value=str(path))])
    assert info.value.field == 'registration_file'
    # one that does not exist yet: the parameters, reported as not registered
    node = SensorIngestNode(context=ros, parameter_overrides=[
        Parameter('registration_file', value=str(tmp_path / 'none.yaml'))])
    try:
        assert 'not registered' in node.registration_source
        assert node._diagnostics()[2].level == b'\x01'      # WARN
    finally:
        node.destroy_node()


def test_wrench_built_only_while_subscribed_and_every_sample_still_corrected(
        rclpy_context, spin_until):
    ros = rclpy_context
    from geometry_msgs.msg import WrenchStamped
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.qos import qos_profile_sensor_data

    from ctr_control.sensor_ingest_node import SensorIngestNode

    node = SensorIngestNode(context=ros, parameter_overrides=[
        Parameter('ft_tare_samples', value=3)])   # the start-up tare: the first three
    probe = rclpy.create_node('probe', context=ros)
    executor = SingleThreadedExecutor(context=ros)
    executor.add_node(node)
    executor.add_node(probe)
    ft = probe.create_publisher(WrenchStamped, '/ft_sensor/raw', qos_profile_sensor_data)

    def send(value):
        msg = WrenchStamped()
        msg.wrench.force.z = value
        seen = node.wrench.samples_seen
        ft.publish(msg)
        assert spin_until(executor, lambda: node.wrench.samples_seen > seen)

    try:
        assert spin_until(executor, lambda: ft.get_subscription_count() > 0)
        for _ in range(5):
            send(1.0)
        assert node.wrench.samples_seen == 5 and node.wrenches_published == 0
        send(float('nan'))                        # still supervised: refused and counted
        assert node.wrench.rejected_nonfinite == 1
        wrenches = []
        probe.create_subscription(WrenchStamped, '/ctr/base_wrench', wrenches.append, 10)
        assert spin_until(executor, lambda: node.wrench_pub.get_subscription_count() > 0)
        time.sleep(0.06)                          # past the demand's next look
        send(2.0)
        assert spin_until(executor, lambda: len(wrenches) == 1)
        assert wrenches[0].wrench.force.z == pytest.approx(1.0)   # bias 1.0 removed
        assert node.wrenches_published == 1
    finally:
        executor.shutdown()
        node.destroy_node()
        probe.destroy_node()
