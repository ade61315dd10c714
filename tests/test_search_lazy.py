"""The optimisers' lean path: lazy Nelder-Mead, the one-gain certificate, staged costs.

Every claim is checked against the path it replaces: scipy's Nelder-Mead (same points,
same optimum, same counts), the batched certificate (same verdict, same eigenvalues),
``penalised(score(evaluate(K)))`` (the same bits) and :meth:`Evaluator.evaluate` (the
staged metrics end on its bits; before that they never exceed them).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import minimize, rosen

from bondpbc.search.engine import _saturation
from bondpbc.search.evaluate import Evaluator
from bondpbc.search.families import StateFeedbackFamily, certify
from bondpbc.search.generators import h2_bounds_gain
from bondpbc.search.neldermead import nelder_mead
from bondpbc.search.problem import load_problem
from bondpbc.search.runner import _Runner
from bondpbc.search.single import certify_gain


def _kinked(x: np.ndarray) -> float:
    """A nonsmooth 4-d cost like the search's (a max and a penalty kink)."""
    return float(np.sum((x - 0.3) ** 2) + 2.0 * max(0.0, x[0] + x[1] - 0.2) + abs(x[2] * x[3]))


@pytest.mark.parametrize(
    ("fun", "x0", "opts"),
    [
        (rosen, np.zeros(2), {"maxiter": 400}),
        (rosen, np.array([1.3, 0.7, 0.8]), {"maxiter": 300, "xatol": 1e-6, "fatol": 1e-9}),
        (_kinked, np.zeros(4), {"maxiter": 1500, "xatol": 1e-6, "fatol": 1e-9}),
    ],
)
def test_nelder_mead_takes_scipys_steps_exactly_and_lazily(fun, x0, opts) -> None:
    ref = minimize(fun, x0, method="Nelder-Mead", options=opts)
    exact = nelder_mead(lambda x, above: float(fun(x)), x0, **opts)
    assert np.array_equal(exact.x, ref.x) and exact.fun == ref.fun
    assert (exact.nit, exact.nfev) == (ref.nit, ref.nfev)

    answered = []

    def lazy(x: np.ndarray, above: float) -> float:
        v = float(fun(x))
        if v > above:  # any lower bound above the threshold will do: halfway
            answered.append(v)
            return above + (v - above) / 2 if math.isfinite(above) else v
        return v

    got = nelder_mead(lazy, x0, **opts)
    assert np.array_equal(got.x, ref.x) and got.fun == ref.fun and got.nfev == ref.nfev
    assert got.rejected == len(answered) > 0


@pytest.fixture(scope="module")
def runner() -> tuple[_Runner, Evaluator, np.ndarray]:
    p = load_problem("quarter_car_comfort")
    ev = Evaluator.for_plant(p.plant, p.scenarios, p.dt, _saturation(p))
    r = _Runner(p, ev.evaluate, evaluator=ev)
    K0 = np.array(h2_bounds_gain(p))[0]
    # around the H2 gain, wide enough that about a quarter are not certified
    Ks = K0 * (1.0 + 0.6 * np.random.default_rng(3).standard_normal((150, 4)))
    return r, ev, Ks


def test_one_gain_certificate_is_the_batched_one(runner) -> None:
    r, _, Ks = runner
    fam = StateFeedbackFamily(r.lp)
    verdicts = []
    for K in [*Ks, np.zeros(4), np.array([0, 0, -50.0, 0]), np.full(4, np.nan)]:
        cert = certify(r.lp, *fam.matrices(K[None]))
        holds, eig = certify_gain(r.lp, K)
        assert holds == bool(cert.holds[0])
        if holds:
            assert np.array_equal(eig, cert.eigenvalues)
        verdicts.append(holds)
    assert 0 < sum(verdicts) < len(verdicts)  # both verdicts are exercised


def test_lazy_cost_is_the_old_cost_to_the_bit_and_a_bound_above_it(runner) -> None:
    r, ev, Ks = runner
    fam = StateFeedbackFamily(r.lp)
    decided = 0
    for K in Ks:
        Kc, Jd, Rd, Pd = fam.matrices(K[None])
        cert = certify(r.lp, Kc, Jd, Rd, Pd)
        old = (
            r.penalised(r.score(Kc, ev.evaluate(Kc), cert.eigenvalues)[0]) if cert.holds[0] else 1e6
        )
        assert r.lazy_cost(fam, K) == old
        assert r.evaluate_one(fam, K) == old
        for above in (0.5 * old, 0.999 * old, old):
            v = r.lazy_cost(fam, K, above)
            if old <= above:
                assert v == old
            else:
                assert above < v <= old
                decided += v != old
    assert decided > 0  # some answers came from a partial simulation


def test_staged_metrics_end_on_evaluates_bits_and_grow_to_them(runner) -> None:
    _, ev, Ks = runner
    K = Ks[:3]
    full = ev.evaluate(K)
    stages = list(ev.evaluate_staged(K))
    assert len(stages) == len(ev.stages) == 2  # the bumps' block, then the roads'
    last, done = stages[-1]
    assert done.all() and sorted(last) == sorted(full)
    assert all(np.array_equal(last[k], full[k]) for k in full)
    first, done0 = stages[0]
    assert 0 < done0.sum() < done0.size
    for k in full:
        assert np.array_equal(first[k][:, done0], full[k][:, done0])
        assert np.all(first[k][:, ~done0] == 0.0)
    sub = list(ev.evaluate_staged(K, frozenset({"peak_travel"})))[-1][0]
    assert list(sub) == ["peak_travel"] and np.array_equal(sub["peak_travel"], full["peak_travel"])
