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
    assert decoded == codec.CommandPdo(2, 0x000F, -1000)


def test_feedback_pdo_round_trip_and_layout():
    m = codec.encode_feedback(5, 0x0637, 123456, -250)
    assert m.arbitration_id == 0x185
    assert bytes(m.data) == bytes([0x37, 0x06, 0x40, 0xE2, 0x01, 0x00, 0x06, 0xFF])
    frame = codec.FrameDecoder([5]).decode(m)
    assert frame == codec.FeedbackPdo(5, 0x0637, 123456, -250)


def test_sdo_download_of_heartbeat_time_matches_cia301_layout():
    m = codec.encode_sdo_download(3, co.OD_HEARTBEAT_PRODUCER_TIME, 0, 100, 2)
    assert m.arbitration_id == 0x603
    assert bytes(m.data) == bytes([0x2B, 0x17, 0x10, 0x00, 0x64, 0x00, 0x00, 0x00])
    m1 = codec.encode_sdo_download(3, co.OD_MODES_OF_OPERATION, 0, 3, 1)
    assert bytes(m1.data) == bytes([0x2F, 0x60, 0x60, 0x00, 0x03, 0x00, 0x00, 0x00])
    with pytest.raises(ValueError, match='size'):
        codec.encode_sdo_download(3, 0x1017, 0, 1, 5)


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
    (msg(0x581, [0x99, 0, 0, 0, 0, 0, 0, 0]), 'bad_content'),  # bad SDO specifier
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
    with pytest.raises(codec.FrameError) as info:
        decoder.decode(msg(0x201, [0] * 5))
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
