"""The candidate generators of the design search (one function per ``[[generators]]`` kind).

Each takes the search's runner, its :class:`~bondpbc.search.problem.GeneratorSpec` and the
search's random generator, and hands batches of ``theta`` to ``runner.run`` (certify,
simulate, record).  The kinds are described in :mod:`bondpbc.search.engine`.

Examples
--------
>>> sorted(GENERATORS)
['edits', 'h2', 'h2_optimal', 'passive', 'skyhook', 'state_feedback', 'thesis']
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from functools import lru_cache
from typing import Any

import numpy as np

from bondpbc.errors import ParameterError
from bondpbc.search.families import (
    EngineFamily,
    H2Family,
    SkyhookFamily,
    StateFeedbackFamily,
)
from bondpbc.search.neldermead import nelder_mead
from bondpbc.search.problem import (
    DesignProblem,
    GeneratorSpec,
)
from bondpbc.search.restarts import RestartedResult, RestartRule, restarted_nelder_mead
from bondpbc.search.runner import _Batch, _Runner

__all__ = ["GENERATORS", "edit_structures", "h2_bounds_gain", "thesis_family"]


# ------------------------------------------------------------------ generators
def _log_grid(lo: float, hi: float, n: int) -> np.ndarray:
    return np.geomspace(lo, hi, n)


def _range(g: GeneratorSpec, key: str, default: list[float]) -> tuple[float, float]:
    """A ``[lo, hi]`` option, checked."""

    v = g.option(key, default)
    try:
        lo, hi = (float(x) for x in v)
    except (TypeError, ValueError):
        raise ParameterError(f"generator '{g.kind}': {key} = {v!r}; give [lo, hi]") from None
    if not (0 < lo <= hi) and g.kind != "skyhook":
        raise ParameterError(f"generator '{g.kind}': {key} = {v!r}; give 0 < lo <= hi")
    return lo, hi


#: the options of a Nelder-Mead generator's stopping rule (:class:`RestartRule` fields)
_RULE_OPTIONS = ("step", "xtol", "ftol", "improvement", "leg_iterations", "evaluations")


def _minimise(
    r: _Runner,
    g: GeneratorSpec,
    cost: Callable[[np.ndarray, float], float],
    n: int,
    iterations: int,
    start: str,
) -> tuple[np.ndarray, float]:
    """Nelder-Mead from ``z = 0`` under the generator's stopping rule: the best ``z``, its cost.

    ``stopping = "restarts"`` (the default): :func:`restarted_nelder_mead` with the
    generator's options ``step``, ``xtol``, ``ftol``, ``improvement``,
    ``leg_iterations``, ``evaluations`` and ``iterations`` (:class:`RestartRule`'s
    fields and defaults).  ``stopping = "scipy"``: one run of scipy's steps with its
    absolute tolerances ``xatol = 1e-6``, ``fatol = 1e-9`` from scipy's simplex around
    ``z = 0`` (the rule before restarts).  Either way the run is recorded
    (``_Runner.optimiser_runs``): generator, start, iterations, evaluations, best cost
    and the reason it stopped.
    """
    how = str(g.option("stopping", "restarts"))
    z0 = np.zeros(n)
    if how == "scipy":
        out = nelder_mead(cost, z0, maxiter=iterations, xatol=1e-6, fatol=1e-9)
        reason = "tolerance" if out.converged else "iteration cap"
        r.record_optimiser(g.kind, start, how, out.nit, out.nfev, out.fun, reason, ())
        return np.asarray(out.x), float(out.fun)
    # "restarts": the options were checked when the GeneratorSpec was built
    # (bondpbc.search.generator_options, RestartRule's own checks)
    given = {k: g.option(k, None) for k in _RULE_OPTIONS}
    kw: dict[str, Any] = {k: v for k, v in given.items() if v is not None}
    rule = RestartRule(iterations=iterations, **kw)
    res: RestartedResult = restarted_nelder_mead(cost, z0, rule)
    legs = tuple((leg.nit, leg.nfev, leg.fun, leg.reason) for leg in res.legs)
    r.record_optimiser(g.kind, start, how, res.nit, res.nfev, res.fun, res.reason, legs)
    return np.asarray(res.x), float(res.fun)


def _gen_passive(r: _Runner, g: GeneratorSpec, rng: np.random.Generator) -> None:
    r.run(
        _Batch(StateFeedbackFamily(r.lp, "passive"), np.zeros((1, 4)), "passive"),
        "passive",
        "Vc = 0",
    )


def quarter_car_set(problem: DesignProblem) -> Any:
    """The thesis parameter set of ``problem`` on the problem's own plant: the set's name
    when the plant is the set's bundled model, else the set (its alpha, Kp and bump) with
    the problem's plant as its model, so that the thesis law, the H2 problem and the H2
    starts are derived for the car that is searched, not for the bundled one.

    Examples
    --------
    >>> from bondpbc.search.problem import load_problem
    >>> quarter_car_set(load_problem("quarter_car_comfort"))
    'appendix'
    """
    from dataclasses import replace as _replace

    from bondpbc.bondgraph.library import resolve
    from bondpbc.cases.suspension import PARAMETER_SETS

    ps = PARAMETER_SETS[problem.parameter_set]
    own = resolve(problem.plant).resolve()
    if own == resolve(ps.model).resolve():
        return problem.parameter_set
    return _replace(ps, model=str(own))


def thesis_spec_name(parameter_set: str) -> str:
    """The bundled thesis spec of a parameter set.

    Examples
    --------
    >>> thesis_spec_name("table51")
    'quarter_car_table51_thesis'
    """
    return "quarter_car_thesis" if parameter_set == "appendix" else "quarter_car_table51_thesis"


def thesis_family(problem: DesignProblem) -> EngineFamily:
    """The thesis's law (5.10) for the problem's parameter set, alpha and Kp free, on the
    problem's plant (:func:`quarter_car_set`).

    Examples
    --------
    >>> from bondpbc.search.problem import load_problem
    >>> thesis_family(load_problem("quarter_car_comfort")).param_names
    ('alpha', 'Kp')
    """
    which = quarter_car_set(problem)
    if isinstance(which, str):  # the bundled car (one cache key whoever asks)
        return _thesis_family_of(problem.parameter_set)
    return _thesis_family_of(problem.parameter_set, which.model)


@lru_cache(maxsize=4)
def _thesis_family_of(parameter_set: str, plant: str | None = None) -> EngineFamily:
    """The thesis spec's design: one derivation for both parameter sets (the same graph);
    ``plant``: the spec on that plant instead of its bundled one."""
    from dataclasses import replace as _replace

    from bondpbc.designs import load_spec
    from bondpbc.search.structures import design_family

    spec = load_spec(thesis_spec_name(parameter_set))
    if plant is not None:
        spec = _replace(spec, plant=plant)
    return design_family(spec, ("alpha", "Kp"), "thesis", "law (5.10)")


def _gen_thesis(r: _Runner, g: GeneratorSpec, rng: np.random.Generator) -> None:
    fam = thesis_family(r.problem)
    a_lo, a_hi = g.option("alpha", [1e-5, 1e-2])
    k_lo, k_hi = g.option("Kp", [0.1, 100.0])
    n = int(g.option("grid", 8))
    th = np.array(list(itertools.product(_log_grid(a_lo, a_hi, n), _log_grid(k_lo, k_hi, n))))
    r.run(_Batch(fam, th, "thesis"), "thesis", "law (5.10), alpha x Kp grid")


def _gen_skyhook(r: _Runner, g: GeneratorSpec, rng: np.random.Generator) -> None:
    from scipy.optimize import minimize_scalar

    fam = SkyhookFamily(r.lp)
    lo, hi = (float(v) for v in g.option("c_sky", [0.0, 2e4]))
    grid = np.linspace(lo, hi, int(g.option("grid", 41)))[:, None]
    cands = r.run(_Batch(fam, grid, "skyhook"), "skyhook", "F = -c_sky v_s")
    if g.option("optimiser", "bounded") == "bounded":
        best = min(cands, key=lambda c: r.penalised(c.as_score()) if c.certified else 1e9)
        c0 = best.params["c_sky"]
        step = (hi - lo) / max(len(grid) - 1, 1)
        a, b = max(lo, c0 - step), min(hi, c0 + step)
        res = minimize_scalar(
            lambda c: r.evaluate_one(fam, np.array([c])),
            bounds=(a, b),
            method="bounded",
            options={"xatol": 1e-3 * step},
        )
        r.run(
            _Batch(fam, np.array([[float(res.x)]]), "skyhook-opt"),
            "skyhook",
            "F = -c_sky v_s (optimised)",
        )


def _gen_h2(r: _Runner, g: GeneratorSpec, rng: np.random.Generator) -> None:
    fam = H2Family(r.lp)
    n = int(g.option("grid", 5))
    th = np.array(
        list(
            itertools.product(
                _log_grid(*_range(g, "vc_max", [0.05, 2.0]), n),
                _log_grid(*_range(g, "tyre_load_fraction", [0.02, 1.0]), n),
                _log_grid(*_range(g, "travel_max", [0.005, 0.2]), n),
            )
        )
    )
    r.run(_Batch(fam, th, "h2"), "h2", "LQR/H2 state feedback, Bryson limits grid")


def h2_bounds_gain(problem: DesignProblem) -> np.ndarray:
    """The H2-optimal gain with the problem's limits as H2 bounds (``h2_optimal``'s start).

    ``bondpbc.cases.suspension_baselines.h2_optimal`` (an LMI and SLSQP from three
    starts) under the problem's ``max`` limits on ``peak_control``,
    ``rms_tyre_load_fraction`` and ``peak_travel``; computed once per process for each
    parameter set and limits (a read-only ``(1, n)`` array).

    Examples
    --------
    >>> from bondpbc.search.problem import load_problem
    >>> K = h2_bounds_gain(load_problem("quarter_car_comfort"))
    >>> K.shape, K is h2_bounds_gain(load_problem("quarter_car_comfort"))
    ((1, 4), True)
    """
    lim = {c.metric: c.limit for c in problem.constraints if c.bound == "max"}
    return _h2_bounds_gain(
        quarter_car_set(problem),
        lim.get("peak_control", 1e9),
        lim.get("rms_tyre_load_fraction", 1e9),
        lim.get("peak_travel", 1e9),
    )


@lru_cache(maxsize=8)
def _h2_bounds_gain(which: Any, vc_max: float, tyre: float, travel: float) -> np.ndarray:
    from bondpbc.cases.suspension_baselines import SuspensionLimits
    from bondpbc.cases.suspension_baselines import h2_optimal as h2_opt

    sl = SuspensionLimits(vc_max=vc_max, tyre_load_fraction=tyre, travel_max=travel)
    K = np.array(np.atleast_2d(h2_opt(which, sl).K), dtype=float)
    K.flags.writeable = False
    return K


def _h2_objective(pr: Any, K: np.ndarray) -> float:
    """``output_norms(pr, K)["objective"]`` from the objective's rows alone (the same
    arithmetic in the same order: the same bits; the other outputs' norms unread).

    Examples
    --------
    >>> from bondpbc.cases.suspension_baselines import h2_comfort_problem
    >>> from bondpbc.designs.h2_problem import output_norms
    >>> pr, K = h2_comfort_problem("appendix"), np.array([[0.0, 0.0, 1.0, 2.0]])
    >>> _h2_objective(pr, K) == output_norms(pr, K)["objective"]
    True
    """
    from bondpbc.designs.h2_norms import gramian

    W = gramian(pr, K)
    K = np.atleast_2d(np.asarray(K, dtype=float))
    total = 0.0
    for name, (crow, d) in pr.rows.items():
        if name in pr.objective:
            row = crow.copy()
            row[: pr.n] += d @ K
            total += max(float(row @ W @ row), 0.0)
    return math.sqrt(total)


def _gen_h2_optimal(r: _Runner, g: GeneratorSpec, rng: np.random.Generator) -> None:
    """The H2-optimal state feedback under the problem's own (time-domain) limits.

    Objective: the exact H2 norm of the Wk-weighted body acceleration per unit white road
    velocity (``bondpbc.cases.suspension.h2_comfort_problem`` and ``output_norms``, the
    H2 baseline's problem); limits: the problem's constraints on its scenarios, as
    penalties.  Nelder-Mead from the H2-optimal gain of
    ``bondpbc.cases.suspension_baselines.h2_optimal`` (limits as H2 bounds, recorded as
    a candidate of its own) and from the best ``h2`` grid candidate within the limits.
    """
    from bondpbc.cases.suspension_baselines import h2_comfort_problem

    pr = h2_comfort_problem(quarter_car_set(r.problem))
    fam = StateFeedbackFamily(r.lp, "h2_optimal")
    K_c = h2_bounds_gain(r.problem)
    r.run(_Batch(fam, K_c, "h2_optimal-H2-bounds"), "h2_optimal", "H2-optimal, limits as H2 bounds")

    def h2(Kc: np.ndarray) -> float:
        return float(pr.level * _h2_objective(pr, Kc))

    starts = [("the H2-bounds gain", K_c[0])]
    grid = [c for c in r.rows if c.origin == "h2" and c.within_limits]
    if grid:
        prim = r.problem.primary.metric
        top = min(grid, key=lambda c: c.objectives[prim])
        starts.append((top.name, np.array(top.K)))
    best: tuple[float, np.ndarray] | None = None
    for label, K0 in starts:
        scale = np.abs(K0) + 1e-3 * (np.abs(K0).max() + 1e-12)

        # scipy's Nelder-Mead steps; a trial point is simulated only as far as it can
        # still be kept (the exact H2 norm first: the penalised cost is at least it)
        def cost(z: np.ndarray, above: float, K0: np.ndarray = K0, s: np.ndarray = scale) -> float:
            return r.lazy_cost(fam, K0 + z * s, above, h2)

        z, fx = _minimise(r, g, cost, K0.size, int(g.option("iterations", 600)), label)
        Kx = K0 + z * scale
        if best is None or fx < best[0]:
            best = (float(fx), Kx)
    assert best is not None
    r.run(
        _Batch(fam, best[1][None], "h2_optimal"),
        "h2_optimal",
        "H2-optimal under the problem's limits (Nelder-Mead on the exact H2 norm)",
    )


def _edit_sets(graph: Any, k: int) -> list[tuple[Any, ...]]:
    from bondpbc.bondgraph.graph import JUNCTIONS
    from bondpbc.designs.edits import AddDamping, Couple

    js = [e.name for e in graph.elements if e.kind in JUNCTIONS]
    singles: list[Any] = [Couple(a, b, "a") for a, b in itertools.combinations(js, 2)]
    singles += [AddDamping(j, "r") for j in js]
    out: list[tuple[Any, ...]] = []
    for size in range(1, k + 1):
        for combo in itertools.combinations(singles, size):
            named: list[Any] = []
            for i, e in enumerate(combo, start=1):
                if isinstance(e, Couple):
                    named.append(Couple(e.a, e.b, f"a{i}"))
                else:
                    named.append(AddDamping(e.junction, f"r{i}"))
            out.append(tuple(named))
    return out


def _edit_options(g: GeneratorSpec) -> tuple[list[float], list[float], list[float]]:
    mod = [float(v) for v in g.option("modulus", [1e-4, 1e-1])]
    res = [float(v) for v in g.option("resistance", [10.0, 1e4])]
    kp = [float(v) for v in g.option("Kp", [0.1, 1e3])]
    return mod, res, kp


def edit_structures(
    plant: str,
    g: GeneratorSpec,
    workers: int = 1,
    meanwhile: Callable[[], object] | None = None,
) -> tuple[Any, list[Any]]:
    """The bond graph of ``plant`` and the derived structures of an ``edits`` generator.

    Every admissible edit set up to ``max_edits``, each derived at most once per process
    (:func:`bondpbc.search.structures.derive_structures`); a second problem on the same
    bond graph (other values) finds them derived.  ``meanwhile``: work of this process
    to do while forked workers derive (called once in every case).  Each solved
    structure's functions are lambdified here too (once per structure: a search forked
    after :func:`bondpbc.report.design_search.prepare` finds them compiled).

    Examples
    --------
    >>> from bondpbc.search.problem import GeneratorSpec
    >>> graph, st = edit_structures("quarter_car", GeneratorSpec("edits", {"max_edits": 1}))
    >>> len(st), sum(s.solved for s in st)
    (21, 3)
    """
    from bondpbc.bondgraph import load_model
    from bondpbc.search.structures import derive_structures

    graph = load_model(plant)
    mod, res, kp = _edit_options(g)
    sets = _edit_sets(graph, int(g.option("max_edits", 1)))
    nominal = {"Kp": math.sqrt(kp[0] * kp[1])}
    for n in {str(getattr(e, "modulus", getattr(e, "resistance", ""))) for es in sets for e in es}:
        a, b = mod if n.startswith("a") else res
        nominal[n] = math.sqrt(a * b)
    structures = derive_structures(graph, sets, nominal, workers=workers, meanwhile=meanwhile)
    for s in structures:  # lambdified here, once: forked searches inherit them
        if s.solved:
            s.family(graph.params)
    return graph, structures


def _gen_edits(r: _Runner, g: GeneratorSpec, rng: np.random.Generator) -> None:
    mod, res, kp = _edit_options(g)
    samples = int(g.option("samples", 16))
    # symbolic once per structure (shared by every parameter set of this bond graph)
    graph, structures = edit_structures(r.problem.plant, g, r.workers)
    for s in structures:
        if not s.solved:
            r.enumerated += 1
            r.failures.append({"structure": s.label, "origin": "edits", "reason": s.reason})
            continue
        ranges = [mod if n.startswith("a") else res for n in s.design_params[:-1]] + [kp]
        fam = s.family(graph.params)
        lo = np.log([x[0] for x in ranges])
        hi = np.log([x[1] for x in ranges])
        th = np.exp(lo + (hi - lo) * rng.random((samples, len(ranges))))
        r.run(_Batch(fam, th, "edits"), "edits", s.label)


def _gen_state_feedback(r: _Runner, g: GeneratorSpec, rng: np.random.Generator) -> None:
    from scipy.optimize import minimize

    fam = StateFeedbackFamily(r.lp)
    starts = [c for c in r.rows if c.certified and c.within_limits]
    if not starts:
        starts = [c for c in r.rows if c.certified]
    if not starts:
        r.run(_Batch(fam, np.zeros((1, 4)), "state_feedback"), "state_feedback", "u = K x")
        starts = [c for c in r.rows if c.certified]
    best = min(starts, key=lambda c: r.penalised(c.as_score()))
    K0 = np.array(best.K)
    scale = np.abs(K0) + 1e-3 * (np.abs(K0).max() + 1e-12)
    n = int(g.option("samples", 1000))
    spread = float(g.option("spread", 0.3))
    th = K0 + spread * scale * rng.standard_normal((n, K0.size))
    chunk = int(g.option("chunk", 500))
    for i in range(0, n, chunk):
        r.run(
            _Batch(fam, th[i : i + chunk], "state_feedback"), "state_feedback", "u = K x (random)"
        )
    method = str(g.option("optimiser", "Nelder-Mead"))
    if method.lower() == "none":
        return
    pool = [c for c in r.rows if c.certified]
    top = sorted(pool, key=lambda c: r.penalised(c.as_score()))[: int(g.option("restarts", 2))]
    for c in top:
        z0 = np.zeros(K0.size)
        Kc = np.array(c.K)
        opts = {"maxiter": int(g.option("iterations", 800)), "xatol": 1e-6, "fatol": 1e-9}
        if method.lower() == "nelder-mead":  # scipy's steps, lazy trial points

            def cost(z: np.ndarray, above: float, Kc: np.ndarray = Kc) -> float:
                return r.lazy_cost(fam, Kc + z * scale, above)

            z = _minimise(r, g, cost, K0.size, int(opts["maxiter"]), c.name)[0]
        else:
            z = np.asarray(
                minimize(
                    lambda z, Kc=Kc: r.evaluate_one(fam, Kc + z * scale),
                    z0,
                    method=method,
                    options=opts,
                ).x
            )
        r.run(
            _Batch(fam, (Kc + z * scale)[None], "state_feedback-opt"),
            "state_feedback",
            f"u = K x ({method})",
        )


GENERATORS: dict[str, Callable[[_Runner, GeneratorSpec, np.random.Generator], None]] = {
    "passive": _gen_passive,
    "thesis": _gen_thesis,
    "skyhook": _gen_skyhook,
    "h2": _gen_h2,
    "h2_optimal": _gen_h2_optimal,
    "edits": _gen_edits,
    "state_feedback": _gen_state_feedback,
}
