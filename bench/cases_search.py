"""Benchmark cases ``search_quarter_car`` (candidates per minute) and
``search_edit_structures`` (the edits generator's symbolic work for both bundled problems).

One timed call is a whole :func:`bondpbc.search.run_search` on the Table 5.1 quarter car
with 8 scenarios (the 5 cm bump at 2 and 10 m/s and 6 ISO 8608 class C roads of 200 m at
20 m/s, 2.5 ms steps, |Vc| <= 1 m/s saturation) and two generators: a 27-point H2/LQR
grid and 2000 random state feedbacks around its best (no optimiser, so the count is
fixed): 2027 candidates, each certified numerically and, when certified, simulated on
all 8 scenarios.  Target: >= 10 000 candidates per minute (2027 in <= 12.2 s).
Baseline: the same search with its batches simulated by a dask.distributed LocalCluster
of 2 worker processes (started in setup, not timed).  ``annotate`` adds
``rate_per_minute`` (and ``baseline_rate_per_minute``) to the record.

``search_edit_structures``: every admissible edit set up to 2 edits (231) on the bond
graphs of both bundled comfort problems (``quarter_car``, ``quarter_car_table51``: the
same graph, other values), from an empty structure cache: each structure derived once
(:func:`bondpbc.search.structures.derive_structures`, forked workers on the CPUs
available) and bound to both plants' values.  Baseline: the old path, the engine's
design of every edit set for each plant (:func:`bondpbc.designs.design`, then
``EngineFamily.build``), one process; 2 x 231 derivations.  ``annotate`` adds the
structures solved.

``search_evaluate_one``: 200 calls of the optimisers' single-candidate path
(``_Runner.evaluate_one``: Lyapunov design, numeric certificate, the closed loop on all
10 scenarios of quarter_car_comfort, score, penalty) at gains within 5 % of the
H2-optimal one, on a runner holding the evaluator (the lean path: one-gain certificate,
the kernel's stages, the compiled penalised cost; a tree without it runs its own path).
Baselines: the batched path of the same calls (``certify`` of the family's matrices,
``evaluate``, ``score``, ``penalised``: the path before the lean one, the same values);
the general-size kernel (``Evaluator.evaluate(general=True)``, the evaluator before the
fixed-size kernel); the scalar fixed-size kernel (``kernel="fixed"``, the evaluator
before the lane kernel).  ``annotate`` adds the milliseconds per evaluation.

``search_bundled_fresh``: ``run_search(load_problem("quarter_car_comfort"))`` in a fresh
interpreter (imports, set-up, the edit structures derived by forked workers, the search):
``annotate`` adds the CPU seconds of that process (``cpu_seconds``) and of its structure
workers (``children_cpu_seconds``) and the best objective.  Target (issue 11): <= 3.5 s
CPU.  Run the bench with another tree on ``PYTHONPATH`` for the old path's figure.

``search_task_forked``: each bundled search (``report.design_search.search_task``) in a
process forked after ``prepare`` (as the report runs them; the set-up untimed):
``annotate`` adds each search's CPU seconds in its process (``cpu_seconds``, the target
of issue 11's searches: <= 2 s each), its best objective and its optimisers' evaluations
(``optimiser_evaluations``, from ``SearchResult.optimiser_runs``; null on an older
tree) and the CPU seconds of the parent's ``prepare`` (``prepare_cpu_seconds``: what
the forked searches inherit is paid there once).  Run the bench with another tree on
``PYTHONPATH`` for the old path's figures.

Examples
--------
>>> [c.name for c in cases()]  # doctest: +NORMALIZE_WHITESPACE
['search_bundled_fresh', 'search_quarter_car', 'search_edit_structures',
 'search_evaluate_one', 'search_task_forked']
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import replace
from typing import Any

from bondpbc.search import load_problem, run_search
from bondpbc.search.problem import Bump, GeneratorSpec
from harness import Baseline, Case

N_RANDOM = 2000
N_H2 = 27
_STATE: dict[str, Any] = {}


def _problem() -> Any:
    p = load_problem("quarter_car_table51_comfort")
    bumps = [s for s in p.scenarios if isinstance(s, Bump)]
    roads = [s for s in p.scenarios if not isinstance(s, Bump)][:6]
    gens = (
        GeneratorSpec("h2", {"grid": 3}),
        GeneratorSpec("state_feedback", {"samples": N_RANDOM, "spread": 0.3, "optimiser": "none"}),
    )
    return replace(p, scenarios=(*bumps, *roads), generators=gens)


def _setup() -> None:
    _STATE["problem"] = _problem()
    small = replace(_STATE["problem"], generators=(GeneratorSpec("h2", {"grid": 2}),))
    run_search(small, progress=False)  # compile the kernels


def _run() -> Any:
    r = run_search(_STATE["problem"], progress=False)
    assert len(r.candidates) == N_RANDOM + N_H2
    return r


def _dask() -> Any:
    if "cluster" not in _STATE:
        from distributed import LocalCluster

        _STATE["cluster"] = LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            silence_logs=50,
        )
        small = replace(_STATE["problem"], generators=(GeneratorSpec("h2", {"grid": 2}),))
        run_search(small, scheduler=_STATE["cluster"].scheduler_address, progress=False)
    return run_search(
        _STATE["problem"], scheduler=_STATE["cluster"].scheduler_address, progress=False
    )


PLANTS = ("quarter_car", "quarter_car_table51")
NOMINAL = {"a1": 0.1**2.5, "a2": 0.1**2.5, "r1": 10**2.5, "r2": 10**2.5, "Kp": 10.0}


def _edit_sets(plant: str) -> list[Any]:
    from bondpbc.bondgraph import load_model
    from bondpbc.search.generators import _edit_sets as sets

    return sets(load_model(plant), 2)


def _structures() -> int:
    from bondpbc.bondgraph import load_model
    from bondpbc.search.structures import clear_cache, default_workers, derive_structures

    clear_cache()
    solved = total = 0
    for plant in PLANTS:
        g = load_model(plant)
        sets = _edit_sets(plant)
        total += len(sets)
        for s in derive_structures(g, sets, NOMINAL, workers=default_workers()):
            if s.solved:
                s.family(g.params)
                solved += 1
    _STATE["structures_solved"] = solved
    _STATE["structures_total"] = total
    return solved


def _old_structures() -> int:
    from bondpbc.bondgraph import load_model
    from bondpbc.designs import DesignSpec, IDAEdits, Quadratic, design
    from bondpbc.errors import BondPBCError
    from bondpbc.search.families import EngineFamily

    solved = 0
    for plant in PLANTS:
        g = load_model(plant)
        for edits in _edit_sets(plant):
            names = [str(getattr(e, "modulus", getattr(e, "resistance", ""))) for e in edits]
            nominal = {k: NOMINAL[k] for k in (*names, "Kp")}
            spec = DesignSpec(g, {"q_s": 0.0}, IDAEdits(edits), Quadratic(Kp="Kp"), params=nominal)
            try:
                EngineFamily.build(design(spec), (*names, "Kp"), "edits", "")
            except BondPBCError:
                continue
            solved += 1
    _STATE["old_structures_solved"] = solved
    return solved


def _warm_structures() -> None:
    from bondpbc.designs import design as run_design
    from bondpbc.designs import load_spec

    run_design(load_spec("quarter_car_thesis"))  # imports and first-call costs, untimed


N_EVAL = 200


def _eval_setup() -> None:
    """The optimisers' single-candidate path on quarter_car_comfort (all 10 scenarios)."""
    import numpy as np

    from bondpbc.cases.suspension_baselines import SuspensionLimits, h2_optimal
    from bondpbc.search.evaluate import Evaluator
    from bondpbc.search.families import StateFeedbackFamily, linear_plant
    from bondpbc.search.runner import _Runner

    p = load_problem("quarter_car_comfort")
    ev = Evaluator.for_plant(p.plant, p.scenarios, p.dt, (-1.0, 1.0))
    K0 = np.asarray(h2_optimal("appendix", SuspensionLimits(1.0, 1 / 3, 0.08)).K).ravel()
    rng = np.random.default_rng(0)
    try:
        lean = _Runner(p, ev.evaluate, evaluator=ev)  # type: ignore[call-arg]
    except TypeError:  # a tree before the lean path
        lean = _Runner(p, ev.evaluate)
    _STATE["eval"] = (
        lean,
        _Runner(p, lambda K: ev.evaluate(K, general=True)),
        StateFeedbackFamily(linear_plant(p.plant)),
        K0 * (1.0 + 0.05 * rng.standard_normal((N_EVAL, K0.size))),
        _Runner(p, lambda K: ev.evaluate(K, kernel="fixed")),
        ev,
    )
    _evaluate_one(0)
    _evaluate_one(1)  # compile the kernels, untimed
    _batched_path()
    with contextlib.suppress(TypeError):  # a tree before the lane kernel: no kernel=
        _evaluate_one(3)


def _evaluate_one(which: int) -> float:
    runner = _STATE["eval"][4 if which == 3 else which]
    fam, thetas = _STATE["eval"][2], _STATE["eval"][3]
    total = 0.0
    for th in thetas:
        total += runner.evaluate_one(fam, th)
    return total


def _batched_path() -> float:
    """The same calls by the batched path (the optimisers' path before the lean one)."""
    from bondpbc.search.families import certify

    runner, _, fam, thetas, _, ev = _STATE["eval"]
    total = 0.0
    for th in thetas:
        K, Jd, Rd, Pd = fam.matrices(th[None])
        cert = certify(runner.lp, K, Jd, Rd, Pd)
        if not cert.holds[0]:
            total += 1e6
            continue
        total += runner.penalised(runner.score(K, ev.evaluate(K), cert.eigenvalues)[0])
    _STATE["batched_total"] = total
    return total


_FRESH = """
import json, resource, sys, time
from bondpbc.search import load_problem, run_search
r = run_search(load_problem(sys.argv[1]), progress=False)
ch = resource.getrusage(resource.RUSAGE_CHILDREN)
print(json.dumps({"cpu": time.process_time(), "children_cpu": ch.ru_utime + ch.ru_stime,
                  "best": r.best[0].objectives[r.problem.primary.metric],
                  "candidates": r.counts["enumerated"]}))
"""


def _fresh(name: str = "quarter_car_comfort") -> None:
    """One bundled search in a fresh interpreter (imports, set-up, edit structures)."""
    import json
    import subprocess
    import sys

    out = subprocess.run(
        [sys.executable, "-c", _FRESH, name], capture_output=True, text=True, check=True
    )
    _STATE.setdefault("fresh", []).append(json.loads(out.stdout.strip().splitlines()[-1]))


def _forked_setup() -> None:
    import time

    from bondpbc.report.design_search import SEARCH_PROBLEMS, prepare

    t0 = time.process_time()
    prepare(SEARCH_PROBLEMS)
    _STATE["prepare_cpu"] = time.process_time() - t0


def _forked() -> None:
    """Each bundled search in a forked child; its CPU seconds and best objective."""
    import json
    import os
    import time

    from bondpbc.report.design_search import SEARCH_PROBLEMS, search_task

    got = {}
    for name in SEARCH_PROBLEMS:
        r, w = os.pipe()
        pid = os.fork()
        if pid == 0:  # the child: one search, its CPU, then exit without cleanup
            os.close(r)
            t0 = time.process_time()
            out = search_task(name)
            msg = [time.process_time() - t0, out["rows"][0]["objectives"][out["primary"]]]
            # the optimisers' evaluations (a tree before SearchResult.optimiser_runs: none)
            msg.append(sum(x["evaluations"] for x in out.get("optimiser_runs", ())) or None)
            os.write(w, json.dumps(msg).encode())
            os._exit(0)
        os.close(w)
        data = b""
        while chunk := os.read(r, 65536):
            data += chunk
        os.close(r)
        os.waitpid(pid, 0)
        got[name] = json.loads(data)
    _STATE["forked"] = got


def cases() -> list[Case]:
    """The search cases."""
    return [
        Case(
            "search_bundled_fresh",
            run=_fresh,
            target="<= 3.5 s CPU for one bundled search in a fresh process (issue 11)",
            repeat=1,
        ),
        Case(
            "search_quarter_car",
            run=_run,
            setup=_setup,
            baselines=(
                Baseline("same search on dask LocalCluster, 2 worker processes", _dask, repeat=1),
            ),
            target=">= 10000 candidates/min (2027 in <= 12.2 s)",
            target_seconds=(N_RANDOM + N_H2) / 10000 * 60,
            repeat=1,
        ),
        Case(
            "search_edit_structures",
            run=_structures,
            setup=_warm_structures,
            baselines=(
                Baseline("old path: engine design per edit set per plant", _old_structures, 1),
            ),
            target="symbolic once per structure",
            repeat=1,
        ),
        Case(
            "search_evaluate_one",
            run=lambda: _evaluate_one(0),
            setup=_eval_setup,
            baselines=(
                Baseline(
                    "batched path: certify, evaluate, score, penalised (before the lean one)",
                    _batched_path,
                    repeat=3,
                ),
                Baseline(
                    "general-size kernel (the evaluator before the fixed-size one)",
                    lambda: _evaluate_one(1),
                    repeat=3,
                ),
                Baseline(
                    "scalar fixed-size kernel (the evaluator before the lane kernel)",
                    lambda: _evaluate_one(3),
                    repeat=3,
                ),
            ),
            target=">= 1.5x the general kernel per optimiser evaluation",
            target_ratio=1.5,
            repeat=3,
        ),
        Case(
            "search_task_forked",
            run=_forked,
            setup=_forked_setup,
            target="<= 2 s CPU per bundled search (issue 11; see cpu_seconds)",
            repeat=1,
        ),
    ]


def annotate(records: list[dict[str, Any]]) -> list[str]:
    """Add candidates per minute to the search record; return a summary line.

    Examples
    --------
    >>> recs = [{"case": "search_quarter_car", "seconds": 6.081, "baseline_seconds": None}]
    >>> annotate(recs)
    ['search_quarter_car: 20000 candidates/min local']
    """
    out = []
    n = N_RANDOM + N_H2
    for rec in records:
        if rec.get("case") == "search_task_forked" and _STATE.get("forked"):
            got = _STATE["forked"]
            rec["cpu_seconds"] = {k: round(v[0], 3) for k, v in got.items()}
            rec["best_objective"] = {k: v[1] for k, v in got.items()}
            rec["optimiser_evaluations"] = {k: v[2] for k, v in got.items()}
            # the parent's share (what the searches inherit is paid there, once)
            rec["prepare_cpu_seconds"] = round(_STATE.get("prepare_cpu", math.nan), 3)
            out.append(
                "search_task_forked: "
                + ", ".join(
                    f"{k} {v[0]:.2f} s CPU (best {v[1]:.6g}, optimiser evaluations {v[2]})"
                    for k, v in got.items()
                )
            )
            continue
        if rec.get("case") == "search_bundled_fresh" and _STATE.get("fresh"):
            f = _STATE["fresh"][-1]
            rec["cpu_seconds"] = round(f["cpu"], 2)
            rec["children_cpu_seconds"] = round(f["children_cpu"], 2)
            rec["best_objective"] = f["best"]
            out.append(
                f"search_bundled_fresh: {rec['cpu_seconds']} s CPU in the search's process "
                f"(+{rec['children_cpu_seconds']} s in its structure workers), "
                f"{f['candidates']} candidates, best {f['best']:.6g}"
            )
            continue
        if rec.get("case") == "search_edit_structures" and "structures_solved" in _STATE:
            rec["structures_solved"] = _STATE["structures_solved"]
            rec["old_structures_solved"] = _STATE.get("old_structures_solved")
            out.append(
                f"search_edit_structures: {rec['structures_solved']} of "
                f"{_STATE['structures_total']} solved "
                f"(old path {rec['old_structures_solved']})"
            )
            continue
        if rec.get("case") == "search_evaluate_one" and rec.get("seconds"):
            rec["ms_per_evaluation"] = round(1e3 * rec["seconds"] / N_EVAL, 3)
            line = f"search_evaluate_one: {rec['ms_per_evaluation']} ms per evaluation"
            if rec.get("baseline_seconds"):
                rec["baseline_ms_per_evaluation"] = round(1e3 * rec["baseline_seconds"] / N_EVAL, 3)
                line += f" ({rec.get('baseline')}: {rec['baseline_ms_per_evaluation']} ms)"
            if "batched_total" in _STATE:  # the lean and the batched path: the same costs
                rec["same_total_as_batched_path"] = _evaluate_one(0) == _STATE["batched_total"]
            out.append(line)
            continue
        if rec.get("case") != "search_quarter_car" or not rec.get("seconds"):
            continue
        rec["rate_per_minute"] = round(60 * n / rec["seconds"])
        line = f"search_quarter_car: {rec['rate_per_minute']} candidates/min local"
        if rec.get("baseline_seconds"):
            rec["baseline_rate_per_minute"] = round(60 * n / rec["baseline_seconds"])
            line += f", {rec['baseline_rate_per_minute']} on dask (2 workers)"
        out.append(line)
    return out
