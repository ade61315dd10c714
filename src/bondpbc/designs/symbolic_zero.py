"""Canonical forms and exact-zero tests of residuals (symbolic, no numbers).

``tidy`` is the cheap canonical form of a residual (``expand``, ``cancel`` when states sit
in denominators); ``freeze`` turns its non-rational pieces (integrals, ``abs``, ``exp``,
functions) into atoms so rational algebra treats them as such; ``_tidy_frozen`` gives both
forms from one expansion; ``_cancels_unless_clear`` skips a ``cancel`` that could only say
"not zero".  :mod:`bondpbc.designs.checks` re-exports ``tidy`` and ``freeze``.

Examples
--------
>>> from bondpbc.designs.symbolic_zero import tidy
>>> from bondpbc.symbols import sym
>>> x = sym("x")
>>> tidy((x + 1) ** 2 - x**2)
2*x + 1
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import sympy as sp

from bondpbc.expr import as_sympy

if TYPE_CHECKING:
    from bondpbc.designs.numeric_context import Numeric

__all__ = ["freeze", "printed", "tidy"]

#: expression -> ``str`` of it (bounded, cleared when full): a residual row is printed by
#: its check and again by ``Design.as_dict``
_PRINTED: dict[sp.Basic, str] = {}


def printed(e: sp.Basic) -> str:
    """``str(e)``, printed once per expression (sympy's printer on a large residual costs
    more than the arithmetic that made it).

    Examples
    --------
    >>> from bondpbc.symbols import sym
    >>> printed(sym("x") ** 2 / 2)
    'x**2/2'
    """
    hit = _PRINTED.get(e)
    if hit is None:
        if len(_PRINTED) >= 1024:
            _PRINTED.clear()
        hit = _PRINTED[e] = str(e)
    return hit


_OPAQUE = (sp.Integral, sp.Abs, sp.exp, sp.log, sp.sign, sp.Function)


def _nonpoly(e: sp.Expr) -> bool:
    return bool(e.has(sp.Integral, sp.Abs, sp.exp, sp.log, sp.sign) or e.atoms(sp.Function))


def freeze(e: sp.Expr) -> tuple[sp.Expr, dict[sp.Symbol, sp.Expr]]:
    """Replace the outermost non-rational pieces (integrals, ``abs``, ``exp``, functions)
    by symbols, so that rational algebra (``expand``, ``cancel``) treats them as atoms.

    Returns the frozen expression and the map back.

    Examples
    --------
    >>> from bondpbc.symbols import sym
    >>> x = sym("x")
    >>> freeze(sp.exp(x) * x - x * sp.exp(x) + 1)[0]
    1
    """
    e = as_sympy(e)
    mapping: dict[sp.Expr, sp.Symbol] = {}

    def walk(node: sp.Basic) -> None:
        if isinstance(node, _OPAQUE):
            mapping.setdefault(node, sp.Dummy("F"))
            return
        for a in node.args:
            walk(a)

    walk(e)
    return e.xreplace(mapping), {v: k for k, v in mapping.items()}


def tidy(expr: sp.Expr, states: Sequence[sp.Symbol] | None = None) -> sp.Expr:
    """Cheap canonical form: ``expand``, plus ``cancel`` when states sit in denominators;
    non-rational pieces (integrals, ``abs``, ``exp``) are kept as atoms, never expanded.

    Parameters
    ----------
    expr
        The expression.
    states
        The symbols whose presence in a denominator asks for ``cancel`` (default: all).

    Examples
    --------
    >>> from bondpbc.symbols import sym
    >>> x = sym("x")
    >>> tidy(x / x**2)
    1/x
    """
    return _tidy_frozen(expr, states)[0]


def _tidy_frozen(expr: sp.Expr, states: Sequence[sp.Symbol] | None) -> tuple[sp.Expr, sp.Expr]:
    """:func:`tidy` and, from the same expansion, the form :func:`_expanded` gives (the
    non-rational pieces frozen), so a residual is expanded once."""
    e = as_sympy(expr)
    back: dict[sp.Symbol, sp.Expr] = {}
    if _nonpoly(e):
        e, back = freeze(e)
    e = sp.expand(e)
    watch = (set(states) if states is not None else set(e.free_symbols)) | set(back)
    inv = [b for b in e.atoms(sp.Pow) if b.exp.is_negative and b.base.free_symbols & watch]
    if inv and not back and sp.count_ops(e) < 400:
        e = sp.cancel(e)
    return (e.xreplace(back) if back else e), e


def _zero(e: sp.Expr) -> bool:
    """Exactly zero as a rational function of the symbols and the frozen non-rational
    pieces (:func:`freeze`)."""
    frozen = _expanded(e)
    return frozen == 0 or _cancels(frozen)


def _expanded(e: sp.Expr) -> sp.Expr:
    """``e`` with its non-rational pieces frozen (:func:`freeze`), expanded."""
    e = as_sympy(e)
    return sp.expand(freeze(e)[0] if _nonpoly(e) else e)


def _cancels(frozen: sp.Expr) -> bool:
    """The expensive half of :func:`_zero`: ``cancel`` of an expanded, frozen expression
    with symbols in a denominator is 0 (within a size limit; False past it)."""
    return _may_cancel(frozen) and _cancels_to_zero(frozen)


def _may_cancel(frozen: sp.Expr) -> bool:
    """Whether :func:`_cancels` would call ``cancel``: symbols in a denominator, and
    ``count_ops`` under 400 (150 with frozen pieces: ``cancel`` with many is slow)."""
    limit = 150 if any(isinstance(a, sp.Dummy) for a in frozen.free_symbols) else 400
    return sp.count_ops(frozen) < limit and any(
        b.exp.is_negative for b in frozen.atoms(sp.Pow) if b.base.free_symbols
    )


def _cancels_unless_clear(e: sp.Expr, frozen: sp.Expr, ctx: Numeric) -> bool:
    """:func:`_cancels`, skipped (False) when ``e`` is clearly nonzero at one box point:
    its value there exceeds :data:`_CLEARLY_NONZERO` times the sum of the magnitudes of
    its terms, so no identity can hide behind round-off and ``cancel`` could only say
    "not zero".  The terms are evaluated as they stand, the parameters given as numbers
    beside the point (:func:`bondpbc.designs.numeval.evaluate`: no substituted copy of
    the expression is built); only the decision to try ``cancel`` depends on them."""
    if not _may_cancel(frozen):
        return False
    vals = _term_values(e, ctx)
    if vals is not None and abs(complex(np.sum(vals))) > _CLEARLY_NONZERO * float(
        np.sum(np.abs(vals))
    ):
        return False
    return _cancels_to_zero(frozen)


def _cancels_to_zero(frozen: sp.Expr) -> bool:
    """``cancel(frozen) == 0``, answered first by its cheaper half when the answer is sure.

    With exact coefficients (no ``Float``) and integer powers only, ``frozen`` is a rational
    function of independent atoms (symbols, and the frozen pieces as symbols); its
    numerator over a common denominator, expanded, is then 0 exactly when the function
    is 0, which is what ``cancel`` decides (measured: a third to a half of its time on the
    search's structures).  A numerator that does not vanish, or floats (``cancel`` over
    floats is not the exact rational arithmetic of an expansion), or fractional powers:
    ``cancel`` itself."""
    exact = not frozen.has(sp.Float) and all(p.exp.is_Integer for p in frozen.atoms(sp.Pow))
    if exact and sp.expand(frozen.as_numer_denom()[0]) == 0:
        return True
    return bool(sp.cancel(frozen) == 0)


def _term_values(e: sp.Expr, ctx: Numeric) -> np.ndarray | None:
    """The values of the terms of ``e`` (each on its own: a substituted sum would merge
    like terms, hiding their magnitudes) at the first box point after ``x*``, or None
    when they do not evaluate to finite numbers there."""
    from bondpbc.designs.invariants import replace_integrals
    from bondpbc.designs.numeval import evaluate

    terms = sp.Add.make_args(replace_integrals(e, ctx.nmap) if ctx.nmap else e)
    params = tuple(ctx.param_values)
    point = np.concatenate([ctx.samples(1)[1], [float(ctx.param_values[k]) for k in params]])
    try:  # a symbol with no value stays symbolic: complex() of it fails
        got = evaluate(list(terms), (*ctx.states, *params), point[None, :])
        vals = np.array([complex(np.ravel(v)[0]) for v in got])
    except (ArithmeticError, TypeError, ValueError, NameError):  # then cancel, as without it
        return None
    return vals if np.all(np.isfinite(vals)) else None


#: a residual whose sampled max exceeds this times the sum of the magnitudes of its terms
#: is not an identity blurred by round-off (float evaluation errs by ~1e-16 of them), so
#: the exact ``cancel`` attempt is skipped (it could only say "not zero")
_CLEARLY_NONZERO = 1e-6
