"""Helpers shared by the model-file readers: locating lines and keys, parameters, math.

tomllib reports no line numbers for keys, so :class:`_Source` scans the raw text for
table headers and ``key =`` lines (best effort, exact for the usual layouts).

Examples
--------
>>> src = _Source('a = 1\\n[model]\\nkind = "ph"\\n', "f.toml")
>>> src.table_line("model"), src.key_line("kind", "model"), src.key_line("a")
(2, 3, 1)
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Mapping, Sequence
from typing import Any

import sympy as sp

from bondpbc.errors import BondPBCError, ExpressionError, ModelFileError
from bondpbc.symbols import reserved, sym

MODEL_KEYS = ("name", "kind", "description", "reference")
BONDGRAPH_KEYS = ("model", "params", "elements", "bonds")
PH_KEYS = (
    "model", "params", "definitions", "states", "inputs", "roles", "H", "J", "R", "g", "P", "S",
    "N", "held", "units",
)  # fmt: skip
_IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_ENAME = re.compile(r"^[A-Za-z0-9_]+$")
_HEADER = re.compile(r"^\s*\[\[?\s*([^\]]*?)\s*\]\]?\s*(#.*)?$")
_AT = re.compile(r"\(at line (\d+), column (\d+)\)")
# a ``key =`` at the start of a line, the key optionally quoted (up to the first ``=``)
_KEY = re.compile(r"^\s*[\"']?(.+?)[\"']?\s*=")


# --------------------------------------------------------------------------- locating
class _Source:
    """The raw text of a model file, to find the line of a table or key (best effort)."""

    def __init__(self, text: str, path: str):
        self.path = path
        self.lines = text.splitlines()
        self.sections: list[tuple[tuple[str, ...], int]] = [((), 1)]
        for i, line in enumerate(self.lines, start=1):
            m = _HEADER.match(line)
            if m and "=" not in m.group(1):
                keys = tuple(k.strip().strip("\"'") for k in m.group(1).split("."))
                self.sections.append((keys, i))
        # section indices per table, so that a lookup does not scan every section, and
        # per section the first line of each key (built on first use)
        self._by_table: dict[tuple[str, ...], list[int]] = {}
        for n, (keys, _) in enumerate(self.sections):
            self._by_table.setdefault(keys, []).append(n)
        self._keys: dict[int, dict[str, int]] = {}

    def table_line(self, *table: str) -> int | None:
        found = self._by_table.get(table) if table else None
        return self.sections[found[0]][1] if found else None

    def key_line(self, key: str, *table: str) -> int | None:
        """Line of ``key = ...`` inside ``[table]`` (top level when ``table`` is empty)."""
        for n in self._by_table.get(table, ()):
            if n not in self._keys:
                start = self.sections[n][1]
                end = self.sections[n + 1][1] if n + 1 < len(self.sections) else len(self.lines) + 1
                found: dict[str, int] = {}
                for i in range(start, end):
                    m = _KEY.match(self.lines[i - 1])
                    if m:
                        found.setdefault(m.group(1), i)
                self._keys[n] = found
            if key in self._keys[n]:
                return self._keys[n][key]
        return self.table_line(*table) if table else None

    def key_line_of(self, key: str, table: str, index: int) -> int | None:
        """Line of ``key = ...`` in the ``index``-th ``[[table]]`` (from 0), else the
        line of that table's header (None when there is no such table).

        Examples
        --------
        >>> src = _Source('[[g]]\\nkind = "a"\\n[[g]]\\nkind = "b"\\nn = 2\\n', "f.toml")
        >>> src.key_line_of("n", "g", 1), src.key_line_of("n", "g", 0), src.key_line_of("n", "g", 5)
        (5, 1, None)
        """
        found = self._by_table.get((table,), [])
        if index >= len(found):
            return None
        n = found[index]
        start = self.sections[n][1]
        end = self.sections[n + 1][1] if n + 1 < len(self.sections) else len(self.lines) + 1
        for i in range(start + 1, end):
            m = _KEY.match(self.lines[i - 1])
            if m and m.group(1) == key:
                return i
        return start

    def find(self, start: int | None, *needles: str) -> int | None:
        """First line at or after ``start`` containing every needle."""
        for i in range(start or 1, len(self.lines) + 1):
            if all(x in self.lines[i - 1] for x in needles):
                return i
        return None

    def error(self, message: str, line: int | None, key: str | None) -> ModelFileError:
        return ModelFileError(message, path=self.path, line=line, key=key)


def _did_you_mean(word: str, choices: Sequence[str]) -> str:
    same_case = [c for c in choices if c.lower() == word.lower()]
    near = same_case or difflib.get_close_matches(word, list(choices), n=3, cutoff=0.6)
    if near:
        return "; did you mean " + " or ".join(repr(x) for x in near) + "?"
    return "; allowed: " + ", ".join(choices) if choices else ""


def _check_keys(
    src: _Source, table: Mapping[str, Any], allowed: Sequence[str], where: tuple[str, ...]
) -> None:
    for key in table:
        if key not in allowed:
            full = ".".join((*where, key))
            line = src.key_line(key, *where) or src.table_line(*where, key)
            hint = _did_you_mean(key, allowed)
            if where == ("model",) and key in PH_KEYS + BONDGRAPH_KEYS:
                hint = (
                    f"; '{key}' is a top-level key: in TOML it must come before the first "
                    "[table] header, else it belongs to that table"
                )
            place = f"[{'.'.join(where)}]" if where else "the top level"
            raise src.error(f"unknown key '{key}' in {place}{hint}", line, full)


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _type_name(value: Any) -> str:
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string"}.get(
        type(value), "a " + ("list" if isinstance(value, list) else "table")
    )


# --------------------------------------------------------------------------- math
def _parse(src: _Source, text: Any, names: Mapping[str, sp.Symbol], line: int | None, key: str):
    """Parse a number or expression string with :func:`bondpbc.expr.parse`."""
    from bondpbc import expr

    if _is_number(text):
        if text != text or text in (float("inf"), float("-inf")):
            raise src.error(f"{key} = {text!r} is not a finite number", line, key)
        return sp.Integer(text) if isinstance(text, int) else sp.Float(text)  # a TOML number
    if not isinstance(text, str):
        raise src.error(
            f"expected an expression string or a number, got {_type_name(text)} {text!r}",
            line,
            key,
        )
    try:
        return expr.parse(text, names)
    except ExpressionError as exc:
        raise src.error(f"cannot read expression: {exc}", line, key) from exc


def _params(src: _Source, doc: Mapping[str, Any]) -> dict[str, float]:
    """The ``[params]`` values in SI (see :func:`_params_and_units`)."""
    return _params_and_units(src, doc)[0]


def _params_and_units(
    src: _Source, doc: Mapping[str, Any]
) -> tuple[dict[str, float], dict[str, str]]:
    """``(values in SI, units as written)`` of ``[params]``: a value is a number, an
    expression string, a quantity ``"320 kg"`` or a table ``{value = ..., unit = "..."}``."""
    from bondpbc import expr
    from bondpbc.expr._params import param_units
    from bondpbc.expr.quantity import split_quantity

    table = doc.get("params", {})
    if not isinstance(table, dict):
        raise src.error("'params' must be a table [params]", src.key_line("params"), "params")
    names = {k: sym(k) for k in table}
    for key, value in table.items():
        line = src.key_line(key, "params")
        if not _IDENT.match(key):
            raise src.error(f"parameter name {key!r} is not an identifier", line, f"params.{key}")
        if reserved(key):
            raise src.error(f"parameter {reserved(key)}", line, f"params.{key}")
        if isinstance(value, dict) and (set(value) - {"value", "unit"} or "value" not in value):
            raise src.error(
                f"parameter '{key}' is a table with keys {sorted(value)}; write "
                '{value = <number or expression>, unit = "<unit>"}',
                line,
                f"params.{key}",
            )
        inner = value.get("value") if isinstance(value, dict) else value
        if isinstance(inner, str) and split_quantity(inner) is None:
            _parse(src, inner, names, line, f"params.{key}")
        elif not (_is_number(inner) or isinstance(inner, str)):
            raise src.error(
                f"parameter '{key}' is {_type_name(inner)} ({inner!r}); give a number, "
                'an expression string, a number with a unit ("320 kg") or a table '
                '{value = ..., unit = "..."}',
                line,
                f"params.{key}",
            )
    try:
        return dict(expr.evaluate_params(table)), param_units(table)
    except BondPBCError as exc:
        msg = str(exc)
        culprit = next((k for k in table if f"'{k}'" in msg), None) or next(
            (k for k in table if re.search(rf"(?<![\w.]){re.escape(k)}(?![\w.(])", msg)), None
        )
        line = src.key_line(culprit, "params") if culprit else src.table_line("params")
        key = f"params.{culprit}" if culprit else "params"
        raise src.error(f"cannot evaluate parameters: {exc}", line, key) from exc


def _name_list(src: _Source, doc: Mapping[str, Any], key: str, required: bool) -> list[str]:
    value = doc.get(key)
    line = src.key_line(key)
    if value is None:
        if required:
            raise src.error(f"missing top-level key '{key}' (a list of names)", None, key)
        return []
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise src.error(f"'{key}' must be a list of name strings, got {value!r}", line, key)
    for v in value:
        if not _IDENT.match(v):
            raise src.error(f"{v!r} in '{key}' is not a valid name", line, key)
        if reserved(v):
            raise src.error(f"{key[:-1]} {reserved(v)}", line, key)
    return value
