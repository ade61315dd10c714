"""The matching PDE rows and the particular solution of their non-homogeneous part.

Every row of ``g_perp ([Ja - Ra] dH + [Jd - Rd] dHa) = 0`` (thesis (2.27)) is kept: the
homogeneous part ``K dHa`` with ``K = g_perp (Jd - Rd)`` and the forcing
``r = g_perp (Ja - Ra) dH``.  With ``Ha = Phi(xi(x)) + Hp(x)``, the invariants solve
``K dxi = 0`` (:mod:`bondpbc.designs.invariants`) and the particular part solves
``K dHp = -r``.  For constant ``K`` and ``r`` affine in ``x`` (linear plants) the ansatz
``Hp = x^T S x / 2 + s^T x`` (``S`` symmetric) turns this into linear equations.

Examples
--------
>>> import sympy as sp
>>> from bondpbc.symbols import sym
>>> from bondpbc.designs.matching import particular_solution
>>> x, y = sym("x"), sym("y")
>>> particular_solution(sp.Matrix([[1, 0]]), sp.Matrix([x]), (x, y))
-x**2/2
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from itertools import combinations_with_replacement

import sympy as sp

from bondpbc.errors import DesignError
from bondpbc.expr import as_sympy, refuse_text


def gradient(expr: sp.Expr, states: Sequence[sp.Symbol]) -> sp.Matrix:
    """Column gradient of ``expr``.

    Examples
    --------
    >>> from bondpbc.symbols import sym
    >>> gradient(sym("x") ** 2, (sym("x"),))
    Matrix([[2*x]])
    """
    e, xs = as_sympy(expr), tuple(states)
    hit = _GRADIENTS.get((e, xs))
    if hit is None:  # a design asks for dH, dHa, dxi in several steps: derived once
        if len(_GRADIENTS) >= 512:
            _GRADIENTS.clear()
        hit = _GRADIENTS[(e, xs)] = sp.ImmutableMatrix([sp.diff(e, x) for x in xs])
    return sp.Matrix(hit)


#: (expression, states) -> its gradient (bounded, cleared when full)
_GRADIENTS: dict[tuple[sp.Expr, tuple[sp.Symbol, ...]], sp.ImmutableMatrix] = {}
#: (expression, states) -> its Hessian (bounded, cleared when full)
_HESSIANS: dict[tuple[sp.Expr, tuple[sp.Symbol, ...]], sp.ImmutableMatrix] = {}


def hessian(expr: sp.Expr, states: Sequence[sp.Symbol]) -> sp.Matrix:
    """The Hessian of ``expr``: ``sympy.hessian``'s entries (``d/dx_j`` of the ``i``-th
    entry of :func:`gradient` for ``i <= j``, mirrored), the gradient and the result
    derived once per process.

    Examples
    --------
    >>> from bondpbc.symbols import sym
    >>> x, y = sym("x"), sym("y")
    >>> hessian(x**2 * y, (x, y))
    Matrix([
    [2*y, 2*x],
    [2*x,   0]])
    """
    e, xs = as_sympy(expr), tuple(states)
    if not xs:
        return sp.hessian(e, xs)  # its error for no variables
    hit = _HESSIANS.get((e, xs))
    if hit is None:
        d = gradient(e, xs)
        out = sp.zeros(len(xs), len(xs))
        for i in range(len(xs)):
            for j in range(i, len(xs)):
                out[i, j] = out[j, i] = d[i].diff(xs[j])
        if len(_HESSIANS) >= 256:
            _HESSIANS.clear()
        hit = _HESSIANS[(e, xs)] = sp.ImmutableMatrix(out)
    return sp.Matrix(hit)


def matching_rows(
    g_perp: sp.MatrixBase,
    Ja: sp.MatrixBase,
    Ra: sp.MatrixBase,
    Jd: sp.MatrixBase,
    Rd: sp.MatrixBase,
    dH: sp.MatrixBase,
    dHa: sp.MatrixBase,
) -> sp.Matrix:
    """The left-hand sides of all matching rows (zero when matched).

    Examples
    --------
    >>> import sympy as sp
    >>> Z = sp.zeros(2, 2)
    >>> matching_rows(sp.Matrix([[0, 1]]), Z, Z, sp.Matrix([[0, -1], [1, 0]]), Z,
    ...               sp.Matrix([1, 1]), sp.Matrix([1, 0]))
    Matrix([[1]])
    """
    refuse_text(g_perp, Ja, Ra, Jd, Rd, dH, dHa, what="a matching-row matrix")
    return sp.Matrix(g_perp) * ((Ja - Ra) * dH + (Jd - Rd) * dHa)


#: the node types whose ``subs`` only rebuilds (``_eval_subs`` makes no replacement of
#: its own for a symbol that is not there)
_PLAIN = (sp.Add, sp.Mul, sp.Pow, sp.Symbol, sp.Number)


def _zeroed(v: sp.Expr, free: Mapping[sp.Symbol, sp.Expr]) -> sp.Expr:
    """``v.subs(free)``; ``v`` itself when no key occurs in it and it is built of plain
    arithmetic only (then every substitution leaves it as it is: a linear solution that
    leaves no unknown free, the usual case, skips one walk per unknown)."""
    for node in sp.preorder_traversal(v):
        if node in free or not isinstance(node, _PLAIN):
            return v.subs(free)
    return v


def _is_affine(vec: sp.MatrixBase, states: Sequence[sp.Symbol]) -> bool:
    for e in vec:
        e = sp.expand(e)
        if e == 0:
            continue
        try:
            if sp.Poly(e, *states).total_degree() > 1:
                return False
        except sp.PolynomialError:
            return False
    return True


def particular_solution(K: sp.MatrixBase, r: sp.MatrixBase, states: Sequence[sp.Symbol]) -> sp.Expr:
    """A quadratic ``Hp`` with ``K dHp = -r`` (constant ``K``, affine ``r``).

    Parameters
    ----------
    K
        ``g_perp (Jd - Rd)``, constant in the states.
    r
        ``g_perp (Ja - Ra) dH``, affine in the states.
    states
        The state symbols.

    Returns
    -------
    sympy.Expr
        ``Hp`` (free unknowns set to zero); ``0`` when ``r = 0``.

    Raises
    ------
    DesignError
        When no quadratic ``Hp`` exists: names the incompatible rows and why.

    Examples
    --------
    >>> import sympy as sp
    >>> from bondpbc.symbols import sym
    >>> x, y = sym("x"), sym("y")
    >>> particular_solution(sp.Matrix([[1, 0], [1, 0]]), sp.Matrix([x, 2 * x]), (x, y))
    Traceback (most recent call last):
    ...
    bondpbc.errors.DesignError: the matching rows are incompatible: rows 1 and 2 each have a \
quadratic particular solution but not together (forcing g_perp (Ja - Ra) dH = x in row 1, 2*x \
in row 2; K rows [1, 0] and [1, 0]); choose Jd/Rd so that g_perp (Ja - Ra) dH lies in the \
range of g_perp (Jd - Rd) d(quadratic)
    """
    K, r = sp.Matrix(as_sympy(K, "K")), sp.Matrix(as_sympy(r, "r"))
    sset = set(states)
    if all(sp.expand(e) == 0 for e in r):
        return sp.Integer(0)
    if set().union(*[e.free_symbols for e in K]) & sset:
        raise DesignError(
            "the matching PDE has state-dependent coefficients g_perp (Jd - Rd) and a "
            "non-zero forcing g_perp (Ja - Ra) dH: no particular solution is attempted; "
            "state invariants and an added energy, or choose Ja = Ra = 0"
        )
    if not _is_affine(r, states):
        raise DesignError(
            "the forcing g_perp (Ja - Ra) dH is not affine in the states (nonlinear plant): "
            "the quadratic ansatz does not apply; state the invariants and Ha"
        )
    n = len(states)
    pairs = list(combinations_with_replacement(range(n), 2))
    S = {pq: sp.Dummy(f"S{pq[0]}{pq[1]}") for pq in pairs}
    lin = [sp.Dummy(f"s{i}") for i in range(n)]
    x = sp.Matrix(states)
    Smat = sp.Matrix(n, n, lambda i, j: S[(min(i, j), max(i, j))])
    dHp = Smat * x + sp.Matrix(lin)
    unknowns = [*S.values(), *lin]

    def equations(rows: Sequence[int]) -> list[sp.Expr]:
        eqs: list[sp.Expr] = []
        for i in rows:
            e = sp.expand((K[i, :] * dHp)[0] + r[i])
            poly = sp.Poly(e, *states)
            eqs.extend(poly.coeffs())
        return eqs

    def solve(rows: Sequence[int]) -> dict[sp.Symbol, sp.Expr] | None:
        sol = sp.linsolve(equations(rows), unknowns)
        if not sol:
            return None
        return dict(zip(unknowns, next(iter(sol)), strict=True))

    sol = solve(range(K.rows))
    if sol is None:
        alone = [i for i in range(K.rows) if solve([i]) is None]
        if alone:
            rows = ", ".join(str(i + 1) for i in alone)
            raise DesignError(
                f"matching row(s) {rows} have no quadratic particular solution: "
                + "; ".join(
                    f"row {i + 1} asks K_{i + 1} dHp = -({sp.expand(r[i])}) with "
                    f"K_{i + 1} = {list(K[i, :])}"
                    for i in alone
                )
                + "; choose Jd/Rd so that this forcing can be absorbed"
            )
        for j in range(1, K.rows):
            if solve(range(j + 1)) is None:
                for i in range(j):
                    if solve([i, j]) is None:
                        raise DesignError(
                            f"the matching rows are incompatible: rows {i + 1} and {j + 1} "
                            "each have a quadratic particular solution but not together "
                            f"(forcing g_perp (Ja - Ra) dH = {sp.expand(r[i])} in row {i + 1}, "
                            f"{sp.expand(r[j])} in row {j + 1}; K rows {list(K[i, :])} and "
                            f"{list(K[j, :])}); choose Jd/Rd so that g_perp (Ja - Ra) dH lies "
                            "in the range of g_perp (Jd - Rd) d(quadratic)"
                        )
                raise DesignError(
                    f"the matching rows 1..{j + 1} are jointly incompatible (each pair is "
                    "solvable): no quadratic particular solution; change Jd/Rd"
                )
        raise DesignError("no quadratic particular solution of the matching rows")
    free = {u: 0 for u in unknowns}
    values = {u: _zeroed(as_sympy(v, "a solution"), free) for u, v in sol.items()}
    Hp = (x.T * Smat * x)[0] / 2 + (sp.Matrix(lin).T * x)[0]
    return sp.expand(Hp.subs(values))
