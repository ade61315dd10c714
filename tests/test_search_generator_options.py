"""Generator options are checked when a problem is read or built, not when it runs."""

from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path

import pytest

import bondpbc.search.generators as gens
import bondpbc.search.traction as trac
from bondpbc.errors import ModelFileError, ParameterError
from bondpbc.search import load_problem
from bondpbc.search.generator_options import OPTIONS, option_problems
from bondpbc.search.problem import GENERATORS, GeneratorSpec

MODELS = Path(gens.__file__).resolve().parents[1] / "models"
COMFORT = (MODELS / "quarter_car_comfort.toml").read_text()


def test_every_generator_kind_has_its_options_listed() -> None:
    assert set(OPTIONS) == set(GENERATORS)


def test_every_option_a_generator_reads_is_listed() -> None:
    """Scan the generators' source for the options they read: each must have a check."""
    read = set(re.findall(r"g\.option\(\s*\"(\w+)\"", Path(gens.__file__).read_text()))
    read |= set(re.findall(r"_range\(g, \"(\w+)\"", Path(gens.__file__).read_text()))
    read |= {f"rule:{k}" for k in gens._RULE_OPTIONS}
    listed = {k for kind in OPTIONS.values() for k in kind}
    assert {k for k in read if not k.startswith("rule:")} <= listed
    assert {k[5:] for k in read if k.startswith("rule:")} <= set(OPTIONS["h2_optimal"])
    traction = set(re.findall(r"gen\.get\(\"(\w+)\"", Path(trac.__file__).read_text()))
    assert traction and traction == set(OPTIONS["traction"])


@pytest.mark.parametrize("name", sorted(p.stem for p in MODELS.glob("*.toml")))
def test_bundled_problems_pass_the_checks(name: str) -> None:
    text = (MODELS / f"{name}.toml").read_text()
    if "[[generators]]" not in text:
        pytest.skip("not a search problem")
    assert load_problem(name).generators


@pytest.mark.parametrize(
    ("old", "new", "key", "says"),
    [
        ("iterations = 600", "iteratons = 600", "iteratons", "did you mean 'iterations'"),
        ("grid = 61", 'grid = "many"', "grid", "give an integer >= 1"),
        ("spread = 0.3", "spread = -1", "spread", "give a number >= 0"),
        ('optimiser = "Nelder-Mead"', 'optimiser = "newton"', "optimiser", "'Powell'"),
        ("max_edits = 2", "max_edits = 0", "max_edits", "integer >= 1"),
        ("modulus = [1e-4, 1e-1]", "modulus = [1e-1, 1e-4]", "modulus", "lo <= hi"),
        ("iterations = 1500", "iterations = 1500\nftol = -1", "ftol", "give a number >= 0"),
    ],
)
def test_a_bad_option_names_file_line_and_key(
    tmp_path: Path, old: str, new: str, key: str, says: str
) -> None:
    assert COMFORT.count(old) == 1
    bad = COMFORT.replace(old, new)
    f = tmp_path / "bad.toml"
    f.write_text(bad)
    wrong = next(t for t in new.splitlines() if t.startswith(f"{key} ="))
    line = bad.splitlines().index(wrong) + 1  # the changed line (the key is in others too)
    with pytest.raises(ModelFileError) as err:
        load_problem(str(f))
    msg = str(err.value)
    assert f"bad.toml:{line}" in msg and f"key '{key}'" in msg and says in msg


def test_python_api_refuses_bad_options_at_once() -> None:
    with pytest.raises(ParameterError, match=r"'skyhook': unknown option 'gird'.*'grid'"):
        GeneratorSpec("skyhook", {"gird": 20})
    g = GeneratorSpec("h2", {"grid": 3})
    with pytest.raises(ParameterError, match=r"'h2': grid = 0; give an integer >= 1"):
        replace(g, options={"grid": 0})
    with pytest.raises(ParameterError, match="takes no options"):
        GeneratorSpec("passive", {"grid": 3})


def test_values_of_the_right_kind_pass() -> None:
    assert option_problems("state_feedback", {"optimiser": "nelder-mead", "spread": 0}) == []
    assert option_problems("skyhook", {"c_sky": [0, 100], "optimiser": "none"}) == []
    assert option_problems("thesis", {"grid": True})  # a bool is not an integer
    assert option_problems("h2", {"vc_max": [0.0, 1.0]})  # a log grid needs lo > 0
