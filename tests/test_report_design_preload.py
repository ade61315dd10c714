"""Design workers share what the parent built: one plant per model file content, the
unit registry; the designs are the same as without (independent re-computation)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from bondpbc.bondgraph.library import model_path
from bondpbc.designs import design, load_spec
from bondpbc.designs.engine import plant_of
from bondpbc.errors import ModelFileError
from bondpbc.report.designs import collect_designs, design_task, preload, submit_designs
from bondpbc.report.tasks import TaskPool


def test_one_plant_per_model_and_file_content(tmp_path: Path) -> None:
    a, graph_a = plant_of(load_spec("quarter_car_es"))
    b, _ = plant_of(load_spec("quarter_car_lmi"))
    assert a is b and graph_a is not None
    # a model file edited between two designs gives the new plant, not the old one
    path = tmp_path / "ms.toml"
    text = model_path("mass_spring").read_text(encoding="utf-8")
    path.write_text(text, encoding="utf-8")
    spec = dataclasses.replace(load_spec("quarter_car_es"), plant=str(path))
    first, _ = plant_of(spec)
    assert first.params["K"] == 4.0
    path.write_text(text.replace("K = 4.0", "K = 9.0"), encoding="utf-8")
    second, _ = plant_of(spec)
    assert second.params["K"] == 9.0 and first.params["K"] == 4.0


def test_unknown_plant_is_still_the_model_error() -> None:
    spec = dataclasses.replace(load_spec("quarter_car_es"), plant="no_such_model_here")
    with pytest.raises(ModelFileError, match="no_such_model_here"):
        plant_of(spec)
    preload([spec, "no_such_spec_either"])  # the workers report them, not the parent


def test_designs_after_preload_equal_a_fresh_design() -> None:
    names = ["quarter_car_es", "quarter_car_lmi", "no_such_spec_anywhere"]
    with TaskPool(2) as pool:
        out = collect_designs(pool, submit_designs(pool, names, timeout=120))
    assert [o.status for o in out] == ["ok", "ok", "error"]
    assert out[2].message.startswith("ModelFileError")
    for o in out[:2]:  # recomputed here, in this process, from the spec file
        fresh = design(load_spec(o.spec)).as_dict()
        assert o.data == fresh
        assert o.numeric == design_task(o.spec)["numeric_law"]
