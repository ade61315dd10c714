"""sympy -> numpy functions for :mod:`bondpbc.sim.compile`: full-precision printing and a
per-process memo of the printed functions (internal).

``lambdify`` prints float constants with 15 significant digits; here every constant is
printed at full precision (:class:`FullPrecisionPrinter`).  Printing is the costly part
of ``lambdify`` (milliseconds per expression): the same expressions (one plant in
several closed loops, one law on several copies of a plant) are printed once per
process (:func:`_vector_fn`, :func:`_entries_fn`).

Examples
--------
>>> from bondpbc.symbols import sym
>>> x = sym("x")
>>> float(lambdify_numpy([x], 2 * x)(1.5))
3.0
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable
from typing import Any

import numpy as np
import sympy as sp
from sympy.printing.numpy import NumPyPrinter

from bondpbc.expr import as_sympy

__all__ = ["FullPrecisionPrinter", "lambdify_numpy"]


class FullPrecisionPrinter(NumPyPrinter):  # type: ignore[misc]
    """lambdify's numpy printer with every float constant at full precision.

    sympy prints a ``Float`` with its decimal precision (15 significant digits for a
    53-bit float), so ``lambdify`` of ``0.1234567890123456789 * x`` computes with
    ``0.123456789012346``: a relative error up to ~5e-16 per constant, 1e-11 absolute on
    a law whose gains are 3e5.  Here a constant is printed as ``repr(float(c))``, the
    shortest text that reads back as the same double (17 digits at most).

    Examples
    --------
    >>> import sympy as sp
    >>> from bondpbc.symbols import sym
    >>> c = 0.12345678901234567
    >>> FullPrecisionPrinter().doprint(sp.Float(c) * sym("x"))
    '0.12345678901234566*x'
    >>> float(FullPrecisionPrinter().doprint(sp.Float(c))) == c
    True
    """

    def _print_Float(self, expr: sp.Float) -> str:
        return repr(float(expr))


def _printer() -> FullPrecisionPrinter:
    """A printer with the settings ``lambdify(..., modules="numpy")`` gives its own."""
    return FullPrecisionPrinter(
        {
            "fully_qualified_modules": False,
            "inline": True,
            "allow_unknown_functions": True,
            "user_functions": {},
        }
    )


def lambdify_numpy(args: Any, exprs: Any, **kw: Any) -> Callable[..., Any]:
    """``sympy.lambdify(args, exprs, modules="numpy", **kw)`` with full-precision
    constants (:class:`FullPrecisionPrinter`).

    Examples
    --------
    >>> import sympy as sp
    >>> from bondpbc.symbols import sym
    >>> x = sym("x")
    >>> c = 0.12345678901234567
    >>> float(lambdify_numpy([x], sp.Float(c) * x)(3.0)) == c * 3.0
    True
    """
    return sp.lambdify(args, exprs, modules="numpy", printer=_printer(), **kw)


#: (args, exprs) -> the function of :func:`_vector_fn`: the same expressions (one plant
#: in several closed loops, one law on several plants' copies) are printed once
_FNS: OrderedDict[tuple[tuple[sp.Basic, ...], tuple[sp.Basic, ...]], Any] = OrderedDict()
_FNS_SIZE = 512
_ENTRIES: OrderedDict[tuple[tuple[sp.Basic, ...], tuple[sp.Basic, ...]], Any] = OrderedDict()


def _vector_fn(args: list[sp.Symbol], exprs: list[sp.Expr]) -> Callable[..., np.ndarray]:
    """A numpy function of column arrays returning ``(len(exprs), N)``, built once per
    distinct ``(args, exprs)`` in this process (sympy's structural equality: the same
    symbols and the same expression trees, float constants to the bit).

    Examples
    --------
    >>> from bondpbc.symbols import sym
    >>> x = sym("x")
    >>> _vector_fn([x], [x**2]) is _vector_fn([sym("x")], [x * x])
    True
    >>> _vector_fn([x], [x**2])(np.array([3.0]))
    array([[9.]])
    """
    key = (tuple(args), tuple(as_sympy(e, "a compiled expression") for e in exprs))
    hit = _FNS.get(key)
    if hit is not None:
        _FNS.move_to_end(key)
        return hit  # type: ignore[no-any-return]
    call = _new_vector_fn(args, exprs)
    _FNS[key] = call
    while len(_FNS) > _FNS_SIZE:
        _FNS.popitem(last=False)
    return call


def _entries_fn(args: list[sp.Symbol], exprs: list[sp.Expr]) -> Callable[..., np.ndarray]:
    """``f(*args) -> float array of exprs`` (no common subexpressions taken out: each entry
    is computed as its own expression), built once per distinct ``(args, exprs)``.

    Examples
    --------
    >>> from bondpbc.symbols import sym
    >>> a = sym("a")
    >>> _entries_fn([a], [a + 1, sp.Integer(0), 2 * a])(3.0)
    array([4., 0., 6.])
    """
    key = (tuple(args), tuple(as_sympy(e, "a compiled expression") for e in exprs))
    hit = _ENTRIES.get(key)
    if hit is None:
        if exprs:
            raw = lambdify_numpy(args, list(exprs))

            def hit(*pv: Any) -> np.ndarray:
                return np.asarray(raw(*pv), dtype=float)

        else:

            def hit(*pv: Any) -> np.ndarray:
                return np.zeros(0)

        _ENTRIES[key] = hit
        while len(_ENTRIES) > _FNS_SIZE:
            _ENTRIES.popitem(last=False)
    return hit  # type: ignore[no-any-return]


def _new_vector_fn(args: list[sp.Symbol], exprs: list[sp.Expr]) -> Callable[..., np.ndarray]:
    # dummify: a state named like a numpy function (``cos``) must not shadow it
    fn = lambdify_numpy(args, exprs, cse=True, dummify=True)

    def call(*cols: Any) -> np.ndarray:
        n = np.shape(cols[0])[0] if cols and np.ndim(cols[0]) else 1
        vals = fn(*cols)
        out = np.empty((len(vals), n))
        for i, v in enumerate(vals):
            out[i] = v  # scalars broadcast; arrays are cast to float
        return out

    return call
