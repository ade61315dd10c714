"""The Pratt parser of the expression language (:mod:`bondpbc.expr`): tokens -> sympy.

Every node is built with a sympy constructor, and the sizes sympy's exact arithmetic
would have to handle are bounded (see the package docstring).

Examples
--------
>>> from bondpbc.symbols import sym
>>> parse("2^3^2 - x", {"x": sym("x")})
512 - x
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable, Mapping
from typing import Any, ClassVar

import sympy as sp

from bondpbc.errors import ExpressionError
from bondpbc.expr._binders import BINDERS, call_binder
from bondpbc.expr._tokenize import _Token, _tokenize

# name -> (constructor, minimum argument count, maximum argument count or None)
_FUNCTIONS: dict[str, tuple[Callable[..., sp.Expr], int, int | None]] = {
    "abs": (sp.Abs, 1, 1),
    "sign": (sp.sign, 1, 1),
    "sqrt": (sp.sqrt, 1, 1),
    "exp": (sp.exp, 1, 1),
    "log": (sp.log, 1, 1),
    "sin": (sp.sin, 1, 1),
    "cos": (sp.cos, 1, 1),
    "tan": (sp.tan, 1, 1),
    "tanh": (sp.tanh, 1, 1),
    "atan": (sp.atan, 1, 1),
    "atan2": (sp.atan2, 2, 2),
    "min": (sp.Min, 2, None),
    "max": (sp.Max, 2, None),
}

#: the functions user-written math may call
ALLOWED_FUNCTIONS: tuple[str, ...] = tuple(sorted([*_FUNCTIONS, *BINDERS]))

_CONSTANTS: dict[str, sp.Expr] = {"pi": sp.pi, "e": sp.E}

_MAX_NUMBER_BITS = 10_000  # ~3000 decimal digits; Python prints at most 4300
_MAX_ROOT_BITS = 512  # exact roots of bigger numbers cost sympy seconds
_MAX_EXPONENT_NUMERATOR = 10_000  # x^(p/q) becomes a polynomial of degree p in x^(1/q)
_MAX_EXPONENT_DENOMINATOR = 1000
_MAX_ROOT_DEGREE = 100  # largest root degree of a number (x^0.125 is fine, 2^0.1234 not)


#: values no expression may hold: sympy's results of division by zero, log(0), 0^-x
_UNDEFINED = (sp.zoo, sp.nan, sp.oo, -sp.oo)


class _Parser:
    """Pratt parser over the token list; one instance per ``parse`` call."""

    # left binding powers of the infix operators
    _LBP: ClassVar[dict[str, int]] = {"+": 10, "-": 10, "*": 20, "/": 20, "^": 40, "**": 40}
    _UNARY_BP = 30  # tighter than * and /, looser than ^ (so -x^2 = -(x^2))

    def __init__(
        self,
        text: str,
        tokens: list[_Token],
        symbols: Mapping[str, sp.Symbol],
        max_depth: int,
    ):
        self.text = text
        self.tokens = tokens
        self.symbols = symbols
        self.max_depth = max_depth
        self.index = 0
        self.depth = 0

    def error(self, message: str, pos: int) -> ExpressionError:
        return ExpressionError(message, text=self.text, column=pos + 1)

    def peek(self) -> _Token:
        return self.tokens[self.index]

    def advance(self) -> _Token:
        token = self.tokens[self.index]
        if token.kind != "end":
            self.index += 1
        return token

    def parse_all(self) -> sp.Expr:
        result = self.expression(0)
        token = self.peek()
        if token.kind == ")":
            raise self.error("unmatched ')'", token.pos)
        if token.kind == ",":
            raise self.error("',' is only allowed between function arguments", token.pos)
        if token.kind != "end":  # pragma: no cover - every other token is consumed above
            raise self.error(f"unexpected {token.text!r}", token.pos)
        return result

    def expression(self, rbp: int) -> sp.Expr:
        """Parse operators binding tighter than ``rbp``; the Pratt loop."""
        self.depth += 1
        try:
            if self.depth > self.max_depth:
                raise self.error(
                    f"expression nested too deeply (more than {self.max_depth} levels); "
                    "split it with intermediate parameters",
                    self.peek().pos,
                )
            left = self.prefix(self.advance())
            while True:
                token = self.peek()
                if token.kind in ("num", "name", "("):
                    prev = self.tokens[self.index - 1]
                    raise self.error(
                        f"missing operator before {token.text!r}: implicit multiplication is "
                        f"not allowed; write '{prev.text}*{token.text}'",
                        token.pos,
                    )
                if rbp >= self._LBP.get(token.kind, 0):
                    return left
                left = self.infix(self.advance(), left)
        finally:
            self.depth -= 1

    def prefix(self, token: _Token) -> sp.Expr:
        if token.kind == "num":
            assert token.value is not None
            return token.value
        if token.kind == "name":
            if self.peek().kind == "(":
                return self.call(token)
            return self.name(token)
        if token.kind == "(":
            if self.peek().kind == ")":
                raise self.error("empty parentheses", self.peek().pos)
            inner = self.expression(0)
            self.expect_close(token)
            return inner
        if token.kind in ("-", "+"):
            operand = self.expression(self._UNARY_BP)
            return operand if token.kind == "+" else self.build(token, sp.Mul, -1, operand)
        if token.kind == "end":
            if token.pos == 0 or not self.text.strip():
                raise self.error("empty expression", 0)
            raise self.error("expression ends where a value was expected", token.pos)
        raise self.error(f"expected a value, found {token.text!r}", token.pos)

    def infix(self, token: _Token, left: sp.Expr) -> sp.Expr:
        if token.kind in ("^", "**"):
            exponent = self.expression(self._LBP["^"] - 1)  # right-associative
            return self.power(left, exponent, token)
        # Collect a whole chain of + - (or * /) and build one n-ary node: linear time.
        same = ("+", "-") if token.kind in ("+", "-") else ("*", "/")
        bp = self._LBP[token.kind]
        items = [left]
        while True:
            right = self.expression(bp)
            if token.kind == "-":
                right = self.build(token, sp.Mul, -1, right)
            elif token.kind == "/":
                right = self.power(right, sp.S.NegativeOne, token)
            items.append(right)
            if self.peek().kind not in same:
                break
            token = self.advance()
        if same[0] == "+":
            return self.build(token, sp.Add, *items)
        _check_roots(items, self, token)
        return self.build(token, sp.Mul, *items)

    def power(self, base: sp.Expr, exponent: sp.Expr, token: _Token) -> sp.Expr:
        if isinstance(exponent, sp.Rational):
            numbers = [r for r in base.atoms(sp.Rational) if abs(r) != 1 and r != 0]
            if exponent.q > _MAX_ROOT_DEGREE and numbers:
                # sympy's exact arithmetic on such powers builds enormous integers
                raise self.error(
                    f"fractional power with a denominator above {_MAX_ROOT_DEGREE} of a "
                    "number; give the value as a parameter instead",
                    token.pos,
                )
            if exponent.q != 1 and max(map(_bits, numbers), default=0) > _MAX_ROOT_BITS:
                raise self.error(
                    f"exact root of a number with more than {_MAX_ROOT_BITS} bits; "
                    "give the value as a parameter instead",
                    token.pos,
                )
            log2 = max((math.log2(max(abs(int(r.p)), int(r.q))) for r in numbers), default=0)
            if max(abs(exponent), exponent.q) * log2 > _MAX_NUMBER_BITS:
                raise self.error(_TOO_BIG, token.pos)
            self.check_exponent(exponent, token)
        else:
            # sympy splits b^(r + x) into b^r b^x (Pow.as_content_primitive, factor_terms):
            # a number to the power of a sum with a huge rational term r is exact arithmetic
            # on b^r, e.g. 16^atan(tan(1.2e10)) = 16^(12000000000 - 3819718634*pi)
            numbers = [r for r in base.atoms(sp.Rational) if abs(r) != 1 and r != 0]
            log2 = max((math.log2(max(abs(int(r.p)), int(r.q))) for r in numbers), default=0)
            head = exponent.as_coeff_Add()[0]
            if abs(head) * log2 > _MAX_NUMBER_BITS:
                raise self.error(_TOO_BIG, token.pos)
        self.check_magnitude(token, base, exponent)
        return self.build(token, sp.Pow, base, exponent)

    def name(self, token: _Token) -> sp.Expr:
        name = token.text
        if name in self.symbols:
            return self.symbols[name]
        if name in _CONSTANTS:
            return _CONSTANTS[name]
        if name in _FUNCTIONS or name in BINDERS:
            raise self.error(f"'{name}' is a function; call it as {name}(...)", token.pos)
        close = difflib.get_close_matches(name, [*self.symbols, *_CONSTANTS], n=3)
        hint = f"did you mean {' or '.join(repr(c) for c in close)}? " if close else ""
        raise self.error(
            f"unknown name '{name}'; {hint}declare it as a parameter or state", token.pos
        )

    def call(self, token: _Token) -> sp.Expr:
        name = token.text
        if name in BINDERS:  # integral(f, s, a, b), divdiff(f, u, a, b): a bound name
            return call_binder(self, token)
        if name not in _FUNCTIONS:
            if name in self.symbols or name in _CONSTANTS:
                raise self.error(
                    f"'{name}' is not a function; to multiply write '{name}*(...)'", token.pos
                )
            close = difflib.get_close_matches(name, list(ALLOWED_FUNCTIONS), n=2)
            hint = f"did you mean {' or '.join(repr(c) for c in close)}? " if close else ""
            raise self.error(
                f"unknown function '{name}'; {hint}allowed functions: "
                + ", ".join(ALLOWED_FUNCTIONS),
                token.pos,
            )
        func, lo, hi = _FUNCTIONS[name]
        open_paren = self.advance()
        args: list[sp.Expr] = []
        if self.peek().kind != ")":
            args.append(self.expression(0))
            while self.peek().kind == ",":
                self.advance()
                args.append(self.expression(0))
        self.expect_close(open_paren)
        if not lo <= len(args) <= (hi if hi is not None else len(args)):
            want = str(lo) if hi == lo else f"{lo} or more"
            raise self.error(
                f"{name}() takes {want} argument{'s' if want != '1' else ''}, got {len(args)}",
                token.pos,
            )
        if name in ("min", "max") and len(args) > 64:
            raise self.error(f"{name}() takes at most 64 arguments", token.pos)
        if name == "sqrt":  # a power: bound the size of exact roots
            return self.power(args[0], sp.S.Half, token)
        self.check_magnitude(token, *args)
        return self.build(token, func, *args)

    def expect_close(self, open_paren: _Token) -> None:
        token = self.advance()
        if token.kind == ")":
            return
        if token.kind == "end":
            raise self.error("'(' is never closed; add ')'", open_paren.pos)
        if token.kind == ",":
            raise self.error("',' is only allowed between function arguments", token.pos)
        raise self.error(f"expected ')', found {token.text!r}", token.pos)  # pragma: no cover

    def build(self, token: _Token, constructor: Callable[..., sp.Expr], *args: Any) -> sp.Expr:
        """Call a sympy constructor; refuse what sympy cannot build, undefined
        results and numbers too large to handle."""
        try:
            node = constructor(*args)
        except (ArithmeticError, ValueError, TypeError, AttributeError) as exc:
            # e.g. min() of I; AttributeError: sympy 1.14 bug in atan(tan(10^784.8))
            label = f"{token.text}()" if token.kind == "name" else repr(token.text)
            raise self.error(f"{label} cannot be formed: {exc}", token.pos) from None
        # the node, or a piece sympy made of its arguments (0^(-x) = zoo^x, x positive)
        if any(part in _UNDEFINED for part in (node, *node.args)):
            raise self.error(
                f"{token.text!r} gives an undefined value (division by zero, log(0), 0 to a "
                "negative power?)",
                token.pos,
            )
        for part in (node, *node.args):
            if isinstance(part, sp.Pow) and isinstance(part.exp, sp.Rational):
                self.check_exponent(part.exp, token)
            for r in (part, *part.args):
                if isinstance(r, sp.Rational) and _bits(r) > _MAX_NUMBER_BITS:
                    raise self.error(_TOO_BIG, token.pos)
        return node

    def check_exponent(self, exponent: sp.Rational, token: _Token) -> None:
        """sympy turns ``x^(p/q)`` into polynomials of degree ``p``: bound p and q."""
        if abs(exponent.p) > _MAX_EXPONENT_NUMERATOR or exponent.q > _MAX_EXPONENT_DENOMINATOR:
            raise self.error(
                f"exponent {_short(exponent)} is out of range (numerator at most "
                f"{_MAX_EXPONENT_NUMERATOR}, denominator at most {_MAX_EXPONENT_DENOMINATOR})",
                token.pos,
            )

    def check_magnitude(self, token: _Token, *values: sp.Expr) -> None:
        """Refuse constants like ``exp(exp(12))`` as arguments: sympy would need
        tens of thousands of digits to evaluate sin, sign or a power of them."""
        for value in values:
            if isinstance(value, sp.Rational) or value.free_symbols:
                continue
            approx = value.evalf(3)
            if any(f._mpf_[2] + f._mpf_[3] > _MAX_NUMBER_BITS for f in approx.atoms(sp.Float)):
                raise self.error(
                    f"constant {_short(value)} is too large (above 2^{_MAX_NUMBER_BITS}); "
                    "give it as a parameter",
                    token.pos,
                )


def _short(value: sp.Expr) -> str:
    text = sp.sstr(value)
    return text if len(text) <= 40 else text[:37] + "..."


_TOO_BIG = f"number too large (more than {_MAX_NUMBER_BITS} bits); give it as a parameter"


def _bits(r: sp.Rational) -> int:
    return max(abs(int(r.p)).bit_length(), int(r.q).bit_length())


def _check_roots(factors: list[sp.Expr], parser: _Parser, token: _Token) -> None:
    """sympy merges ``sqrt(a)*sqrt(b)`` into ``sqrt(a*b)``: bound the merged size too."""
    total = 0
    for factor in factors:
        for part in (factor, *factor.args) if isinstance(factor, sp.Mul) else (factor,):
            if (
                isinstance(part, sp.Pow)
                and isinstance(part.exp, sp.Rational)
                and part.exp.q != 1
                and isinstance(part.base, sp.Rational)
            ):
                total += _bits(part.base)
    if total > _MAX_ROOT_BITS:
        raise parser.error(
            f"product of exact roots of more than {_MAX_ROOT_BITS} bits; "
            "give the value as a parameter instead",
            token.pos,
        )


def parse(
    text: str,
    symbols: Mapping[str, sp.Symbol],
    *,
    max_depth: int = 200,
    max_length: int = 100_000,
) -> sp.Expr:
    """Turn user-written math into a sympy expression, safely.

    Parameters
    ----------
    text
        The expression, e.g. ``"3*M*(2*pi)^2"``.
    symbols
        The names the expression may use (parameters, states, inputs), each
        mapped to its symbol.  ``pi`` and ``e`` are known unless redefined here.
    max_depth
        Deepest nesting accepted (parentheses, calls, signs, exponent chains).
    max_length
        Longest text accepted, in characters.

    Returns
    -------
    sympy.Expr
        The expression, with decimal literals as exact rationals.

    Raises
    ------
    ExpressionError
        For anything outside the language, with the 1-based column.

    Examples
    --------
    >>> from bondpbc.symbols import sym
    >>> M = sym("M")
    >>> parse("3*M*(2*pi)^2", {"M": M})
    12*pi**2*M
    >>> parse("1.26e4 + .5", {})
    25201/2
    >>> parse("atan2(y, x) - min(x, y, 1)", {"x": sym("x"), "y": sym("y")})
    atan2(y, x) - Min(1, x, y)
    >>> parse("2x", {"x": sym("x")})
    Traceback (most recent call last):
    ...
    bondpbc.errors.ExpressionError: missing operator before 'x': implicit multiplication is \
not allowed; write '2*x' (column 2 of '2x')
    """
    if not isinstance(text, str):
        raise ExpressionError(f"an expression must be a string, not {type(text).__name__}")
    if len(text) > max_length:
        raise ExpressionError(
            f"expression is longer than {max_length} characters",
            text=text[:40] + "...",
            column=max_length + 1,
        )
    tokens = _tokenize(text)
    try:
        return _Parser(text, tokens, symbols, max_depth).parse_all()
    except RecursionError:
        raise ExpressionError(
            "expression nested too deeply for this Python; lower max_depth or split it",
            text=text,
        ) from None


def free_names(expr: sp.Expr) -> set[str]:
    """Names of the free symbols of ``expr``.

    Parameters
    ----------
    expr
        A sympy expression.

    Returns
    -------
    set of str

    Examples
    --------
    >>> from bondpbc.symbols import sym
    >>> sorted(free_names(parse("k*x + pi", {"k": sym("k"), "x": sym("x")})))
    ['k', 'x']
    """
    return {s.name for s in expr.free_symbols if isinstance(s, sp.Symbol)}
