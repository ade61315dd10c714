"""Every number of the report and its figures, once the design engine's workers are
queued: the compilations of a first run, the closed loops, roads, bumps, searches,
figures, traction, tables and notes (:func:`report_data`).

:func:`bondpbc.report.reproduce.reproduce` queues the design engine first, from a
process that has imported only what the engine needs, and imports this module after:
the engine's workers fork while this process is still importing the rest (numba,
matplotlib, the searches, the simulator), so that a second core works from the start.

Examples
--------
>>> from bondpbc.report.compute import SETS
>>> SETS
('appendix', 'table51')
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from bondpbc.cases import suspension, traction
from bondpbc.ph.closed_loop import ClosedLoop
from bondpbc.report import baselines as bl
from bondpbc.report import figures, runs
from bondpbc.report import sections as sec
from bondpbc.report.claims import claims, invariant_ranges
from bondpbc.report.design_search import SEARCH_PROBLEMS, prepare, search_all
from bondpbc.report.designs import ENGINE_SPECS, collect_designs
from bondpbc.report.notes import notes
from bondpbc.report.reproduce import provenance
from bondpbc.report.schedule import submit_compilations
from bondpbc.report.sections import SETS
from bondpbc.report.tables import REDUCTION_TOLERANCE, table51_rows
from bondpbc.report.tasks import Task, TaskPool
from bondpbc.report.timings import Clock
from bondpbc.search import DesignProblem

__all__ = ["SEARCH_PROBLEMS", "SETS", "queue_compilations", "report_data"]


def _start_search(
    pool: TaskPool, search: Sequence[str | DesignProblem], after: tuple[str, ...]
) -> list[str]:
    """Derive the searches' edit structures here (once, in a fork pool over the CPUs: the
    search workers, forked after, inherit them), then queue one search per problem ahead
    of the queue (the longest work), each after the tasks in ``after``.

    (Derived in this process alone while a first run compiles, the cold run was slower
    on the shared machine, measured: fewer runnable processes, a smaller share of it.)"""
    if not search:
        return []
    prepare(search, kernels=not after)  # kernels being compiled (after): not loaded here
    names = [f"search:{i}" for i in range(len(search))]
    tasks = [Task(n, search_all, ((p,),), after=after) for n, p in zip(names, search, strict=True)]
    pool.submit_all(tasks, first=True)  # all queued before a free worker takes any
    return names


def _numba_registries() -> None:
    """numba's typing and lowering registries, built here once: what the first compiled
    call of a process builds otherwise (0.2 CPU s, measured), and this process makes
    compiled calls anyway (the bump runs).  Built before the workers fork, each shares
    them (measured before: the ISO 8608 worker forked before this process's first
    compiled call built its own, as does each compile task of a first run)."""
    from numba.core.registry import cpu_target

    cpu_target.typing_context.refresh()
    cpu_target.target_context.refresh()


def _loops() -> tuple[dict[str, dict[str, ClosedLoop]], dict[str, str]]:
    loops = {s: suspension.baselines(s) for s in SETS}
    rules: dict[str, str] = {}
    for s in SETS:  # the default groundhook is unstable on the appendix plant: also retuned
        gh = suspension.groundhook_baseline(s)
        loops[s]["groundhook_tuned"] = gh.loop
        rules[s] = f"c_gh = {gh.gain:.6g} N s/m by the rule: {gh.rule}"
    return loops, rules


def _search_data(pool: TaskPool, names: Sequence[str]) -> dict[str, Any]:
    if not names:
        return {"skipped": "not asked for (reproduce(search=()) / bondpbc reproduce --no-search)"}
    problems: list[dict[str, Any]] = []
    for name in names:
        got = pool.result(name)
        if not got.ok:
            return {"skipped": f"the search failed: {got.message}"}
        problems += got.value
    failed = [p for p in problems if "error" in p]
    if failed:
        return {
            "skipped": "the search failed: "
            + "; ".join(f"{p['problem']}: {p['error']}" for p in failed)
        }
    return {"problems": problems}


def queue_compilations(pool: TaskPool, search: bool) -> dict[str, str]:
    """numba's registries built here (before the workers below fork: each shares them),
    then on a first run one compile task per group of compiled code, ahead of the queue;
    ``group -> task name`` of those queued (empty on a warm run).

    Examples
    --------
    >>> with TaskPool(1) as pool:  # doctest: +SKIP
    ...     queue_compilations(pool, search=True)
    {}
    """
    _numba_registries()
    groups = ["solver", "linear"] + (["search"] if search else [])
    return submit_compilations(pool, groups, first=True)


def report_data(
    pool: TaskPool,
    clock: Clock,
    bar: Any,
    work: Path,
    search: Sequence[str | DesignProblem],
    labels: Sequence[str],
    compiling: dict[str, str],
) -> tuple[dict[str, Any], list[str]]:
    """The report's data and figure files (written into ``work``), the design engine's
    ``labels`` already queued in ``pool`` and the compile tasks ``compiling``.

    See :func:`bondpbc.report.reproduce._compute` for what runs where.  ``bar`` steps
    a progress bar (``step(what)``).
    """
    linear = (compiling["linear"],) if "linear" in compiling else ()
    kernel = linear + ((compiling["search"],) if "search" in compiling else ())
    with clock.section("closed loops"):
        loops, rules = _loops()
        # built once here, before the workers below are forked: they share them
        traction.vehicle_params()
        traction.reduced_plant()
    with clock.section("loading matplotlib"):
        figures.load_matplotlib()  # once, here: the workers forked below share it
    # the figures that need no run (5.2, 5.3, the bond graph): a task of their own now
    pool.submit(Task("figures:fixed", figures.report_figures, (work, {}, (), True)))
    with clock.section("ISO 8608 roads"):
        bl.iso_roads()
    for s in SETS:
        pool.submit(Task(f"iso:{s}", bl.iso_rows, (loops[s],), after=linear))
    with clock.section("search structures"):
        names = _start_search(pool, search, kernel)
    if linear:
        with clock.section("waiting for the linear solver's compilation"):
            pool.result(linear[0])  # compiled and cached by its task: loaded here
    bar.step("bump runs")
    with clock.section("bump runs"):
        bumps = runs.bump_runs(loops)
    # the figures of the bumps, one task per parameter set (they see the runs: forked),
    # ahead of the queue: finer tasks than one for all, so that no core idles at the end
    fig_tasks = [
        Task(f"figures:{s}", figures.report_figures, (work, bumps, (s,), False)) for s in SETS
    ]
    pool.submit_all(fig_tasks, first=True)
    qc = sec.quarter_car(bumps)
    # the linear work first: on a first run the solver still compiles in its worker
    with clock.section("cross-check"):
        cross = sec.cross_check(bumps)
    with clock.section("plausibility"):
        plaus = sec.plausibility(loops, bumps)
    bar.step("traction runs")
    if "solver" in compiling:
        with clock.section("waiting for the solver's compilation"):
            pool.result(compiling["solver"])  # its compiled code is on disk now: loaded
    with clock.section("traction runs"):
        tr_runs = runs.traction_runs()
    bar.step("designs")
    with clock.section("waiting for the designs"):
        outcomes = collect_designs(pool, labels)
    bound = next((o for o in outcomes if o.spec == "lugre_thesis_bound" and o.law), None)
    if bound is not None and "p_r" in bound.data.get("equilibrium", {}):
        with clock.section("traction runs"):
            tr_runs["thesis_bound"] = runs.reduced_law_run(
                "lugre_thesis_bound",
                bound.law,
                bound.law_params,
                bound.data["equilibrium"]["p_r"],
            )
    with clock.section("traction figure"):
        traction_files = figures.all_paths([figures.fig_traction(tr_runs, work)])
    tr = sec.traction_entries(tr_runs)
    with clock.section("LuGre numbers"):
        lug = sec.lugre_numbers()
    designs = sec.design_rows(outcomes, set(ENGINE_SPECS))
    with clock.section("holding designs on the bumps"):
        holding = sec.holding_quarter_car(outcomes, qc)
    with clock.section("units check"):
        units = sec.units_check(outcomes)
    bar.step("figures")
    with clock.section("waiting for the figures"):
        # the last queued first: one still waiting for a worker is drawn here instead
        order = ["figures:fixed", *(t.name for t in fig_tasks)]
        took = {t: pool.result(t, here=True) for t in reversed(order)}
        drawn = {t: took[t] for t in order}
    failed = [f"{t}: {o.message}" for t, o in drawn.items() if not o.ok]
    if failed:
        raise RuntimeError(f"the figures could not be drawn: {'; '.join(failed)}")
    fixed = drawn.pop("figures:fixed").value
    graph = [f for f in fixed if Path(f).name.startswith("bondgraph_")]
    per_set = [f for o in drawn.values() for f in o.value]
    files = [*(f for f in fixed if f not in graph), *per_set, *graph, *traction_files]
    bar.step("baselines")
    iso = {}
    with clock.section("waiting for the ISO 8608 roads"):
        for s in SETS:
            got = pool.result(f"iso:{s}", here=True)
            if not got.ok:
                raise RuntimeError(f"ISO 8608 road runs ({s}) failed: {got.message}")
            iso[s] = got.value
    bar.step("design search")
    with clock.section("waiting for the design search"):
        search_data = _search_data(pool, names)
    workers = pool.seconds()
    # a task run here (nothing else to do while it waited for a worker) is in the
    # waiting section's CPU, not counted again among the workers'
    ran_here = sorted(n for n in workers if pool.result(n).here)
    workers_cpu = {n: c for n, c in pool.cpu_seconds().items() if n not in ran_here}
    spans = pool.spans(clock.origin)

    clock.between = None  # every task has finished: nothing left to start
    with clock.section("tables, baselines and notes"):
        road = bl.ISO_ROAD
        data: dict[str, Any] = {
            "provenance": provenance(),
            "quarter_car": qc,
            "table51": table51_rows(
                {s: dict(suspension.plant(s).params) for s in SETS},
                dict(suspension.PARAMETER_SETS),
                qc,
            ),
            "holding_designs": holding,
            "designs": designs,
            "baselines": bl.baseline_metrics(loops, bumps, iso=iso),
            "random_road": dict(road),
            "road_psd_check": bl.road_psd_check(
                road["class"], road["speed"] * road["duration"], road["dx"], tuple(road["seeds"])
            ),
            "design_search": search_data,
            "traction": tr,
            "lugre": lug,
            "tolerance_percentage_points": REDUCTION_TOLERANCE,
            "lqr_weights": suspension.LQRWeights().describe(),
            "groundhook_tuned_rule": rules,
            "invariant_ranges": invariant_ranges(traction.vehicle_params()),
        }
        data["plausibility"], data["plausibility_summary"] = plaus
        data["plausibility_limits"] = dict(sec.LIMITS.__dict__)
        data["units_check"] = units
        data["cross_check"] = cross
        data["claims"] = claims(qc, lug, designs, tr)
        data["notes"] = notes(data, loops)
        data["figures"] = [Path(f).name for f in files]
    data["timings"] = {
        "here": clock.parts,
        "workers": workers,
        "here_cpu": clock.cpu,
        "workers_cpu": workers_cpu,
        "run_here": ran_here,
        # start and end of every section here and every worker task, seconds into the run
        "timeline": {
            k: [round(a, 3), round(b, 3)]
            for k, (a, b) in sorted({**clock.spans, **spans}.items(), key=lambda kv: kv[1])
        },
    }
    return data, files
