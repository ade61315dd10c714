"""Design search: problem files, the compiled evaluator, the numeric certificate, ranking."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from bondpbc.errors import ModelFileError
from bondpbc.search import load_problem, run_search
from bondpbc.search.evaluate import Evaluator
from bondpbc.search.families import (
    CHECKS,
    EngineFamily,
    SkyhookFamily,
    StateFeedbackFamily,
    certify,
    linear_plant,
    lyapunov_design,
)
from bondpbc.search.problem import Bump, Road


def test_bundled_problems_load_with_the_issue_limits() -> None:
    p = load_problem("quarter_car_table51_comfort")
    assert p.plant == "quarter_car_table51"
    lim = {c.metric: (c.bound, c.limit) for c in p.constraints}
    assert lim["peak_control"] == ("max", 1.0)
    assert lim["rms_tyre_load_fraction"] == ("max", pytest.approx(1 / 3))
    assert lim["peak_travel"] == ("max", 0.08)
    bumps = [s for s in p.scenarios if isinstance(s, Bump)]
    roads = [s for s in p.scenarios if isinstance(s, Road)]
    assert sorted(b.speed for b in bumps) == [2.0, 10.0]
    assert len(roads) >= 8 and all(r.length >= 200 and r.road_class == "C" for r in roads)
    assert len({r.seed for r in roads}) == len(roads)
    assert load_problem("quarter_car_comfort").plant == "quarter_car"


def test_bad_problem_file_names_line_and_key(tmp_path: Path) -> None:
    f = tmp_path / "p.toml"
    f.write_text(
        '[problem]\nplant = "quarter_car"\n\n[[scenarios]]\nkind = "bump"\nspeeds = [2.0]\n\n'
        '[objectives]\nprimary = "wk_rms_acceleration"\n\n[constraints]\n'
        "peak_contrl = { max = 1.0 }\n"
    )
    with pytest.raises(ModelFileError) as exc:
        load_problem(f)
    assert exc.value.line == 12 and "peak_control" in str(exc.value)
    f.write_text(
        '[problem]\nplant = "quarter_car"\n\n[[scenarios]]\nkind = "bump"\nspeeds = [2.0]\n\n'
        '[objectives]\nprimary = "wk_rms_acceleration"\n'
        'wk_rms_acceleration = { over = "road" }\n'
    )
    with pytest.raises(ModelFileError, match="no scenario group 'road'"):
        load_problem(f)


@pytest.fixture(scope="module")
def car() -> tuple:
    scen = (Bump("bump", 0.05, 1.0, 10.0, 3.0), Road("road", "C", 20.0, 60.0, 3, 1.0))
    return scen, Evaluator.for_plant("quarter_car_table51", scen, 0.0025)


def test_evaluator_matches_simulate_and_suspension_metrics(car: tuple) -> None:
    from bondpbc.cases.suspension import skyhook_loop
    from bondpbc.sim import HalfSineBump, ISO8608Road, simulate, suspension_metrics

    scen, ev = car
    loop = skyhook_loop("table51", 3000.0)
    K = SkyhookFamily(linear_plant("quarter_car_table51")).gains(np.array([[3000.0]]))
    m = ev.evaluate(K)
    sigs = (HalfSineBump(0.05, 1.0, 10.0), ISO8608Road("C", 20.0, 60.0, 3))
    # road: piecewise-constant velocity on the 2.5 ms grid, so the ZOH is exact;
    # bump: the mean velocity per step keeps the displacement, error O(dt^2)
    for i, (s, sig, tol) in enumerate(zip(scen, sigs, (2e-3, 1e-8), strict=True)):
        n = round(s.duration / 0.0025)
        res = simulate(
            loop, (0.0, s.duration), inputs={"vin": sig}, t_eval=np.arange(n + 1) * 0.0025
        )
        ref = suspension_metrics(res, loop)
        for mine, theirs in (
            ("wk_rms_acceleration", "wk_rms_acceleration"),
            ("rms_acceleration", "rms_acceleration"),
            ("rms_tyre_load_fraction", "tyre_load_fraction_rms"),
            ("rms_control", "rms_control"),
        ):
            assert m[mine][0, i] == pytest.approx(getattr(ref, theirs), rel=tol), (s, mine)
        # peaks on the grid never exceed the continuous peaks
        assert m["peak_body_velocity"][0, i] <= ref.peak_velocity * (1 + tol)


def test_saturation_acts_in_simulation(car: tuple) -> None:
    scen, _ = car
    lp = linear_plant("quarter_car_table51")
    sat = Evaluator.from_arrays(lp.A, lp.Bu, lp.Bv, lp.params, scen, 0.0025, (-0.2, 0.2))
    free = Evaluator.from_arrays(lp.A, lp.Bu, lp.Bv, lp.params, scen, 0.0025)
    K = SkyhookFamily(lp).gains(np.array([[8000.0]]))
    a, b = sat.evaluate(K), free.evaluate(K)
    assert b["peak_control"][0, 0] > 0.2  # the free law asks for more than the bound
    assert a["peak_control"][0, 0] > 0.2  # commanded (reported) ...
    # ... but what reaches the plant is clipped: the stroke rate never exceeds 0.2 m/s
    assert a["peak_stroke"][0, 0] < b["peak_stroke"][0, 0]
    assert a["wk_rms_acceleration"][0, 0] != pytest.approx(b["wk_rms_acceleration"][0, 0])


def test_lyapunov_construction_is_an_ida_pbc_design() -> None:
    lp = linear_plant("quarter_car")
    rng = np.random.default_rng(1)
    K = rng.normal(size=(20, 4)) * np.array([1e-3, 1e-3, 5.0, 5.0])
    Jd, Rd, Pd = lyapunov_design(lp, K)
    cert = certify(lp, K, Jd, Rd, Pd)
    Acl = lp.A + lp.Bu[None, :, None] * K[:, None, :]
    stable = np.linalg.eigvals(Acl).real.max(axis=1) < 0
    assert stable.any() and (~stable).any()
    # certified exactly when the loop is stable; unstable ones fail on Hd or eigenvalues
    assert np.array_equal(cert.holds, stable)
    assert set(cert.failed[~stable]) <= {"Hd Hessian > 0 at x*", "eigenvalues"}
    for c in np.flatnonzero(stable):
        assert np.allclose(Jd[c], -Jd[c].T)
        assert np.linalg.eigvalsh(Rd[c]).min() >= -1e-9 * np.abs(Rd[c]).max()
        assert np.allclose(
            (Jd[c] - Rd[c]) @ Pd[c], Acl[c], rtol=1e-9, atol=1e-9 * np.abs(Acl[c]).max()
        )


def test_numeric_certificate_agrees_with_the_engine_on_samples() -> None:
    """The thesis family (derived once) vs the engine's full certificate per sample."""
    from bondpbc.designs import DesignSpec, design, load_spec

    base = load_spec("quarter_car_thesis")
    fam = EngineFamily.build(design(base), ("alpha", "Kp"), "thesis", "law (5.10)")
    lp = linear_plant("quarter_car")
    for alpha, kp in ((0.0005, 10.0), (2e-3, 0.5), (1e-5, 300.0)):
        K, Jd, Rd, Pd = fam.matrices(np.array([[alpha, kp]]))
        num = certify(lp, K, Jd, Rd, Pd)
        full = design(replace(base, params={"alpha": alpha, "Kp": kp})).certificate
        first = next(c.name for c in full.failed() if c.name in CHECKS)
        assert bool(num.holds[0]) == full.holds
        assert num.failed[0] == first
        assert isinstance(base, DesignSpec)


def test_small_search_counts_and_ranking() -> None:
    p = load_problem("quarter_car_comfort")
    gens = tuple(g for g in p.generators if g.kind in ("passive", "skyhook", "thesis"))
    gens = tuple(  # passive takes no grid (an option it does not read is refused)
        replace(g, options={**g.options, "grid": 4}) if g.kind != "passive" else g for g in gens
    )
    small = replace(p, scenarios=p.scenarios[:3], generators=gens)
    r = run_search(small, progress=False)
    n = r.counts
    assert n["enumerated"] == len(r.candidates) == 1 + 16 + 4 + 1
    assert n["certified"] == sum(c.certified for c in r.candidates)
    assert n["within_limits"] == sum(c.within_limits for c in r.candidates)
    # the thesis family never certifies (its Rd is not symmetric): counted, never ranked
    th = [c for c in r.candidates if c.origin == "thesis"]
    assert th and all(c.failed_check == "Rd symmetric >= 0" and not c.objectives for c in th)
    prim = [c.objectives["wk_rms_acceleration"] for c in r.best]
    assert prim == sorted(prim) and all(c.within_limits for c in r.best)
    assert r.baselines["thesis"].objectives  # simulated although uncertified
    tab = r.table()
    assert len(tab) == len(r.candidates)
    assert int(tab["within_limits"].sum()) == n["within_limits"]
    assert r.failed_checks()["Rd symmetric >= 0"] == 16
    md = r.markdown()
    assert f"{n['enumerated']} enumerated, {n['solved']} solved, {n['certified']} certified" in md
    assert f"{n['within_limits']} within limits" in md
    best = r.best[0]
    assert f"best: {best.name} |" in md
    assert f"{best.objectives['wk_rms_acceleration']:.4g}" in md
    thesis_row = next(ln for ln in md.splitlines() if ln.startswith("| baseline: thesis"))
    assert "fails: Rd symmetric >= 0" in thesis_row
    assert ("BROKEN" in thesis_row) == bool(r.baselines["thesis"].broken)


def test_dask_local_cluster_gives_identical_results() -> None:
    p = load_problem("quarter_car_comfort")
    sky = next(g for g in p.generators if g.kind == "skyhook")
    small = replace(
        p, scenarios=p.scenarios[:3], generators=(replace(sky, options={**sky.options, "grid": 6}),)
    )
    local = run_search(small, progress=False)
    # threads (processes=False): worker processes cost seconds each to start here
    dist = run_search(small, workers=2, processes=False, progress=False)
    a, b = local.table(), dist.table()
    assert a.drop(columns=["name"]).equals(b.drop(columns=["name"]))
    assert math.isfinite(dist.rate_per_minute)


def test_state_feedback_family_gains_are_theta() -> None:
    fam = StateFeedbackFamily(linear_plant("quarter_car"))
    th = np.array([[1e-3, 2e-3, 3.0, 4.0]])
    assert np.array_equal(fam.gains(th), th)


def test_thesis_baseline_is_shown_as_published_and_under_the_same_bound() -> None:
    from bondpbc.cases.suspension import PARAMETER_SETS
    from bondpbc.search.generators import _thesis_family_of

    p = load_problem("quarter_car_comfort")
    small = replace(p, scenarios=p.scenarios[:3], generators=())
    r = run_search(small, progress=False)
    same, pub = r.baselines["thesis"], r.baselines["thesis_published"]
    # independent re-evaluation: the thesis law with and without the |Vc| <= 1 bound
    ps = PARAMETER_SETS[p.parameter_set]
    K = _thesis_family_of(p.parameter_set).matrices(np.array([[ps.alpha, ps.Kp]]))[0]
    lim = next(c.limit for c in p.constraints if c.metric == "peak_control")
    lp = linear_plant(p.plant)
    args = (lp.A, lp.Bu, lp.Bv, lp.params, small.scenarios, p.dt)
    m_sat = Evaluator.from_arrays(*args, (-lim, lim)).evaluate(K)
    m_free = Evaluator.from_arrays(*args).evaluate(K)
    prim = p.primary.metric
    sel = np.array([s.group in p.primary.over for s in small.scenarios])
    assert p.primary.aggregate == "mean" and sel.any()
    assert same.objectives[prim] == pytest.approx(float(m_sat[prim][0, sel].mean()), rel=1e-12)
    assert pub.objectives[prim] == pytest.approx(float(m_free[prim][0, sel].mean()), rel=1e-12)
    assert same.objectives[prim] != pytest.approx(pub.objectives[prim], rel=1e-3)
    # the commanded actuator velocity breaks |Vc| <= 1 in both
    assert not same.constraints["peak_control"][2] and not pub.constraints["peak_control"][2]
    assert "without actuator saturation" in pub.structure
    assert "same actuator bound" in same.structure


def test_problem_built_in_python_refuses_an_objective_over_a_missing_group() -> None:
    """The TOML route names the file line; a problem built or changed in Python (here with
    ``dataclasses.replace``) is refused too, naming the objective and the group, instead of
    a KeyError in the middle of the search."""
    from dataclasses import replace

    from bondpbc.errors import ParameterError

    p = load_problem("quarter_car_comfort")
    bumps = tuple(s for s in p.scenarios if s.group == "bump")
    with pytest.raises(
        ParameterError, match=r"'wk_rms_acceleration'.*\['road'\].*groups: \['bump'\]"
    ):
        replace(p, scenarios=bumps)
    assert replace(p, scenarios=p.scenarios[:3]).groups == ("bump", "road")
