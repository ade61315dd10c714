"""Reading design-problem TOML files (``docs/search-format.md``) into
:class:`~bondpbc.search.problem.DesignProblem`: every key, number, metric and scenario
group checked, each error naming the file, line and key.

:func:`bondpbc.search.problem.load_problem` is the public verb; it calls
:func:`read_problem` here.

Examples
--------
>>> read_problem("quarter_car_comfort").plant
'quarter_car'
"""

from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path
from typing import Any, Literal

from bondpbc.bondgraph._toml import _check_keys, _did_you_mean, _is_number, _Source
from bondpbc.errors import ModelFileError
from bondpbc.search.generator_options import option_problems
from bondpbc.search.problem import (
    CONSTRAINT_METRICS,
    GENERATORS,
    METRICS,
    TRACTION_METRICS,
    Bump,
    Constraint,
    DesignProblem,
    FrictionDraws,
    GeneratorSpec,
    Objective,
    Road,
    Scenario,
)
from bondpbc.search.problem_checks import FieldError

__all__ = ["read_problem"]

_PROBLEM_KEYS = (
    "name",
    "description",
    "reference",
    "notes",
    "plant",
    "parameter_set",
    "dt",
    "seed",
    "primary",
    "top",
)
_TOP_KEYS = ("problem", "scenarios", "objectives", "constraints", "generators")


# ------------------------------------------------------------------ loading
def _num(src: _Source, v: Any, key: str, where: tuple[str, ...], positive: bool = True) -> float:
    line = src.key_line(key, *where)
    full = ".".join((*where, key))
    if not _is_number(v) or not math.isfinite(float(v)) or (positive and float(v) <= 0):
        want = "a positive number" if positive else "a finite number"
        raise src.error(f"{full} = {v!r} must be {want}", line, full)
    return float(v)


def _groups(src: _Source, v: Any, key: str, where: tuple[str, ...], known: tuple[str, ...]):
    over = [v] if isinstance(v, str) else v
    full = ".".join((*where, key))
    if not isinstance(over, list) or not all(isinstance(g, str) for g in over):
        raise src.error(f"{full} must be a group name or a list of them", None, full)
    for g in over:
        if g not in known:
            raise src.error(
                f"{full}: no scenario group '{g}'{_did_you_mean(g, known)}",
                src.key_line(key, *where),
                full,
            )
    return tuple(over)


def _scenarios(src: _Source, items: Any) -> list[Scenario]:
    if not isinstance(items, list) or not items:
        raise src.error(
            "a problem needs [[scenarios]] (bumps or ISO 8608 roads)", None, "scenarios"
        )
    out: list[Scenario] = []
    for i, s in enumerate(items):
        line = src.find(src.table_line("scenarios"), "[[scenarios]]")
        where = ("scenarios",)
        if not isinstance(s, dict) or "kind" not in s:
            raise src.error(f"scenario {i + 1} needs kind = 'bump' or 'iso8608'", line, "kind")
        kind = s["kind"]
        group = str(s.get("group", kind))
        if kind == "bump":
            _check_keys(src, s, ("kind", "group", "height", "length", "speeds", "duration"), where)
            speeds = s.get("speeds", [])
            if not isinstance(speeds, list) or not speeds:
                raise src.error(f"scenario {i + 1}: bump needs speeds = [...]", line, "speeds")
            h = _num(src, s.get("height", 0.05), "height", where)
            d = _num(src, s.get("length", 1.0), "length", where)
            dur = _num(src, s.get("duration", 3.0), "duration", where)
            out += [Bump(group, h, d, _num(src, v, "speeds", where), dur) for v in speeds]
        elif kind == "iso8608":
            keys = ("kind", "group", "class", "speed", "length", "seeds", "tail")
            _check_keys(src, s, keys, where)
            cls = s.get("class", "C")
            if cls not in tuple("ABCDEFGH"):
                raise src.error(f"scenario {i + 1}: class = {cls!r}; use A..H", line, "class")
            seeds = s.get("seeds", 8)
            count = isinstance(seeds, int) and not isinstance(seeds, bool)
            seed_list = list(range(1, seeds + 1)) if count else seeds
            ok = isinstance(seed_list, list) and all(
                isinstance(x, int) and not isinstance(x, bool) for x in seed_list
            )
            if not ok or not seed_list:  # 0 or [] would leave the group without a road
                raise src.error(
                    f"scenario {i + 1}: seeds = {seeds!r}; give a count >= 1 or a non-empty "
                    "list of integer seeds",
                    src.key_line_of("seeds", "scenarios", i),
                    "seeds",
                )
            v = _num(src, s.get("speed", 20.0), "speed", where)
            length = _num(src, s.get("length", 200.0), "length", where)
            tail = _num(src, s.get("tail", 1.0), "tail", where)
            try:
                out += [Road(group, str(cls), v, length, sd, tail) for sd in seed_list]
            except FieldError as exc:
                at = src.key_line_of("seeds" if exc.key == "seed" else exc.key, "scenarios", i)
                raise src.error(f"scenario {i + 1}: {exc}", at, exc.key) from None
        elif kind == "friction_draws":
            _check_keys(src, s, ("kind", "group", "draws", "spread", "seed"), where)
            spread = _num(src, s.get("spread", 0.3), "spread", where)
            try:
                out.append(FrictionDraws(group, s.get("draws", 200), spread, s.get("seed", 0)))
            except FieldError as exc:
                at = src.key_line_of(exc.key, "scenarios", i)
                raise src.error(f"scenario {i + 1}: {exc}", at, exc.key) from None
        else:
            kinds = ["bump", "iso8608", "friction_draws"]
            raise src.error(
                f"scenario {i + 1}: kind = {kind!r}{_did_you_mean(str(kind), kinds)}",
                line,
                "kind",
            )
    return out


def _objectives(src: _Source, table: Any, groups: tuple[str, ...]) -> list[Objective]:
    if not isinstance(table, dict) or "primary" not in table:
        raise src.error(
            "[objectives] needs primary = '<metric>'", src.table_line("objectives"), "primary"
        )
    where = ("objectives",)
    out: list[Objective] = []
    for key, v in table.items():
        if key == "primary":
            continue
        if key not in METRICS and key not in TRACTION_METRICS:
            raise src.error(
                f"unknown objective '{key}'{_did_you_mean(key, list(METRICS))}",
                src.key_line(key, *where),
                key,
            )
        opts = v if isinstance(v, dict) else {}
        _check_keys(src, opts, ("over", "aggregate"), (*where, key))
        agg = opts.get("aggregate", "mean")
        if agg not in ("mean", "max"):
            raise src.error(
                f"objectives.{key}.aggregate = {agg!r}; use 'mean' or 'max'",
                src.key_line(key, *where),
                key,
            )
        over = _groups(src, opts.get("over", []), "over", (*where, key), groups)
        out.append(Objective(key, over, agg))
    prim = table["primary"]
    names = [o.metric for o in out]
    if prim not in names:
        if prim not in METRICS and prim not in TRACTION_METRICS:
            raise src.error(
                f"primary = {prim!r}{_did_you_mean(str(prim), list(METRICS))}",
                src.key_line("primary", *where),
                "primary",
            )
        out.append(Objective(prim))
        names.append(prim)
    k = names.index(prim)
    return [out[k], *out[:k], *out[k + 1 :]]


def _constraints(src: _Source, table: Any, groups: tuple[str, ...]) -> list[Constraint]:
    where = ("constraints",)
    out: list[Constraint] = []
    for key, v in (table or {}).items():
        line = src.key_line(key, *where)
        if key not in CONSTRAINT_METRICS:
            raise src.error(
                f"unknown constraint '{key}'{_did_you_mean(key, list(CONSTRAINT_METRICS))}",
                line,
                key,
            )
        if not isinstance(v, dict) or len({"max", "min"} & set(v)) != 1:
            raise src.error(
                f"constraints.{key} must be {{max = LIMIT}} or {{min = LIMIT}}", line, key
            )
        _check_keys(src, v, ("max", "min", "over"), (*where, key))
        bound: Literal["max", "min"] = "max" if "max" in v else "min"
        limit = _num(src, v[bound], key, where, positive=False)
        over = _groups(src, v.get("over", []), key, where, groups)
        out.append(Constraint(key, bound, limit, over))
    return out


def _generators(src: _Source, items: Any) -> list[GeneratorSpec]:
    out: list[GeneratorSpec] = []
    for i, g in enumerate(items or []):
        if not isinstance(g, dict) or g.get("kind") not in GENERATORS:
            kind = g.get("kind") if isinstance(g, dict) else g
            raise src.error(
                f"generator {i + 1}: kind = {kind!r}{_did_you_mean(str(kind), GENERATORS)}",
                src.find(src.table_line("generators"), "kind"),
                "generators",
            )
        options = {k: v for k, v in g.items() if k != "kind"}
        for key, message in option_problems(str(g["kind"]), options):
            raise src.error(
                f"generator {i + 1} ({g['kind']}): {message}",
                src.key_line_of(key, "generators", i),
                key,
            )
        out.append(GeneratorSpec(str(g["kind"]), options))
    return out


def read_problem(source: str | Path) -> DesignProblem:
    """:func:`bondpbc.search.problem.load_problem`: a problem file or bundled name.

    Examples
    --------
    >>> read_problem("quarter_car_table51_comfort").parameter_set
    'table51'
    """
    from bondpbc.bondgraph.library import resolve

    path = Path(resolve(source))
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ModelFileError(f"cannot read the file: {exc}", str(path)) from exc
    src = _Source(text, str(path))
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        at = re.search(r"\(at line (\d+)", str(exc))
        line = int(at.group(1)) if at else None
        raise ModelFileError(f"not valid TOML: {exc}", str(path), line) from exc
    head = doc.get("problem")
    if not isinstance(head, dict):
        raise src.error("a design problem needs a top-level [problem] table", None, "problem")
    _check_keys(src, head, _PROBLEM_KEYS, ("problem",))
    _check_keys(src, doc, _TOP_KEYS, ())
    if "plant" not in head:
        raise src.error("missing plant (a bundled model name or a model path)", 1, "plant")
    plant = str(head["plant"])
    rel = path.parent / plant
    if rel.suffix == ".toml" and rel.is_file():
        plant = str(rel)
    scen = _scenarios(src, doc.get("scenarios"))
    groups = tuple(dict.fromkeys(s.group for s in scen))
    pset = str(head.get("parameter_set", "appendix"))
    if pset not in ("appendix", "table51"):
        raise src.error(
            f"parameter_set = {pset!r}; use 'appendix' or 'table51'",
            src.key_line("parameter_set", "problem"),
            "parameter_set",
        )
    objectives = tuple(_objectives(src, doc.get("objectives"), groups))
    constraints = tuple(_constraints(src, doc.get("constraints"), groups))
    generators = tuple(_generators(src, doc.get("generators")))
    dt = _num(src, head.get("dt", 0.0025), "dt", ("problem",))
    try:
        return DesignProblem(
            name=str(head.get("name", path.stem)),
            plant=plant,
            scenarios=tuple(scen),
            objectives=objectives,
            constraints=constraints,
            generators=generators,
            dt=dt,
            seed=head.get("seed", 0),
            parameter_set=pset,
            top=head.get("top", 5),
            description=str(head.get("description", "")),
            source=str(path),
        )
    except FieldError as exc:  # a [problem] value only the problem's own checks refuse
        raise src.error(str(exc), src.key_line(exc.key, "problem"), exc.key) from None
