"""A problem built in Python is refused as a problem file is: at once, typed, the field
named (before: a zero step divided by zero, an unknown metric was a KeyError mid-search, a
step of 0.1 s an AssertionError, a string seed a numpy TypeError)."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import pytest

import bondpbc
from bondpbc.errors import ModelFileError, ParameterError
from bondpbc.search import load_problem
from bondpbc.search.problem import Bump, Constraint, FrictionDraws, GeneratorSpec, Objective
from bondpbc.search.problem_checks import DT_MAX, FieldError

P = load_problem("quarter_car_comfort")
ROAD = P.scenarios[-1]
MODELS = Path(bondpbc.__file__).resolve().parent / "models"


@pytest.mark.parametrize(
    ("change", "key", "says"),
    [
        ({"dt": 0.0}, "dt", "0 < dt <= 0.01 s"),
        ({"dt": math.nan}, "dt", "0 < dt"),
        ({"dt": 2 * DT_MAX}, "dt", "coarser steps bias"),
        ({"seed": "x"}, "seed", "whole number >= 0"),
        ({"seed": -1}, "seed", "whole number >= 0"),
        ({"top": 0}, "top", "whole number >= 1"),
        ({"plant": 5}, "plant", "non-empty name"),
        ({"parameter_set": "zz"}, "parameter_set", "'appendix' or 'table51'"),
        ({"scenarios": ()}, "scenarios", "no scenarios"),
        ({"objectives": ()}, "objectives", "no objectives"),
        ({"generators": ("passive",)}, "generators", "give a GeneratorSpec"),
    ],
)
def test_problem_fields(change: dict[str, object], key: str, says: str) -> None:
    with pytest.raises(FieldError) as err:
        replace(P, **change)  # type: ignore[arg-type]
    assert err.value.key == key and says in str(err.value)
    assert isinstance(err.value, ParameterError)


def test_parts_refuse_their_own_bad_values() -> None:
    with pytest.raises(FieldError, match=r"bump scenario: speed = 0\.0"):
        Bump("bump", 0.05, 1.0, 0.0, 3.0)
    with pytest.raises(FieldError, match="road_class = 'Z'"):
        replace(ROAD, road_class="Z")
    with pytest.raises(FieldError, match="draws = 0"):
        FrictionDraws("t", 0, 0.3, 0)
    with pytest.raises(FieldError, match="limit = nan; give a finite number"):
        Constraint("peak_control", "max", math.nan)
    with pytest.raises(FieldError, match="bound = 'upto'"):
        Constraint("peak_control", "upto", 1.0)  # type: ignore[arg-type]
    with pytest.raises(FieldError, match="metric = 'zz'"):
        Objective("zz")
    with pytest.raises(FieldError, match="aggregate = 'median'; did you mean 'mean'"):
        Objective("wk_rms_acceleration", ("road",), "median")  # type: ignore[arg-type]
    with pytest.raises(FieldError, match="kind = 'skyhok'; did you mean 'skyhook'"):
        GeneratorSpec("skyhok")


def test_one_group_name_alone_is_a_tuple() -> None:
    assert Objective("wk_rms_acceleration", "road").over == ("road",)  # type: ignore[arg-type]


def test_the_bundled_problems_still_load() -> None:
    for name in ("quarter_car_comfort", "quarter_car_table51_comfort", "traction_robust"):
        assert load_problem(name).scenarios


@pytest.mark.parametrize(
    ("file", "old", "new", "key", "says"),
    [
        ("quarter_car_comfort", "dt = 0.0025", "dt = 0.05", "dt", "0 < dt <= 0.01 s"),
        ("quarter_car_comfort", "top = 5", "top = 0", "top", "whole number >= 1"),
        ("quarter_car_comfort", "seeds = 8", "seeds = 0", "seeds", "count >= 1"),
        ("quarter_car_comfort", "seeds = 8", "seeds = true", "seeds", "count >= 1"),
        ("quarter_car_comfort", "seeds = 8", "seeds = [1, -1]", "seed", "whole number >= 0"),
        ("traction_robust", "draws = 200", 'draws = "many"', "draws", "whole number >= 1"),
    ],
)
def test_a_file_gets_the_line_of_the_key(
    tmp_path: Path, file: str, old: str, new: str, key: str, says: str
) -> None:
    text = (MODELS / f"{file}.toml").read_text()
    assert text.count(old) == 1
    bad = text.replace(old, new)
    (tmp_path / "p.toml").write_text(bad)
    line = bad.splitlines().index(new) + 1
    with pytest.raises(ModelFileError) as err:
        load_problem(str(tmp_path / "p.toml"))
    msg = str(err.value)
    assert f"p.toml:{line}, key '{key}'" in msg and says in msg


def test_a_toml_syntax_error_gives_its_line(tmp_path: Path) -> None:
    text = (MODELS / "quarter_car_comfort.toml").read_text()
    (tmp_path / "p.toml").write_text(text.replace("[problem]", "[problem]\ntop = 1", 1))
    line = text.splitlines().index("top = 5") + 2  # the second top, one line further down
    with pytest.raises(ModelFileError, match=rf"p.toml:{line}: not valid TOML"):
        load_problem(str(tmp_path / "p.toml"))
