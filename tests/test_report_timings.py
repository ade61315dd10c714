"""Where reproduce's time went: the clock, the worker times and how they are printed."""

from __future__ import annotations

import time

from bondpbc.report.markdown import render
from bondpbc.report.tasks import Task, TaskPool
from bondpbc.report.timings import Clock, timing_lines


def test_clock_adds_up_sections_of_one_name() -> None:
    c = Clock()
    for _ in range(2):
        with c.section("runs"):
            time.sleep(0.02)
    with c.section("figure"):
        pass
    assert list(c.parts) == ["runs", "figure"]
    assert c.parts["runs"] >= 0.04 > c.parts["figure"]


def test_clock_times_a_section_that_raises() -> None:
    c = Clock()
    try:
        with c.section("boom"):
            time.sleep(0.01)
            raise ValueError("x")
    except ValueError:
        pass
    assert c.parts["boom"] >= 0.01


def test_pool_seconds_are_each_tasks_own() -> None:
    with TaskPool(2) as pool:
        pool.submit(Task("slow", time.sleep, (0.2,)))
        pool.submit(Task("quick", abs, (-1,)))
        pool.result("slow"), pool.result("quick")
        got = pool.seconds()
    assert set(got) == {"slow", "quick"}
    assert got["slow"] >= 0.2 > got["quick"]


def test_timing_lines_longest_first_and_grouped_by_kind() -> None:
    t = {
        "total": 9.0,
        "here": {"bump runs": 0.5, "traction runs": 2.25},
        "workers": {"design:a": 1.0, "design:b": 3.0, "iso:x": 2.0, "figures": 0.5},
    }
    assert timing_lines(t) == [
        "time here: traction runs 2.2 s, bump runs 0.5 s",
        "time in workers: design (2 tasks) 4.0 s, iso 2.0 s, figures 0.5 s",
    ]
    assert timing_lines({}) == []


def test_report_ends_with_the_timings() -> None:
    md = render({"seconds": 3.0, "timings": {"here": {"bump runs": 1.5}}})
    assert md.rstrip().endswith("- time here: bump runs 1.5 s")
    assert "time here" not in render({"seconds": 3.0})


def test_spans_place_sections_and_tasks_on_one_time_line() -> None:
    c = Clock()
    with c.section("first"):
        time.sleep(0.05)
    with TaskPool(1) as pool:
        pool.submit(Task("after", time.sleep, (0.1,), after=()))
        pool.result("after")
        spans = pool.spans(c.origin)
    with c.section("first"):  # a second block of the same name extends its span
        pass
    a, b = c.spans["first"]
    s, e = spans["after"]
    assert 0.0 <= a < 0.05 <= b
    assert s >= 0.05 and e - s >= 0.1  # the task started after the first block ended
    assert b >= e  # the second block of "first" ran after the task


def test_clock_calls_between_at_each_section_edge_and_poll_starts_queued_work() -> None:
    with TaskPool(1) as pool:
        calls: list[int] = []
        c = Clock(between=lambda: (calls.append(1), pool.poll())[0])
        pool.submit(Task("a", time.sleep, (0.1,)))
        pool.submit(Task("b", abs, (-1,)))
        with c.section("work here"):
            time.sleep(0.4)  # "a" finishes meanwhile; "b" waits for a free worker
        assert len(calls) == 2
        assert "a" in pool.seconds()  # collected at the section's end, "b" started there
        b0 = pool.spans(c.origin)  # "b" not finished yet or just now
        got = pool.result("b")
        assert got.value == 1 and got.started - c.origin <= c.spans["work here"][1] + 0.05
        assert "a" in b0
