"""What the two hardware nodes share (``can_motor_driver`` and ``sim_amplifier``).

Opening the python-can bus, building sensor_msgs/JointState, the simulated drives' load
torque input (``/sim/base_torques``) and their torque measurement models from the ``sim_*``
parameters. ROS glue (it imports the message types, not rclpy's node machinery): kept here
so that neither node imports the other.
"""
from __future__ import annotations

import math
import time

import can
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState

from ctr_common.cdr import JointStateEncoder, subscribe_decoded
from ctr_common.params import ParameterError
from ctr_hw_can.lean_virtual import LeanVirtualBus

__all__ = ['BaseTorqueInput', 'joint_state', 'open_bus', 'torque_models']


def open_bus(interface: str, channel: str, bitrate: int,
             receive_own_messages: bool = False) -> can.BusABC:
    """Open a python-can bus; raise ParameterError naming ``interface`` when it cannot.

    ``virtual`` opens a :class:`~ctr_hw_can.lean_virtual.LeanVirtualBus` (python-can's
    virtual bus without its deepcopy per frame; it shares python-can's channels).

    ``receive_own_messages``: the bus echoes what this process sends, with its send time
    (the driver stamps its SYNCs by their echo: :meth:`MotorDriver._on_sync_echo`).
    """
    try:
        if interface == 'virtual':
            # python-can's virtual bus, minus its deepcopy per frame (lean_virtual)
            return LeanVirtualBus(channel=channel, receive_own_messages=receive_own_messages)
        return can.Bus(interface=interface, channel=channel, bitrate=bitrate,
                       receive_own_messages=receive_own_messages)
    except (can.CanError, OSError, ValueError, ImportError) as error:
        raise ParameterError('interface', f'cannot open python-can interface {interface!r} '
                             f'channel {channel!r}: {error}') from None


def joint_state(names, positions, velocities, stamp, efforts=()) -> JointState:
    """Build a sensor_msgs/JointState."""
    msg = JointState()
    msg.header.stamp = stamp
    msg.name = list(names)
    msg.position = [float(q) for q in positions]
    msg.velocity = [float(v) for v in velocities]
    msg.effort = [float(e) for e in efforts]
    return msg


class JointStateBytes:
    """sensor_msgs/JointState as serialized bytes for ``Publisher.publish`` (no message object).

    A stream of joint states keeps its names, so their part of the message is encoded once
    (:class:`ctr_common.cdr.JointStateEncoder`); rclpy publishes bytes as they are. Readers
    get an ordinary JointState.
    """

    def __init__(self):
        self._encoders: dict[tuple, JointStateEncoder] = {}

    def __call__(self, names, positions, velocities, stamp, efforts=()) -> bytes:
        """Return the bytes of the JointState that :func:`joint_state` would build."""
        key = tuple(names)
        encoder = self._encoders.get(key)
        if encoder is None:
            encoder = self._encoders[key] = JointStateEncoder(key)
        return encoder.encode(stamp.sec, stamp.nanosec, positions, velocities, efforts)


class BaseTorqueInput:
    """Feed ``sim/base_torques`` to the simulated drives' load torque.

    sensor_msgs/JointState, effort by joint name (N m); absent or stale input leaves the load
    at 0 (a note in the diagnostics, not a fault). ``bank``: the simulated drives, while the
    node is configured (None otherwise: input dropped).
    """

    def __init__(self, node, joints, stale_after_s: float = 0.5):
        self.bank = None
        self.node_of = {j.name: j.node_id for j in joints}
        self.stale_after_s = stale_after_s
        self.last = None
        self.rejected = ''
        # taken as bytes and read by ctr_common.cdr (no message object per sample)
        self.topic = subscribe_decoded(node, JointState, 'sim/base_torques', self._on_torques,
                                       qos_profile_sensor_data).topic_name

    def _on_torques(self, msg: JointState) -> None:
        if len(msg.name) != len(msg.effort):
            self.rejected = (f'{len(msg.name)} names but {len(msg.effort)} efforts: '
                             'message ignored')
            return
        bank = self.bank
        if bank is None:
            return
        loads = {}
        for name, effort in zip(msg.name, msg.effort):
            if name in self.node_of and math.isfinite(effort):
                loads[self.node_of[name]] = effort
        bank.set_loads(loads)
        self.last = time.monotonic()

    def status_note(self) -> str:
        """Say whether the load torques are live (for the diagnostics)."""
        if self.last is None:
            return f'no {self.topic} received: load torque 0'
        age = time.monotonic() - self.last
        if age > self.stale_after_s:
            if self.bank is not None:
                self.bank.set_loads({n: 0.0 for n in self.node_of.values()})
            return f'{self.topic} {age:.1f} s old: load torque 0'
        return f'load torques from {self.topic}' + (
            f' (last rejected: {self.rejected})' if self.rejected else '')


def torque_models(p, joints):
    """Return the simulated drives' torque measurement (friction, noise) from sim_* values."""
    from ctr_hw_can.sim_amplifier import TorqueModel
    columns = (p.sim_coulomb_friction, p.sim_viscous_friction, p.sim_torque_noise)
    for name, column in zip(('sim_coulomb_friction', 'sim_viscous_friction',
                             'sim_torque_noise'), columns):
        if len(column) != len(joints):
            raise ParameterError(name, f'needs one value per joint ({len(joints)}), got '
                                 f'{len(column)}')
    return [TorqueModel(coulomb=c, viscous=v, noise=n, seed=i,
                        motor_torque_per_effort=j.motor_torque_per_effort)
            for i, (j, c, v, n) in enumerate(zip(joints, *columns))]
