import can
import pytest

from ctr_hw_can import cia402 as co
from ctr_hw_can import codec


def msg(arbitration_id, data, **kw):
    return can.Message(arbitration_id=arbitration_id, data=bytes(data), is_extended_id=False,
                       **kw)


def test_command_pdo_bytes_are_little_endian_controlword_then_velocity():
    m = codec.encode_command(2, co.Controlword.ENABLE_OPERATION, -1000)
    assert m.arbitration_id == 0x202
    # -1000 = 0xFFFFFC18 as int32, little endian
    assert bytes(m.data) == bytes([0x0F, 0x00, 0x18, 0xFC, 0xFF, 0xFF])
    decoded = codec.FrameDecoder([2], role='device').decode(m)
    assert decoded == codec.ReceivedPdo(2, 1, bytes(m.data))
    assert codec.decode_command(decoded.data) == codec.CommandPdo(0, 0x000F, -1000)
    assert codec.decode_command(decoded.data[:5]) is None


def test_feedback_pdo_round_trip_and_layout():
    m = codec.encode_feedback(5, 0x0637, 123456, -250)
    assert m.arbitration_id == 0x185
    assert bytes(m.data) == bytes([0x37, 0x06, 0x40, 0xE2, 0x01, 0x00, 0x06, 0xFF])
    frame = codec.FrameDecoder([5]).decode(m)
    assert frame == codec.FeedbackPdo(5, 0x0637, 123456, -250)


def test_feedback_layout_from_the_bus_description():
    """A drive mapping statusword + position only: 6 bytes, torque None; others refused."""
    short = codec.PdoLayout((co.OD_STATUSWORD, co.OD_POSITION_ACTUAL))
    assert short.mapping_entries() == [0x60410010, 0x60640020]
    decoder = codec.FrameDecoder([5, 6], feedback_layouts={6: short})
    m = codec.encode_feedback(6, 0x0637, -7, layout=short)
    assert len(m.data) == 6
    assert decoder.decode(m) == codec.FeedbackPdo(6, 0x0637, -7, None)
    with pytest.raises(codec.FrameError, match='expected 8'):
        decoder.decode(codec.encode_feedback(5, 0x0637, -7, layout=short))
    with pytest.raises(ValueError, match='0x2000'):
        codec.PdoLayout((co.OD_STATUSWORD, 0x2000))
    with pytest.raises(ValueError, match='8'):
        codec.PdoLayout((co.OD_STATUSWORD, co.OD_POSITION_ACTUAL, co.OD_VELOCITY_ACTUAL))
    with pytest.raises(ValueError, match='0x6064'):
        codec.FrameDecoder([5], feedback_layouts={5: codec.PdoLayout((co.OD_STATUSWORD,))})


def test_sdo_download_of_heartbeat_time_matches_cia301_layout():
    m = codec.encode_sdo(co.COB_SDO_RX, 3, codec.sdo_expedited_download(
        co.OD_HEARTBEAT_PRODUCER_TIME, 0, 100, 2))
    assert m.arbitration_id == 0x603
    assert bytes(m.data) == bytes([0x2B, 0x17, 0x10, 0x00, 0x64, 0x00, 0x00, 0x00])
    m1 = codec.sdo_expedited_download(co.OD_MODES_OF_OPERATION, 0, 3, 1)
    assert m1 == bytes([0x2F, 0x60, 0x60, 0x00, 0x03, 0x00, 0x00, 0x00])
    with pytest.raises(ValueError, match='size'):
        codec.sdo_expedited_download(0x1017, 0, 1, 5)
    # SDO responses reach the master raw (canopen's client interprets them)
    raw = bytes([0x41, 0x08, 0x10, 0x00, 30, 0, 0, 0])
    assert codec.FrameDecoder([3]).decode(msg(0x583, raw)) == codec.SdoFrame(3, raw)


def test_heartbeat_emcy_nmt_sync_encoding():
    assert bytes(codec.encode_nmt(co.NmtCommand.START, 4).data) == b'\x01\x04'
    assert codec.encode_nmt(co.NmtCommand.START, 4).arbitration_id == 0x000
    assert codec.encode_sync().arbitration_id == 0x080 and len(codec.encode_sync().data) == 0
    hb = codec.encode_heartbeat(4, co.NmtState.OPERATIONAL)
    assert hb.arbitration_id == 0x704 and bytes(hb.data) == b'\x05'
    emcy = codec.encode_emergency(4, 0x2310, 0x03)
    assert emcy.arbitration_id == 0x084
    assert bytes(emcy.data) == bytes([0x10, 0x23, 0x03, 0, 0, 0, 0, 0])
    decoder = codec.FrameDecoder([4])
    assert decoder.decode(hb) == codec.Heartbeat(4, co.NmtState.OPERATIONAL)
    frame = decoder.decode(emcy)
    assert (frame.error_code, frame.error_register) == (0x2310, 0x03)


@pytest.mark.parametrize('frame, reason', [
    (msg(0x181, [0x27, 0, 1, 2]), 'wrong_length'),             # TPDO1 of 4 bytes
    (msg(0x701, [5, 0]), 'wrong_length'),                      # heartbeat of 2 bytes
    (msg(0x181, [0] * 7), 'wrong_length'),
    (msg(0x123, [0] * 8), 'unknown_id'),                       # no such function code
    (msg(0x189, [0] * 8), 'unknown_id'),                       # TPDO1 of node 9 (not ours)
    (msg(0x201, [0] * 6), 'unknown_id'),                       # an RPDO: master-to-drive
    (can.Message(arbitration_id=0x181, data=[0] * 8, is_extended_id=True), 'extended_id'),
    (msg(0x181, [], is_remote_frame=True), 'remote_frame'),
    (msg(0x701, [0x42]), 'bad_content'),                       # not an NMT state
    (msg(0x581, [0x43, 0, 0, 0, 0]), 'wrong_length'),          # short SDO response
])
def test_master_decoder_rejects_with_named_reason(frame, reason):
    decoder = codec.FrameDecoder([1, 2, 3])
    with pytest.raises(codec.FrameError) as info:
        decoder.decode(frame)
    assert info.value.reason == reason
    counts = codec.FrameErrorCounts()
    counts.record(info.value)
    assert counts.counts[reason] == 1 and counts.total == 1
    assert reason in counts.last_detail


def test_device_decoder_accepts_master_frames_only():
    decoder = codec.FrameDecoder([1], role='device')
    assert decoder.decode(codec.encode_sync()) == codec.Sync()
    assert decoder.decode(codec.encode_nmt(co.NmtCommand.START, 0)) == codec.Nmt(1, 0)
    with pytest.raises(codec.FrameError) as info:
        decoder.decode(codec.encode_feedback(1, 0, 0, 0))
    assert info.value.reason == 'unknown_id'
    # an RPDO reaches the device whatever its length: the device checks it against its
    # mapping (EMCY 0x8210 / 0x8220)
    assert decoder.decode(msg(0x201, [0] * 5)) == codec.ReceivedPdo(1, 1, bytes(5))
    # the master's heartbeat (node 127) reaches a heartbeat consumer
    assert decoder.decode(codec.encode_heartbeat(127, co.NmtState.OPERATIONAL)) == \
        codec.Heartbeat(127, co.NmtState.OPERATIONAL)
    with pytest.raises(codec.FrameError) as info:
        decoder.decode(msg(0x601, [0] * 7))
    assert info.value.reason == 'wrong_length'


def test_decoder_rejects_bad_node_ids_and_role():
    with pytest.raises(ValueError, match='node_ids'):
        codec.FrameDecoder([0])
    with pytest.raises(ValueError, match='role'):
        codec.FrameDecoder([1], role='spy')


def test_saturate_int32():
    assert codec.saturate_int32(2.6) == 3
    assert codec.saturate_int32(1e12) == 2**31 - 1
    assert codec.saturate_int32(-1e12) == -2**31
