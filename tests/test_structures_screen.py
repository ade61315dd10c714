"""Edit structures: screened in this process, only the survivors derived by the engine.

``derive_structures`` decides the linear matching test here (the edited graphs' ``J``,
``R`` at the random points) and hands only the structures it does not refuse to the
engine, in a fork pool when asked; the results must not depend on the pool.
"""

from __future__ import annotations

from typing import Any

import pytest

import bondpbc.designs as designs_pkg
from bondpbc.bondgraph import load_model
from bondpbc.search import load_problem
from bondpbc.search.generators import _edit_sets, _h2_bounds_gain
from bondpbc.search.structures import cache_size, clear_cache, derive_structures

NOMINAL = {"a1": 0.1**2.5, "r1": 10**2.5, "Kp": 10.0}


def _derive(workers: int) -> list[Any]:
    clear_cache()
    g = load_model("quarter_car")
    return derive_structures(g, _edit_sets(g, 1), NOMINAL, workers=workers)


def test_only_the_survivors_of_the_linear_test_reach_the_engine(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    calls: list[Any] = []
    real = designs_pkg.design

    def counting(spec: Any) -> Any:
        calls.append(spec.method.edits)
        return real(spec)

    monkeypatch.setattr(designs_pkg, "design", counting)
    got = _derive(workers=1)
    tested = [s for s in got if s.how == "linear matching test"]
    assert len(got) == 21 and len(tested) == 18  # 21 single edits, 18 refused by the test
    assert all(not s.solved and "rank" in s.reason for s in tested)
    survivors = [s.edits for s in got if s.how == "engine"]
    assert calls == survivors and len(calls) == 3
    assert all(s.solved for s in got if s.how == "engine")


def test_the_fork_pool_derives_the_same_structures() -> None:
    serial = _derive(workers=1)
    forked = _derive(workers=2)
    assert [s.label for s in forked] == [s.label for s in serial]
    assert [(s.how, s.reason) for s in forked] == [(s.how, s.reason) for s in serial]
    for a, b in zip(forked, serial, strict=True):
        assert (a.matrices is None) == (b.matrices is None)
        if a.matrices is not None and b.matrices is not None:
            assert all(x == y for x, y in zip(a.matrices, b.matrices, strict=True)), a.label


def test_warm_leaves_the_h2_start_to_the_search() -> None:
    from bondpbc.search.engine import warm

    before = _h2_bounds_gain.cache_info().currsize
    warm(load_problem("quarter_car_comfort"))
    assert _h2_bounds_gain.cache_info().currsize == before


@pytest.mark.parametrize("workers", [1, 2])
def test_meanwhile_runs_once_and_its_error_keeps_the_derivations(workers: int) -> None:
    g = load_model("quarter_car")
    sets = _edit_sets(g, 1)
    calls: list[int] = []
    clear_cache()
    got = derive_structures(g, sets, NOMINAL, workers=workers, meanwhile=lambda: calls.append(1))
    assert calls == [1] and sum(s.solved for s in got) == 3
    clear_cache()

    def fails() -> None:
        raise ValueError("meanwhile failed")

    with pytest.raises(ValueError, match="meanwhile failed"):
        derive_structures(g, sets, NOMINAL, workers=workers, meanwhile=fails)
    assert cache_size() == len(sets)  # kept: a second call derives nothing
    again = derive_structures(g, sets, NOMINAL, workers=workers, meanwhile=lambda: calls.append(2))
    assert calls == [1, 2] and [s.label for s in again] == [s.label for s in got]


def test_warm_without_kernels_loads_none() -> None:
    import subprocess
    import sys

    code = (
        "from bondpbc.search.engine import warm\n"
        "from bondpbc.search._qc_lanes import lane_kernel\n"
        "warm('quarter_car_comfort', kernels=False)\n"
        "a = len(lane_kernel.signatures)\n"
        "warm('quarter_car_comfort')\n"
        "print(a, len(lane_kernel.signatures))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split() == ["0", "1"]  # loaded only when asked
