"""The one safe parser for user-written math.

Model files hold laws, Hamiltonians and parameter values as text.  This module
turns that text into sympy expressions with its own tokenizer and Pratt parser;
nothing the user writes is ever handed to ``eval``, ``exec``, ``compile``,
``sympify`` or ``parse_expr``.  Every node is built with a sympy constructor.

The language::

    expr     := sum
    sum      := product (('+' | '-') product)*
    product  := unary (('*' | '/') unary)*
    unary    := ('+' | '-') unary | power
    power    := atom (('^' | '**') unary)?         right-associative
    atom     := NUMBER | NAME | NAME '(' expr (',' expr)* ')' | '(' expr ')'

so ``-x^2`` is ``-(x^2)``, ``x^-2`` is allowed and ``2^3^2`` is ``2^9``.
Decimal literals are exact rationals (``0.3`` is ``3/10``).  Names are the
declared symbols plus ``pi`` and ``e``; the functions are listed in
:data:`ALLOWED_FUNCTIONS`.  Anything else raises
:class:`~bondpbc.errors.ExpressionError` with the 1-based column.

sympy evaluates exact numbers eagerly, so some short texts would take it hours
or build integers too long to print (``10^10^10``, ``sin(exp(exp(12)))``,
``2^0.1234 * 2^-0.1233``).  The parser refuses, with the column, numbers above
2^10000, constants above that used as arguments or in powers, exact roots of
numbers above 512 bits, fractional powers of numbers with a denominator above
100, exponents p/q with p above 10000 or q above 1000, and undefined values
(``1/0``, ``log(0)``).  Such values belong in a parameter, which is a float by
the time anything evaluates it.

Examples
--------
>>> from bondpbc.expr import parse
>>> from bondpbc.symbols import sym
>>> parse("-x^2 + 0.5*x", {"x": sym("x")})
-x**2 + x/2
>>> parse("x.real", {"x": sym("x")})
Traceback (most recent call last):
...
bondpbc.errors.ExpressionError: attribute access ('.') is not allowed (column 2 of 'x.real')
"""

from __future__ import annotations

from collections import UserString
from typing import Any

import sympy as sp

from bondpbc.errors import ExpressionError
from bondpbc.expr._params import evaluate_params
from bondpbc.expr._parser import ALLOWED_FUNCTIONS, free_names, parse

__all__ = ["ALLOWED_FUNCTIONS", "as_sympy", "evaluate_params", "free_names", "parse", "refuse_text"]


def as_sympy(value: Any, what: str = "value") -> Any:
    """``sympify`` for values that are already sympy objects or numbers; text refused.

    ``sympy.sympify`` evaluates strings as Python code: functions that take sympy
    expressions call this instead, so that text reaches only :func:`parse`.

    Parameters
    ----------
    value
        A sympy object, a number or a matrix of them.
    what
        What the value is, for the error message.

    Returns
    -------
    sympy.Basic

    Raises
    ------
    ExpressionError
        For a string (or bytes): text must be parsed with :func:`parse` and its names.

    Examples
    --------
    >>> as_sympy(2)
    2
    >>> as_sympy("x + 1", "the integrand")
    Traceback (most recent call last):
    ...
    bondpbc.errors.ExpressionError: the integrand is text ('x + 1'): parse it with \
bondpbc.expr.parse(text, symbols) first
    """
    refuse_text(value, list(value) if isinstance(value, dict) else (), what=what)
    try:
        return sp.sympify(value)
    except (sp.SympifyError, TypeError, ValueError) as exc:  # an object sympy cannot take
        raise ExpressionError(
            f"{what} is a {type(value).__name__}, not a number, sympy object or matrix of "
            f"them ({exc})"
        ) from None


def _numpy_kind(value: Any) -> str:
    """The dtype kind of a NumPy array or scalar, else ``""``."""
    dtype = getattr(value, "dtype", None) if type(value).__module__ == "numpy" else None
    return str(getattr(dtype, "kind", ""))


def refuse_text(*values: Any, what: str = "value") -> None:
    """Raise if any value is text, or holds text in a list, tuple, set, dict value or
    NumPy array (sympy would ``sympify`` it, that is, run it as Python).

    Parameters
    ----------
    *values
        Values about to be handed to sympy (matrices as nested lists, mappings).
    what
        What the values are, for the error message.

    Raises
    ------
    ExpressionError
        For the first text found.

    Examples
    --------
    >>> refuse_text([[1, 2]], {"a": 3})
    >>> refuse_text([[1, "x"]], what="g")
    Traceback (most recent call last):
    ...
    bondpbc.errors.ExpressionError: g is text ('x'): parse it with \
bondpbc.expr.parse(text, symbols) first
    >>> import numpy as np
    >>> refuse_text(np.array(["x + 1"], dtype=object), what="g")
    Traceback (most recent call last):
    ...
    bondpbc.errors.ExpressionError: g is text ('x + 1'): parse it with \
bondpbc.expr.parse(text, symbols) first
    """
    todo = list(values)
    while todo:
        value = todo.pop()
        if isinstance(value, str | bytes | UserString):
            shown = str(value) if len(value) <= 60 else str(value[:57]) + "..."
            raise ExpressionError(
                f"{what} is text ({shown!r}): parse it with bondpbc.expr.parse(text, symbols) first"
            )
        if isinstance(value, list | tuple | set | frozenset):
            todo.extend(value)
        elif isinstance(value, dict):
            todo.extend(value.values())
        elif _numpy_kind(value) in ("U", "S", "O"):
            # sympy converts an array element by element: text in it would be parsed
            todo.extend(value.ravel().tolist() if value.ndim else [value.item()])
