"""Norms of a plant-state feedback ``u = K x`` on an H2 problem
(:class:`~bondpbc.designs.h2_problem.H2Problem`): the augmented closed loop, its
controllability Gramian from the disturbance, and ``sqrt(c W c^T)`` per output.

Examples
--------
>>> import numpy as np
>>> pr = _example("q_s")   # the appendix quarter car, one output (set up once, below)
>>> round(output_norms(pr, np.zeros((1, 4)))["objective"], 6) > 0
True
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from bondpbc.designs.lyapunov import solve_lyapunov
from bondpbc.errors import DesignError

if TYPE_CHECKING:
    from bondpbc.designs.h2_problem import H2Problem


def _example(output: str) -> H2Problem:
    """The examples' problem: the appendix quarter car with the one output state ``output``."""
    from bondpbc.cases.suspension import plant
    from bondpbc.designs.h2_problem import Output, h2_problem

    pl = plant("appendix")
    return h2_problem(pl, [Output.from_text(pl, output, output)])


def closed_loop(problem: H2Problem, K: np.ndarray) -> np.ndarray:
    """``Aa + Ga K P``: the augmented closed loop of the plant-state feedback ``u = K x``.

    Examples
    --------
    >>> pr = _example("q_s")
    >>> closed_loop(pr, np.zeros((1, 4))).shape
    (4, 4)
    """
    K = np.atleast_2d(np.asarray(K, dtype=float))
    Acl = problem.Aa.copy()
    Acl[:, : problem.n] += problem.Ga @ K
    return Acl


def gramian(problem: H2Problem, K: np.ndarray) -> np.ndarray:
    """Controllability Gramian ``W`` of the augmented closed loop from the disturbance.

    Raises :class:`~bondpbc.errors.DesignError` when the closed loop is not stable
    (the H2 norm is then infinite).

    Examples
    --------
    >>> pr = _example("q_s")
    >>> bool(np.all(np.linalg.eigvalsh(gramian(pr, np.zeros((1, 4)))) > -1e-12))
    True
    """
    Acl = closed_loop(problem, K)
    lam = np.linalg.eigvals(Acl)
    if np.max(lam.real) >= 0:
        raise DesignError(
            f"the closed loop with K = {np.round(np.asarray(K), 6).tolist()} is not stable "
            f"(max Re eigenvalue {float(np.max(lam.real)):.6g}); its H2 norm is infinite"
        )
    W = solve_lyapunov(Acl, -problem.Ea @ problem.Ea.T)  # scipy's bits, without its wrappers
    return (W + W.T) / 2


def output_norms(problem: H2Problem, K: np.ndarray) -> dict[str, float]:
    """``sqrt(c W c^T)`` of every output and control input, and ``"objective"``.

    Cheap (one Lyapunov solve): the numeric path for any plant-state feedback
    ``u = K x`` (LQR, skyhook, a search candidate).

    Examples
    --------
    >>> pr = _example("q_t")
    >>> sorted(output_norms(pr, np.zeros((1, 4))))
    ['Vc', 'objective', 'q_t']
    """
    W = gramian(problem, K)
    K = np.atleast_2d(np.asarray(K, dtype=float))
    out: dict[str, float] = {}
    total = 0.0
    for name, (crow, d) in problem.rows.items():
        row = crow.copy()
        row[: problem.n] += d @ K
        v = max(float(row @ W @ row), 0.0)
        out[name] = math.sqrt(v)
        if name in problem.objective:
            total += v
    out["objective"] = math.sqrt(total)
    return out
