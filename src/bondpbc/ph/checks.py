"""Structure checks of a port-Hamiltonian system and its power balance.

``check_structure`` verifies ``J + J^T = 0`` and ``R = R^T`` symbolically,
``R >= 0`` symbolically where sympy can decide it (principal minors) and
otherwise numerically (at the parameter values, and on sample states when ``R``
depends on the state), and the power balance
``dH/dt = dH^T x' = -dH^T R dH + u^T y`` as an exact identity.

Examples
--------
>>> from bondpbc.bondgraph import load_model
>>> from bondpbc.ph import to_ph
>>> from bondpbc.ph.checks import check_structure
>>> report = check_structure(to_ph(load_model("quarter_car")))
>>> report.holds, [c.name for c in report.checks]
(True, ['J skew', 'R symmetric', 'R positive semidefinite', 'power balance'])
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp

from bondpbc.ph.system import PHSystem

__all__ = [
    "Check",
    "StructureReport",
    "check_structure",
    "dissipation_matrix",
    "gradient",
    "power_balance",
    "vector_field",
]

_EXACT_MINORS_UP_TO = 6  # principal minors are tried symbolically up to this size


@dataclass(frozen=True)
class Check:
    """One named check: whether it ``holds`` and how that was established (``detail``).

    Examples
    --------
    >>> Check("J skew", True, "J + J^T = 0 symbolically").holds
    True
    """

    name: str
    holds: bool
    detail: str = ""
    data: Any = None

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready ``{name, holds, detail}`` (plus ``data`` when present).

        Examples
        --------
        >>> Check("J skew", True).as_dict()
        {'name': 'J skew', 'holds': True, 'detail': ''}
        """
        out: dict[str, Any] = {"name": self.name, "holds": bool(self.holds), "detail": self.detail}
        if self.data is not None:
            out["data"] = self.data
        return out


@dataclass(frozen=True)
class StructureReport:
    """The result of :func:`check_structure`: a tuple of :class:`Check`.

    Examples
    --------
    >>> r = StructureReport((Check("a", True, ""), Check("b", False, "why")))
    >>> r.holds, [c.name for c in r.failed()], r["b"].detail
    (False, ['b'], 'why')
    """

    checks: tuple[Check, ...]

    @property
    def holds(self) -> bool:
        """Whether every check holds."""
        return all(c.holds for c in self.checks)

    def failed(self) -> tuple[Check, ...]:
        """The checks that do not hold."""
        return tuple(c for c in self.checks if not c.holds)

    def check(self, name: str) -> Check:
        """The check called ``name`` (KeyError if absent)."""
        for c in self.checks:
            if c.name == name:
                return c
        raise KeyError(name)

    def __getitem__(self, name: str) -> Check:
        return self.check(name)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready ``{holds, checks: [...]}``."""
        return {"holds": self.holds, "checks": [c.as_dict() for c in self.checks]}


def _diff(term: sp.Expr, x: sp.Symbol) -> sp.Expr:
    """``d term / dx``, with a fast path for ``c * x**n`` (sympy's diff is slow there)."""
    c, rest = term.as_independent(x, as_Add=False)
    if rest == x:
        return c
    if rest.is_Pow and rest.base == x and rest.exp.is_Integer:
        n = rest.exp
        return c * n * x ** (n - 1)
    return term.diff(x)


def gradient(system: PHSystem) -> sp.ImmutableMatrix:
    """``dH/dx``, term by term (O(size of H), unlike one ``diff`` per state of all of H).

    Examples
    --------
    >>> import sympy as sp
    >>> from bondpbc.symbols import sym
    >>> p, q = sym("p"), sym("q")
    >>> s = PHSystem((p, q), p**2 / 2 + q**4, sp.zeros(2, 2), sp.zeros(2, 2), sp.zeros(2, 0), ())
    >>> gradient(s).T
    Matrix([[p, 4*q**3]])
    """
    pos = {x: i for i, x in enumerate(system.states)}
    parts: list[list[sp.Expr]] = [[] for _ in pos]
    H = system.H
    names = set(pos)
    for term in H.args if isinstance(H, sp.Add) else (H,):
        for x in term.free_symbols & names:
            parts[pos[x]].append(_diff(term, x))  # type: ignore[arg-type, index]
    return sp.ImmutableMatrix([sp.Add(*p) for p in parts])


def _nonzeros(mat: sp.MatrixBase) -> dict[tuple[int, int], sp.Expr]:
    if isinstance(mat, sp.matrices.sparse.SparseRepMatrix):
        return {k: v for k, v in mat.todok().items() if v != 0}
    return {(i, j): mat[i, j] for i in range(mat.rows) for j in range(mat.cols) if mat[i, j] != 0}


def _symmetry(mat: sp.MatrixBase, sign: int, name: str, what: str) -> Check:
    nz = _nonzeros(mat)
    bad = []
    for (i, j), v in nz.items():
        if j < i and (j, i) in nz:
            continue
        other = nz.get((j, i), sp.S.Zero)
        if i == j and sign < 0:
            continue
        d = v + sign * other
        # expand first: it decides most entries at a fraction of simplify's cost, and an
        # entry it leaves is still given to simplify (the verdict is simplify's)
        if d != 0 and sp.expand(d) != 0 and sp.simplify(d) != 0:
            bad.append((i, j))
    if not bad:
        return Check(name, True, f"{what} symbolically")
    shown = ", ".join(f"({i},{j})" for i, j in bad[:5])
    return Check(name, False, f"{what} fails at entries {shown}")


def dissipation_matrix(system: PHSystem) -> sp.ImmutableMatrix:
    """The combined dissipation matrix ``[[R, P], [P^T, S]]`` of the input-output form.

    Passivity of ``x' = (J - R) dH + (g - P) u``, ``y = (g + P)^T dH + (S + N) u``
    asks this matrix to be positive semidefinite; without feedthrough it is ``R``
    padded with zeros.

    Examples
    --------
    >>> import sympy as sp
    >>> from bondpbc.symbols import sym
    >>> x, u, r = sym("x"), sym("u"), sym("r")
    >>> s = PHSystem((x,), x**2 / 2, sp.zeros(1, 1), sp.Matrix([[1 / r]]), sp.zeros(1, 1),
    ...     (u,), {"r": 2.0}, P=sp.Matrix([[-1 / r]]), S=sp.Matrix([[1 / r]]))
    >>> dissipation_matrix(s)
    Matrix([
    [ 1/r, -1/r],
    [-1/r,  1/r]])
    """
    P, S = system.P, system.S
    assert P is not None and S is not None
    top = system.R.row_join(P)
    return sp.ImmutableMatrix(top.col_join(P.T.row_join(S)))


def _psd(system: PHSystem, samples: int, box: float, seed: int) -> Check:
    if system.has_feedthrough:
        return _psd_of(system, dissipation_matrix(system), "[[R, P], [P^T, S]]", samples, box, seed)
    return _psd_of(system, system.R, "R", samples, box, seed)


def _psd_of(
    system: PHSystem, R: sp.MatrixBase, what: str, samples: int, box: float, seed: int
) -> Check:
    name = f"{what} positive semidefinite"
    nz = _nonzeros(R)
    if not nz:
        return Check(name, True, f"{what} = 0")
    idx = sorted({i for i, _ in nz} | {j for _, j in nz})
    params = system.param_symbols
    states = set(system.states)
    if len(idx) <= _EXACT_MINORS_UP_TO:
        sub = sp.Matrix(len(idx), len(idx), lambda a, b: R[idx[a], idx[b]])
        ok = True
        for k in range(1, len(idx) + 1):
            for rows in itertools.combinations(range(len(idx)), k):
                minor = sp.simplify(sub.extract(list(rows), list(rows)).det().subs(params))
                if minor.is_nonnegative is not True:
                    ok = False
                    break
            if not ok:
                break
        if ok:
            return Check(
                name,
                True,
                f"every principal minor of the nonzero {len(idx)}x{len(idx)} block of {what} is "
                f"non-negative (symbolically, parameters substituted)",
            )
    pos = {i: a for a, i in enumerate(idx)}
    entries = {(pos[i], pos[j]): v.subs(params) for (i, j), v in nz.items()}
    free = sorted({s.name for v in entries.values() for s in v.free_symbols if s not in states})
    if free:
        return Check(name, False, f"{what} depends on {free}, which have no values")
    syms = sorted({s for v in entries.values() for s in v.free_symbols}, key=str)
    keys = list(entries)
    fn = sp.lambdify(syms, [entries[k] for k in keys], modules="numpy")
    r_idx = np.array([k[0] for k in keys])
    c_idx = np.array([k[1] for k in keys])
    rng = np.random.default_rng(seed)
    points = rng.uniform(-box, box, size=(samples if syms else 1, len(syms)))
    worst, at = np.inf, None
    for pt in points:
        val = np.zeros((len(idx), len(idx)))
        val[r_idx, c_idx] = np.asarray(fn(*pt), dtype=float)
        scale = max(1.0, float(np.max(np.abs(val))))
        lam = float(np.min(np.linalg.eigvalsh((val + val.T) / 2))) / scale
        if lam < worst:
            worst, at = lam, pt
    tol = 1e-9
    where = (
        f"{len(points)} random states in [-{box:g}, {box:g}]^{len(syms)} "
        f"({', '.join(s.name for s in syms)}; seed {seed})"
        if syms
        else "the parameter values"
    )
    if worst >= -tol:
        return Check(
            name, True, f"numerically: min scaled eigenvalue {worst:.3g} >= -{tol:g} at {where}"
        )
    shown = (
        ", ".join(f"{s.name}={v:.3g}" for s, v in zip(syms, at, strict=True))
        if at is not None
        else ""
    )
    return Check(
        name,
        False,
        f"numerically: eigenvalue {worst:.3g} (scaled) < 0 at {where}"
        + (f": {shown}" if shown else ""),
    )


def vector_field(system: PHSystem) -> tuple[list[sp.Expr], list[sp.Expr]]:
    """``(x', y)`` as lists, built from the nonzero entries (fast on large sparse systems).

    Examples
    --------
    >>> import sympy as sp
    >>> from bondpbc.symbols import sym
    >>> p, q, F = sym("p"), sym("q"), sym("F")
    >>> s = PHSystem((p, q), (p**2 + q**2) / 2, sp.Matrix([[0, -1], [1, 0]]),
    ...     sp.zeros(2, 2), sp.Matrix([1, 0]), (F,))
    >>> vector_field(s)
    ([F - q, p], [p])
    """
    dH = list(gradient(system))
    n, u = system.n, system.inputs
    f: list[list[sp.Expr]] = [[] for _ in range(n)]
    for (i, j), v in _nonzeros(system.J).items():
        f[i].append(v * dH[j])
    for (i, j), v in _nonzeros(system.R).items():
        f[i].append(-v * dH[j])
    y: list[list[sp.Expr]] = [[] for _ in u]
    if system.m:
        for (i, k), v in _nonzeros(system.g).items():
            f[i].append(v * u[k])
            y[k].append(v * dH[i])
        if system.has_feedthrough:
            assert system.P is not None and system.S is not None and system.N is not None
            for (i, k), v in _nonzeros(system.P).items():
                f[i].append(-v * u[k])
                y[k].append(v * dH[i])
            for (k, j), v in _nonzeros(system.S + system.N).items():
                y[k].append(v * u[j])
    return [sp.Add(*t) for t in f], [sp.Add(*t) for t in y]


def power_balance(system: PHSystem) -> sp.Expr:
    """The residual ``dH/dt - (-dH^T R dH + u^T y)`` with ``dH/dt = dH^T x'``.

    It is zero (after simplification) exactly when ``dH^T J dH = 0``.  With
    feedthrough the dissipated power is ``[dH; u]^T [[R, P], [P^T, S]] [dH; u]``
    (``dH^T R dH + 2 dH^T P u + u^T S u``), and the residual is zero exactly when
    also ``u^T N u = 0`` (``N`` skew).

    Examples
    --------
    >>> from bondpbc.bondgraph import load_model
    >>> from bondpbc.ph import to_ph
    >>> import sympy as sp
    >>> sp.simplify(power_balance(to_ph(load_model("coupled_masses"))))
    0
    """
    dH = list(gradient(system))
    f, y = vector_field(system)
    dHdt = sp.Add(*(a * b for a, b in zip(dH, f, strict=True)))
    supplied = sp.Add(*(a * b for a, b in zip(system.inputs, y, strict=True)))
    dissipated = sp.Add(*(v * dH[i] * dH[j] for (i, j), v in _nonzeros(system.R).items()))
    if system.has_feedthrough:
        assert system.P is not None and system.S is not None
        u = system.inputs
        dissipated += sp.Add(*(2 * v * dH[i] * u[k] for (i, k), v in _nonzeros(system.P).items()))
        dissipated += sp.Add(*(v * u[k] * u[j] for (k, j), v in _nonzeros(system.S).items()))
    return dHdt - (-dissipated + supplied)  # sympy sums (sp.Add() is Zero): no text here


def check_structure(
    system: PHSystem, *, samples: int = 200, box: float = 10.0, seed: int = 0
) -> StructureReport:
    """Check that ``system`` is port-Hamiltonian and satisfies its power balance.

    Parameters
    ----------
    system
        The system.
    samples
        Number of random states for the numeric ``R >= 0`` check (used only when the
        symbolic check is inconclusive and ``R`` depends on the state).
    box
        The states are sampled uniformly in ``[-box, box]``.
    seed
        Random seed of the samples (reproducible reports).

    Returns
    -------
    StructureReport
        Checks ``J skew``, ``R symmetric``, ``R positive semidefinite``,
        ``power balance``; each says how it was established.  With feedthrough
        also ``S symmetric``, ``N skew``, and positive semidefiniteness is checked
        on the combined ``[[R, P], [P^T, S]]`` (the check's name says which).

    Examples
    --------
    >>> import sympy as sp
    >>> from bondpbc.symbols import sym
    >>> p, q = sym("p"), sym("q")
    >>> bad = PHSystem((p, q), (p**2 + q**2) / 2, sp.Matrix([[0, 1], [1, 0]]),
    ...     sp.Matrix([[1, 0], [0, -1]]), sp.zeros(2, 0), ())
    >>> [(c.name, c.holds) for c in check_structure(bad).checks]  # doctest: +NORMALIZE_WHITESPACE
    [('J skew', False), ('R symmetric', True), ('R positive semidefinite', False),
     ('power balance', False)]
    """
    checks = [
        _symmetry(system.J, 1, "J skew", "J + J^T = 0"),
        _symmetry(system.R, -1, "R symmetric", "R - R^T = 0"),
    ]
    if system.has_feedthrough:
        assert system.S is not None and system.N is not None
        checks += [
            _symmetry(system.S, -1, "S symmetric", "S - S^T = 0"),
            _symmetry(system.N, 1, "N skew", "N + N^T = 0"),
        ]
    checks.append(_psd(system, samples, box, seed))
    diss = "[dH; u]^T [[R, P], [P^T, S]] [dH; u]" if system.has_feedthrough else "dH^T R dH"
    residual = power_balance(system)
    res = sp.expand(residual)
    if res != 0:
        res = sp.simplify(res)
    if res == 0:
        checks.append(Check("power balance", True, f"dH^T x' = -{diss} + u^T y holds identically"))
    else:
        checks.append(Check("power balance", False, f"dH^T x' - (-{diss} + u^T y) = {res}, not 0"))
    return StructureReport(tuple(checks))
