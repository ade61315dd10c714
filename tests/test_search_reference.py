"""The design search on both bundled comfort problems gives the recorded results.

Reference: ``tests/data/search_reference_6ba1ad0.json``, recorded at commit 6ba1ad0 by
``tests/data/record_search_reference.py`` from ``run_search(name, progress=False)`` on
each bundled problem: the counts, the best designs (names, parameters, gains,
objectives), the baselines, which edit sets are incompatible and which edit candidates
are certified.  The search here runs both problems in one process, so the second finds
every edit structure derived.

What moved from ``search_reference_main_0342577.json`` (main at 0342577), and why: the
optimisers' stopping rule changed (Nelder-Mead restarted from its best vertex with
tolerances relative to the problem, :mod:`bondpbc.search.restarts`, instead of one run
with absolute tolerances from a simplex of 0.025 % of the gains).  The recorder refused
unless the old rule (``stopping = "scipy"``) still gives the old reference to 1e-9 and
every candidate of the other generators is unchanged.  Moved: the ``h2_optimal`` and
``state_feedback`` candidates, hence the best designs (quarter_car_comfort's best
``wk_rms_acceleration`` 0.80629878 -> 0.80192323, -0.54 %; Table 5.1's 0.61743187 ->
0.61662005, -0.13 %), the ``h2_optimal`` baseline (0.80867548 -> 0.80192754, -0.83 %;
0.62631408 -> 0.61749523, -1.41 %) and the certified / within-limits counts (2231 ->
1941 and 601 -> 465; 2311 -> 2220 and 746 -> 736: the random gains of
``state_feedback`` are drawn around the best candidate so far, the optimiser's).  The
file's ``moved`` entry has these figures and both rules' optimiser runs.
``test_the_old_rule_still_gives_the_old_reference`` keeps the old rule honest, and
``test_restarts_halve_the_evaluations_and_lose_nothing`` recomputes the conditions of
the change from both rules' runs.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

from bondpbc.search import load_problem, run_search
from bondpbc.search.structures import cache_size, clear_cache

REFERENCE = Path(__file__).parent / "data" / "search_reference_6ba1ad0.json"
OLD_REFERENCE = Path(__file__).parent / "data" / "search_reference_main_0342577.json"
TOL = 1e-9


def _close(a: float, b: float) -> bool:
    if not math.isfinite(a):
        return not math.isfinite(b)
    return abs(a - b) <= TOL * max(abs(a), abs(b), 1e-12)


def _same(old: dict[str, Any], c: Any) -> None:
    assert c.name == old["name"]
    assert set(c.objectives) == set(old["objectives"])
    bad = {k: (v, c.objectives[k]) for k, v in old["objectives"].items()}
    assert all(_close(v, n) for v, n in bad.values()), bad
    assert all(_close(a, b) for a, b in zip(old["K"], c.K, strict=True)), (old["K"], c.K)


def _old_rule(name: str) -> Any:
    p = load_problem(name)
    gens = tuple(
        replace(g, options={**g.options, "stopping": "scipy"})
        if g.kind in ("h2_optimal", "state_feedback")
        else g
        for g in p.generators
    )
    return replace(p, generators=gens)


PROBLEMS = ("quarter_car_comfort", "quarter_car_table51_comfort")


@pytest.fixture(scope="module")
def searches() -> dict[str, dict[str, Any]]:
    """Both problems under both rules, in one process (structures derived once)."""
    clear_cache()
    out: dict[str, dict[str, Any]] = {"new": {}, "old": {}}
    for rule, problem in (("new", lambda name: name), ("old", _old_rule)):
        for name in PROBLEMS:
            before = cache_size()
            out[rule][name] = run_search(problem(name), progress=False)
            if before:  # the same graph: every structure already derived
                assert cache_size() == before
    return out


@pytest.mark.slow
def test_both_bundled_problems_reproduce_the_recorded_results(searches) -> None:
    _check(REFERENCE, searches["new"])


@pytest.mark.slow
def test_the_old_rule_still_gives_the_old_reference(searches) -> None:
    _check(OLD_REFERENCE, searches["old"])


@pytest.mark.slow
def test_restarts_halve_the_evaluations_and_lose_nothing(searches) -> None:
    """The conditions of the rule's change, recomputed: every optimiser run at least as
    good as the old rule's same run (0.05 % allowed), the evaluations of each search
    halved or better, and the search's must-shows (the best within 1 % of the H2-optimal
    state feedback, below passive and the tuned skyhook, all within the limits)."""
    total = {"new": 0, "old": 0}
    for name in PROBLEMS:
        new, old = searches["new"][name], searches["old"][name]
        assert len(new.optimiser_runs) == len(old.optimiser_runs) == 4
        for a, b in zip(new.optimiser_runs, old.optimiser_runs, strict=True):
            assert (a.generator, a.rule, b.rule) == (b.generator, "restarts", "scipy")
            assert a.best_cost <= b.best_cost * (1 + 5e-4), (name, a, b)
            assert a.reason in ("no improvement", "iteration cap", "evaluation cap")
        total["new"] += sum(x.evaluations for x in new.optimiser_runs)
        total["old"] += sum(x.evaluations for x in old.optimiser_runs)
        prim = new.problem.primary.metric
        best = new.best[0]
        assert best.within_limits
        assert best.objectives[prim] <= old.best[0].objectives[prim] * (1 + 5e-4)
        h2 = new.baselines["h2_optimal"]
        assert h2.within_limits and best.objectives[prim] <= 1.01 * h2.objectives[prim]
        for k in ("passive", "skyhook"):
            assert new.baselines[k].within_limits
            assert best.objectives[prim] < new.baselines[k].objectives[prim]
        assert not new.baselines["thesis"].within_limits  # the thesis's law breaks them
    assert total["new"] <= total["old"] / 2, total


def _check(path: Path, results: dict[str, Any]) -> None:
    ref = json.loads(path.read_text(encoding="utf-8"))
    for name in PROBLEMS:
        old = ref[name]
        r = results[name]
        assert dict(r.counts) == old["counts"]
        assert [c.name for c in r.best] == [c["name"] for c in old["best"]]
        for o, c in zip(old["best"], r.best, strict=True):
            assert c.structure == o["structure"] and c.origin == o["origin"]
            assert all(_close(v, c.params[k]) for k, v in o["params"].items())
            _same(o, c)
        assert sorted(r.baselines) == sorted(old["baselines"])
        for k, o in old["baselines"].items():
            _same(o, r.baselines[k])
        assert [f["structure"] for f in r.failures] == old["incompatible"]
        edits = [c for c in r.candidates if c.origin == "edits"]
        assert [c.certified for c in edits] == old["edits_certified"]
        assert list(dict.fromkeys(c.structure for c in edits)) == old["solved_structures"]
