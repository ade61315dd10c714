"""A design spec's key that nothing reads is refused with its file line, never lost."""

from __future__ import annotations

from pathlib import Path

import pytest

import bondpbc
from bondpbc.designs import design, load_spec
from bondpbc.errors import DesignError, ModelFileError

MODELS = Path(bondpbc.__file__).resolve().parent / "models"
ES = (MODELS / "quarter_car_es.toml").read_text()


def _write(tmp_path: Path, text: str) -> Path:
    f = tmp_path / "spec.toml"
    f.write_text(text)
    return f


@pytest.mark.parametrize(
    ("old", "new", "key", "says"),
    [
        ("[design.energy]", "[desgin.energy]", "desgin", "outside [design]"),
        ('Kp = "Kp"', 'kp = "Kp"', "kp", "reads only kind, Kp"),
        ('kind = "quadratic"', 'kind = "quadratic"\nlinear_terms = false', "linear_terms", "Kp"),
    ],
)
def test_a_stray_key_names_its_line(
    tmp_path: Path, old: str, new: str, key: str, says: str
) -> None:
    assert ES.count(old) == 1
    text = ES.replace(old, new)
    line = next(i for i, t in enumerate(text.splitlines(), 1) if key in t and t.strip() != "")
    with pytest.raises(ModelFileError) as err:
        load_spec(str(_write(tmp_path, text)))
    msg = str(err.value)
    assert f"spec.toml:{line}" in msg and f"key '{key}'" in msg and says in msg


def test_a_key_above_the_design_table_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ModelFileError, match=r"spec.toml:1, key 'Kp'.*outside \[design\]"):
        load_spec(str(_write(tmp_path, "Kp = 3.0\n" + ES)))


def test_the_unchanged_spec_still_loads(tmp_path: Path) -> None:
    assert dict(load_spec(str(_write(tmp_path, ES))).params) == {"Kp": 10.0}


def test_a_target_naming_no_state_is_refused_first(tmp_path: Path) -> None:
    """Before: the unknown name left the Rd check uncentred, which then failed ("Rd is
    indefinite") and hid the real mistake."""
    text = (MODELS / "lugre_slip_ida.toml").read_text()
    text = text.replace("[design.target]", "[design.target]\nzz_unknown = 1.0")
    spec = load_spec(str(_write(tmp_path, text)))
    with pytest.raises(DesignError, match=r"target names \['zz_unknown'\] are not states"):
        design(spec)
