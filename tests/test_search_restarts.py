"""The optimisers' stopping rule: Nelder-Mead legs restarted from the best vertex.

Checked against scipy (a leg is scipy's run from the same simplex, step for step), the
rule's own definitions (why each run stopped, the totals of its legs, the budget) and the
search's record of its optimiser runs.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import minimize, rosen

from bondpbc.errors import ParameterError
from bondpbc.search import load_problem, run_search
from bondpbc.search.neldermead import nelder_mead
from bondpbc.search.problem import GeneratorSpec
from bondpbc.search.restarts import RestartRule, restarted_nelder_mead


def _exact(fun):  # a cost that ignores the threshold
    return lambda x, above: float(fun(x))


def test_initial_simplex_and_frtol_zero_are_scipys() -> None:
    x0 = np.array([1.3, 0.7, 0.8, 1.9])
    sim = np.vstack([x0, x0 + 0.1 * np.eye(4)])
    opts = {"maxiter": 500, "xatol": 1e-6, "fatol": 1e-9, "initial_simplex": sim}
    ref = minimize(rosen, x0, method="Nelder-Mead", options=opts)
    got = nelder_mead(_exact(rosen), x0, **opts)
    assert np.array_equal(got.x, ref.x) and got.fun == ref.fun
    assert (got.nit, got.nfev) == (ref.nit, ref.nfev)
    assert got.converged == (ref.nit < 500)


def test_relative_value_tolerance_stops_earlier_and_holds() -> None:
    x0 = np.array([1.3, 0.7, 0.8])
    tight = nelder_mead(_exact(rosen), x0, maxiter=2000, xatol=1e-2, fatol=0.0)
    loose = nelder_mead(_exact(rosen), x0, maxiter=2000, xatol=1e-2, fatol=0.0, frtol=1e-2)
    assert loose.converged and tight.converged
    assert loose.nit < tight.nit  # fatol = 0 needs a simplex of equal values
    # both took scipy's steps: the loose run is the first part of the tight one
    head = nelder_mead(_exact(rosen), x0, maxiter=loose.nit, xatol=0.0, fatol=0.0)
    assert np.array_equal(head.x, loose.x) and head.nfev == loose.nfev


def test_first_leg_is_scipys_run_from_the_fresh_simplex() -> None:
    x0 = np.zeros(4)
    rule = RestartRule(step=0.05, xtol=1e-3, ftol=1e-6, improvement=1e-6, iterations=3000)
    r = restarted_nelder_mead(_exact(rosen), x0, rule)
    sim = np.vstack([x0, x0 + 0.05 * np.eye(4)])
    opts = {"maxiter": rule.leg_iterations, "xatol": 1e-3, "fatol": 0.0, "initial_simplex": sim}
    ref = minimize(rosen, x0, method="Nelder-Mead", options=opts)
    assert r.legs[0].nit == ref.nit and r.legs[0].nfev == ref.nfev
    assert r.legs[0].fun == ref.fun
    # totals are the legs'; the best is the best leg's and its exact value
    assert r.nit == sum(g.nit for g in r.legs) and r.nfev == sum(g.nfev for g in r.legs)
    assert r.fun == min(g.fun for g in r.legs) == float(rosen(r.x))
    # Rosenbrock's published minimum: x = 1, f = 0
    assert r.reason == "no improvement" and np.allclose(r.x, 1.0, atol=1e-3)
    # the rule that stopped it: the last leg gained at most `improvement` relative
    before = min(g.fun for g in r.legs[:-1])
    assert before - r.legs[-1].fun <= rule.improvement * r.fun


def test_restarts_leave_a_collapsed_simplex() -> None:
    """A kinked cost (minimum 0 at (1, 1, 0.5)) where one run stops by its tolerances
    short of the minimum (its simplex collapsed on the kink); restarts go on down."""

    def kinked(x: np.ndarray) -> float:
        return float(np.abs(x[0] - x[1]) * 10 + (x[0] + x[1] - 2.0) ** 2 + np.abs(x[2] - 0.5))

    x0 = np.array([0.0, 0.3, 0.0])
    one = nelder_mead(_exact(kinked), x0, maxiter=3000, xatol=1e-9, fatol=1e-12)
    many = restarted_nelder_mead(_exact(kinked), x0, RestartRule(iterations=3000))
    assert one.converged and one.fun > 1e-10  # stopped by tolerance, not at the minimum
    assert len(many.legs) >= 2 and many.fun < 1e-12 and np.allclose(many.x, [1, 1, 0.5])
    assert many.fun == float(kinked(many.x))


@pytest.mark.parametrize(
    ("rule", "reason"),
    [
        (RestartRule(iterations=30, leg_iterations=20), "iteration cap"),
        (RestartRule(evaluations=25, leg_iterations=20), "evaluation cap"),
    ],
)
def test_budgets_stop_the_run_and_say_so(rule: RestartRule, reason: str) -> None:
    r = restarted_nelder_mead(_exact(rosen), np.zeros(4), rule)
    assert r.reason == reason
    assert r.nit <= rule.iterations
    if rule.evaluations is not None:  # checked between legs: at most one leg over
        assert r.nfev - r.legs[-1].nfev < rule.evaluations <= r.nfev


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("ftol", -1.0),
        ("xtol", math.nan),
        ("step", 0.0),
        ("leg_iterations", 1),
        ("evaluations", 2.5),
    ],
)
def test_bad_rule_names_the_option(key: str, value: float) -> None:
    with pytest.raises(ParameterError, match=key):
        RestartRule(**{key: value})


def _small(**opts: object):
    p = load_problem("quarter_car_comfort")
    gens = (
        GeneratorSpec("h2", {"grid": 2}),
        GeneratorSpec("h2_optimal", {"iterations": 60, **opts}),
    )
    return replace(p, scenarios=p.scenarios[:4], generators=gens)


def test_bad_generator_options_raise_typed_errors() -> None:
    with pytest.raises(ParameterError, match=r"h2_optimal.*stopping"):
        run_search(_small(stopping="fast"), progress=False)
    with pytest.raises(ParameterError, match=r"h2_optimal.*improvement"):
        run_search(_small(improvement="x"), progress=False)


def test_search_records_each_optimiser_run() -> None:
    r = run_search(_small(), progress=False)
    runs = r.optimiser_runs
    assert [x.generator for x in runs] == ["h2_optimal"] * len(runs) and len(runs) >= 1
    assert runs[0].start == "the H2-bounds gain"
    for x in runs:
        assert x.rule == "restarts" and x.iterations <= 60
        assert x.reason in ("no improvement", "iteration cap", "evaluation cap")
        assert x.iterations == sum(leg[0] for leg in x.legs)
        assert x.evaluations == sum(leg[1] for leg in x.legs)
        assert x.best_cost == min(leg[2] for leg in x.legs)
    assert r.as_dict()["optimiser_runs"][0]["legs"][0]["iterations"] == runs[0].legs[0][0]
    assert "stopped by" in r.markdown()
    old = run_search(_small(stopping="scipy"), progress=False).optimiser_runs
    assert all(x.rule == "scipy" and not x.legs for x in old)
    assert all(x.reason in ("tolerance", "iteration cap") for x in old)
