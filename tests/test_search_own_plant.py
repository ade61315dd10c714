"""A search on the user's own quarter car: the thesis law, the H2 problem and the H2
starts are derived for that car (before: for the bundled car of the parameter set, while
the candidates were simulated on the user's, silently)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

import bondpbc
from bondpbc.cases.suspension import PARAMETER_SETS
from bondpbc.designs import design, load_spec
from bondpbc.errors import ParameterError
from bondpbc.search import load_problem, run_search
from bondpbc.search.generators import h2_bounds_gain, quarter_car_set, thesis_family
from bondpbc.symbols import sym

MODELS = Path(bondpbc.__file__).resolve().parent / "models"


@pytest.fixture(scope="module")
def heavy_car(tmp_path_factory: pytest.TempPathFactory) -> Path:
    text = (MODELS / "quarter_car.toml").read_text()
    assert text.count('M = "320 kg"') == 1
    f = tmp_path_factory.mktemp("car") / "heavy_car.toml"
    f.write_text(text.replace('M = "320 kg"', 'M = "400 kg"'))
    return f


def test_the_bundled_car_keeps_its_parameter_set_name() -> None:
    assert quarter_car_set(load_problem("quarter_car_comfort")) == "appendix"
    assert quarter_car_set(load_problem("quarter_car_table51_comfort")) == "table51"


def test_the_thesis_baseline_is_the_law_designed_on_the_searched_car(heavy_car: Path) -> None:
    p = replace(load_problem("quarter_car_comfort"), plant=str(heavy_car))
    which = quarter_car_set(p)
    assert not isinstance(which, str) and Path(which.model) == heavy_car.resolve()
    ps = PARAMETER_SETS["appendix"]
    K = thesis_family(p).matrices(np.array([[ps.alpha, ps.Kp]]))[0][0]
    # independently: the thesis spec designed by the engine on the heavy car
    spec = replace(load_spec("quarter_car_thesis"), plant=str(heavy_car))
    loop = design(spec).closed_loop
    values = {sym(k): v for k, v in {**dict(loop.plant.params), **dict(loop.params)}.items()}
    law = loop.law["Vc"].xreplace(values)
    states = [sym(n) for n in ("p_s", "p_us", "q_s", "q_t")]
    direct = [float(sp.diff(law, x).subs({s: 0 for s in states})) for x in states]
    np.testing.assert_allclose(K, direct, rtol=1e-9)
    bundled = thesis_family(load_problem("quarter_car_comfort")).matrices(
        np.array([[ps.alpha, ps.Kp]])
    )[0][0]
    assert np.max(np.abs(K - bundled) / np.abs(bundled)) > 1e-3  # another car, another law
    small = replace(p, scenarios=p.scenarios[:1] + p.scenarios[-1:], generators=())
    r = run_search(small, progress=False)
    np.testing.assert_allclose(r.baselines["thesis"].K, K, rtol=1e-12)
    assert f"on {heavy_car}" in r.baselines["thesis"].structure


def test_the_h2_start_is_the_searched_cars(heavy_car: Path) -> None:
    from bondpbc.cases.suspension_baselines import SuspensionLimits
    from bondpbc.cases.suspension_baselines import h2_optimal as h2_opt

    base = load_problem("quarter_car_comfort")
    p = replace(base, plant=str(heavy_car))
    lim = {c.metric: c.limit for c in p.constraints if c.bound == "max"}
    sl = SuspensionLimits(
        vc_max=lim["peak_control"],
        tyre_load_fraction=lim["rms_tyre_load_fraction"],
        travel_max=lim["peak_travel"],
    )
    own = np.atleast_2d(h2_opt(quarter_car_set(p), sl).K)
    np.testing.assert_allclose(h2_bounds_gain(p), own, rtol=1e-12)
    assert not np.allclose(h2_bounds_gain(p), h2_bounds_gain(base), rtol=1e-3)


def test_a_traction_problem_on_another_plant_is_refused(tmp_path: Path) -> None:
    wheel = tmp_path / "wheel.toml"
    wheel.write_text((MODELS / "lugre_wheel.toml").read_text())
    p = replace(load_problem("traction_robust"), plant=str(wheel))
    with pytest.raises(ParameterError, match=r"runs on the bundled lugre_wheel"):
        run_search(p, progress=False)


@pytest.mark.parametrize("plant", ["mass_spring", "coupled_masses"])
def test_a_plant_that_is_not_a_quarter_car_is_refused_by_name(plant: str) -> None:
    """Before: a bare numpy broadcasting error (InternalError) deep in the search."""
    p = load_problem("quarter_car_comfort")
    small = replace(p, plant=plant, scenarios=p.scenarios[:1] + p.scenarios[-1:])
    with pytest.raises(ParameterError, match=rf"plant '{plant}' is not a quarter car .* states"):
        run_search(small, progress=False)
