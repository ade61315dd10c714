"""The exact H2 optimum over plant-state feedback (:func:`h2_optimal`).

The H2 cost ``sum_j c_j W(K) c_j^T`` (``W`` the closed loop's Gramian) and every limit are
exact functions of the gain; SLSQP minimises the cost under the limits and the modal
constraints with analytic gradients (adjoint Lyapunov equations; eigenvalue
perturbation), from the LMI solution of :func:`bondpbc.designs.h2.h2_synthesis` and any
further starts.  See :mod:`bondpbc.designs.h2` for the problem.

Examples
--------
>>> from bondpbc.cases.suspension import h2_comfort_problem
>>> r = h2_optimal(h2_comfort_problem("table51"))
>>> r.method, r.feasible
('direct', True)
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np
import scipy.linalg as sla

from bondpbc.designs.h2_problem import H2Problem, Limit, Output, closed_loop
from bondpbc.designs.h2_result import H2Result, _as_problem, _equilibrium, _finish
from bondpbc.designs.lmi import LMIResult, from_factors
from bondpbc.designs.lyapunov import solve_lyapunov
from bondpbc.errors import DesignError
from bondpbc.ph.system import PHSystem

__all__ = ["cost_and_gradient", "h2_optimal", "problem_scale"]


def _gain_design(
    problem: H2Problem, K: np.ndarray, xs: np.ndarray, us: np.ndarray, status: str
) -> LMIResult:
    """``Pd`` from ``Acl^T Pd + Pd Acl = -S^-2`` for a given stabilising gain."""
    n = problem.n
    s = problem.scaling[:n]
    S, Si = np.diag(s), np.diag(1.0 / s)
    Az = Si @ (problem.A + problem.G @ K) @ S
    Pz = solve_lyapunov(Az.T, -np.eye(n))
    Xz = np.linalg.inv((Pz + Pz.T) / 2)
    Yz = (K @ S) @ Xz
    return from_factors(
        problem.A,
        problem.G,
        S,
        Xz,
        Yz,
        xs,
        us,
        status=status,
        solver="SLSQP",
        states=problem.states,
        inputs=problem.controls,
    )


def cost_and_gradient(
    problem: H2Problem, K: np.ndarray, names: Sequence[str], weights: Sequence[float] | None = None
) -> tuple[float, np.ndarray]:
    """``sum_j w_j c_j W c_j^T`` and its exact gradient with respect to ``K``.

    ``W`` is the closed loop's Gramian, ``c_j = c_j + d_j K P`` the output rows with the
    feedback; ``dJ/dK = 2 (Ga^T L + sum_j w_j d_j^T c_j) W P^T`` with
    ``Acl^T L + L Acl + sum_j w_j c_j^T c_j = 0``.  Infinite for an unstable loop.

    Examples
    --------
    >>> from bondpbc.cases.suspension import h2_comfort_problem
    >>> pr = h2_comfort_problem("appendix")
    >>> K = np.array([[0.0, 0.0, 0.0, 0.0]])
    >>> J, g = cost_and_gradient(pr, K, ["a_w"])
    >>> dK = np.zeros((1, 4)); dK[0, 2] = 1e-6 / problem_scale(pr)[2]
    >>> Jp, Jm = (cost_and_gradient(pr, K + sgn * dK, ["a_w"])[0] for sgn in (1, -1))
    >>> fd = (Jp - Jm) / 2
    >>> bool(abs(fd - float((g * dK).sum())) < 1e-5 * abs(fd))
    True
    """
    K = np.atleast_2d(np.asarray(K, dtype=float))
    loop = _gramian_at(problem, K)
    if loop is None:
        return math.inf, np.zeros_like(K)
    return _cost_at(problem, K, loop, names, weights)


def _gramian_at(problem: H2Problem, K: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """``(Acl, W)``: the closed loop and its Gramian (``None``: not stable)."""
    Acl = closed_loop(problem, K)
    if np.max(np.linalg.eigvals(Acl).real) >= 0:
        return None
    W = solve_lyapunov(Acl, -problem.Ea @ problem.Ea.T)  # scipy's bits, without its wrappers
    return Acl, (W + W.T) / 2


def _cost_at(
    problem: H2Problem,
    K: np.ndarray,
    loop: tuple[np.ndarray, np.ndarray],
    names: Sequence[str],
    weights: Sequence[float] | None = None,
    gradient: bool = True,
) -> tuple[float, np.ndarray]:
    """:func:`cost_and_gradient` from the loop's :func:`_gramian_at` (the same bits).

    ``gradient=False``: the cost alone (the adjoint equation is not solved; the
    gradient returned is zeros).
    """
    n = problem.n
    Acl, W = loop
    wts = [1.0] * len(names) if weights is None else list(weights)
    Qc = np.zeros_like(Acl)
    cross = np.zeros((K.shape[0], Acl.shape[0]))
    total = 0.0
    for name, wt in zip(names, wts, strict=True):
        crow, d = problem.row(name)
        row = crow.copy()
        row[:n] += d @ K
        total += wt * float(row @ W @ row)
        if gradient:
            Qc += wt * np.outer(row, row)
            cross += wt * np.outer(d, row)
    if not gradient:
        return total, np.zeros_like(K)
    L = solve_lyapunov(Acl.T, -Qc)
    grad = 2.0 * (problem.Ga.T @ L + cross) @ W[:, :n]
    return total, grad


def problem_scale(problem: H2Problem) -> np.ndarray:
    """The plant-state scaling ``|Q_ii|^-1/2`` (gains are optimised as ``K S``).

    Examples
    --------
    >>> from bondpbc.cases.suspension import h2_comfort_problem
    >>> problem_scale(h2_comfort_problem("appendix")).shape
    (4,)
    """
    return problem.scaling[: problem.n]


def h2_optimal(
    plant: PHSystem | H2Problem,
    *,
    objective: Sequence[Output] = (),
    limits: Sequence[Limit] = (),
    control_weight: float = 0.0,
    start: np.ndarray | None = None,
    starts: Sequence[np.ndarray] = (),
    margin: float = 0.0,
    min_damping: float = 0.0,
    x_star: Sequence[float] | None = None,
    maxiter: int = 400,
) -> H2Result:
    """The H2-optimal plant-state feedback under the limits: exact cost, SLSQP.

    Parameters
    ----------
    plant, objective, limits, control_weight, x_star
        As :func:`h2_synthesis`.
    start
        Initial gain (default: the :func:`h2_synthesis` LMI solution, which meets the
        limits).
    starts
        Further stabilising initial gains (multi-start); the best run that meets the
        limits is returned.
    margin, min_damping
        Decay rate and minimum damping ratio of the plant's closed-loop modes (as
        :func:`h2_synthesis`; here exact eigenvalue constraints).
    maxiter
        SLSQP iterations per start.

    Returns
    -------
    H2Result
        ``method = "direct"``; ``bound`` is the achieved norm.  A local optimum: the
        problem is not convex in ``K``; the LMI start makes it at least as good as the LMI.

    Examples
    --------
    >>> from bondpbc.cases.suspension import h2_comfort_problem
    >>> pr = h2_comfort_problem("appendix")
    >>> lim = [Limit("Vc", 1.0, scale=0.0318)]
    >>> from bondpbc.designs.h2 import h2_synthesis
    >>> r, b = h2_optimal(pr, limits=lim), h2_synthesis(pr, limits=lim)
    >>> r.feasible, bool(r.h2_norm <= b.h2_norm * (1 + 1e-9))
    (True, True)
    """
    t0 = time.perf_counter()
    problem = _as_problem(plant, objective)
    limits = tuple(limits)
    names = list(problem.objective)
    wts = [1.0] * len(names)
    if control_weight > 0:
        names += list(problem.controls)
        wts += [control_weight**2] * len(problem.controls)
    if start is None:
        from bondpbc.designs.h2 import h2_synthesis

        first = h2_synthesis(
            problem,
            limits=limits,
            control_weight=control_weight,
            x_star=x_star,
            margin=margin,
            min_damping=min_damping,
        )
        if not first.lmi.feasible and not np.all(np.isfinite(first.K)):
            if not starts:
                return replace(first, method="direct", status=f"no start: {first.status}")
        else:
            start = first.K
    runs = [
        np.atleast_2d(np.asarray(k, dtype=float)) for k in ([start] if start is not None else [])
    ]
    runs += [np.atleast_2d(np.asarray(k, dtype=float)) for k in starts]
    best: tuple[bool, float, np.ndarray, str] | None = None
    for K0 in runs:
        K, J, ok, msg = _slsqp(problem, K0, names, wts, limits, maxiter, margin, min_damping)
        if best is None or (ok, -J) > (best[0], -best[1]):
            best = (ok, J, K, msg)
    assert best is not None
    xs, us = _equilibrium(problem, x_star)
    status = f"{best[3]}; best of {len(runs)} start(s)" if len(runs) > 1 else best[3]
    lmi = _gain_design(problem, best[2], xs, us, status)
    return _finish(problem, lmi, "direct", status, None, limits, t0, margin, min_damping)


def _slsqp(
    problem: H2Problem,
    K0: np.ndarray,
    names: list[str],
    wts: list[float],
    limits: tuple[Limit, ...],
    maxiter: int,
    margin: float = 0.0,
    min_damping: float = 0.0,
) -> tuple[np.ndarray, float, bool, str]:
    """One SLSQP run from ``K0``: ``(K, cost, meets the limits, message)``."""
    from scipy.optimize import minimize

    m, n = K0.shape
    s = problem_scale(problem)
    J0, _ = cost_and_gradient(problem, K0, names, wts)
    if not math.isfinite(J0) or J0 <= 0:
        raise DesignError(f"h2_optimal: the start gain {K0.tolist()} does not stabilise the plant")

    def unpack(theta: np.ndarray) -> np.ndarray:
        return theta.reshape(m, n) / s

    # SLSQP asks for the cost, each limit and their gradients at the same point: the
    # closed loop's Gramian is solved once per point, each cost and gradient once
    # (cost_and_gradient's arithmetic, so the same bits)
    point: dict[str, Any] = {}

    def at(
        theta: np.ndarray, names: Sequence[str], wts: Sequence[float], grad: bool
    ) -> tuple[float, np.ndarray]:
        key = theta.tobytes()
        if point.get("key") != key:
            K = unpack(theta)
            point.clear()
            point.update(key=key, K=K, loop=_gramian_at(problem, K), done={})
        K, loop, done = point["K"], point["loop"], point["done"]
        if loop is None:
            return math.inf, np.zeros_like(K)
        which = (tuple(names), tuple(wts))
        if (which, True) in done or (which, grad) in done:
            return done[(which, True) if (which, True) in done else (which, grad)]  # type: ignore[no-any-return]
        done[(which, grad)] = _cost_at(problem, K, loop, names, wts, gradient=grad)
        return done[(which, grad)]  # type: ignore[no-any-return]

    def fun(theta: np.ndarray) -> tuple[float, np.ndarray]:
        J, g = at(theta, names, wts, True)
        if not math.isfinite(J):
            return 1e6, np.zeros_like(theta)
        return J / J0, (g / s).ravel() / J0

    def con(lim: Limit) -> dict[str, Any]:
        def f(theta: np.ndarray) -> float:
            v, _ = at(theta, [lim.output], [1.0], False)
            return 1.0 - v / lim.gamma**2 if math.isfinite(v) else -1e6

        def jac(theta: np.ndarray) -> np.ndarray:
            v, g = at(theta, [lim.output], [1.0], True)
            return -(g / s).ravel() / lim.gamma**2 if math.isfinite(v) else np.zeros_like(theta)

        return {"type": "ineq", "fun": f, "jac": jac}

    def modal(kind: str) -> dict[str, Any]:
        def f(theta: np.ndarray) -> float:
            return _modal_value(problem, unpack(theta), kind, margin, min_damping)[0]

        def jac(theta: np.ndarray) -> np.ndarray:
            return (_modal_value(problem, unpack(theta), kind, margin, min_damping)[1] / s).ravel()

        return {"type": "ineq", "fun": f, "jac": jac}

    cons = [con(lim) for lim in limits]
    cons += [modal("margin")] if margin > 0 else []
    cons += [modal("damping")] if min_damping > 0 else []

    def meets(K: np.ndarray) -> bool:
        vals = [cost_and_gradient(problem, K, [lim.output])[0] for lim in limits]
        ok = all(v <= lim.gamma**2 * (1 + 2e-6) for v, lim in zip(vals, limits, strict=True))
        for kind, on in (("margin", margin > 0), ("damping", min_damping > 0)):
            if on and _modal_value(problem, K, kind, margin, min_damping)[0] < -1e-6:
                ok = False
        return ok

    res = minimize(
        fun,
        (K0 * s).ravel(),
        jac=True,
        method="SLSQP",
        constraints=cons,
        options={"maxiter": maxiter, "ftol": 1e-12},
    )
    K = unpack(res.x)
    J, _ = cost_and_gradient(problem, K, names, wts)
    ok0 = meets(K0)
    if not math.isfinite(J) or (ok0 and (J > J0 or not meets(K))):  # never worse than a
        return K0, J0, ok0, f"SLSQP: {res.message}; kept the start"  # feasible start
    return K, J, meets(K), f"SLSQP: {res.message} ({res.nit} iterations)"


def _modal_value(
    problem: H2Problem, K: np.ndarray, kind: str, margin: float, min_damping: float
) -> tuple[float, np.ndarray]:
    """A modal constraint ``g(K) >= 0`` and its gradient (eigenvalue perturbation).

    ``kind = "margin"``: ``g = -max Re(lambda) - margin``; ``"damping"``:
    ``g = min zeta - min_damping`` with ``zeta = -Re / |lambda|``, over the plant's
    closed-loop eigenvalues; ``d lambda = w^H G dK v / (w^H v)``.
    """
    lam, vl, vr = sla.eig(problem.A + problem.G @ K, left=True, right=True)
    if kind == "margin":
        i = int(np.argmax(lam.real))
    else:
        i = int(np.argmin(-lam.real / np.maximum(np.abs(lam), 1e-300)))
    w, v = vl[:, i], vr[:, i]
    dlam = np.outer(w.conj() @ problem.G, v) / (w.conj() @ v)
    x, y = float(lam[i].real), float(lam[i].imag)
    if kind == "margin":
        return -x - margin, -dlam.real
    r = math.hypot(x, y) or 1e-300
    g = -x / r - min_damping
    return g, -(y * y) / r**3 * dlam.real + x * y / r**3 * dlam.imag
