"""Nelder-Mead with lazy evaluations: scipy's simplex steps, fewer full evaluations.

:func:`nelder_mead` takes the steps of ``scipy.optimize.minimize(method="Nelder-Mead")``
(scipy's coefficients, initial simplex, stopping test and sorting, without bounds), so it
visits the same points and returns the same optimum.  What it adds is a threshold: every
call is ``cost(x, above)``, and a trial point whose value is only compared with
``above`` (the simplex's worst value, or the reflected point's) may be answered by any
lower bound of its value that is larger than ``above``.  Such a point is rejected
whatever its exact value, so the steps and every value the simplex keeps are the same as
with exact evaluations.  The design search's costs answer with a cheap bound where one
decides (:meth:`bondpbc.search.runner._Runner.lazy_cost`: the exact H2 norm before any
simulation, the short scenarios before the long ones); a cost that ignores ``above`` gives
scipy's run exactly.

Examples
--------
>>> import numpy as np
>>> from scipy.optimize import minimize, rosen
>>> r = nelder_mead(lambda x, above: float(rosen(x)), np.zeros(2), maxiter=400)
>>> s = minimize(rosen, np.zeros(2), method="Nelder-Mead", options={"maxiter": 400})
>>> bool(np.array_equal(r.x, s.x)), bool(r.fun == s.fun), r.nfev == s.nfev, r.nit == s.nit
(True, True, True, True)
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = ["NelderMeadResult", "nelder_mead"]

# scipy's coefficients (adaptive=False): reflection, expansion, contraction, shrink
_RHO, _CHI, _PSI, _SIGMA = 1.0, 2.0, 0.5, 0.5
_NONZDELT, _ZDELT = 0.05, 0.00025


@dataclass(frozen=True)
class NelderMeadResult:
    """The optimum and how it was reached.

    Attributes
    ----------
    x
        The best vertex of the final simplex.
    fun
        Its (exact) value.
    nit
        Iterations, counted as scipy counts them.
    nfev
        Calls of the cost (scipy's ``nfev``).
    rejected
        Calls answered above their threshold: trial points rejected whatever their
        exact value (where a lazy cost may have stopped at a bound).
    converged
        Whether the tolerance test stopped it (else ``maxiter`` did).

    Examples
    --------
    >>> r = nelder_mead(lambda x, above: float(x @ x), np.ones(1), maxiter=50)
    >>> r.nit, r.nfev, r.rejected, r.converged
    (17, 34, 13, True)
    """

    x: np.ndarray
    fun: float
    nit: int
    nfev: int
    rejected: int
    converged: bool = False


def nelder_mead(
    cost: Callable[[np.ndarray, float], float],
    x0: np.ndarray,
    *,
    maxiter: int | None = None,
    xatol: float = 1e-4,
    fatol: float = 1e-4,
    frtol: float = 0.0,
    initial_simplex: np.ndarray | None = None,
) -> NelderMeadResult:
    """Minimise ``cost`` from ``x0`` by scipy's Nelder-Mead, with lazy evaluations.

    Parameters
    ----------
    cost
        ``cost(x, above)``: the value at ``x`` exactly when it is at most ``above``;
        otherwise it may return any lower bound of the value that is larger than
        ``above`` (``above`` is ``inf`` where the exact value is kept).
    x0
        The start (a 1-d float array).
    maxiter, xatol, fatol, initial_simplex
        scipy's options (``maxiter`` default ``200 len(x0)``; no limit on evaluations,
        as scipy has none when ``maxiter`` is given; ``initial_simplex``: ``(N+1, N)``
        vertices, else scipy's simplex around ``x0``).
    frtol
        A relative tolerance on the values: the test on them is
        ``max |f_best - f_i| <= fatol + frtol |f_best|`` (``0``, the default: scipy's
        test exactly).

    Returns
    -------
    NelderMeadResult

    Examples
    --------
    >>> import numpy as np
    >>> r = nelder_mead(lambda x, above: float((x - 1.0) @ (x - 1.0)), np.zeros(3),
    ...                 xatol=1e-8, fatol=1e-12, maxiter=2000)
    >>> bool(np.allclose(r.x, 1.0, atol=1e-6))
    True
    """
    x0 = np.atleast_1d(np.asarray(x0, dtype=float)).ravel()
    N = len(x0)
    maxit = N * 200 if maxiter is None else int(maxiter)
    if initial_simplex is None:
        sim = np.empty((N + 1, N), dtype=x0.dtype)
        sim[0] = x0
        for k in range(N):
            y = np.array(x0, copy=True)
            y[k] = (1 + _NONZDELT) * y[k] if y[k] != 0 else _ZDELT
            sim[k + 1] = y
    else:
        sim = np.array(initial_simplex, dtype=float)
        if sim.shape != (N + 1, N):
            raise ValueError(f"initial_simplex has shape {sim.shape}; give ({N + 1}, {N})")
    calls = [0, 0]

    def f(x: np.ndarray, above: float) -> float:
        calls[0] += 1
        v = float(cost(np.copy(x), above))
        if v > above:
            calls[1] += 1
        return v

    fsim = np.full((N + 1,), np.inf, dtype=float)
    for k in range(N + 1):
        fsim[k] = f(sim[k], math.inf)
    ind = np.argsort(fsim)
    sim = np.take(sim, ind, 0)
    fsim = np.take(fsim, ind, 0)
    ind = np.argsort(fsim)
    fsim = np.take(fsim, ind, 0)
    sim = np.take(sim, ind, 0)
    iterations = 1
    converged = False
    while iterations < maxit:
        if np.max(np.ravel(np.abs(sim[1:] - sim[0]))) <= xatol and np.max(
            np.abs(fsim[0] - fsim[1:])
        ) <= fatol + (frtol * abs(fsim[0]) if frtol else 0.0):
            converged = True
            break
        xbar = np.add.reduce(sim[:-1], 0) / N
        xr = (1 + _RHO) * xbar - _RHO * sim[-1]
        # fxr is kept or compared with fxe / fxc only when it is below the worst value
        fxr = f(xr, fsim[-1])
        doshrink = False
        if fxr < fsim[0]:
            xe = (1 + _RHO * _CHI) * xbar - _RHO * _CHI * sim[-1]
            fxe = f(xe, fxr)
            if fxe < fxr:
                sim[-1], fsim[-1] = xe, fxe
            else:
                sim[-1], fsim[-1] = xr, fxr
        elif fxr < fsim[-2]:
            sim[-1], fsim[-1] = xr, fxr
        else:
            if fxr < fsim[-1]:
                xc = (1 + _PSI * _RHO) * xbar - _PSI * _RHO * sim[-1]
                fxc = f(xc, fxr)
                if fxc <= fxr:
                    sim[-1], fsim[-1] = xc, fxc
                else:
                    doshrink = True
            else:
                xcc = (1 - _PSI) * xbar + _PSI * sim[-1]
                fxcc = f(xcc, fsim[-1])
                if fxcc < fsim[-1]:
                    sim[-1], fsim[-1] = xcc, fxcc
                else:
                    doshrink = True
            if doshrink:
                for j in range(1, N + 1):
                    sim[j] = sim[0] + _SIGMA * (sim[j] - sim[0])
                    fsim[j] = f(sim[j], math.inf)
        iterations += 1
        ind = np.argsort(fsim)
        sim = np.take(sim, ind, 0)
        fsim = np.take(fsim, ind, 0)
    return NelderMeadResult(sim[0], float(np.min(fsim)), iterations, calls[0], calls[1], converged)
