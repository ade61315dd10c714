"""The penalised cost of one candidate straight from the kernel's raw sums, compiled.

:meth:`bondpbc.search.runner._Runner.penalised` of :meth:`~bondpbc.search.runner._Runner.score`
of :meth:`~bondpbc.search.evaluate.Evaluator.evaluate` builds every metric of every
scenario as small numpy arrays and dictionaries; an optimiser needs one number.
:func:`penalised_raw` computes that number from the raw ``(C, S, 14)`` array with the
same floating-point operations in the same order: a metric is the raw value or
``sqrt(value * dt / T)`` (infinite where any raw value of the scenario is not finite), a
mean is numpy's pairwise sum divided by the count, then the penalty of
:data:`bondpbc.search.runner.PENALTY` per relative violation, limit by limit.  So with
every scenario simulated it returns the Python path's bits.

With some scenarios not simulated yet (their raw values zero) it returns a lower bound
of the cost: every metric is a magnitude (at least zero), a mean or maximum over the
scenarios with zeros in place of the missing values is at most the true one, a ``min``
limit is taken over the simulated scenarios only (at least the true minimum; skipped
while none is simulated or while it is not finite), and the penalised cost grows with the
objective and with each violation (rounding is monotone, so the bound holds in floating
point too).

Examples
--------
>>> import numpy as np
>>> bool(_pairwise(np.arange(10.0), np.arange(10)) == np.arange(10.0)[None].sum(axis=1)[0])
True
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["penalised_raw"]

_BLOCK = 128  # numpy's pairwise summation block


@numba.njit(cache=True, boundscheck=False, fastmath=False)  # also when a fast-math kernel calls it
def _pairwise(v: np.ndarray, idx: np.ndarray) -> float:  # pragma: no cover (compiled)
    """numpy's pairwise sum of ``v[idx]`` (its unrolled blocks of 8, its split above 128)."""
    n = idx.shape[0]
    if n < 8:
        s = 0.0
        for i in range(n):
            s += v[idx[i]]
        return s
    if n <= _BLOCK:
        r0, r1, r2, r3 = v[idx[0]], v[idx[1]], v[idx[2]], v[idx[3]]
        r4, r5, r6, r7 = v[idx[4]], v[idx[5]], v[idx[6]], v[idx[7]]
        i = 8
        while i < n - (n % 8):
            r0 += v[idx[i]]
            r1 += v[idx[i + 1]]
            r2 += v[idx[i + 2]]
            r3 += v[idx[i + 3]]
            r4 += v[idx[i + 4]]
            r5 += v[idx[i + 5]]
            r6 += v[idx[i + 6]]
            r7 += v[idx[i + 7]]
            i += 8
        s = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
        while i < n:
            s += v[idx[i]]
            i += 1
        return s
    n2 = n // 2
    n2 -= n2 % 8
    return _pairwise(v, idx[:n2]) + _pairwise(v, idx[n2:])


@numba.njit(cache=True, boundscheck=False, fastmath=False)  # also when a fast-math kernel calls it
def _column(
    raw: np.ndarray, c: int, col: int, rms: bool, dt: float, T: np.ndarray
) -> np.ndarray:  # pragma: no cover (compiled)
    """One metric of candidate ``c`` on every scenario (the evaluator's arithmetic)."""
    S = raw.shape[1]
    out = np.empty(S)
    for s in range(S):
        v = raw[c, s, col]
        if rms:
            v = math.sqrt(v * dt / T[s])
        for i in range(raw.shape[2]):
            if not math.isfinite(raw[c, s, i]):
                v = math.inf
                break
        out[s] = v
    return out


@numba.njit(cache=True, boundscheck=False, fastmath=False)  # also when a fast-math kernel calls it
def penalised_raw(
    raw: np.ndarray,  # (C, S, 14) the kernel's sums and peaks
    c: int,  # the candidate
    dt: float,
    T: np.ndarray,  # (S,) durations
    done: np.ndarray,  # (S,) bool: scenarios simulated
    f: float,  # the primary objective when given (NaN: from raw)
    prim: np.ndarray,  # (col, rms, mean) of the primary objective
    prim_idx: np.ndarray,  # its scenarios
    cons: np.ndarray,  # (K, 3) int: col (-1: damping ratio), rms, bound is max
    limits: np.ndarray,  # (K,) float
    ptr: np.ndarray,  # (K + 1,) offsets of each limit's scenarios in idx
    idx: np.ndarray,  # the limits' scenarios, one after the other
    zeta: float,  # the smallest damping ratio (the certificate's eigenvalues)
    penalty: float,
) -> float:  # pragma: no cover (compiled)
    """The penalised cost (every scenario ``done``), else a lower bound of it."""
    exact = True
    for s in range(done.shape[0]):
        exact = exact and done[s]
    if math.isnan(f):
        v = _column(raw, c, prim[0], prim[1] == 1, dt, T)
        if prim[2] == 1:
            f = _pairwise(v, prim_idx) / prim_idx.shape[0]
        else:
            f = -math.inf
            for i in prim_idx:
                f = max(f, v[i])
    if not math.isfinite(f):
        return 1e6
    pen = 0.0
    for k in range(cons.shape[0]):
        lim = limits[k]
        is_max = cons[k, 2] == 1
        if cons[k, 0] < 0:
            x = zeta
        else:
            v = _column(raw, c, cons[k, 0], cons[k, 1] == 1, dt, T)
            if is_max:
                x = -math.inf
                for j in range(ptr[k], ptr[k + 1]):
                    x = max(x, v[idx[j]])
            else:  # over the scenarios simulated: at least the true minimum
                x = math.inf
                seen = False
                for j in range(ptr[k], ptr[k + 1]):
                    if done[idx[j]]:
                        x = min(x, v[idx[j]])
                        seen = True
                if not seen or not (exact or math.isfinite(x)):
                    continue
        if not math.isfinite(x):
            return 1e6
        gap = (x - lim) if is_max else (lim - x)
        pen += max(0.0, gap) / max(abs(lim), 1e-9)
    return f * (1.0 + penalty * pen) + penalty * pen
