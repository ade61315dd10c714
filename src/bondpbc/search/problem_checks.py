"""The value checks of a design problem's parts, run when each part is built.

A problem written in Python (``DesignProblem(...)``, ``dataclasses.replace``) gets the
same refusals as a problem file: a zero or non-finite step, a bump of no height, an
unknown metric, a limit that is not a number, a seed numpy cannot take.  Each failure is a
:class:`FieldError` (a :class:`~bondpbc.errors.ParameterError` that also names the
field), so that the problem-file reader can give the file line of that key.

Examples
--------
>>> from bondpbc.search.problem import Bump
>>> Bump("bump", 0.05, 1.0, 0.0, 3.0)
Traceback (most recent call last):
...
bondpbc.search.problem_checks.FieldError: bump scenario: speed = 0.0; give a finite number > 0
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

from bondpbc.errors import ParameterError

__all__ = ["DT_MAX", "FieldError", "check_choice", "check_fields", "check_over", "check_problem"]

#: the coarsest evaluator step accepted [s]: ten samples per period of the quarter car's
#: wheel-hop mode (~10 Hz).  Coarser steps bias the Wk-weighted comfort metric (measured,
#: passive quarter car, two scenarios: 1.324 m/s^2 at 5 ms, 1.294 at 10 ms, 1.078 at 50 ms)
#: and at 0.1 s the discretised Wk filter loses its complex poles.
DT_MAX = 0.01


class FieldError(ParameterError):
    """A problem part's field with a value it cannot have; ``key`` names the field.

    Examples
    --------
    >>> FieldError("dt", "problem 'p': dt = 0; give a number > 0").key
    'dt'
    """

    def __init__(self, key: str, message: str) -> None:
        super().__init__(message)
        self.key = key


def _real(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _whole(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _want(kind: str, v: Any) -> str:
    """What to give instead of ``v`` for a field of ``kind`` ("" when ``v`` is fine)."""
    if kind == "positive":
        return "" if _real(v) and v > 0 else "give a finite number > 0"
    if kind == "nonnegative":
        return "" if _real(v) and v >= 0 else "give a finite number >= 0"
    if kind == "finite":
        return "" if _real(v) else "give a finite number"
    if kind == "count":
        return "" if _whole(v) and v >= 1 else "give a whole number >= 1"
    if kind == "seed":
        return "" if _whole(v) and v >= 0 else "give a whole number >= 0"
    if kind == "name":
        return "" if isinstance(v, str) and v.strip() else "give a non-empty name"
    if kind == "fraction":
        return "" if _real(v) and 0 <= v < 1 else "give a number in [0, 1)"
    raise ValueError(kind)  # pragma: no cover - a programming error


def check_fields(what: str, part: Any, fields: Iterable[tuple[str, str]]) -> None:
    """Raise :class:`FieldError` for the first ``(field, kind)`` of ``part`` whose value
    is not of that kind (``positive``, ``nonnegative``, ``finite``, ``count``, ``seed``,
    ``name``, ``fraction``).

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> check_fields("x", SimpleNamespace(n=2, a=-1.0), [("n", "count"), ("a", "positive")])
    Traceback (most recent call last):
    ...
    bondpbc.search.problem_checks.FieldError: x: a = -1.0; give a finite number > 0
    """
    for key, kind in fields:
        v = getattr(part, key)
        want = _want(kind, v)
        if want:
            raise FieldError(key, f"{what}: {key} = {v!r}; {want}")


def check_choice(what: str, key: str, value: Any, allowed: Iterable[str]) -> None:
    """Raise :class:`FieldError` unless ``value`` is one of ``allowed`` (with the near
    names).

    Examples
    --------
    >>> check_choice("objective", "aggregate", "sum", ("mean", "max"))
    Traceback (most recent call last):
    ...
    bondpbc.search.problem_checks.FieldError: objective: aggregate = 'sum'; use 'mean' or 'max'
    """
    from bondpbc.bondgraph._toml import _did_you_mean

    options = list(allowed)
    if isinstance(value, str) and value in options:
        return
    near = _did_you_mean(str(value), options)
    hint = near if "did you mean" in near else "; use " + " or ".join(repr(o) for o in options)
    raise FieldError(key, f"{what}: {key} = {value!r}{hint}")


def check_over(what: str, over: Any) -> tuple[str, ...]:
    """``over`` as a tuple of group names (one name alone is accepted).

    Examples
    --------
    >>> check_over("objective 'x'", "road")
    ('road',)
    """
    groups = (over,) if isinstance(over, str) else over
    try:
        out = tuple(groups)
    except TypeError:
        raise FieldError("over", f"{what}: over = {over!r}; give group names") from None
    if not all(isinstance(g, str) and g for g in out):
        raise FieldError("over", f"{what}: over = {over!r}; give group names")
    return out


def check_problem(problem: Any) -> None:
    """The checks of a :class:`~bondpbc.search.problem.DesignProblem`'s own fields.

    Examples
    --------
    >>> from dataclasses import replace
    >>> from bondpbc.search.problem import load_problem
    >>> replace(load_problem("quarter_car_comfort"), dt=0.1)
    Traceback (most recent call last):
    ...
    bondpbc.search.problem_checks.FieldError: problem 'quarter_car_comfort': dt = 0.1; give \
0 < dt <= 0.01 s (ten samples per wheel-hop period; coarser steps bias the comfort metric)
    """
    from bondpbc.search.problem import (
        Bump,
        Constraint,
        FrictionDraws,
        GeneratorSpec,
        Objective,
        Road,
    )

    what = f"problem {problem.name!r}"
    check_fields(what, problem, [("plant", "name"), ("seed", "seed"), ("top", "count")])
    check_choice(what, "parameter_set", problem.parameter_set, ("appendix", "table51"))
    if not (_real(problem.dt) and 0 < problem.dt <= DT_MAX):
        raise FieldError(
            "dt",
            f"{what}: dt = {problem.dt!r}; give 0 < dt <= {DT_MAX:g} s (ten samples per "
            "wheel-hop period; coarser steps bias the comfort metric)",
        )
    kinds = {
        "scenarios": (Bump, Road, FrictionDraws),
        "objectives": (Objective,),
        "constraints": (Constraint,),
        "generators": (GeneratorSpec,),
    }
    for key, types in kinds.items():
        for i, item in enumerate(getattr(problem, key)):
            if not isinstance(item, types):
                names = " or ".join(t.__name__ for t in types)
                raise FieldError(key, f"{what}: {key}[{i}] = {item!r}; give a {names}")
    if not problem.scenarios:
        raise FieldError("scenarios", f"{what}: no scenarios; give at least one")
    if not problem.objectives:
        raise FieldError("objectives", f"{what}: no objectives; give a primary one")
