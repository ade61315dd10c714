"""The optimisers' compiled staged cost: the batch's bits, bounds that only grow.

:func:`bondpbc.search._qc_lanes.lane_kernel` with a threshold runs a candidate's lane
blocks in chunks of steps and stops once the penalised cost of the sums so far exceeds
the threshold.  With no threshold it must give the batch's raw sums and peaks to the bit
whatever the chunks, and the cost :func:`bondpbc.search._score.penalised_raw` gives of
them called alone (the kernel is fast-math; a callee without flags of its own would
inherit them); stopped early, its sums must lie below the finished ones and its answer
between the threshold and the exact cost.  Gains around the H2 one, wide enough that
some saturate the actuator and some are rejected early.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from bondpbc.search._qc_lanes import lane_kernel
from bondpbc.search._score import penalised_raw
from bondpbc.search.engine import _saturation
from bondpbc.search.evaluate import Evaluator
from bondpbc.search.generators import h2_bounds_gain
from bondpbc.search.problem import load_problem
from bondpbc.search.runner import PENALTY, _Runner


@pytest.fixture(scope="module")
def setup() -> tuple[Evaluator, tuple[np.ndarray, ...], np.ndarray]:
    p = load_problem("quarter_car_table51_comfort")
    ev = Evaluator.for_plant(p.plant, p.scenarios, p.dt, _saturation(p))
    r = _Runner(p, ev.evaluate, evaluator=ev)
    prim, prim_idx, cons, limits, ptr, idx, _ = r._spec
    spec = (ev.durations, prim, prim_idx, cons, limits, ptr, idx)
    K0 = np.array(h2_bounds_gain(p))[0]
    Ks = K0 * (1.0 + 0.5 * np.random.default_rng(11).standard_normal((40, 4)))
    return ev, spec, Ks


def _staged(
    ev: Evaluator, spec: tuple[np.ndarray, ...], K: np.ndarray, above: float, chunk: int
) -> tuple[float, np.ndarray]:
    K = np.ascontiguousarray(K[None])
    phi_ol, gu_ol, gv_ol, arow, consts, _ = ev._fixed
    raw = np.zeros((1, len(ev.scenarios), ev.raw_width))
    v = lane_kernel(
        ev.augmented(K),
        K,
        (phi_ol, gu_ol, gv_ol, arow, consts),
        (*ev._lanes, ev.wk),
        ev._stage_arrays,
        spec,
        math.nan,
        0.0,
        PENALTY,
        above,
        chunk,
        raw,
    )[0]
    return float(v), raw


def _exact(ev: Evaluator, spec: tuple[np.ndarray, ...], K: np.ndarray) -> tuple[float, np.ndarray]:
    raw = np.zeros((1, len(ev.scenarios), ev.raw_width))
    ev._simulate(np.ascontiguousarray(K[None]), raw, "lanes", None)
    T, prim, prim_idx, cons, limits, ptr, idx = spec
    done = np.ones(len(ev.scenarios), dtype=bool)
    v = penalised_raw(
        raw, 0, ev.dt, T, done, math.nan, prim, prim_idx, cons, limits, ptr, idx, 0.0, PENALTY
    )
    return float(v), raw


def test_unbounded_run_is_the_lane_kernels_bits_and_cost(setup) -> None:
    ev, spec, Ks = setup
    saturated = 0
    for K in Ks:
        exact, raw = _exact(ev, spec, K)
        for chunk in (97, 256, 10**6):  # chunking changes nothing once every step is run
            v, got = _staged(ev, spec, K, math.inf, chunk)
            assert np.array_equal(got, raw)
            assert v == exact
        saturated += bool(raw[0, :, 7].max() > 1.0)  # peak |u| beyond the 1 m/s bound
    assert saturated > 0  # the saturated slow path is exercised


def test_stopped_runs_bound_the_cost_from_below_and_above_the_threshold(setup) -> None:
    ev, spec, Ks = setup
    midway = 0
    for K in Ks:
        exact, raw = _exact(ev, spec, K)
        for frac in (0.3, 0.8, 0.99):
            above = frac * exact
            v, part = _staged(ev, spec, K, above, 256)
            assert above < v <= exact
            assert np.all(part <= raw)  # every sum and peak only grows with the steps
            # stopped inside a block: some scenario's sums started but not finished
            started = (part[0] > 0).any(axis=1)
            midway += bool((started & (part[0] != raw[0]).any(axis=1)).any())
        # a threshold above the cost gives the cost itself
        assert _staged(ev, spec, K, exact, 256)[0] == exact
    assert midway > 0


def test_bounds_grow_with_the_steps_run(setup) -> None:
    ev, spec, Ks = setup
    for K in Ks[:10]:
        exact, _ = _exact(ev, spec, K)
        # above = -inf: the first bound is answer enough, after ``chunk`` steps
        bounds = [_staged(ev, spec, K, -math.inf, c)[0] for c in (50, 400, 1300, 5000)]
        assert all(a <= b for a, b in itertools.pairwise(bounds))
        assert bounds[-1] <= exact
