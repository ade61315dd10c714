"""Exact outputs of one linear loop on a group of scenarios, with no code of its own to
compile (internal; :func:`bondpbc.sim.metrics.suspension_metrics_batch` uses it).

The method of :func:`bondpbc.sim.batch.simulate_batch` (scenarios of one group as the
columns of ``Z``, ``z = [x; w; 1]`` stepped by ``expm(M h)`` over the union of output
times and breakpoints, generator rows reset at each breakpoint; peaks refined between
samples on the exact local solution), written with NumPy around the compiled pieces the
exact solver already has (:func:`bondpbc.sim._expm._expm_blocks` for the step matrices,
:func:`bondpbc.sim._peak.taylor_peak` for the peaks), so that a first run compiles
nothing new for it (``simulate_batch``'s own kernels cost ~15 CPU s to compile).

Examples
--------
>>> import numpy as np
>>> from bondpbc.sim import HalfSineBump
>>> from bondpbc.sim.batch import LinearLoop, simulate_batch
>>> lp = LinearLoop([[0.0, 1.0], [-40.0, -2.0]], [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]],
...                 ("q",))
>>> te = np.linspace(0.0, 5.0, 501)
>>> Y, pk = exact_outputs(lp, [{"d0": HalfSineBump(0.05, 1.0, 2.0)}], te, [0])
>>> ref = simulate_batch(lp, [HalfSineBump(0.05, 1.0, 2.0)], 5.0, keep="outputs")
>>> bool(np.allclose(Y[0], ref.y[0, 0], rtol=0, atol=1e-15)), Y.shape, pk.shape
(True, (1, 501, 1), (1, 1))
>>> bool(abs(pk[0, 0] - ref.peak[0, 0, 0]) < 1e-15)
True
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from bondpbc.sim._expm import _expm_blocks, expm_pade13
from bondpbc.sim._peak import taylor_peak
from bondpbc.sim.batch_groups import Group, augmented, build_groups
from bondpbc.sim.inputs import Signal

__all__ = ["exact_outputs"]


def _interval_peak(M: np.ndarray, z: np.ndarray, w: np.ndarray, h: float) -> float:
    """Largest ``|w . expm(M s) z|`` for ``s`` in ``[0, h]`` (as ``sim.batch_kernels``)."""
    _, v, ok = taylor_peak(M, z, w, 0.0, 0.0, h)
    if ok:
        return abs(v)
    ns = math.ceil(float(np.abs(M).sum(axis=0).max()) * h / 4.0) + 1
    hs = h / ns
    Es = expm_pade13(np.ascontiguousarray(M * hs))
    zz = z.copy()
    best = 0.0
    for _ in range(ns):
        _, v, ok = taylor_peak(M, zz, w, 0.0, 0.0, hs)
        best = max(best, abs(v))
        zz = Es @ zz
    return best


def _candidates(a: np.ndarray) -> list[int]:
    """The largest sample and up to three largest local maxima within 80 % of it
    (:meth:`bondpbc.sim.result.SimResult.peak`'s candidates, ties to the earlier)."""
    kbest = int(np.argmax(a))
    best = a[kbest]
    inner = np.flatnonzero((a[1:-1] >= a[:-2]) & (a[1:-1] >= a[2:]) & (a[1:-1] >= 0.8 * best)) + 1
    top = inner[np.argsort(-a[inner], kind="stable")[:3]]
    return [kbest, *(int(k) for k in top if k != kbest)]


def _group(
    lp: Any, g: Group, te: np.ndarray, peaks: Sequence[int]
) -> tuple[np.ndarray, np.ndarray]:
    """Outputs ``(S, K, outputs)`` and peaks ``(S, len(peaks))`` of one group."""
    n, nw = lp.n, g.nw
    Ms, Wz, has_c = augmented(lp, g)
    N = Ms.shape[1]
    Es = np.empty((len(g.step_type), N, N))
    for i, (t, h) in enumerate(zip(g.step_type, g.step_h, strict=True)):
        Es[i] = _expm_blocks(np.ascontiguousarray(Ms[t] * h), n)
    S = len(g.members)
    z = np.zeros((N, S))
    z[:n] = lp.x0[:, None]
    if has_c:
        z[N - 1] = 1.0
    nu = len(g.U)
    Zp = np.empty((nu, N, S))  # z at every union point, after its reset
    Zp[0] = z
    reset = g.reset_at.tolist()
    eidx = g.eidx.tolist()
    if reset[0] >= 0:
        Zp[0, n : n + nw] = g.W0[reset[0]]
    for j in range(nu - 1):
        np.matmul(Es[eidx[j]], Zp[j], out=Zp[j + 1])
        r = reset[j + 1]
        if r >= 0:
            Zp[j + 1, n : n + nw] = g.W0[r]
    K = len(te)
    Y = np.empty((K, lp.k, S))
    for p in range(len(Ms)):
        rows = np.flatnonzero(g.rowtype == p)
        if len(rows):
            Y[rows] = np.einsum("oi,kis->kos", Wz[p], Zp[g.row_u[rows]])
    pk = np.empty((S, len(peaks)))
    for c, o in enumerate(peaks):
        for s in range(S):
            a = np.abs(Y[:, o, s])
            val = float(a.max())
            if K >= 3:
                for k in _candidates(a):
                    j0, j1 = g.row_u[max(k - 1, 0)], g.row_u[min(k + 1, K - 1)]
                    for j in range(j0, j1):
                        h = float(g.U[j + 1] - g.U[j])
                        if h > 0.0:
                            p = g.ptype[j]
                            zj = np.ascontiguousarray(Zp[j, :, s])
                            val = max(val, _interval_peak(Ms[p], zj, Wz[p, o], h))
            pk[s, c] = val
    return Y.transpose(2, 0, 1), pk


def exact_outputs(
    lp: Any,
    scenarios: Sequence[Mapping[str, Signal]],
    te: np.ndarray,
    peaks: Sequence[int],
) -> tuple[np.ndarray, np.ndarray]:
    """Outputs of :class:`~bondpbc.sim.batch_loop.LinearLoop` ``lp`` on every scenario.

    Parameters
    ----------
    lp
        The loop.
    scenarios
        Each a mapping of every disturbance name of ``lp`` -> Signal with a linear
        generator (bumps, ISO 8608 roads, steps, tables, constants).
    te
        Output times, from 0, uniform.
    peaks
        Output indices whose peak of the continuous trajectory is wanted.

    Returns
    -------
    Y, peak
        ``(scenarios, times, outputs)`` and ``(scenarios, len(peaks))``.

    Examples
    --------
    See the module docstring.
    """
    names = tuple(lp.disturbance_names)
    Y = np.empty((len(scenarios), len(te), lp.k))
    pk = np.empty((len(scenarios), len(peaks)))
    for g in build_groups(scenarios, names, te):
        Yg, pg = _group(lp, g, te, list(peaks))
        Y[g.members] = Yg
        pk[g.members] = pg
    return Y, pk
