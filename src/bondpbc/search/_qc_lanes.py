"""The quarter-car evaluation kernel with the scenarios of a candidate run in lock-step.

The recurrences are those of :func:`bondpbc.search._general_kernel.general_kernel` (one
candidate's exact zero-order-hold closed loop, the saturated open-loop step, the modal Wk filter and
the metrics' running sums), but each step is taken for :data:`W` scenarios at once: the
scenarios are *lanes* of a block (structure of arrays: one row of ``W`` values per
quantity), so the loop over a block's lanes has no dependency between its iterations and
the compiler turns it into SIMD instructions.  One scenario's step is a serial chain
(state -> input -> next state); with ``W`` lanes side by side it is paid once per step
for all of them.

What varies per lane (the state, the Wk modes as real and imaginary parts, the sums and
peaks) lives in one flat work array, one row of ``W`` per quantity at the fixed offsets
named below, so the compiler sees that no two rows overlap; the candidate's constants
(its step matrix, the open loop, the Wk modes) are tuples, i.e. registers or the stack.
Lanes are the scenarios sorted by length, longest first (:func:`lane_layout`, once per
evaluator), in blocks of ``W``; a lane past its scenario's end (or a padding lane) is
masked: it adds nothing to the sums and peaks.  The saturation branch is per lane: every
lane takes the closed-loop step; if one of them is outside the actuator's bound, that
lane's step is recomputed as the saturated open-loop step (the rare slow path, the same
arithmetic as the general kernel).  Used by
:meth:`bondpbc.search.evaluate.Evaluator.evaluate` whenever the plant has 4 states and Wk
4 modes (the quarter car).

The same kernel answers the optimisers (:meth:`bondpbc.search.runner._Runner.lazy_cost`
through :meth:`~bondpbc.search.evaluate.Evaluator.lazy_penalised`), who need a
candidate's penalised cost only when it is at most a threshold ``above`` (else any lower
bound of it larger than ``above``: :func:`bondpbc.search.neldermead.nelder_mead`).  Its
blocks run shortest first (:attr:`~bondpbc.search.evaluate.Evaluator.stages`) and every
:data:`CHUNK` steps the sums and peaks reached so far go through
:func:`bondpbc.search._score.penalised_raw`: a lower bound of the cost, since every raw
quantity only grows with the steps (sums of non-negative terms, running peaks, the last
step above the settling band), every metric grows with its raw value and the cost with
every metric (a ``min`` limit is read on the finished scenarios only).  The candidate
stops once the bound exceeds ``above``.  A finished scenario's sums are the same
arithmetic however the steps are chunked, so a batch (``above = inf``) and an optimiser's
run give the same bits.  A function called from a fast-math kernel is compiled with the
caller's flags unless it sets its own: ``penalised_raw`` sets ``fastmath=False``, so the
cost has the bits it has when it is called alone.

Examples
--------
>>> import numpy as np
>>> from bondpbc.search.evaluate import Evaluator
>>> from bondpbc.search.problem import Bump
>>> ev = Evaluator.for_plant("quarter_car", (Bump("b", 0.05, 1.0, 10.0, 1.0),), 0.0025)
>>> m = ev.evaluate(np.zeros((1, 4)))
>>> round(float(m["peak_body_velocity"][0, 0]), 3)
0.353
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from bondpbc.search._score import penalised_raw
from bondpbc.sim.linear import expm_pade13

__all__ = ["CHUNK", "W", "lane_kernel", "lane_layout"]

_FM = {"contract", "reassoc", "arcp", "nsz"}
#: lanes per block (one AVX-512 register of doubles; two AVX2 ones)
W = 8
#: steps between two bounds of the optimisers' cost (a bound costs a few steps of a block)
CHUNK = 256

# rows of the work array: every row is W values (one per lane), ``W * row + lane``
_X = 0  # 5: state and stroke
_XO = 5  # 5: the state before this step (the saturated step's start)
_ZR, _ZI = 10, 14  # 4 + 4: Wk modes, real and imaginary parts
_AP = 18  # previous body acceleration
_D = 19  # road velocity of this step
_U = 20  # the law's input of this step
_END = 21  # the lane's number of steps (as a float; -1 for padding)
_ACC = 22  # 14: _raw._RAW's sums and peaks (row 12: the settling step, see _lanes)
_ROWS = 36


def lane_layout(offsets: np.ndarray, vin: np.ndarray) -> tuple[np.ndarray, ...]:
    """``(order, steps, vin_lanes)``: the scenarios as lanes, longest first, in blocks.

    ``order[b, l]`` is the scenario of lane ``l`` of block ``b`` (``-1``: padding),
    ``steps[b, l]`` its number of steps (descending over the lanes; ``-1``: padding) and
    ``vin_lanes[b, k, l]`` its road velocity at step ``k`` (zero past its end; one row
    longer than the longest scenario, so that the last step reads a zero).

    Examples
    --------
    >>> import numpy as np
    >>> order, steps, v = lane_layout(np.array([0, 2, 5]), np.arange(5.0))
    >>> order[0, :3].tolist(), steps[0, :3].tolist(), v[0, :, :2].tolist()
    ([1, 0, -1], [3, 2, -1], [[2.0, 0.0], [3.0, 1.0], [4.0, 0.0], [0.0, 0.0]])
    """
    off = np.asarray(offsets, dtype=np.int64)
    lengths = np.diff(off)
    srt = np.argsort(-lengths, kind="stable")
    blocks = -(-srt.size // W)
    order = np.full((blocks, W), -1, dtype=np.int64)
    order.ravel()[: srt.size] = srt
    steps = np.where(order >= 0, lengths[np.maximum(order, 0)], -1).astype(np.int64)
    longest = int(lengths.max()) if lengths.size else 0
    lanes = np.zeros((blocks, longest + 1, W))
    for b in range(blocks):
        for lane in range(W):
            s = order[b, lane]
            if s >= 0:
                lanes[b, : steps[b, lane], lane] = vin[off[s] : off[s + 1]]
    return order, steps, lanes


@numba.njit(cache=True, fastmath=_FM, boundscheck=False, inline="always")
def _row(r: Any, d: float, x0: float, x1: float, x2: float, x3: float, x4: float) -> float:
    """``r[5] d + r[:5] . x``: one row of the closed-loop step."""
    return r[5] * d + r[0] * x0 + r[1] * x1 + r[2] * x2 + r[3] * x3 + r[4] * x4


@numba.njit(cache=True, boundscheck=False, inline="always")
def _wk_mode(wk: np.ndarray, i: int) -> Any:
    """Mode ``i`` of the modal Wk filter as 8 reals (lam, b0, b1, c: re, im)."""
    return (
        wk[0, i].real,
        wk[0, i].imag,
        wk[1, i].real,
        wk[1, i].imag,
        wk[2, i].real,
        wk[2, i].imag,
        wk[3, i].real,
        wk[3, i].imag,
    )


@numba.njit(cache=True, fastmath=_FM, boundscheck=False, inline="always")
def _mode(wa: np.ndarray, at: int, a: float, ap: float, m: Any) -> float:
    """A Wk mode ``m`` of one lane (its real part at ``at``, imaginary ``4 W`` further on):
    ``z = lam z + b0 a_prev + b1 a``; returns its output ``Re(c z)``.

    At the first sample the state is zero, so ``a = a_prev = 0`` and the mode stays zero
    (the general kernel skips the update there: the same values)."""
    lr, li, b0r, b0i, b1r, b1i, cr, ci = m
    zr = wa[at]
    zi = wa[at + 4 * W]
    nr = lr * zr - li * zi + b0r * ap + b1r * a
    ni = lr * zi + li * zr + b0i * ap + b1i * a
    wa[at] = nr
    wa[at + 4 * W] = ni
    return cr * nr - ci * ni


@numba.njit(cache=True, fastmath=_FM, boundscheck=False, inline="always")
def _lanes(
    wa: np.ndarray,
    k: int,
    nl: int,
    p: Any,  # 5 rows (phi[i, :5], gam[i]) of the closed-loop step
    kr: Any,  # (K, body acceleration row): 8 values
    wm: Any,  # Wk: 4 modes of (lam re, im, b0 re, im, b1 re, im, c re, im)
    sc: Any,  # dwk, 1/M, kt/static, k, lo, hi
) -> int:
    """Metrics of step ``k`` and the closed-loop step for every lane; lanes that saturate.

    Only the work array is read and written here (the road velocity is copied into its
    row first), so the compiler needs no run-time overlap checks to vectorise the loop.
    The settling step (the last ``k`` with ``|v_k| > 0.02 max |v|``) is found on the fly:
    the last ``k`` with ``|v_k| > 0.02 max_(i <= k) |v_i|`` is the same step, since
    after the overall peak the running peak is the overall one and the peak itself
    exceeds 2 % of itself (both 0 when ``v`` is identically 0)."""
    dwk, inv_m, tyre, kspring, lo, hi = sc
    m0, m1, m2, m3 = wm
    p0, p1, p2, p3, p4 = p
    k0, k1, k2, k3, r0, r1, r2, r3 = kr
    fk = float(k)
    sat = 0
    for j in range(nl):
        x0 = wa[W * _X + j]
        x1 = wa[W * (_X + 1) + j]
        x2 = wa[W * (_X + 2) + j]
        x3 = wa[W * (_X + 3) + j]
        x4 = wa[W * (_X + 4) + j]
        end = wa[W * _END + j]
        u = k0 * x0 + k1 * x1 + k2 * x2 + k3 * x3
        a = r0 * x0 + r1 * x1 + r2 * x2 + r3 * x3
        ap = wa[W * _AP + j]
        y = dwk * a
        y += _mode(wa, _ZR * W + j, a, ap, m0)
        y += _mode(wa, _ZR * W + W + j, a, ap, m1)
        y += _mode(wa, _ZR * W + 2 * W + j, a, ap, m2)
        y += _mode(wa, _ZR * W + 3 * W + j, a, ap, m3)
        wa[W * _AP + j] = a
        wa[W * _U + j] = u
        live = fk <= end  # past its end (or padding) a lane adds nothing
        w = 0.5 if fk * (end - fk) == 0.0 else 1.0  # the trapezoid's end points
        v = x0 * inv_m
        tl = tyre * x3
        force = kspring * x2
        av = abs(v)
        q = W * _ACC + j
        wa[q + W * 1] += w * v * v if live else 0.0
        wa[q + W * 3] += w * a * a if live else 0.0
        wa[q + W * 5] += w * tl * tl if live else 0.0
        wa[q + W * 8] += w * u * u if live else 0.0
        wa[q + W * 13] += w * y * y if live else 0.0
        pv = max(wa[q], av if live else 0.0)
        wa[q] = pv
        wa[q + W * 12] = fk if (live and av > 0.02 * pv) else wa[q + W * 12]
        wa[q + W * 2] = max(wa[q + W * 2], abs(a) if live else 0.0)
        wa[q + W * 4] = max(wa[q + W * 4], abs(x2 + x4) if live else 0.0)
        wa[q + W * 6] = max(wa[q + W * 6], abs(tl) if live else 0.0)
        wa[q + W * 7] = max(wa[q + W * 7], abs(u) if live else 0.0)
        wa[q + W * 9] = max(wa[q + W * 9], abs(x4) if live else 0.0)
        wa[q + W * 10] = max(wa[q + W * 10], abs(force) if live else 0.0)
        wa[q + W * 11] = max(wa[q + W * 11], abs(u * force) if live else 0.0)
        d = wa[W * _D + j]
        wa[W * _XO + j] = x0
        wa[W * (_XO + 1) + j] = x1
        wa[W * (_XO + 2) + j] = x2
        wa[W * (_XO + 3) + j] = x3
        wa[W * (_XO + 4) + j] = x4
        wa[W * _X + j] = _row(p0, d, x0, x1, x2, x3, x4)
        wa[W * (_X + 1) + j] = _row(p1, d, x0, x1, x2, x3, x4)
        wa[W * (_X + 2) + j] = _row(p2, d, x0, x1, x2, x3, x4)
        wa[W * (_X + 3) + j] = _row(p3, d, x0, x1, x2, x3, x4)
        wa[W * (_X + 4) + j] = _row(p4, d, x0, x1, x2, x3, x4)
        out = (u < lo) | (u > hi)
        sat += 1 if (out and fk < end) else 0
    return sat


@numba.njit(cache=True, boundscheck=False, inline="always")
def _live(order: np.ndarray, b: int) -> int:
    """Lanes of block ``b`` holding a scenario (they come first): the lanes stepped.

    A block of two bumps steps two lanes, not eight padding ones as well (the same
    arithmetic per lane; ~18 % less time on such a block)."""
    n = 0
    for j in range(W):
        n += 1 if order[b, j] >= 0 else 0
    return n


@numba.njit(cache=True, fastmath=_FM, boundscheck=False, inline="always")
def _saturated(
    wa: np.ndarray,
    k: int,
    phi_ol: np.ndarray,
    gu: np.ndarray,
    gv: np.ndarray,
    lo: float,
    hi: float,
) -> None:
    """The slow path: lanes outside the bound take the saturated open-loop step.

    Inlined (as the step itself): called, it took the seven words of each of its array
    arguments on the stack at every saturated step (the same arithmetic either way)."""
    for j in range(W):
        u = wa[W * _U + j]
        if lo <= u <= hi or not float(k) < wa[W * _END + j]:
            continue
        us = min(max(u, lo), hi)
        d = wa[W * _D + j]
        for i in range(5):
            acc = gu[i] * us + gv[i] * d
            for q in range(5):
                acc += phi_ol[i, q] * wa[W * (_XO + q) + j]
            wa[W * (_X + i) + j] = acc


@numba.njit(cache=True, boundscheck=False)
def _publish(wa: np.ndarray, order: np.ndarray, b: int, dt: float, raw: np.ndarray, c: int) -> None:
    """Block ``b``'s sums and peaks so far into ``raw[c]`` (its scenarios' rows)."""
    for j in range(W):
        s = order[b, j]
        if s < 0:
            continue
        q = W * _ACC + j
        for i in range(14):
            raw[c, s, i] = wa[q + W * i]
        raw[c, s, 12] = wa[q + W * 12] * dt


@numba.njit(cache=True, fastmath=_FM, boundscheck=False)
def lane_kernel(
    acl: np.ndarray,  # (C, 6, 6): [[A + Bu K, 0, Bv], [K, 0, 0], [0, 0, 0]] * dt
    gains: np.ndarray,  # (C, 4) law rows
    plant: Any,  # (phi_ol (5, 5) open loop + stroke, gu_ol (5,), gv_ol (5,), arow (4,)
    #              body acceleration row of A / M, consts: 1/M, kt/static, k, lo, hi, dt)
    lanes: Any,  # (order (B, W) scenario of each lane, -1: padding; steps (B, W) of each
    #              lane, descending; vin (B, longest + 1, W); wk (5, 4) complex: lam, b0,
    #              b1, c, d of the modal Wk filter)
    stages: Any,  # (blocks (G,) in run order, done (G + 1, S): finished before each, all)
    score: Any,  # penalised_raw's (T, prim, prim_idx, cons, limits, ptr, idx)
    f: float,  # the primary objective when given (NaN: from the simulation)
    zeta: float,  # the certificate's smallest damping ratio
    penalty: float,
    above: float,  # a bound above this is answer enough
    chunk: int,  # steps between two bounds
    out: np.ndarray,  # (C, S, 14) zeros: the raw quantities of _raw._RAW
) -> np.ndarray:
    """Every candidate's raw sums and peaks into ``out``; ``(C,)`` their penalised costs.

    A candidate's blocks run in the order of ``stages``; every ``chunk`` steps (and at
    each block's end) its sums and peaks so far are written to ``out`` and
    :func:`bondpbc.search._score.penalised_raw` of them taken: a lower bound of its cost
    (see the module's docstring); once the bound exceeds ``above`` the candidate stops
    there (its cost: that bound; its sums: partial).  ``above = inf``: every scenario
    is run to its end and the cost is exact.

    Examples
    --------
    >>> lane_kernel.__name__
    'lane_kernel'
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
    costs = np.empty(acl.shape[0])
    for c in range(acl.shape[0]):
        e = expm_pade13(acl[c])
        p = (
            (e[0, 0], e[0, 1], e[0, 2], e[0, 3], e[0, 4], e[0, 5]),
            (e[1, 0], e[1, 1], e[1, 2], e[1, 3], e[1, 4], e[1, 5]),
            (e[2, 0], e[2, 1], e[2, 2], e[2, 3], e[2, 4], e[2, 5]),
            (e[3, 0], e[3, 1], e[3, 2], e[3, 3], e[3, 4], e[3, 5]),
            (e[4, 0], e[4, 1], e[4, 2], e[4, 3], e[4, 4], e[4, 5]),
        )
        g = gains[c]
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
                _publish(wa, order, b, dt, out, c)
                mask = done[stage + 1] if k > nk else done[stage]
                v = penalised_raw(
                    out, c, dt, T, mask, f, prim, prim_idx, cons, limits, ptr, idx, zeta, penalty
                )
                if v > above:
                    break
            if v > above:
                break
        costs[c] = v
    return costs
