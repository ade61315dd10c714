"""The cyclic garbage collector paused for a block of bulk work (:func:`no_gc`), or set for
one long run (:func:`long_run`).

Used where a step allocates many long-lived objects at once: ``to_ph`` building a large
model out of sympy objects (each collection of the oldest generation visits every live
object, so with the collector on the cost grows faster than the model), and the report's
figures in a forked worker (a full collection there walks the whole inherited heap).

Examples
--------
>>> with no_gc():
...     gc.isenabled()
False
"""

from __future__ import annotations

import gc
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["long_run", "no_gc"]


@contextmanager
def no_gc() -> Iterator[None]:
    """Pause Python's cyclic garbage collector for a block of bulk work.

    Building a large model allocates hundreds of thousands of sympy objects; each
    collection of the oldest generation visits every live object, so with the collector
    on the total cost grows faster than the model.  The previous state is restored on
    exit (also on an exception); reference counting still frees everything acyclic.

    Examples
    --------
    >>> with no_gc():
    ...     gc.isenabled()
    False
    >>> gc.isenabled()
    True
    """
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


@contextmanager
def long_run(young: int = 10_000) -> Iterator[None]:
    """The collector set for one long run of bulk work (``bondpbc reproduce``), as it was
    on exit.

    What is alive on entry (the imports, the models) is frozen (``gc.freeze``): it lives
    as long as the run, and no full collection walks it, here or in a worker forked
    later.  Young collections run every ``young`` net allocations instead of every 700:
    the run makes millions of short-lived sympy objects.  Measured over a warm
    ``bondpbc reproduce`` (``bench/gc_reproduce.py``, parent and workers): collector CPU
    1.5-1.6 s before the freezes, 0.31-0.33 s with them, 0.19-0.22 s with ``young``
    10 000 as well.  On exit the threshold is restored and, unless the heap was frozen
    on entry, the objects are given back to the collector.

    Examples
    --------
    >>> before = gc.get_threshold()
    >>> with long_run(5000):
    ...     gc.get_threshold()[0], gc.get_freeze_count() > 0
    (5000, True)
    >>> gc.get_threshold() == before, gc.get_freeze_count()
    (True, 0)
    """
    from bondpbc._fork import freeze_heap, heap_frozen, unfreeze_heap

    frozen = heap_frozen()  # walks the frozen objects: asked once
    old = gc.get_threshold()
    freeze_heap()
    gc.set_threshold(young, *old[1:])
    try:
        yield
    finally:
        gc.set_threshold(*old)
        if not frozen:
            unfreeze_heap()
