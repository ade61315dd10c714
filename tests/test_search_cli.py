"""``bondpbc search``: JSON shape, written specs reproduced by ``bondpbc design``, models list."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from bondpbc.cli import main

PROBLEM = """
[problem]
name = "tiny"
plant = "quarter_car"
parameter_set = "appendix"
top = 2

[[scenarios]]
kind = "bump"
group = "bump"
height = 0.05
length = 1.0
speeds = [2.0]
duration = 3.0

[objectives]
primary = "peak_body_velocity"
peak_body_velocity = { over = "bump" }

[constraints]
peak_control = { max = 1.0 }
peak_travel = { max = 0.08 }

[[generators]]
kind = "skyhook"
c_sky = [500.0, 4000.0]
grid = 4
optimiser = "none"
"""


def test_models_lists_the_bundled_problems(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["models", "--json"]) == 0
    kinds = {m["name"]: m["kind"] for m in json.loads(capsys.readouterr().out)}
    for name in ("quarter_car_comfort", "quarter_car_table51_comfort", "traction_robust"):
        assert kinds[name] == "problem"


def test_search_json_and_spec_reproduced_by_design(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    prob = tmp_path / "tiny.toml"
    prob.write_text(PROBLEM)
    out = tmp_path / "out"
    assert main(["search", str(prob), "--json", "--out", str(out)]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["problem"] == "tiny"
    assert set(res["counts"]) >= {"enumerated", "solved", "certified", "within_limits"}
    assert res["counts"]["enumerated"] == 4
    assert {"passive", "thesis", "skyhook"} <= set(res["baselines"])
    assert res["seconds"] > 0 and res["rate_per_minute"] > 0
    best = res["best"]
    assert best and best[0]["certified"]
    vals = [b["objectives"]["peak_body_velocity"] for b in best]
    assert vals == sorted(vals)
    for b in best:
        assert set(b) >= {"name", "origin", "certified", "objectives", "constraints", "spec"}
        for c in b["constraints"].values():
            assert set(c) == {"value", "limit", "holds"} and c["holds"]
    # every entry has a spec file (a plain file name) or says why it has none
    for e in [*best, *res["baselines"].values()]:
        if e["spec"] is None:
            assert isinstance(e.get("spec_reason"), str) and e["spec_reason"], e["name"]
        else:
            assert "spec_reason" not in e and Path(e["spec"]).is_file()
            assert re.fullmatch(r"[A-Za-z0-9_.-]+\.toml", Path(e["spec"]).name), e["spec"]
    # the thesis law breaks the actuator bound on this bump (|Vc| > 1 m/s)
    th = res["baselines"]["thesis"]
    assert th["certified"] is False and th["failed_check"] == "Rd symmetric >= 0"
    assert (out / "candidates.csv").is_file() and (out / "candidates.parquet").is_file()
    md = (out / "search.md").read_text(encoding="utf-8")
    c = res["counts"]
    assert f"{c['enumerated']} enumerated, {c['solved']} solved, {c['certified']} certified" in md
    assert (out / "pareto.png").stat().st_size > 0
    # the spec of the winner: `bondpbc design` accepts it, certifies it, same law
    spec = best[0]["spec"]
    assert main(["design", spec, "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert all(c["holds"] for c in d["certificate"]["checks"])
    from bondpbc.designs import load_spec
    from bondpbc.expr import parse
    from bondpbc.symbols import sym

    names = {n: sym(n) for n in ("p_s", "p_us", "q_s", "q_t", "Kp")}
    law = parse(d["control_law"]["Vc"], names)
    kp = load_spec(spec).params["Kp"]
    gains = [
        float(sp.diff(law, names[n]).subs(names["Kp"], kp)) for n in ("p_s", "p_us", "q_s", "q_t")
    ]
    want = [best[0]["law"]["Vc"][n] for n in ("p_s", "p_us", "q_s", "q_t")]
    scale = max(abs(w) for w in want)
    assert np.allclose(gains, want, rtol=1e-9, atol=1e-9 * scale)


def test_thesis_and_edits_specs_load_with_the_candidates_values(tmp_path: Path) -> None:
    from bondpbc.designs import load_spec
    from bondpbc.designs.edits import Couple
    from bondpbc.search import load_problem
    from bondpbc.search.result import Candidate
    from bondpbc.search.specfile import write_spec

    p = load_problem("quarter_car_table51_comfort")
    th = Candidate("t", "thesis", "", {"alpha": 0.002, "Kp": 3.0}, False, "", {}, {}, ())
    spec = load_spec(write_spec(th, p, tmp_path / "t.toml"))
    assert dict(spec.params) == {"alpha": 0.002, "Kp": 3.0}
    assert spec.energy.Kp == "Kp" and spec.plant == "quarter_car_table51"
    ed = Candidate(
        "e",
        "edits",
        "",
        {"a1": 0.004, "Kp": 50.0},
        True,
        "",
        {},
        {},
        (),
        edits=(str(Couple("1_rel", "0_s", "a1")),),
    )
    spec = load_spec(write_spec(ed, p, tmp_path / "e.toml"))
    assert spec.method.edits == (Couple("1_rel", "0_s", "a1"),)
    assert dict(spec.params) == {"a1": 0.004, "Kp": 50.0}


@pytest.mark.parametrize("n", ["0", "-1"])
def test_workers_below_one_are_refused_before_any_work(
    n: str, capsys: pytest.CaptureFixture[str]
) -> None:
    """dask waited ~60 s for workers that never came, then raised a bare TimeoutError."""
    assert main(["search", "quarter_car_comfort", "--workers", n]) == 2
    assert f"workers = {n}; give a number >= 1" in capsys.readouterr().err
