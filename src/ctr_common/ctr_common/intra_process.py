"""A stream handed from node to node inside one process, without DDS (no rclpy).

rclpy has no intra-process communication: a message between two nodes of one container
(:mod:`ctr_common.container`) is still serialised, handed to DDS, taken and deserialised,
and at 1 kHz each node's share of that (publish, take, callback dispatch) costs more than
the control work it carries. This module is the in-process path a ROS 2 C++ container has
and rclpy lacks, for the one stream where it matters: a device's samples (the haptic
master's stylus pose) consumed by the loop they clock (teleop), the way ros2_control hands
a hardware interface's state to its controllers by a function call.

The publisher *advertises* a stream under its resolved topic name and keeps publishing the
topic to DDS for whoever subscribes there (other processes: a recorder, a probe); a
consumer in the same process *finds* the stream and subscribes a callback, which runs on
the publisher's thread for each sample. Nothing here knows ROS: names are plain strings.

Since session 14 the 240 Hz chain uses it too (:class:`SharedPublisher`: the measured tip
from sensor_ingest to the estimator and teleop, the estimator's model to teleop, when they
share the teleoperation container): each sample is handed over by a call, and built and
published to DDS only while a reader there is matched (:mod:`ctr_common.demand`). A
consumer that cannot find the stream (its publisher runs in another process, or is
constructed after it) subscribes over DDS as before, so the placement of the nodes changes
what a sample costs, never what arrives. ``CTR_IN_PROCESS=0`` in the environment makes
:func:`find` find nothing: every stream over DDS (for comparisons).
"""
from __future__ import annotations

from collections.abc import Callable
import os
import threading

from ctr_common.demand import DEFAULT_CHECK_S, SubscriberDemand
from ctr_models.errors import CtrInputError


class IntraProcessError(CtrInputError):
    """A stream advertised twice in one process, or a stream that does not exist."""


class LocalStream:
    """A stream's in-process subscribers; ``deliver`` calls each with the sample.

    A ``latched`` stream keeps its newest sample and hands it to a subscriber as it
    subscribes (the in-process counterpart of a transient-local topic).
    """

    def __init__(self, topic: str, latched: bool = False):
        self.topic = topic
        self.latched = latched
        self._latest: tuple | None = None
        self._callbacks: tuple[Callable[..., None], ...] = ()
        self._lock = threading.Lock()

    def subscribe(self, callback: Callable[..., None]) -> None:
        """Call ``callback(*sample)`` for every later sample (on the publisher's thread).

        On a latched stream that has a sample, ``callback`` is first called with it, here.
        """
        with self._lock:
            self._callbacks = self._callbacks + (callback,)
            latest = self._latest
        if latest is not None:
            callback(*latest)

    def unsubscribe(self, callback: Callable[..., None]) -> None:
        """Stop calling ``callback``; once this returns, no delivery to it has started.

        A delivery already running on the publisher's thread may still be finishing: a
        consumer that must not be called after this point guards its callback itself.
        """
        with self._lock:
            # ==, not is: each access to obj.method makes a new bound method, equal ones
            self._callbacks = tuple(c for c in self._callbacks if c != callback)

    @property
    def subscriber_count(self) -> int:
        """The number of in-process subscribers."""
        return len(self._callbacks)

    def deliver(self, *sample) -> None:
        """Call every subscriber with ``sample``, in subscription order."""
        if self.latched:
            self._latest = sample
        for callback in self._callbacks:    # a tuple: (un)subscribing swaps it whole
            callback(*sample)


_streams: dict[str, LocalStream] = {}
_registry_lock = threading.Lock()


def enabled() -> bool:
    """Tell whether consumers may take streams in-process (``CTR_IN_PROCESS`` is not 0)."""
    return os.environ.get('CTR_IN_PROCESS', '1') != '0'


def advertise(topic: str, latched: bool = False) -> LocalStream:
    """Return a new stream for ``topic``; raise IntraProcessError if it already has one."""
    with _registry_lock:
        if topic in _streams:
            raise IntraProcessError(f'{topic}: already advertised in this process (one '
                                    'in-process publisher per topic)')
        stream = _streams[topic] = LocalStream(topic, latched)
        return stream


def withdraw(stream: LocalStream) -> None:
    """Remove ``stream`` from the process (its publisher is gone); its subscribers stay."""
    with _registry_lock:
        if _streams.get(stream.topic) is stream:
            del _streams[stream.topic]


def find(topic: str) -> LocalStream | None:
    """Return the stream advertised for ``topic`` in this process, or None.

    None also while in-process delivery is disabled (:func:`enabled`).
    """
    if not enabled():
        return None
    with _registry_lock:
        return _streams.get(topic)


def subscribe_local(topic: str, callback: Callable[..., None]) -> LocalStream | None:
    """Subscribe ``callback`` to ``topic``'s stream in this process; return it, or None.

    None: no stream to take (its publisher is elsewhere): the caller subscribes over DDS.
    """
    stream = find(topic)
    if stream is not None:
        stream.subscribe(callback)
    return stream


class SharedPublisher:
    """A topic handed to this process's subscribers by a call, and to DDS while read there.

    ``publisher`` is the topic's rclpy Publisher (its ``topic_name`` names the stream).
    :meth:`publish` calls every in-process subscriber with the sample and builds and
    publishes the DDS message only while a DDS subscription is matched (looked up at most
    every ``check_s``), so a sample that only this process reads costs no serialization,
    no DDS and no other process's wake-up.
    """

    def __init__(self, publisher, latched: bool = False, check_s: float = DEFAULT_CHECK_S):
        self.publisher = publisher
        self.demand = SubscriberDemand(publisher, check_s)
        self.stream = advertise(publisher.topic_name, latched)
        self.samples = 0
        self.dds_published = 0

    @property
    def in_process_subscribers(self) -> int:
        """The number of subscribers that take the stream in this process."""
        return self.stream.subscriber_count

    def publish(self, build: Callable[[], object], *sample) -> bool:
        """Deliver ``sample`` in-process, then ``build()``'s message to DDS if it is read there.

        Returns whether the message went to DDS.
        """
        self.stream.deliver(*sample)
        return self.publish_if_read(build)

    def publish_if_read(self, build: Callable[[], object]) -> bool:
        """Publish ``build()``'s message to DDS if it is read there, with no in-process sample.

        For a publisher whose in-process sample costs something to make: while
        :attr:`in_process_subscribers` is 0 it need not be made. Returns whether the
        message went to DDS.
        """
        self.samples += 1
        if not self.demand():
            return False
        self.publisher.publish(build())
        self.dds_published += 1
        return True

    def publish_dds(self, msg) -> None:
        """Publish ``msg`` to DDS only (a late reader's catch-up), counted with the rest."""
        self.publisher.publish(msg)
        self.dds_published += 1

    def close(self) -> None:
        """Withdraw the stream (its publisher's node is being destroyed)."""
        withdraw(self.stream)
