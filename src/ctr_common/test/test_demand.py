"""A stream is published while it has subscribers, looked up at most every check_s."""
import pytest

from ctr_common.demand import SubscriberDemand


class Publisher:
    def __init__(self):
        self.count = 0
        self.asked = 0

    def get_subscription_count(self):
        self.asked += 1
        return self.count


def test_asks_at_most_every_check_and_follows_the_subscribers():
    now = [0.0]
    publisher = Publisher()
    demand = SubscriberDemand(publisher, check_s=0.05, clock=lambda: now[0])
    assert not demand() and publisher.asked == 1
    publisher.count = 1                     # a subscriber appears
    now[0] = 0.03
    assert not demand() and publisher.asked == 1   # not asked again yet
    now[0] = 0.05
    assert demand() and publisher.asked == 2
    publisher.count = 0                     # it leaves
    now[0] = 0.09
    assert demand()                         # the last answer holds until the next look
    now[0] = 0.10
    assert not demand() and publisher.asked == 3


def test_check_period_must_be_positive():
    with pytest.raises(ValueError, match='check_s'):
        SubscriberDemand(Publisher(), check_s=0.0)
