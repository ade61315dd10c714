"""The report's figures: every figure ``bondpbc reproduce`` draws, against the pyplot route.

``report_figures``: :func:`bondpbc.report.figures.report_figures` (figures 5.2, 5.3, 5.7
and 5.8 of both parameter sets, the quarter-car bond graph) and
:func:`~bondpbc.report.figures.fig_traction`, each as PNG and SVG, on the report's own
bump and traction runs (computed in the untimed setup).  Baseline: the same drawing code
on the usual pyplot route, as the figures were drawn before issue 11: ``pyplot.subplots``,
``tight_layout`` (which leaves a placeholder layout engine, so each ``savefig`` draws the
figure twice), the cyclic collector on, the bond graph drawn once per file.  Both write
the same pixels (``tests/test_report_figures_fast.py``).  The summary line gives the CPU
time (``time.process_time``) of the last run of each beside the wall medians.
"""

from __future__ import annotations

import contextlib
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from harness import Baseline, Case, Record

_STATE: dict[str, Any] = {}
_CPU: dict[str, float] = {}


def _setup() -> None:
    from bondpbc.report import figures, runs
    from bondpbc.report.compute import _loops

    loops, _ = _loops()
    _STATE["bumps"] = runs.bump_runs(loops)
    _STATE["traction"] = runs.traction_runs()
    _STATE["out"] = Path(tempfile.mkdtemp(prefix="bench_figures_"))
    figures.load_matplotlib()


def _draw() -> None:
    from bondpbc.report import figures
    from bondpbc.report.sections import SETS

    out = _STATE["out"]
    figures.report_figures(out, _STATE["bumps"], SETS)
    figures.fig_traction(_STATE["traction"], out)


def _pyplot_figure(figsize: tuple[float, float], nrows: int = 1, ncols: int = 1, **kw: Any) -> Any:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(nrows, ncols, figsize=figsize, **kw)
    plt.close(fig)
    return fig, axes


def _tight_only(fig: Any, **tight: Any) -> None:
    fig.tight_layout(**tight)


def _each_file(graph: Any, *paths: Any) -> tuple[Path, ...]:
    from bondpbc.drawing import save_drawing

    return tuple(save_drawing(graph, p) for p in paths)


@contextlib.contextmanager
def _pyplot_route() -> Iterator[None]:
    import bondpbc.drawing
    from bondpbc.drawing import bondgraph
    from bondpbc.report import figures

    swaps = [
        (figures, "new_figure", _pyplot_figure),
        (figures, "settle", _tight_only),
        (figures, "gc_paused", contextlib.nullcontext),
        (bondgraph, "_new_axes", lambda figsize: _pyplot_figure(figsize)[1]),
        (bondpbc.drawing, "save_drawings", _each_file),
    ]
    saved = [(mod, name, getattr(mod, name)) for mod, name, _ in swaps]
    try:
        for mod, name, new in swaps:
            setattr(mod, name, new)
        yield
    finally:
        for mod, name, old in saved:
            setattr(mod, name, old)


def _timed(key: str, fn: Callable[[], None]) -> Callable[[], None]:
    def run() -> None:
        c0 = time.process_time()
        fn()
        _CPU[key] = time.process_time() - c0

    return run


def _baseline() -> None:
    with _pyplot_route():
        _draw()


def cases() -> list[Case]:
    return [
        Case(
            "report_figures",
            run=_timed("case", _draw),
            setup=_setup,
            baselines=(Baseline("pyplot route (before issue 11)", _timed("baseline", _baseline)),),
            target="report figures + traction figure",
            repeat=3,
        )
    ]


def annotate(records: list[Record]) -> list[str]:
    """The CPU seconds of the last run of the case and of its baseline."""
    for rec in records:
        if rec["case"] == "report_figures":
            rec["cpu_seconds"] = _CPU.get("case")
            rec["baseline_cpu_seconds"] = _CPU.get("baseline")
    if "case" not in _CPU:
        return []
    base = _CPU.get("baseline")
    tail = f", pyplot route {base:.3f} s (x{base / _CPU['case']:.2f})" if base else ""
    return [f"report_figures: CPU {_CPU['case']:.3f} s{tail}"]
