"""Checks that a :class:`~bondpbc.bondgraph.graph.BondGraph` describes a physical system.

:func:`validate` raises a typed error (:class:`~bondpbc.errors.GraphError` for
topology, :class:`~bondpbc.errors.ParameterError` for parameters and laws) that
names the culprit and says what to do.  ``to_ph`` and ``assign_causality`` call it
first, so a model is refused before any algebra is done.

Examples
--------
>>> from bondpbc.bondgraph.graph import BondGraph, Element, Bond
>>> from bondpbc.bondgraph.validate import validate
>>> bg = BondGraph("ms", (Element("j", "1"), Element("mass", "I", law="mass", value="m"),
...     Element("spring", "C", law="stiffness", value="K")),
...     (Bond("j", "mass"), Bond("j", "sprng")), params={"m": 1.0, "K": 2.0})
>>> validate(bg)
Traceback (most recent call last):
...
bondpbc.errors.GraphError: bond 1 (j -> sprng): no element called 'sprng'; did you mean 'spring'?
"""

from __future__ import annotations

import difflib
import math
from collections import deque
from collections.abc import Mapping

import sympy as sp

from bondpbc.bondgraph.graph import (
    FIELDS,
    JUNCTIONS,
    ONE_PORTS,
    STORAGES,
    TWO_PORTS,
    BondGraph,
    Element,
)
from bondpbc.errors import ExpressionError, GraphError, ParameterError
from bondpbc.symbols import sym

__all__ = ["element_label", "law_expressions", "validate"]


def element_label(el: Element) -> str:
    """How messages name an element: ``'I:mass'``, or the bare name for a junction.

    Examples
    --------
    >>> from bondpbc.bondgraph.graph import Element
    >>> element_label(Element("m1", "I", law="mass", value="m")), element_label(Element("j", "0"))
    ('I:m1', 'j')
    """
    return el.name if el.kind in JUNCTIONS else f"{el.kind}:{el.name}"


class GraphIndex:
    """Element lookup and per-element bond endpoints, built once in O(bonds).

    ``ends[name]`` lists ``(bond index, end, port)`` with ``end`` 0 for the tail
    and 1 for the head.  Internal helper shared by validation, causality and
    ``to_ph`` (``BondGraph.bonds_of`` is O(bonds) per call).
    """

    def __init__(self, graph: BondGraph) -> None:
        self.graph = graph
        self.elements: dict[str, Element] = {el.name: el for el in graph.elements}
        self.order: dict[str, int] = {el.name: i for i, el in enumerate(graph.elements)}
        self.ends: dict[str, list[tuple[int, int, int | None]]] = {
            el.name: [] for el in graph.elements
        }
        for i, b in enumerate(graph.bonds):
            if b.tail in self.ends:
                self.ends[b.tail].append((i, 0, b.tail_port))
            if b.head in self.ends:
                self.ends[b.head].append((i, 1, b.head_port))

    def label(self, name: str) -> str:
        """The message label of element ``name``."""
        return element_label(self.elements[name])

    def bond_label(self, i: int) -> str:
        """``'bond 3 (a -> b)'``."""
        return f"bond {i} ({self.graph.bonds[i].label()})"


def validate(graph: BondGraph) -> None:
    """Check the topology, parameters and laws of a bond graph.

    Parameters
    ----------
    graph
        The bond graph.

    Raises
    ------
    GraphError
        Unknown element in a bond, self-bond, bad two-port port, dangling or
        doubly bonded one-port, unconnected or dangling junction, islands, sources
        in conflict on one junction, duplicate or clashing state/input names.
    ParameterError
        A law that uses an undeclared parameter, a non-finite parameter, a zero or
        negative mass/compliance/stiffness, a negative resistance.

    Examples
    --------
    >>> from bondpbc.bondgraph.graph import BondGraph, Element, Bond
    >>> bg = BondGraph("ms", (Element("j", "1"), Element("mass", "I", law="mass", value="m"),
    ...     Element("spring", "C", law="stiffness", value="K")),
    ...     (Bond("j", "mass"), Bond("j", "spring")), params={"m": 1.0, "K": -2.0})
    >>> validate(bg)
    Traceback (most recent call last):
    ...
    bondpbc.errors.ParameterError: element C:spring: stiffness K = -2 is not positive; \
give a positive value
    """
    idx = GraphIndex(graph)
    check_topology(graph, idx)
    law_expressions(graph, idx)
    from bondpbc.bondgraph._fields import field_matrices

    field_matrices(graph, idx)


def check_topology(graph: BondGraph, idx: GraphIndex | None = None) -> None:
    """The topological part of :func:`validate` (no laws, no parameters).

    Examples
    --------
    >>> from bondpbc.bondgraph.graph import BondGraph, Element, Bond
    >>> bg = BondGraph("x", (Element("j", "0"), Element("c", "C", law="compliance",
    ...     value="C")), (Bond("j", "c"),), params={"C": 1.0})
    >>> check_topology(bg)
    Traceback (most recent call last):
    ...
    bondpbc.errors.GraphError: junction 'j' has a single bond (c): a dangling junction; \
bond it to a second element or remove it
    """
    idx = idx or GraphIndex(graph)
    names = list(idx.elements)
    for i, b in enumerate(graph.bonds):
        for end in (b.tail, b.head):
            if end not in idx.elements:
                near = difflib.get_close_matches(end, names, n=3)
                hint = f"; did you mean {', '.join(repr(x) for x in near)}?" if near else ""
                raise GraphError(f"{idx.bond_label(i)}: no element called '{end}'{hint}")
        if b.tail == b.head:
            raise GraphError(
                f"{idx.bond_label(i)} joins '{b.tail}' to itself; bond it to another element"
            )
    for el in graph.elements:
        _check_ports(el, idx)
    _check_connected(graph, idx)
    _check_source_conflicts(graph, idx)
    _check_names(graph)


def _check_ports(el: Element, idx: GraphIndex) -> None:
    ends = idx.ends[el.name]
    lab = idx.label(el.name)
    if el.kind in TWO_PORTS:
        seen: dict[int, int] = {}
        for bi, _end, port in ends:
            if port is None:
                raise GraphError(
                    f"{idx.bond_label(bi)}: the end at two-port {lab} needs a port "
                    f"(1 or 2); give tail_port/head_port"
                )
            if port not in (1, 2):
                raise GraphError(
                    f"{idx.bond_label(bi)}: {lab} has no port {port!r}; "
                    f"two-ports have ports 1 and 2"
                )
            if port in seen:
                raise GraphError(
                    f"{lab} port {port} is bonded twice ({idx.bond_label(seen[port])} and "
                    f"{idx.bond_label(bi)}); each port takes one bond"
                )
            seen[port] = bi
        for port in (1, 2):
            if port not in seen:
                raise GraphError(f"{lab} port {port} is not bonded; bond it or remove the element")
        return
    if el.kind in FIELDS:
        from bondpbc.bondgraph._fields import check_field_ports

        check_field_ports(el, ends, idx)
        return
    for bi, _end, port in ends:
        if port is not None:
            raise GraphError(
                f"{idx.bond_label(bi)}: {lab} is not a two-port, so the bond end at it "
                f"takes no port number (got {port!r}); remove it"
            )
    if el.kind in ONE_PORTS:
        if not ends:
            raise GraphError(
                f"element {lab} has no bond (dangling); bond it to a junction or remove it"
            )
        if len(ends) > 1:
            which = ", ".join(idx.bond_label(bi) for bi, _, _ in ends)
            raise GraphError(
                f"element {lab} is bonded {len(ends)} times ({which}); a one-port takes "
                f"exactly one bond: join the bonds at a 0- or 1-junction"
            )
    elif el.kind in JUNCTIONS:
        if not ends:
            raise GraphError(f"junction '{el.name}' is unconnected; bond it or remove it")
        if len(ends) == 1:
            b = idx.graph.bonds[ends[0][0]]
            other = b.head if b.tail == el.name else b.tail
            raise GraphError(
                f"junction '{el.name}' has a single bond ({other}): a dangling junction; "
                f"bond it to a second element or remove it"
            )


def _check_connected(graph: BondGraph, idx: GraphIndex) -> None:
    if not graph.elements:
        raise GraphError(f"graph '{graph.name}' has no elements")
    adj: dict[str, list[str]] = {n: [] for n in idx.elements}
    for b in graph.bonds:
        adj[b.tail].append(b.head)
        adj[b.head].append(b.tail)
    comp: dict[str, int] = {}
    sizes: list[list[str]] = []
    for start in idx.elements:
        if start in comp:
            continue
        members = [start]
        comp[start] = len(sizes)
        queue = deque([start])
        while queue:
            for nxt in adj[queue.popleft()]:
                if nxt not in comp:
                    comp[nxt] = len(sizes)
                    members.append(nxt)
                    queue.append(nxt)
        sizes.append(members)
    if len(sizes) > 1:
        sizes.sort(key=len)
        small = sorted(sizes[0], key=idx.order.__getitem__)
        raise GraphError(
            f"graph '{graph.name}' is not connected: {len(sizes)} islands; the smallest holds "
            f"{', '.join(idx.label(n) for n in small)}; bond it to the rest or make it "
            f"a model of its own"
        )


def _check_source_conflicts(graph: BondGraph, idx: GraphIndex) -> None:
    for el in graph.elements:
        if el.kind not in JUNCTIONS:
            continue
        clash = "Sf" if el.kind == "1" else "Se"
        what = "flow" if el.kind == "1" else "effort"
        found = []
        for bi, end, _ in idx.ends[el.name]:
            b = graph.bonds[bi]
            other = b.head if end == 0 else b.tail
            if idx.elements[other].kind == clash:
                found.append(idx.label(other))
        if len(found) > 1:
            raise GraphError(
                f"sources in conflict: {' and '.join(found)} both impose the {what} of "
                f"{el.kind}-junction '{el.name}' (common {what}); keep one, or put a "
                f"{'compliance' if el.kind == '1' else 'inertia'} or resistance between them"
            )


def _check_names(graph: BondGraph) -> None:
    owner: dict[str, str] = {}
    for el in graph.elements:
        if el.kind in FIELDS:
            names, what = el.states, "state"
        else:
            one = el.state_name or el.input_name
            if one is None:
                continue
            names, what = (one,), ("state" if el.kind in STORAGES else "input")
        lab = element_label(el)
        for name in names:
            if name in owner:
                raise GraphError(
                    f"{what} name '{name}' of {lab} is already used by {owner[name]}; rename one"
                )
            if name in graph.params:
                raise GraphError(
                    f"{what} name '{name}' of {lab} is also a parameter name; rename one"
                )
            owner[name] = lab


def _state_symbols(graph: BondGraph) -> dict[str, sp.Symbol]:
    return {s: sym(s) for el in graph.elements for s in el.state_names}


def law_expressions(graph: BondGraph, idx: GraphIndex | None = None) -> dict[str, sp.Expr]:
    """Parse and check every element law; element name -> sympy expression.

    String values go through :func:`bondpbc.expr.parse` with the parameters and
    states as the allowed names; sympy values are checked to use only those
    names.  Linear storage laws (mass, compliance, stiffness) and TF/GY moduli
    may use parameters only; an energy law only its own state; R and MTF/MGY
    laws parameters and states.  Numeric values are range-checked.

    Parameters
    ----------
    graph
        The bond graph (topology is not checked here; see :func:`validate`).
    idx
        Optional prebuilt index.

    Returns
    -------
    dict
        Law expression per element that has a law.

    Raises
    ------
    ParameterError
        Undeclared name, non-finite parameter, out-of-range value.

    Examples
    --------
    >>> from bondpbc.bondgraph.graph import BondGraph, Element, Bond
    >>> bg = BondGraph("x", (Element("j", "0"), Element("c", "C", law="energy",
    ...     value="q_c^4/4"), Element("r", "R", law="resistance", value="b")),
    ...     (Bond("j", "c"), Bond("j", "r")), params={"b": 1.0})
    >>> law_expressions(bg)
    {'c': q_c**4/4, 'r': b}
    """
    for k, v in graph.params.items():
        if not math.isfinite(v):
            raise ParameterError(f"parameter '{k}' = {v!r} is not a finite number; give one")
    params = {k: sym(k) for k in graph.params}
    states = _state_symbols(graph)
    allowed = {**params, **states}
    values = {sym(k): v for k, v in graph.params.items()}
    out: dict[str, sp.Expr] = {}
    parsed: dict[object, sp.Expr] = {}  # value -> expression (big graphs repeat values)
    in_range: set[tuple[str, sp.Expr]] = set()
    for el in graph.elements:
        if el.law is None or el.value is None or el.kind == "RF":
            continue  # R-fields: see field_matrices
        lab = element_label(el)
        key = (type(el.value), el.value)
        if key in parsed:
            expr = parsed[key]
        else:
            expr = parsed[key] = _to_expr(el, allowed)
        names = {s.name for s in expr.free_symbols if isinstance(s, sp.Symbol)}
        if el.law == "energy":
            own = el.state_names
            bad = {n for n in names if n not in params and n not in own}
            if bad:
                hint = (
                    "; an energy that couples several states is a field: an IC/CF/IF "
                    "element with one port per state"
                    if el.kind in STORAGES and bad & set(states)
                    else ""
                )
                owns = ", ".join(f"'{x}'" for x in own)
                raise ParameterError(
                    f"element {lab}: energy law uses {sorted(bad)}; an energy law is a "
                    f"function of its own state{'s' if len(own) > 1 else ''} {owns} and "
                    f"parameters only{hint}"
                )
        elif el.kind in ("C", "I", "TF", "GY"):
            bad = {n for n in names if n not in params}
            if bad:
                hint = (
                    " (use MTF/MGY for a state-dependent modulus)" if el.kind in TWO_PORTS else ""
                )
                raise ParameterError(
                    f"element {lab}: {el.law} {el.value} uses {sorted(bad)}, which are not "
                    f"parameters; a {el.law} is a constant{hint}"
                )
        if (el.law, expr) not in in_range:
            _check_range(el, expr, values)
            in_range.add((el.law, expr))
        out[el.name] = expr
    return out


def _to_expr(el: Element, allowed: Mapping[str, sp.Symbol]) -> sp.Expr:
    lab = element_label(el)
    value = el.value
    if isinstance(value, str) and value in allowed:
        return allowed[value]  # a bare declared name (large generated graphs): no parse
    if isinstance(value, str):
        from bondpbc.expr import parse  # lazy: keep bondgraph importable on its own

        try:
            return parse(value, allowed)
        except ExpressionError as exc:
            if "unknown name" in exc.message:
                raise ParameterError(f"element {lab}: {el.law} = {value!r}: {exc.message}") from exc
            raise ExpressionError(
                f"element {lab}: {el.law}: {exc.message}", exc.text, exc.column
            ) from exc
    if isinstance(value, bool):
        raise ParameterError(f"element {lab}: {el.law} value {value!r} is not a number")
    if isinstance(value, (int, float, sp.Basic)):
        # a number or a sympy object (text was parsed above): no sympify needed
        if isinstance(value, sp.Basic):
            expr = value
        elif isinstance(value, float):
            expr = sp.Float(value)
        else:
            expr = sp.Integer(value)
        if not isinstance(expr, sp.Expr):
            raise ParameterError(f"element {lab}: {el.law} value {value!r} is not an expression")
        repl = {}
        for s in expr.free_symbols:
            name = getattr(s, "name", str(s))
            if name not in allowed:
                near = difflib.get_close_matches(name, list(allowed), n=3)
                hint = f"; did you mean {', '.join(repr(x) for x in near)}?" if near else ""
                raise ParameterError(
                    f"element {lab}: {el.law} {value} uses '{name}', which is neither a "
                    f"parameter nor a state{hint}; add '{name}' to params"
                )
            repl[s] = allowed[name]
        return expr.xreplace(repl)
    raise ParameterError(
        f"element {lab}: {el.law} value {value!r} ({type(value).__name__}) is neither "
        f"text nor a sympy expression"
    )


def _check_range(el: Element, expr: sp.Expr, values: Mapping[sp.Symbol, float]) -> None:
    if el.law not in ("mass", "inertance", "compliance", "stiffness", "resistance"):
        return
    if any(s not in values for s in expr.free_symbols):
        return  # state-dependent: checked on samples by check_structure
    if isinstance(expr, sp.Symbol) and values[expr] > 0:
        return  # a bare parameter with a positive (finite: checked) value is in range
    # a bare parameter (large generated graphs): its value, without sympy arithmetic
    num = sp.Float(values[expr]) if isinstance(expr, sp.Symbol) else None
    if num is None:
        num = expr.xreplace(values) if expr.free_symbols else expr
    lab = element_label(el)
    not_finite = ParameterError(
        f"element {lab}: {el.law} {el.value} is not finite at the parameter values "
        f"(division by zero?); give parameters that make it a finite number"
    )
    if num.has(sp.zoo, sp.nan, sp.oo, -sp.oo):
        raise not_finite
    try:
        val = float(num)
    except (TypeError, ValueError):
        return  # complex or unevaluable: leave to the structure checks
    if not math.isfinite(val):
        raise not_finite
    shown = f"{el.value} = {val:g}" if expr.free_symbols else f"{val:g}"
    if el.law == "resistance":
        if val < 0:
            raise ParameterError(
                f"element {lab}: resistance {shown} is negative (it would create energy); "
                f"give a non-negative value"
            )
    elif not val > 0:
        raise ParameterError(
            f"element {lab}: {el.law} {shown} is not positive; give a positive value"
        )
