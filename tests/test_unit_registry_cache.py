"""The unit registry read through pint's disk cache is the same registry: every unit's SI
factor and dimension equal to an uncached registry's, in a fresh cache folder, a warm one
and a corrupt one (then the definitions are parsed again, as without a cache)."""

from __future__ import annotations

from pathlib import Path

import pint
import pytest

from bondpbc.expr.quantity import registry

UNITS = ["kg", "N/m", "N*s/m", "kg*m^2", "rad/s", "km/h", "V", "ohm", "Pa", "m^3/s", "mi/h"]


def _factors(ureg: pint.UnitRegistry) -> dict[str, tuple[float, str]]:
    out = {}
    for text in UNITS:
        q = ureg.Quantity(1.0, ureg.parse_units(text)).to_base_units()
        out[text] = (float(q.magnitude), str(q.units))
    return out


def _fresh(monkeypatch: pytest.MonkeyPatch, cache_home: Path) -> pint.UnitRegistry:
    monkeypatch.setenv("XDG_CACHE_HOME", str(cache_home))
    return registry.__wrapped__()  # a new registry, not the process's one


def test_cached_registry_equals_an_uncached_one(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    plain = _factors(pint.UnitRegistry())
    assert plain["km/h"][0] == pytest.approx(1 / 3.6, rel=1e-15)  # independent value
    cold = _fresh(monkeypatch, tmp_path)
    pickles = list((tmp_path / "pint").glob("*.pickle"))
    assert pickles  # pint wrote its parsed definitions there
    warm = _fresh(monkeypatch, tmp_path)  # read back from those files
    assert warm._diskcache is not None
    assert _factors(cold) == plain and _factors(warm) == plain


def test_corrupt_cache_falls_back_to_parsing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    _fresh(monkeypatch, tmp_path)
    for p in (tmp_path / "pint").glob("*.pickle"):
        p.write_bytes(b"\x80\x05 truncated by another process")
    ureg = _fresh(monkeypatch, tmp_path)
    assert ureg._diskcache is None  # parsed here, without the cache
    assert _factors(ureg) == _factors(pint.UnitRegistry())


def test_unwritable_cache_folder_falls_back(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    blocker = tmp_path / "not_a_folder"
    blocker.write_text("a file where the cache folder would be", encoding="utf-8")
    ureg = _fresh(monkeypatch, blocker)
    assert ureg._diskcache is None
    assert _factors(ureg)["N/m"] == (1.0, "kilogram / second ** 2")
