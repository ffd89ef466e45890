"""The lean virtual bus delivers what python-can's virtual bus delivers, and talks to it."""
from __future__ import annotations

import uuid

import can
import pytest

from ctr_hw_can.lean_virtual import LeanVirtualBus

FIELDS = ('arbitration_id', 'is_extended_id', 'is_remote_frame', 'is_error_frame', 'dlc',
          'data', 'is_fd', 'bitrate_switch', 'error_state_indicator', 'channel', 'is_rx')


@pytest.fixture
def channel():
    return f'lean-test-{uuid.uuid4().hex}'


def _frames():
    return [can.Message(arbitration_id=0x201, data=bytes(range(8)), is_extended_id=False),
            can.Message(arbitration_id=0x18FF50E5, data=b'\x01\x02', is_extended_id=True),
            can.Message(arbitration_id=0x080, data=b'', is_extended_id=False),
            can.Message(arbitration_id=0x701, is_remote_frame=True, dlc=1,
                        is_extended_id=False)]


@pytest.mark.parametrize('echo', [False, True])
def test_same_frames_as_python_can_virtual_bus(channel, echo):
    """Every field python-can's bus delivers, to the other side and in the echo."""
    received = {}
    for kind in ('lean', 'python-can'):
        make = (LeanVirtualBus if kind == 'lean'
                else lambda **kw: can.Bus(interface='virtual', **kw))
        ch = f'{channel}-{kind}'
        sender, receiver = make(channel=ch, receive_own_messages=echo), make(channel=ch)
        try:
            got, echoed = [], []
            for frame in _frames():
                sender.send(frame)
                got.append(receiver.recv(timeout=1.0))
                echoed.append(sender.recv(timeout=0.0))
        finally:
            sender.shutdown()
            receiver.shutdown()
        received[kind] = (got, echoed)
    for lean, reference in zip(*(received[k][0] + received[k][1]
                                 for k in ('lean', 'python-can')), strict=True):
        if reference is None:
            assert lean is None
            continue
        for field in FIELDS:
            if field == 'channel':
                continue   # the two runs used channels of their own
            assert getattr(lean, field) == getattr(reference, field), field
        assert lean.timestamp > 0


def test_payload_is_a_copy_per_receiver(channel):
    sender, a, b = (LeanVirtualBus(channel=channel) for _ in range(3))
    try:
        frame = can.Message(arbitration_id=0x181, data=bytearray(b'\x01\x02\x03'),
                            is_extended_id=False)
        sender.send(frame)
        got_a, got_b = a.recv(timeout=1.0), b.recv(timeout=1.0)
        frame.data[0] = 0xFF          # the sender reuses its buffer
        got_a.data[1] = 0xEE          # a receiver scribbles on what it got
        assert got_a.data == bytearray(b'\x01\xee\x03')
        assert got_b.data == bytearray(b'\x01\x02\x03')
        assert got_a.channel == channel and got_a.is_rx
    finally:
        for bus in (sender, a, b):
            bus.shutdown()


def test_talks_to_a_python_can_virtual_bus_both_ways(channel):
    lean = LeanVirtualBus(channel=channel)
    plain = can.Bus(interface='virtual', channel=channel)
    try:
        lean.send(can.Message(arbitration_id=0x601, data=b'\x40\x00\x10\x00',
                              is_extended_id=False))
        assert plain.recv(timeout=1.0).arbitration_id == 0x601
        plain.send(can.Message(arbitration_id=0x581, data=b'\x43', is_extended_id=False))
        assert lean.recv(timeout=1.0).data == bytearray(b'\x43')
    finally:
        lean.shutdown()
        plain.shutdown()


def test_closed_bus_refuses_to_send(channel):
    bus = LeanVirtualBus(channel=channel)
    bus.shutdown()
    with pytest.raises(can.CanOperationError):
        bus.send(can.Message(arbitration_id=0x1, is_extended_id=False))
