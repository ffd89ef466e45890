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
