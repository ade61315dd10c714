"""Design specs on one plant structure run in one worker: every outcome equal to the spec's
own design recomputed here; a spec's error or time limit stays its own."""

from __future__ import annotations

import contextlib
import dataclasses
import time

from bondpbc.designs import design, load_spec
from bondpbc.designs.budget import Budget, BudgetExceeded, bounded
from bondpbc.report.design_groups import SpecTimeout, design_group_task, with_time_limit
from bondpbc.report.designs import (
    ENGINE_SPECS,
    bundled_specs,
    collect_designs,
    design_task,
    submit_designs,
)
from bondpbc.report.tasks import TaskPool


def test_grouped_designs_equal_each_design_alone() -> None:
    names = [*bundled_specs(), *ENGINE_SPECS]
    with TaskPool(2) as pool:
        labels = submit_designs(pool, names, timeout=120)
        tasks = sorted(pool.names)
        out = collect_designs(pool, labels)
    assert labels == names
    groups = [t for t in tasks if t.startswith('design:["')]
    assert groups  # some specs share a plant structure (the quarter car's two sets)
    assert [o.spec for o in out] == names and all(o.status == "ok" for o in out)
    for o in out:  # recomputed here, in this process, from the spec file
        assert o.data == design(load_spec(o.spec)).as_dict(), o.spec
    lmi = next(o for o in out if o.spec == "quarter_car_lmi")
    assert lmi.numeric == design_task("quarter_car_lmi")["numeric_law"]


def test_an_error_in_a_group_is_that_specs_alone() -> None:
    bad = dataclasses.replace(load_spec("quarter_car_es"), target={"no_state": 1.0})
    items = [("ok_first", load_spec("quarter_car_es")), ("bad", bad), "quarter_car_thesis"]
    with TaskPool(1) as pool:
        out = collect_designs(pool, submit_designs(pool, items, timeout=120))
    assert [o.status for o in out] == ["ok", "error", "ok"]
    assert out[1].message.startswith("DesignError") and "no_state" in out[1].message
    assert out[0].holds is True and out[2].holds is False  # the thesis law fails Rd >= 0


def _sleep(seconds: float) -> dict[str, float]:
    time.sleep(seconds)
    return {"slept": seconds}


def _inner_budget(seconds: float) -> dict[str, str]:
    """An engine step with its own, longer budget (designs.budget) that it catches."""
    # an engine fallback would go on after its budget ran out; the spec's limit still stops it
    with contextlib.suppress(BudgetExceeded):
        bounded("inner step", time.sleep, seconds, budget=Budget(seconds=30.0))
    time.sleep(seconds)
    return {"finished": "yes"}


def test_each_spec_keeps_its_own_time_limit() -> None:
    t0 = time.perf_counter()
    got = design_group_task([0.0, 30.0, 0.0], 0.3, _sleep)
    assert time.perf_counter() - t0 < 10.0
    assert [g["status"] for g in got] == ["ok", "timeout", "ok"]
    assert got[1]["message"] == "did not finish within 0.3 s"
    assert got[2]["slept"] == 0.0 and got[1]["seconds"] >= 0.3
    # an inner budget caught inside the spec does not swallow the spec's limit
    (inner,) = design_group_task([30.0], 0.3, _inner_budget)
    assert inner["status"] == "timeout"


def test_time_limit_restores_the_previous_handler() -> None:
    import signal

    before = signal.getsignal(signal.SIGALRM)
    assert with_time_limit(5.0, sum, [2, 3]) == 5
    assert signal.getsignal(signal.SIGALRM) is before
    assert signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0)
    try:
        with_time_limit(0.05, time.sleep, 5.0)
    except SpecTimeout:
        pass
    else:  # pragma: no cover - the limit did not stop the call
        raise AssertionError("the limit did not stop the call")
    assert signal.getsignal(signal.SIGALRM) is before
