"""Where a run's time went: sections timed by a :class:`Clock`, printed by
:func:`timing_lines` (``report.json["timings"]``, the summary and the report's last lines).

Examples
--------
>>> timing_lines({"here": {"bump runs": 0.5}})
['time here: bump runs 0.5 s']
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

__all__ = ["Clock", "timing_lines"]


class Clock:
    """Wall time of named sections of a run, summed per name, in the order they first ran.

    Examples
    --------
    >>> c = Clock()
    >>> with c.section("a"):
    ...     pass
    >>> list(c.parts), c.parts["a"] >= 0.0
    (['a'], True)
    """

    def __init__(self, between: Callable[[], None] | None = None) -> None:
        #: called as each section starts and ends (e.g. ``TaskPool.poll``: queued work
        #: started on a core a finished task left free, not only at the next wait)
        self.between = between
        self.parts: dict[str, float] = {}
        #: CPU time (user + system) of this process in each section, by name
        self.cpu: dict[str, float] = {}
        #: ``time.perf_counter()`` when the clock was made: the origin of ``spans``
        self.origin = time.perf_counter()
        #: each section's first start and last end, in seconds after ``origin``
        self.spans: dict[str, tuple[float, float]] = {}

    @contextmanager
    def section(self, name: str) -> Iterator[None]:
        """Time the ``with`` block under ``name`` (added to earlier blocks of that name)."""
        if self.between is not None:
            self.between()
        t0, c0 = time.perf_counter(), time.process_time()
        try:
            yield
        finally:
            t1 = time.perf_counter()
            self.parts[name] = self.parts.get(name, 0.0) + t1 - t0
            self.cpu[name] = self.cpu.get(name, 0.0) + time.process_time() - c0
            first = self.spans.get(name, (t0 - self.origin, 0.0))[0]
            self.spans[name] = (first, t1 - self.origin)
            if self.between is not None:
                self.between()


def timing_lines(timings: dict[str, Any]) -> list[str]:
    """Where the run's time went, as text: this process's sections (longest first) and the
    worker tasks (grouped by kind: ``design:*``, ``iso:*``, ...), from ``data["timings"]``.

    Examples
    --------
    >>> t = {"here": {"bump runs": 1.25, "closed loops": 0.5},
    ...      "workers": {"design:a": 2.0, "design:b": 1.0, "figures": 3.0}}
    >>> for line in timing_lines(t):
    ...     print(line)
    time here: bump runs 1.2 s, closed loops 0.5 s
    time in workers: design (2 tasks) 3.0 s, figures 3.0 s
    >>> timing_lines({"here_cpu": {"bumps": 0.5}, "workers_cpu": {"figures": 1.0}})
    ['CPU time: here 0.5 s (in the sections above), workers 1.0 s, together 1.5 s']
    """
    out = []
    here = timings.get("here", {})
    if here:
        parts = sorted(here.items(), key=lambda kv: -kv[1])
        out.append("time here: " + ", ".join(f"{k} {v:.1f} s" for k, v in parts))
    kinds: dict[str, list[float]] = {}
    for name, sec_ in timings.get("workers", {}).items():
        kinds.setdefault(name.split(":")[0], []).append(float(sec_))
    if kinds:
        parts2 = sorted(kinds.items(), key=lambda kv: (-sum(kv[1]), kv[0]))
        out.append(
            "time in workers: "
            + ", ".join(
                f"{k} ({len(v)} tasks) {sum(v):.1f} s" if len(v) > 1 else f"{k} {v[0]:.1f} s"
                for k, v in parts2
            )
        )
    cpu_here = sum(float(v) for v in timings.get("here_cpu", {}).values())
    cpu_workers = sum(float(v) for v in timings.get("workers_cpu", {}).values())
    if cpu_here or cpu_workers:
        out.append(
            f"CPU time: here {cpu_here:.1f} s (in the sections above), workers "
            f"{cpu_workers:.1f} s, together {cpu_here + cpu_workers:.1f} s"
        )
    return out
