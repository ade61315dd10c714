"""The design-search section of the report, as document blocks (no computation here).

The data is ``report.json``'s ``"design_search"``: one :func:`bondpbc.report.design_search.
summarise` record per problem, or ``{"skipped": reason}``.

Examples
--------
>>> [type(b).__name__ for b in search_blocks({"skipped": "not asked"})]
['Heading', 'Para']
"""

from __future__ import annotations

from typing import Any

from bondpbc.report.document import Block, Bullets, Heading, Para, Table

__all__ = ["SECTION", "search_blocks"]

#: the section's heading
SECTION = "Design search (issue 8): certified designs within the limits"

_UNITS = {
    "wk_rms_acceleration": "m/s^2",
    "peak_body_velocity": "m/s",
    "settling_time": "s",
    "rms_control": "m/s",
    "peak_control": "m/s",
    "rms_tyre_load_fraction": "-",
    "peak_travel": "m",
}


def _h(key: str) -> str:
    return f"{key} [{_UNITS[key]}]" if key in _UNITS else key


def _counts(problems: list[dict[str, Any]]) -> Table:
    rows = []
    for p in problems:
        n = p["counts"]
        rows.append(
            (
                p["problem"],
                n["enumerated"],
                n["solved"],
                n["certified"],
                n["within_limits"],
                p.get("incompatible", 0),
                round(p["seconds"], 1),
                round(p["rate_per_minute"]),
            )
        )
    return Table(
        (
            "problem",
            "enumerated",
            "solved",
            "certified",
            "within limits",
            "incompatible structures",
            "search time [s]",
            "candidates per minute",
        ),
        tuple(rows),
    )


def _designs(p: dict[str, Any]) -> Table:
    rows = p["rows"]
    objs = sorted({k for r in rows for k in r["objectives"]})
    cons = sorted({k for r in rows for k in r["constraints"]})
    out = []
    for r in rows:
        cert = "holds" if r["certified"] else f"fails: {r['failed_check']}"
        cells: list[Any] = [f"{r['role']}: {r['name']}", r["origin"], cert]
        cells += [r["objectives"].get(k) for k in objs]
        for k in cons:
            c = r["constraints"].get(k)
            if c is None:
                cells.append("-")
            else:
                v = "-" if c["value"] is None else f"{c['value']:.4g}"
                cells.append(f"{v} (limit {c['limit']:.4g}) {'ok' if c['holds'] else 'BROKEN'}")
        out.append(tuple(cells))
    return Table(
        ("design", "origin", "certificate", *[_h(k) for k in objs], *[_h(k) for k in cons]),
        tuple(out),
    )


def _optimiser_runs(runs: list[dict[str, Any]]) -> Table:
    """One row per optimiser run: its start, the work it took and what stopped it."""
    rows = []
    for r in runs:
        legs = r.get("legs", [])
        rows.append(
            (
                r["generator"],
                r["start"],
                r["rule"],
                r["iterations"],
                r["evaluations"],
                len(legs) if legs else "-",
                f"{r['best_cost']:.6g}",
                r["reason"],
            )
        )
    return Table(
        (
            "generator",
            "start",
            "rule",
            "iterations",
            "evaluations",
            "legs",
            "best penalised cost",
            "stopped by",
        ),
        tuple(rows),
    )


def search_blocks(data: dict[str, Any]) -> list[Block]:
    """The section: counts of every problem, then per problem its designs and verdicts.

    Examples
    --------
    >>> p = {"problem": "q", "counts": {"enumerated": 3, "solved": 3, "certified": 2,
    ...      "within_limits": 1}, "seconds": 1.0, "rate_per_minute": 180.0, "rows": [],
    ...      "verdicts": ["v"], "searched": "s", "full": True}
    >>> bs = search_blocks({"problems": [p]})
    >>> bs[2].rows[0][:5]
    ('q', 3, 3, 2, 1)
    >>> p["optimiser_runs"] = [{"generator": "h2_optimal", "start": "H2 bounds",
    ...     "rule": "restarts", "iterations": 90, "evaluations": 170, "best_cost": 0.68,
    ...     "reason": "no improvement", "legs": [{}, {}]}]
    >>> search_blocks({"problems": [p]})[-2].rows[0][3:]
    (90, 170, 2, '0.68', 'no improvement')
    """
    out: list[Block] = [Heading(2, SECTION)]
    if "skipped" in data or not data.get("problems"):
        out.append(Para(f"Not run in this report: {data.get('skipped', 'no problem given')}."))
        return out
    problems = data["problems"]
    full = all(p.get("full") for p in problems)
    scope = (
        "each bundled problem unchanged, exactly what `bondpbc search NAME` runs"
        if full
        else "REDUCED problems (see each problem's scope below): the figures are not those "
        "of `bondpbc search NAME`"
    )
    out.append(
        Para(
            "Run in this report (`bondpbc.search.run_search`, "
            f"{scope}): every candidate certified before it is simulated, under the "
            "actuator's saturation; a design counts as within limits when certified and every "
            "limit holds on every scenario. Counts, figures and verdicts below are this run's."
        )
    )
    out.append(_counts(problems))
    for p in problems:
        out.append(Heading(3, p["problem"]))
        what = "the bundled problem" if p.get("full") else "REDUCED problem"
        out.append(Para(f"Searched ({what}): {p['searched']}."))
        if p.get("failed_checks"):
            out.append(
                Para(
                    "Candidates failing their certificate, by first failing check: "
                    + ", ".join(f"{k}: {v}" for k, v in p["failed_checks"].items())
                    + "."
                )
            )
        if p["rows"]:
            out.append(_designs(p))
        if p.get("optimiser_runs"):
            out.append(Para("Optimiser runs (Nelder-Mead; the stopping rule of each):"))
            out.append(_optimiser_runs(p["optimiser_runs"]))
        out.append(Bullets(tuple(p["verdicts"])))
    return out
