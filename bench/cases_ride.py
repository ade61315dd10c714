"""Benchmark case of the report's suspension ride metrics (``bondpbc.report.baselines``).

``report_iso_rows``: :func:`bondpbc.report.baselines.iso_rows` for both bundled parameter
sets (the report's six controllers each, the 8 seeded ISO 8608 class C roads of 5 s at
20 m/s): every controller's roads in one exact batch with the Wk filter in the loop
(``sim.metrics.suspension_metrics_batch``).  Baseline: the per-run path the report used
before (``bondpbc.simulate`` per controller and road on the same 2001-point grid, then
``sim.metrics.suspension_metrics``, whose Wk filter is a first-order hold on the
samples).  The loops and roads are built in setup; both paths are warmed there.

Examples
--------
>>> [c.name for c in cases()]
['report_iso_rows']
"""

from __future__ import annotations

from typing import Any

import numpy as np

from harness import Baseline, Case

_STATE: dict[str, Any] = {}


def _setup() -> None:
    from bondpbc.cases import suspension
    from bondpbc.report import baselines as bl

    loops = {}
    for s in ("appendix", "table51"):
        by = suspension.baselines(s)
        by["groundhook_tuned"] = suspension.groundhook_baseline(s).loop
        loops[s] = by
    _STATE["loops"] = loops
    bl.iso_roads()
    _iso()
    _per_run()


def _iso() -> object:
    from bondpbc.report.baselines import iso_rows

    return {s: iso_rows(by) for s, by in _STATE["loops"].items()}


def _per_run() -> object:
    from bondpbc.report.baselines import ISO_ROAD, iso_roads
    from bondpbc.sim import simulate
    from bondpbc.sim.metrics import suspension_metrics

    te = np.linspace(0.0, ISO_ROAD["duration"], 2001)
    out = []
    for by in _STATE["loops"].values():
        for loop in by.values():
            for road in iso_roads():
                r = simulate(loop, (0.0, ISO_ROAD["duration"]), inputs={"vin": road}, t_eval=te)
                out.append(suspension_metrics(r, loop))
    return out


def cases() -> list[Case]:
    return [
        Case(
            "report_iso_rows",
            run=_iso,
            setup=_setup,
            baselines=(Baseline("per-run simulate + suspension_metrics", _per_run, repeat=3),),
            target=">= 4x the per-run path",
            target_ratio=4.0,
            repeat=5,
        )
    ]
