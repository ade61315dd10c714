"""The linear matching test decided at the random points, without symbolic ``to_ph``.

``edits_obstruction`` derives the edited graph's ``J``, ``R`` at each random point in
residues modulo the prime (``bondpbc.ph._at_point``); here it is checked against the
symbolic route recomputed in the same run (``to_ph`` of the edited graph, then
``linear_matching_obstruction``) on every edit set of the search's generator, on the
quarter car and on the two-mass chain of chapter 4, and the point derivation against
``to_ph`` evaluated at the same points.
"""

from __future__ import annotations

import random
from typing import Any

import pytest
import sympy as sp

import bondpbc.designs.edits as edits_mod
from bondpbc.bondgraph import load_model
from bondpbc.bondgraph.graph import Bond, BondGraph, Element
from bondpbc.designs.edits import AddDamping, apply_edits, edited_matrices
from bondpbc.ph import to_ph
from bondpbc.ph._at_point import jr_mod, point_structure
from bondpbc.ph._forms import Builder
from bondpbc.search.generators import _edit_sets
from bondpbc.search.linear_test import PRIME, edits_obstruction, linear_matching_obstruction
from bondpbc.symbols import sym

GRAPHS = ("quarter_car", "coupled_masses")


def _nominal(edits: tuple[Any, ...]) -> dict[str, float]:
    names = [str(getattr(e, "modulus", getattr(e, "resistance", ""))) for e in edits]
    return {n: (0.003 if n.startswith("a") else 300.0) for n in names}


def _residues(m: sp.MatrixBase, at: dict[sp.Symbol, sp.Rational], p: int) -> tuple:
    """``m`` at ``at`` modulo ``p``, entry by entry (independent of the point route)."""
    out = []
    for i in range(m.rows):
        row = []
        for j in range(m.cols):
            v = sp.Rational(m[i, j].xreplace(at))
            row.append(int(v.p) * pow(int(v.q), -1, p) % p)
        out.append(tuple(row))
    return tuple(out)


def _point(graph: BondGraph, seed: int) -> dict[sp.Symbol, sp.Rational]:
    rng = random.Random(seed)
    return {sym(k): sp.Rational(rng.randint(11, 997), rng.randint(11, 997)) for k in graph.params}


def _rf_pair(mixed: bool) -> BondGraph:
    """Two storages joined by a 2-port R-field (as tests/test_fields.py)."""
    kind, law, st = ("I", "mass", "p") if mixed else ("C", "compliance", "q1")
    els = (
        Element("j1", "1" if mixed else "0"),
        Element("j2", "0"),
        Element("s1", kind, law=law, value="M", state=st),
        Element("s2", "C", law="compliance", value="C2", state="q2"),
        Element("w", "RF", law="resistance", value=(("r1", "rc - gam"), ("rc + gam", "r2"))),
    )
    bonds = (
        Bond("j1", "s1"),
        Bond("j2", "s2"),
        Bond("j1", "w", head_port=1),
        Bond("j2", "w", head_port=2),
    )
    params = {"M": 2.0, "C2": 0.5, "r1": 2.0, "r2": 3.0, "gam": 1.5, "rc": 0.5}
    return BondGraph("rpair", els, bonds, params)


def _edited_graphs() -> list[BondGraph]:
    out = []
    for name in GRAPHS:
        g = load_model(name)
        for es in _edit_sets(g, 2):
            out.append(apply_edits(g.with_params(**_nominal(es)), es, check=False))
    return out


def test_point_derivation_is_to_ph_at_the_point() -> None:
    graphs = [*_edited_graphs(), _rf_pair(False), _rf_pair(True)]
    loops = 0
    for k, g in enumerate(graphs):
        ph = to_ph(g)
        at = _point(g, k)
        got = jr_mod(g, at, PRIME)
        assert got is not None, g.name
        assert got.states == ph.state_names
        assert _residues(ph.J, at, PRIME) == got.J, [str(e) for e in g.elements[-2:]]
        assert _residues(ph.R, at, PRIME) == got.R, [str(e) for e in g.elements[-2:]]
        ps = point_structure(g)
        bld = Builder(g, ps._idx, ps._laws, ps._causality, ps._fields)
        loops += bool(bld.evaluate([node for _, node in bld.xdot])[1])
    assert loops >= 10  # algebraic loops (tearing) are among the cases checked


def test_a_law_of_the_states_is_left_to_the_symbolic_route() -> None:
    g = load_model("mass_spring")
    bg = g.with_elements(Element("d", "R", law="resistance", value="c*q^2")).with_bonds(
        Bond(g.elements[0].name, "d")
    )
    bg = bg.with_params(c=1.0)
    assert jr_mod(bg, _point(bg, 0), PRIME) is None  # q is not a number at the point


@pytest.mark.parametrize("name", GRAPHS)
def test_same_verdicts_as_the_symbolic_route_on_every_edit_set(
    name: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    g = load_model(name)
    plant = to_ph(g)
    sets = _edit_sets(g, 2)
    symbolic = []
    for es in sets:
        _, Jd, Rd = edited_matrices(g, es, _nominal(es), plant)
        symbolic.append(linear_matching_obstruction(plant, Jd, Rd))

    def no_symbolic(*a: Any, **k: Any) -> Any:
        raise AssertionError("the point route fell back to the symbolic one")

    monkeypatch.setattr(edits_mod, "edited_matrices", no_symbolic)
    points = [edits_obstruction(plant, g, es, _nominal(es)) for es in sets]
    assert points == symbolic  # the same refusals with the same reasons (ranks), text for text
    refused = sum(r is not None for r in symbolic)
    assert 0 < refused < len(sets)
    if name == "quarter_car":
        assert (len(sets), refused) == (231, 225)  # the 6 survivors the engine solves


def test_undecided_points_take_the_symbolic_route() -> None:
    g = load_model("quarter_car")
    plant = to_ph(g)
    es = (AddDamping("1_s", "r1*q_s^2"),)  # a resistance of the state: Jd, Rd not constant
    assert edits_obstruction(plant, g, es, {"r1": 1.0}) is None
    _, Jd, Rd = edited_matrices(g, es, {"r1": 1.0}, plant)
    assert linear_matching_obstruction(plant, Jd, Rd) is None
