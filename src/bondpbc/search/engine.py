"""``run_search(problem) -> SearchResult``: propose, certify, simulate and rank designs.

Every candidate goes through the numeric certificate (:func:`bondpbc.search.families.certify`);
only certified candidates are simulated and ranked; a failing one is counted with its
first failing check.  Generators (``[[generators]]`` of the problem file):

* ``passive`` -- ``Vc = 0``;
* ``thesis`` -- law (5.10) on a log grid of ``alpha x Kp`` (the engine's design of the
  thesis spec, derived once);
* ``skyhook`` -- ``c_sky`` on a grid, then ``scipy.optimize.minimize_scalar`` (bounded);
* ``h2`` -- LQR / H2-optimal state feedback on a log grid of Bryson limits;
* ``h2_optimal`` -- the H2-optimal state feedback under the problem's limits: the exact H2
  norm (``bondpbc.designs.h2_problem``) minimised by Nelder-Mead with the limits, checked
  on the problem's scenarios, as penalties (the ``h2_optimal`` baseline);
* ``edits`` -- every admissible bond-graph edit set up to ``max_edits`` (couplings of two
  junctions, damping at a junction), each derived once by the engine, moduli and ``Kp``
  log-uniform random;
* ``state_feedback`` -- ``K`` directly: random around the best certified start, then a
  ``scipy.optimize.minimize`` run (Nelder-Mead by default) on the problem's own
  objective with the limits as penalties.

Both Nelder-Mead generators stop by the rule of :mod:`bondpbc.search.restarts` (legs
restarted from the best vertex until a restart gains no more than ``improvement``
relative; options ``step``, ``xtol``, ``ftol``, ``improvement``, ``leg_iterations``,
``evaluations``, with ``iterations`` the budget), or ``stopping = "scipy"`` for one run
of scipy's absolute tolerances; ``SearchResult.optimiser_runs`` says which rule stopped
each run.

Examples
--------
>>> from bondpbc.search.problem import load_problem
>>> from dataclasses import replace
>>> p = load_problem("quarter_car_comfort")
>>> small = replace(p, scenarios=p.scenarios[:3], generators=p.generators[:1])
>>> r = run_search(small, progress=False)
>>> r.counts["enumerated"], r.counts["certified"]
(1, 1)
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from bondpbc._gc import no_gc
from bondpbc.errors import ParameterError
from bondpbc.search.evaluate import Evaluator
from bondpbc.search.families import (
    StateFeedbackFamily,
    certify,
    linear_plant,
)
from bondpbc.search.problem import (
    DesignProblem,
    load_problem,
)
from bondpbc.search.result import Candidate, SearchResult
from bondpbc.search.structures import default_workers

__all__ = ["run_search", "warm"]

from bondpbc.search.generators import GENERATORS, quarter_car_set, thesis_family
from bondpbc.search.runner import _Batch, _Runner


# ------------------------------------------------------------------ public
def _baselines(r: _Runner, ev: Evaluator | None = None) -> dict[str, Candidate]:
    out: dict[str, Candidate] = {}
    fam = StateFeedbackFamily(r.lp, "passive")
    out["passive"] = r.run(_Batch(fam, np.zeros((1, 4)), "passive"), "passive", "Vc = 0", False)[0]
    from bondpbc.cases.suspension import PARAMETER_SETS

    ps = PARAMETER_SETS[r.problem.parameter_set]
    th_fam = thesis_family(r.problem)
    K, Jd, Rd, Pd = th_fam.matrices(np.array([[ps.alpha, ps.Kp]]))
    cert = certify(r.lp, K, Jd, Rd, Pd)
    sc = r.score(K, r.simulate(K))[0]  # the thesis's law is simulated although uncertified
    where = "" if isinstance(quarter_car_set(r.problem), str) else f", on {r.problem.plant}"
    out["thesis"] = Candidate(
        name="thesis (5.10)",
        origin="thesis",
        structure=f"law (5.10), alpha = {ps.alpha:g}, Kp = {ps.Kp:g} "
        f"({ps.source.split(':')[0]}{where})",
        params={"alpha": ps.alpha, "Kp": ps.Kp},
        certified=bool(cert.holds[0]),
        failed_check=str(cert.failed[0]),
        objectives=sc["objectives"],
        constraints=sc["constraints"],
        K=tuple(float(v) for v in K[0]),
        Jd=Jd[0],
        Rd=Rd[0],
        Pd=Pd[0],
    )
    if ev is not None and not all(map(math.isinf, ev.saturation)):
        # the thesis's law as published: no actuator saturation in simulation (the
        # baseline above runs under the same bound as every candidate)
        free = replace(ev, saturation=(-math.inf, math.inf))
        sc = r.score(K, free.evaluate(K))[0]
        out["thesis_published"] = replace(
            out["thesis"],
            name="thesis (5.10), as published",
            structure=out["thesis"].structure + "; simulated without actuator saturation",
            objectives=sc["objectives"],
            constraints=sc["constraints"],
        )
        out["thesis"] = replace(
            out["thesis"],
            structure=out["thesis"].structure
            + f"; simulated under the same actuator bound as the candidates {ev.saturation}",
        )
    for key, origin in (("skyhook", "skyhook"), ("h2_optimal", "h2_optimal")):
        pool = [c for c in r.rows if c.origin == origin and c.certified]
        if origin == "h2_optimal":  # the optimum under the problem's limits, not the grid
            pool = [c for c in pool if "problem's limits" in c.structure] or pool
        ok = [c for c in pool if c.within_limits]
        prim = r.problem.primary.metric
        if ok:
            out[key] = min(ok, key=lambda c: c.objectives[prim])
        elif pool:
            out[key] = min(pool, key=lambda c: r.penalised(c.as_score()))
    return out


def _local(ev: Evaluator) -> Callable[[np.ndarray], dict[str, np.ndarray]]:
    return ev.evaluate


def warm(problem: DesignProblem | str, kernels: bool = True) -> float:
    """Pay now, once per process, what every search of ``problem``'s plant shares.

    The plant's linear data, the scenarios' road inputs and the Wk filter (cached per
    process), the compiled kernels (loaded from numba's cache, or compiled), the thesis's
    law (derived once), the optimisers' compiled cost
    (:func:`bondpbc.search._score.penalised_raw`, through ``_Runner.lazy_cost``) and the
    modules the generators import.  A process that forks
    workers for its searches (the report) calls it first, so that no worker pays it
    again.  What one search alone uses is left to it: the H2-optimal start of the
    ``h2_optimal`` generator (an LMI and SLSQP for the problem's own parameter set and
    limits, ``bondpbc.search.generators.h2_bounds_gain``) runs in the worker of its
    search, beside the other searches, not here before they start.  ``kernels=False``
    leaves the compiled kernels out (a caller that knows they are not in numba's cache
    yet and are being compiled elsewhere, as the report's first run: loading them here
    would compile them a second time).  Nothing here changes a result: a warm search
    gives the bits of a cold one.  Returns the CPU seconds spent.

    Examples
    --------
    >>> from bondpbc.search.problem import load_problem
    >>> warm(load_problem("quarter_car_comfort")) >= 0.0
    True
    """
    t0 = time.process_time()
    prob = problem if isinstance(problem, DesignProblem) else load_problem(problem)
    from bondpbc.search.problem import FrictionDraws

    if any(isinstance(s, FrictionDraws) for s in prob.scenarios):
        return time.process_time() - t0
    import scipy.optimize  # noqa: F401  (the optimisers' module)

    from bondpbc.cases.suspension_baselines import h2_comfort_problem
    from bondpbc.designs.h2_problem import output_norms

    ev = Evaluator.for_plant(prob.plant, prob.scenarios, prob.dt, _saturation(prob))
    lp = linear_plant(prob.plant)
    K = np.zeros((1, lp.A.shape[0]))
    if kernels:
        ev.evaluate(K)  # loads the lane kernel (compiles it if numba's cache lacks it)
        # the optimisers' lean path: its compiled penalised cost and one-gain certificate
        r = _Runner(prob, ev.evaluate, evaluator=ev)
        r.lazy_cost(StateFeedbackFamily(r.lp), K[0])
    certify(lp, *StateFeedbackFamily(lp).matrices(K))
    kinds = {g.kind for g in prob.generators}
    thesis_family(prob)
    if "h2_optimal" in kinds:  # its code paths (the start itself: in the search)
        output_norms(h2_comfort_problem(quarter_car_set(prob)), K)
        import cvxpy  # (the start's LMI: ~0.2 CPU s an import, once, not per worker)

        # cvxpy's first solve in a process sets up its machinery (~0.1 CPU s): paid here
        # on a 2 x 2 SDP of its own, once, not in every worker (no state that a later
        # problem's numbers depend on: the H2 starts' gains are the same bits)
        from bondpbc.designs._cvx import solve_sdp

        X = cvxpy.Variable((2, 2), symmetric=True)
        solve_sdp(cvxpy.Problem(cvxpy.Minimize(cvxpy.trace(X)), [X >> 0, X[0, 0] >= 1]), None)
    return time.process_time() - t0


def _saturation(prob: DesignProblem) -> tuple[float, float]:
    """The actuator bound applied in simulation: the ``peak_control`` ``max`` limit."""
    sat = (-math.inf, math.inf)
    for c in prob.constraints:
        if c.metric == "peak_control" and c.bound == "max":
            sat = (-c.limit, c.limit)
    return sat


def run_search(
    problem: DesignProblem | str,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    processes: bool = True,
    progress: bool | None = None,
    jobs: int | None = None,
) -> SearchResult:
    """Run a design search: generate, certify, simulate and rank candidates.

    Parameters
    ----------
    problem
        A :class:`~bondpbc.search.problem.DesignProblem` or a problem file / bundled name.
    scheduler
        Address of a running dask.distributed scheduler; batches are simulated there.
    workers
        Start a dask ``LocalCluster`` with this many workers (ignored with ``scheduler``).
    processes
        ``LocalCluster`` workers as processes (default) or threads.
    progress
        Show a tqdm bar on stderr (default: when stderr is a terminal).
    jobs
        Forked processes for the symbolic derivations of edit structures (default: the
        CPUs this process may use; none inside a daemon process such as a report task).

    Returns
    -------
    SearchResult

    Examples
    --------
    >>> from dataclasses import replace
    >>> from bondpbc.search.problem import load_problem
    >>> p = load_problem("quarter_car_comfort")
    >>> r = run_search(replace(p, scenarios=p.scenarios[:3], generators=()), progress=False)
    >>> sorted(r.baselines)
    ['passive', 'thesis', 'thesis_published']
    """
    prob = problem if isinstance(problem, DesignProblem) else load_problem(problem)
    from bondpbc.search.problem import FrictionDraws

    if any(isinstance(s, FrictionDraws) for s in prob.scenarios):
        from bondpbc.search.traction import run_traction

        return run_traction(prob)
    if scheduler is not None and not (
        isinstance(scheduler, str) or hasattr(scheduler, "scheduler_address")
    ):
        raise ParameterError(
            f"scheduler = {scheduler!r}; give a dask scheduler address such as "
            "'tcp://host:8786' (or a dask cluster)"
        )
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)):
        raise ParameterError(f"workers = {workers!r}; give a whole number >= 1 (or None)")
    if workers is not None and workers < 1:  # dask would wait for workers that never come
        raise ParameterError(f"workers = {workers}; give a number >= 1, or none for no cluster")
    t0 = time.perf_counter()
    ev = Evaluator.for_plant(prob.plant, prob.scenarios, prob.dt, _saturation(prob))
    client = None
    simulate = _local(ev)
    if scheduler is not None or workers:
        from bondpbc.search.distributed import connect, distributed_simulate

        client = connect(scheduler, workers, processes)
        simulate = distributed_simulate(client, ev)
    try:
        runner = _Runner(
            prob,
            simulate,
            default_workers() if jobs is None else max(1, int(jobs)),
            ev if client is None else None,
        )
        rng = np.random.default_rng(prob.seed)
        from bondpbc.search._progress import bar

        # the collector paused: a search leaves no cyclic garbage (none to collect after
        # a bundled search), and in a forked worker (the report's search tasks) each
        # full collection would walk the whole inherited heap (~0.14 CPU s a search)
        with no_gc(), bar(len(prob.generators), "generators", progress) as pb:
            for g in prob.generators:
                GENERATORS[g.kind](runner, g, rng)
                pb.update(1)
            baselines = _baselines(runner, ev)
    finally:
        if client is not None:
            from bondpbc.search.distributed import close

            close(client)
    seconds = time.perf_counter() - t0
    return SearchResult.collect(
        prob,
        runner.rows,
        runner.failures,
        baselines,
        runner.enumerated,
        runner.solved,
        seconds,
        runner.optimiser_runs,
    )
