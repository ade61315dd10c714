"""The closed-loop field and its Jacobian on ``[x; w]`` for the compiled RODAS (internal).

A system's kernel ``K`` (:data:`~bondpbc.sim._kernels.KERNEL_SIG`) gives the plant field,
its Jacobian and the feedback law; here they are assembled with the linear input
generator ``w' = Aw w, u = Cw w`` and the clipped law into the closed loop's field
(:func:`_rhs`) and its exact Jacobian (:func:`_jac`), as :func:`bondpbc.sim._numba.rodas`
integrates them.

numba keys the on-disk cache of :func:`bondpbc.sim._numba.rodas` on ``_numba.py`` alone
(these helpers are compiled into it): after editing this file, update
``_numba._HELPERS_SHA256`` (a test says to, with the new value).

Examples
--------
>>> import numpy as np
>>> from bondpbc.sim._interp import program_kernel
>>> import sympy as sp
>>> X, U, P = sp.IndexedBase("X"), sp.IndexedBase("U"), sp.IndexedBase("P")
>>> k = program_kernel([sp.Symbol("t"), X, U, P], [[], [], [], [-X[0] + U[0]]], npar=0)
>>> y = np.array([1.0, 3.0])  # x = 1, generator state w = 3, u = w
>>> out = np.zeros(2)
>>> ws = (np.zeros(2), np.zeros(1), np.zeros(1), np.zeros(3))
>>> _rhs(k, 1, 1, 0, np.zeros(0, np.int64), 0.0, y, k.params(np.zeros((1, 0)))[0],
...      np.array([[-1.0]]), np.array([[1.0]]), np.zeros(0), np.zeros(0), out, ws)
>>> out  # x' = -x + w, w' = -w
array([ 2., -3.])
"""

from __future__ import annotations

import numpy as np

from bondpbc.sim._jit import njit_cached

__all__: list[str] = []


# The helpers are inlined into the integration loop at numba IR level (inline="always"):
# called, not inlined, they made the warm integration ~35 % slower (traction 0.137 against
# 0.101 ms, interleaved runs at load 4-5; the same as measured before the stages were one
# loop), for 3.5 CPU s less one-off compilation (5.8 against 9.3 s).  With RODAS's stages
# in one loop (``_numba._rodas_core``) ``_rhs`` is inlined 5 times, not 9.
@njit_cached(error_model="numpy", inline="always")
def _inputs(K, n, m, nc, cidx, t, y, P, Cw, lo, hi, u, mask, lr):  # type: ignore[no-untyped-def]  # pragma: no cover
    nw = y.shape[0] - n
    for i in range(m):
        s = 0.0
        for j in range(nw):
            s += Cw[i, j] * y[n + j]
        u[i] = s
    if nc > 0:
        K(2, t, y, u, P, lr)
        for k in range(nc):
            v = lr[k]
            mk = 1.0
            if v < lo[k]:
                v = lo[k]
                mk = 0.0
            elif v > hi[k]:
                v = hi[k]
                mk = 0.0
            u[cidx[k]] = v
            mask[k] = mk


@njit_cached(error_model="numpy", inline="always")
def _rhs(K, n, m, nc, cidx, t, y, P, Aw, Cw, lo, hi, out, ws):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Closed-loop field on ``[x; w]``; ``ws`` = (u, mask, lr, fr) scratch."""
    u = ws[0]
    nw = y.shape[0] - n
    for i in range(m):
        s = 0.0
        for j in range(nw):
            s += Cw[i, j] * y[n + j]
        u[i] = s
    for k in range(nc):
        u[m + k] = lo[k]
        u[m + nc + k] = hi[k]
    K(3, t, y, u, P, out)
    for i in range(nw):
        s = 0.0
        for j in range(nw):
            s += Aw[i, j] * y[n + j]
        out[n + i] = s


@njit_cached(error_model="numpy", inline="always")
def _jac(K, n, m, nc, cidx, t, y, P, Aw, Cw, lo, hi, J, dfdt, ws, wj):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Exact Jacobian of the closed loop (and df/dt); finite differences only where the
    symbolic one is not finite (removable singularities such as |v|^a/|v| at v = 0)."""
    u, mask, lr, fr = ws
    jr, f0, f1, yp = wj
    N = y.shape[0]
    nw = N - n
    _inputs(K, n, m, nc, cidx, t, y, P, Cw, lo, hi, u, mask, lr)
    K(0, t, y, u, P, fr)
    K(1, t, y, u, P, jr)
    for i in range(n):
        for j in range(n):
            s = jr[i * n + j]
            for k in range(nc):
                s += jr[n * n + i * m + cidx[k]] * mask[k] * lr[nc + k * n + j]
            J[i, j] = s
        for q in range(nw):
            s = 0.0
            for r in range(m):
                s += jr[n * n + i * m + r] * Cw[r, q]
            J[i, n + q] = s
        dfdt[i] = fr[n + i]
    for i in range(nw):
        dfdt[n + i] = 0.0
        for q in range(n):
            J[n + i, q] = 0.0
        for q in range(nw):
            J[n + i, n + q] = Aw[i, q]
    done = False
    for j in range(n):
        ok = True
        for i in range(n):
            if not np.isfinite(J[i, j]):
                ok = False
        if ok:
            continue
        if not done:
            _rhs(K, n, m, nc, cidx, t, y, P, Aw, Cw, lo, hi, f0, ws)
            done = True
        for i in range(N):
            yp[i] = y[i]
        dj = 1e-7 * max(1.0, abs(y[j]))
        yp[j] += dj
        _rhs(K, n, m, nc, cidx, t, yp, P, Aw, Cw, lo, hi, f1, ws)
        for i in range(n):
            J[i, j] = (f1[i] - f0[i]) / dj
    for i in range(n):
        if not np.isfinite(dfdt[i]):
            dfdt[i] = 0.0
