"""The 240 Hz chain in one process: tip and model handed over by a call, DDS only when read.

sensor_ingest, the adaptive estimator and teleop constructed in that order in one context,
as the teleoperation container builds them: the measured tip reaches the estimator and
teleop in-process, each model reaches teleop's inbox as a FourierModel, nothing goes to DDS
while no reader there is matched, and a DDS reader that subscribes gets the models.
"""
from __future__ import annotations

import time

import numpy as np
import pytest

pytestmark = pytest.mark.ros


def _stamp(t: float) -> tuple[int, int]:
    return int(t), int(round((t % 1) * 1e9))


def _tracker_sample(t: float, xyz):
    """What ingest's DDS subscription hands it: the decoded view of the tracker's bytes."""
    from ctr_common import cdr
    return cdr.decode_pose_stamped(cdr.encode_pose_stamped(
        *_stamp(t), 'em_tracker', xyz, (0.0, 0.0, 0.0, 1.0)))


def _joint_state(t: float, names, q):
    from ctr_common import cdr
    encoder = cdr.JointStateEncoder(names)
    return cdr.decode_joint_state(encoder.encode(*_stamp(t), q))


def test_tips_and_models_go_in_process_and_to_dds_only_while_read(rclpy_context, spin_until):
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from ctr_common import intra_process
    from ctr_common.qos import MODEL_QOS
    from ctr_control.adaptive_estimator_node import AdaptiveEstimatorNode
    from ctr_control.sensor_ingest_node import SensorIngestNode
    from ctr_control.teleop_node import TeleopNode
    from ctr_interfaces.msg import FourierModel as FourierModelMsg

    ingest = SensorIngestNode(context=rclpy_context)
    estimator = AdaptiveEstimatorNode(context=rclpy_context)
    teleop = TeleopNode(context=rclpy_context)
    probe = Node('chain_probe', context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    for node in (ingest, estimator, teleop, probe):
        executor.add_node(node)
    try:
        assert estimator.tip_stream is not None and teleop.tip_stream is not None
        assert teleop.model_stream is not None
        assert ingest.tip_stream.in_process_subscribers == 2
        # the latched stream handed teleop the estimator's first model as it subscribed
        assert teleop._model_inbox is not None
        assert teleop._model_inbox.version == estimator.estimator.version

        model = estimator.offline
        q = model.joint_map.coordinates_to_joints(np.array([0.1, 0.02, 3.0, 1.4, 0.05]))
        tip = model.evaluate(q).position + [0.001, 0.0, 0.0]
        # a tip before any joints: taken by the estimator in-process (unpaired), queued by
        # teleop for its next cycle; nothing built for DDS
        ingest._on_em(_tracker_sample(100.0, tip))
        assert estimator.unpaired == 1
        assert len(teleop._tip_inbox) == 1
        # joints, then tips paired with them: RLS updates, each model into teleop's inbox
        version = estimator.estimator.version
        for k in range(3):
            t = 100.01 + k / 240
            estimator._on_joints(_joint_state(t, estimator.joint_names, q))
            ingest._on_em(_tracker_sample(t, tip))
            time.sleep(1 / 240)     # at the tracker's pace: the publish rate cap lets each by
        assert estimator.estimator.rls.stats.updates == 3
        newest = teleop._model_inbox
        assert newest.version > version and newest.source == 'rls'
        assert newest.version == estimator.estimator.version
        assert (ingest.tip_stream.dds_published, estimator.models.dds_published) == (0, 0)
        # the next cycle takes the newest model and the queued tips, under teleop's lock
        with teleop._lock:
            teleop._take_inbox()
        assert teleop.controller.model is newest and teleop.model_updates == 1
        assert not teleop._tip_inbox and teleop._tip_time is not None

        # a reader in another process (here: over DDS) gets the next models
        received = []
        probe.create_subscription(FourierModelMsg, '/ctr/kinematic_model', received.append,
                                  MODEL_QOS)
        assert spin_until(executor, lambda: estimator.model_pub.get_subscription_count() > 0)
        estimator.models.demand.check_s = 1e-9            # look up the readers every time
        t = 100.05
        estimator._on_joints(_joint_state(t, estimator.joint_names, q))
        ingest._on_em(_tracker_sample(t, tip))
        assert spin_until(executor, lambda: any(m.version == estimator.estimator.version
                                                for m in received))
        assert estimator.models.dds_published >= 1
    finally:
        executor.shutdown()
        for node in (probe, teleop, estimator, ingest):
            node.destroy_node()
    # destroyed with their nodes: a next container (or test) may advertise them again
    assert intra_process.find('/ctr/tip_measured') is None
    assert intra_process.find('/ctr/kinematic_model') is None
