"""The report's design-search section (issue 8), its worker pool and the seeded ISO roads
(issue 10): figures are the run's, a perturbed input changes them."""

from __future__ import annotations

import os
from dataclasses import replace
from typing import Any

import numpy as np
import pytest

from bondpbc.report.design_search import search_task, searched
from bondpbc.report.markdown import SECTIONS, render
from bondpbc.report.markdown_search import SECTION, search_blocks
from bondpbc.report.tasks import Task, TaskPool
from bondpbc.search import load_problem
from bondpbc.search.problem import GeneratorSpec


def _small(grid: int, seeds: int = 1) -> Any:
    """Both bumps and ``seeds`` roads; passive and the thesis law on a ``grid x grid``."""
    p = load_problem("quarter_car_comfort")
    thesis = GeneratorSpec("thesis", {"alpha": [1e-5, 1e-2], "Kp": [0.1, 100.0], "grid": grid})
    return replace(p, scenarios=p.scenarios[: 2 + seeds], generators=(p.generators[0], thesis))


@pytest.fixture(scope="module")
def runs() -> dict[int, dict[str, Any]]:
    return {g: search_task(_small(g)) for g in (3, 4)}


def test_counts_are_the_runs(runs: dict[int, dict[str, Any]]) -> None:
    a, b = runs[3], runs[4]
    # passive + the grid: a perturbed grid changes the count
    assert a["counts"]["enumerated"] == 1 + 9 and b["counts"]["enumerated"] == 1 + 16
    for s in (a, b):
        n = s["counts"]
        assert n["enumerated"] >= n["solved"] >= n["certified"] >= n["within_limits"] >= 1
        assert not s["full"] and "REDUCED" in render({"design_search": {"problems": [s]}})
    md = render({"design_search": {"problems": [a]}})
    n = a["counts"]
    row = f"| {a['problem']} | {n['enumerated']} | {n['solved']} | {n['certified']} | "
    assert row in md and f"{n['within_limits']} |" in md


def test_rows_and_verdicts_follow_the_figures(runs: dict[int, dict[str, Any]]) -> None:
    s = runs[4]
    rows = {r["role"]: r for r in s["rows"]}
    assert {"best", "passive", "thesis"} <= set(rows)
    best = rows["best"]
    assert best["within_limits"] and best["certified"]
    prim = s["primary"]
    th = rows["thesis"]
    broken = [k for k, c in th["constraints"].items() if not c["holds"]]
    assert th["broken"] == broken
    text = " ".join(s["verdicts"])
    if broken:
        assert "breaks the limits " + ", ".join(broken) in text
    else:
        assert "keeps every limit" in text
    # the verdict against passive is recomputed from the two figures
    b, v = best["objectives"][prim], rows["passive"]["objectives"][prim]
    word = "lower" if b < v else "NOT lower"
    assert f"the best ({b:.5g}) is {word}, {100 * (b - v) / v:+.2f} %" in text


def test_section_is_in_the_report_and_says_when_skipped(runs: dict[int, dict[str, Any]]) -> None:
    assert SECTION in SECTIONS
    md = render({"design_search": {"problems": [runs[3]]}})
    assert f"## {SECTION}" in md and searched(_small(3)) in md
    skipped = render({"design_search": {"skipped": "asked not to"}})
    assert "Not run in this report: asked not to." in skipped
    kinds = [type(b).__name__ for b in search_blocks({"problems": [runs[3]]})]
    assert kinds[:3] == ["Heading", "Para", "Table"]


# ------------------------------------------------------------------ worker pool
_BUILT_BEFORE_FORK: list[int] = []


def _read_parent_state() -> tuple[int, list[int]]:
    return os.getpid(), list(_BUILT_BEFORE_FORK)


def _die() -> None:
    os._exit(3)


def test_pool_workers_see_the_parent_and_report_failures() -> None:
    _BUILT_BEFORE_FORK[:] = [7, 8]
    with TaskPool(2) as pool:
        pool.submit(Task("state", _read_parent_state))
        pool.submit(Task("dies", _die))
        pool.submit(Task("raises", int, ("x",)))
        pid, seen = pool.result("state").value
        dies, raises = pool.result("dies"), pool.result("raises")
    assert pid != os.getpid() and seen == [7, 8]  # a fork: nothing rebuilt or re-imported
    assert dies.status == "error" and "exited with code 3" in dies.message
    assert raises.status == "error" and raises.message.startswith("ValueError: invalid literal")
    with TaskPool(1) as pool, pytest.raises(ValueError, match="already submitted"):
        pool.submit(Task("a", abs, (1,)))
        pool.submit(Task("a", abs, (1,)))


def test_pool_time_limit_is_counted_from_the_tasks_start() -> None:
    import time

    with TaskPool(1) as pool:
        pool.submit(Task("first", time.sleep, (0.6,)))
        pool.submit(Task("second", time.sleep, (0.3,), timeout=2.0))  # waits for a worker
        assert pool.result("second").status == "ok"
        pool.submit(Task("third", time.sleep, (30.0,), timeout=0.2))
        t = pool.result("third")
    assert t.status == "timeout" and t.message == "did not finish within 0.2 s"


def _try_acquire(lock: Any, timeout: float) -> bool:
    """Acquire every lock of tqdm's write lock within ``timeout`` (its own ``acquire``
    returns nothing); False, with nothing held, when one cannot be had."""
    got = []
    for lk in lock.locks:
        if not lk.acquire(timeout=timeout):
            for g in reversed(got):
                g.release()
            return False
        got.append(lk)
    return True


def _bar_in_child() -> int:
    import io

    from tqdm import tqdm

    with tqdm(total=3, file=io.StringIO()) as b:
        b.update(3)
    return 3


def test_pool_worker_does_not_wait_on_a_tqdm_lock_held_at_the_fork() -> None:
    """A parent thread (tqdm's monitor, a shown bar) holding tqdm's lock at the fork must
    not leave the worker's first bar waiting forever (it did: reproduce hung in a search)."""
    import multiprocessing
    import threading

    from tqdm import std, tqdm

    # a lock of its own for this test (another test's worker may share the old one)
    lk = std.TqdmDefaultWriteLock
    saved = getattr(lk, "mp_lock", None), lk.th_lock, tqdm.get_lock()
    std.TqdmDefaultWriteLock.mp_lock = multiprocessing.RLock()
    std.TqdmDefaultWriteLock.th_lock = threading.RLock()
    tqdm.set_lock(std.TqdmDefaultWriteLock())
    held, release = threading.Event(), threading.Event()

    def hold() -> None:
        lock = tqdm.get_lock()
        if _try_acquire(lock, 5):
            try:
                held.set()
                release.wait(10)
            finally:
                lock.release()

    th = threading.Thread(target=hold)
    th.start()
    try:
        assert held.wait(6), "tqdm's lock is held by something else in this process"
        with TaskPool(1) as pool:
            pool.submit(Task("bar", _bar_in_child, timeout=20.0))
            out = pool.result("bar")
    finally:
        release.set()
        th.join()
        std.TqdmDefaultWriteLock.mp_lock, std.TqdmDefaultWriteLock.th_lock = saved[:2]
        tqdm.set_lock(saved[2])
    assert out.status == "ok" and out.value == 3, out.message


def _hold_tqdm_lock_forever() -> None:
    import time

    from tqdm import tqdm

    tqdm.get_lock().acquire()
    time.sleep(60)


def test_a_worker_stopped_holding_tqdms_lock_leaves_the_parents_bars_free() -> None:
    from tqdm import tqdm

    with TaskPool(1) as pool:
        pool.submit(Task("holder", _hold_tqdm_lock_forever, timeout=1.0))
        assert pool.result("holder").status == "timeout"
    lock = tqdm.get_lock()
    got = _try_acquire(lock, 3)
    if got:
        lock.release()
    assert got, "a stopped worker left tqdm's shared lock held"


# ------------------------------------------------------------------ ISO roads
def test_iso_psd_check_on_the_seeds_used() -> None:
    from scipy.signal import welch

    from bondpbc.report.baselines import ISO_ROAD, road_psd_check
    from bondpbc.sim.roads import GD_N0, ISO8608Road

    seeds = tuple(ISO_ROAD["seeds"])
    assert len(seeds) >= 8
    length = ISO_ROAD["speed"] * ISO_ROAD["duration"]
    c = road_psd_check("C", length, ISO_ROAD["dx"], seeds)
    # independent: Welch of each profile, mean spectrum, Gd(n0) = median of S (n/n0)^2
    Ss = []
    for s in seeds:
        _, z = ISO8608Road("C", 1.0, length, seed=s, dx=ISO_ROAD["dx"]).profile()
        n, S = welch(z, fs=1 / ISO_ROAD["dx"], nperseg=256, detrend="linear")
        Ss.append(S)
    band = (n >= 0.05) & (n <= 1.0)
    gd = float(np.median(np.mean(Ss, axis=0)[band] * (n[band] / 0.1) ** 2))
    assert c["gd_pooled"] == pytest.approx(gd, rel=1e-12)
    assert c["deviation_percent"] == pytest.approx(100 * (gd / GD_N0["C"] - 1), rel=1e-12)
    assert f"{c['deviation_percent']:+.1f} %" in c["text"] and str(seeds[-1]) in c["text"]
    other = road_psd_check("C", length, ISO_ROAD["dx"], seeds[:2])
    assert other["gd_pooled"] != c["gd_pooled"]  # the figure follows the roads


def test_iso_rows_are_means_over_the_seeds() -> None:
    from bondpbc.cases import suspension
    from bondpbc.report.baselines import ISO_ROAD, iso_rows
    from bondpbc.sim import simulate
    from bondpbc.sim.metrics import suspension_metrics, suspension_metrics_batch
    from bondpbc.sim.roads import ISO8608Road

    loop = suspension.passive_loop("appendix")
    row = iso_rows({"passive": loop})["passive"]
    wk, rv = [], []
    for s in ISO_ROAD["seeds"]:
        road = ISO8608Road("C", 20.0, 100.0, seed=s, dx=ISO_ROAD["dx"])
        r = simulate(loop, (0.0, 5.0), inputs={"vin": road}, t_eval=np.linspace(0, 5, 2001))
        rv.append(suspension_metrics(r, loop).rms_velocity)
        # Wk exact in the loop (the rows' method; tests/test_iso_batch.py checks it)
        wk.append(suspension_metrics_batch([loop], [road], 5.0, 0.0025)[0][0].wk_rms_acceleration)
    assert row["seeds"] == len(wk) >= 8
    assert row["rms_velocity"] == pytest.approx(np.mean(rv), rel=1e-9)
    assert row["wk_rms_acceleration"] == pytest.approx(np.mean(wk), rel=1e-12)
    assert row["wk_rms_acceleration_min"] == pytest.approx(min(wk), rel=1e-12)
    assert row["wk_rms_acceleration_max"] == pytest.approx(max(wk), rel=1e-12)


def test_optimiser_runs_are_shown_as_run() -> None:
    """Each Nelder-Mead run's work and stopping reason reach the Markdown section as
    recorded; a smaller iteration budget changes them."""
    p = load_problem("quarter_car_comfort")
    shown = {}
    for cap in (4, 40):
        h2o = GeneratorSpec("h2_optimal", {"iterations": cap})
        small = replace(p, scenarios=p.scenarios[:3], generators=(p.generators[0], h2o))
        s = search_task(small)
        runs = s["optimiser_runs"]
        assert runs and all(r["generator"] == "h2_optimal" for r in runs)
        assert all(r["iterations"] <= cap for r in runs)
        md = render({"design_search": {"problems": [s]}})
        for r in runs:
            row = (
                f"| h2_optimal | {r['start']} | {r['rule']} | {r['iterations']} | "
                f"{r['evaluations']} | {len(r['legs']) or '-'} | {r['best_cost']:.6g} | "
                f"{r['reason']} |"
            )
            assert row in md
        shown[cap] = [(r["iterations"], r["evaluations"]) for r in runs]
    assert shown[4] != shown[40]


def test_pool_submit_all_queues_every_task_before_any_starts() -> None:
    """A worker that falls free while a batch is being queued takes the batch's first task,
    not a task queued before the batch (the report's two searches ahead of the ISO rows);
    a name repeated inside the batch or a wait for an unknown task is refused whole."""
    with TaskPool(2) as pool:
        pool.submit(Task("busy", time_sleep, (1.0,)))
        pool.submit(Task("short", time_sleep, (0.05,)))
        pool.submit(Task("earlier", abs, (-1,)))
        pool.submit_all([Task("s0", abs, (-2,)), Task("s1", abs, (-3,), after=("s0",))], True)
        for n in ("busy", "short", "earlier", "s0", "s1"):
            assert pool.result(n).ok
        starts = {n: a for n, (a, _) in pool.spans(0.0).items()}
        assert starts["s0"] <= starts["earlier"] and starts["s1"] <= starts["earlier"]
        with pytest.raises(ValueError, match="'x' was already submitted"):
            pool.submit_all([Task("x", abs, (1,)), Task("x", abs, (2,))])
        with pytest.raises(ValueError, match="waits for \\['nowhere'\\]"):
            pool.submit_all([Task("y", abs, (1,), after=("nowhere",))])
        assert "x" not in pool.names and "y" not in pool.names


def time_sleep(s: float) -> float:
    import time

    time.sleep(s)
    return s
