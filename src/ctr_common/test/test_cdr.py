"""The CDR views against rclpy's own serializer, field by field, for random messages."""
import math
import random
import struct

from geometry_msgs.msg import PoseStamped, WrenchStamped
import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from ctr_common import cdr

RNG = random.Random(7)
SPECIALS = [0.0, -0.0, math.inf, -math.inf, math.nan, 1e-310, -1.7976931348623157e308]


def _value():
    return RNG.choice(SPECIALS) if RNG.random() < 0.1 else RNG.uniform(-1e3, 1e3)


def _text(max_length=12):
    return ''.join(RNG.choice('abcxyz_0123é') for _ in range(RNG.randint(0, max_length)))


def _stamp(msg):
    msg.header.stamp.sec = RNG.randint(-2**31, 2**31 - 1)
    msg.header.stamp.nanosec = RNG.randint(0, 2**32 - 1)
    msg.header.frame_id = _text()


def _same(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or (a == b and math.copysign(1, a)
                                                  == math.copysign(1, b))


def _check_header(view, msg):
    assert view.header.stamp == msg.header.stamp
    assert view.header.frame_id == msg.header.frame_id


def _random_joint_state():
    msg = JointState()
    _stamp(msg)
    msg.name = [_text(20) for _ in range(RNG.randint(0, 6))]
    # each sequence empty or not on its own: the alignment of the next count depends on it
    msg.position, msg.velocity, msg.effort = (
        [_value() for _ in range(RNG.choice([0, 0, 1, 2, 5]))] for _ in range(3))
    return msg


@pytest.mark.parametrize('case', range(300))
def test_joint_state_fields_equal_rclpys(case):
    msg = _random_joint_state()
    view = cdr.decode_joint_state(serialize_message(msg))
    _check_header(view, msg)
    assert view.name == list(msg.name)
    for field in ('position', 'velocity', 'effort'):
        got, want = getattr(view, field), list(getattr(msg, field))
        assert len(got) == len(want) and all(map(_same, got, want)), field


@pytest.mark.parametrize('case', range(100))
def test_pose_and_wrench_fields_equal_rclpys(case):
    pose = PoseStamped()
    _stamp(pose)
    p, o = pose.pose.position, pose.pose.orientation
    p.x, p.y, p.z, o.x, o.y, o.z, o.w = (_value() for _ in range(7))
    view = cdr.decode_pose_stamped(serialize_message(pose))
    _check_header(view, pose)
    for a, b in ((view.pose.position, p), (view.pose.orientation, o)):
        assert all(_same(getattr(a, k), getattr(b, k)) for k in b.get_fields_and_field_types())
    wrench = WrenchStamped()
    _stamp(wrench)
    f, t = wrench.wrench.force, wrench.wrench.torque
    f.x, f.y, f.z, t.x, t.y, t.z = (_value() for _ in range(6))
    view = cdr.decode_wrench_stamped(serialize_message(wrench))
    _check_header(view, wrench)
    assert all(_same(getattr(view.wrench.force, k), getattr(f, k)) for k in 'xyz')
    assert all(_same(getattr(view.wrench.torque, k), getattr(t, k)) for k in 'xyz')


def test_a_view_stamp_is_a_real_time_message():
    msg = _random_joint_state()
    view = cdr.decode(serialize_message(msg), JointState)
    out = PoseStamped()
    out.header.stamp = view.header.stamp           # what sim_robot does with it
    assert serialize_message(out)                  # rclpy accepts it


def test_bad_bytes_are_named_and_other_encodings_go_to_rclpy():
    data = serialize_message(_random_joint_state())
    for cut in (0, 3, 9, len(data) // 2):
        with pytest.raises(cdr.CdrError, match='JointState'):
            cdr.decode_joint_state(data[:cut])
    with pytest.raises(cdr.CdrError, match='JointState'):
        cdr.decode(b'\x00\x01\x00\x00' + b'\xff' * 12, JointState)
    with pytest.raises(cdr.CdrError, match='little-endian'):
        cdr.decode_pose_stamped(b'\x00\x00\x00\x00' + bytes(80))
    # a big-endian message (another middleware could send one) is read by rclpy instead
    big = (b'\x00\x00\x00\x00' + struct.pack('>iI', 12, 34) + struct.pack('>I', 1)
           + b'\x00' * 4 + struct.pack('>7d', 1, 2, 3, 0, 0, 0, 1))
    msg = cdr.decode(big, PoseStamped)
    assert isinstance(msg, PoseStamped)
    assert msg.header.stamp.sec == 12 and msg.pose.position.z == 3.0


@pytest.mark.ros
@pytest.mark.parametrize('raw', ['1', '0'])
def test_a_decoded_subscription_delivers_views_and_names_bad_bytes(rclpy_context, spin_until,
                                                                   monkeypatch, raw):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import qos_profile_sensor_data

    monkeypatch.setenv('CTR_RAW_SUBSCRIPTIONS', raw)
    node = rclpy.create_node('cdr_sub', context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    got, bad = [], []
    cdr.subscribe_decoded(node, JointState, '/cdr_test/joints', got.append,
                          qos_profile_sensor_data, on_bad=bad.append)
    pub = node.create_publisher(JointState, '/cdr_test/joints', qos_profile_sensor_data)
    try:
        assert spin_until(executor, lambda: pub.get_subscription_count() > 0)
        msg = _random_joint_state()
        msg.name, msg.position = ['a', 'b'], [1.5, -2.5]
        pub.publish(msg)
        assert spin_until(executor, lambda: got)
        want = cdr.JointStateView if raw == '1' else JointState
        assert isinstance(got[0], want)
        assert list(got[0].name) == ['a', 'b'] and list(got[0].position) == [1.5, -2.5]
        assert got[0].header.stamp == msg.header.stamp
        if raw == '1':                 # bytes that are no JointState: dropped, named
            pub.publish(b'\x00\x01\x00\x00\x01')
            assert spin_until(executor, lambda: bad)
            assert 'JointState' in str(bad[0]) and len(got) == 1
    finally:
        executor.shutdown()
        node.destroy_node()


@pytest.mark.parametrize('case', range(200))
def test_encoded_messages_read_back_by_rclpy_equal_their_fields(case):
    from rclpy.serialization import deserialize_message
    names = [_text(20) for _ in range(RNG.randint(0, 6))]
    frame = _text()
    encoder = cdr.JointStateEncoder(names, frame)
    sec, nanosec = RNG.randint(-2**31, 2**31 - 1), RNG.randint(0, 2**32 - 1)
    arrays = [[_value() for _ in names] if RNG.random() < 0.7 else [] for _ in range(3)]
    msg = deserialize_message(encoder.encode(sec, nanosec, *arrays), JointState)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (sec, nanosec)
    assert msg.header.frame_id == frame and list(msg.name) == names
    for got, want in zip((msg.position, msg.velocity, msg.effort), arrays):
        assert len(got) == len(want) and all(map(_same, got, want))
    # and the fast decoder reads the same bytes
    view = cdr.decode_joint_state(encoder.encode(sec, nanosec, *arrays))
    assert view.name == names and all(map(_same, view.position, arrays[0]))
    position, orientation = [_value() for _ in range(3)], [_value() for _ in range(4)]
    pose = deserialize_message(cdr.encode_pose_stamped(sec, nanosec, frame, position,
                                                       orientation), PoseStamped)
    assert pose.header.frame_id == frame and pose.header.stamp.nanosec == nanosec
    p, o = pose.pose.position, pose.pose.orientation
    assert all(map(_same, (p.x, p.y, p.z, o.x, o.y, o.z, o.w), position + orientation))
    force, torque = [_value() for _ in range(3)], [_value() for _ in range(3)]
    wrench = deserialize_message(cdr.encode_wrench_stamped(sec, nanosec, frame, force,
                                                           torque), WrenchStamped)
    f, t = wrench.wrench.force, wrench.wrench.torque
    assert all(map(_same, (f.x, f.y, f.z, t.x, t.y, t.z), force + torque))


def test_an_encoder_refuses_arrays_of_the_wrong_length():
    encoder = cdr.JointStateEncoder(['a', 'b'])
    with pytest.raises(cdr.CdrError, match='3 values for 2 names'):
        encoder.encode(0, 0, [1.0, 2.0, 3.0])
