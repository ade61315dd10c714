"""Linear-time constructors of the sympy objects that ``to_ph`` returns for large graphs.

sympy's generic constructors cost more than the bond-graph work itself on large graphs:
``ImmutableSparseMatrix`` sorts its entries with ``default_sort_key`` (keys built from
every entry's expression tree, ``O(k log k)`` with a large constant) and a three-factor
``Mul`` spends most of its time in ``flatten``.  The functions here build *the same
objects* (equal, with identical ``args`` and hash: ``tests/test_ph_fast.py`` checks
this against sympy's constructors) without that work:

* :func:`immutable_sparse`: sympy's ``ordered`` sorts the ``Tuple((i, j), value)``
  items by node count, then by ``default_sort_key``, which for distinct ``(i, j)``
  keys is decided by ``(i, j)`` (``Tuple`` keys compare element by element, ``Integer``
  keys by value), so the ``Dict`` is built in that order with a cheap key;
* :func:`quadratic_energy`: ``value x^2 / 2`` or ``x^2 / (2 value)`` for a symbol
  ``value`` and a state ``x``, ordered by ``Basic.compare`` as ``Mul.flatten`` orders
  them; anything else goes through ``sympy.Mul``.

Internal module.

Examples
--------
>>> import sympy as sp
>>> from bondpbc.symbols import sym
>>> m = immutable_sparse(2, 2, {(1, 0): sym("b"), (0, 1): -sym("b")})
>>> m == sp.ImmutableSparseMatrix(2, 2, {(1, 0): sym("b"), (0, 1): -sym("b")})
True
>>> quadratic_energy("mass", sym("m"), sym("p"))
p**2/(2*m)
"""

from __future__ import annotations

from functools import cmp_to_key

import sympy as sp
from sympy.core.basic import Basic
from sympy.core.containers import Dict, Tuple
from sympy.core.expr import Expr
from sympy.core.sorting import _nodes

from bondpbc._gc import no_gc
from bondpbc.expr import as_sympy

__all__ = ["fast_add", "fast_neg", "immutable_sparse", "no_gc", "quadratic_energy"]

_HALF = sp.Rational(1, 2)
_ONE = sp.S.One
_TWO = sp.Integer(2)
_MINUS_ONE = sp.Integer(-1)
_compare = cmp_to_key(Basic.compare)
#: int -> sympy Integer (indices and small coefficients; Integers are immutable)
_INTEGERS: dict[int, sp.Integer] = {}


def immutable_sparse(
    rows: int, cols: int, entries: dict[tuple[int, int], object]
) -> sp.ImmutableSparseMatrix:
    """``ImmutableSparseMatrix(rows, cols, entries)`` in time linear in the entries.

    Parameters
    ----------
    rows, cols
        The shape.
    entries
        ``(i, j) -> value`` (Python ints or sympy expressions); zeros are dropped.

    Returns
    -------
    sympy.ImmutableSparseMatrix
        Equal to sympy's, with the same ``args`` (so the same hash).

    Examples
    --------
    >>> from bondpbc.symbols import sym
    >>> immutable_sparse(2, 3, {(0, 2): 1, (1, 0): sym("k"), (1, 1): 0})
    Matrix([
    [0, 0, 1],
    [k, 0, 0]])
    """
    cls = sp.ImmutableSparseMatrix
    smat: dict[tuple[int, int], sp.Expr] = {}
    types: set[type] = set()
    for k, v in entries.items():
        if type(v) is int:
            if v == 0:
                continue
            e = _INTEGERS.get(v)
            if e is None:
                e = _integer(v)
        elif isinstance(v, Basic):
            e = v  # type: ignore[assignment]
            if e.is_Number and e == 0:
                continue
        else:
            e = as_sympy(v, f"entry {k}")  # text refused
            if e == 0:
                continue
        smat[k] = e
        types.add(type(e))
    dod: dict[int, dict[int, sp.Expr]] = {}
    for (i, j), e in smat.items():
        row = dod.get(i)
        if row is None:
            row = dod[i] = {}
        row[j] = e
    rep = cls._dod_to_DomainMatrix(rows, cols, dod, types)  # sympy's domain choice (ZZ, QQ, EXRAW)
    # sympy's ``ordered``: by node count, then ``default_sort_key``, which for the
    # ``Tuple((i, j), v)`` items compares ``(i, j)`` first (distinct keys: never ``v``)
    order = sorted(smat.items(), key=lambda kv: (1 if kv[1].is_Atom else _nodes(kv[1]), kv[0]))
    new = Basic.__new__  # Tuple() would sympify its (already sympy) arguments again
    ints = _INTEGERS
    items = []
    for (i, j), v in order:
        a = ints.get(i)
        if a is None:
            a = _integer(i)
        b = ints.get(j)
        if b is None:
            b = _integer(j)
        items.append(new(Tuple, new(Tuple, a, b), v))
    d = Basic.__new__(Dict, *items)
    d.elements = frozenset(items)
    d._dict = dict(items)
    obj = Basic.__new__(cls, sp.Integer(rows), sp.Integer(cols), d)
    obj._rows = rows
    obj._cols = cols
    obj._rep = rep
    return obj  # type: ignore[no-any-return]


def _split_term(t: sp.Expr) -> tuple[sp.Expr, sp.Expr] | None:
    """``(coefficient, base)`` as ``Add.flatten`` reads a term, or ``None`` for a term
    whose treatment there is not plain collection (numbers, sums, numeric powers,
    non-commutative or infinite pieces)."""
    if type(t) is sp.Symbol:
        return _ONE, t
    if t.is_Mul:
        c = t.args[0]
        if not c.is_Rational or not t.is_commutative:  # Rational: a finite nonzero number
            return None if c.is_Number else (_ONE, t)
        rest = t.args[1:]
        return c, (rest[0] if len(rest) == 1 else sp.Mul._from_args(rest))
    if t.is_Number or t.is_Add or not t.is_commutative or t.is_Order:
        return None
    if t.is_Pow and t.base.is_Number:
        return None
    if t.has(sp.oo, -sp.oo, sp.zoo, sp.nan):
        return None
    return _ONE, t


def fast_add(terms: list[sp.Expr]) -> sp.Expr:
    """``sympy.Add(*terms)``, without ``Add.flatten`` when the terms are plain.

    Plain: every term is ``c * base`` (``c`` a nonzero Rational, possibly 1) with
    pairwise different bases and no numbers, sums or infinities among them; then
    ``Add.flatten`` only collects (nothing) and sorts, so the result is
    ``Add._from_args`` of the terms in ``Basic.compare`` order: the same object.
    Anything else goes through ``sympy.Add``.

    Parameters
    ----------
    terms
        Sympy expressions.

    Returns
    -------
    sympy.Expr
        Equal to ``sympy.Add(*terms)`` with identical ``args``.

    Examples
    --------
    >>> from bondpbc.symbols import sym
    >>> a, b = sym("a"), sym("b")
    >>> fast_add([-b, a]) == sp.Add(-b, a), fast_add([-b, a]).args == sp.Add(-b, a).args
    (True, True)
    >>> fast_add([a, a])  # collected: through sympy
    2*a
    """
    if len(terms) < 2:
        return terms[0] if terms else sp.S.Zero
    bases = set()
    for t in terms:
        got = _split_term(t) if isinstance(t, sp.Expr) else None
        if got is None:
            return sp.Add(*terms)  # type: ignore[no-any-return]
        bases.add(got[1])
    if len(bases) != len(terms):
        return sp.Add(*terms)  # type: ignore[no-any-return]
    obj = sp.Add._from_args(sorted(terms, key=_compare), True)
    return sp.Add._exec_constructor_postprocessors(obj)  # type: ignore[no-any-return]


def fast_neg(e: sp.Expr) -> sp.Expr:
    """``-e``, without sympy's generic ``Mul`` for a symbol, a rational multiple or a
    plain sum (see :func:`fast_add`); the same object as ``-e``.

    Parameters
    ----------
    e
        A sympy expression.

    Returns
    -------
    sympy.Expr
        Equal to ``-e`` with identical ``args``.

    Examples
    --------
    >>> from bondpbc.symbols import sym
    >>> a, b = sym("a"), sym("b")
    >>> fast_neg(-a - b), fast_neg(a).args == (-a).args, fast_neg(-a / 2)
    (a + b, True, a/2)
    """
    if type(e) is sp.Symbol:
        return sp.Mul._from_args((_MINUS_ONE, e), True)  # type: ignore[no-any-return]
    if e.is_Add:
        return fast_add([fast_neg(t) for t in e.args])
    got = _split_term(e) if e.is_Mul else None
    if got is None:
        return -e
    c, base = got
    c = -c
    if c is _ONE:
        return base
    args = (c, *base.args) if base.is_Mul else (c, base)
    return sp.Mul._from_args(args, True)  # type: ignore[no-any-return]


def _integer(i: int) -> sp.Integer:
    """``sympy.Integer(i)``, kept in :data:`_INTEGERS` (emptied past a million)."""
    if len(_INTEGERS) >= 1 << 20:
        _INTEGERS.clear()
    got = _INTEGERS[i] = sp.Integer(i)
    return got


def quadratic_energy(law: str, value: sp.Expr, x: sp.Symbol) -> sp.Expr:
    """The energy of a linear storage: ``value x^2/2`` (stiffness), else ``x^2/(2 value)``.

    Parameters
    ----------
    law
        ``"stiffness"``, or ``"mass"``, ``"inertance"``, ``"compliance"``.
    value
        The law's parameter expression.
    x
        The state.

    Returns
    -------
    sympy.Expr
        The same object as ``sympy.Mul(1/2, value, x**2)`` (or with ``1/value``).

    Examples
    --------
    >>> from bondpbc.symbols import sym
    >>> quadratic_energy("stiffness", sym("k"), sym("q"))
    k*q**2/2
    >>> quadratic_energy("compliance", 2 * sym("c"), sym("q"))
    q**2/(4*c)
    """
    value, x = as_sympy(value, "the storage law"), as_sympy(x, "the state")  # text refused
    if type(x) is not sp.Symbol:
        return sp.Mul(_HALF, value if law == "stiffness" else sp.Pow(value, -1), sp.Pow(x, _TWO))
    sq = _symbol_power(x, _TWO)
    if type(value) is not sp.Symbol or value == x:
        return sp.Mul(_HALF, value if law == "stiffness" else sp.Pow(value, -1), sq)
    v = value if law == "stiffness" else _symbol_power(value, _MINUS_ONE)
    pair = sorted((v, sq), key=_compare)
    return sp.Mul._from_args((_HALF, *pair), is_commutative=True)  # type: ignore[no-any-return]


def _symbol_power(x: sp.Symbol, k: sp.Integer) -> sp.Expr:
    """``Pow(x, k)`` for a plain Symbol and an Integer ``k`` other than 0 and 1: what
    ``Pow.__new__`` builds there (``Symbol._eval_power`` declines), without its checks."""
    obj = Expr.__new__(sp.Pow, x, k)
    obj = sp.Pow._exec_constructor_postprocessors(obj)
    obj.is_commutative = True  # as Pow.__new__ sets it (base and exponent commute)
    return obj  # type: ignore[no-any-return]
