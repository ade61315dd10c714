"""The design engine's shortcuts give what the exact routes give (issue 11, designs' CPU).

Each shortcut of the certificate is checked against the route it replaces: the residual
sizes taken roughly far from the threshold (``checks._held``), the ``cancel`` screen
evaluated without a substituted copy (``symbolic_zero._term_values``), the law's
finiteness without ``lambdify`` (``authority._finite_everywhere``), the memo of
``Numeric.numeric`` and of ``gradient``; and whole designs (a holding one, one whose
matching rows are sampled) are the same JSON with every shortcut switched off.
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
import sympy as sp

from bondpbc.designs import authority, checks, design, load_spec, symbolic_zero
from bondpbc.designs import numeric_context as nc
from bondpbc.designs.matching import gradient
from bondpbc.designs.numeric_context import Numeric
from bondpbc.symbols import sym

x, y, k = sym("x"), sym("y"), sym("k")


def _ctx(**params: float) -> Numeric:
    values = {sym(n): v for n, v in params.items()}
    names = {"x": x, "y": y, **{n: sym(n) for n in params}}
    return Numeric((x, y), names, values, {"x": 1.0, "y": 2.0}, center={x: 0.5, y: 0.0})


def _exact_held(maxima: dict[int, float], size: list[sp.Expr], ctx: Numeric) -> dict[int, bool]:
    """The rule before the shortcut: every size tidied and sampled."""
    refs = ctx.max_abs_many([checks.tidy(size[i], ctx.states) for i in maxima])
    return {i: bool(m <= checks._REL * max(1.0, r)) for (i, m), r in zip(maxima.items(), refs)}


def test_rough_max_abs_equals_the_substituted_route_on_plain_rows() -> None:
    ctx = _ctx(k=2.5)
    exprs = [k * x**2 + y, sp.exp(x) / k, x * y - k]
    assert ctx.rough_max_abs_many(exprs) == pytest.approx(ctx.max_abs_many(exprs), rel=1e-14)


def test_rough_max_abs_is_nan_where_it_cannot_stand_in() -> None:
    ctx = _ctx(k=2.5)
    free = sym("unknown_q")
    got = ctx.rough_max_abs_many([x * free, (x - x) / (x - 0.5 * 2 * x), sp.sqrt(x - 100)])
    assert all(np.isnan(v) for v in got)


def test_held_agrees_with_the_exact_rule_across_the_threshold() -> None:
    ctx = _ctx(k=3.0)
    # sizes: plain, a large polynomial (max |.| ~ 1e6), and one the rough form divides
    # by zero at x = 0 while tidy cancels it (x / x): the exact route must take over
    size = [k * x + y, 1e6 * (x + y) ** 2, (x**2 + x) / x]
    refs = ctx.max_abs_many([checks.tidy(e, ctx.states) for e in size])
    for factor in (1e-3, 0.09, 0.5, 0.999999, 1.0, 1.000001, 2.0, 11.0, 1e3):
        maxima = {i: factor * checks._REL * max(1.0, r) for i, r in enumerate(refs)}
        assert checks._held(maxima, size, ctx) == _exact_held(maxima, size, ctx), factor


def test_held_takes_the_exact_route_for_a_non_finite_rough_size() -> None:
    ctx = _ctx(k=1.0)  # x* = (0.5, 0.0) is the first sample point
    size = [sp.Mul(y, 1 / y, evaluate=False)]  # 0 * inf at y = 0 as it stands; tidy: 1
    assert np.isnan(ctx.rough_max_abs_many(size)[0])
    for m in (0.5e-9, 2e-9):
        assert checks._held({0: m}, size, ctx) == {0: m <= 1e-9}


@pytest.mark.parametrize(
    "expr, zero",
    [
        (x / (x + 1) + 1 / (x + 1) - 1, True),  # an identity only cancel sees
        (k * x / (x + 1) + k / (x + 1) - k, True),
        (x / (x + 1) - 1, False),  # clearly nonzero: the screen skips cancel
        (sp.exp(x) * x / (x + 1) + sp.exp(x) / (x + 1) - sp.exp(x), True),
    ],
)
def test_cancel_screen_gives_the_exact_answer(expr: sp.Expr, zero: bool) -> None:
    ctx = _ctx(k=2.0)
    frozen = symbolic_zero._expanded(expr)
    assert symbolic_zero._cancels_unless_clear(expr, frozen, ctx) == zero
    if symbolic_zero._may_cancel(frozen):
        assert symbolic_zero._cancels(frozen) == zero


@pytest.mark.parametrize(
    "expr",
    [
        x / (x + 1) + 1 / (x + 1) - 1,  # zero: the expanded numerator vanishes
        k * x / (k * x + y) + y / (k * x + y) - 1,
        x / (x + 1) - 1,  # not zero
        1 / (x - y) - 1 / (y - x) - 2 / (x - y),
        sp.Rational(1, 3) * x / (x + 1) + x / (3 * x + 3) - 2 * x / (3 * (x + 1)),
        0.1 * x / (x + 1) + 0.2 * x / (x + 1) - 0.3 * x / (x + 1) + 1 / x - 1 / x,  # floats
        sp.sqrt(x) * sp.sqrt(x) / (x + 1) - x / (x + 1) + 1 / y - 1 / y,
        (sp.sqrt(x) + 1) * (sp.sqrt(x) - 1) / (y + 1) - (x - 1) / (y + 1),  # half powers
        sp.I * x / (x + 1) - sp.I + sp.I / (x + 1),
    ],
)
def test_cancels_to_zero_is_cancel(expr: sp.Expr) -> None:
    frozen = symbolic_zero._expanded(expr)
    assert symbolic_zero._cancels_to_zero(frozen) == bool(sp.cancel(frozen) == 0)


def test_term_values_are_the_terms_at_the_first_box_point() -> None:
    ctx = _ctx(k=2.0)
    expr = k * x + y**2 - 3
    vals = symbolic_zero._term_values(expr, ctx)
    assert vals is not None
    px, py = ctx.samples(1)[1]
    want = sorted([2.0 * px, py**2, -3.0])
    assert sorted(vals.real.tolist()) == pytest.approx(want, rel=1e-15)
    assert symbolic_zero._term_values(expr * sym("unknown_r"), ctx) is None


def test_finite_everywhere_only_says_yes_when_lambdify_does() -> None:
    """A "yes" skips lambdify; a "no" hands the law to it (the check's old route)."""
    pts = _ctx().samples()
    cases = {
        "plain": ([x + y, sp.exp(y)], True),
        "pole on a sample": ([1 / (x - pts[3, 0])], False),  # exact double: 1/0
        "complex root": ([sp.sqrt(x - 10)], False),
        "imaginary": ([sp.I * x], False),
    }
    for label, (exprs, finite) in cases.items():
        f = sp.lambdify((x, y), exprs, "numpy")
        with np.errstate(all="ignore"):
            vals = [np.asarray(v) * np.ones(len(pts)) for v in f(*pts.T)]
        lam = all(np.isrealobj(v) and np.all(np.isfinite(v)) for v in vals)
        got = authority._finite_everywhere(exprs, (x, y), pts)
        assert got == finite, label
        if got:
            assert lam, label


def test_numeric_memo_is_per_context() -> None:
    ctx = _ctx(k=2.0)
    assert ctx.numeric(k * x) == 2.0 * x
    other = replace(ctx, param_values={k: 3.0})
    assert other.numeric(k * x) == 3.0 * x
    assert ctx.numeric(k * x) == 2.0 * x
    assert ctx.with_center({x: sp.Integer(1)}).numeric(k * y) == 2.0 * y


def test_gradient_memo_returns_a_fresh_matrix() -> None:
    g = gradient(x**2 * y, (x, y))
    g[0] = sp.Integer(7)
    again = gradient(x**2 * y, (x, y))
    assert list(again) == [2 * x * y, x**2]
    assert sp.simplify(again[1] - sp.diff(x**2 * y, y)) == 0


def _without_shortcuts(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(checks, "_MARGIN", float("inf"))  # every size tidied and sampled
    monkeypatch.setattr(symbolic_zero, "_term_values", lambda e, ctx: None)  # always cancel
    monkeypatch.setattr(symbolic_zero, "_cancels_to_zero", lambda f: bool(sp.cancel(f) == 0))
    monkeypatch.setattr(authority, "_finite_everywhere", lambda *a: False)  # lambdify
    monkeypatch.setattr(nc, "_MEMO_SIZE", 0)  # numeric() recomputed every time


@pytest.mark.parametrize("name", ["quarter_car_thesis", "lugre_thesis_bound"])
def test_designs_equal_with_every_shortcut_off(name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    fast = json.dumps(design(load_spec(name)).as_dict(), sort_keys=True)
    with monkeypatch.context() as m:
        _without_shortcuts(m)
        slow = json.dumps(design(load_spec(name)).as_dict(), sort_keys=True)
    assert fast == slow
    data = json.loads(fast)["certificate"]
    assert any(c["name"] == "matching" for c in data["checks"])


def test_hessian_is_sympys_hessian() -> None:
    from bondpbc.bondgraph import load_model
    from bondpbc.designs.matching import hessian
    from bondpbc.ph.from_bondgraph import to_ph

    plant = to_ph(load_model("quarter_car"))
    for expr in (plant.H, x**3 * y + sp.exp(x * y), k * x**2 / 2):
        xs = plant.states if expr is plant.H else (x, y)
        assert sp.srepr(hessian(expr, xs)) == sp.srepr(sp.hessian(expr, xs))
    m = hessian(x**2 * y, (x, y))
    m[0, 0] = sp.Integer(9)  # a fresh matrix each call: the memo is not touched
    assert hessian(x**2 * y, (x, y))[0, 0] == 2 * y


def test_zeroed_is_subs() -> None:
    from bondpbc.designs.matching import _zeroed

    s1, s2 = sp.Dummy("S1"), sp.Dummy("S2")
    free = {s1: 0, s2: 0}
    for v in (
        k * x / (x + y) + sp.Rational(1, 3),  # no unknown: returned as it is
        k * s1 + x / (s2 + 1),  # unknowns present: substituted
        sp.exp(k) * x + sp.Piecewise((x, x > 0), (y, True)),  # not plain: substituted
        sp.Integer(5),
    ):
        assert sp.srepr(_zeroed(v, free)) == sp.srepr(v.subs(free))
