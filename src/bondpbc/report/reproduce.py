"""``reproduce``: the thesis's chapter 5 and appendix A regenerated, honestly, in one call.

Writes into ``out_dir``: figures 5.2, 5.3, 5.7 and 5.8 (both parameter sets) and the
traction figure as PNG and SVG, ``report.md`` (every thesis claim as a row: claimed,
obtained, verdict) and ``report.json``.  Nothing is tuned to match a claim.

Examples
--------
>>> from bondpbc.report.reproduce import Report
>>> r = Report(out_dir="x", data={"claims": []}, files=(), seconds=0.0)
>>> r.as_dict()["claims"]
[]
"""

from __future__ import annotations

import json
import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bondpbc.cases import suspension, traction
from bondpbc.ph.closed_loop import ClosedLoop
from bondpbc.report import baselines as bl
from bondpbc.report import figures, runs
from bondpbc.report import sections as sec
from bondpbc.report.claims import claims, invariant_ranges
from bondpbc.report.design_search import SEARCH_PROBLEMS, prepare, search_all
from bondpbc.report.designs import ENGINE_SPECS, bundled_specs, collect_designs, submit_designs
from bondpbc.report.markdown import render, render_html
from bondpbc.report.notes import notes
from bondpbc.report.output import ReportFolder, atomic_write
from bondpbc.report.schedule import submit_compilations
from bondpbc.report.sections import SETS
from bondpbc.report.tables import REDUCTION_TOLERANCE, table51_rows
from bondpbc.report.tasks import Task, TaskPool
from bondpbc.report.timings import Clock, timing_lines
from bondpbc.search import DesignProblem

__all__ = ["Report", "reproduce"]

#: the stated actuator limits of the plausibility checks
LIMITS = sec.LIMITS


@dataclass(frozen=True)
class Report:
    """The outcome of :func:`reproduce`.

    Attributes
    ----------
    out_dir
        Where the files are.
    data
        The JSON document (also written to ``report.json``).
    files
        Every file written.
    seconds
        Wall time of the run.
    """

    out_dir: str
    data: dict[str, Any]
    files: tuple[str, ...]
    seconds: float

    def as_dict(self) -> dict[str, Any]:
        """The JSON document (``report.json``).

        Examples
        --------
        >>> Report("o", {"a": 1}, (), 0.0).as_dict()
        {'a': 1}
        """
        return self.data

    def summary(self) -> str:
        """Short text: where the files are and the claims table.

        Examples
        --------
        >>> print(Report("out", {"claims": []}, ("out/report.md",), 1.0).summary())
        bondpbc reproduce: 1 files in out (1.0 s); report: out/report.md
        """
        lines = [
            f"bondpbc reproduce: {len(self.files)} files in {self.out_dir} "
            f"({self.seconds:.1f} s); report: {Path(self.out_dir) / 'report.md'}"
        ]
        lines += timing_lines(self.data.get("timings", {}))
        for c in self.data.get("claims", []):
            lines.append(
                f"- {c['claim']}: claimed {c['claimed']}; obtained {c['obtained']}"
                f" -> {c['verdict']}"
            )
        return "\n".join(lines)


def _json_safe(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_safe(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if hasattr(x, "item") and not isinstance(x, (str, bytes)):
        return _json_safe(x.item())
    return x


def provenance() -> dict[str, str]:
    """Version, git commit (``"unknown"`` outside a git checkout) and UTC date of the run.

    Examples
    --------
    >>> sorted(provenance())
    ['commit', 'date', 'python', 'version']
    """
    import platform
    import subprocess

    import bondpbc

    commit = "unknown"
    try:
        here = Path(__file__).resolve().parent
        got = subprocess.run(
            ["git", "rev-parse", "--short=12", "HEAD"],
            cwd=here,
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        )
        if got.returncode == 0 and got.stdout.strip():
            commit = got.stdout.strip()
            dirty = subprocess.run(
                ["git", "status", "--porcelain", "--untracked-files=no", "."],
                cwd=here.parent,
                capture_output=True,
                text=True,
                timeout=5,
                check=False,
            )
            if dirty.returncode == 0 and dirty.stdout.strip():
                commit += " (with uncommitted changes)"
    except (OSError, subprocess.SubprocessError):
        pass
    return {
        "version": str(bondpbc.__version__),
        "commit": commit,
        "date": time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime()),
        "python": platform.python_version(),
    }


class _Progress:
    """Steps of the run on a tqdm bar (stderr), or nothing."""

    def __init__(self, show: bool, total: int) -> None:
        self.bar: Any = None
        if show:
            from tqdm import tqdm

            self.bar = tqdm(total=total, file=sys.stderr, unit="step", leave=False)

    def step(self, what: str) -> None:
        if self.bar is not None:
            self.bar.set_description(what)
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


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


def _compute(
    design_timeout: float,
    bar: _Progress,
    work: Path,
    search: Sequence[str | DesignProblem] = SEARCH_PROBLEMS,
) -> tuple[dict[str, Any], list[str]]:
    """Every number of the report and its figures (written into ``work``).

    Independent work runs side by side in forked workers, queued as soon as what it
    needs exists: on a first run the compilations (:mod:`bondpbc.report.schedule`, one
    task per group of compiled code, before anything else); the design engine (the specs of one
    plant structure in one task, at once: it needs nothing built here,
    :mod:`bondpbc.report.design_groups`); the ISO 8608 roads (after the closed
    loops); the design searches (after their structures are derived, ahead of the
    queue: the longest work); the bump figures (after the bumps, ahead of the searches).
    This process runs the bumps, cross-check, traction and its figure meanwhile, and waits
    for a worker's result only when it has nothing left to do without it.  The wall time
    of this process's sections and of the workers' tasks go into ``data["timings"]``.

    BLAS runs on one thread here and in every worker (forked: they inherit the limit):
    the matrices are small and the processes already fill the cores; OpenBLAS's own
    threads only spun (measured, idle machine: warm run 20.4 s / 37 CPU s with them,
    17.4-18.4 s / 29-31 CPU s without).
    """
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):
        return _compute_all(design_timeout, bar, work, search)


def _compute_all(
    design_timeout: float,
    bar: _Progress,
    work: Path,
    search: Sequence[str | DesignProblem],
) -> tuple[dict[str, Any], list[str]]:
    with TaskPool() as pool:
        clock = Clock(between=pool.poll)  # each section's edges start work on free workers
        bar.step("design engine, roads and search (workers)")
        with clock.section("queueing the workers"):
            _numba_registries()  # before any worker forks: each shares them
            # a first run: each group of compiled code compiled once, first, by one task
            groups = ["solver", "linear"] + (["search"] if search else [])
            compiling = submit_compilations(pool, groups)
            # the engine needs no compiled code and nothing built here: queued at once
            labels = submit_designs(pool, [*bundled_specs(), *ENGINE_SPECS], design_timeout)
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
    clock.between = None  # the pool is closed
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


def reproduce(
    out_dir: str | Path = "bondpbc-report",
    design_timeout: float = 60.0,
    force: bool = False,
    progress: bool = False,
    search: Sequence[str | DesignProblem] = SEARCH_PROBLEMS,
) -> Report:
    """Regenerate the thesis's results into ``out_dir`` and return the :class:`Report`.

    The folder is checked before any work (:func:`bondpbc.report.output.check_output_folder`):
    a non-empty folder that is not an earlier bondpbc report is refused unless ``force``.
    Everything is written into a temporary sibling folder and swapped in at the end, so an
    interrupted run leaves the old report or the new one, never a mix.

    Parameters
    ----------
    out_dir
        Output folder (created; replaced whole when it holds an earlier report).
    design_timeout
        Seconds allowed to the design engine per spec (run in worker processes).
    force
        Replace a non-empty folder that is not a bondpbc report.
    progress
        Show a progress bar on stderr.
    search
        Design-search problems run into the report's design-search section (bundled names
        run unchanged, as ``bondpbc search NAME``; a ``DesignProblem`` is marked reduced);
        ``()`` leaves the section out, saying so.  Default: :data:`SEARCH_PROBLEMS`.

    Raises
    ------
    OutputError
        The folder cannot or must not be written (before any work is done).

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as d:  # doctest: +SKIP
    ...     r = reproduce(d)
    ...     round(r.as_dict()["quarter_car"]["appendix"]["v2"]["peak_controlled"], 6)
    0.095984
    """
    t0 = time.perf_counter()
    folder = ReportFolder(out_dir, force=force)
    bar = _Progress(progress, 8)
    try:
        with folder as work:  # created now: an unwritable place fails before the work
            data, files = _compute(design_timeout, bar, work, search=tuple(search))
            data["seconds"] = time.perf_counter() - t0
            data["timings"] = {"total": data["seconds"], **data.get("timings", {})}
            data = _json_safe(data)
            bar.step("writing")
            atomic_write(work / "report.md", render(data))
            atomic_write(work / "report.json", json.dumps(data, indent=2))
            atomic_write(work / "report.html", render_html(data, work))
            names = [Path(f).name for f in files] + ["report.md", "report.json", "report.html"]
    finally:
        bar.close()
    out = folder.out
    return Report(
        out_dir=str(out),
        data=data,
        files=tuple(str(out / n) for n in names),
        seconds=time.perf_counter() - t0,
    )
