"""The cyclic garbage collector paused for a block of bulk work (:func:`no_gc`).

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

__all__ = ["no_gc"]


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
