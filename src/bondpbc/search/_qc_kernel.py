"""The quarter-car evaluation kernel with its sizes fixed: 4 plant states, 4 Wk modes.

The same recurrences as :func:`bondpbc.search._general_kernel.general_kernel` (one candidate's exact
zero-order-hold closed loop, the saturated open-loop step, the modal Wk filter and the
metrics' running sums), written on scalars so that the state, the stroke and the Wk
modes live in registers instead of small heap arrays: the state update is a chain of
fixed-length dot products the compiler fully unrolls.  Used by
:meth:`bondpbc.search.evaluate.Evaluator.evaluate` whenever the plant has 4 states and Wk
4 modes (the quarter car); any other size takes the general kernel.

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

import numba
import numpy as np

from bondpbc.sim.linear import expm_pade13

__all__ = ["fixed_kernel"]

_FM = {"contract", "reassoc", "arcp", "nsz"}


@numba.njit(cache=True, fastmath=_FM, boundscheck=False, inline="always")
def _dot5(p: np.ndarray, i: int, x0: float, x1: float, x2: float, x3: float, x4: float) -> float:
    return p[i, 0] * x0 + p[i, 1] * x1 + p[i, 2] * x2 + p[i, 3] * x3 + p[i, 4] * x4


@numba.njit(cache=True, fastmath=_FM, boundscheck=False)
def fixed_kernel(
    acl: np.ndarray,  # (C, 6, 6): [[A + Bu K, 0, Bv], [K, 0, 0], [0, 0, 0]] * dt
    gains: np.ndarray,  # (C, 4) law rows
    phi_ol: np.ndarray,  # (5, 5) open loop + stroke
    gu_ol: np.ndarray,  # (5,)
    gv_ol: np.ndarray,  # (5,)
    arow: np.ndarray,  # (4,) body acceleration row of A / M
    vin: np.ndarray,  # all scenarios' inputs, concatenated
    offsets: np.ndarray,  # (S + 1,) start of each scenario in vin
    wk: np.ndarray,  # (5, 4) complex: lam, b0, b1, c, d of the modal Wk filter
    consts: np.ndarray,  # 1/M, kt/static, k, lo, hi, dt
    out: np.ndarray,  # (C, S, 14): the raw quantities of _raw._RAW
) -> None:
    """Fill ``out`` with every scenario's raw sums and peaks for every candidate.

    Examples
    --------
    >>> fixed_kernel.__name__
    'fixed_kernel'
    """
    inv_m, tyre, kspring = consts[0], consts[1], consts[2]
    lo, hi, dt = consts[3], consts[4], consts[5]
    dwk = wk[4, 0].real
    l0, l1, l2, l3 = wk[0, 0], wk[0, 1], wk[0, 2], wk[0, 3]
    b00, b01, b02, b03 = wk[1, 0], wk[1, 1], wk[1, 2], wk[1, 3]
    b10, b11, b12, b13 = wk[2, 0], wk[2, 1], wk[2, 2], wk[2, 3]
    c0, c1, c2, c3 = wk[3, 0], wk[3, 1], wk[3, 2], wk[3, 3]
    r0, r1, r2, r3 = arow[0], arow[1], arow[2], arow[3]
    longest = 0
    for s in range(offsets.shape[0] - 1):
        longest = max(longest, offsets[s + 1] - offsets[s])
    vabs = np.zeros(longest + 1)
    for c in range(acl.shape[0]):
        e = expm_pade13(acl[c])
        phi = e[:5, :5].copy()
        gam = e[:5, 5].copy()
        k0, k1, k2, k3 = gains[c, 0], gains[c, 1], gains[c, 2], gains[c, 3]
        for s in range(offsets.shape[0] - 1):
            v0 = offsets[s]
            steps = offsets[s + 1] - v0
            x0 = x1 = x2 = x3 = x4 = 0.0
            z0 = z1 = z2 = z3 = 0j
            pv = ssv = pa = ssa = ptr = sst = ptt = pu = ssu = pst = pf = pp = ssw = 0.0
            a_prev = 0.0
            for k in range(steps + 1):
                u = k0 * x0 + k1 * x1 + k2 * x2 + k3 * x3
                a = r0 * x0 + r1 * x1 + r2 * x2 + r3 * x3
                if k > 0:
                    z0 = l0 * z0 + b00 * a_prev + b10 * a
                    z1 = l1 * z1 + b01 * a_prev + b11 * a
                    z2 = l2 * z2 + b02 * a_prev + b12 * a
                    z3 = l3 * z3 + b03 * a_prev + b13 * a
                y = dwk * a + (c0 * z0).real + (c1 * z1).real + (c2 * z2).real + (c3 * z3).real
                a_prev = a
                v = x0 * inv_m
                travel = x2 + x4
                tl = tyre * x3
                force = kspring * x2
                w = 0.5 if (k == 0 or k == steps) else 1.0
                ssv += w * v * v
                ssa += w * a * a
                sst += w * tl * tl
                ssu += w * u * u
                ssw += w * y * y
                vabs[k] = abs(v)
                pv = max(pv, abs(v))
                pa = max(pa, abs(a))
                ptr = max(ptr, abs(travel))
                ptt = max(ptt, abs(tl))
                pu = max(pu, abs(u))
                pst = max(pst, abs(x4))
                pf = max(pf, abs(force))
                pp = max(pp, abs(u * force))
                if k == steps:
                    break
                d = vin[v0 + k]
                if lo <= u <= hi:
                    y0 = gam[0] * d + _dot5(phi, 0, x0, x1, x2, x3, x4)
                    y1 = gam[1] * d + _dot5(phi, 1, x0, x1, x2, x3, x4)
                    y2 = gam[2] * d + _dot5(phi, 2, x0, x1, x2, x3, x4)
                    y3 = gam[3] * d + _dot5(phi, 3, x0, x1, x2, x3, x4)
                    y4 = gam[4] * d + _dot5(phi, 4, x0, x1, x2, x3, x4)
                else:
                    us = min(max(u, lo), hi)
                    y0 = gu_ol[0] * us + gv_ol[0] * d + _dot5(phi_ol, 0, x0, x1, x2, x3, x4)
                    y1 = gu_ol[1] * us + gv_ol[1] * d + _dot5(phi_ol, 1, x0, x1, x2, x3, x4)
                    y2 = gu_ol[2] * us + gv_ol[2] * d + _dot5(phi_ol, 2, x0, x1, x2, x3, x4)
                    y3 = gu_ol[3] * us + gv_ol[3] * d + _dot5(phi_ol, 3, x0, x1, x2, x3, x4)
                    y4 = gu_ol[4] * us + gv_ol[4] * d + _dot5(phi_ol, 4, x0, x1, x2, x3, x4)
                x0, x1, x2, x3, x4 = y0, y1, y2, y3, y4
            last = 0
            thr = 0.02 * pv
            for k in range(steps + 1):
                if vabs[k] > thr:
                    last = k
            out[c, s, 0] = pv
            out[c, s, 1] = ssv
            out[c, s, 2] = pa
            out[c, s, 3] = ssa
            out[c, s, 4] = ptr
            out[c, s, 5] = sst
            out[c, s, 6] = ptt
            out[c, s, 7] = pu
            out[c, s, 8] = ssu
            out[c, s, 9] = pst
            out[c, s, 10] = pf
            out[c, s, 11] = pp
            out[c, s, 12] = last * dt
            out[c, s, 13] = ssw
