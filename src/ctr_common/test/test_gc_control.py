"""The collector kept out of the loops: start-up objects frozen, every collection timed."""
from __future__ import annotations

import gc
import weakref

from ctr_common.gc_control import GcPauseMonitor, freeze_startup_objects


class _Cycle:
    """An object in a reference cycle: only the cyclic collector frees it."""

    def __init__(self):
        self.me = self


def test_frozen_objects_are_not_traversed_and_new_cycles_are_still_collected():
    gc.disable()                                 # only what the freeze itself does
    monitor = GcPauseMonitor().install()
    try:
        survivor = _Cycle()
        frozen = freeze_startup_objects()
        assert monitor.pauses().collections == (0, 0, 0)   # no pause of its own
        assert frozen == gc.get_freeze_count() > 0
        assert not any(obj is survivor for obj in gc.get_objects())   # out of every generation
        garbage = _Cycle()
        alive = weakref.ref(garbage)
        del garbage
        assert alive() is not None               # a cycle: reference counting cannot free it
        gc.collect()
        assert alive() is None                   # created after the freeze: still collected
        del survivor
    finally:
        monitor.remove()
        gc.enable()
        gc.unfreeze()


def test_monitor_counts_and_times_each_generation_until_removed():
    gc.disable()                                 # only the collections below
    monitor = GcPauseMonitor().install()
    try:
        gc.collect(0)
        gc.collect(2)
        gc.collect(2)
        pauses = monitor.pauses()
        assert pauses.collections == (1, 0, 2)
        assert 0.0 < pauses.longest_s[2] <= pauses.total_s[2]
        assert 'gen 2: 2 collections' in pauses.describe()
    finally:
        monitor.remove()
        gc.enable()
    gc.collect(2)
    assert monitor.pauses().collections[2] == 2  # removed: no longer counted
    assert monitor._callback not in gc.callbacks
