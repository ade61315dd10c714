"""The report's figures drawn the fast way (no pyplot, the layout fixed once, one draw per
file, one bond-graph drawing for both files) hold the pixels and the SVG of the usual
pyplot route, rendered here side by side: ``pyplot.subplots``, ``tight_layout`` (which
leaves a layout engine, so each ``savefig`` draws twice) and one drawing per file."""

from __future__ import annotations

import gc
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image

from bondpbc.bondgraph import load_model
from bondpbc.cases import suspension
from bondpbc.drawing import bondgraph as drawing
from bondpbc.drawing import save_drawing, save_drawings
from bondpbc.report import figures, runs
from bondpbc.report._fig_mpl import gc_paused


def _pixels(path: Path) -> np.ndarray:
    with Image.open(path) as im:
        return np.asarray(im.convert("RGBA"))


_ID = re.compile(r"\b[pm][0-9a-f]{10}\b")


def _svg(path: Path) -> str:
    """The SVG without what differs between any two runs: the date and the ids matplotlib
    salts at random per process (renumbered in order of appearance)."""
    text = re.sub(r"<metadata>.*?</metadata>", "", path.read_text(), flags=re.S)
    seen: dict[str, str] = {}
    return _ID.sub(lambda m: seen.setdefault(m.group(0), f"id{len(seen)}"), text)


def _pyplot_figure(figsize: tuple[float, float], nrows: int = 1, ncols: int = 1, **kw: Any) -> Any:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(nrows, ncols, figsize=figsize, **kw)
    plt.close(fig)
    return fig, axes


def _tight_only(fig: Any, **tight: Any) -> None:
    fig.tight_layout(**tight)
    # the usual route keeps the placeholder engine: savefig then draws the figure twice
    assert fig.get_layout_engine() is not None


def _pyplot_axes(figsize: tuple[float, float]) -> Any:
    return _pyplot_figure(figsize)[1]


@pytest.fixture(scope="module")
def bumps() -> dict[str, Any]:
    return {
        "passive": runs.run_bump(suspension.passive_loop("appendix"), "appendix", "passive", 10),
        "thesis": runs.run_bump(suspension.thesis_loop("appendix"), "appendix", "thesis", 10),
    }


@pytest.fixture(scope="module")
def traction_runs() -> dict[str, runs.TractionRun]:
    return runs.traction_runs()


def _draw_all(out: Path, bumps: dict[str, Any], tr: dict[str, runs.TractionRun]) -> None:
    figures.fig_lugre_steady_state(out)
    figures.fig_invariant_set(out)
    figures.fig_bump(bumps["passive"], bumps["thesis"], out, "5.8")
    figures.fig_traction(tr, out)


@pytest.fixture(scope="module")
def both(
    tmp_path_factory: pytest.TempPathFactory,
    bumps: dict[str, Any],
    traction_runs: dict[str, runs.TractionRun],
) -> Iterator[tuple[Path, Path]]:
    fast, usual = tmp_path_factory.mktemp("fast"), tmp_path_factory.mktemp("usual")
    _draw_all(fast, bumps, traction_runs)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(figures, "new_figure", _pyplot_figure)
        mp.setattr(figures, "settle", _tight_only)
        _draw_all(usual, bumps, traction_runs)
    yield fast, usual


STEMS = ["fig5_2_lugre_steady_state", "fig5_3_invariant_set", "fig5_8_appendix", "fig_traction"]


@pytest.mark.parametrize("stem", STEMS)
def test_png_pixels_are_the_usual_routes(both: tuple[Path, Path], stem: str) -> None:
    fast, usual = both
    a, b = _pixels(fast / f"{stem}.png"), _pixels(usual / f"{stem}.png")
    assert a.shape == b.shape
    assert np.array_equal(a, b)
    # a figure, not a blank canvas: many distinct colours (lines, text, fills)
    assert len(np.unique(a.reshape(-1, 4), axis=0)) > 50


@pytest.mark.parametrize("stem", STEMS)
def test_svg_is_the_usual_routes(both: tuple[Path, Path], stem: str) -> None:
    fast, usual = both
    a, b = _svg(fast / f"{stem}.svg"), _svg(usual / f"{stem}.svg")
    assert a == b
    assert a.count("<path") > 20


def test_bond_graph_drawn_once_is_the_two_drawings(tmp_path: Path) -> None:
    g = load_model("quarter_car")
    png, svg = save_drawings(g, tmp_path / "once.png", tmp_path / "once.svg")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(drawing, "_new_axes", _pyplot_axes)
        save_drawing(g, tmp_path / "each.png")
        save_drawing(g, tmp_path / "each.svg")
    assert np.array_equal(_pixels(png), _pixels(tmp_path / "each.png"))
    assert _svg(svg) == _svg(tmp_path / "each.svg")


def test_save_drawings_refuses_a_suffix_before_writing(tmp_path: Path) -> None:
    from bondpbc.errors import OutputError

    with pytest.raises(OutputError, match=r"g\.pdf"):
        save_drawings(load_model("mass_spring"), tmp_path / "g.png", tmp_path / "g.pdf")
    assert not (tmp_path / "g.png").exists()


def test_report_figures_writes_every_file(
    tmp_path: Path, bumps: dict[str, Any], monkeypatch: pytest.MonkeyPatch
) -> None:
    # one parameter set's 5.7 and 5.8 from the 10 m/s runs (the files, not the speeds)
    table = {("appendix", kind, v): bumps[kind] for kind in ("passive", "thesis") for v in (2, 10)}
    paths = figures.report_figures(tmp_path, table, ("appendix",))
    names = [Path(p).name for p in paths]
    assert names == [
        f"{stem}.{ext}"
        for stem in (
            "fig5_2_lugre_steady_state",
            "fig5_3_invariant_set",
            "fig5_7_appendix",
            "fig5_8_appendix",
            "bondgraph_quarter_car",
        )
        for ext in ("png", "svg")
    ]
    assert all(Path(p).stat().st_size > 1000 for p in paths)
    assert gc.isenabled()


def test_gc_paused_restores_a_disabled_collector() -> None:
    gc.disable()
    try:
        with gc_paused():
            assert not gc.isenabled()
        assert not gc.isenabled()  # it was off before: left off
    finally:
        gc.enable()
    with pytest.raises(ZeroDivisionError), gc_paused():
        1 / 0  # noqa: B018
    assert gc.isenabled()
