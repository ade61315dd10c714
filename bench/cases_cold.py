"""Benchmark cases ``cold_simulate_nonlinear*``: a new nonlinear system in a fresh process.

Each timed run hands a new seed to a *fresh* Python process (:mod:`cold_worker`, its
interpreter started in the untimed setup, nothing of bondpbc, sympy or numpy imported)
which imports bondpbc, builds a nonlinear closed loop never seen before (random
coefficients written into its expressions) and simulates it for 10 s; the time is from
sending the seed to receiving the result: import + first simulate.

* ``cold_simulate_nonlinear``: the package as installed, its system-independent compiled
  code (solver, interpreter) in numba's cache (setup runs one other system first, as a
  first use after installing would); nothing of the new system in any cache.  Case:
  ``BONDPBC_KERNEL=auto`` (the shared interpreter); baseline: ``BONDPBC_KERNEL=compiled``,
  today's path (one numba compilation per system).  Target <= 2 s.
* ``cold_simulate_nonlinear_empty_cache``: the same with an empty numba cache
  (``NUMBA_CACHE_DIR`` a new folder per process): the very first run after installing,
  which compiles the solver too.  Reported, no target.

* ``reproduce_cold``: ``python -m bondpbc reproduce`` in a fresh process with every
  cache empty (``NUMBA_CACHE_DIR``, ``MPLCONFIGDIR`` and ``XDG_CACHE_HOME`` -- pint's
  parsed unit definitions -- new folders; bondpbc keeps no cache of its own), into a new
  folder.  Target <= 30 s.
* ``reproduce_warm``: the same command again with those caches filled by the cold
  run.  Target <= 8 s.  Both time the whole process, interpreter start included.
* ``reproduce_warm_no_search``: ``reproduce --no-search`` warm (the report without the
  design-search section, which runs the two bundled quarter-car searches).  Reported.
* ``reproduce_cold_no_search``: ``reproduce --no-search`` with every cache empty.
  Reported.  The four record ``cpu_seconds`` (process and workers) and ``load_average``.
  Baseline of each: the same command on the tree of :data:`BEFORE` (main as session 11
  began, 79998c9: the merge-base of that session's branches, with today's bench cases;
  0342577 before, main before issue 11's reproduce work, was many commits behind), its
  ``src`` extracted by ``git archive`` into a temporary folder and put first on
  ``PYTHONPATH``, with caches of its own (unavailable outside a git checkout, or with
  ``BONDPBC_BENCH_BEFORE=""``).

Examples
--------
>>> for c in cases():
...     print(c.name)
cold_simulate_nonlinear
cold_simulate_nonlinear_empty_cache
reproduce_cold
reproduce_warm
reproduce_cold_no_search
reproduce_warm_no_search
"""

from __future__ import annotations

import json
import os
import random
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from harness import Baseline, Case, Record, Unavailable

HERE = Path(__file__).resolve().parent
REPEAT = 3
#: case name -> the in-process figures of its runs (for annotate)
_SEEN: dict[str, list[dict[str, Any]]] = {}
_EXITING: list[subprocess.Popen[str]] = []


class _Pool:
    """Fresh worker processes, started and imported ahead of the timed runs."""

    def __init__(self, label: str, kernel: str, empty_cache: bool, count: int):
        self.label, self.kernel, self.empty_cache, self.count = label, kernel, empty_cache, count
        self.ready: list[subprocess.Popen[str]] = []

    def _spawn(self) -> subprocess.Popen[str]:
        env = dict(os.environ, BONDPBC_KERNEL=self.kernel, OPENBLAS_NUM_THREADS="1")
        if self.empty_cache:
            env["NUMBA_CACHE_DIR"] = tempfile.mkdtemp(prefix="bondpbc-cold-")
        proc = subprocess.Popen(
            [sys.executable, str(HERE / "cold_worker.py")],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            env=env,
            cwd=str(HERE),
        )
        assert proc.stdout is not None
        line = proc.stdout.readline().strip()
        if line != "ready":
            proc.kill()
            raise RuntimeError(f"cold worker did not start (said {line!r})")
        return proc

    def fill(self) -> None:
        self.ready = [self._spawn() for _ in range(self.count)]

    def run(self) -> dict[str, Any]:
        if not self.ready:
            self.ready.append(self._spawn())  # more runs than planned (--repeat)
        proc = self.ready.pop(0)
        assert proc.stdin is not None and proc.stdout is not None
        proc.stdin.write(f"{random.SystemRandom().randrange(10**9)}\n")
        proc.stdin.flush()
        out = json.loads(proc.stdout.readline())
        _EXITING.append(proc)  # reaped after the timed runs (its exit is not the figure)
        if not out["ok"]:
            raise RuntimeError(f"{self.label}: the simulation failed")
        _SEEN.setdefault(self.label, []).append(out)
        return out


def _warm_installed_cache() -> None:
    """One other system through both routes: what a first use after installing leaves in
    numba's cache (the solver and the interpreter; no per-system code is cached)."""
    for kernel in ("auto", "compiled"):
        p = _Pool("warm-up", kernel, False, 1)
        p.fill()
        p.run()
    _SEEN.pop("warm-up", None)


#: the commit whose reproduce is the baseline: main as session 11 began (the merge-base of
#: its branches); ``BONDPBC_BENCH_BEFORE`` names another (a commit or a branch)
BEFORE = os.environ.get("BONDPBC_BENCH_BEFORE", "79998c9")
_BEFORE_SRC: list[str] = []


def _before_src() -> str:
    """``src`` of :data:`BEFORE`, extracted once (raises :class:`Unavailable`)."""
    if _BEFORE_SRC:
        return _BEFORE_SRC[0]
    if not BEFORE:
        raise Unavailable("BONDPBC_BENCH_BEFORE is empty")
    dest = tempfile.mkdtemp(prefix="bondpbc-before-")
    try:
        tar = subprocess.run(
            ["git", "-C", str(HERE.parent), "archive", BEFORE, "src"],
            capture_output=True,
            check=True,
        )
        subprocess.run(["tar", "-x", "-C", dest], input=tar.stdout, check=True)
    except (OSError, subprocess.CalledProcessError) as exc:
        raise Unavailable(f"cannot extract {BEFORE}'s src with git archive: {exc}") from exc
    _BEFORE_SRC.append(str(Path(dest) / "src"))
    return _BEFORE_SRC[0]


class _Reproduce:
    """``bondpbc reproduce`` in a fresh process; ``cold``: new empty caches each run.

    Each run also records the CPU seconds of the process and its workers (user + system,
    from ``getrusage(RUSAGE_CHILDREN)``: a figure the other load on the machine barely
    moves, unlike the wall time) and the 1-minute load average before and after.
    """

    def __init__(self, extra: tuple[str, ...] = (), before: bool = False) -> None:
        self.caches: dict[str, str] = {}
        self.extra = extra
        self.label = ""
        self.before = before  # run BEFORE's tree (the baseline)

    def _env(self, fresh: bool) -> dict[str, str]:
        if fresh or not self.caches:
            self.caches = {
                "NUMBA_CACHE_DIR": tempfile.mkdtemp(prefix="bondpbc-numba-"),
                "MPLCONFIGDIR": tempfile.mkdtemp(prefix="bondpbc-mpl-"),
                # pint's cache of its parsed unit definitions (expr.quantity.registry)
                "XDG_CACHE_HOME": tempfile.mkdtemp(prefix="bondpbc-xdg-"),
            }
        env = dict(os.environ, OPENBLAS_NUM_THREADS="1", **self.caches)
        if self.before:
            env["PYTHONPATH"] = os.pathsep.join([_before_src(), env.get("PYTHONPATH", "")])
        return env

    def run(self, fresh: bool) -> None:
        import resource

        out = tempfile.mkdtemp(prefix="bondpbc-report-")
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        load0 = os.getloadavg()[0]
        got = subprocess.run(
            [sys.executable, "-m", "bondpbc", "reproduce", "--out", out, "--force", *self.extra],
            env=self._env(fresh),
            capture_output=True,
            text=True,
        )
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        if got.returncode != 0:
            raise RuntimeError(f"reproduce failed ({got.returncode}): {got.stderr[-500:]}")
        cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        if self.label:
            _SEEN.setdefault(self.label, []).append(
                {"cpu": cpu, "load": (load0, os.getloadavg()[0])}
            )


def cases() -> list[Case]:
    """The cold-start cases (see the module docstring).

    Examples
    --------
    >>> c = cases()[0]
    >>> c.target, [b.name for b in c.baselines]
    ('<= 2 s', ["today's path: one numba kernel per system (BONDPBC_KERNEL=compiled)"])
    """
    today = "today's path: one numba kernel per system (BONDPBC_KERNEL=compiled)"
    warm_case = _Pool("cold_simulate_nonlinear", "auto", False, REPEAT)
    warm_base = _Pool("cold_simulate_nonlinear/compiled", "compiled", False, REPEAT)
    empty_case = _Pool("cold_simulate_nonlinear_empty_cache", "auto", True, 1)
    empty_base = _Pool("cold_simulate_nonlinear_empty_cache/compiled", "compiled", True, 1)

    def setup_warm() -> None:
        _warm_installed_cache()
        warm_case.fill()
        warm_base.fill()

    def setup_empty() -> None:
        empty_case.fill()
        empty_base.fill()

    rep = _Reproduce()
    bare = _Reproduce(("--no-search",))
    rep_before = _Reproduce(before=True)
    bare_cold = _Reproduce(("--no-search",))
    bare_cold_before = _Reproduce(("--no-search",), before=True)
    bare_before = _Reproduce(("--no-search",), before=True)
    before = f"today's path: the same command on {BEFORE} (main before this work)"

    def baseline(r: _Reproduce, label: str, fresh: bool) -> Baseline:
        def go() -> None:
            if not fresh and not r.caches:
                untimed(r, False)()  # its caches filled first, as the case's
            timed(r, label, fresh)()

        return Baseline(before, go, repeat=1)

    def timed(r: _Reproduce, label: str, fresh: bool) -> Any:
        def go() -> None:
            r.label = label
            r.run(fresh)

        return go

    def untimed(r: _Reproduce, fresh: bool) -> Any:
        def go() -> None:
            r.label = ""
            r.run(fresh)

        return go

    return [
        Case(
            "cold_simulate_nonlinear",
            run=warm_case.run,
            setup=setup_warm,
            baselines=(Baseline(today, warm_base.run, repeat=REPEAT),),
            target="<= 2 s",
            target_seconds=2.0,
            repeat=REPEAT,
        ),
        Case(
            "cold_simulate_nonlinear_empty_cache",
            run=empty_case.run,
            setup=setup_empty,
            baselines=(Baseline(today, empty_base.run, repeat=1),),
            repeat=1,
        ),
        Case(
            "reproduce_cold",
            run=timed(rep, "reproduce_cold", True),
            baselines=(baseline(rep_before, "reproduce_cold/before", True),),
            target="<= 30 s",
            target_seconds=30.0,
            repeat=1,
        ),
        Case(
            "reproduce_warm",
            run=timed(rep, "reproduce_warm", False),
            baselines=(baseline(rep_before, "reproduce_warm/before", False),),
            # caches filled (by reproduce_cold when it ran)
            setup=untimed(rep, False),
            target="<= 8 s",
            target_seconds=8.0,
            repeat=1,
        ),
        Case(
            "reproduce_cold_no_search",
            run=timed(bare_cold, "reproduce_cold_no_search", True),
            baselines=(baseline(bare_cold_before, "reproduce_cold_no_search/before", True),),
            repeat=1,
        ),
        Case(
            "reproduce_warm_no_search",
            run=timed(bare, "reproduce_warm_no_search", False),
            baselines=(baseline(bare_before, "reproduce_warm_no_search/before", False),),
            setup=untimed(bare, False),
            repeat=1,
        ),
    ]


def annotate(records: list[Record]) -> list[str]:
    """Add the workers' own figures: ``in_process_seconds`` (the simulate call timed
    inside the fresh process) and ``import_seconds`` (its imports of sympy and bondpbc,
    both inside the timed figure).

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
        name = str(rec.get("case"))
        runs = _SEEN.get(name)
        if not runs:
            continue
        if name.startswith("reproduce_"):
            cpu = sorted(r["cpu"] for r in runs)
            rec["cpu_seconds"] = cpu[len(cpu) // 2]
            rec["load_average"] = list(runs[-1]["load"])
            line = (
                f"{name}: {rec['cpu_seconds']:.1f} CPU s (process and workers); 1-min load "
                f"average {runs[-1]['load'][0]:.2f} before, {runs[-1]['load'][1]:.2f} after"
            )
            old = _SEEN.get(f"{name}/before")
            if old:
                rec["baseline_cpu_seconds"] = sorted(r["cpu"] for r in old)[len(old) // 2]
                line += f"; today's path {rec['baseline_cpu_seconds']:.1f} CPU s"
            lines.append(line)
            continue
        sim = sorted(r["simulate"] for r in runs)
        imp = sorted(r["import"] for r in runs)
        rec["in_process_seconds"] = sim[len(sim) // 2]
        rec["import_seconds"] = imp[len(imp) // 2]
        base = _SEEN.get(f"{name}/compiled")
        line = (
            f"{name}: simulate in the fresh process {rec['in_process_seconds']:.2f} s "
            f"after its imports {rec['import_seconds']:.2f} s (both in the figure)"
        )
        if base:
            bs = sorted(r["simulate"] for r in base)
            rec["baseline_in_process_seconds"] = bs[len(bs) // 2]
            line += f"; today's path {bs[len(bs) // 2]:.2f} s"
        if line not in lines:
            lines.append(line)
    return lines
