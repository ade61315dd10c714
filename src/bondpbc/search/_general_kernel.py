"""The general-size evaluation kernel of :class:`~bondpbc.search.evaluate.Evaluator`.

Any plant size and Wk order, the recurrences the module docstring of
:mod:`bondpbc.search.evaluate` describes, one candidate and one scenario at a time on
small arrays: the reference the fixed-size (:mod:`bondpbc.search._qc_kernel`) and lane
(:mod:`bondpbc.search._qc_lanes`) kernels are checked against, and the kernel of every
plant other than the quarter car.

Examples
--------
>>> general_kernel.__name__
'general_kernel'
"""

from __future__ import annotations

import numba
import numpy as np

from bondpbc.sim.linear import expm_pade13

__all__ = ["general_kernel"]


@numba.njit(cache=True, fastmath={"contract", "reassoc", "arcp", "nsz"}, boundscheck=False)
def general_kernel(
    acl: np.ndarray,  # (C, n2, n2): [[A + Bu K, 0, Bv], [K, 0, 0], [0, 0, 0]] * dt
    gains: np.ndarray,  # (C, n) law rows
    phi_ol: np.ndarray,  # (n1, n1) open loop + stroke
    gu_ol: np.ndarray,  # (n1,)
    gv_ol: np.ndarray,  # (n1,)
    arow: np.ndarray,  # (n,) body acceleration row of A / M
    vin: np.ndarray,  # all scenarios' inputs, concatenated
    offsets: np.ndarray,  # (S + 1,) start of each scenario in vin
    wk: np.ndarray,  # (5, modes) complex: lam, b0, b1, c, d of the modal Wk filter
    consts: np.ndarray,  # 1/M, kt/static, k, lo, hi, dt
    out: np.ndarray,  # (C, S, 14): _raw._RAW
) -> None:
    """Fill ``out`` with every scenario's raw sums and peaks for every candidate.

    Examples
    --------
    >>> general_kernel.__name__
    'general_kernel'
    """
    n2 = acl.shape[1]
    n1 = n2 - 1
    n = n1 - 1
    inv_m, tyre, kspring = consts[0], consts[1], consts[2]
    lo, hi, dt = consts[3], consts[4], consts[5]
    dwk = wk[4, 0].real
    nm = wk.shape[1]
    longest = 0
    for s in range(offsets.shape[0] - 1):
        longest = max(longest, offsets[s + 1] - offsets[s])
    for c in range(acl.shape[0]):
        x = np.zeros(n1)
        xn = np.zeros(n1)
        z = np.zeros(nm, dtype=np.complex128)
        vabs = np.zeros(longest + 1)
        e = expm_pade13(acl[c])
        phi = e[:n1, :n1].copy()
        gam = e[:n1, n1].copy()
        for s in range(offsets.shape[0] - 1):
            v0 = offsets[s]
            steps = offsets[s + 1] - v0
            x[:] = 0.0
            z[:] = 0.0
            pv = ssv = pa = ssa = ptr = sst = ptt = pu = ssu = pst = pf = pp = ssw = 0.0
            a_prev = 0.0
            for k in range(steps + 1):
                u = 0.0
                a = 0.0
                for i in range(n):
                    u += gains[c, i] * x[i]
                    a += arow[i] * x[i]
                y = dwk * a
                for i in range(nm):
                    if k > 0:
                        z[i] = wk[0, i] * z[i] + wk[1, i] * a_prev + wk[2, i] * a
                    y += (wk[3, i] * z[i]).real
                a_prev = a
                v = x[0] * inv_m
                travel = x[2] + x[n]
                tl = tyre * x[3]
                force = kspring * x[2]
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
                pst = max(pst, abs(x[n]))
                pf = max(pf, abs(force))
                pp = max(pp, abs(u * force))
                if k == steps:
                    break
                d = vin[v0 + k]
                if lo <= u <= hi:
                    for i in range(n1):
                        acc = gam[i] * d
                        for j in range(n1):
                            acc += phi[i, j] * x[j]
                        xn[i] = acc
                else:
                    us = min(max(u, lo), hi)
                    for i in range(n1):
                        acc = gu_ol[i] * us + gv_ol[i] * d
                        for j in range(n1):
                            acc += phi_ol[i, j] * x[j]
                        xn[i] = acc
                x[:] = xn
            last = 0
            thr = 0.02 * pv
            for k in range(steps + 1):
                if vabs[k] > thr:
                    last = k
            vals = (pv, ssv, pa, ssa, ptr, sst, ptt, pu, ssu, pst, pf, pp, last * dt, ssw)
            for i in range(len(vals)):
                out[c, s, i] = vals[i]
