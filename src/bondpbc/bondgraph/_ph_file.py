"""Reader for ``kind = "ph"`` model files (port-Hamiltonian form).

Examples
--------
>>> from bondpbc.bondgraph.fileformat import load_model
>>> load_model("lugre_wheel").J
Matrix([
[ 0, 0,  1],
[ 0, 0, -r],
[-1, r,  0]])
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import sympy as sp

from bondpbc.bondgraph._toml import (
    _IDENT,
    PH_KEYS,
    _check_keys,
    _name_list,
    _params_and_units,
    _parse,
    _Source,
    _type_name,
)
from bondpbc.bondgraph.units._dims import ModelUnits
from bondpbc.errors import BondPBCError
from bondpbc.ph.system import PHSystem
from bondpbc.symbols import reserved, sym


def _load_ph(src: _Source, doc: dict[str, Any]) -> tuple[PHSystem, ModelUnits]:
    _check_keys(src, doc, PH_KEYS, ())
    params, units = _params_and_units(src, doc)
    states = _name_list(src, doc, "states", required=True)
    inputs = _name_list(src, doc, "inputs", required=False)
    roles = _name_list(src, doc, "roles", required=False)
    if "roles" in doc and len(roles) != len(inputs):
        raise src.error(
            f"{len(roles)} roles for {len(inputs)} inputs", src.key_line("roles"), "roles"
        )
    for r in roles:
        if r not in ("control", "disturbance", "source"):
            raise src.error(
                f"role {r!r}: use 'control', 'disturbance' or 'source'",
                src.key_line("roles"),
                "roles",
            )
    held = _held(src, doc, inputs, roles)
    defs_t = doc.get("definitions", {})
    if not isinstance(defs_t, dict):
        raise src.error("'definitions' must be a table", src.key_line("definitions"), "definitions")
    seen: dict[str, str] = {}
    for group, names_ in (("params", params), ("states", states), ("inputs", inputs)):
        for word in names_:
            if word in seen:
                raise src.error(
                    f"'{word}' is both in {seen[word]} and in {group}; rename one",
                    src.key_line(group) or src.table_line(group),
                    group,
                )
            seen[word] = group
    for word in defs_t:
        line = src.key_line(word, "definitions")
        if not _IDENT.match(word):
            raise src.error(
                f"definition name {word!r} is not an identifier", line, f"definitions.{word}"
            )
        if reserved(word):
            raise src.error(f"definition {reserved(word)}", line, f"definitions.{word}")
        if word in seen:
            raise src.error(
                f"definition '{word}' hides the {seen[word][:-1]} '{word}'; rename it",
                line,
                f"definitions.{word}",
            )
    names = {k: sym(k) for k in (*params, *states, *inputs, *defs_t)}
    defs = _definitions(src, defs_t, names)

    def math(text: Any, line: int | None, key: str) -> sp.Expr:
        return _parse(src, text, names, line, key).subs(defs)  # sympy from our parser

    if "H" not in doc:
        raise src.error("missing top-level key 'H' (the Hamiltonian)", None, "H")
    H = math(doc["H"], src.key_line("H"), "H")
    n, m = len(states), len(inputs)
    J = _matrix(src, doc, "J", n, n, math, required=True)
    R = _matrix(src, doc, "R", n, n, math, required=False)
    g = _matrix(src, doc, "g", n, m, math, required=m > 0)
    _check_J_R(src, J, R, params, states)
    feed = {
        key: _matrix(src, doc, key, rows, m, math, required=False)
        for key, rows in (("P", n), ("S", m), ("N", m))
        if key in doc
    }
    if feed:
        _check_feedthrough(src, R, feed, m, params, states)
    try:
        system = PHSystem(
            states=tuple(sym(s) for s in states),
            H=H,
            J=J,
            R=R,
            g=g,
            inputs=tuple(sym(u) for u in inputs),
            params=params,
            name=doc["model"].get("name", Path(src.path).stem),
            input_roles=tuple(roles),  # type: ignore[arg-type]
            P=feed.get("P"),
            S=feed.get("S"),
            N=feed.get("N"),
            held=held,
        )
    except BondPBCError as exc:
        raise src.error(str(exc), src.table_line("model"), "model") from exc
    mu = _ph_units(src, doc, system, units)
    stated = {**units, **{str(k): v for k, v in doc.get("units", {}).items()}}
    if stated and "units" in PHSystem.__dataclass_fields__:
        # the units as written, carried by the system when PHSystem has its metadata
        # field ``units`` (compare=False; requested of ph/system.py): dump_model writes them
        meta: dict[str, Any] = {"units": stated}
        system = replace(system, **meta)
    return system, mu


def _ph_units(
    src: _Source, doc: Mapping[str, Any], system: PHSystem, params: dict[str, str]
) -> ModelUnits:
    """The ``[units]`` table (states, inputs) and the unit checks of ``H`` and ``x'``."""
    table = doc.get("units", {})
    if not isinstance(table, dict):
        raise src.error("'units' must be a table [units]", src.key_line("units"), "units")
    for k, v in table.items():
        if not isinstance(v, str):
            raise src.error(
                f'units.{k} must be a unit text like "kg*m/s", got {_type_name(v)}',
                src.key_line(k, "units"),
                f"units.{k}",
            )
    if not params and not table:
        return ModelUnits({}, {}, {}, {}, ())
    from bondpbc.bondgraph.units import check_ph_units

    try:
        mu = check_ph_units(system, params, table, strict=False)
    except BondPBCError as exc:
        msg = str(exc)
        bad_key = next((k for k in table if f"units: '{k}'" in msg or f"units.{k}" in msg), None)
        line = src.key_line(bad_key, "units") if bad_key else src.table_line("units")
        raise src.error(msg, line, f"units.{bad_key}" if bad_key else "units") from None
    bad = mu.failed()
    if bad:
        key = bad[0].element.split("[")[0]
        raise src.error(bad[0].detail, src.key_line(key), bad[0].element)
    return mu


def _held(
    src: _Source, doc: Mapping[str, Any], inputs: Sequence[str], roles: Sequence[str]
) -> dict[str, float]:
    """The ``[held]`` table: a number for each input of role ``"source"`` (and no other)."""
    table = doc.get("held", {})
    if not isinstance(table, dict):
        raise src.error("'held' must be a table [held] of numbers", src.table_line("held"), "held")
    role = dict(zip(inputs, roles or ["control"] * len(inputs), strict=True))
    out: dict[str, float] = {}
    for k, v in table.items():
        line = src.key_line(k, "held")
        if role.get(k) != "source":
            what = f"has the role '{role[k]}'" if k in role else "is not an input"
            raise src.error(
                f"held.{k}: '{k}' {what}; only inputs of role 'source' have a held value",
                line,
                f"held.{k}",
            )
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise src.error(f"held.{k} = {v!r} is not a number", line, f"held.{k}")
        out[k] = float(v)
    missing = [u for u, r in role.items() if r == "source" and u not in out]
    if missing:
        raise src.error(
            f"source input '{missing[0]}' has no held value: add it to a [held] table "
            f"(e.g. {missing[0]} = 12.0)",
            src.key_line("roles"),
            "roles",
        )
    return out


def _definitions(
    src: _Source, table: Mapping[str, Any], names: Mapping[str, sp.Symbol]
) -> dict[sp.Symbol, sp.Expr]:
    """Parse ``[definitions]`` and resolve them in dependency order (cycles are errors)."""
    parsed = {
        k: _parse(src, v, names, src.key_line(k, "definitions"), f"definitions.{k}")
        for k, v in table.items()
    }
    done: dict[sp.Symbol, sp.Expr] = {}
    size: dict[str, int] = {}  # operations of the expanded definition (tree, not DAG)
    degree: dict[str, float] = {}  # its polynomial degree (an upper estimate)
    deps_of = {
        k: sorted(s.name for s in e.free_symbols if s.name in parsed) for k, e in parsed.items()
    }

    def finish(k: str) -> None:
        deps = deps_of[k]
        e = parsed[k]
        size[k] = int(sp.count_ops(e)) + sum(e.count(sym(d)) * (size[d] + 1) for d in deps)
        degree[k] = _degree(e, {sym(d): degree[d] for d in deps})
        if degree[k] > MAX_DEFINITION_DEGREE:
            raise src.error(
                f"definition '{k}' expands to a polynomial of degree about {degree[k]:.3g} "
                f"(more than {MAX_DEFINITION_DEGREE}): the definitions it uses multiply each "
                "other at every level; write it with fewer repeated products",
                src.key_line(k, "definitions"),
                f"definitions.{k}",
            )
        if size[k] > MAX_DEFINITION_OPS:
            raise src.error(
                f"definition '{k}' expands to about {size[k]:.3g} operations (more than "
                f"{MAX_DEFINITION_OPS}): the definitions it uses repeat each other at every "
                "level; write it with fewer repeated uses (or expanded by hand)",
                src.key_line(k, "definitions"),
                f"definitions.{k}",
            )
        done[sym(k)] = e.subs({sym(d): done[sym(d)] for d in deps})

    # depth-first in dependency order without recursion (a chain may be thousands long)
    for root in parsed:
        stack: list[tuple[str, int]] = [(root, 0)]
        path: list[str] = []
        while stack:
            k, i = stack.pop()
            if i == 0:
                if sym(k) in done:
                    continue
                if k in path:
                    cycle = [*path[path.index(k) :], k]
                    raise src.error(
                        "definitions depend on each other in a cycle: " + " -> ".join(cycle),
                        src.key_line(k, "definitions"),
                        f"definitions.{k}",
                    )
                path.append(k)
            if i < len(deps_of[k]):
                stack.append((k, i + 1))
                stack.append((deps_of[k][i], 0))
            else:
                path.pop()
                finish(k)
    return done


#: the largest expanded size of one ``[definitions]`` entry (``count_ops`` of its tree)
MAX_DEFINITION_OPS = 20_000
#: the largest polynomial degree of one expanded ``[definitions]`` entry
MAX_DEFINITION_DEGREE = 100


def _degree(e: sp.Basic, known: Mapping[sp.Symbol, float]) -> float:
    """An upper estimate of the polynomial degree of ``e`` once the definitions in
    ``known`` (symbol -> degree) are substituted; other symbols count 1."""
    if isinstance(e, sp.Symbol):
        return known.get(e, 1.0)
    if not e.args or not e.free_symbols:
        return 0.0
    parts = [_degree(a, known) for a in e.args]
    if isinstance(e, sp.Mul):
        return float(sum(parts))
    if isinstance(e, sp.Pow):
        n = e.exp
        return parts[0] * float(abs(n)) if n.is_Number else max(parts)
    return max(parts)


def _refuse_asymmetry(
    src: _Source, key: str, mat: sp.Matrix, sign: int, what: str, whose: str
) -> None:
    """Refuse ``mat`` unless ``mat[i, j] + sign mat[j, i] = 0`` (``sign`` 1: skew, -1:
    symmetric), naming the first entry that breaks it and its line."""
    for i in range(mat.rows):
        for j in range(i, mat.cols):
            d = mat[i, j] + sign * mat[j, i]
            if d != 0 and sp.simplify(d) != 0:
                op = "+" if sign > 0 else "-"
                raise src.error(
                    f"'{key}' is not {what}: {key}[{i}][{j}] {op} {key}[{j}][{i}] = "
                    f"{sp.simplify(d)}, not 0; {whose} {key} must be {what}",
                    src.key_line(key),
                    f"{key}[{i}][{j}]",
                )


def _check_J_R(
    src: _Source,
    J: sp.Matrix,
    R: sp.Matrix,
    params: Mapping[str, float],
    states: Sequence[str] = (),
) -> None:
    """Refuse a J that is not skew, an R that is not symmetric, a constant R that is not >= 0."""
    for key, mat, sign, what in (("J", J, 1, "skew-symmetric"), ("R", R, -1, "symmetric")):
        _refuse_asymmetry(src, key, mat, sign, what, "a port-Hamiltonian")
    from bondpbc.ph.system import dissipation_counterexample

    bad = dissipation_counterexample(R, [sym(k) for k in states], params)
    if bad is not None:
        raise src.error(
            f"'R' is not positive semidefinite at the state {bad[0]} (eigenvalue {bad[1]:.6g}):"
            " a state-dependent R must be >= 0 at every state (it would create energy); "
            "write the damping so that it is >= 0 everywhere (e.g. a square or abs)",
            src.key_line("R"),
            "R",
        )
    num = R.xreplace({sym(k): sp.Float(v) for k, v in params.items()})  # subs: 10x slower
    if R.rows and not num.free_symbols:
        import numpy as np

        try:
            eig = np.linalg.eigvalsh(np.array(num.evalf(), dtype=float))
        except (TypeError, ValueError):
            return  # not real: left to check_structure
        if eig[0] < -1e-9 * max(1.0, float(np.abs(eig).max())):
            raise src.error(
                f"'R' is not positive semidefinite: eigenvalue {eig[0]:.6g} at the parameter "
                "values (it would create energy); damping must be >= 0",
                src.key_line("R"),
                "R",
            )


def _check_feedthrough(
    src: _Source,
    R: sp.Matrix,
    feed: Mapping[str, sp.Matrix],
    m: int,
    params: Mapping[str, float],
    states: Sequence[str],
) -> None:
    """``S`` symmetric, ``N`` skew, and ``[[R, P], [P^T, S]] >= 0`` (passivity)."""
    n = R.rows
    P = feed.get("P", sp.zeros(n, m))
    S = feed.get("S", sp.zeros(m, m))
    N = feed.get("N", sp.zeros(m, m))
    for key, mat, sign, what in (("S", S, -1, "symmetric"), ("N", N, 1, "skew-symmetric")):
        _refuse_asymmetry(src, key, mat, sign, what, "the feedthrough")
    from bondpbc.ph.system import dissipation_counterexample

    W = R.row_join(P).col_join(P.T.row_join(S))
    key = "S" if "S" in feed else "P"
    bad = dissipation_counterexample(W, [sym(k) for k in states], params)
    where = f" at the state {bad[0]}" if bad is not None and bad[0] else ""
    eig = bad[1] if bad is not None else None
    num = W.subs({sym(k): v for k, v in params.items()})
    if eig is None and W.rows and not num.free_symbols:
        import numpy as np

        try:
            lam = np.linalg.eigvalsh(np.array(num.evalf(), dtype=float))
        except (TypeError, ValueError):
            return  # not real: left to check_structure
        if lam[0] < -1e-9 * max(1.0, float(np.abs(lam).max())):
            eig = float(lam[0])
    if eig is not None:
        raise src.error(
            f"the dissipation [[R, P], [P^T, S]] is not positive semidefinite{where} "
            f"(eigenvalue {eig:.6g}): the system would create energy at its ports; "
            f"make S >= 0 and P small enough that [[R, P], [P^T, S]] >= 0",
            src.key_line(key),
            key,
        )


def _matrix(
    src: _Source, doc: Mapping[str, Any], key: str, rows: int, cols: int, math: Any, required: bool
) -> sp.Matrix:
    line = src.key_line(key)
    raw = doc.get(key)
    if raw is None:
        if required:
            raise src.error(f"missing top-level key '{key}' ({rows}x{cols} rows)", None, key)
        return sp.zeros(rows, cols)
    if cols == 1 and isinstance(raw, list) and all(not isinstance(r, list) for r in raw):
        raw = [[r] for r in raw]  # a single input column may be written flat
    shape_ok = (
        isinstance(raw, list)
        and len(raw) == rows
        and all(isinstance(r, list) and len(r) == cols for r in raw)
    )
    if not shape_ok:
        got = (
            f"{len(raw)} rows of lengths {[len(r) if isinstance(r, list) else '-' for r in raw]}"
            if isinstance(raw, list)
            else _type_name(raw)
        )
        raise src.error(
            f"'{key}' must be {rows} rows of {cols} entries (strings or numbers), got {got}",
            line,
            key,
        )
    out = sp.zeros(rows, cols)
    for i, row in enumerate(raw):
        rline = src.find(line, "[", *(f'"{e}"' for e in row if isinstance(e, str))) or line
        for j, entry in enumerate(row):
            out[i, j] = math(entry, rline, f"{key}[{i}][{j}]")
    return out
