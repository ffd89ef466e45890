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
"""
from __future__ import annotations

from collections.abc import Callable
import threading

from ctr_models.errors import CtrInputError


class IntraProcessError(CtrInputError):
    """A stream advertised twice in one process, or a stream that does not exist."""


class LocalStream:
    """A stream's in-process subscribers; ``deliver`` calls each with the sample."""

    def __init__(self, topic: str):
        self.topic = topic
        self._callbacks: tuple[Callable[..., None], ...] = ()
        self._lock = threading.Lock()

    def subscribe(self, callback: Callable[..., None]) -> None:
        """Call ``callback(*sample)`` for every later sample (on the publisher's thread)."""
        with self._lock:
            self._callbacks = self._callbacks + (callback,)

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
        for callback in self._callbacks:    # a tuple: (un)subscribing swaps it whole
            callback(*sample)


_streams: dict[str, LocalStream] = {}
_registry_lock = threading.Lock()


def advertise(topic: str) -> LocalStream:
    """Return a new stream for ``topic``; raise IntraProcessError if it already has one."""
    with _registry_lock:
        if topic in _streams:
            raise IntraProcessError(f'{topic}: already advertised in this process (one '
                                    'in-process publisher per topic)')
        stream = _streams[topic] = LocalStream(topic)
        return stream


def withdraw(stream: LocalStream) -> None:
    """Remove ``stream`` from the process (its publisher is gone); its subscribers stay."""
    with _registry_lock:
        if _streams.get(stream.topic) is stream:
            del _streams[stream.topic]


def find(topic: str) -> LocalStream | None:
    """Return the stream advertised for ``topic`` in this process, or None."""
    with _registry_lock:
        return _streams.get(topic)
