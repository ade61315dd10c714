"""What a forked worker needs, shared by every stage that forks (report tasks, the search's
structure derivations): the CPUs this process may use, tqdm locks of the child's own, a
``multiprocessing`` pool's worker initializer (:func:`pool_worker_init`: SIGTERM's default
action), and the heap frozen for the cyclic garbage collector before a fork
(:func:`freeze_heap`).

Examples
--------
>>> available_cpus() >= 1
True
"""

from __future__ import annotations

import gc
import os
import sys

__all__ = [
    "available_cpus",
    "freeze_heap",
    "fresh_tqdm_locks",
    "heap_frozen",
    "pool_worker_init",
    "unfreeze_heap",
]


def available_cpus() -> int:
    """The number of CPUs this process may run on (at least 1).

    Examples
    --------
    >>> available_cpus() >= 1
    True
    """
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # not Linux
        return max(1, os.cpu_count() or 1)


def fresh_tqdm_locks() -> None:  # pragma: no cover - child process
    """New thread locks for tqdm in a forked child.

    A thread of the parent (tqdm's monitor, a progress bar) may hold tqdm's write lock at
    the fork; the child's copy would then stay locked and its first bar would wait forever.
    And a worker stopped by its time limit must not leave tqdm's process-shared lock held.

    Examples
    --------
    >>> fresh_tqdm_locks()  # harmless in a parent too (its bars get new locks)
    """
    import threading

    std = sys.modules.get("tqdm.std")
    if std is not None:
        # the inherited multiprocessing lock is shared with the parent: a worker stopped
        # while holding it would lock every later bar of the parent; a worker's bars are
        # its own, so it takes only a thread lock of its own
        std.TqdmDefaultWriteLock.mp_lock = None
        std.TqdmDefaultWriteLock.th_lock = threading.RLock()
        std.tqdm.set_lock(std.TqdmDefaultWriteLock())
        std.tqdm.monitor_interval = 0  # no monitor thread in a short-lived worker


def pool_worker_init() -> None:  # pragma: no cover - child process
    """Initializer of a ``multiprocessing`` pool's forked workers: SIGTERM back to its
    default action, and tqdm locks of the worker's own (:func:`fresh_tqdm_locks`).

    A forked worker inherits the parent's Python-level SIGTERM handler (the report's
    folder sets one: SIGTERM -> ``SystemExit``).  ``Pool.terminate`` (``with Pool(...)``
    ends with it) stops idle workers with SIGTERM; a Python handler runs only when the
    worker's main thread next checks for signals, and a worker that was about to block on
    the task queue's lock when the signal came does not: it waits on the lock for ever and
    the parent's ``join`` with it (seen once: ``bondpbc reproduce`` stuck in
    ``derive_structures``'s pool, one idle worker alive in ``SemLock.__enter__`` 10 minutes
    after the pool's SIGTERM; a SIGTERM sent by hand then ended it).  With the default
    action the kernel ends the worker whatever it is doing.  The report's own workers
    do the same (:mod:`bondpbc.report.tasks`).

    Examples
    --------
    >>> import multiprocessing as mp, signal
    >>> with mp.get_context("fork").Pool(1, initializer=pool_worker_init) as pool:
    ...     pool.apply(signal.getsignal, (signal.SIGTERM,)) == signal.SIG_DFL
    True
    """
    import signal

    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    fresh_tqdm_locks()


def freeze_heap() -> None:
    """Move every object alive now out of the cyclic collector's reach (``gc.freeze``).

    Called by a parent just before it forks a worker.  A collection of the oldest
    generation visits every tracked object: in a report process (modules, sympy caches, the
    preloaded designs and search structures) that is 0.15-0.2 CPU s each time, in the
    parent and again in every forked worker, which also writes to each object's header and
    so copies every page of the inherited heap (measured: 1.5 CPU s of collection over a
    warm ``bondpbc reproduce`` across its processes, 0.3 with the heap frozen before each
    fork).  These objects live as long as the run anyway; what is made later is collected
    as usual.  Python's documentation recommends this before ``fork`` (``gc.freeze``).
    Constant time; :func:`unfreeze_heap` gives the objects back to the collector.

    Examples
    --------
    >>> freeze_heap()
    >>> heap_frozen()
    True
    >>> unfreeze_heap()
    >>> heap_frozen()
    False
    """
    gc.freeze()


def heap_frozen() -> bool:
    """Whether any object is frozen (``gc.get_freeze_count() > 0``: it walks the frozen
    objects, milliseconds for a large heap; ask once, not per fork).

    Examples
    --------
    >>> unfreeze_heap()
    >>> heap_frozen()
    False
    """
    return gc.get_freeze_count() > 0


def unfreeze_heap() -> None:
    """Give the objects frozen by :func:`freeze_heap` back to the collector (``gc.unfreeze``:
    into its oldest generation, collected at its next full collection).

    Examples
    --------
    >>> unfreeze_heap()
    >>> gc.get_freeze_count()
    0
    """
    gc.unfreeze()
