"""Record the design-search reference of both bundled comfort problems, or refuse.

``python tests/data/record_search_reference.py [--check]`` (from the repository root,
with this tree's ``src`` on ``PYTHONPATH``) writes
``tests/data/search_reference_<commit>.json`` (``<commit>``: this tree's HEAD, whose
``src`` must be committed) in the shape of ``search_reference_main_0342577.json``, after
proving that only the optimiser-driven figures moved:

1. each problem searched with the old stopping rule (``stopping = "scipy"`` on its
   ``h2_optimal`` and ``state_feedback`` generators) gives the old reference exactly
   (to 1e-9): nothing but the rule has changed;
2. the same problem searched with today's rule (the bundled problem unchanged) is
   compared candidate by candidate with run 1: every candidate of the other generators
   (passive, thesis, skyhook, h2, edits) is the same (name, certificate, objectives to
   1e-9, gains), and so are the enumerated and solved counts, the passive, thesis and
   skyhook baselines, the incompatible edit sets and the certified edit candidates.
   What may move: the ``h2_optimal`` and ``state_feedback`` candidates (the optimisers'
   results, and the random gains around the best candidate so far, which is the
   optimiser's), hence the certified / within-limits counts (checked to move only by
   those candidates), the best designs and the ``h2_optimal`` baseline.

Anything else differing: it prints the difference and exits 1 without writing.
``--check``: the proof only, nothing written.  The file records what moved.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

from bondpbc.search import load_problem, run_search
from bondpbc.search.structures import clear_cache

HERE = Path(__file__).parent
OLD = HERE / "search_reference_main_0342577.json"
PROBLEMS = ("quarter_car_comfort", "quarter_car_table51_comfort")
OPTIMISED = ("h2_optimal", "state_feedback")  # the generators whose rule changed
TOL = 1e-9


def _close(a: float, b: float) -> bool:
    if not (math.isfinite(a) and math.isfinite(b)):
        return math.isfinite(a) == math.isfinite(b)
    return abs(a - b) <= TOL * max(abs(a), abs(b), 1e-12)


def _design(c: Any) -> dict[str, Any]:
    return {
        "name": c.name,
        "objectives": dict(c.objectives),
        "K": list(c.K),
    }


def record(r: Any) -> dict[str, Any]:
    """A search in the reference's shape."""
    edits = [c for c in r.candidates if c.origin == "edits"]
    return {
        "counts": dict(r.counts),
        "best": [
            {
                **_design(c),
                "origin": c.origin,
                "structure": c.structure,
                "params": dict(c.params),
            }
            for c in r.best
        ],
        "baselines": {k: _design(c) for k, c in r.baselines.items()},
        "incompatible": [f["structure"] for f in r.failures],
        "edits_certified": [c.certified for c in edits],
        "solved_structures": list(dict.fromkeys(c.structure for c in edits)),
    }


def _same(a: Any, b: Any, where: str, out: list[str]) -> None:
    """Every difference between two JSON-like values (numbers to TOL), into ``out``."""
    if isinstance(a, dict) and isinstance(b, dict):
        if set(a) != set(b):
            out.append(f"{where}: keys {sorted(set(a) ^ set(b))}")
        for k in set(a) & set(b):
            _same(a[k], b[k], f"{where}.{k}", out)
    elif isinstance(a, list | tuple) and isinstance(b, list | tuple):
        if len(a) != len(b):
            out.append(f"{where}: length {len(a)} vs {len(b)}")
        for i, (x, y) in enumerate(zip(a, b, strict=False)):
            _same(x, y, f"{where}[{i}]", out)
    elif isinstance(a, bool) or isinstance(b, bool) or isinstance(a, str):
        if a != b:
            out.append(f"{where}: {a!r} vs {b!r}")
    elif isinstance(a, int | float) and isinstance(b, int | float):
        if not _close(float(a), float(b)):
            out.append(f"{where}: {a!r} vs {b!r}")
    elif a != b:
        out.append(f"{where}: {a!r} vs {b!r}")


def _old_rule(name: str) -> Any:
    p = load_problem(name)
    gens = tuple(
        replace(g, options={**g.options, "stopping": "scipy"}) if g.kind in OPTIMISED else g
        for g in p.generators
    )
    return replace(p, generators=gens)


def _cand(c: Any) -> dict[str, Any]:
    return {"name": c.name, "certified": c.certified, **_design(c)}


def prove(name: str, old: dict[str, Any]) -> tuple[dict[str, Any], list[str], dict[str, Any]]:
    """Runs 1 and 2 of the module docstring: (new record, differences, what moved)."""
    bad: list[str] = []
    r_old = run_search(_old_rule(name), progress=False)
    _same(old, record(r_old), f"{name} (old rule vs the old reference)", bad)
    r_new = run_search(name, progress=False)
    new = record(r_new)
    keep = [c for c in r_old.candidates if c.origin not in OPTIMISED]
    got = [c for c in r_new.candidates if c.origin not in OPTIMISED]
    _same([_cand(c) for c in keep], [_cand(c) for c in got], f"{name} candidates", bad)
    ref = record(r_old)
    for k in ("incompatible", "edits_certified", "solved_structures"):
        _same(ref[k], new[k], f"{name}.{k}", bad)
    for k in ("enumerated", "solved"):
        _same(ref["counts"][k], new["counts"][k], f"{name}.counts.{k}", bad)
    for k in ref["baselines"]:
        if k != "h2_optimal":
            _same(ref["baselines"][k], new["baselines"][k], f"{name}.baselines.{k}", bad)

    def by_optimised(r: Any, what: str) -> int:
        return sum(getattr(c, what) for c in r.candidates if c.origin in OPTIMISED)

    for k, what in (("certified", "certified"), ("within_limits", "within_limits")):
        moved = new["counts"][k] - ref["counts"][k]
        if moved != by_optimised(r_new, what) - by_optimised(r_old, what):
            bad.append(f"{name}.counts.{k} moved by {moved}, not only by {OPTIMISED}")
    prim = r_new.problem.primary.metric

    def rel(a: float, b: float) -> float:
        return 100.0 * (b - a) / a

    ob, nb = ref["best"][0]["objectives"][prim], new["best"][0]["objectives"][prim]
    oh = ref["baselines"]["h2_optimal"]["objectives"][prim]
    nh = new["baselines"]["h2_optimal"]["objectives"][prim]
    moved = {
        "best": {"old": ob, "new": nb, "percent": rel(ob, nb)},
        "h2_optimal": {"old": oh, "new": nh, "percent": rel(oh, nh)},
        "counts": {k: [ref["counts"][k], new["counts"][k]] for k in ref["counts"]},
        "best_names": [[c["name"] for c in ref["best"]], [c["name"] for c in new["best"]]],
        "optimiser_runs": {
            "old": [x.as_dict() for x in r_old.optimiser_runs],
            "new": [x.as_dict() for x in r_new.optimiser_runs],
        },
    }
    return new, bad, moved


def main(argv: list[str]) -> int:
    root = HERE.parent.parent
    dirty = subprocess.run(["git", "diff", "--quiet", "HEAD", "--", "src"], cwd=root)
    if dirty.returncode != 0 and "--check" not in argv:
        print("refused: src has uncommitted changes; commit them first", file=sys.stderr)
        return 1
    commit = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True, text=True
    ).stdout.strip()
    old = json.loads(OLD.read_text(encoding="utf-8"))
    clear_cache()
    out: dict[str, Any] = {}
    bad: list[str] = []
    moved: dict[str, Any] = {}
    for name in PROBLEMS:
        out[name], b, moved[name] = prove(name, old[name])
        bad += b
    if bad:
        print("refused: figures other than the optimisers' differ:", file=sys.stderr)
        print("\n".join(bad[:40]), file=sys.stderr)
        return 1
    for name in PROBLEMS:
        m = moved[name]
        print(
            f"{name}: best {m['best']['old']:.8g} -> {m['best']['new']:.8g} "
            f"({m['best']['percent']:+.3f} %), h2_optimal {m['h2_optimal']['old']:.8g} -> "
            f"{m['h2_optimal']['new']:.8g} ({m['h2_optimal']['percent']:+.3f} %), "
            f"counts {m['counts']}"
        )
    if "--check" in argv:
        return 0
    doc = {
        "recorded_from": (
            f"bondpbc at {commit} (run_search(name, progress=False), both problems in one "
            "process) by tests/data/record_search_reference.py, after it proved that only "
            "the optimiser-driven figures moved from search_reference_main_0342577.json"
        ),
        "moved": moved,
        **out,
    }
    path = HERE / f"search_reference_{commit}.json"
    path.write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
