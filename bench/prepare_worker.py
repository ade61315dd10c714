"""A fresh process for ``search_prepare`` (``cases_prepare.py``): the report's context,
then ``prepare`` on a ``go`` line.

Untimed, at start: what ``bondpbc reproduce`` runs in its process before the search
structures (the closed loops, the traction plant, the ISO 8608 roads; BLAS on one thread
as there).  Then it prints ``ready`` and waits for a line on stdin; on it, it runs
``bondpbc.report.design_search.prepare(SEARCH_PROBLEMS)`` (the report's call, its
default fork pool) and prints one JSON line: ``wall`` (seconds), ``cpu`` (user + system
of this process and of the children it waited for, during the call), ``structures``
(how many are derived) and ``solved`` (how many of them the engine solved).
"""

from __future__ import annotations

import json
import resource
import sys
import time


def _cpu() -> float:
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def main() -> None:
    from threadpoolctl import threadpool_limits

    threadpool_limits(1, user_api="blas")
    from bondpbc.cases import traction
    from bondpbc.report import baselines as bl
    from bondpbc.report import reproduce as rp
    from bondpbc.report.design_search import SEARCH_PROBLEMS, prepare
    from bondpbc.search import structures

    rp._loops()
    traction.vehicle_params()
    traction.reduced_plant()
    bl.iso_roads()
    print("ready", flush=True)
    sys.stdin.readline()
    c0, w0 = _cpu(), time.perf_counter()
    n = prepare(SEARCH_PROBLEMS)
    wall, cpu = time.perf_counter() - w0, _cpu() - c0
    solved = sum(s.solved for s in structures._CACHE.values())
    print(json.dumps({"wall": wall, "cpu": cpu, "structures": n, "solved": solved}), flush=True)


if __name__ == "__main__":
    main()
