"""Publish a stream only while somebody reads it (no rclpy).

A sample nobody takes still costs its publisher the message's construction and rclpy's
publish (about 0.1 ms here), and the stack publishes several streams at 240-1000 Hz that the
default bring-up does not read (``/ctr/base_wrench`` without a shape estimator, the stylus
stream once teleop takes it in-process). :class:`SubscriberDemand` asks the publisher for
its matched subscriptions at most every ``check_s`` (a recorder or a late subscriber gets
the stream within that time) and answers from the last answer in between.
"""
from __future__ import annotations

from collections.abc import Callable
import time

__all__ = ['DEFAULT_CHECK_S', 'SubscriberDemand']

DEFAULT_CHECK_S = 0.05


class SubscriberDemand:
    """Tell whether ``publisher`` (an rclpy Publisher) has a matched subscription."""

    def __init__(self, publisher, check_s: float = DEFAULT_CHECK_S,
                 clock: Callable[[], float] = time.monotonic):
        if not check_s > 0:
            raise ValueError(f'check_s must be > 0, got {check_s!r}')
        self.publisher = publisher
        self.check_s = check_s
        self.clock = clock
        self.subscribers = 0
        self._next_check = -float('inf')

    def __call__(self) -> bool:
        """Tell whether the last look (at most ``check_s`` ago) found a subscriber."""
        now = self.clock()
        if now >= self._next_check:
            self._next_check = now + self.check_s
            self.subscribers = self.publisher.get_subscription_count()
        return self.subscribers > 0
