"""``bondpbc simulate``: inputs (bump, step, ISO road, expression), horizon, x0, saturation;
CSV, JSON and plot outputs; typed errors for bad input."""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

import numpy as np
import pytest

from bondpbc.cli import main
from bondpbc.errors import ParameterError
from bondpbc.report.scenario import parse_limits, parse_signal
from bondpbc.sim.inputs import HalfSineBump


def _csv(out: str) -> dict[str, np.ndarray]:
    rows = list(csv.reader(io.StringIO(out)))
    cols = list(zip(*[[float(v) for v in r] for r in rows[1:]], strict=True))
    return {h: np.array(c) for h, c in zip(rows[0], cols, strict=True)}


def test_step_on_mass_spring_matches_the_closed_form(capsys: pytest.CaptureFixture[str]) -> None:
    # p' = F - K q, q' = p/m, m = 1, K = 4, F = step 1 at 0.5 s: q = (1 - cos 2(t - 0.5)) / 4
    assert (
        main(["simulate", "mass_spring", "--input", "F=step:1@0.5", "--horizon", "3", "--csv"]) == 0
    )
    d = _csv(capsys.readouterr().out)
    t = d["t"]
    ref = np.where(t >= 0.5, (1 - np.cos(2 * (t - 0.5))) / 4, 0.0)
    np.testing.assert_allclose(d["q"], ref, atol=1e-6)


def test_x0_and_expression_input(capsys: pytest.CaptureFixture[str]) -> None:
    # free oscillation from q(0) = 0.1 with F = 0 written as an expression of t
    args = ["simulate", "mass_spring", "--input", "F=0*sin(t)", "--x0", "q=0.1", "--json"]
    assert main([*args, "--horizon", "2"]) == 0
    doc = json.loads(capsys.readouterr().out)
    t, q = np.array(doc["t"]), np.array(doc["states"]["q"])
    np.testing.assert_allclose(q, 0.1 * np.cos(2 * t), atol=1e-6)
    assert doc["status"]["success"] is True


def test_design_spec_bump_and_saturation(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    base = ["simulate", "quarter_car_thesis", "--input", "vin=bump:0.05,1,10", "--horizon", "2"]
    assert main([*base, "--json"]) == 0
    free = json.loads(capsys.readouterr().out)
    # the thesis law at 10 m/s asks for |Vc| up to 3.38 m/s; clip it at 1 m/s
    plot = tmp_path / "run.png"
    assert main([*base, "--json", "--saturation", "Vc=-1,1", "--plot", str(plot)]) == 0
    sat = json.loads(capsys.readouterr().out)
    assert max(abs(v) for v in free["inputs"]["Vc"]) > 3.0
    assert max(abs(v) for v in sat["inputs"]["Vc"]) <= 1.0 + 1e-9
    assert plot.read_bytes()[:4] == b"\x89PNG"
    vin = np.array(sat["inputs"]["vin"])
    t = np.array(sat["t"])
    ref = np.array([HalfSineBump(0.05, 1.0, 10.0).value(x) for x in t])
    np.testing.assert_allclose(vin, ref, atol=1e-12)


def test_iso_road_input() -> None:
    road = parse_signal("vin", "iso:C,20,50,3")
    x, z = road.profile()  # type: ignore[attr-defined]
    assert math.isclose(x[-1], 50.0) and road.speed == 20.0  # type: ignore[attr-defined]
    assert np.std(z) > 0


def test_bad_input_is_a_typed_error_naming_it(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(ParameterError, match="input vin"):
        parse_signal("vin", "bump:0.05,x,10")
    with pytest.raises(ParameterError, match="LO = 1 must be below HI = -1"):
        parse_limits(["Vc=1,-1"])
    assert main(["simulate", "mass_spring", "--input", "F", "--horizon", "1"]) == 2
    assert "--input 'F'" in capsys.readouterr().err
    assert main(["simulate", "mass_spring", "--x0", "q=abc"]) == 2


def test_a_name_given_twice_is_refused_not_overwritten(capsys: pytest.CaptureFixture[str]) -> None:
    for opt, a, b in (("--input", "F=1", "F=2"), ("--x0", "q=0.1", "q=0.2")):
        args = ["simulate", "mass_spring", "--input", "F=0", opt, a, opt, b]
        if opt == "--input":
            args = ["simulate", "mass_spring", opt, a, opt, b]
        assert main(args) == 2
        err = capsys.readouterr().err
        assert f"{opt} {a.split('=')[0]} is given twice" in err


def test_a_plot_name_must_say_png_or_svg(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    for name in ("plot.jpg", "plot"):
        args = ["simulate", "mass_spring", "--input", "F=1", "--plot", str(tmp_path / name)]
        assert main(args) == 2
        assert "ending in .png or .svg" in capsys.readouterr().err
        assert not (tmp_path / name).exists()
    assert (
        main(["simulate", "mass_spring", "--input", "F=1", "--plot", str(tmp_path / "p.SVG")]) == 0
    )
    assert (tmp_path / "p.SVG").read_text().lstrip().startswith("<?xml")


def test_an_implausible_run_is_flagged_where_it_is_shown(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """The thesis law on a 0.1 m bump at 20 m/s: values recomputed from the JSON arrays."""
    args = ["simulate", "quarter_car_thesis", "--input", "vin=bump:0.1,1,20", "--horizon", "3"]
    assert main([*args, "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    flags = {f["name"]: f for f in doc["plausibility"]["flags"]}
    peak_vc = max(abs(v) for v in doc["inputs"]["Vc"])
    assert flags["actuator velocity"]["value"] == pytest.approx(peak_vc, rel=1e-12)
    assert flags["actuator velocity"]["ok"] is False and peak_vc > 1.0
    assert doc["plausibility"]["plausible"] is False
    assert main(args) == 0
    text = capsys.readouterr().out
    assert f"peak |Vc| {peak_vc:.4g} m/s EXCEEDS 1 -> IMPLAUSIBLE" in text
    # the same run under a stated limit above its peak: that flag turns ok
    assert main([*args, "--limit", f"actuator_velocity={2 * peak_vc}"]) == 0
    assert f"peak |Vc| {peak_vc:.4g} m/s within {2 * peak_vc:g} -> ok" in capsys.readouterr().out
    assert main([*args, "--csv"]) == 0
    assert "implausible: actuator velocity" in capsys.readouterr().err


def test_a_model_without_the_checked_quantities_shows_no_plausibility(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["simulate", "mass_spring", "--input", "F=1", "--horizon", "1"]) == 0
    assert "plausibility" not in capsys.readouterr().out
    assert main(["simulate", "mass_spring", "--input", "F=1", "--limit", "speed=1"]) == 2
    assert "--limit speed: use actuator_velocity" in capsys.readouterr().err
