"""``J`` and ``R`` of a bond graph at one rational parameter point, modulo a prime.

The same junction structure as :func:`bondpbc.ph.to_ph` (validation, causality, the
bond-variable definitions of :class:`bondpbc.ph._forms.Builder`), with every law
replaced by its value at the point and the definitions evaluated in integers modulo a
prime instead of sympy: no ``sp.cancel``, no symbolic algebra past the laws' values.
What an exact rank test at random points needs (``bondpbc.search.linear_test``), at a
fraction of the cost of the symbolic derivation.  Internal module.

The result is exact: ``J`` and ``R`` are those of ``to_ph`` evaluated at the point and
reduced modulo the prime, whenever :func:`jr_mod` returns a value.  It returns ``None``
where it cannot vouch for that: a law that is not a number at the point (a law of the
states), a denominator divisible by the prime, or an algebraic loop whose equation is
singular at the point (possibly only there); the caller then takes the symbolic route.

Examples
--------
>>> import sympy as sp
>>> from bondpbc.bondgraph import load_model
>>> from bondpbc.symbols import sym
>>> g = load_model("mass_spring")
>>> at = {sym("m"): sp.Rational(3, 2), sym("K"): sp.Integer(5)}
>>> r = jr_mod(g, at, 101)
>>> r.states, r.J, r.R
(('p', 'q'), ((0, 100), (1, 0)), ((0, 0), (0, 0)))
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import sympy as sp

from bondpbc.bondgraph._fields import field_matrices
from bondpbc.bondgraph.causality import Causality, scap
from bondpbc.bondgraph.graph import STORAGE_FIELDS, TWO_PORTS, BondGraph
from bondpbc.bondgraph.validate import GraphIndex, check_topology, law_expressions
from bondpbc.errors import BondPBCError
from bondpbc.ph._forms import Builder, Dep
from bondpbc.symbols import sym

__all__ = ["PointJR", "PointStructure", "jr_mod", "point_structure"]

ModForm = dict[tuple[str, int], int]
ModDefs = list[list[tuple[int, Dep]] | None]


@dataclass(frozen=True)
class PointJR:
    """``J``, ``R`` of a bond graph at one parameter point, entries modulo ``prime``.

    Attributes
    ----------
    states
        State names in ``to_ph``'s order (storages in element order).
    J, R
        Row-major integer matrices in ``[0, prime)``, ``to_ph``'s ``J`` and ``R`` at the
        point reduced modulo ``prime``.
    prime
        The modulus.

    Examples
    --------
    >>> PointJR(("x",), ((0,),), ((3,),), 7).R[0][0]
    3
    """

    states: tuple[str, ...]
    J: tuple[tuple[int, ...], ...]
    R: tuple[tuple[int, ...], ...]
    prime: int


class _Undecided(Exception):
    """The point route cannot vouch for the result (the caller goes symbolic)."""


def _num(c: object, p: int) -> int:
    """An int or a sympy rational, modulo ``p``."""
    if type(c) is int:
        return c % p
    if isinstance(c, sp.Rational):
        q = int(c.q)
        if q % p == 0:
            raise _Undecided
        return int(c.p) * pow(q, -1, p) % p
    raise _Undecided  # a symbol left (a law of the states): not a number at the point


@dataclass(frozen=True)
class PointStructure:
    """A bond graph's junction structure, ready to be evaluated at parameter points.

    Validation and causality are done once (:func:`point_structure`); :meth:`jr` then
    evaluates ``J``, ``R`` at each point.

    Attributes
    ----------
    graph
        The bond graph.
    states
        State names in ``to_ph``'s order (storages in element order).
    symbols
        The parameter symbols the resistances, moduli and R-fields use: a point must
        give each a value.

    Examples
    --------
    >>> from bondpbc.bondgraph import load_model
    >>> sorted(map(str, point_structure(load_model("quarter_car")).symbols))
    ['b']
    """

    graph: BondGraph
    states: tuple[str, ...]
    symbols: frozenset[sp.Symbol]
    _idx: GraphIndex = field(repr=False, compare=False)
    _laws: dict[str, sp.Expr] = field(repr=False, compare=False)
    _fields: dict[str, sp.Matrix] = field(repr=False, compare=False)
    _causality: Causality = field(repr=False, compare=False)

    def jr(self, at: Mapping[sp.Symbol, sp.Rational], prime: int) -> PointJR | None:
        """``to_ph(graph)``'s ``J``, ``R`` at the parameter point ``at``, modulo ``prime``.

        ``at`` maps parameter symbols (at least :attr:`symbols`) to rationals; ``prime``
        exceeds every denominator of the point (e.g. ``2**61 - 1``).  ``None`` where the
        evaluation cannot vouch for ``to_ph``'s values (see the module docstring).

        Examples
        --------
        >>> import sympy as sp
        >>> from bondpbc.bondgraph.graph import BondGraph, Element, Bond
        >>> from bondpbc.symbols import sym
        >>> bg = BondGraph("dm", (Element("j", "1"),
        ...     Element("mass", "I", law="mass", value="m", state="p"),
        ...     Element("damper", "R", law="resistance", value="b")),
        ...     (Bond("j", "mass"), Bond("damper", "j")), params={"m": 2.0, "b": 0.5})
        >>> point_structure(bg).jr({sym("b"): sp.Rational(1, 3)}, 7).R
        ((5,),)
        """
        graph = self.graph
        used = _used(graph)
        at_laws = {k: (v.xreplace(at) if k in used else v) for k, v in self._laws.items()}
        at_fields = {k: sp.Matrix(v).xreplace(at) for k, v in self._fields.items()}
        try:
            bld = Builder(graph, self._idx, at_laws, self._causality, at_fields)
        except BondPBCError:  # e.g. a modulus zero at this point only: let to_ph decide
            return None
        try:
            defs = [
                None if d is None else [(_num(c, prime), dep) for c, dep in d] for d in bld.defs
            ]
            xdot = _xdot(defs, bld.xdot, prime)
        except _Undecided:
            return None
        if xdot is None:
            return None
        n = bld.n
        M = [[0] * n for _ in range(n)]
        for i, f in enumerate(xdot):
            for (what, j), v in f.items():
                if what == "x":
                    M[i][j] = v
        half = (prime + 1) // 2  # 1/2 modulo an odd prime
        J = tuple(tuple((M[i][j] - M[j][i]) * half % prime for j in range(n)) for i in range(n))
        R = tuple(tuple(-(M[i][j] + M[j][i]) * half % prime for j in range(n)) for i in range(n))
        return PointJR(self.states, J, R, prime)


def _used(graph: BondGraph) -> set[str]:
    """The elements whose laws enter the junction structure (resistors, two-ports)."""
    return {el.name for el in graph.elements if el.kind in ("R", "RF", *TWO_PORTS)}


def point_structure(graph: BondGraph) -> PointStructure:
    """``graph`` validated and its causality assigned (as by ``to_ph``), ready for points.

    Raises
    ------
    GraphError, ParameterError, CausalityError
        What ``to_ph`` raises for the graph's structure.

    Examples
    --------
    >>> from bondpbc.bondgraph import load_model
    >>> point_structure(load_model("mass_spring")).symbols
    frozenset()
    """
    idx = GraphIndex(graph)
    check_topology(graph, idx)
    laws = law_expressions(graph, idx)
    fields = field_matrices(graph, idx)
    causality = scap(graph, idx)
    used = _used(graph)
    syms: set[sp.Symbol] = set()
    for k, v in laws.items():
        if k in used:
            syms |= v.free_symbols  # type: ignore[arg-type]
    for v in fields.values():
        syms |= v.free_symbols  # type: ignore[arg-type]
    storages = [el for el in graph.elements if el.kind in ("C", "I", *STORAGE_FIELDS)]
    states = tuple(x for el in storages for x in el.state_names)
    xs = {sym(x) for x in states}
    return PointStructure(graph, states, frozenset(syms - xs), idx, laws, fields, causality)


def jr_mod(graph: BondGraph, at: Mapping[sp.Symbol, sp.Rational], prime: int) -> PointJR | None:
    """``to_ph(graph)``'s ``J``, ``R`` at the point ``at``, modulo ``prime`` (one point).

    ``point_structure(graph).jr(at, prime)``; see :meth:`PointStructure.jr`.

    Examples
    --------
    >>> import sympy as sp
    >>> from bondpbc.bondgraph import load_model
    >>> from bondpbc.symbols import sym
    >>> jr_mod(load_model("quarter_car"), {sym("b"): sp.Integer(3)}, 11).R[0]
    (3, 8, 0, 0)
    """
    return point_structure(graph).jr(at, prime)


def _xdot(defs: ModDefs, xdot: list[tuple[object, int]], p: int) -> list[ModForm] | None:
    """The forms of ``x'`` (base keys -> residues), algebraic loops torn and solved."""
    forms, eqs = _evaluate(defs, [node for _, node in xdot], p)
    sol = _solve_tears(eqs, p) if eqs else {}
    if sol is None:
        return None
    out = []
    for c, node in xdot:
        f = forms[node]
        assert f is not None
        if sol:
            acc: ModForm = {}
            for k, v in f.items():
                if k[0] == "z":
                    for k2, v2 in sol[k[1]].items():
                        acc[k2] = (acc.get(k2, 0) + v * v2) % p
                else:
                    acc[k] = (acc.get(k, 0) + v) % p
            f = acc
        cc = _num(c, p)
        out.append({k: cc * v % p for k, v in f.items() if cc * v % p})
    return out


def _evaluate(
    defs: ModDefs, roots: list[int], p: int
) -> tuple[list[ModForm | None], list[tuple[int, ModForm]]]:
    """Forms of every needed node (the traversal of ``Builder.evaluate``, in residues)."""
    state = [0] * len(defs)  # 0 new, 1 on the stack, 2 done
    forms: list[ModForm | None] = [None] * len(defs)
    tear: dict[int, int] = {}  # node -> tearing unknown index
    for root in roots:
        if state[root]:
            continue
        stack: list[list[int]] = [[root, 0]]
        state[root] = 1
        while stack:
            top = stack[-1]
            node, i = top
            d = defs[node]
            assert d is not None, f"internal: variable {node} has no definition"
            pushed = False
            while i < len(d):
                dep = d[i][1]
                if type(dep) is int:
                    if state[dep] == 0:
                        top[1] = i + 1
                        state[dep] = 1
                        stack.append([dep, 0])
                        pushed = True
                        break
                    if state[dep] == 1 and dep not in tear:
                        tear[dep] = len(tear)
                i += 1
            if pushed:
                continue
            acc: ModForm = {}
            for c, dep in d:
                if isinstance(dep, tuple):
                    acc[dep] = (acc.get(dep, 0) + c) % p
                    continue
                got = forms[dep] if state[dep] == 2 else {("z", tear[dep]): 1}
                assert got is not None
                for k, v in got.items():
                    acc[k] = (acc.get(k, 0) + c * v) % p
            forms[node] = {k: v for k, v in acc.items() if v}
            state[node] = 2
            stack.pop()
    eqs = [(t, forms[node]) for node, t in sorted(tear.items(), key=lambda kv: kv[1])]
    return forms, eqs  # type: ignore[return-value]


def _solve_tears(eqs: list[tuple[int, ModForm]], p: int) -> dict[int, ModForm] | None:
    """``z_t = F_t(x, u, z)`` solved modulo ``p`` (``None``: singular at this point)."""
    T = len(eqs)
    keys = sorted({k for _, f in eqs for k in f if k[0] != "z"})
    col = {k: T + j for j, k in enumerate(keys)}
    rows = [[0] * (T + len(keys)) for _ in range(T)]
    for t, f in eqs:
        rows[t][t] = 1
        for k, v in f.items():
            if k[0] == "z":
                rows[t][k[1]] = (rows[t][k[1]] - v) % p
            else:
                rows[t][col[k]] = (rows[t][col[k]] + v) % p
    for c in range(T):  # Gauss-Jordan on [I - A | B]
        piv = next((r for r in range(c, T) if rows[r][c]), None)
        if piv is None:
            return None
        rows[c], rows[piv] = rows[piv], rows[c]
        inv = pow(rows[c][c], -1, p)
        rows[c] = [x * inv % p for x in rows[c]]
        for r in range(T):
            if r != c and rows[r][c]:
                fac = rows[r][c]
                rows[r] = [(x - fac * y) % p for x, y in zip(rows[r], rows[c], strict=True)]
    return {t: {k: rows[t][col[k]] for k in keys if rows[t][col[k]]} for t in range(T)}
