"""Draw a :class:`~bondpbc.bondgraph.graph.BondGraph` with matplotlib.

Layout (no graph library needed): the longest chain of junctions and two-ports is the
horizontal spine; every other element hangs off the element it is bonded to, alternately
above and below, on the first free grid point.  Each bond is a line with a half-arrow at
its head (the direction of positive power) and, when causality can be assigned
(:func:`bondpbc.bondgraph.assign_causality`), a causal stroke at the end that receives
the effort; bonds are numbered in file order.

Examples
--------
>>> from bondpbc.bondgraph import load_model
>>> fig = draw(load_model("quarter_car"))
>>> len(fig.axes)
1
"""

from __future__ import annotations

import io
import math
from collections import deque
from pathlib import Path
from typing import Any

from bondpbc.bondgraph.causality import Causality, assign_causality
from bondpbc.bondgraph.graph import BondGraph
from bondpbc.errors import BondPBCError, GraphError, OutputError

__all__ = ["draw", "draw_svg", "layout", "save_drawing", "save_drawings"]

_SPINE_KINDS = {"0", "1", "TF", "GY", "MTF", "MGY"}


def _adjacency(graph: BondGraph) -> dict[str, list[str]]:
    adj: dict[str, list[str]] = {e.name: [] for e in graph.elements}
    for b in graph.bonds:
        adj[b.tail].append(b.head)
        adj[b.head].append(b.tail)
    return adj


def _bfs(adj: dict[str, list[str]], start: str, allowed: set[str]) -> dict[str, str | None]:
    parent: dict[str, str | None] = {start: None}
    todo = deque([start])
    while todo:
        n = todo.popleft()
        for m in adj[n]:
            if m in allowed and m not in parent:
                parent[m] = n
                todo.append(m)
    return parent


def _spine(graph: BondGraph, adj: dict[str, list[str]]) -> list[str]:
    kinds = {e.name: e.kind for e in graph.elements}
    allowed = {n for n, k in kinds.items() if k in _SPINE_KINDS} or set(kinds)
    start = next(e.name for e in graph.elements if e.name in allowed)
    far = list(_bfs(adj, start, allowed))[-1]
    parent = _bfs(adj, far, allowed)
    end = list(parent)[-1]
    path = [end]
    while parent[path[-1]] is not None:
        path.append(parent[path[-1]])  # type: ignore[arg-type]
    return path


def layout(graph: BondGraph) -> dict[str, tuple[float, float]]:
    """Grid positions ``name -> (x, y)`` of every element.

    Examples
    --------
    >>> from bondpbc.bondgraph import load_model
    >>> pos = layout(load_model("quarter_car"))
    >>> len(set(pos.values())) == len(pos)    # no two elements on one spot
    True
    """
    adj = _adjacency(graph)
    pos: dict[str, tuple[float, float]] = {}
    taken: set[tuple[float, float]] = set()
    for i, n in enumerate(_spine(graph, adj)):
        pos[n] = (2.0 * i, 0.0)
        taken.add(pos[n])
    side: dict[str, int] = {}
    offsets = [(0.0, 1.5), (0.0, -1.5), (1.0, 1.5), (-1.0, 1.5), (1.0, -1.5), (-1.0, -1.5)]
    while len(pos) < len(graph.elements):
        frontier = [n for n in pos if any(m not in pos for m in adj[n])]
        if not frontier:  # a separate component: start it below everything
            rest = next(e.name for e in graph.elements if e.name not in pos)
            low = min(y for _, y in taken) - 3.0
            pos[rest] = (0.0, low)
            taken.add(pos[rest])
            continue
        for n in frontier:
            x0, y0 = pos[n]
            for m in adj[n]:
                if m in pos:
                    continue
                k = side.get(n, 0)
                spot = None
                for ring in range(1, 8):
                    for j in range(len(offsets)):
                        dx, dy = offsets[(k + j) % len(offsets)]
                        sgn = 1.0 if y0 >= 0 else -1.0
                        cand = (x0 + dx * ring, y0 + sgn * dy * ring if y0 else y0 + dy * ring)
                        if cand not in taken:
                            spot = cand
                            side[n] = k + j + 1
                            break
                    if spot is not None:
                        break
                pos[m] = spot if spot is not None else (x0, y0 + 10.0 + len(pos))
                taken.add(pos[m])
    return pos


def _new_axes(figsize: tuple[float, float]) -> Any:
    """One axes on a new figure with an Agg canvas (what ``pyplot.subplots`` draws, without
    ``pyplot``: no figure manager to close, no ``pyplot`` import)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig.add_subplot()


def _label(kind: str, name: str, graph: BondGraph) -> str:
    if kind in ("0", "1"):
        return kind
    e = graph.element(name)
    detail = e.input_name or e.state_name or (str(e.value) if e.value is not None else "")
    return f"{kind}:{detail or name}"


def draw(graph: BondGraph | Any, ax: Any = None, causality: bool = True) -> Any:
    """A matplotlib Figure of the bond graph.

    Parameters
    ----------
    graph
        The bond graph.
    ax
        Axes to draw into (default: a new figure).
    causality
        Draw causal strokes (when causality can be assigned; otherwise the title says why).

    Examples
    --------
    >>> from bondpbc.bondgraph import load_model
    >>> fig = draw(load_model("mass_spring"))
    >>> fig.axes[0].get_title()
    'mass_spring: 4 elements, 3 bonds, causal strokes from SCAP'
    """
    if not isinstance(graph, BondGraph):
        name = getattr(graph, "name", type(graph).__name__)
        raise GraphError(
            f"'{name}' is not a bond graph (a {type(graph).__name__}): only bond-graph models "
            "can be drawn; see 'bondpbc models' for the kind of each model"
        )
    pos = layout(graph)
    xs = [p[0] for p in pos.values()]
    ys = [p[1] for p in pos.values()]
    if ax is None:
        w = max(4.0, 1.1 * (max(xs) - min(xs) + 2))
        h = max(3.0, 1.0 * (max(ys) - min(ys) + 2))
        ax = _new_axes((min(w, 18.0), min(h, 12.0)))
    fig = ax.figure
    caus: Causality | None = None
    note = "causal strokes from SCAP"
    if causality:
        try:
            caus = assign_causality(graph)
        except BondPBCError as exc:
            note = f"no causality ({type(exc).__name__})"
    else:
        note = "causality not drawn"
    kinds = {e.name: e.kind for e in graph.elements}
    r = 0.38  # node radius in grid units
    for i, b in enumerate(graph.bonds):
        (x1, y1), (x2, y2) = pos[b.tail], pos[b.head]
        d = math.hypot(x2 - x1, y2 - y1) or 1.0
        ux, uy = (x2 - x1) / d, (y2 - y1) / d
        sx, sy, ex, ey = x1 + r * ux, y1 + r * uy, x2 - r * ux, y2 - r * uy
        ax.plot([sx, ex], [sy, ey], color="k", lw=1.2)
        # half-arrow (harpoon) at the head, on the left of the bond
        hx, hy = ex - 0.22 * ux - 0.16 * uy, ey - 0.22 * uy + 0.16 * ux
        ax.plot([ex, hx], [ey, hy], color="k", lw=1.2)
        if caus is not None:
            # the stroke sits at the end that receives the effort
            at_head = caus.effort_end[i] == "tail"
            cx, cy = (ex, ey) if at_head else (sx, sy)
            px, py = -uy * 0.15, ux * 0.15
            ax.plot([cx - px, cx + px], [cy - py, cy + py], color="C3", lw=2.0)
        ax.text(
            (sx + ex) / 2 + 0.12 * uy,
            (sy + ey) / 2 - 0.12 * ux,
            str(i + 1),
            fontsize=6,
            color="0.4",
            ha="center",
            va="center",
        )
    for name, (x, y) in pos.items():
        kind = kinds[name]
        junction = kind in ("0", "1")
        ax.text(
            x,
            y,
            _label(kind, name, graph),
            ha="center",
            va="center",
            fontsize=9 if junction else 8,
            fontweight="bold" if junction else "normal",
            bbox={"boxstyle": "round,pad=0.25", "fc": "#eef" if junction else "white", "ec": "0.5"},
        )
        if junction:
            ax.text(x + 0.22, y - 0.22, name, ha="left", va="top", fontsize=6, color="0.4")
    ax.set_xlim(min(xs) - 1.2, max(xs) + 1.2)
    ax.set_ylim(min(ys) - 1.2, max(ys) + 1.2)
    ax.set_aspect("equal")
    ax.axis("off")
    ax.set_title(
        f"{graph.name}: {len(graph.elements)} elements, {len(graph.bonds)} bonds, {note}",
        fontsize=9,
    )
    return fig


def _formats(paths: tuple[Path, ...]) -> list[str]:
    fmts = [p.suffix.lower().lstrip(".") for p in paths]
    for p, fmt in zip(paths, fmts, strict=True):
        if fmt not in ("svg", "png"):
            raise OutputError(f"'{p}': draw writes .svg or .png files; change the suffix")
    return fmts


def _write(fig: Any, path: Path, fmt: str) -> Path:
    from bondpbc.report.output import atomic_write

    buf = io.BytesIO()
    # PNG: zlib level 2, the pixels of the default level in 40 % less encoding time
    extra = {"pil_kwargs": {"compress_level": 2}} if fmt == "png" else {}
    fig.savefig(buf, format=fmt, dpi=110, **extra)
    return atomic_write(path, buf.getvalue())


def save_drawing(graph: BondGraph | Any, path: str | Path) -> Path:
    """Draw ``graph`` into ``path`` (``.svg`` or ``.png``, written atomically).

    Raises
    ------
    OutputError
        Another suffix.
    GraphError
        ``graph`` is not a bond graph (e.g. a port-Hamiltonian model file).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from bondpbc.bondgraph import load_model
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = save_drawing(load_model("mass_spring"), pathlib.Path(d) / "g.svg")
    ...     p.read_text()[:5]
    '<?xml'
    """
    return save_drawings(graph, path)[0]


def save_drawings(graph: BondGraph | Any, *paths: str | Path) -> tuple[Path, ...]:
    """Draw ``graph`` once and write it into each of ``paths`` (``.svg`` or ``.png``, each
    written atomically): the files :func:`save_drawing` writes one by one, for one layout,
    causality assignment and figure.

    Raises
    ------
    OutputError
        A suffix other than ``.svg`` or ``.png`` (before anything is drawn or written).
    GraphError
        ``graph`` is not a bond graph (e.g. a port-Hamiltonian model file).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from bondpbc.bondgraph import load_model
    >>> with tempfile.TemporaryDirectory() as d:
    ...     d = pathlib.Path(d)
    ...     ps = save_drawings(load_model("mass_spring"), d / "g.png", d / "g.svg")
    ...     [p.name for p in ps]
    ['g.png', 'g.svg']
    """
    out = tuple(Path(p) for p in paths)
    fmts = _formats(out)
    fig = draw(graph)
    return tuple(_write(fig, p, fmt) for p, fmt in zip(out, fmts, strict=True))


def draw_svg(graph: BondGraph) -> str:
    """The drawing as SVG text (for notebooks and HTML).

    Examples
    --------
    >>> from bondpbc.bondgraph import load_model
    >>> "<svg" in draw_svg(load_model("mass_spring"))
    True
    """
    buf = io.StringIO()
    draw(graph).savefig(buf, format="svg")
    return buf.getvalue()
