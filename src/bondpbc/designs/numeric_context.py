"""The numeric evaluation context of a design's checks: parameter values, the sample box
around ``x*``, numeric primitives (:class:`Numeric`; :mod:`bondpbc.designs.checks`
re-exports it).

Examples
--------
>>> from bondpbc.designs.numeric_context import Numeric
>>> from bondpbc.symbols import sym
>>> x, k = sym("x"), sym("k")
>>> ctx = Numeric((x,), {"x": x, "k": k}, {k: 2.0}, {"x": 1.0})
>>> ctx.value(k * 3), ctx.box
(6.0, {x: (-1.0, 1.0)})
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import sympy as sp

from bondpbc.designs.invariants import replace_integrals
from bondpbc.designs.symbolic_zero import _nonpoly, tidy
from bondpbc.expr import as_sympy
from bondpbc.ph.system import PHSystem
from bondpbc.symbols import sym

#: points drawn in the box for a sampled check (plus ``x*``)
_SAMPLES = 256

__all__ = ["Numeric"]

#: the key of the parameters' Float map in ``Numeric._memo`` (no expression equals it)
_FLOATS = object()
#: at most this many expressions remembered per context
_MEMO_SIZE = 4096


@dataclass(frozen=True)
class Numeric:
    """Numeric evaluation context: parameter values, the sample box, numeric primitives.

    Attributes
    ----------
    states
        State symbols.
    names
        Name -> symbol for parsing user text (states, plant and design parameters).
    param_values
        Parameter symbol -> value (plant and design).
    half
        State name -> half-width of the sample box.
    center
        State symbol -> value of ``x*`` (zeros until known).
    nmap
        ``Integral -> implemented function`` substitutions.
    """

    states: tuple[sp.Symbol, ...]
    names: Mapping[str, sp.Symbol]
    param_values: Mapping[sp.Symbol, float]
    half: Mapping[str, float] = field(default_factory=dict)
    center: Mapping[sp.Symbol, float] = field(default_factory=dict)
    nmap: Mapping[sp.Expr, sp.Expr] = field(default_factory=dict)
    #: ``numeric`` of each expression asked for, and the parameters as sympy Floats: a
    #: copy (``replace``, ``with_center``) starts them afresh, as its values may differ
    _memo: dict[Any, Any] = field(
        default_factory=dict, init=False, repr=False, compare=False, hash=False
    )

    @classmethod
    def for_design(cls, plant: PHSystem, spec: Any) -> Numeric:
        """The context of a design: plant states/parameters plus the spec's parameters."""
        names = {x.name: x for x in plant.states}
        values = dict(plant.param_symbols)
        for k, v in spec.params.items():
            values[sym(k)] = float(v)
        names.update({str(k): k for k in values})
        return cls(tuple(plant.states), names, values, dict(spec.box))

    def with_map(self, nmap: Mapping[sp.Expr, sp.Expr]) -> Numeric:
        """A copy with numeric primitives."""
        return replace(self, nmap=dict(nmap))

    def with_center(self, x_star: Mapping[sp.Symbol, sp.Expr]) -> Numeric:
        """A copy centred at ``x*``."""
        return replace(self, center={x: self.value(v) for x, v in x_star.items()})

    @property
    def box(self) -> dict[sp.Symbol, tuple[float, float]]:
        """State symbol -> ``(lo, hi)`` of the sample box."""
        out = {}
        for x in self.states:
            c = float(self.center.get(x, 0.0))
            h = self.half.get(x.name, max(1.0, abs(c)))
            out[x] = (c - h, c + h)
        return out

    def numeric(self, expr: Any) -> Any:
        """Parameters and numeric primitives substituted."""
        e = as_sympy(expr)
        memo = self._memo
        hit = memo.get(e)
        if hit is not None:  # the same expression asked again (checks share rows)
            return hit
        floats = memo.get(_FLOATS)
        if floats is None:
            floats = memo[_FLOATS] = {k: sp.Float(v) for k, v in self.param_values.items()}
        out = replace_integrals(e, self.nmap) if self.nmap else e
        out = out.xreplace(floats)
        if len(memo) < _MEMO_SIZE:
            memo[e] = out
        return out

    def value(self, expr: Any, partial: bool = False) -> Any:
        """A float (or, with ``partial``, the expression with parameters substituted)."""
        e = self.numeric(expr)
        if partial:
            return e
        v = complex(sp.N(e))
        return v.real if abs(v.imag) <= 1e-12 * max(1.0, abs(v.real)) else v

    def at_star(self, mat: sp.MatrixBase) -> np.ndarray:
        """``mat`` evaluated numerically at ``x*`` (one substitution, one ``evalf``)."""
        sub = {x: sp.Float(v) for x, v in self.center.items()}
        M = sp.Matrix(self.numeric(sp.Matrix(mat).xreplace(sub))).evalf()
        return np.array(M.tolist(), dtype=complex).real.reshape(sp.Matrix(mat).shape)

    def is_real(self, expr: Any) -> bool:
        """Whether ``expr`` evaluates to a real number."""
        try:
            return isinstance(self.value(expr), float)
        except (TypeError, ValueError):
            return False

    def exactish(self, expr: sp.Expr) -> sp.Expr:
        """Keep a state-free expression symbolic when it is rational in the parameters,
        else (integrals, ``abs``, ``exp``) its numeric value."""
        e = as_sympy(expr)
        if _nonpoly(e) and not (e.free_symbols & set(self.states)):
            return sp.Float(self.value(e))
        return tidy(e)

    def scale(self, vec: Any) -> float:
        """Largest absolute numeric entry."""
        return max([abs(self.value(e)) for e in vec] or [0.0])

    def lam(self, expr: Any) -> Any:
        """Like ``lambdify(states, expr)`` after numeric substitution (a list gives a
        list), evaluated by :func:`bondpbc.designs.numeval.evaluate` (no printing; each
        shared subexpression once)."""
        from bondpbc.designs.numeval import evaluate

        many = isinstance(expr, list | tuple)
        num = [self.numeric(e) for e in (expr if many else [expr])]
        states = self.states

        def f(*cols: Any) -> Any:
            arrays = np.broadcast_arrays(*[np.asarray(c, dtype=float) for c in cols])
            scalar = all(np.ndim(c) == 0 for c in cols)
            pts = np.column_stack([a.reshape(-1) for a in arrays]) if cols else np.zeros((1, 0))
            out = evaluate(num, states, pts)
            if scalar:
                out = [v[0] if np.ndim(v) else v for v in out]
            return out if many else out[0]

        return f

    def samples(self, count: int = _SAMPLES) -> np.ndarray:
        """``count x n`` points in the box, ``x*`` first (seed 0)."""
        rng = np.random.default_rng(0)
        box = self.box
        lo = np.array([box[x][0] for x in self.states])
        hi = np.array([box[x][1] for x in self.states])
        pts = lo + (hi - lo) * rng.random((count, len(self.states)))
        c = np.array([float(self.center.get(x, 0.0)) for x in self.states])
        return np.vstack([c, pts])

    def points(self, mat: sp.MatrixBase, samples: int = 16) -> list[np.ndarray]:
        """``mat`` evaluated at ``x*`` (and box samples when state-dependent)."""
        M = sp.Matrix(self.numeric(mat))
        if not (M.free_symbols & set(self.states)):
            return [np.array(M.evalf(), dtype=float)]
        from bondpbc.designs.numeval import evaluate

        pts = self.samples(samples)
        vals = evaluate(list(M), self.states, pts)
        cols = np.array([np.asarray(v, dtype=float) * np.ones(len(pts)) for v in vals])
        return [cols[:, k].reshape(M.shape) for k in range(len(pts))]

    def rough_max_abs_many(self, exprs: Sequence[sp.Expr]) -> list[float]:
        """Max ``|e|`` over the sample box for each expression as it stands: the parameters
        are numbers beside the points, nothing is substituted or expanded (no sympy tree
        is built), so the values may differ from :meth:`max_abs_many` by round-off (or
        more, where an unexpanded form cancels or divides by zero); ``nan`` where an
        expression does not evaluate to finite real numbers.  For decisions taken with a
        margin, the exact route behind them.

        Examples
        --------
        >>> x, k = sym("x"), sym("k")
        >>> ctx = Numeric((x,), {"x": x, "k": k}, {k: 2.0}, {"x": 1.0})
        >>> ctx.rough_max_abs_many([k * x, x / k]) == ctx.max_abs_many([k * x, x / k])
        True
        """
        from bondpbc.designs.numeval import evaluate

        if not exprs:
            return []
        params = tuple(self.param_values)
        cols = (*self.states, *params)
        es = [as_sympy(e) for e in exprs]
        es = [replace_integrals(e, self.nmap) for e in es] if self.nmap else es
        pts = self.samples()
        out = [float("nan")] * len(es)
        vals = np.array([float(self.param_values[k]) for k in params])
        full = np.hstack([pts, np.broadcast_to(vals, (len(pts), len(params)))])
        try:
            got = evaluate(es, cols, full)
        except (ArithmeticError, TypeError, ValueError, NameError):
            return out
        for i, v in enumerate(got):
            if np.iscomplexobj(v):
                continue
            try:  # a symbol with no value is left symbolic (an object array): no number
                arr = np.abs(np.asarray(v, dtype=float) * np.ones(len(pts)))
            except (TypeError, ValueError):
                continue
            if np.all(np.isfinite(arr)):
                out[i] = float(np.max(arr))
        return out

    def max_abs(self, expr: sp.Expr) -> float:
        """Max ``|expr|`` over the sample box."""
        return self.max_abs_many([expr])[0]

    def max_abs_many(self, exprs: Sequence[sp.Expr]) -> list[float]:
        """Max ``|e|`` over the sample box for each expression (one ``lambdify``)."""
        if not exprs:
            return []
        f = self.lam(list(exprs))
        pts = self.samples()
        out = []
        for v in f(*pts.T):
            arr = np.asarray(v, dtype=float) * np.ones(len(pts))
            out.append(float(np.max(np.abs(arr))))
        return out
