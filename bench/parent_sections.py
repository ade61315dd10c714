"""CPU seconds of the report's serial parent sections, replayed in one process.

``bondpbc reproduce`` runs these sections in its own process while forked workers run
the searches, designs and figures; their ``here_cpu`` in ``report.json`` also carries
what the workers' contention costs.  This replays the same calls in the same order in one
process (the designs' preload first, as the report's "queueing the workers" section)
and prints, as one JSON line, ``time.process_time()`` per section plus digests of the
results (the bump and traction trajectories, the cross-check and plausibility sections)
so that two trees can be compared run for run::

    PYTHONPATH=/path/to/tree/src python bench/parent_sections.py
    PYTHONPATH=/path/to/tree/src python bench/parent_sections.py --profile "traction runs"

``--profile SECTION`` writes ``SECTION.prof`` (cProfile with a CPU clock) beside the
working directory.  The heap is frozen for the cyclic collector after the imports, as the
report's task pool does when it opens (``bondpbc._fork.freeze_heap``; a tree without it
runs unfrozen, ``heap_frozen`` says which); ``--no-freeze`` leaves it unfrozen.
``traction_bound``: the run of the engine's ``lugre_thesis_bound`` law on the full wheel
model (its design computed first, outside the clock).
"""

from __future__ import annotations

import argparse
import cProfile
import hashlib
import json
import time
from collections.abc import Callable
from typing import Any

T0 = time.process_time()

from threadpoolctl import threadpool_limits  # noqa: E402

threadpool_limits(limits=1, user_api="blas")

import numpy as np  # noqa: E402

from bondpbc import _fork  # noqa: E402
from bondpbc.cases import traction  # noqa: E402
from bondpbc.report import baselines as bl  # noqa: E402
from bondpbc.report import compute, runs  # noqa: E402
from bondpbc.report import reproduce as rep  # noqa: E402
from bondpbc.report import sections as sec  # noqa: E402
from bondpbc.report.design_search import SEARCH_PROBLEMS, prepare  # noqa: E402
from bondpbc.report.designs import ENGINE_SPECS, bundled_specs, design_task, preload  # noqa: E402


def _digest(obj: Any) -> str:
    return hashlib.sha1(json.dumps(rep._json_safe(obj), sort_keys=True).encode()).hexdigest()[:12]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--profile", default="", help="a section name to profile")
    ap.add_argument("--no-freeze", action="store_true", help="leave the heap unfrozen")
    args = ap.parse_args()
    out: dict[str, Any] = {"import": round(time.process_time() - T0, 3)}
    freeze = None if args.no_freeze else getattr(_fork, "freeze_heap", None)
    if freeze is not None:
        freeze()  # as the report's TaskPool does when it opens
    out["heap_frozen"] = freeze is not None

    def section(name: str, fn: Callable[[], Any]) -> Any:
        pr = cProfile.Profile(time.process_time) if name == args.profile else None
        t = time.process_time()
        if pr is not None:
            pr.enable()
        value = fn()
        if pr is not None:
            pr.disable()
            pr.dump_stats(f"{name.replace(' ', '_')}.prof")
        out[name] = round(time.process_time() - t, 3)
        return value

    def queue() -> None:
        import importlib

        preload([*bundled_specs(), *ENGINE_SPECS])
        importlib.import_module("cvxpy")

    def closed_loops() -> Any:
        got = compute._loops()
        traction.vehicle_params()
        traction.reduced_plant()
        return got

    section("queueing the workers", queue)
    loops, _ = section("closed loops", closed_loops)
    section("ISO 8608 roads", bl.iso_roads)
    section("search structures", lambda: prepare(SEARCH_PROBLEMS, kernels=True))
    bumps = section("bump runs", lambda: runs.bump_runs(loops))
    cross = section("cross-check", lambda: sec.cross_check(bumps))
    plaus = section("plausibility", lambda: sec.plausibility(loops, bumps))
    tr = section("traction runs", runs.traction_runs)
    bound = design_task("lugre_thesis_bound")
    eq = bound["data"]["equilibrium"]["p_r"]
    tb = section(
        "traction_bound",
        lambda: runs.reduced_law_run("lugre_thesis_bound", bound["law"], bound["law_params"], eq),
    )
    h = hashlib.sha1()
    for run in [*tr.values(), tb]:
        h.update(np.ascontiguousarray(run.result.x).tobytes())
        h.update(np.ascontiguousarray(run.torque).tobytes())
    for key in sorted(bumps, key=str):
        h.update(np.ascontiguousarray(bumps[key].result.x).tobytes())
    out["runs_digest"] = h.hexdigest()[:12]
    out["cross_check_digest"] = _digest(cross)
    out["plausibility_digest"] = _digest(plaus)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
