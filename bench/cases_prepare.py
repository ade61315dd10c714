"""Benchmark case ``search_prepare``: the report's design-search preparation.

``bondpbc.report.design_search.prepare(SEARCH_PROBLEMS)`` (the thesis law's family, the
231 edit structures of the quarter car's ``edits`` generator and ``search.engine.warm``)
in a fresh process (:mod:`prepare_worker`) that first ran, untimed, what ``bondpbc
reproduce`` runs before it (closed loops, traction plant, ISO 8608 roads), so that the
figure is the section's own.  Both processes are started in the untimed setup; the
timed call sends ``go`` and waits for the result.  One run each (a second ``prepare``
in the same process finds everything derived), after one untimed run of each tree in a
process of its own (numba's cache of the tree's kernels filled, as in a warm report).

Baseline: the same on the tree of :data:`BEFORE` (79998c9, before the structures were
screened at the random points), its ``src`` extracted by ``git archive`` and put first
on ``PYTHONPATH`` (unavailable outside a git checkout, or with
``BONDPBC_BENCH_PREPARE_BEFORE=""``).  The records carry ``cpu_seconds`` /
``baseline_cpu_seconds`` (user + system of the process and the children it waited for,
during the call: the fork pool's work included) and the 1-minute ``load_average``.
Target: <= 2.5 CPU s (issue 11); the table's figure is the wall time.

Examples
--------
>>> [c.name for c in cases()]
['search_prepare']
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from harness import Baseline, Case, Record, Unavailable

HERE = Path(__file__).resolve().parent
#: the tree of the baseline (``git archive``-able)
BEFORE = os.environ.get("BONDPBC_BENCH_PREPARE_BEFORE", "79998c9")
#: label -> the figures the worker printed
_SEEN: dict[str, dict[str, Any]] = {}


#: workers that printed their result, left to exit untimed (waited for in annotate)
_EXITING: list[subprocess.Popen[str]] = []


def _before_src() -> str:
    """``src`` of :data:`BEFORE`, extracted once into a fixed folder (so that numba's cache
    of its kernels, filled by the untimed first run, is found by later runs)."""
    if not BEFORE:
        raise Unavailable("BONDPBC_BENCH_PREPARE_BEFORE is empty")
    dest = Path(tempfile.gettempdir()) / f"bondpbc-prepare-before-{BEFORE}"
    if (dest / "src").is_dir():
        return str(dest / "src")
    dest.mkdir(parents=True, exist_ok=True)
    try:
        tar = subprocess.run(
            ["git", "-C", str(HERE.parent), "archive", BEFORE, "src"],
            capture_output=True,
            check=True,
        )
        subprocess.run(["tar", "-x", "-C", dest], input=tar.stdout, check=True)
    except (OSError, subprocess.CalledProcessError) as exc:
        raise Unavailable(f"cannot extract {BEFORE}'s src with git archive: {exc}") from exc
    return str(Path(dest) / "src")


class _Worker:
    """One :mod:`prepare_worker` process, started and brought to ``ready`` untimed."""

    def __init__(self, label: str, src: str | None = None) -> None:
        self.label, self.src = label, src
        self.proc: subprocess.Popen[str] | None = None
        self.error = ""

    def start(self, warm_up: bool = True) -> None:
        if warm_up:  # one untimed run first: numba's cache of this tree's kernels filled
            self.start(warm_up=False)
            self.go(record=False)
        env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
        if self.src is not None:
            env["PYTHONPATH"] = os.pathsep.join([self.src, env.get("PYTHONPATH", "")])
        self.proc = subprocess.Popen(
            [sys.executable, str(HERE / "prepare_worker.py")],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            env=env,
        )
        assert self.proc.stdout is not None
        line = self.proc.stdout.readline()
        if line.strip() != "ready":
            raise RuntimeError(f"prepare_worker did not start: {line!r}")

    def go(self, record: bool = True) -> None:
        if self.proc is None:
            raise Unavailable(self.error or "the worker was not started")
        assert self.proc.stdin is not None and self.proc.stdout is not None
        load0 = os.getloadavg()[0]
        self.proc.stdin.write("go\n")
        self.proc.stdin.flush()
        got = json.loads(self.proc.stdout.readline())
        _EXITING.append(self.proc)  # its exit is not timed
        got["load"] = (load0, os.getloadavg()[0])
        if record:
            _SEEN[self.label] = got
        self.proc = None


def cases() -> list[Case]:
    """The ``search_prepare`` case (see the module docstring).

    Examples
    --------
    >>> cases()[0].target
    '<= 2.5 CPU s'
    """
    case = _Worker("search_prepare")
    base = _Worker("search_prepare/before")

    def setup() -> None:
        case.start()
        try:
            base.src = _before_src()
            base.start()
        except Unavailable as exc:
            base.error = str(exc)

    return [
        Case(
            "search_prepare",
            run=case.go,
            setup=setup,
            baselines=(Baseline(f"the same on {BEFORE} (symbolic to_ph per edit set)", base.go),),
            target="<= 2.5 CPU s",
            repeat=1,
        )
    ]


def annotate(records: list[Record]) -> list[str]:
    """Add ``cpu_seconds``, ``baseline_cpu_seconds``, ``load_average``, ``structures``.

    Examples
    --------
    >>> annotate([{"case": "other"}])
    []
    """
    for proc in _EXITING:
        proc.wait(timeout=120)
    _EXITING.clear()
    lines: list[str] = []
    for rec in records:
        if rec.get("case") != "search_prepare" or "search_prepare" not in _SEEN:
            continue
        new, old = _SEEN["search_prepare"], _SEEN.get("search_prepare/before")
        rec["cpu_seconds"] = new["cpu"]
        rec["structures"] = [new["structures"], new["solved"]]
        rec["load_average"] = list(new["load"])
        rec["meets_target"] = new["cpu"] <= 2.5
        line = (
            f"search_prepare: {new['cpu']:.2f} CPU s, {new['wall']:.2f} s wall, "
            f"{new['structures']} structures ({new['solved']} solved); 1-min load "
            f"{new['load'][0]:.2f} before, {new['load'][1]:.2f} after"
        )
        if old:
            rec["baseline_cpu_seconds"] = old["cpu"]
            rec["baseline_structures"] = [old["structures"], old["solved"]]
            line += (
                f"; {BEFORE}: {old['cpu']:.2f} CPU s, {old['wall']:.2f} s wall, "
                f"{old['structures']} structures ({old['solved']} solved); CPU ratio "
                f"{old['cpu'] / new['cpu']:.2f}"
            )
        lines.append(line)
    return lines
