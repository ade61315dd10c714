"""IDA by bond-graph edits: the thesis's proposal (chapter 4).

Instead of writing ``Jd`` and ``Rd`` by hand, add elements to the plant's bond graph and
read them off the edited graph: ``Jd``, ``Rd`` are the ``J``, ``R`` of the edited graph
(same storages, so the same states and ``H``), ``Ja = Jd - J``, ``Ra = Rd - R``.

* :class:`Couple` ``(a, b, modulus)`` joins junctions ``a`` and ``b``: two junctions of the
  same type with a modulated gyrator (MGY), two of different types with a modulated
  transformer (MTF), the thesis's rule that keeps integral causality.
* :class:`AddDamping` ``(junction, resistance)`` puts an R element on a junction.

Orientation (documented once, it fixes the sign of the coupling): the two-port gets the
bonds ``a -> port 1`` and ``port 2 -> b``; with the graph conventions
(:mod:`bondpbc.bondgraph.graph`: GY ``e1 = r f2, e2 = r f1``; TF ``e1 = m e2, f2 = m f1``)
a gyrator of modulus ``r`` between two 0-junctions whose efforts are set by storages
``x_a``, ``x_b`` adds ``+1/r`` at ``Jd[x_b, x_a]`` (and ``-1/r`` at ``Jd[x_a, x_b]``); between
two 1-junctions set by momenta it adds ``-r`` at ``Jd[x_a, x_b]`` (storage bonds pointing
away from their junctions, as in the bundled models).  Swap ``a`` and ``b`` (or
negate the modulus) for the other sign.  The damper bond points junction -> R.

New elements are named ``GY_<a>_<b>``, ``TF_<a>_<b>``, ``R_<junction>`` (``_2``, ``_3``, ...
appended if taken).

Examples
--------
>>> from bondpbc.bondgraph.graph import BondGraph, Element, Bond
>>> bg = BondGraph("two", (Element("j1", "1"), Element("j2", "1"), Element("s", "0")),
...                (Bond("j1", "s"), Bond("s", "j2")))
>>> g2 = apply_edits(bg, [Couple("j1", "j2", "alpha"), AddDamping("s", "r")],
...                  params={"alpha": 0.1, "r": 2.0}, check=False)
>>> [(e.name, e.kind) for e in g2.elements[3:]]
[('GY_j1_j2', 'MGY'), ('R_s', 'R')]
>>> [b.label() for b in g2.bonds[2:]]
['j1 -> GY_j1_j2.1', 'GY_j1_j2.2 -> j2', 's -> R_s']
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Literal

import sympy as sp

from bondpbc.bondgraph.graph import JUNCTIONS, Bond, BondGraph, Element
from bondpbc.errors import BondPBCError, CausalityError, DesignError, GraphError
from bondpbc.ph.system import PHSystem


@dataclass(frozen=True)
class Couple:
    """Couple junctions ``a`` and ``b`` through a modulated two-port of ``modulus``.

    Parameters
    ----------
    a, b
        Junction names; the two-port's port 1 is bonded from ``a``, port 2 to ``b``.
    modulus
        The modulus (text for the safe parser, or a sympy expression) of parameters,
        possibly new design parameters such as ``alpha`` (give their values).
    element
        ``"auto"`` (default): MGY for two junctions of the same type, MTF otherwise, as
        the thesis rules.  ``"GY"``/``"TF"`` force the choice (which may then break
        integral causality; :func:`apply_edits` says so).

    Examples
    --------
    >>> str(Couple("0_t", "0_s", "1/alpha"))
    'Couple(0_t, 0_s, modulus 1/alpha)'
    """

    a: str
    b: str
    modulus: str | sp.Expr
    element: Literal["auto", "GY", "TF"] = "auto"

    def __str__(self) -> str:
        forced = "" if self.element == "auto" else f", as {self.element}"
        return f"Couple({self.a}, {self.b}, modulus {self.modulus}{forced})"


@dataclass(frozen=True)
class AddDamping:
    """Add a resistor of ``resistance`` on ``junction`` (common effort or flow).

    Examples
    --------
    >>> str(AddDamping("1_s", "r_sky"))
    'AddDamping(1_s, resistance r_sky)'
    """

    junction: str
    resistance: str | sp.Expr

    def __str__(self) -> str:
        return f"AddDamping({self.junction}, resistance {self.resistance})"


Edit = Couple | AddDamping


def _junction(graph: BondGraph, name: str, edit: Edit) -> Element:
    try:
        el = graph.element(name)
    except GraphError as exc:
        raise GraphError(f"{edit}: {exc}") from exc
    if el.kind not in JUNCTIONS:
        junctions = [e.name for e in graph.elements if e.kind in JUNCTIONS]
        raise GraphError(
            f"{edit}: '{name}' is a {el.kind} element, not a junction; edits attach to "
            f"junctions ({', '.join(junctions)})"
        )
    return el


def _fresh(graph: BondGraph, base: str) -> str:
    if not graph.has_element(base):
        return base
    i = 2
    while graph.has_element(f"{base}_{i}"):
        i += 1
    return f"{base}_{i}"


def _apply_one(graph: BondGraph, edit: Edit) -> BondGraph:
    if isinstance(edit, Couple):
        ja, jb = _junction(graph, edit.a, edit), _junction(graph, edit.b, edit)
        if ja.name == jb.name:
            raise GraphError(f"{edit}: a junction cannot be coupled to itself; name two junctions")
        if edit.element == "auto":
            two = "GY" if ja.kind == jb.kind else "TF"
        elif edit.element in ("GY", "TF"):
            two = edit.element
        else:
            raise GraphError(f"{edit}: element {edit.element!r}; use 'auto', 'GY' or 'TF'")
        name = _fresh(graph, f"{two}_{ja.name}_{jb.name}")
        el = Element(name, "M" + two, law="modulus", value=edit.modulus)
        return graph.with_elements(el).with_bonds(
            Bond(ja.name, name, head_port=1), Bond(name, jb.name, tail_port=2)
        )
    if isinstance(edit, AddDamping):
        j = _junction(graph, edit.junction, edit)
        name = _fresh(graph, f"R_{j.name}")
        el = Element(name, "R", law="resistance", value=edit.resistance)
        return graph.with_elements(el).with_bonds(Bond(j.name, name))
    raise DesignError(f"edit {edit!r} is neither Couple nor AddDamping")


def _to_ph(graph: BondGraph) -> PHSystem:
    from bondpbc.ph import to_ph  # lazy: the ph stage's public verb

    return to_ph(graph)


def apply_edits(
    graph: BondGraph,
    edits: Sequence[Edit],
    *,
    params: Mapping[str, float] | None = None,
    check: bool = True,
) -> BondGraph:
    """The plant's bond graph with the edits applied, in order.

    Parameters
    ----------
    graph
        The plant's bond graph.
    edits
        :class:`Couple` and :class:`AddDamping` edits.
    params
        Values of new design parameters used by the edits (e.g. ``alpha``), added to the
        graph's parameters.
    check
        Take the graph through ``to_ph`` after every edit (validation and integral
        causality), so that a failure names the edit that caused it.

    Returns
    -------
    BondGraph
        A new graph, named ``<name>_edited``; the original is unchanged.

    Raises
    ------
    GraphError
        Unknown junction (with near matches), a name that is not a junction, a junction
        coupled to itself.
    CausalityError
        An edit that breaks integral causality; the message names the edit.
    ParameterError
        A modulus or resistance using a name without a value.

    Examples
    --------
    >>> from bondpbc.bondgraph.graph import BondGraph, Element, Bond
    >>> bg = BondGraph("one", (Element("j", "1"), Element("k", "0")), (Bond("j", "k"),))
    >>> apply_edits(bg, [Couple("j", "x", "a")], check=False)
    Traceback (most recent call last):
    ...
    bondpbc.errors.GraphError: Couple(j, x, modulus a): no element called 'x' in graph 'one'
    >>> e = apply_edits(bg, [Couple("j", "k", "a")], params={"a": 2.0}, check=False).elements[-1]
    >>> e.name, e.kind, e.law, e.value, e.role
    ('TF_j_k', 'MTF', 'modulus', 'a', 'control')
    """
    out = graph.with_params(**dict(params)) if params else graph
    for i, edit in enumerate(edits):
        out = _apply_one(out, edit)
        if check:
            try:
                _to_ph(out)
            except CausalityError as exc:
                raise CausalityError(
                    f"edit {i + 1} of {len(edits)}, {edit}, breaks integral causality of "
                    f"'{graph.name}': {exc}; couple junctions of the same type with a "
                    "gyrator and of different types with a transformer, or choose others"
                ) from exc
            except BondPBCError as exc:
                raise type(exc)(f"edit {i + 1} of {len(edits)}, {edit}: {exc}") from exc
    from dataclasses import replace

    return replace(out, name=f"{graph.name}_edited")


@dataclass(frozen=True)
class EditResult:
    """``Jd``, ``Rd`` (and ``Ja``, ``Ra``) read off an edited bond graph.

    Attributes
    ----------
    graph
        The edited bond graph.
    Jd, Rd
        ``J`` and ``R`` of the edited graph, in the plant's state order (sympy).
    Ja, Ra
        ``Jd - J`` and ``Rd - R``, each entry simplified (``sp.simplify``), computed on
        first access (the design engine forms its own ``Jd - J``).
    plant
        The original graph's PH system (with the merged parameters).
    edited
        The edited graph's PH system.

    Examples
    --------
    >>> from bondpbc.bondgraph import load_model
    >>> res = matrices_from_edits(load_model("quarter_car"), [AddDamping("1_s", "c")],
    ...                           {"c": 1.0})
    >>> res.Ra[0, 0], res.Ja.is_zero_matrix
    (c, True)
    """

    graph: BondGraph
    Jd: sp.ImmutableMatrix
    Rd: sp.ImmutableMatrix
    plant: PHSystem
    edited: PHSystem
    edits: tuple[Edit, ...] = field(default=())

    @cached_property
    def Ja(self) -> sp.ImmutableMatrix:
        """``Jd - J``, entries simplified."""
        return sp.ImmutableMatrix((self.Jd - self.plant.J).applyfunc(_simplified))

    @cached_property
    def Ra(self) -> sp.ImmutableMatrix:
        """``Rd - R``, entries simplified."""
        return sp.ImmutableMatrix((self.Rd - self.plant.R).applyfunc(_simplified))


def _reorder(edited: PHSystem, order: Sequence[str]) -> tuple[sp.Matrix, sp.Matrix]:
    names = edited.state_names
    perm = [names.index(n) for n in order]
    J = sp.Matrix(edited.J).extract(perm, perm)
    R = sp.Matrix(edited.R).extract(perm, perm)
    return J, R


def _same_states(edited: PHSystem, plant: PHSystem) -> tuple[sp.Matrix, sp.Matrix]:
    """``J``, ``R`` of the edited system in the plant's state order (same storages)."""
    if set(edited.state_names) != set(plant.state_names):
        raise DesignError(
            f"the edited graph has states {edited.state_names}, the plant "
            f"{plant.state_names}; edits must not add or remove storages"
        )
    return _reorder(edited, plant.state_names)


#: expression -> ``sp.simplify`` of it: the entries of ``Ja``, ``Ra`` recur across edit sets
_SIMPLIFIED: dict[sp.Expr, sp.Expr] = {}


def _simplified(e: sp.Expr) -> sp.Expr:
    """``sp.simplify(e)``, once per distinct entry in this process (zeros as they are)."""
    if e is sp.S.Zero:
        return e
    got = _SIMPLIFIED.get(e)
    if got is None:
        if len(_SIMPLIFIED) > 4096:
            _SIMPLIFIED.clear()
        got = _SIMPLIFIED[e] = sp.simplify(e)
    return got


def matrices_from_edits(
    graph: BondGraph,
    edits: Sequence[Edit],
    params: Mapping[str, float] | None = None,
) -> EditResult:
    """Take the plant's graph and the edited graph through ``to_ph`` and subtract.

    Parameters
    ----------
    graph
        The plant's bond graph.
    edits
        :class:`Couple` / :class:`AddDamping` edits.
    params
        Extra or replaced parameter values (e.g. the new ``alpha``), merged into both.

    Returns
    -------
    EditResult
        ``Jd``, ``Rd``, ``Ja``, ``Ra`` (symbolic in the parameters), both PH systems and the
        edited graph.

    Raises
    ------
    DesignError
        If the edited graph has other storages than the plant (cannot happen with these
        edits; it guards against a changed ``to_ph``).

    Examples
    --------
    >>> from bondpbc.bondgraph.graph import BondGraph, Element, Bond
    >>> bg = BondGraph("ms", (Element("j", "1"),
    ...     Element("mass", "I", law="mass", value="m", state="p"),
    ...     Element("spring", "C", law="stiffness", value="K", state="q")),
    ...     (Bond("j", "mass"), Bond("j", "spring")), params={"m": 1.0, "K": 4.0})
    >>> res = matrices_from_edits(bg, [AddDamping("j", "c")], {"c": 0.3})
    >>> res.Ra
    Matrix([
    [c, 0],
    [0, 0]])
    """
    base = graph.with_params(**dict(params)) if params else graph
    plant = _to_ph(base)
    edited_graph = apply_edits(base, edits)
    edited = _to_ph(edited_graph)
    Jd, Rd = _same_states(edited, plant)
    return EditResult(
        graph=edited_graph,
        Jd=sp.ImmutableMatrix(Jd),
        Rd=sp.ImmutableMatrix(Rd),
        plant=plant,
        edited=edited,
        edits=tuple(edits),
    )


def edited_matrices(
    graph: BondGraph,
    edits: Sequence[Edit],
    params: Mapping[str, float] | None = None,
    plant: PHSystem | None = None,
) -> tuple[PHSystem, sp.Matrix, sp.Matrix]:
    """The plant and ``(Jd, Rd)`` of the edited graph in the plant's state order, fast.

    Like :func:`matrices_from_edits` without the per-edit causality check and without
    simplifying ``Ja``, ``Ra`` (two ``to_ph`` calls in all): for screening many edit sets.
    A failure raises the error of ``to_ph`` (use :func:`matrices_from_edits` for the
    message that names the edit).  ``plant``: the unedited graph's PH system with the
    same ``params`` when already known (one ``to_ph`` call then).

    Examples
    --------
    >>> from bondpbc.bondgraph import load_model
    >>> plant, Jd, Rd = edited_matrices(load_model("quarter_car"), [AddDamping("1_s", "r")],
    ...                                 {"r": 2.0})
    >>> plant.state_names, Rd[0, 0] - plant.R[0, 0], Jd == plant.J
    (('p_s', 'p_us', 'q_s', 'q_t'), r, True)
    """
    base = graph.with_params(**dict(params)) if params else graph
    if plant is None:
        plant = _to_ph(base)
    edited = _to_ph(apply_edits(base, edits, check=False))
    Jd, Rd = _same_states(edited, plant)
    return plant, Jd, Rd
