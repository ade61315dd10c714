"""The search's state: certify, simulate, score and record batches of candidates.

Examples
--------
>>> PENALTY
10.0
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from bondpbc.errors import ParameterError
from bondpbc.search.families import (
    LinearPlant,
    StateFeedbackFamily,
    certify,
    linear_plant,
)
from bondpbc.search.problem import (
    Constraint,
    DesignProblem,
    Objective,
)
from bondpbc.search.result import Candidate
from bondpbc.search.single import certify_gain

__all__ = ["PENALTY"]

PENALTY = 10.0
#: ``gains -> (metrics, done)`` per stage, the last with every scenario
#: (:meth:`bondpbc.search.evaluate.Evaluator.evaluate_staged`)
Staged = Callable[
    [np.ndarray, frozenset[str] | None], Iterator[tuple[dict[str, np.ndarray], np.ndarray]]
]


@dataclass
class _Batch:
    """Candidates of one family (mutable while the search runs; frozen into the result)."""

    family: Any
    theta: np.ndarray
    name: str


class _Runner:
    """The search's state: evaluator, scoring and the collected rows."""

    def __init__(
        self,
        problem: DesignProblem,
        simulate: Callable[[np.ndarray], dict[str, np.ndarray]],
        workers: int = 1,
        staged: Staged | None = None,
    ):
        self.problem = problem
        self.workers = workers  # processes for symbolic derivations (structures)
        self.lp: LinearPlant = linear_plant(problem.plant)
        self.simulate = simulate
        # the local evaluator's scenarios by stages (lazy costs); else one stage: simulate
        self.staged: Staged = staged or (lambda K, names: iter([(simulate(K), self._all)]))
        self._all = np.ones(len(problem.scenarios), dtype=bool)
        self.rows: list[Candidate] = []
        self.failures: list[dict[str, str]] = []
        self.enumerated = 0
        self.solved = 0
        g = [s.group for s in problem.scenarios]
        self.masks = {grp: np.array([x == grp for x in g]) for grp in problem.groups}
        self._masks_over: dict[tuple[str, ...], np.ndarray] = {}
        # the metrics penalised() reads (the primary objective and the limits)
        self._needed = frozenset(
            [problem.primary.metric, *(c.metric for c in problem.constraints)]
        ) - {"min_damping_ratio"}
        items: list[Objective | Constraint] = [*problem.objectives, *problem.constraints]
        for o in items:
            missing = [grp for grp in o.over if grp not in self.masks]
            if missing:
                raise ParameterError(
                    f"problem '{problem.name}': {o.metric} is taken over scenario groups "
                    f"{missing}, which have no scenarios (groups: {list(problem.groups)})"
                )

    # -------------------------------------------------------------- scoring
    def _over(self, over: tuple[str, ...]) -> np.ndarray:
        """The scenario mask of ``over`` (every scenario when empty), built once per tuple."""
        hit = self._masks_over.get(over)
        if hit is None:
            if not over:
                hit = np.ones(len(self.problem.scenarios), dtype=bool)
            else:
                hit = np.any([self.masks[g] for g in over], axis=0)
            hit.flags.writeable = False
            self._masks_over[over] = hit
        return hit

    def score(
        self,
        K: np.ndarray,
        metrics: dict[str, np.ndarray],
        eigenvalues: np.ndarray | None = None,
    ) -> list[dict[str, Any]]:
        """Objectives and constraints per candidate (``eigenvalues``: the certificate's)."""
        C = K.shape[0]
        obj: dict[str, np.ndarray] = {}
        for o in self.problem.objectives:
            vals = metrics[o.metric][:, self._over(o.over)]
            obj[o.metric] = vals.mean(axis=1) if o.aggregate == "mean" else vals.max(axis=1)
        if eigenvalues is None:
            Acl = self.lp.A + self.lp.Bu[None, :, None] * K[:, None, :]
            ev = np.linalg.eigvals(Acl)
        else:
            ev = eigenvalues
        zeta = (-ev.real / np.maximum(np.abs(ev), 1e-300)).min(axis=1)
        cons: dict[str, np.ndarray] = {}
        for c in self.problem.constraints:
            if c.metric == "min_damping_ratio":
                cons[c.metric] = zeta
                continue
            vals = metrics[c.metric][:, self._over(c.over)]
            cons[c.metric] = vals.max(axis=1) if c.bound == "max" else vals.min(axis=1)
        out = []
        for i in range(C):
            out.append(
                {
                    "objectives": {k: float(v[i]) for k, v in obj.items()},
                    "constraints": {
                        c.metric: (float(cons[c.metric][i]), c.limit, c.holds(cons[c.metric][i]))
                        for c in self.problem.constraints
                    },
                }
            )
        return out

    def penalised(self, sc: dict[str, Any]) -> float:
        """Primary objective plus a penalty per relative limit violation (for optimisers)."""
        f = sc["objectives"][self.problem.primary.metric]
        if not math.isfinite(f):
            return 1e6
        pen = 0.0
        for c in self.problem.constraints:
            v, lim, _ = sc["constraints"][c.metric]
            if not math.isfinite(v):
                return 1e6
            gap = (v - lim) if c.bound == "max" else (lim - v)
            pen += max(0.0, gap) / max(abs(lim), 1e-9)
        return f * (1.0 + PENALTY * pen) + PENALTY * pen

    # -------------------------------------------------------------- running
    def run(
        self, batch: _Batch, origin: str, structure: str, record: bool = True
    ) -> list[Candidate]:
        """Certify a batch, simulate its certified members, record every row."""
        fam = batch.family
        theta = np.atleast_2d(batch.theta)
        K, Jd, Rd, Pd = fam.matrices(theta)
        cert = certify(self.lp, K, Jd, Rd, Pd)
        if record:
            self.enumerated += len(theta)
            self.solved += len(theta)
        ok = np.flatnonzero(cert.holds)
        scores: dict[int, dict[str, Any]] = {}
        if ok.size:
            metrics = self.simulate(K[ok])
            scored = self.score(K[ok], metrics, cert.eigenvalues[ok])
            for j, sc in zip(ok, scored, strict=True):
                scores[int(j)] = sc
        out = []
        names = tuple(fam.param_names)
        for i in range(len(theta)):
            sc = scores.get(i, {"objectives": {}, "constraints": {}})
            cand = Candidate(
                name=f"{batch.name}#{len(self.rows) + 1}" if record else batch.name,
                origin=origin,
                structure=structure,
                params=dict(zip(names, (float(v) for v in theta[i]), strict=True)),
                certified=bool(cert.holds[i]),
                failed_check=str(cert.failed[i]),
                objectives=sc["objectives"],
                constraints=sc["constraints"],
                K=tuple(float(v) for v in K[i]),
                Jd=Jd[i].copy(),
                Rd=Rd[i].copy(),
                Pd=Pd[i].copy(),
                edits=tuple(str(e) for e in getattr(fam, "edits", ())),
            )
            out.append(cand)
            if record:
                self.rows.append(cand)
        return out

    def evaluate_one(self, fam: Any, theta: np.ndarray) -> float:
        """Penalised objective of one ``theta`` (optimisers), without recording it."""
        return self.lazy_cost(fam, theta)

    def lazy_cost(
        self,
        fam: Any,
        theta: np.ndarray,
        above: float = math.inf,
        objective: Callable[[np.ndarray], float] | None = None,
    ) -> float:
        """The penalised cost of one ``theta`` (with ``objective``: that function of
        ``K`` as the primary objective) exactly when it is at most ``above``; else
        possibly a lower bound of it that exceeds ``above``
        (:func:`bondpbc.search.neldermead.nelder_mead`).

        The certificate first (:func:`bondpbc.search.single.certify_gain` for a plain
        state feedback, the batched one otherwise: the same verdict); then the bound
        before each stage of the simulation (:attr:`staged`): the objective given (it
        needs no simulation) with no penalty, then the penalty of the scenarios simulated
        so far.  Every metric is at least zero and the penalised cost grows with the
        objective and with each limit's violation, so the scenarios not yet simulated
        taken as zero (for a ``min`` limit: left out) give a lower bound.  The exact
        value is the arithmetic of :meth:`score` and :meth:`penalised`, to the bit.
        """
        if type(fam) is StateFeedbackFamily:  # theta is K
            K = np.atleast_2d(np.asarray(theta, dtype=float))
            holds, eig = certify_gain(self.lp, K[0])
        else:
            K, Jd, Rd, Pd = fam.matrices(np.atleast_2d(theta))
            cert = certify(self.lp, K, Jd, Rd, Pd)
            holds, eig = bool(cert.holds[0]), cert.eigenvalues
        if not holds:
            return 1e6
        f = None
        if objective is not None:
            f = objective(K)
            if not math.isfinite(f):
                return 1e6
            if f > above:
                return f
        for metrics, done in self.staged(K, self._needed):
            exact = bool(done.all())
            lb = self._bound(metrics, done, eig, f, exact)
            if exact or lb > above:
                return lb
        raise AssertionError("the last stage simulates every scenario")

    def _bound(
        self,
        metrics: dict[str, np.ndarray],
        done: np.ndarray,
        eigenvalues: np.ndarray,
        f: float | None,
        exact: bool,
    ) -> float:
        """:meth:`penalised` of one candidate from the scenarios ``done`` (``exact``:
        all of them, the value of ``penalised(score(...))`` to the bit; else a lower
        bound), with ``f`` as the primary objective when given."""
        prim = self.problem.primary
        if f is None:
            vals = metrics[prim.metric][:, self._over(prim.over)]  # as in score
            f = float((vals.mean(axis=1) if prim.aggregate == "mean" else vals.max(axis=1))[0])
        if not math.isfinite(f):
            return 1e6
        pen = 0.0
        for c in self.problem.constraints:
            if c.metric == "min_damping_ratio":
                ev = eigenvalues
                v = float((-ev.real / np.maximum(np.abs(ev), 1e-300)).min(axis=1)[0])
            elif c.bound == "max":
                v = float(metrics[c.metric][:, self._over(c.over)].max(axis=1)[0])
            else:  # the minimum over the scenarios done is at least the true one
                sel = self._over(c.over) & done
                if not sel.any():
                    continue
                v = float(metrics[c.metric][:, sel].min(axis=1)[0])
                if not (exact or math.isfinite(v)):
                    continue
            if not math.isfinite(v):
                return 1e6
            gap = (v - c.limit) if c.bound == "max" else (c.limit - v)
            pen += max(0.0, gap) / max(abs(c.limit), 1e-9)
        return f * (1.0 + PENALTY * pen) + PENALTY * pen
