"""CPU seconds spent in Python's cyclic garbage collector over one ``bondpbc reproduce``.

Runs the command line (``bondpbc reproduce --out OUT --force``, as a user types it) in
this process with a ``gc.callbacks`` hook that records, in every process of the run (the
parent and each forked worker), the CPU time of each collection and its generation.  One
JSON line: the total, the parent's, the workers' and the number of full (generation 2)
collections, beside the run's user + sys CPU.  Compare two trees in the same minute::

    PYTHONPATH=/work/wt/base/src python bench/gc_reproduce.py /tmp/gc_a
    PYTHONPATH=/path/to/tree/src python bench/gc_reproduce.py /tmp/gc_b

(The hook itself costs little: a clock read per collection, a line per collection.)
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

_CHILD = r"""
import gc, os, sys, time
log = open(sys.argv[1], "a", buffering=1)
start = {}
def hook(phase, info):
    if phase == "start":
        start["cpu"], start["pid"] = time.process_time(), os.getpid()
    elif start.get("pid") == os.getpid():
        log.write(f"{os.getpid()} {info['generation']} {time.process_time() - start['cpu']:.6f}\n")
gc.callbacks.append(hook)
sys.argv = ["bondpbc", "reproduce", "--out", sys.argv[2], "--force"]
from bondpbc.cli import main
sys.exit(main())
"""


def run(out_dir: str) -> dict[str, Any]:
    """Run the report once under the hook and summarise the collections by process."""
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "gc.log"
        before = os.times()
        t0 = time.perf_counter()
        subprocess.run(
            [sys.executable, "-c", _CHILD, str(log), out_dir],
            check=True,
            stdout=subprocess.DEVNULL,
        )
        wall = time.perf_counter() - t0
        after = os.times()
        rows = [line.split() for line in log.read_text().splitlines() if line.strip()]
    per: dict[str, list[float]] = {}
    for pid, gen, cpu in rows:
        got = per.setdefault(pid, [0.0, 0.0])
        got[0] += float(cpu)
        got[1] += gen == "2"
    parent = rows[0][0] if rows else ""  # the first to collect: the run's own process
    return {
        "gc_cpu": round(sum(v[0] for v in per.values()), 3),
        "gc_cpu_parent": round(per.get(parent, [0.0])[0], 3),
        "gc_cpu_workers": round(sum(v[0] for k, v in per.items() if k != parent), 3),
        "full_collections": int(sum(v[1] for v in per.values())),
        "processes": len(per),
        "run_cpu": round(
            (after.children_user - before.children_user)
            + (after.children_system - before.children_system),
            3,
        ),
        "run_wall": round(wall, 3),
        "load": os.getloadavg()[0],
    }


def main() -> None:
    out = sys.argv[1] if len(sys.argv) > 1 else tempfile.mkdtemp(prefix="gc_reproduce_")
    print(json.dumps(run(out)))


if __name__ == "__main__":
    main()
