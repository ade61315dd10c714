"""Exact test that matching has no solution for any parameter values (linear plants).

For a linear plant (constant ``J``, ``R``, ``g``; quadratic ``H``), matching
``g_perp (Jd - Rd) dHa = g_perp (Ja - Ra) dH`` has a solution iff it has a quadratic one
(the Hessian of a solution is constant), i.e. iff a linear system in the entries of a
symmetric ``S`` and a vector ``c`` is consistent.  :func:`linear_matching_obstruction`
decides that consistency from the ranks of the system with and without its right-hand
side, computed exactly (integers modulo a 61-bit prime) at random rational parameter
points: the generic ranks with probability 1 (Schwartz-Zippel).

:func:`edits_obstruction` gives the same verdict for an edited bond graph without its
symbolic ``to_ph``: the test needs ``Jd``, ``Rd`` only at the random points, so they are
derived there (``bondpbc.ph._at_point``: the same junction structure, every law at its
rational value, evaluated in residues modulo the prime); the symbolic route decides
only where that cannot vouch for ``to_ph``'s values (a law of the states, a pole or a
singular algebraic loop at every point tried).

Examples
--------
>>> from bondpbc.bondgraph import load_model
>>> from bondpbc.ph import to_ph
>>> ph = to_ph(load_model("quarter_car"))
>>> linear_matching_obstruction(ph, ph.J, sp.zeros(4, 4)) is None
False
"""

from __future__ import annotations

import random
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import sympy as sp

from bondpbc.bondgraph.graph import BondGraph
from bondpbc.errors import BondPBCError
from bondpbc.expr import as_sympy
from bondpbc.ph.system import PHSystem

__all__ = ["POINTS", "PRIME", "edits_obstruction", "linear_matching_obstruction"]

#: random parameter points at which the test decides (exact ranks at each)
POINTS = 2
Frac = list[list[int]]
#: the prime of the exact rank computations (Schwartz-Zippel: random points, mod p)
PRIME = 2**61 - 1
#: id(plant) -> (plant, its data for the linear test or None): plant-level work once
_PLANTS: dict[int, tuple[PHSystem, tuple[sp.Matrix, ...] | None]] = {}


def _is_linear_plant(plant: PHSystem) -> bool:
    xs = set(plant.states)
    if plant.has_feedthrough or plant.indices("source"):
        return False
    for M in (plant.J, plant.R, plant.g):
        if any(e.free_symbols & xs for e in M):
            return False
    try:
        return bool(sp.Poly(plant.H, *plant.states).total_degree() <= 2)
    except sp.PolynomialError:
        return False


def _plant_data(plant: PHSystem) -> tuple[sp.Matrix, ...] | None:
    """``(g_perp, J, R, Q, h0)`` of a linear plant (``dH = Q x + h0``), else ``None``."""
    got = _PLANTS.get(id(plant))
    if got is not None and got[0] is plant:
        return got[1]
    from bondpbc.designs.annihilator import control_columns, left_annihilator

    data: tuple[sp.Matrix, ...] | None = None
    if _is_linear_plant(plant):
        xs = list(plant.states)
        try:
            g_perp = left_annihilator(control_columns(plant))
        except BondPBCError:
            g_perp = None
        if g_perp is not None:
            Q = sp.hessian(plant.H, xs)
            h0 = sp.Matrix([sp.diff(plant.H, x) for x in xs]).subs(dict.fromkeys(xs, 0))
            data = (g_perp, sp.Matrix(plant.J), sp.Matrix(plant.R), Q, h0)
    if len(_PLANTS) > 64:
        _PLANTS.clear()
    _PLANTS[id(plant)] = (plant, data)
    return data


def _modp(m: sp.Matrix, at: Mapping[sp.Symbol, sp.Rational]) -> Frac | None:
    """``m`` at the rational point ``at``, entries reduced modulo the prime ``PRIME``."""
    v = m.xreplace(at)
    out: Frac = []
    for i in range(v.rows):
        row = []
        for j in range(v.cols):
            e = v[i, j]
            if not e.is_Rational or int(e.q) % PRIME == 0:
                return None
            row.append(int(e.p) * pow(int(e.q), -1, PRIME) % PRIME)
        out.append(row)
    return out


def _mul(a: Frac, b: Frac) -> Frac:
    cols = list(zip(*b, strict=True))
    return [[sum(x * y for x, y in zip(r, c, strict=True)) % PRIME for c in cols] for r in a]


def _sub(a: Frac, b: Frac) -> Frac:
    return [[(x - y) % PRIME for x, y in zip(r, s, strict=True)] for r, s in zip(a, b, strict=True)]


def _rank(rows: Frac) -> int:
    """Exact rank over the integers modulo ``PRIME`` (Gaussian elimination)."""
    return _ranks(rows, None)[0]


def _ranks(rows: Frac, rhs: list[int] | None) -> tuple[int, int]:
    """Exact ranks of ``rows`` and of ``[rows | rhs]`` modulo ``PRIME``, one elimination.

    Pivots are taken in the columns of ``rows`` only; the augmented rank is one more
    where a row left without a pivot has a nonzero right-hand side.
    """
    m = (
        [list(r) for r in rows]
        if rhs is None
        else [[*r, b] for r, b in zip(rows, rhs, strict=True)]
    )
    rank, cols = 0, len(rows[0]) if rows else 0
    for c in range(cols):
        piv = next((i for i in range(rank, len(m)) if m[i][c]), None)
        if piv is None:
            continue
        m[rank], m[piv] = m[piv], m[rank]
        p = m[rank]
        inv = pow(p[c], -1, PRIME)
        tail = p[c:]  # columns before c are zero in both rows (eliminated before)
        for i in range(rank + 1, len(m)):
            if m[i][c]:
                f = m[i][c] * inv % PRIME
                mi = m[i]
                mi[c:] = [(x - f * y) % PRIME for x, y in zip(mi[c:], tail, strict=True)]
        rank += 1
    if rhs is None:
        return rank, rank
    return rank, rank + int(any(m[i][cols] for i in range(rank, len(m))))


#: the verdict of a route that cannot decide (the caller takes the symbolic route)
_UNDECIDED = "undecided"
#: one point's residues: g_perp, J, R, Q, h0, Jd, Rd
Point = tuple[Frac, Frac, Frac, Frac, Frac, Frac, Frac]


def _decide(
    params: list[sp.Symbol],
    evaluate: Callable[[dict[sp.Symbol, sp.Rational]], Point | None],
    n: int,
    seed: int,
) -> str | None:
    """The rank test at ``POINTS`` random points drawn over ``params`` (``evaluate``: the
    matrices' residues at a point, ``None`` at a pole); ``_UNDECIDED`` if every point
    tried for one of them was a pole."""
    npairs = n * (n + 1) // 2
    where = _unknown_columns(n)
    rng = random.Random(seed)
    raised: list[tuple[int, int]] = []
    rows: Frac = []
    for _ in range(POINTS):
        for _attempt in range(5):  # values first, then exact rational arithmetic
            at = {p: sp.Rational(rng.randint(11, 997), rng.randint(11, 997)) for p in params}
            num = evaluate(at)
            if num is not None:
                break
        else:
            return _UNDECIDED  # a pole at every point tried, or non-rational entries
        gp, Jn, Rn, Qn, hn, Jdn, Rdn = num
        Kn = _mul(gp, _sub(Jdn, Rdn))
        # g_perp ((Jd - J) - (Rd - R)) = K - g_perp (J - R), exactly (residues)
        Fn = _sub(Kn, _plant_k(gp, Jn, Rn))
        Sn, cn = _mul(Fn, Qn), _mul(Fn, hn)
        rows, rhs = [], []
        for r in range(len(Kn)):  # K S = F Q: unknowns S[i, j], i <= j
            kr = Kn[r]
            for col in range(n):
                row = [0] * (npairs + n)
                for u, i in where[col]:
                    row[u] = kr[i]
                rows.append(row)
                rhs.append(Sn[r][col])
        for r in range(len(Kn)):  # K c = F h0
            rows.append([0] * npairs + list(Kn[r]))
            rhs.append(cn[r][0])
        rank, aug = _ranks(rows, rhs)
        if aug == rank:
            return None
        raised.append((rank, aug))
    rank, aug = raised[0]
    return (
        "the matching rows are incompatible for any parameter values: no Ha solves "
        "g_perp (Jd - Rd) dHa = g_perp (Ja - Ra) dH (linear plant: a solution exists iff a "
        f"quadratic one does; the {len(rows)} linear equations in the Hessian and gradient "
        f"of Ha have rank {rank}, {aug} with the forcing, exactly at {POINTS} random "
        "parameter points); choose other edits"
    )


def _unknown_columns(n: int) -> list[list[tuple[int, int]]]:
    """Per column ``col`` of ``K S``: ``(u, i)``, the unknown ``S[a, b]`` (``a <= b``,
    number ``u``) that row ``r`` multiplies by ``K[r, i]`` (each unknown once at most:
    ``(K S)[r, col] = sum_i K[r, i] S[i, col]`` with ``S`` symmetric)."""
    got = _COLUMNS.get(n)
    if got is None:
        pairs = [(i, j) for i in range(n) for j in range(i, n)]
        got = [
            [(u, i) for u, (i, j) in enumerate(pairs) if j == col]
            + [(u, j) for u, (i, j) in enumerate(pairs) if i == col and i != j]
            for col in range(n)
        ]
        _COLUMNS[n] = got
    return got


#: state count -> :func:`_unknown_columns`
_COLUMNS: dict[int, list[list[tuple[int, int]]]] = {}


def _plant_k(gp: Frac, J: Frac, R: Frac) -> Frac:
    """``g_perp (J - R)`` modulo the prime, once per point's plant residues (the same
    list objects for every edit set: :func:`_plant_at` caches them)."""
    got = _PLANT_K.get(id(gp))
    if got is not None and got[0] is gp and got[1] is J and got[2] is R:
        return got[3]
    k = _mul(gp, _sub(J, R))
    if len(_PLANT_K) > 256:
        _PLANT_K.clear()
    _PLANT_K[id(gp)] = (gp, J, R, k)
    return k


#: id(g_perp residues) -> (g_perp, J, R, g_perp (J - R)) residues
_PLANT_K: dict[int, tuple[Frac, Frac, Frac, Frac]] = {}


def _plant_at(
    plant: PHSystem, data: tuple[sp.Matrix, ...], at: Mapping[sp.Symbol, sp.Rational]
) -> list[Frac] | None:
    """The plant's data at ``at`` modulo ``PRIME`` (cached: every edit set of a plant
    draws the same points)."""
    syms = _DATA_SYMBOLS.get(id(plant))
    if syms is None or syms[0] is not plant:
        syms = (plant, sorted(set().union(*(m.free_symbols for m in data)), key=str))
        if len(_DATA_SYMBOLS) > 64:
            _DATA_SYMBOLS.clear()
        _DATA_SYMBOLS[id(plant)] = syms
    key = (id(plant), tuple(at.get(s) for s in syms[1]))
    got = _AT.get(key)
    if got is not None and got[0] is plant:
        return got[1]
    num = [_modp(m, at) for m in data]
    out = None if any(v is None for v in num) else [v for v in num if v is not None]
    if len(_AT) > 256:
        _AT.clear()
    _AT[key] = (plant, out)
    return out


#: id(plant) -> (plant, the symbols of its data for the linear test)
_DATA_SYMBOLS: dict[int, tuple[PHSystem, list[sp.Symbol]]] = {}
#: (id(plant), point) -> (plant, its data modulo PRIME at the point)
_AT: dict[tuple[int, tuple[Any, ...]], tuple[PHSystem, list[Frac] | None]] = {}


def linear_matching_obstruction(
    plant: PHSystem, Jd: sp.MatrixBase, Rd: sp.MatrixBase, seed: int = 0
) -> str | None:
    """Why matching has no solution for any parameter values, or ``None``.

    For a linear plant (constant ``J``, ``R``, ``g``, quadratic ``H``; no held sources,
    no feedthrough) and constant ``Jd``, ``Rd`` in the plant's state order: solutions
    ``Ha`` of ``K dHa = F dH`` (``K = g_perp (Jd - Rd)``, ``F = g_perp (Ja - Ra)``) exist
    iff ``K S = F Q`` has a symmetric solution ``S`` and ``K c = F h0`` a solution ``c``
    (``dH = Q x + h0``).  The ranks of that system with and without its right-hand side
    are computed exactly (integers modulo the prime ``PRIME``) at ``POINTS`` random
    positive rational parameter points; the structure is refused only if the right-hand
    side raises the rank at every point (a rank at a random point is the generic rank
    except on a set of probability about ``size / PRIME``, Schwartz-Zippel).  ``None``
    also when the test does not apply (the engine then decides).

    Examples
    --------
    >>> from bondpbc.ph import to_ph
    >>> from bondpbc.bondgraph import load_model
    >>> ph = to_ph(load_model("quarter_car"))
    >>> linear_matching_obstruction(ph, ph.J, ph.R) is None  # Jd = J, Rd = R: Ha = 0
    True
    """
    data = _plant_data(plant)
    if data is None:
        return None
    xs = set(plant.states)
    n = plant.n
    Jd, Rd = sp.Matrix(as_sympy(Jd, "Jd")), sp.Matrix(as_sympy(Rd, "Rd"))
    if Jd.shape != (n, n) or Rd.shape != (n, n):
        return None
    if any(e.free_symbols & xs for e in [*Jd, *Rd]):
        return None
    params = sorted(set().union(*(m.free_symbols for m in (*data, Jd, Rd))) - xs, key=str)

    def evaluate(at: dict[sp.Symbol, sp.Rational]) -> Point | None:
        base = _plant_at(plant, data, at)
        jd, rd = _modp(Jd, at), _modp(Rd, at)
        if base is None or jd is None or rd is None:
            return None
        gp, J, R, Q, h0 = base
        return gp, J, R, Q, h0, jd, rd

    verdict = _decide(params, evaluate, n, seed)
    return None if verdict == _UNDECIDED else verdict


def edits_obstruction(
    plant: PHSystem,
    graph: BondGraph,
    edits: Sequence[Any],
    params: Mapping[str, float] | None = None,
    seed: int = 0,
) -> str | None:
    """:func:`linear_matching_obstruction` of an edited bond graph, without symbolic ``to_ph``.

    The verdict of ``linear_matching_obstruction(plant, Jd, Rd)`` with ``Jd``, ``Rd`` the
    edited graph's (``bondpbc.designs.edits.edited_matrices``), but ``Jd``, ``Rd`` are
    derived *at each random point* (the edited graph's junction structure evaluated in
    residues modulo ``PRIME`` with every parameter at its rational value) instead of
    symbolically and then evaluated: exact all the same.  The rare structure the point
    route cannot vouch for (a law of the states, a pole or a singular algebraic loop at
    every point tried) is decided by the symbolic route.

    Parameters
    ----------
    plant
        ``to_ph`` of the unedited graph (with the same parameters).
    graph
        The unedited bond graph.
    edits
        :class:`~bondpbc.designs.edits.Couple` / :class:`~bondpbc.designs.edits.AddDamping`.
    params
        Values of the edits' new parameters (merged into ``graph``'s).
    seed
        The random points' seed.

    Returns
    -------
    str or None
        Why no ``Ha`` exists for any parameter values; ``None`` when one may exist or the
        test does not apply (an edit the graph refuses included: the engine then says why).

    Examples
    --------
    >>> from bondpbc.bondgraph import load_model
    >>> from bondpbc.designs.edits import AddDamping, Couple
    >>> from bondpbc.ph import to_ph
    >>> g = load_model("quarter_car")
    >>> edits_obstruction(to_ph(g), g, [AddDamping("1_s", "r1")], {"r1": 100.0})[:26]
    'the matching rows are inco'
    >>> edits_obstruction(to_ph(g), g, [Couple("1_rel", "0_s", "a1")], {"a1": 0.003}) is None
    True
    """
    from bondpbc.designs.edits import apply_edits, edited_matrices
    from bondpbc.ph._at_point import point_structure

    data = _plant_data(plant)
    if data is None:
        return None
    base = graph.with_params(**dict(params)) if params else graph
    try:
        ps = point_structure(apply_edits(base, edits, check=False))
    except BondPBCError:
        ps = None  # the symbolic route raises the same and says None
    if ps is not None and set(ps.states) == set(plant.state_names):
        names = ps.states
        perm = [names.index(x) for x in plant.state_names]
        xs = set(plant.states)
        syms = set().union(*(m.free_symbols for m in data), ps.symbols)
        params_ = sorted(syms - xs, key=str)

        def evaluate(at: dict[sp.Symbol, sp.Rational]) -> Point | None:
            got = _plant_at(plant, data, at)
            jr = ps.jr(at, PRIME)
            if got is None or jr is None:
                return None
            gp, J, R, Q, h0 = got
            Jd = [[jr.J[i][j] for j in perm] for i in perm]
            Rd = [[jr.R[i][j] for j in perm] for i in perm]
            return gp, J, R, Q, h0, Jd, Rd

        verdict = _decide(params_, evaluate, plant.n, seed)
        if verdict != _UNDECIDED:
            return verdict
    try:  # the symbolic route (to_ph of the edited graph)
        _, Jd, Rd = edited_matrices(base, edits, plant=plant)
    except BondPBCError:
        return None
    return linear_matching_obstruction(plant, Jd, Rd, seed)
