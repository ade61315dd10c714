"""Nelder-Mead restarted from its best vertex until a restart stops paying.

:func:`restarted_nelder_mead` runs :func:`bondpbc.search.neldermead.nelder_mead`
(scipy's steps, lazy trial points) in *legs*.  Each leg starts from a fresh simplex
around the best point so far and stops by scipy's tolerance test with tolerances
relative to the problem (:class:`RestartRule`), or after ``leg_iterations``.  After a
leg the run restarts, unless the leg improved the best value by no more than
``improvement`` relative: a fresh simplex that finds nothing better says the point is
a local optimum to that precision (a collapsed simplex, which Nelder-Mead is prone to on
the kinked, penalised costs of a design search, does not).  A budget of iterations and
of evaluations over all legs caps the run.  :class:`RestartedResult` says which rule
stopped it and what each leg did.

The rule assumes ``x`` is scaled so that a unit step is a natural unit of the problem
(the search's optimisers work in ``z`` with ``K = K_start + z |K_start|``: relative
changes of the gains); ``step``, ``xtol`` are in those units and ``ftol``,
``improvement`` relative to the best value.

Examples
--------
>>> import numpy as np
>>> from scipy.optimize import rosen
>>> r = restarted_nelder_mead(lambda x, above: float(rosen(x)), np.zeros(3))
>>> r.reason, bool(np.allclose(r.x, 1.0, atol=1e-2)), len(r.legs) >= 2
('no improvement', True, True)
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from bondpbc.errors import ParameterError
from bondpbc.search.neldermead import nelder_mead

__all__ = [
    "RULE_FIELDS",
    "Leg",
    "RestartRule",
    "RestartedResult",
    "restarted_nelder_mead",
    "rule_problem",
]


@dataclass(frozen=True)
class RestartRule:
    """When a restarted Nelder-Mead run stops (the generators' options of the same names).

    Attributes
    ----------
    step
        Edge of each leg's fresh simplex (scipy's axis-aligned simplex, ``x_best + step
        e_k``), in units of ``x``.  Default 0.05: scipy's 5 % of each coordinate, in the
        search's relative units.
    xtol
        A leg converges when every vertex is within ``xtol`` of the best (scipy's
        ``xatol``) ...
    ftol
        ... and every value within ``ftol |f_best|`` of the best (scipy's ``fatol``,
        relative).
    improvement
        Restart again only while a leg lowers the best value by more than
        ``improvement |f_best|``.
    leg_iterations
        Iterations of one leg at most (then it restarts, or the run stops by the rule
        above).
    iterations, evaluations
        The run's budget over all legs (``evaluations``: ``None`` for none; checked
        before each leg, so the last leg may pass it).  A cost whose best value is 0
        never meets the relative tests: such a run ends at its budget.

    Examples
    --------
    >>> RestartRule().improvement, RestartRule(iterations=100).leg_iterations
    (0.0001, 200)
    >>> RestartRule(ftol=-1.0)
    Traceback (most recent call last):
    ...
    bondpbc.errors.ParameterError: restart rule: ftol = -1.0; give a number >= 0
    """

    step: float = 0.05
    xtol: float = 1e-2
    ftol: float = 1e-4
    improvement: float = 1e-4
    leg_iterations: int = 200
    iterations: int = 1500
    evaluations: int | None = None

    def __post_init__(self) -> None:
        for key in RULE_FIELDS:
            v = getattr(self, key)
            want = rule_problem(key, v)
            if want:
                raise ParameterError(f"restart rule: {key} = {v!r}; {want}")


#: the fields of :class:`RestartRule`, in the order they are checked
RULE_FIELDS = ("step", "xtol", "ftol", "improvement", "leg_iterations", "iterations", "evaluations")


def rule_problem(key: str, value: Any) -> str:
    """What to give instead of ``value`` for the :class:`RestartRule` field ``key`` (""
    when it is fine): the one check of the rule, also the problem files' (generator
    options of the same names, :mod:`bondpbc.search.generator_options`).

    Examples
    --------
    >>> rule_problem("step", 0.0), rule_problem("leg_iterations", 1), rule_problem("ftol", 0)
    ('give a number > 0', 'give an integer >= 2', '')
    """
    if key in ("step", "xtol", "ftol", "improvement"):
        real = isinstance(value, int | float) and not isinstance(value, bool)
        ok = real and math.isfinite(value) and (value > 0 if key == "step" else value >= 0)
        return "" if ok else ("give a number > 0" if key == "step" else "give a number >= 0")
    if key == "evaluations" and value is None:
        return ""
    least = 1 if key == "evaluations" else 2
    whole = isinstance(value, int) and not isinstance(value, bool)
    return "" if whole and value >= least else f"give an integer >= {least}"


@dataclass(frozen=True)
class Leg:
    """One leg: its iterations, evaluations, best value and why it stopped.

    Examples
    --------
    >>> Leg(10, 20, 1.5, "tolerance").reason
    'tolerance'
    """

    nit: int
    nfev: int
    fun: float
    reason: str  # "tolerance" or "leg cap"


@dataclass(frozen=True)
class RestartedResult:
    """The optimum of a restarted run and why it stopped.

    Attributes
    ----------
    x, fun
        The best point of all legs and its exact value.
    nit, nfev, rejected
        Totals over the legs (as :class:`~bondpbc.search.neldermead.NelderMeadResult`).
    reason
        ``"no improvement"`` (the last leg lowered the best value by at most
        ``improvement`` relative), ``"iteration cap"`` or ``"evaluation cap"``.
    legs
        Each leg in turn.

    Examples
    --------
    >>> r = restarted_nelder_mead(lambda x, above: float(x @ x), np.ones(2))
    >>> r.nit == sum(g.nit for g in r.legs), r.reason
    (True, 'no improvement')
    """

    x: np.ndarray
    fun: float
    nit: int
    nfev: int
    rejected: int
    reason: str
    legs: tuple[Leg, ...]


def restarted_nelder_mead(
    cost: Callable[[np.ndarray, float], float],
    x0: np.ndarray,
    rule: RestartRule | None = None,
) -> RestartedResult:
    """Minimise ``cost`` from ``x0`` by Nelder-Mead legs restarted from the best vertex.

    Parameters
    ----------
    cost
        ``cost(x, above)`` as for :func:`bondpbc.search.neldermead.nelder_mead` (exact
        at most ``above``, else possibly a lower bound above it).
    x0
        The start (1-d).
    rule
        The stopping rule (:class:`RestartRule` defaults when ``None``).

    Returns
    -------
    RestartedResult

    Examples
    --------
    >>> import numpy as np
    >>> r = restarted_nelder_mead(lambda x, above: float(np.abs(x - 0.5).sum()), np.zeros(2))
    >>> bool(np.allclose(r.x, 0.5, atol=1e-3)), r.reason
    (True, 'no improvement')
    """
    rule = RestartRule() if rule is None else rule
    x_best = np.atleast_1d(np.asarray(x0, dtype=float)).ravel().copy()
    n = x_best.size
    f_best = math.inf
    legs: list[Leg] = []
    nit = nfev = rejected = 0
    reason = ""
    while True:
        left = rule.iterations - nit
        if left < 2:
            reason = "iteration cap"
            break
        if rule.evaluations is not None and nfev >= rule.evaluations:
            reason = "evaluation cap"
            break
        simplex = np.vstack([x_best, x_best + rule.step * np.eye(n)])
        out = nelder_mead(
            cost,
            x_best,
            maxiter=min(rule.leg_iterations, left),
            xatol=rule.xtol,
            fatol=0.0,
            frtol=rule.ftol,
            initial_simplex=simplex,
        )
        nit, nfev, rejected = nit + out.nit, nfev + out.nfev, rejected + out.rejected
        legs.append(Leg(out.nit, out.nfev, out.fun, "tolerance" if out.converged else "leg cap"))
        gain = f_best - out.fun
        if out.fun < f_best:
            x_best, f_best = np.array(out.x, copy=True), float(out.fun)
        if not out.converged and out.nit >= left:
            reason = "iteration cap"  # the budget ran out inside this leg
            break
        if math.isfinite(gain) and gain <= rule.improvement * abs(f_best):
            reason = "no improvement"
            break
    return RestartedResult(x_best, f_best, nit, nfev, rejected, reason, tuple(legs))
