"""A model, spec or problem named by something that is not a name: a typed error."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

from bondpbc.bondgraph import load_model
from bondpbc.bondgraph.library import model_path
from bondpbc.designs import load_spec
from bondpbc.errors import ModelFileError, ParameterError
from bondpbc.search import load_problem, run_search
from bondpbc.search.problem import GeneratorSpec


@pytest.mark.parametrize("load", [load_model, load_spec, load_problem, run_search])
@pytest.mark.parametrize("bad", [None, 5, b"quarter_car", ["quarter_car"]])
def test_a_non_name_is_a_model_file_error(load: object, bad: object) -> None:
    with pytest.raises(
        ModelFileError, match=rf"named by a path or a bundled name.*{type(bad).__name__}"
    ):
        load(bad)  # type: ignore[operator]


def test_a_path_object_still_names_a_file() -> None:
    assert load_model(Path(model_path("mass_spring"))).name == "mass_spring"


def test_a_scheduler_that_is_not_an_address_is_refused() -> None:
    p = load_problem("quarter_car_comfort")
    small = replace(
        p, generators=(GeneratorSpec("passive"),), scenarios=p.scenarios[:1] + p.scenarios[-1:]
    )
    with pytest.raises(ParameterError, match=r"scheduler = 5; give a dask scheduler address"):
        run_search(small, scheduler=5)  # type: ignore[arg-type]
