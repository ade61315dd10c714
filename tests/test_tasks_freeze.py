"""The report pool freezes the heap for the cyclic collector while it is open (issue 11):
a worker inherits the parent's objects frozen, so its full collections do not walk them."""

from __future__ import annotations

import gc

import pytest

from bondpbc._fork import freeze_heap, heap_frozen, unfreeze_heap
from bondpbc.report.tasks import Task, TaskPool


def _frozen_and_collect() -> tuple[int, int]:
    """In a worker: the inherited frozen count, and the objects a full collection visits
    (``gc.get_objects()`` lists the tracked, unfrozen ones)."""
    return gc.get_freeze_count(), len(gc.get_objects())


def test_pool_freezes_while_open_and_gives_back_on_exit() -> None:
    unfreeze_heap()
    assert gc.get_freeze_count() == 0
    with TaskPool(workers=1) as pool:
        assert gc.get_freeze_count() > 0  # frozen from the pool's start
        pool.submit(Task("w", _frozen_and_collect, ()))
        got = pool.result("w")
    assert gc.get_freeze_count() == 0  # back to the collector when the pool closes
    if got.here:  # no fork on this platform: ran in this process
        pytest.skip("fork is not available here")
    assert got.ok, got.message
    child_frozen, child_tracked = got.value
    # the child inherited the heap frozen before its fork: the objects a full collection
    # walks there are fewer than the frozen ones
    assert child_frozen > 0
    assert child_tracked < child_frozen


def test_objects_made_after_a_freeze_are_collected() -> None:
    class Node:
        pass

    freeze_heap()
    try:
        a, b = Node(), Node()
        a.other, b.other = b, a  # type: ignore[attr-defined]
        del a, b
        assert gc.collect() >= 2  # the cycle made after the freeze is found and freed
    finally:
        unfreeze_heap()


def test_a_pool_leaves_a_freeze_it_did_not_start() -> None:
    unfreeze_heap()
    freeze_heap()  # the caller's own freeze
    assert heap_frozen()
    try:
        with TaskPool(workers=1) as pool:
            pool.submit(Task("w", len, ("ab",)))
            assert pool.result("w").value == 2
        assert gc.get_freeze_count() > 0  # still the caller's
    finally:
        unfreeze_heap()
    with TaskPool(workers=1):  # this one starts the freeze ...
        with TaskPool(workers=1):
            pass
        assert gc.get_freeze_count() > 0  # ... and the inner pool does not end it
    assert gc.get_freeze_count() == 0
