"""Symbolic helpers of the compiled kernel's expression groups (:mod:`bondpbc.sim.compile`).

``_replaced``: ``xreplace`` with a memo shared by the groups (a subtree met again is not
rebuilt); ``_clipped``: the saturated law ``Min(Max(law, lo), hi)`` built on the
substituted law without sympy re-evaluating it where evaluation provably changes nothing;
``_affine_jacobians``: the closed loop's Jacobians when it is affine, found entry by
entry and abandoned at the first entry that depends on the states or inputs.

Examples
--------
>>> from bondpbc.symbols import sym
>>> x, y = sym("x"), sym("y")
>>> _replaced(x + y**2, {x: y}, {})
y**2 + y
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import sympy as sp

__all__: list[str] = []


def _replaced(
    expr: sp.Basic, rule: Mapping[sp.Basic, sp.Basic], memo: dict[sp.Basic, sp.Basic]
) -> Any:
    """``expr.xreplace(rule)`` with every rebuilt subtree kept in ``memo``: a subtree met
    again (in this expression or another one sharing ``memo`` and ``rule``) is not rebuilt.

    The same algorithm as sympy's ``Basic._xreplace`` (a node in ``rule`` is replaced, not
    entered; a node whose arguments changed is rebuilt by ``node.func(*args)``), so the
    result equals ``expr.xreplace(rule)``.

    Examples
    --------
    >>> from bondpbc.symbols import sym
    >>> x, y = sym("x"), sym("y")
    >>> e = sp.exp(x) * (1 + sp.exp(x))
    >>> _replaced(e, {x: y}, {}) == e.xreplace({x: y})
    True
    """
    if expr in rule:
        return rule[expr]
    got = memo.get(expr)
    if got is not None:
        return got
    if not expr.args:
        return expr
    new = [_replaced(a, rule, memo) if isinstance(a, sp.Basic) else a for a in expr.args]
    out = expr.func(*new) if any(a is not b for a, b in zip(new, expr.args, strict=True)) else expr
    memo[expr] = out
    return out


#: what sympy's Min/Max evaluation treats specially (refused in a law before)
_NON_FINITE = (sp.oo, -sp.oo, sp.zoo, sp.nan)


def _clipped(
    law: sp.Expr,
    lo: sp.Expr,
    hi: sp.Expr,
    rule: Mapping[sp.Basic, sp.Basic] | None = None,
    memo: dict[sp.Basic, sp.Basic] | None = None,
) -> sp.Expr:
    """``Min(Max(law, lo), hi).xreplace(rule)`` for bounds ``lo``, ``hi`` that ``rule``
    leaves alone and the law does not contain, without sympy's evaluation where it
    provably changes nothing.

    sympy's ``Max(law, lo)`` evaluation flattens a ``law`` that is itself a ``Max``,
    simplifies ``Min``/``Max`` arguments that share terms, drops an argument it can order
    against another and refuses (ValueError) what it cannot order; with ``lo`` and ``hi``
    free symbols outside the law (no sign, nothing shared) and a real law that is no
    ``Min``/``Max`` at its top, none of it applies, and the unevaluated form of the
    substituted law (the same sorted arguments) is what evaluation returns.  Otherwise
    sympy's own route is taken: evaluated, then substituted (rebuilt and evaluated again).

    Examples
    --------
    >>> from bondpbc.symbols import sym
    >>> x = sym("x")
    >>> lo, hi = sp.IndexedBase("U")[1], sp.IndexedBase("U")[2]
    >>> _clipped(2 * x, lo, hi) == sp.Min(sp.Max(2 * x, lo), hi)
    True
    >>> _clipped(sp.Max(x, 1), lo, hi) == sp.Min(sp.Max(x, 1, lo), hi)
    True
    """
    rule = rule or {}
    memo = {} if memo is None else memo
    odd = isinstance(law, (sp.Min, sp.Max)) or law.has(lo, hi, *_NON_FINITE)
    odd = odd or law.is_extended_real is False or (law.is_number and not law.is_comparable)
    if odd:
        return _replaced(sp.Min(sp.Max(law, lo), hi), rule, memo)  # type: ignore[no-any-return]
    new = _replaced(law, rule, memo)
    if isinstance(new, (sp.Min, sp.Max)) or new.has(lo, hi, *_NON_FINITE):
        return _replaced(sp.Min(sp.Max(law, lo), hi), rule, memo)  # type: ignore[no-any-return]
    return sp.Min(sp.Max(new, lo, evaluate=False), hi, evaluate=False)


def _affine_jacobians(
    f: list[sp.Expr], lx: sp.MatrixBase, xs: list[sp.Symbol], ext: list[sp.Symbol]
) -> tuple[sp.Matrix, sp.Matrix] | None:
    """``(df/dx, df/de)`` when the field ``f`` is affine in the states ``xs`` and the
    external inputs ``ext`` and the law's Jacobian ``lx`` is free of both; else ``None``,
    as soon as one entry (the law's first, then row by row) depends on them.

    Examples
    --------
    >>> from bondpbc.symbols import sym
    >>> x, e, k = sym("x"), sym("e"), sym("k")
    >>> _affine_jacobians([k * x + e], sp.zeros(0, 1), [x], [e])
    (Matrix([[k]]), Matrix([[1]]))
    >>> _affine_jacobians([x**2], sp.zeros(0, 1), [x], []) is None
    True
    """
    var = set(xs) | set(ext)
    if any(d.free_symbols & var for d in lx):
        return None
    rows_x: list[list[sp.Expr]] = []
    rows_e: list[list[sp.Expr]] = []
    for e in f:
        for vs, rows in ((xs, rows_x), (ext, rows_e)):
            row = []
            for v in vs:
                d = e.diff(v)
                if d.free_symbols & var:
                    return None
                row.append(d)
            rows.append(row)
    n = len(f)
    return sp.Matrix(n, len(xs), [d for r in rows_x for d in r]), sp.Matrix(
        n, len(ext), [d for r in rows_e for d in r]
    )
