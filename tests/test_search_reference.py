"""The design search on both bundled comfort problems gives today's results.

Reference: ``tests/data/search_reference_main_0342577.json``, recorded from bondpbc main
at commit 0342577 (before edit structures were derived once and shared), by
``run_search(name, progress=False)`` on each bundled problem: the counts, the best
designs (names, parameters, gains, objectives), the baselines, which edit sets are
incompatible and which edit candidates are certified.  The search here runs both
problems in one process, so the second finds every edit structure derived.  The
optimisers' lean path (scipy's Nelder-Mead steps with lazy trial points, the one-gain
certificate, the compiled penalised cost; ``tests/test_search_lazy.py``) gives these
figures unchanged: no figure moved, so no new reference was recorded.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest

from bondpbc.search import run_search
from bondpbc.search.structures import cache_size, clear_cache

REFERENCE = Path(__file__).parent / "data" / "search_reference_main_0342577.json"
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


@pytest.mark.slow
def test_both_bundled_problems_reproduce_the_recorded_results() -> None:
    ref = json.loads(REFERENCE.read_text(encoding="utf-8"))
    clear_cache()
    for name in ("quarter_car_comfort", "quarter_car_table51_comfort"):
        old = ref[name]
        before = cache_size()
        r = run_search(name, progress=False)
        if before:  # the second problem: the same graph, every structure already derived
            assert cache_size() == before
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
