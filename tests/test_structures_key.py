"""``structure_key``: the graph's part kept per graph object, the key unchanged.

The key is compared with the one written out (every element and bond without its source
line, the parameter names), for a graph asked once and again, for the same graph with
other values (equal keys) and for another topology (a different key).
"""

from __future__ import annotations

from collections.abc import Hashable
from dataclasses import replace
from typing import Any

from bondpbc.bondgraph import load_model
from bondpbc.designs.edits import AddDamping, Couple
from bondpbc.search.structures import structure_key


def _written_out(graph: Any, edits: tuple[Any, ...], extra: Hashable = ()) -> tuple[Any, ...]:
    els = tuple(replace(e, line=None) for e in graph.elements)
    bonds = tuple(replace(b, line=None) for b in graph.bonds)
    return (els, bonds, tuple(sorted(graph.params)), tuple(edits), extra)


def test_key_equals_the_written_out_key_each_time() -> None:
    g = load_model("quarter_car")
    sets = [(Couple("0_t", "1_us", "a1"),), (AddDamping("1_s", "r1"),), ()]
    for es in sets:
        for _ in range(2):  # the second time from the graph's kept part
            assert structure_key(g, es, ("x", 1)) == _written_out(g, es, ("x", 1))
    other = g.with_params(M=400.0)
    assert structure_key(other, sets[0]) == structure_key(g, sets[0])
    assert structure_key(load_model("mass_spring"), sets[2]) != structure_key(g, sets[2])
    assert structure_key(g, sets[0]) != structure_key(g, sets[1])
