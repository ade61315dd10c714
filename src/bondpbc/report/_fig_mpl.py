"""The matplotlib plumbing of the report's figures: a figure without pyplot, its layout
fixed once, PNG and SVG written from it.  Internal module.

Three costs of the usual ``pyplot`` route are left out, none of which changes a pixel
(``tests/test_report_figures_fast.py`` renders every report figure both ways and compares):

- ``pyplot`` itself (its import, the figure manager): a :class:`~matplotlib.figure.Figure`
  on a :class:`~matplotlib.backends.backend_agg.FigureCanvasAgg` draws the same.
- the extra draw per ``savefig``: after :meth:`~matplotlib.figure.Figure.tight_layout` a
  figure keeps a placeholder layout engine, and ``savefig`` then draws the whole figure
  once more (rendering disabled) before it draws it for real: four draws for a PNG and an
  SVG instead of two.  :func:`settle` computes the tight layout once and removes the
  engine, so each file is one draw.
- the cyclic garbage collector while drawing (:func:`gc_paused`): drawing makes many
  short-lived objects, and each collection of the oldest generation walks every object
  the process holds (in a worker forked from a large report process, that is the whole
  heap, page by page); collection runs again as soon as the drawing is done.

Examples
--------
>>> import tempfile
>>> fig, ax = new_figure((3.0, 2.0))
>>> _ = ax.plot([0, 1], [0, 1])
>>> settle(fig)
>>> fig.get_layout_engine() is None
True
>>> with tempfile.TemporaryDirectory() as d:
...     sorted(p.suffix for p in save_png_svg(fig, d, "line"))
['.png', '.svg']
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from bondpbc._gc import no_gc as gc_paused

__all__ = ["PNG_COMPRESS_LEVEL", "PNG_DPI", "gc_paused", "new_figure", "save_png_svg", "settle"]

#: zlib level of the PNG files: the same pixels as PIL's default (6), 40 % less encoding
#: time, 9 % more bytes (a bump figure: 38 -> 22 ms, 97 -> 105 kB, measured)
PNG_COMPRESS_LEVEL = 2

#: resolution of the report's PNG files
PNG_DPI = 90


def new_figure(figsize: tuple[float, float], nrows: int = 1, ncols: int = 1, **kw: Any) -> Any:
    """``(figure, axes)`` as ``pyplot.subplots`` makes them, without ``pyplot``.

    Examples
    --------
    >>> fig, axes = new_figure((4.0, 3.0), 2, 1, sharex=True)
    >>> len(axes), type(fig.canvas).__name__
    (2, 'FigureCanvasAgg')
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig, fig.subplots(nrows, ncols, **kw)


def settle(fig: Any, **tight: Any) -> None:
    """The tight layout computed once (``tight``: its keywords) and the layout engine
    removed, so that each later ``savefig`` draws the figure once.

    Examples
    --------
    >>> fig, ax = new_figure((3.0, 2.0))
    >>> settle(fig, rect=(0.0, 0.05, 1.0, 1.0))
    >>> bool(fig.subplotpars.bottom > 0.05)
    True
    """
    fig.tight_layout(**tight)
    fig.set_layout_engine(None)


def save_png_svg(fig: Any, out_dir: str | Path, stem: str) -> tuple[Path, Path]:
    """``stem.png`` (at :data:`PNG_DPI`) and ``stem.svg`` in ``out_dir``; one draw each.

    Examples
    --------
    >>> import tempfile
    >>> fig, ax = new_figure((3.0, 2.0))
    >>> with tempfile.TemporaryDirectory() as d:
    ...     save_png_svg(fig, d, "empty")[0].name
    'empty.png'
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    png, svg = out / f"{stem}.png", out / f"{stem}.svg"
    fig.savefig(png, dpi=PNG_DPI, pil_kwargs={"compress_level": PNG_COMPRESS_LEVEL})
    fig.savefig(svg)
    return png, svg
