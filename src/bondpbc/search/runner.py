"""The search's state: certify, simulate, score and record batches of candidates.

Examples
--------
>>> PENALTY
10.0
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np

from bondpbc.search.families import (
    LinearPlant,
    StateFeedbackFamily,
    certify,
    linear_plant,
)
from bondpbc.search.problem import (
    DesignProblem,
)
from bondpbc.search.result import Candidate, OptimiserRun
from bondpbc.search.single import certify_gain

if TYPE_CHECKING:
    from bondpbc.search.evaluate import Evaluator

__all__ = ["PENALTY"]

PENALTY = 10.0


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
        evaluator: Evaluator | None = None,
    ):
        self.problem = problem
        self.workers = workers  # processes for symbolic derivations (structures)
        self.lp: LinearPlant = linear_plant(problem.plant)
        self.simulate = simulate
        # the local evaluator (``simulate`` is its evaluate): the optimisers' lean path
        self.evaluator = evaluator
        self.rows: list[Candidate] = []
        self.failures: list[dict[str, str]] = []
        self.enumerated = 0
        self.solved = 0
        # one record per optimiser run (generator, start, rule, counts, best, reason)
        self.optimiser_runs: list[OptimiserRun] = []
        g = [s.group for s in problem.scenarios]
        self.masks = {grp: np.array([x == grp for x in g]) for grp in problem.groups}
        self._masks_over: dict[tuple[str, ...], np.ndarray] = {}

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

    def record_optimiser(
        self,
        generator: str,
        start: str,
        rule: str,
        nit: int,
        nfev: int,
        fun: float,
        reason: str,
        legs: tuple[tuple[int, int, float, str], ...],
    ) -> None:
        """Record one optimiser run: which rule stopped it, after how much work."""
        self.optimiser_runs.append(
            OptimiserRun(generator, start, rule, int(nit), int(nfev), float(fun), reason, legs)
        )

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
        state feedback, the batched one otherwise: the same verdict); then the objective
        given (it needs no simulation) with no penalty; then the local evaluator's
        simulation (:meth:`bondpbc.search.evaluate.Evaluator.lazy_penalised`: its
        stages, shortest first, in one compiled call), bounded every
        :data:`bondpbc.search._qc_lanes.CHUNK` steps by
        :func:`bondpbc.search._score.penalised_raw` of the sums and peaks so far (a
        lower bound; with every scenario finished, :meth:`penalised` of :meth:`score`,
        to the bit) and stopped as soon as the bound exceeds ``above``.  Without a local
        quarter-car evaluator: :meth:`penalised` of :meth:`score` of ``simulate``.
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
        f = math.nan
        if objective is not None:
            f = objective(K)
            if not math.isfinite(f):
                return 1e6
            if f > above:
                return f
        ev = self.evaluator
        if ev is None or not ev.lanes_for(K):  # the general path, exactly the old one
            sc = self.score(K, self.simulate(K), eig)[0]
            if objective is not None:
                sc["objectives"][self.problem.primary.metric] = f
            return self.penalised(sc)
        zeta = 0.0
        if self._spec[-1]:  # a damping-ratio limit: as score computes it
            zeta = float((-eig.real / np.maximum(np.abs(eig), 1e-300)).min(axis=1)[0])
        prim, prim_idx, cons, limits, ptr, idx, _ = self._spec
        spec = (ev.durations, prim, prim_idx, cons, limits, ptr, idx)
        return ev.lazy_penalised(K, spec, f, zeta, PENALTY, above)

    @cached_property
    def _spec(self) -> tuple[Any, ...]:
        """:meth:`penalised` as arrays for :func:`bondpbc.search._score.penalised_raw`."""
        from bondpbc.search.evaluate import raw_column

        def where(over: tuple[str, ...]) -> np.ndarray:
            return np.flatnonzero(self._over(over)).astype(np.int64)

        pr = self.problem.primary
        col, rms = raw_column(pr.metric)
        prim = np.array([col, rms, pr.aggregate == "mean"], dtype=np.int64)
        cons = np.zeros((len(self.problem.constraints), 3), dtype=np.int64)
        limits = np.zeros(len(self.problem.constraints))
        ptr = [0]
        idx: list[np.ndarray] = []
        damping = False
        for k, c in enumerate(self.problem.constraints):
            if c.metric == "min_damping_ratio":
                cons[k] = (-1, 0, c.bound == "max")
                damping = True
            else:
                cons[k] = (*raw_column(c.metric), c.bound == "max")
                idx.append(where(c.over))
            limits[k] = c.limit
            ptr.append(ptr[-1] + (len(idx[-1]) if cons[k, 0] >= 0 else 0))
        flat = np.concatenate(idx) if idx else np.zeros(0, dtype=np.int64)
        return (prim, where(pr.over), cons, limits, np.array(ptr, np.int64), flat, damping)
