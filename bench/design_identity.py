"""Every design the report computes, dumped for an old-tree / new-tree comparison, with
the CPU seconds it took.

``dump`` runs, as ``bondpbc reproduce`` does, numba's registries, the designs' preload
and cvxpy's import in this process and
then each design group (:func:`bondpbc.report.design_groups.group_specs` of the bundled
thesis specs and :data:`~bondpbc.report.designs.ENGINE_SPECS`) in a process forked from
it, one spec after the other (:func:`bondpbc.report.designs.design_task`); then, in
another forked process, the search problems' structures (the thesis family and every
edit set the linear test leaves to the engine, derived in that process: no pool), with
every ``design`` call's result recorded.  Each design is kept as its ``Design.as_dict()``
plus ``srepr`` of its law, ``Hd``, ``Ha``, matching rows and ``xi`` (exact trees, not
only printed text) and the certificate's checks; each structure as ``srepr`` of its
matrices.  CPU seconds (``time.process_time()`` in the worker) are kept apart from the
outputs so that two dumps compare exactly::

    PYTHONPATH=/work/wt/base/src python bench/design_identity.py dump /tmp/old.json
    PYTHONPATH=src python bench/design_identity.py dump /tmp/new.json
    python bench/design_identity.py compare /tmp/old.json /tmp/new.json

``--repeat N`` repeats every forked group N times (the outputs of every repeat must be
equal; the CPU of each is kept).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import sys
import time
from typing import Any

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def _design_record(d: Any) -> dict[str, Any]:
    import sympy as sp

    return {
        "as_dict": d.as_dict(),
        "srepr": {
            "law": {k: sp.srepr(v) for k, v in d.control_law.items()},
            "Hd": sp.srepr(d.Hd),
            "Ha": sp.srepr(d.Ha),
            "xi": [sp.srepr(x) for x in d.xi],
            "rows": [sp.srepr(r) for r in d.matching_rows],
            "sim_law": {str(k): sp.srepr(v) for k, v in d.closed_loop.law.items()},
            "Jd": sp.srepr(d.Jd),
            "Rd": sp.srepr(d.Rd),
        },
        "checks": [[c.name, c.holds, c.detail, c.data] for c in d.certificate.checks],
    }


def _group_worker(sources: list[Any], q: Any) -> None:
    import sympy as sp

    from bondpbc.report import designs as rd

    real, made = rd.design, []

    def keeping(spec: Any) -> Any:
        made.append(real(spec))
        return made[-1]

    rd.design = keeping  # design_task calls it by this name: its Design kept
    timed = []
    for src in sources:
        t = time.process_time()
        got = rd.design_task(src)
        timed.append((got, time.process_time() - t))
    out = []
    for (got, cpu), d in zip(timed, made, strict=True):  # outside the clock: exact trees
        got.pop("seconds")
        got["law"] = {k: sp.srepr(v) for k, v in got["law"].items()}
        out.append((got, _design_record(d), cpu))
    q.put(out)


def _structures_worker(q: Any) -> None:
    import sympy as sp

    import bondpbc.designs as dmod
    from bondpbc.report.design_search import SEARCH_PROBLEMS
    from bondpbc.search import structures as st
    from bondpbc.search.generators import edit_structures, thesis_family
    from bondpbc.search.problem import load_problem

    real = dmod.design
    calls: list[tuple[dict[str, Any], float]] = []

    def recording(spec: Any) -> Any:
        t = time.process_time()
        d = real(spec)
        cpu = time.process_time() - t
        calls.append((_design_record(d), cpu))
        return d

    dmod.design = recording  # the structures import it from the package when called
    t0 = time.process_time()
    for name in SEARCH_PROBLEMS:
        p = load_problem(name)
        thesis_family(p)
        for g in p.generators:
            if g.kind == "edits":
                edit_structures(p.plant, g, 1)
    total = time.process_time() - t0
    dmod.design = real
    structs = {
        str(k): {
            "label": s.label,
            "reason": s.reason,
            "how": s.how,
            "matrices": None if s.matrices is None else [sp.srepr(m) for m in s.matrices],
        }
        for k, s in st._CACHE.items()
    }
    q.put(([c for c, _ in calls], [cpu for _, cpu in calls], structs, total))


def _forked(target: Any, *args: Any) -> Any:
    ctx = mp.get_context("fork")
    q = ctx.Queue()
    p = ctx.Process(target=target, args=(*args, q))
    p.start()
    got = q.get()
    p.join()
    return got


def dump(path: str, repeat: int) -> None:
    """Write the outputs and the CPU seconds of every design to ``path`` (JSON)."""
    from bondpbc.report import designs as rd
    from bondpbc.report.design_groups import group_specs, max_group_size
    from bondpbc.report.reproduce import _numba_registries

    _numba_registries()  # the report's parent state when it forks the design workers
    names = [*rd.bundled_specs(), *rd.ENGINE_SPECS]
    specs = rd.preload(names)
    rd._import_cvxpy()  # as the report's parent does before it forks the LMI designs
    groups = group_specs(names, specs, max_group_size(len(names), 2))
    outputs: dict[str, Any] = {"designs": {}, "structures": None}
    cpu: dict[str, Any] = {"groups": {}, "specs": {}, "structures": []}
    for group in groups:
        label = json.dumps([names[i] for i in group])
        for r in range(repeat):
            got = _forked(_group_worker, [names[i] for i in group])
            cpu["groups"].setdefault(label, []).append(round(sum(c for *_, c in got), 4))
            for i, (task, extra, c) in zip(group, got, strict=True):
                rec = {"task": task, "design": extra}
                prev = outputs["designs"].setdefault(names[i], rec)
                if prev != rec:
                    raise SystemExit(f"{names[i]}: repeat {r} differs from the first")
                cpu["specs"].setdefault(names[i], []).append(round(c, 4))
            print(f"{label}: {cpu['groups'][label][-1]:.3f} CPU s", file=sys.stderr)
    for r in range(repeat):
        calls, each, structs, total = _forked(_structures_worker)
        rec = {"calls": calls, "structures": structs}
        if outputs["structures"] is None:
            outputs["structures"] = rec
        elif outputs["structures"] != rec:
            raise SystemExit(f"structures: repeat {r} differs from the first")
        cpu["structures"].append(
            {"engine": round(sum(each), 4), "calls": len(each), "all": round(total, 4)}
        )
        print(f"structures: engine {sum(each):.3f} CPU s in {len(each)} designs", file=sys.stderr)
    with open(path, "w") as fh:
        json.dump({"outputs": outputs, "cpu": cpu}, fh, sort_keys=True, indent=1)


def compare(a: str, b: str) -> int:
    """0 when the outputs of two dumps are equal; else the first differences printed."""
    with open(a) as fa, open(b) as fb:
        x, y = json.load(fa), json.load(fb)
    bad = 0
    for key in ("designs", "structures"):
        xa, ya = x["outputs"][key], y["outputs"][key]
        if xa == ya:
            continue
        if key == "designs":
            for n in sorted(set(xa) | set(ya)):
                if xa.get(n) != ya.get(n):
                    bad += 1
                    print(f"design {n} differs")
        else:
            bad += 1
            print("structures differ")
    for key in ("groups", "structures"):
        print(key, "old", x["cpu"][key], "\n", key, "new", y["cpu"][key])
    print("equal" if not bad else f"{bad} differences")
    return 1 if bad else 0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    d = sub.add_parser("dump")
    d.add_argument("path")
    d.add_argument("--repeat", type=int, default=1)
    c = sub.add_parser("compare")
    c.add_argument("a")
    c.add_argument("b")
    args = ap.parse_args()
    if args.cmd == "dump":
        dump(args.path, args.repeat)
    else:
        raise SystemExit(compare(args.a, args.b))


if __name__ == "__main__":
    main()
