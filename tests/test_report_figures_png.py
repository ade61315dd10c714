"""The report's PNG files hold the pixels of matplotlib's default encoding (a faster zlib
level changes the bytes only), for the report's figures and the bond-graph drawing."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from PIL import Image

from bondpbc.bondgraph import load_model
from bondpbc.drawing import draw, save_drawing
from bondpbc.report import figures
from bondpbc.report._fig_mpl import new_figure


def _pixels(data: bytes | Path) -> np.ndarray:
    src = io.BytesIO(data) if isinstance(data, bytes) else data
    with Image.open(src) as im:
        return np.asarray(im.convert("RGBA"))


def test_figure_png_has_the_default_encodings_pixels(tmp_path: Path) -> None:
    fig, ax = new_figure((4.0, 3.0))
    v = np.linspace(-15.0, 14.9, 1200)
    ax.plot(v, figures.lugre_steady_state(v)[1])
    ax.set_title("Fig. 5.2 (test)")
    default = io.BytesIO()
    fig.savefig(default, format="png", dpi=90)  # PIL's default zlib level
    png, svg = figures._save(fig, tmp_path, "t")
    ours = png.read_bytes()
    assert ours != default.getvalue()  # the encoding did change ...
    assert np.array_equal(_pixels(png), _pixels(default.getvalue()))  # ... the image not
    assert _pixels(png).shape == (270, 360, 4)  # 4 x 3 in at 90 dpi
    assert svg.read_text()[:5] == "<?xml"


def test_drawing_png_has_the_default_encodings_pixels(tmp_path: Path) -> None:
    g = load_model("quarter_car")
    path = save_drawing(g, tmp_path / "g.png")
    default = io.BytesIO()
    draw(g).savefig(default, format="png", dpi=110)
    assert np.array_equal(_pixels(path), _pixels(default.getvalue()))
