"""The design search in the report (issue 8): the bundled quarter-car problems, run here.

:func:`search_task` runs :func:`bondpbc.search.run_search` on one problem and
:func:`summarise` turns its :class:`~bondpbc.search.SearchResult` into the plain data the
report prints: the candidates counted (enumerated / solved / certified / within limits),
what was searched, the best certified design within every limit beside the baselines
(passive, the thesis's law, tuned skyhook, H2-optimal) with every objective and limit,
and the verdicts computed from those figures (lower than each baseline or not, the gap
to the H2 optimum, which limits the thesis's law breaks).  Nothing is cached: every
figure is the run's.

Examples
--------
>>> from dataclasses import replace
>>> from bondpbc.search import load_problem
>>> p = load_problem("quarter_car_comfort")
>>> small = replace(p, scenarios=p.scenarios[:3], generators=p.generators[:2])
>>> s = search_task(small)
>>> s["counts"]["enumerated"] == 1 + 12 * 12, s["full"]
(True, False)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from bondpbc.search import DesignProblem, SearchResult, load_problem, run_search

__all__ = [
    "BASELINE_ORDER",
    "SEARCH_PROBLEMS",
    "prepare",
    "search_task",
    "searched",
    "summarise",
]

#: the bundled problems of issue 8, both parameter sets
SEARCH_PROBLEMS: tuple[str, ...] = ("quarter_car_comfort", "quarter_car_table51_comfort")
#: the baselines the best design is compared with, in the table's order
BASELINE_ORDER: tuple[str, ...] = (
    "passive",
    "thesis",
    "thesis_published",
    "skyhook",
    "h2_optimal",
)
#: the best design must come within this many per cent of the H2 optimum (issue 8)
H2_GAP_PERCENT = 1.0


def searched(problem: DesignProblem) -> str:
    """What the search covered, in words: plant, scenarios, objectives, limits, generators.

    Examples
    --------
    >>> print(searched(load_problem("quarter_car_comfort")).split("; ")[0])
    plant quarter_car (parameter set appendix)
    """
    labels: dict[str, dict[str, list[str]]] = {}
    for s in problem.scenarios:
        seed = getattr(s, "seed", None)
        key = s.label.replace(f", seed {seed}", "") if seed is not None else s.label
        got = labels.setdefault(s.group, {}).setdefault(key, [])
        got.append(str(seed) if seed is not None else "")
    parts = []
    for g, by in labels.items():
        items = [
            k + (f" x {len(v)} seeds ({', '.join(v)})" if any(v) else "") for k, v in by.items()
        ]
        parts.append(f"{g}: {', '.join(items)}")
    scen = "; ".join(parts)
    cons = ", ".join(
        f"{c.metric} {'<=' if c.bound == 'max' else '>='} {c.limit:.4g}"
        for c in problem.constraints
    )
    gens = ", ".join(g.kind for g in problem.generators)
    return (
        f"plant {problem.plant} (parameter set {problem.parameter_set}); "
        f"{len(problem.scenarios)} scenarios ({scen}); "
        f"primary objective {problem.primary.metric}; limits {cons or 'none'}; "
        f"generators {gens or 'none'}; step {problem.dt:g} s, seed {problem.seed}"
    )


def _row(role: str, c: Any) -> dict[str, Any]:
    d = c.as_dict()
    return {
        "role": role,
        "name": d["name"],
        "origin": d["origin"],
        "structure": d["structure"],
        "certified": d["certified"],
        "failed_check": d["failed_check"],
        "within_limits": d["within_limits"],
        "objectives": d["objectives"],
        "constraints": d["constraints"],
        "broken": list(c.broken),
        "law": d["law"],
        "edits": d["edits"],
    }


def _verdicts(prim: str, best: dict[str, Any] | None, rows: list[dict[str, Any]]) -> list[str]:
    out: list[str] = []
    by = {r["role"]: r for r in rows}
    for role, how in (("thesis", ""), ("thesis_published", ", as published (unsaturated),")):
        th = by.get(role)
        if th is None:
            continue
        broken = th["broken"]
        cert = "certified" if th["certified"] else f"not certified ({th['failed_check']})"
        out.append(
            f"The thesis's law (5.10){how} is {cert} and "
            + ("breaks the limits " + ", ".join(broken) if broken else "keeps every limit")
            + " on these scenarios."
        )
    if best is None:
        out.append("No candidate is certified and within every limit: nothing to compare.")
        return out
    b = best["objectives"].get(prim)
    for role in BASELINE_ORDER:
        r = by.get(role)
        if r is None or b is None:
            continue
        v = r["objectives"].get(prim)
        if v is None or not math.isfinite(v) or v == 0:
            out.append(f"{role}: no {prim} to compare.")
            continue
        change = 100.0 * (b - v) / v
        if role == "h2_optimal":
            if change < 0:
                how = "lower than it"
            elif change <= H2_GAP_PERCENT:
                how = f"within {H2_GAP_PERCENT:g} % of it"
            else:
                how = f"NOT within {H2_GAP_PERCENT:g} % of it"
            out.append(
                f"Against the H2-optimal state feedback under the same limits "
                f"({prim} {v:.5g}): the best ({b:.5g}) is {change:+.2f} %, {how}."
            )
            continue
        lower = b < v
        limits = (
            "within every limit"
            if r["within_limits"]
            else "breaking " + (", ".join(r["broken"]) or "its certificate")
        )
        out.append(
            f"Against {role} ({limits}; {prim} {v:.5g}): the best ({b:.5g}) is "
            f"{'lower' if lower else 'NOT lower'}, {change:+.2f} %."
        )
    return out


def summarise(result: SearchResult, full: bool = False) -> dict[str, Any]:
    """The report's data of one search: counts, what was searched, rows and verdicts.

    Parameters
    ----------
    result
        The search.
    full
        The problem is the bundled one unchanged (what ``bondpbc search NAME`` runs).

    Examples
    --------
    >>> from dataclasses import replace
    >>> p = load_problem("quarter_car_comfort")
    >>> r = run_search(replace(p, scenarios=p.scenarios[:3], generators=p.generators[:1]),
    ...                progress=False)
    >>> s = summarise(r)
    >>> s["counts"]
    {'enumerated': 1, 'solved': 1, 'certified': 1, 'within_limits': 1}
    >>> [row["role"] for row in s["rows"]]
    ['best', 'passive', 'thesis', 'thesis_published']
    """
    prob = result.problem
    prim = prob.primary.metric
    best = _row("best", result.best[0]) if result.best else None
    rows = [best] if best is not None else []
    rows += [_row(k, result.baselines[k]) for k in BASELINE_ORDER if k in result.baselines]
    return {
        "problem": prob.name,
        "parameter_set": prob.parameter_set,
        "description": prob.description,
        "full": bool(full),
        "searched": searched(prob),
        "counts": dict(result.counts),
        "failed_checks": result.failed_checks(),
        "incompatible": len(result.failures),
        "seconds": result.seconds,
        "rate_per_minute": result.rate_per_minute,
        "primary": prim,
        "rows": rows,
        "verdicts": _verdicts(prim, best, rows),
        "optimiser_runs": [run.as_dict() for run in result.optimiser_runs],
    }


def search_task(problem: DesignProblem | str) -> dict[str, Any]:
    """Run one search (no progress bar) and :func:`summarise` it.

    A bundled name runs the bundled problem unchanged (``full`` is then true).

    Examples
    --------
    >>> from dataclasses import replace
    >>> p = load_problem("quarter_car_comfort")
    >>> s = search_task(replace(p, scenarios=p.scenarios[:3], generators=p.generators[:1]))
    >>> s["problem"], s["counts"]["certified"]
    ('quarter_car_comfort', 1)
    """
    full = isinstance(problem, str)
    prob = load_problem(problem) if isinstance(problem, str) else problem
    return summarise(run_search(prob, progress=False), full=full)


def search_all(problems: Sequence[DesignProblem | str]) -> list[dict[str, Any]]:
    """:func:`search_task` on each problem in turn, in this one process.

    Searches run in one process share their compiled kernels and set-up (loaded once;
    on a first run compiled once).  A problem that raises gives
    ``{"problem": name, "error": "Type: message"}``.

    Examples
    --------
    >>> search_all(["no_such_problem"])[0]["error"].split(":")[0]
    'ModelFileError'
    """
    out: list[dict[str, Any]] = []
    for prob in problems:
        try:
            out.append(search_task(prob))
        except Exception as exc:  # reported in the section, the other problems still run
            name = prob if isinstance(prob, str) else prob.name
            out.append({"problem": name, "error": f"{type(exc).__name__}: {exc}"})
    return out


def prepare(
    problems: Sequence[DesignProblem | str], workers: int | None = None, kernels: bool = True
) -> int:
    """Derive the edit structures of every problem's ``edits`` generators (and the
    thesis's law, every search's baseline), once.

    Call it before forking one worker per problem: the workers inherit the derived
    structures (problems on the same bond graph with other values share them), so none
    runs sympy for them, and what :func:`bondpbc.search.engine.warm` pays once (road
    inputs, Wk filter, loaded kernels; run here while forked workers derive the
    structures the linear matching test leaves to the engine).  Returns how many
    structures this process now holds.  A problem that fails to load is left to its
    search (which reports the error).  ``kernels=False``: leave the compiled kernels to
    the workers (a caller compiling them elsewhere first, as the report's first run,
    whose search tasks wait for its compile tasks: loading them here would compile them
    a second time).

    Examples
    --------
    >>> from dataclasses import replace
    >>> p = load_problem("quarter_car_comfort")
    >>> small = replace(p, generators=(replace(p.generators[-2], options={"max_edits": 1}),))
    >>> prepare([small], workers=1) >= 21
    True
    """
    from functools import partial

    from bondpbc.errors import BondPBCError
    from bondpbc.search.engine import warm
    from bondpbc.search.generators import edit_structures, thesis_family
    from bondpbc.search.structures import cache_size, default_workers

    for prob in problems:
        try:
            p = load_problem(prob) if isinstance(prob, str) else prob
            thesis_family(p)  # the thesis's law: every search's baseline
            edits = [g for g in p.generators if g.kind == "edits"]
            for i, g in enumerate(edits):  # warm runs here while forked workers derive
                later = partial(warm, p, kernels) if i == 0 else None  # called once, always
                edit_structures(p.plant, g, workers or default_workers(), meanwhile=later)
            if not edits:
                warm(p, kernels)  # inputs, Wk filter, kernels: inherited by the workers
        except BondPBCError:
            continue
    return cache_size()
