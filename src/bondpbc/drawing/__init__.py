"""Drawings of bond graphs (matplotlib): elements, bonds, half-arrows, causal strokes.

Examples
--------
>>> from bondpbc.drawing import layout
>>> from bondpbc.bondgraph import load_model
>>> pos = layout(load_model("mass_spring"))
>>> sorted(pos)[:2]
['force', 'j']
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from bondpbc._lazy import attach

if TYPE_CHECKING:
    from bondpbc.drawing.bondgraph import draw, draw_svg, layout, save_drawing, save_drawings

#: public name -> the module that defines it (imported on first use, PEP 562)
_LAZY = {
    "draw": "bondpbc.drawing.bondgraph",
    "draw_svg": "bondpbc.drawing.bondgraph",
    "layout": "bondpbc.drawing.bondgraph",
    "save_drawing": "bondpbc.drawing.bondgraph",
    "save_drawings": "bondpbc.drawing.bondgraph",
}

__all__ = [
    "draw",
    "draw_svg",
    "layout",
    "save_drawing",
    "save_drawings",
]

__getattr__, __dir__ = attach(__name__, _LAZY, globals())
