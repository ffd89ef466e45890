"""The in-process stream: one publisher per topic, every subscriber called in order."""
from __future__ import annotations

import pytest

from ctr_common import intra_process
from ctr_common.intra_process import IntraProcessError


def test_a_stream_delivers_to_its_subscribers_in_order_until_they_leave():
    stream = intra_process.advertise('/test/stream_a')
    try:
        assert intra_process.find('/test/stream_a') is stream
        assert intra_process.find('/test/other') is None
        got: list = []
        first = lambda *sample: got.append(('first', sample))      # noqa: E731
        second = lambda *sample: got.append(('second', sample))    # noqa: E731
        stream.subscribe(first)
        stream.subscribe(second)
        stream.deliver((1.0, 2.0, 3.0), 'z')
        assert got == [('first', ((1.0, 2.0, 3.0), 'z')), ('second', ((1.0, 2.0, 3.0), 'z'))]
        stream.unsubscribe(first)
        assert stream.subscriber_count == 1
        stream.deliver(4)
        assert got[-1] == ('second', (4,)) and len(got) == 3
    finally:
        intra_process.withdraw(stream)
    assert intra_process.find('/test/stream_a') is None


def test_a_bound_method_unsubscribes_by_equality():
    class Consumer:
        def __init__(self):
            self.samples = []

        def take(self, sample):
            self.samples.append(sample)

    stream = intra_process.LocalStream('/test/local')
    consumer = Consumer()
    stream.subscribe(consumer.take)
    stream.deliver(1)
    stream.unsubscribe(consumer.take)       # a new bound-method object, equal to the first
    stream.deliver(2)
    assert consumer.samples == [1] and stream.subscriber_count == 0


def test_a_second_publisher_of_a_topic_is_refused_naming_it():
    stream = intra_process.advertise('/test/stream_b')
    try:
        with pytest.raises(IntraProcessError, match='/test/stream_b: already advertised'):
            intra_process.advertise('/test/stream_b')
    finally:
        intra_process.withdraw(stream)
    intra_process.withdraw(intra_process.advertise('/test/stream_b'))   # free again


def test_withdrawing_a_replaced_stream_leaves_the_new_one():
    old = intra_process.advertise('/test/stream_c')
    intra_process.withdraw(old)
    new = intra_process.advertise('/test/stream_c')
    intra_process.withdraw(old)                  # the old publisher's late clean-up
    assert intra_process.find('/test/stream_c') is new
    intra_process.withdraw(new)


def test_a_latched_stream_hands_its_newest_sample_to_a_late_subscriber():
    stream = intra_process.LocalStream('/test/latched', latched=True)
    got: list = []
    stream.subscribe(lambda *s: got.append(('early', s)))    # nothing yet: nothing replayed
    assert got == []
    stream.deliver('v1')
    stream.deliver('v2')
    stream.subscribe(lambda *s: got.append(('late', s)))
    assert got == [('early', ('v1',)), ('early', ('v2',)), ('late', ('v2',))]
    plain = intra_process.LocalStream('/test/plain')
    plain.deliver('old')
    plain.subscribe(lambda *s: got.append(('plain', s)))
    assert got[-1][0] == 'late'             # a stream that is not latched replays nothing


class _FakePublisher:
    """What SharedPublisher uses of an rclpy Publisher: topic_name, publish, the count."""

    def __init__(self, topic: str, readers: int = 0):
        self.topic_name = topic
        self.readers = readers
        self.sent: list = []

    def get_subscription_count(self) -> int:
        return self.readers

    def publish(self, msg) -> None:
        self.sent.append(msg)


def test_a_shared_publisher_builds_the_dds_message_only_while_a_dds_reader_is_matched():
    dds = _FakePublisher('/test/shared_a')
    shared = intra_process.SharedPublisher(dds, check_s=1e-9)
    try:
        local: list = []
        assert intra_process.subscribe_local('/test/shared_a', local.append) is shared.stream
        built: list = []

        def build(value):
            built.append(value)
            return f'msg {value}'

        assert shared.publish(lambda: build(1), 'sample 1') is False
        assert local == ['sample 1'] and built == [] and dds.sent == []
        dds.readers = 1                     # a recorder in another process subscribes
        assert shared.publish(lambda: build(2), 'sample 2') is True
        assert local == ['sample 1', 'sample 2'] and dds.sent == ['msg 2']
        assert (shared.samples, shared.dds_published, shared.in_process_subscribers) == \
            (2, 1, 1)
    finally:
        shared.close()
    assert intra_process.find('/test/shared_a') is None


def test_ctr_in_process_0_makes_consumers_subscribe_over_dds(monkeypatch):
    shared = intra_process.SharedPublisher(_FakePublisher('/test/shared_b'))
    try:
        monkeypatch.setenv('CTR_IN_PROCESS', '0')
        assert intra_process.subscribe_local('/test/shared_b', print) is None
        assert shared.in_process_subscribers == 0
        monkeypatch.setenv('CTR_IN_PROCESS', '1')
        assert intra_process.subscribe_local('/test/shared_b', print) is shared.stream
    finally:
        shared.close()
