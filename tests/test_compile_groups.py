"""The compiled kernel's expression groups are the same expressions as sympy's own route.

``Model._make_groups`` builds the saturated control ``Min(Max(law, lo), hi)`` on the
indexed law (sympy's evaluation of Min/Max skipped where it provably changes nothing) and
substitutes with a memo of shared subtrees.  Here every group is compared, expression by
expression (structural equality, so the kernels compute bit for bit the same), with the
route written with sympy's ``subs`` and ``xreplace`` alone: the saturation substituted in
symbols, evaluated, then every symbol replaced by its array entry.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
import sympy as sp

from bondpbc.cases import traction
from bondpbc.ph.closed_loop import ClosedLoop
from bondpbc.ph.system import PHSystem
from bondpbc.sim.compile import _clipped, _replaced, generalised, model_of
from bondpbc.symbols import sym
from bondpbc.symbols import t as tsym

_X, _U, _P = sp.IndexedBase("X"), sp.IndexedBase("U"), sp.IndexedBase("P")


def _reference(mdl: Any, time_inputs: dict[int, sp.Expr]) -> list[list[sp.Expr]]:
    """The groups by sympy's route alone (the construction before the memo and the
    unevaluated saturation)."""
    n, m = mdl.n, mdl.m
    sub: dict[sp.Basic, sp.Basic] = {}
    sub.update({x: _X[i] for i, x in enumerate(mdl._xs)})
    sub.update({u: _U[i] for i, u in enumerate(mdl._us)})
    sub.update({p: _P[i] for i, p in enumerate(mdl._ps)})
    tsub = {mdl._us[i]: e for i, e in time_inputs.items()}
    f = sp.Matrix([e.subs(tsub) for e in mdl.f_plant])
    lawm = sp.Matrix(mdl.law_exprs) if mdl.law_exprs else sp.zeros(0, 1)
    fx, fu, ft, lx = (
        generalised(mat)[0]
        for mat in (
            f.jacobian(mdl._xs),
            f.jacobian(mdl._us) if m else sp.zeros(n, 0),
            f.diff(tsym),
            lawm.jacobian(mdl._xs) if mdl.law_exprs else sp.zeros(0, n),
        )
    )

    def flat(mat: sp.MatrixBase) -> list[sp.Expr]:
        return [e.xreplace(sub) for e in mat]

    nc = len(mdl.controls)
    clip = {
        sym(c): sp.Min(sp.Max(e, _U[m + k]), _U[m + nc + k])
        for k, (c, e) in enumerate(zip(mdl.controls, mdl.law_exprs, strict=True))
    }
    fcl = [e.subs(tsub).subs(clip).xreplace(sub) for e in mdl.f_plant]
    return [flat(f) + flat(ft), flat(fx) + flat(fu), flat(lawm) + flat(lx), fcl]


def _same(mdl: Any, time_inputs: dict[int, sp.Expr] | None = None) -> None:
    ti = time_inputs or {}
    _, got = mdl._make_groups(ti)
    want = _reference(mdl, ti)
    assert [len(g) for g in got] == [len(g) for g in want]
    for i, (a, b) in enumerate(zip(got, want, strict=True)):
        for j, (x, y) in enumerate(zip(a, b, strict=True)):
            assert x == y, (i, j, x, y)
            assert sp.srepr(x) == sp.srepr(y), (i, j)


def _wheel_loop(law: sp.Expr, name: str) -> ClosedLoop:
    return ClosedLoop(traction.wheel_plant(), {"tau": law}, {}, name=name)


@pytest.fixture(scope="module")
def traction_loops() -> list[ClosedLoop]:
    from bondpbc.cases.traction_robust import pi_ff_loop

    v = traction.V_R_STAR
    return [
        traction.energy_shaping_loop(traction.energy_shaping_tuning(v)),
        traction.open_loop(),
        traction.pi_loop(traction.pi_tuning(v)),
        pi_ff_loop(),  # a law with Min and Max inside (anti-windup)
    ]


def test_traction_loops_groups_equal_sympy_route(traction_loops: list[ClosedLoop]) -> None:
    for loop in traction_loops:
        _same(model_of(loop))


def test_laws_that_are_min_max_or_constant_equal_sympy_route() -> None:
    p_v, p_w, z = sym("p_v"), sym("p_w"), sym("z")
    laws = [
        sp.Max(p_v, 3 * z),  # a Max law: flattened into the saturation's Max by sympy
        sp.Min(p_w, sp.Integer(700)),  # a Min at the top: sympy's collapse may act
        sp.Float(500.0),  # a number
        sp.Max(p_v, -sp.Integer(1)) + sp.Abs(p_w) * z,  # Min/Max inside, not on top
    ]
    for k, law in enumerate(laws):
        _same(model_of(_wheel_loop(law, f"law{k}")))


def test_time_inputs_and_plant_without_law_equal_sympy_route() -> None:
    plant = traction.wheel_plant()
    _same(model_of(plant), {0: sp.sin(tsym) * 100})
    _same(model_of(_wheel_loop(sym("p_v") * 2, "lin")), {})


def test_clipped_is_sympy_evaluation_in_the_plain_case() -> None:
    x, y = sym("x"), sym("y")
    lo, hi = _U[4], _U[5]
    for law in (x, -x * y + 3, sp.exp(x) - y, sp.Integer(0), sp.Float(2.5), sp.Abs(x)):
        a, b = _clipped(law, lo, hi), sp.Min(sp.Max(law, lo), hi)
        assert a == b and sp.srepr(a) == sp.srepr(b)
    # a law that is itself a Max: sympy flattens it (evaluated here too)
    flat = _clipped(sp.Max(x, y), lo, hi)
    assert flat == sp.Min(sp.Max(x, y, lo), hi)
    assert any(isinstance(a, sp.Max) and len(a.args) == 3 for a in flat.args)
    for bad in (sp.I, sp.I * sp.exp(x)):  # sympy refuses what it cannot order, as before
        with pytest.raises(ValueError):
            _clipped(bad, lo, hi)
        with pytest.raises(ValueError):
            sp.Max(bad, lo)
        with pytest.raises(ValueError):  # asked before the substitution, as before
            _clipped(bad, lo, hi, {x: _X[0]})
    # substituted: the plain case equals sympy's route (evaluated, then xreplace)
    rule = {x: _X[0], y: _P[1]}
    for law in (x * y - 1, sp.exp(-(sp.Abs(x / y) ** 2)) * x, sp.Max(x, y) + 1):
        a = _clipped(law, lo, hi, rule, {})
        b = sp.Min(sp.Max(law, lo), hi).xreplace(rule)
        assert a == b and sp.srepr(a) == sp.srepr(b)


def test_replaced_equals_xreplace_and_memo_reuses() -> None:
    x, y = sym("x"), sym("y")
    e = sp.exp(-(sp.Abs(x / y) ** 2)) * x + sp.exp(-(sp.Abs(x / y) ** 2)) / y
    rule = {x: _X[0], y: _P[1]}
    memo: dict[sp.Basic, sp.Basic] = {}
    got = _replaced(e, rule, memo)
    assert got == e.xreplace(rule)
    inner = sp.exp(-(sp.Abs(x / y) ** 2))
    assert memo[inner] == inner.xreplace(rule)
    # a second expression sharing the subtree gets the memo's very object
    again = _replaced(inner + 1, rule, memo)
    assert any(a is memo[inner] for a in again.args)


def test_simulation_of_a_saturated_law_against_scipy() -> None:
    """The saturated control in the kernel: ``F = min(1, 5 - 2p)`` is 1 while ``p < 2``,
    so ``p' = -p^3 + 1``; re-computed by scipy's DOP853 on that field."""
    from scipy.integrate import solve_ivp

    from bondpbc.sim import Rosenbrock, simulate

    p, F = sym("p"), sym("F")
    plant = PHSystem((p,), p**2 / 2, sp.zeros(1, 1), sp.Matrix([[p**2]]), sp.Matrix([1]), (F,))
    loop = ClosedLoop(plant, {"F": 5 - 2 * p}, {}, name="sat")
    te = np.linspace(0.0, 2.0, 5)
    res = simulate(
        loop,
        (0.0, 2.0),
        t_eval=te,
        solver=Rosenbrock(rtol=1e-10, atol=1e-12),
        saturation={"F": (-1.0, 1.0)},
    )
    ref = solve_ivp(lambda t, x: 1 - x**3, (0, 2), [0.0], t_eval=te, rtol=1e-12, atol=1e-14)
    assert np.max(np.abs(res.state("p") - ref.y[0])) < 1e-7
    assert np.allclose(res.input("F"), 1.0)


def _reference_affine(mdl: Any) -> tuple[bool, sp.Matrix, sp.Matrix]:
    f = sp.Matrix(mdl.f_cl)
    jx = f.jacobian(mdl._xs)
    je = f.jacobian(mdl._ext) if mdl._ext else sp.zeros(mdl.n, 0)
    var = set(mdl._xs) | set(mdl._ext)
    return all(not (e.free_symbols & var) for e in [*jx, *je, *mdl._lx]), jx, je


def test_affinity_and_linear_matrices_as_the_full_jacobians(
    traction_loops: list[ClosedLoop],
) -> None:
    from bondpbc.cases import suspension

    loops = [suspension.thesis_loop("appendix"), suspension.passive_loop("table51")]
    for loop in [*loops, *traction_loops, traction.wheel_plant()]:
        mdl = model_of(loop)
        affine, jx, je = _reference_affine(mdl)
        assert mdl.affine is affine
        if not affine:
            assert mdl._jxe is None  # the test stopped early: derived only when asked
            continue
        assert mdl._jxe == (jx, je)
        p = mdl.param_vector()
        A, B = mdl.linear_matrices(p)[:2]
        assert np.array_equal(A, np.asarray(sp.lambdify(mdl._ps, jx, "numpy")(*p), dtype=float))
        assert np.array_equal(B, np.asarray(sp.lambdify(mdl._ps, je, "numpy")(*p), dtype=float))
    assert [model_of(lp).affine for lp in loops] == [True, True]
    assert not any(model_of(lp).affine for lp in traction_loops)
