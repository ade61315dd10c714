"""One candidate's penalised cost by the lane kernel, stopped as soon as a bound decides.

:meth:`bondpbc.search.runner._Runner.lazy_cost` asks for a candidate's penalised cost
only when it is at most a threshold ``above`` (else any lower bound of it larger than
``above`` will do: :func:`bondpbc.search.neldermead.nelder_mead`).  :func:`staged_cost`
runs the lane blocks of :func:`bondpbc.search._qc_lanes.lane_kernel` for one gain row in
the order of :attr:`bondpbc.search.evaluate.Evaluator.stages` (shortest first) and, every
``chunk`` steps, writes the sums and peaks reached so far into ``raw`` and takes
:func:`bondpbc.search._score.penalised_raw` of them: a lower bound of the cost, since
every raw quantity only grows with the steps (sums of non-negative terms, running peaks,
the last step above the settling band), every metric grows with its raw value and the
cost with every metric (a ``min`` limit is read on the finished scenarios only).  It
returns that bound as soon as it exceeds ``above``; otherwise, with every scenario
finished, the cost itself.

The steps are those of ``lane_kernel`` (the same inlined step functions and fast-math
flags, the same closed-loop exponential), so a finished scenario's sums are its bits;
only where the run stops differs.  One compiled call per candidate (the closed loop's
exponential once, not once per stage).  A function called from a fast-math kernel is
compiled with the caller's flags unless it sets its own: ``penalised_raw`` sets
``fastmath=False``, so the cost has the bits it has when it is called alone.

Examples
--------
>>> import math
>>> import numpy as np
>>> from bondpbc.search.evaluate import Evaluator
>>> from bondpbc.search.problem import Bump
>>> ev = Evaluator.for_plant("quarter_car", (Bump("b", 0.05, 1.0, 10.0, 1.0),), 0.0025)
>>> spec = (ev.durations, np.array([0, 0, 0]), np.zeros(1, np.int64),  # peak body velocity
...         np.zeros((0, 3), np.int64), np.zeros(0), np.zeros(1, np.int64), np.zeros(0, np.int64))
>>> exact = ev.lazy_penalised(np.zeros((1, 4)), spec, math.nan, 0.0, 10.0)
>>> bool(exact == ev.evaluate(np.zeros((1, 4)))["peak_body_velocity"][0, 0])
True
>>> 0.1 < ev.lazy_penalised(np.zeros((1, 4)), spec, math.nan, 0.0, 10.0, above=0.1) <= exact
True
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from bondpbc.search._qc_lanes import (
    _ACC,
    _D,
    _END,
    _FM,
    _ROWS,
    W,
    _lanes,
    _live,
    _saturated,
    _wk_mode,
)
from bondpbc.search._score import penalised_raw
from bondpbc.sim.linear import expm_pade13

__all__ = ["CHUNK", "staged_cost"]

#: steps between two bounds (a bound costs about as much as a few steps of a block)
CHUNK = 256


@numba.njit(cache=True, boundscheck=False)
def _publish(wa: np.ndarray, order: np.ndarray, b: int, dt: float, raw: np.ndarray) -> None:
    """The sums and peaks of block ``b``'s lanes so far into ``raw[0]`` (lane_kernel's copy)."""
    for j in range(W):
        s = order[b, j]
        if s < 0:
            continue
        q = W * _ACC + j
        for i in range(14):
            raw[0, s, i] = wa[q + W * i]
        raw[0, s, 12] = wa[q + W * 12] * dt


@numba.njit(cache=True, fastmath=_FM, boundscheck=False)
def staged_cost(
    acl: np.ndarray,  # (1, 6, 6): [[A + Bu K, 0, Bv], [K, 0, 0], [0, 0, 0]] * dt
    gains: np.ndarray,  # (1, 4) the law's row
    plant: Any,  # (phi_ol (5, 5), gu_ol (5,), gv_ol (5,), arow (4,), consts (6,))
    lanes: Any,  # (order (B, W), steps (B, W), vin (B, longest + 1, W), wk (5, 4) complex)
    stages: Any,  # (blocks (G,) in run order, done (G + 1, S): finished before each, at the end)
    score: Any,  # penalised_raw's (T, prim, prim_idx, cons, limits, ptr, idx)
    f: float,  # the primary objective when given (NaN: from the simulation)
    zeta: float,  # the certificate's smallest damping ratio
    penalty: float,
    above: float,  # a bound above this is answer enough
    chunk: int,  # steps between two bounds
    raw: np.ndarray,  # (1, S, 14) zeros: the sums and peaks (partial where stopped)
) -> float:
    """The penalised cost of one gain row if it is at most ``above``, else a bound above it.

    Examples
    --------
    >>> staged_cost.__name__
    'staged_cost'
    """
    phi_ol, gu_ol, gv_ol, arow, consts = plant
    order, steps, vin, wk = lanes
    blocks, done = stages
    T, prim, prim_idx, cons, limits, ptr, idx = score
    lo, hi, dt = consts[3], consts[4], consts[5]
    sc = (wk[4, 0].real, consts[0], consts[1], consts[2], lo, hi)
    wm = (
        _wk_mode(wk, 0),
        _wk_mode(wk, 1),
        _wk_mode(wk, 2),
        _wk_mode(wk, 3),
    )
    wa = np.zeros(W * _ROWS)
    e = expm_pade13(acl[0])
    p = (
        (e[0, 0], e[0, 1], e[0, 2], e[0, 3], e[0, 4], e[0, 5]),
        (e[1, 0], e[1, 1], e[1, 2], e[1, 3], e[1, 4], e[1, 5]),
        (e[2, 0], e[2, 1], e[2, 2], e[2, 3], e[2, 4], e[2, 5]),
        (e[3, 0], e[3, 1], e[3, 2], e[3, 3], e[3, 4], e[3, 5]),
        (e[4, 0], e[4, 1], e[4, 2], e[4, 3], e[4, 4], e[4, 5]),
    )
    g = gains[0]
    kr = (g[0], g[1], g[2], g[3], arow[0], arow[1], arow[2], arow[3])
    v = 0.0
    for stage in range(blocks.shape[0]):
        b = blocks[stage]
        wa[:] = 0.0
        for j in range(W):
            wa[W * _END + j] = float(steps[b, j])
        nk = steps[b, 0]
        nl = _live(order, b)
        k = 0
        while k <= nk:
            stop = min(k + chunk, nk + 1)
            while k < stop:
                for j in range(W):
                    wa[W * _D + j] = vin[b, k, j]
                if _lanes(wa, k, nl, p, kr, wm, sc) > 0:
                    _saturated(wa, k, phi_ol, gu_ol, gv_ol, lo, hi)
                k += 1
            _publish(wa, order, b, dt, raw)
            mask = done[stage + 1] if k > nk else done[stage]
            v = penalised_raw(
                raw, 0, dt, T, mask, f, prim, prim_idx, cons, limits, ptr, idx, zeta, penalty
            )
            if v > above:
                return v
    return v
