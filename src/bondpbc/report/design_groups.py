"""Design specs on one plant structure run in one worker, one after the other.

Specs whose plants have the same symbolic structure (states, ``H``, ``J``, ``R``, ``g``,
inputs and feedthrough; parameter values may differ, as for the quarter car's two sets)
make the same symbolic steps: run in one process, the later designs find the plant's
expressions in sympy's cache instead of rebuilding them (measured, the report's 11 specs:
2.43 -> 2.03 CPU s in all, every design equal).  Each spec keeps its own time limit,
counted from its own start: a ``SIGALRM`` in the worker (as :mod:`bondpbc.designs.budget`,
whose inner limits nest inside it) stops that spec alone, the next one then runs.

Examples
--------
>>> group_specs(["a", "b", "c"], [None, None, None], max_size=2)
[[0], [1], [2]]
>>> with_time_limit(5.0, sum, [1, 2])
3
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

from bondpbc.errors import BondPBCError

__all__ = ["SpecTimeout", "design_group_task", "group_specs", "with_time_limit"]

T = TypeVar("T")


class SpecTimeout(BaseException):
    """A spec went past its time limit in a group worker (a ``BaseException``, so that no
    ``except Exception`` inside the engine or sympy swallows it).

    Examples
    --------
    >>> issubclass(SpecTimeout, Exception)
    False
    """


def with_time_limit(seconds: float | None, fn: Callable[..., T], *args: Any) -> T:
    """``fn(*args)``, stopped by :class:`SpecTimeout` after ``seconds`` of wall time.

    :func:`bondpbc.designs.budget.alarm_call` (a repeating ``SIGALRM``; main thread only,
    the previous handler restored after the call); with ``seconds`` None, no limit.

    Examples
    --------
    >>> import time
    >>> try:
    ...     with_time_limit(0.05, time.sleep, 5.0)
    ... except SpecTimeout:
    ...     print("stopped")
    stopped
    """
    from bondpbc.designs.budget import alarm_call

    if seconds is None:
        return fn(*args)
    return alarm_call(seconds, SpecTimeout, fn, *args)


def _structure_key(spec: Any) -> Any:
    """What makes two specs' symbolic work the same: their plant's structure (None when the
    plant cannot be derived: that spec runs alone and its worker says why)."""
    from bondpbc.designs.engine import plant_of

    if spec is None:
        return None
    try:
        p, _ = plant_of(spec)
    except BondPBCError:
        return None
    return (p.states, p.H, p.J, p.R, p.g, p.inputs, p.P, p.S, p.N)


def group_specs(labels: Sequence[str], specs: Sequence[Any], max_size: int) -> list[list[int]]:
    """Indices of ``specs`` grouped by plant structure, in order, at most ``max_size`` per
    group (so that the groups still spread over the workers); a spec that does not load
    (None) is a group of its own.

    Examples
    --------
    >>> from bondpbc.designs import load_spec
    >>> names = ["quarter_car_es", "coupled_masses_es", "quarter_car_table51_lmi"]
    >>> group_specs(names, [load_spec(n) for n in names], max_size=4)
    [[0, 2], [1]]
    """
    groups: dict[Any, list[list[int]]] = {}
    out: list[list[int]] = []
    for i, spec in enumerate(specs):
        key = _structure_key(spec)
        if key is None:
            out.append([i])
            continue
        open_ = groups.setdefault(key, [])
        if open_ and len(open_[-1]) < max(1, max_size):
            open_[-1].append(i)
        else:
            open_.append([i])
            out.append(open_[-1])
    return out


def max_group_size(n_specs: int, workers: int) -> int:
    """Specs per group so that every worker gets a group: ``ceil(n / workers)``.

    Examples
    --------
    >>> max_group_size(11, 2), max_group_size(1, 2)
    (6, 1)
    """
    return max(1, math.ceil(n_specs / max(1, workers)))


def design_group_task(
    sources: Sequence[Any], timeout: float | None, task: Callable[[Any], dict[str, Any]]
) -> list[dict[str, Any]]:
    """``task(source)`` for each source in turn, each under its own ``timeout``: one
    plain-data dict each, as a lone task gives (``status`` ``"timeout"`` or ``"error"``
    with the message the task pool would give).

    Examples
    --------
    >>> [r["status"] for r in design_group_task([1, "x"], 5.0, lambda s: {"v": s + 1})]
    ['ok', 'error']
    """
    out: list[dict[str, Any]] = []
    for source in sources:
        t0 = time.perf_counter()
        c0 = time.process_time()
        try:
            got = {"status": "ok", **with_time_limit(timeout, task, source)}
        except SpecTimeout:
            got = {"status": "timeout", "message": f"did not finish within {timeout:g} s"}
        except Exception as exc:  # reported as the spec's outcome, as a lone task's
            got = {"status": "error", "message": f"{type(exc).__name__}: {exc}"}
        got.setdefault("seconds", time.perf_counter() - t0)
        got["cpu_seconds"] = time.process_time() - c0
        out.append(got)
    return out
