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
from typing import TYPE_CHECKING, Any

from bondpbc.report.designs import ENGINE_SPECS, bundled_specs, submit_designs
from bondpbc.report.markdown import render, render_html
from bondpbc.report.output import ReportFolder, atomic_write
from bondpbc.report.tasks import TaskPool
from bondpbc.report.timings import Clock, timing_lines

if TYPE_CHECKING:
    from bondpbc.search import DesignProblem

__all__ = ["Report", "reproduce"]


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


def _compute(
    design_timeout: float,
    bar: _Progress,
    work: Path,
    search: Sequence[str | DesignProblem] | None = None,
) -> tuple[dict[str, Any], list[str]]:
    """Every number of the report and its figures (written into ``work``).

    Independent work runs side by side in forked workers, queued as soon as what it
    needs exists: the design engine first (the specs of one plant structure in one task,
    from this process before it imports the rest of the run: it needs nothing built here,
    :mod:`bondpbc.report.design_groups`); on a first run the compilations
    (:mod:`bondpbc.report.schedule`, one task per group of compiled code, ahead of the
    designs still waiting); the ISO 8608 roads (after the closed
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
    search: Sequence[str | DesignProblem] | None,
) -> tuple[dict[str, Any], list[str]]:
    with TaskPool() as pool:
        clock = Clock(between=pool.poll)  # each section's edges start work on free workers
        bar.step("design engine, roads and search (workers)")
        with clock.section("queueing the workers"):
            # the engine needs no compiled code, nothing built here and nothing of what
            # this process imports next: its workers fork now, a core busy from here on
            labels = submit_designs(pool, [*bundled_specs(), *ENGINE_SPECS], design_timeout)
            pool.poll()  # cvxpy is imported now: a design waiting for it starts on a free core
            from bondpbc.report import compute

            problems = compute.SEARCH_PROBLEMS if search is None else search
            compiling = compute.queue_compilations(pool, bool(problems))
        return compute.report_data(pool, clock, bar, work, problems, labels, compiling)


def reproduce(
    out_dir: str | Path = "bondpbc-report",
    design_timeout: float = 60.0,
    force: bool = False,
    progress: bool = False,
    search: Sequence[str | DesignProblem] | None = None,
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
        ``()`` leaves the section out, saying so.  Default (None): the bundled problems,
        :data:`bondpbc.report.design_search.SEARCH_PROBLEMS`.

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
            asked = None if search is None else tuple(search)
            data, files = _compute(design_timeout, bar, work, search=asked)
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
