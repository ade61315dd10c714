"""What a first run of ``reproduce`` compiles, and the tasks that compile it once, first.

On a first run (numba's cache empty) the report's compiled code -- the RODAS solver and
the system interpreter (``sim._numba``, ``sim._interp``), the exact linear solver
(``sim._expm``, ``sim._propagate``, ``sim._peak``, ``sim.linear``) and, when the run
searches, the design search's quarter-car lane kernel (``search._qc_lanes``) -- would
otherwise be compiled by whichever process meets it first, several at once (measured on
a cold run before this module: the parent compiling the linear solver during its bump
runs while a search worker compiled it too for its kernel).  Here each group missing
from the cache gets one task, queued before any other work, that compiles it and writes
it to numba's cache; the tasks that need a group name it in ``Task.after`` and load it
from the cache.  A warm run finds every group cached and queues none.

Examples
--------
>>> sorted(GROUPS)
['linear', 'search', 'solver']
>>> all(isinstance(cached(g), bool) for g in GROUPS)
True
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from bondpbc.report.tasks import Task, TaskPool
from bondpbc.sim._numba_cache import fresh_in_cache

__all__ = ["GROUPS", "NEEDS", "cached", "fresh_in_cache", "submit_compilations"]

_PKG = Path(os.path.abspath(__file__)).parents[1]  # as numba names the sources

#: group -> the functions ``(module file under bondpbc/, qualified name)`` that numba
#: must hold, fresh, in its cache for the group to count as compiled
GROUPS: dict[str, tuple[tuple[str, str], ...]] = {
    "solver": (("sim/_numba.py", "_rodas_core"), ("sim/_interp.py", "interpret")),
    "linear": (
        ("sim/_expm.py", "expm_pade13"),
        ("sim/_propagate.py", "_solve_all"),
        ("sim/_peak.py", "_refine"),
        ("sim/linear.py", "bounded"),
    ),
    "search": (
        ("search/_qc_lanes.py", "lane_kernel"),
        ("search/_score.py", "penalised_raw"),
        ("search/_single_kernel.py", "checks_hold"),
    ),
}
#: group -> the groups whose compiled code it calls (their task runs first)
NEEDS: dict[str, tuple[str, ...]] = {"search": ("linear",)}


def cached(group: str) -> bool:
    """Whether numba's on-disk cache holds every function of ``group`` (see :data:`GROUPS`),
    fresh for this numba and these sources.

    Examples
    --------
    >>> cached("no_such_group")
    Traceback (most recent call last):
    ...
    KeyError: 'no_such_group'
    """
    return all(fresh_in_cache(_PKG / f, name) for f, name in GROUPS[group])


def compile_solver() -> None:
    """Compile (and cache) the RODAS integrator and the system interpreter: both have
    one signature each, compiled by loading them (no simulation: the model, its
    equations and its program built here would be thrown away with the task's process,
    about 1 CPU s measured).

    Examples
    --------
    >>> compile_solver()  # doctest: +SKIP
    """
    from bondpbc.sim._solver_cache import _rodas

    _rodas()  # the integrator for its one signature (sim._numba._core)
    import bondpbc.sim._interp  # noqa: F401  (compiled for KERNEL_SIG on import)


def compile_linear() -> None:
    """Compile (and cache) the exact linear solver: a short passive bump run.

    Examples
    --------
    >>> compile_linear()  # doctest: +SKIP
    """
    from bondpbc.cases import suspension
    from bondpbc.sim import HalfSineBump, simulate

    loop = suspension.passive_loop("appendix")
    simulate(loop, (0.0, 0.5), inputs={"vin": HalfSineBump(0.05, 1.0, 10.0)})


def compile_search() -> None:
    """Compile (and cache) the design search's compiled code: the quarter-car lane kernel
    and the optimisers' penalised cost (:func:`bondpbc.search._score.penalised_raw`), by
    :func:`bondpbc.search.engine.warm` of the bundled comfort problem cut to one short
    bump and one short road (the same argument types as a real search); if that fails
    (an API changed), each search compiles them itself, as before.

    Examples
    --------
    >>> compile_search()  # doctest: +SKIP
    """
    from dataclasses import replace

    try:
        from bondpbc.search.engine import warm
        from bondpbc.search.problem import Bump, Road, load_problem

        p = load_problem("quarter_car_comfort")
        tiny = (Bump("bump", 0.05, 1.0, 10.0, 0.2), Road("road", "C", 20.0, 2.0, 0, 0.1))
        warm(replace(p, scenarios=tiny, generators=()))
    except Exception:  # the search compiles its code on its own then
        pass


_COMPILERS = {"solver": compile_solver, "linear": compile_linear, "search": compile_search}


def submit_compilations(
    pool: TaskPool, groups: Sequence[str] = tuple(GROUPS), first: bool = False
) -> dict[str, str]:
    """Queue one compile task per group of ``groups`` missing from numba's cache (after
    the tasks of the groups it calls, :data:`NEEDS`; ``first``: ahead of the tasks
    already queued); ``group -> task name`` of those queued (empty on a warm run).

    Examples
    --------
    >>> with TaskPool(1) as pool:
    ...     names = submit_compilations(pool, ["linear"])  # doctest: +SKIP
    """
    names: dict[str, str] = {}
    tasks = []
    for group in groups:
        if not cached(group):
            names[group] = f"compile:{group}"
            after = tuple(names[g] for g in NEEDS.get(group, ()) if g in names)
            tasks.append(Task(names[group], _COMPILERS[group], after=after))
    pool.submit_all(tasks, first=first)
    return names
