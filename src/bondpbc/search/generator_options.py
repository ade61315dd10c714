"""The options each design-search generator reads, and their checks.

A generator's options (``[[generators]]`` keys beside ``kind`` in a problem file, or
``GeneratorSpec.options``) are read when the generator runs.  Checked only then, a typo
(``iteratons = 600``) would be ignored silently and a bad value (``grid = "many"``) would
fail minutes into a search with no file line.  :data:`OPTIONS` names every option of
every kind with its check; :func:`option_problems` lists what is wrong with a set of
options (unknown keys, with the near names; values of the wrong type or range), so that
the problem-file reader reports each with its file line and ``GeneratorSpec`` refuses
them at once (``ParameterError``).

Examples
--------
>>> option_problems("h2", {"gird": 5})
[('gird', "unknown option 'gird'; did you mean 'grid'?")]
>>> option_problems("skyhook", {"grid": "many"})
[('grid', "grid = 'many'; give an integer >= 1")]
>>> option_problems("thesis", {"alpha": [1e-5, 1e-2], "grid": 12})
[]
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from functools import partial
from types import MappingProxyType
from typing import Any

from bondpbc.search.restarts import RULE_FIELDS, rule_problem

__all__ = ["OPTIONS", "option_problems"]

#: a check: the value -> what to give instead ("" when the value is fine)
Check = Callable[[Any], str]


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_real(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _integer(least: int) -> Check:
    def check(v: Any) -> str:
        return "" if _is_int(v) and v >= least else f"give an integer >= {least}"

    return check


def _number(least: float, strict: bool) -> Check:
    word = ">" if strict else ">="

    def check(v: Any) -> str:
        ok = _is_real(v) and (v > least if strict else v >= least)
        return "" if ok else f"give a number {word} {least:g}"

    return check


def _span(positive: bool) -> Check:
    want = "give [lo, hi] with 0 < lo <= hi" if positive else "give [lo, hi] with 0 <= lo <= hi"

    def check(v: Any) -> str:
        if not (isinstance(v, list | tuple) and len(v) == 2 and all(_is_real(x) for x in v)):
            return want
        lo, hi = float(v[0]), float(v[1])
        return "" if (lo > 0 if positive else lo >= 0) and lo <= hi else want

    return check


def _choice(*words: str, case: bool = True) -> Check:
    shown = " or ".join(repr(w) for w in words)

    def check(v: Any) -> str:
        if not isinstance(v, str):
            return f"give {shown}"
        ok = v in words if case else v.lower() in {w.lower() for w in words}
        return "" if ok else f"give {shown}"

    return check


#: scipy.optimize.minimize methods that need no gradient from the caller (finite
#: differences where they use one), and "none" (no local optimisation)
_LOCAL = (
    "Nelder-Mead",
    "Powell",
    "CG",
    "BFGS",
    "L-BFGS-B",
    "TNC",
    "COBYLA",
    "COBYQA",
    "SLSQP",
    "trust-constr",
    "none",
)

#: the stopping rule of the Nelder-Mead runs: ``search.restarts.RestartRule``'s own checks
#: (``iterations`` is the rule's too)
_RULE: dict[str, Check] = {
    "stopping": _choice("restarts", "scipy"),
    **{key: partial(rule_problem, key) for key in RULE_FIELDS},
}

#: generator kind -> option -> its check (every option a generator reads)
OPTIONS: Mapping[str, Mapping[str, Check]] = MappingProxyType(
    {
        "passive": MappingProxyType({}),
        "thesis": MappingProxyType({"alpha": _span(True), "Kp": _span(True), "grid": _integer(1)}),
        "skyhook": MappingProxyType(
            {
                "c_sky": _span(False),
                "grid": _integer(1),
                "optimiser": _choice("bounded", "none"),
            }
        ),
        "h2": MappingProxyType(
            {
                "grid": _integer(1),
                "vc_max": _span(True),
                "tyre_load_fraction": _span(True),
                "travel_max": _span(True),
            }
        ),
        "h2_optimal": MappingProxyType(_RULE),
        "edits": MappingProxyType(
            {
                "max_edits": _integer(1),
                "modulus": _span(True),
                "resistance": _span(True),
                "Kp": _span(True),
                "samples": _integer(1),
            }
        ),
        "state_feedback": MappingProxyType(
            {
                "samples": _integer(1),
                "spread": _number(0.0, strict=False),
                "chunk": _integer(1),
                "optimiser": _choice(*_LOCAL, case=False),
                "restarts": _integer(0),
                **_RULE,
            }
        ),
        "traction": MappingProxyType(
            {
                "torque_bound": _number(0.0, strict=True),
                "grid": _integer(1),
                "maxfev": _integer(1),
                "anti_windup": _number(0.0, strict=False),
            }
        ),
    }
)


def option_problems(kind: str, options: Mapping[str, Any]) -> list[tuple[str, str]]:
    """``(key, message)`` for each option of a ``kind`` generator that is unknown or has a
    value its generator cannot use, in the order given (empty: all fine).

    An unknown ``kind`` gives no problems here: the kind itself is checked where the
    generator is named.

    Examples
    --------
    >>> option_problems("state_feedback", {"optimiser": "powell", "restarts": -1})
    [('restarts', 'restarts = -1; give an integer >= 0')]
    """
    from bondpbc.bondgraph._toml import _did_you_mean

    known = OPTIONS.get(kind)
    if known is None:
        return []
    out: list[tuple[str, str]] = []
    for key, value in options.items():
        check = known.get(key)
        if check is None:
            hint = _did_you_mean(key, list(known)) if known else "; it takes no options"
            out.append((key, f"unknown option {key!r}{hint}"))
            continue
        want = check(value)
        if want:
            out.append((key, f"{key} = {value!r}; {want}"))
    return out
