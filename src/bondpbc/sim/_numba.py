"""The compiled RODAS integrator of the closed loop (internal).

The integrator, the closed-loop assembly and the linear algebra are compiled once (and
cached on disk); a system contributes one small kernel with a fixed signature
(:mod:`bondpbc.sim._kernels`, whose names are re-exported here), passed to
:func:`rodas` as a first-class function.  The closed loop's field and Jacobian on
``[x; w]`` are :mod:`bondpbc.sim._rodas_field`'s.

The RODAS coefficients (:mod:`bondpbc.sim._rodas_tab`) are the published ones of Hairer
& Wanner (*Solving Ordinary Differential Equations II*, 2nd ed., 1996, section VI.4;
their ``rodas.f`` with ``METH = 1``), with the step-size controller and dense output of
that code.

Examples
--------
>>> import numpy as np
>>> import sympy as sp
>>> from bondpbc.sim._numba import kernel
>>> X = sp.IndexedBase("X")
>>> k = kernel([sp.Symbol("t"), X, sp.IndexedBase("U"), sp.IndexedBase("P")],
...            [[X[0] ** 2, sp.Integer(3)], [], [], []])
>>> out = np.zeros(2)
>>> k(0, 0.0, np.array([2.0]), np.zeros(1), np.zeros(1), out)
>>> out
array([4., 3.])
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import types

from bondpbc.sim import _rodas_tab as T
from bondpbc.sim._jit import njit_cached
from bondpbc.sim._kernels import KERNEL_SIG, Kernel, kernel
from bondpbc.sim._kernels import _hoist as _hoist  # re-exported (sim._interp)
from bondpbc.sim._kernels import _tuple_fn as _tuple_fn  # re-exported
from bondpbc.sim._rodas_field import _jac, _rhs
from bondpbc.sim._rodas_tab import _RODAS_SIG, _borrow, _lu, _solve

__all__ = ["KERNEL_SIG", "Kernel", "dense_eval", "kernel", "rodas"]

#: the modules compiled into :func:`rodas` besides this one, and the sha256 of their
#: contents: numba keys rodas's on-disk cache on this file alone, so an edit there must
#: edit this file too (``tests/test_rodas_stages.py`` compares the hash)
_HELPERS = ("_rodas_field.py", "_rodas_tab.py")
_HELPERS_SHA256 = "7e0442ec5ea8f8a099df7912aeb24018b35805dba4979cc15ae00f7deae92c42"


#: the five stages after the first, row ``s`` for stage ``s + 1`` (Hairer & Wanner's
#: ``rodas.f``, METH = 1): ``yt = y + sum_j A[s, j] k_j`` (stage 6 reuses stage 5's point
#: plus ``k5``: its row is stage 5's with a 1), evaluated at ``t + TC[s] h``; then
#: ``k_s = W^-1 (f(yt) + h TD[s] f_t + sum_j CK[s, j] k_j / h)`` (``TD`` zero from stage 5)
TA = np.array(
    [
        [0.0, 0.0, 0.0, 0.0, 0.0],
        [T.A21, 0.0, 0.0, 0.0, 0.0],
        [T.A31, T.A32, 0.0, 0.0, 0.0],
        [T.A41, T.A42, T.A43, 0.0, 0.0],
        [T.A51, T.A52, T.A53, T.A54, 0.0],
        [T.A51, T.A52, T.A53, T.A54, 1.0],
    ]
)
CK = np.array(
    [
        [0.0, 0.0, 0.0, 0.0, 0.0],
        [T.C21, 0.0, 0.0, 0.0, 0.0],
        [T.C31, T.C32, 0.0, 0.0, 0.0],
        [T.C41, T.C42, T.C43, 0.0, 0.0],
        [T.C51, T.C52, T.C53, T.C54, 0.0],
        [T.C61, T.C62, T.C63, T.C64, T.C65],
    ]
)
TC = np.array([0.0, T.C2, T.C3, T.C4, 1.0, 1.0])
TD = np.array([T.D1, T.D2, T.D3, T.D4, 0.0, 0.0])


@njit_cached(error_model="numpy")
def _rodas_core(  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    K,
    m,
    nc,
    cidx,
    bounds,
    segP,
    Aw,
    Cw,
    w0,
    lo,
    hi,
    x0,
    tout,
    rtol,
    atol,
    h_first,
    max_steps,
    blowup,
    out,
    buf,
    piv,
):
    """The integration loop of :func:`rodas`; its work arrays are views of ``buf``
    (zeros, then ``x0`` in its first ``n`` entries; laid out by :func:`_buf_size`) and
    ``piv``.

    The arrays are borrowed (no reference counts: the caller keeps them alive), else
    the atomic reference counting of the many small arrays passed to the helpers would
    cost about as much as the arithmetic.  One buffer, not one array each, keeps the
    call from Python short (21 arguments) and lets :func:`rodas` be a Python function:
    a compiled wrapper would optimise this loop a second time when it links it in
    (1.5-1.7 CPU s of the one-off compilation).

    The six stages run in one loop over the tables :data:`TA`, :data:`CK`, :data:`TC`,
    :data:`TD`, with the sums in the order of Hairer's code (so every step is bit for bit
    the six written-out stages): the field and the linear solve are then inlined at one
    site of the stage loop instead of one per stage, which halves the one-off
    compilation.
    """
    cidx, bounds, segP, Aw, Cw, w0 = (
        _borrow(cidx),
        _borrow(bounds),
        _borrow(segP),
        _borrow(Aw),
        _borrow(Cw),
        _borrow(w0),
    )
    lo, hi, x0, tout, out = _borrow(lo), _borrow(hi), _borrow(x0), _borrow(tout), _borrow(out)
    buf, piv = _borrow(buf), _borrow(piv)  # their views below: borrowed too
    n = x0.shape[0]
    nw = Aw.shape[1]
    N = n + nw
    y = buf[0:N]
    ynew = buf[N : 2 * N]
    f0 = buf[2 * N : 3 * N]
    fn = buf[3 * N : 4 * N]
    ft = buf[4 * N : 5 * N]
    yt = buf[5 * N : 6 * N]
    o = 6 * N
    J = buf[o : o + N * N].reshape((N, N))
    W = buf[o + N * N : o + 2 * N * N].reshape((N, N))
    o += 2 * N * N
    ks = buf[o : o + 6 * N].reshape((6, N))
    o += 6 * N
    s0, s1, s2, s3 = m + 2 * nc + 1, nc + 1, nc * (n + 1) + 1, 2 * n + 1
    ws = (
        buf[o : o + s0],
        buf[o + s0 : o + s0 + s1],
        buf[o + s0 + s1 : o + s0 + s1 + s2],
        buf[o + s0 + s1 + s2 : o + s0 + s1 + s2 + s3],
    )
    o += s0 + s1 + s2 + s3
    j0 = n * n + n * m + 1
    wj = (
        buf[o : o + j0],
        buf[o + j0 : o + j0 + N],
        buf[o + j0 + N : o + j0 + 2 * N],
        buf[o + j0 + 2 * N : o + j0 + 3 * N],
    )
    nseg = bounds.shape[0] - 1
    nout = tout.shape[0]
    eps = 2.220446049250313e-16
    # dense output of every accepted step: t, h, y, ynew, c3, c4 (n each)
    D = np.empty((64, 2 + 4 * n))
    nd = 0
    iout = 0
    nsteps = 0
    nrej = 0
    for seg in range(nseg):
        a = bounds[seg]
        b = bounds[seg + 1]
        for i in range(nw):
            y[n + i] = w0[seg, i]
        P = segP[seg]
        A_ = Aw[seg]
        C_ = Cw[seg]
        while iout < nout and tout[iout] <= a:
            for i in range(n):
                out[iout, i] = y[i]
            iout += 1
        t = a
        _rhs(K, n, m, nc, cidx, t, y, P, A_, C_, lo, hi, f0, ws)
        # initial step (Hairer's heuristic)
        if h_first > 0:
            h = h_first
        else:
            d0 = 0.0
            d1 = 0.0
            for i in range(N):
                sc = atol + rtol * abs(y[i])
                d0 += (y[i] / sc) ** 2
                d1 += (f0[i] / sc) ** 2
            d0 = np.sqrt(d0 / N)
            d1 = np.sqrt(d1 / N)
            h = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
            h = min(h, 1e-3 * (b - a) + 1e-6)
        first = True
        reject = False
        errold = 1.0
        hold = h
        while t < b:
            last = False
            if t + h >= b or t + 1.01 * h >= b:
                h = b - t
                last = True
            _jac(K, n, m, nc, cidx, t, y, P, A_, C_, lo, hi, J, ft, ws, wj)
            while True:
                nsteps += 1
                if nsteps > max_steps:
                    return 3, t, -1, nsteps, nrej, iout, nd, D
                if h < 10.0 * eps * max(abs(t), 1.0):
                    return 2, t, -1, nsteps, nrej, iout, nd, D
                fac = 1.0 / (T.GAM * h)
                for i in range(N):
                    for j in range(N):
                        W[i, j] = -J[i, j]
                    W[i, i] += fac
                if not _lu(W, piv):
                    return 5, t, -1, nsteps, nrej, iout, nd, D
                for st in range(6):
                    if st == 0:
                        for i in range(N):
                            fn[i] = f0[i]
                    else:
                        for i in range(N):
                            acc = y[i]
                            for j in range(st):
                                acc += TA[st, j] * ks[j, i]
                            yt[i] = acc
                        _rhs(K, n, m, nc, cidx, t + TC[st] * h, yt, P, A_, C_, lo, hi, fn, ws)
                    hd = h * TD[st]
                    kv = ks[st]
                    for i in range(N):
                        v = fn[i]
                        if st < 4:
                            v = v + hd * ft[i]
                        if st > 0:
                            cs = CK[st, 0] * ks[0, i]
                            for j in range(1, st):
                                cs += CK[st, j] * ks[j, i]
                            v = v + cs / h
                        kv[i] = v
                    _solve(W, piv, kv)
                err = 0.0
                for i in range(N):
                    ynew[i] = yt[i] + ks[5, i]
                    sc = atol + rtol * max(abs(y[i]), abs(ynew[i]))
                    err += (ks[5, i] / sc) ** 2
                err = np.sqrt(err / N)
                if not np.isfinite(err):
                    err = 1e10
                fac = max(1.0 / 6.0, min(5.0, err**0.25 / 0.9))
                hnew = h / fac
                if err <= 1.0:
                    if not first:
                        facp = (hold / h) * (err * err / errold) ** 0.25 / 0.9
                        facp = max(1.0 / 6.0, min(5.0, facp))
                        fac = max(fac, facp)
                        hnew = h / fac
                    first = False
                    hold = h
                    errold = max(0.01, err)
                    if reject:
                        hnew = min(hnew, h)
                    reject = False
                    break
                reject = True
                nrej += 1
                last = False
                h = hnew
            tnew = b if last else t + h
            for i in range(N):
                if not np.isfinite(ynew[i]):
                    return 1, tnew, i, nsteps, nrej, iout, nd, D
                if abs(ynew[i]) > blowup:
                    return 4, tnew, i, nsteps, nrej, iout, nd, D
            if nd == D.shape[0]:
                D2 = np.empty((2 * nd, 2 + 4 * n))
                for r in range(nd):  # loops, not slices: a slice assignment compiles
                    for c in range(2 + 4 * n):  # numba's shape-error message (~5 CPU s)
                        D2[r, c] = D[r, c]
                D = D2
            D[nd, 0] = t
            D[nd, 1] = h
            for i in range(n):
                k1, k2, k3, k4, k5 = ks[0, i], ks[1, i], ks[2, i], ks[3, i], ks[4, i]
                c3 = T.D21 * k1 + T.D22 * k2 + T.D23 * k3 + T.D24 * k4 + T.D25 * k5
                c4 = T.D31 * k1 + T.D32 * k2 + T.D33 * k3 + T.D34 * k4 + T.D35 * k5
                D[nd, 2 + i] = y[i]
                D[nd, 2 + n + i] = ynew[i]
                D[nd, 2 + 2 * n + i] = c3
                D[nd, 2 + 3 * n + i] = c4
            # dense output on (t, tnew]
            while iout < nout and tout[iout] <= tnew:
                s = (tout[iout] - t) / h
                s1 = 1.0 - s
                for i in range(n):
                    out[iout, i] = y[i] * s1 + s * (
                        D[nd, 2 + n + i] + s1 * (D[nd, 2 + 2 * n + i] + s * D[nd, 2 + 3 * n + i])
                    )
                iout += 1
            nd += 1
            t = tnew
            for i in range(N):
                y[i] = ynew[i]
            _rhs(K, n, m, nc, cidx, t, y, P, A_, C_, lo, hi, f0, ws)
            h = hnew
    return 0, bounds[nseg], -1, nsteps, nrej, iout, nd, D


def _buf_size(n: int, nw: int, m: int, nc: int) -> int:
    """Length of :func:`_rodas_core`'s work buffer: six vectors, the Jacobian and the
    iteration matrix, six stage vectors, the field's and the Jacobian's scratch.

    Examples
    --------
    >>> _buf_size(2, 0, 0, 0)  # 6*2 + 2*4 + 6*2 + (1 + 1 + 1 + 5) + (5 + 3*2)
    51
    """
    N = n + nw
    ws = (m + 2 * nc + 1) + (nc + 1) + (nc * (n + 1) + 1) + (2 * n + 1)
    wj = (n * n + n * m + 1) + 3 * N
    return 6 * N + 2 * N * N + 6 * N + ws + wj


#: :func:`_rodas_core`'s one signature: :data:`_RODAS_SIG`'s, then ``buf`` and ``piv``
_CORE_SIG = _RODAS_SIG.return_type(*_RODAS_SIG.args, types.float64[::1], types.int64[::1])


#: whether :func:`_core` has compiled or loaded the integrator in this process
_CORE_READY = False


def _core() -> Any:
    """:func:`_rodas_core` compiled for :data:`_CORE_SIG` (loaded from numba's cache or
    compiled: once per install, 9 CPU s measured at load 4, 17 s for 79998c9's in the
    same minute), then closed to other argument types (``TypeError``, as an
    eager signature).  Importing this module compiles nothing: the system kernels and
    the interpreter need :data:`KERNEL_SIG` and :class:`Kernel` without the solver."""
    global _CORE_READY
    disp = _rodas_core
    if not _CORE_READY:  # asked once: numba's ``signatures`` hashes every type each time
        if not disp.signatures:
            disp.compile(_CORE_SIG)
            disp.disable_compile()
        _CORE_READY = True
    return disp


def rodas(  # type: ignore[no-untyped-def]
    K,
    m,
    nc,
    cidx,
    bounds,
    segP,
    Aw,
    Cw,
    w0,
    lo,
    hi,
    x0,
    tout,
    rtol,
    atol,
    h_first,
    max_steps,
    blowup,
    out,
):
    """Integrate piece by piece; fill ``out`` (rows of ``tout``) by dense output.

    The arguments' types are :data:`_RODAS_SIG`'s (C-contiguous float64 arrays, int64
    ``cidx``).  Returns ``(status, t_fail, state_index, n_steps, n_rejected, n_out,
    n_dense, dense)``; ``dense`` rows are the accepted steps ``[t, h, y, y_new, c3,
    c4]`` (see :func:`dense_eval`); status 0 ok, 1 non-finite state, 2 step size
    collapsed, 3 too many steps, 4 blow-up, 5 singular iteration matrix.

    Examples
    --------
    >>> import sympy as sp
    >>> from bondpbc.sim._interp import program_kernel
    >>> X, U, P = sp.IndexedBase("X"), sp.IndexedBase("U"), sp.IndexedBase("P")
    >>> k = program_kernel([sp.Symbol("t"), X, U, P],
    ...                    [[-X[0], 0], [-1], [], [-X[0]]], npar=0)  # x' = -x
    >>> out = np.zeros((2, 1))
    >>> got = rodas(k, 0, 0, np.zeros(0, np.int64), np.array([0.0, 1.0]),
    ...             k.params(np.zeros((1, 0))), np.zeros((1, 0, 0)), np.zeros((1, 0, 0)),
    ...             np.zeros((1, 0)), np.zeros(0), np.zeros(0), np.array([1.0]),
    ...             np.array([0.0, 1.0]), 1e-8, 1e-10, 0.0, 10000, 1e150, out)
    >>> got[0], round(float(out[1, 0]), 7), round(float(np.exp(-1.0)), 7)
    (0, 0.3678794, 0.3678794)
    """
    n = x0.shape[0]
    buf = np.zeros(_buf_size(n, Aw.shape[1], m, nc))
    buf[:n] = x0
    piv = np.empty(n + Aw.shape[1], dtype=np.int64)
    return _core()(
        K,
        m,
        nc,
        cidx,
        bounds,
        segP,
        Aw,
        Cw,
        w0,
        lo,
        hi,
        x0,
        tout,
        rtol,
        atol,
        h_first,
        max_steps,
        blowup,
        out,
        buf,
        piv,
    )


def dense_eval(D: np.ndarray, n: int, tq: np.ndarray) -> np.ndarray:
    """States at times ``tq`` from RODAS's per-step dense output rows ``D``.

    Examples
    --------
    >>> D = np.array([[0.0, 1.0, 1.0, 3.0, 0.0, 0.0]])   # y = 1 + 2 s on one step
    >>> dense_eval(D, 1, np.array([0.25]))
    array([[1.5]])
    """
    k = np.clip(np.searchsorted(D[:, 0], tq, side="right") - 1, 0, len(D) - 1)
    s = ((tq - D[k, 0]) / D[k, 1])[:, None]
    s1 = 1.0 - s
    y0, y1 = D[k, 2 : 2 + n], D[k, 2 + n : 2 + 2 * n]
    c3, c4 = D[k, 2 + 2 * n : 2 + 3 * n], D[k, 2 + 3 * n : 2 + 4 * n]
    return np.asarray(y0 * s1 + s * (y1 + s1 * (c3 + s * c4)))
