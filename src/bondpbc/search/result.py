"""The search's results: :class:`Candidate` and :class:`SearchResult` (tidy table, JSON).

Examples
--------
>>> c = Candidate("x", "passive", "Vc = 0", {}, True, "", {"wk_rms_acceleration": 1.0},
...               {"peak_control": (0.0, 1.0, True)}, (0.0,) * 4)
>>> c.within_limits, c.as_dict()["constraints"]["peak_control"]
(True, {'value': 0.0, 'limit': 1.0, 'holds': True})
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from bondpbc.search.problem import DesignProblem

__all__ = ["Candidate", "OptimiserRun", "SearchResult"]


def _num(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


@dataclass(frozen=True)
class OptimiserRun:
    """One optimiser run of a generator: its start, how much work and why it stopped.

    Attributes
    ----------
    generator, start
        The generator kind (``h2_optimal``, ``state_feedback``) and which start.
    rule
        The stopping rule (the generator's ``stopping`` option: ``restarts`` or
        ``scipy``).
    iterations, evaluations, best_cost
        Nelder-Mead iterations and cost evaluations (over every leg) and the best
        penalised cost found.
    reason
        What stopped it: ``no improvement`` (a restart from the best vertex lowered the
        cost by no more than the rule's ``improvement``), ``iteration cap``,
        ``evaluation cap`` or (``scipy``) ``tolerance``.
    legs
        ``(iterations, evaluations, best_cost, reason)`` of each leg (``tolerance`` or
        ``leg cap``); empty for ``scipy``.

    Examples
    --------
    >>> run = OptimiserRun("h2_optimal", "H2 bounds", "restarts", 90, 170, 0.68, "no improvement",
    ...                    ((50, 95, 0.69, "tolerance"), (40, 75, 0.68, "tolerance")))
    >>> run.as_dict()["legs"][1]["evaluations"]
    75
    """

    generator: str
    start: str
    rule: str
    iterations: int
    evaluations: int
    best_cost: float
    reason: str
    legs: tuple[tuple[int, int, float, str], ...] = ()

    def as_dict(self) -> dict[str, Any]:
        """JSON shape (each leg a ``{iterations, evaluations, best_cost, reason}``)."""
        keys = ("iterations", "evaluations", "best_cost", "reason")
        return {
            "generator": self.generator,
            "start": self.start,
            "rule": self.rule,
            "iterations": self.iterations,
            "evaluations": self.evaluations,
            "best_cost": self.best_cost,
            "reason": self.reason,
            "legs": [dict(zip(keys, leg, strict=True)) for leg in self.legs],
        }


@dataclass(frozen=True)
class Candidate:
    """One candidate design: where it came from, its certificate, objectives and limits.

    Attributes
    ----------
    name, origin, structure
        Label, generator (``passive``, ``thesis``, ``skyhook``, ``h2``, ``edits``,
        ``state_feedback``) and the structure (edit set, family).
    params
        The numeric design parameters (``theta``).
    certified, failed_check
        Numeric certificate verdict and its first failing check.
    objectives
        Objective name -> value (empty when not certified: never simulated).
    constraints
        Constraint name -> ``(value, limit, holds)``.
    K
        Law gains ``Vc = K x`` (states ``p_s, p_us, q_s, q_t``).
    Jd, Rd, Pd
        The IDA-PBC target: ``Hd = x' Pd x / 2``, ``x' = (Jd - Rd) dHd + g_d vin``.
    edits
        The bond-graph edits the design came from (``edits`` origin).

    Examples
    --------
    >>> Candidate("x", "h2", "", {}, False, "eigenvalues", {}, {}, ()).within_limits
    False
    """

    name: str
    origin: str
    structure: str
    params: Mapping[str, float]
    certified: bool
    failed_check: str
    objectives: Mapping[str, float]
    constraints: Mapping[str, tuple[float, float, bool]]
    K: tuple[float, ...]
    Jd: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)), repr=False, compare=False)
    Rd: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)), repr=False, compare=False)
    Pd: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)), repr=False, compare=False)
    edits: tuple[str, ...] = ()

    @property
    def within_limits(self) -> bool:
        """Certified, simulated, and every constraint holds."""
        return (
            self.certified
            and bool(self.objectives)
            and all(h for _, _, h in self.constraints.values())
        )

    @property
    def broken(self) -> list[str]:
        """Names of the constraints that do not hold."""
        return [k for k, (_, _, h) in self.constraints.items() if not h]

    def as_score(self) -> dict[str, Any]:
        """``{"objectives", "constraints"}`` as the engine scores them."""
        return {"objectives": dict(self.objectives), "constraints": dict(self.constraints)}

    def as_dict(self, spec: str | None = None, spec_reason: str | None = None) -> dict[str, Any]:
        """JSON shape: ``{name, origin, certified, objectives, constraints, spec, ...}``;
        ``spec_reason`` (only when ``spec`` is ``None`` and a reason is given): why there
        is no spec file."""
        extra = {"spec_reason": spec_reason} if spec is None and spec_reason else {}
        return {
            "name": self.name,
            "origin": self.origin,
            "structure": self.structure,
            "certified": self.certified,
            "failed_check": self.failed_check or None,
            "within_limits": self.within_limits,
            "params": dict(self.params),
            "objectives": {k: _num(v) for k, v in self.objectives.items()},
            "constraints": {
                k: {"value": _num(v), "limit": lim, "holds": bool(h)}
                for k, (v, lim, h) in self.constraints.items()
            },
            "law": {"Vc": dict(zip(("p_s", "p_us", "q_s", "q_t"), self.K, strict=False))},
            "edits": list(self.edits),
            "spec": spec,
            **extra,
        }

    def describe(self) -> str:
        """Readable: the edits or (Jd, Rd, Pd), and the law with its numeric gains."""
        names = ("p_s", "p_us", "q_s", "q_t")
        law = " ".join(f"{g:+.6g}*{n}" for g, n in zip(self.K, names, strict=False))
        lines = [f"{self.name} [{self.origin}] {self.structure}"]
        if self.params:
            lines.append("  params: " + ", ".join(f"{k} = {v:.6g}" for k, v in self.params.items()))
        if self.edits:
            lines.append("  edits: " + "; ".join(self.edits))
        lines.append(f"  law: Vc = {law}")
        if self.Pd.size and np.all(np.isfinite(self.Pd)):
            with np.printoptions(precision=4, suppress=False, linewidth=100):
                lines.append("  Hd = x' Pd x / 2, Pd =\n" + _indent(np.array2string(self.Pd)))
                lines.append("  Jd =\n" + _indent(np.array2string(self.Jd)))
                lines.append("  Rd =\n" + _indent(np.array2string(self.Rd)))
        cert = "holds" if self.certified else f"fails: {self.failed_check}"
        lines.append(f"  certificate: {cert}")
        for k, v in self.objectives.items():
            lines.append(f"  {k} = {v:.6g}")
        for k, (v, lim, h) in self.constraints.items():
            lines.append(f"  {k} = {v:.6g} (limit {lim:g}) {'ok' if h else 'BROKEN'}")
        return "\n".join(lines)


def _indent(text: str) -> str:
    return "\n".join("    " + line for line in text.splitlines())


@dataclass(frozen=True)
class SearchResult:
    """Everything a search found, ranked.

    Attributes
    ----------
    problem
        The :class:`~bondpbc.search.problem.DesignProblem`.
    candidates
        Every candidate, in generation order.
    failures
        Structures the engine could not solve (incompatible edit sets): structure, reason.
    best
        Certified candidates within every limit, best first (at most ``problem.top``).
    baselines
        ``passive``, ``thesis``, ``skyhook`` and ``h2_optimal`` (those the plant has).
    counts
        ``enumerated``, ``solved``, ``certified``, ``within_limits``.
    seconds, rate_per_minute
        Wall time and candidates per minute.
    optimiser_runs
        Each optimiser run (:class:`OptimiserRun`: iterations, evaluations, best cost
        and the rule that stopped it), in the order the generators ran them.

    Examples
    --------
    >>> from dataclasses import replace
    >>> from bondpbc.search import load_problem, run_search
    >>> p = load_problem("quarter_car_comfort")
    >>> r = run_search(replace(p, scenarios=p.scenarios[:3], generators=p.generators[:1]),
    ...                progress=False)
    >>> list(r.table().columns[:4])
    ['name', 'origin', 'structure', 'certified']
    """

    problem: DesignProblem
    candidates: tuple[Candidate, ...]
    failures: tuple[Mapping[str, str], ...]
    best: tuple[Candidate, ...]
    baselines: Mapping[str, Candidate]
    counts: Mapping[str, int]
    seconds: float
    rate_per_minute: float
    optimiser_runs: tuple[OptimiserRun, ...] = ()

    @classmethod
    def collect(
        cls,
        problem: DesignProblem,
        rows: Sequence[Candidate],
        failures: Sequence[Mapping[str, str]],
        baselines: Mapping[str, Candidate],
        enumerated: int,
        solved: int,
        seconds: float,
        optimiser_runs: Sequence[OptimiserRun] = (),
    ) -> SearchResult:
        """Rank and count (used by :func:`bondpbc.search.run_search`)."""
        prim = problem.primary.metric
        ok = sorted((c for c in rows if c.within_limits), key=lambda c: c.objectives[prim])
        counts = {
            "enumerated": int(enumerated),
            "solved": int(solved),
            "certified": sum(c.certified for c in rows),
            "within_limits": len(ok),
        }
        rate = 60.0 * len(rows) / seconds if seconds > 0 else 0.0
        return cls(
            problem,
            tuple(rows),
            tuple(failures),
            tuple(ok[: problem.top]),
            dict(baselines),
            counts,
            seconds,
            rate,
            tuple(optimiser_runs),
        )

    def table(self) -> Any:
        """Tidy pandas DataFrame: one row per candidate.

        Columns: name, origin, structure, certified, failed_check, within_limits, one
        column per objective, ``<constraint>`` value and ``<constraint>_holds``, the gains
        ``K_<state>`` and ``params`` (JSON text).
        """
        import pandas as pd

        recs = []
        for c in self.candidates:
            rec: dict[str, Any] = {
                "name": c.name,
                "origin": c.origin,
                "structure": c.structure,
                "certified": c.certified,
                "failed_check": c.failed_check,
                "within_limits": c.within_limits,
            }
            for o in self.problem.objectives:
                rec[o.metric] = c.objectives.get(o.metric, math.nan)
            for k in self.problem.constraints:
                v = c.constraints.get(k.metric)
                rec[k.metric] = v[0] if v else math.nan
                rec[f"{k.metric}_holds"] = bool(v[2]) if v else False
            for n, g in zip(("p_s", "p_us", "q_s", "q_t"), c.K, strict=False):
                rec[f"K_{n}"] = g
            rec["params"] = json.dumps(dict(c.params))
            recs.append(rec)
        return pd.DataFrame.from_records(recs)

    def to_csv(self, path: str | Path) -> Path:
        """Write :meth:`table` as CSV; returns the path."""
        p = Path(path)
        self.table().to_csv(p, index=False)
        return p

    def to_parquet(self, path: str | Path) -> Path:
        """Write :meth:`table` as Parquet (pyarrow); returns the path."""
        p = Path(path)
        self.table().to_parquet(p, index=False)
        return p

    def as_dict(
        self, specs: Mapping[str, str] | None = None, reasons: Mapping[str, str] | None = None
    ) -> dict[str, Any]:
        """The JSON of ``bondpbc search --json`` (``reasons``: why an entry has no spec,
        keyed as ``specs``: the candidate's name, ``baseline:<key>`` for a baseline)."""
        specs, reasons = specs or {}, reasons or {}
        return {
            "problem": self.problem.name,
            "counts": dict(self.counts),
            "best": [c.as_dict(specs.get(c.name), reasons.get(c.name)) for c in self.best],
            "baselines": {
                k: c.as_dict(specs.get(f"baseline:{k}"), reasons.get(f"baseline:{k}"))
                for k, c in self.baselines.items()
            },
            "failures": [dict(f) for f in self.failures],
            "failed_checks": self.failed_checks(),
            "seconds": self.seconds,
            "rate_per_minute": self.rate_per_minute,
            "optimiser_runs": [run.as_dict() for run in self.optimiser_runs],
        }

    def failed_checks(self) -> dict[str, int]:
        """How many candidates failed each certificate check (and incompatible structures)."""
        out: dict[str, int] = {}
        for c in self.candidates:
            if not c.certified:
                out[c.failed_check] = out.get(c.failed_check, 0) + 1
        if self.failures:
            out["incompatible structure"] = len(self.failures)
        return out

    def markdown(self, top: int = 5) -> str:
        """The search as a Markdown report section: counts, then best designs and baselines.

        One row a design (the ``top`` best within every limit, then each baseline), one
        column an objective, one a constraint (``value (limit) ok|BROKEN``), and the
        certificate verdict; every figure is the run's own.

        Examples
        --------
        >>> from bondpbc.search import load_problem
        >>> c = Candidate("passive", "passive", "Vc = 0", {}, True, "",
        ...               {"wk_rms_acceleration": 0.5}, {"peak_control": (0.0, 1.0, True)},
        ...               (0.0,) * 4)
        >>> r = SearchResult.collect(load_problem("quarter_car_comfort"), [c], [],
        ...                          {"passive": c}, 1, 1, 1.0)
        >>> r.markdown().splitlines()[0]
        '## Design search: quarter_car_comfort'
        >>> r.markdown().splitlines()[2].split(" (")[0]
        'Candidates counted: 1 enumerated, 1 solved, 1 certified, 1 within limits'
        """
        n = self.counts
        rows = [("best", c) for c in self.best[:top]]
        rows += [(f"baseline: {k}", c) for k, c in self.baselines.items()]
        objs = sorted({k for _, c in rows for k in c.objectives})
        cons = sorted({k for _, c in rows for k in c.constraints})
        lines = [
            f"## Design search: {self.problem.name}",
            "",
            f"Candidates counted: {n['enumerated']} enumerated, {n['solved']} solved, "
            f"{n['certified']} certified, {n['within_limits']} within limits "
            f"({self.seconds:.1f} s, {self.rate_per_minute:.0f} candidates per minute).",
            "",
            "Failed checks: "
            + (", ".join(f"{k}: {v}" for k, v in self.failed_checks().items()) or "none")
            + ".",
            "",
            "| design | origin | certificate | " + " | ".join(objs + cons) + " |",
            "|" + "---|" * (3 + len(objs) + len(cons)),
        ]
        for role, c in rows:
            cert = "holds" if c.certified else f"fails: {c.failed_check}"
            cells = [f"{role}: {c.name}", c.origin, cert]
            cells += [f"{c.objectives[k]:.4g}" if k in c.objectives else "-" for k in objs]
            for k in cons:
                if k in c.constraints:
                    v, lim, h = c.constraints[k]
                    cells.append(f"{v:.4g} ({lim:.4g}) {'ok' if h else 'BROKEN'}")
                else:
                    cells.append("-")
            lines.append("| " + " | ".join(cells) + " |")
        if not self.best:
            lines += ["", "No candidate is certified and within every limit."]
        lines += self._optimiser_lines()
        return "\n".join(lines) + "\n"

    def _optimiser_lines(self) -> list[str]:
        """One line per optimiser run: start, work, best cost, the rule that stopped it."""
        if not self.optimiser_runs:
            return []
        out = ["", "Optimiser runs (Nelder-Mead):", ""]
        for run in self.optimiser_runs:
            out.append(
                f"- {run.generator} from {run.start}: {run.iterations} iterations, "
                f"{run.evaluations} evaluations in {max(len(run.legs), 1)} leg(s), "
                f"best cost {run.best_cost:.6g}; stopped by {run.reason} ({run.rule})."
            )
        return out

    def summary(self) -> str:
        """Readable text: counts, the winners (edits or Jd/Rd/Hd, law, gains), baselines."""
        n = self.counts
        lines = [
            f"search '{self.problem.name}': {n['enumerated']} enumerated, {n['solved']} solved, "
            f"{n['certified']} certified, {n['within_limits']} within limits "
            f"({self.seconds:.1f} s, {self.rate_per_minute:.0f} candidates/min)",
            "failed checks: "
            + (", ".join(f"{k}: {v}" for k, v in self.failed_checks().items()) or "none"),
            "",
            "best:",
        ]
        lines += [c.describe() for c in self.best] or ["  (no candidate within every limit)"]
        lines += ["", "baselines:"]
        for k, c in self.baselines.items():
            lines.append(f"[{k}] " + c.describe())
        return "\n".join(lines)
