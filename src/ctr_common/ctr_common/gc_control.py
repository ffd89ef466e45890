"""Keep Python's cyclic garbage collector out of the loops' deadlines.

A full collection (generation 2) traverses every container object the process tracks,
holding the GIL: every thread of the process waits, the 1 kHz and motor loops included.
With rclpy, numpy, scipy and the models imported a node tracks about 88,000 objects, and
one full collection of them took 38-40 ms on this machine (three in a row, idle; a
generation-1 collection 0.9 ms). CPython starts one whenever enough objects have survived
the younger generations, which is often during start-up and, in a running node, whenever
the young objects that survived add up to a quarter of the old ones.

:func:`freeze_startup_objects` (``gc.freeze()``, Python >= 3.7) moves every object alive
after start-up into a permanent generation that no collection traverses; a full collection
afterwards walks only what was created since (0.006 ms right after the freeze, same
process). Objects that the frozen ones drop later are still freed by reference counting;
only reference cycles among frozen objects are never collected, and start-up objects
(modules, classes, parsed configuration, the nodes themselves) live for the whole process.
The freeze does not collect first (see :func:`freeze_startup_objects`).

:class:`GcPauseMonitor` times every collection through ``gc.callbacks`` so that a node can
say what the collector cost it (the node runner prints it when the node stops).
"""
from __future__ import annotations

from dataclasses import dataclass
import gc
import time


def freeze_startup_objects() -> int:
    """Freeze every object alive now; return how many are frozen.

    No collection first: it would be the very pause this avoids (a container's first
    node runs its loop thread while the second is built; a ``gc.collect()`` here held the
    GIL 45-60 ms in py-spy's samples and the master's servo thread overslept by as
    much). Start-up garbage in reference cycles is frozen with the rest, once.
    """
    gc.freeze()
    return gc.get_freeze_count()


def unfreeze_objects() -> None:
    """Give the frozen objects back to the collector and collect (the loops have stopped)."""
    gc.unfreeze()
    gc.collect()


@dataclass(frozen=True)
class GcPauses:
    """Collections per generation (0, 1, 2) and the longest and total pause of each (s)."""

    collections: tuple[int, int, int]
    longest_s: tuple[float, float, float]
    total_s: tuple[float, float, float]

    def describe(self) -> str:
        """Return one line for a person: counts and pauses per generation, in ms."""
        parts = [f'gen {g}: {self.collections[g]} collections, longest '
                 f'{self.longest_s[g] * 1e3:.2f} ms, total {self.total_s[g] * 1e3:.1f} ms'
                 for g in range(3)]
        return '; '.join(parts)


class GcPauseMonitor:
    """Time every garbage collection of this process while installed.

    The callbacks run in the thread that triggered the collection, with the GIL held,
    so the counters need no lock of their own.
    """

    def __init__(self) -> None:
        self._started: float | None = None
        self._count = [0, 0, 0]
        self._longest = [0.0, 0.0, 0.0]
        self._total = [0.0, 0.0, 0.0]

    def install(self) -> GcPauseMonitor:
        """Start timing collections; return self."""
        if self._callback not in gc.callbacks:
            gc.callbacks.append(self._callback)
        return self

    def remove(self) -> None:
        """Stop timing collections (the figures so far stay)."""
        if self._callback in gc.callbacks:
            gc.callbacks.remove(self._callback)

    def pauses(self) -> GcPauses:
        """Return the figures since :meth:`install`."""
        return GcPauses(tuple(self._count), tuple(self._longest), tuple(self._total))

    def _callback(self, phase: str, info: dict) -> None:
        if phase == 'start':
            self._started = time.perf_counter()
            return
        if self._started is None:         # installed during a collection
            return
        pause = time.perf_counter() - self._started
        self._started = None
        generation = min(max(int(info.get('generation', 2)), 0), 2)
        self._count[generation] += 1
        self._total[generation] += pause
        self._longest[generation] = max(self._longest[generation], pause)
