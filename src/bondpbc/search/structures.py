"""Edit structures derived once, shared by every parameter set of the same bond graph.

An *edit structure* is a bond graph's topology (elements, laws, the parameter *names*
their values use, bonds) plus one edit set; it does not depend on the parameter
*values*.  :func:`derive_structures` derives each structure once per process
(:func:`structure_key` is the cache key) with every parameter kept a symbol: either the
engine's design (``bondpbc.designs.design``), its law gain, ``Jd``, ``Rd`` and Hessian of
``Hd`` as symbolic matrices, or the reason the structure is incompatible.  A search binds
a derived structure to its own plant's values (:meth:`DerivedStructure.family`): the
numeric instances are evaluated from lambdified functions, never by sympy.

Incompatibility is decided from the structure where that is exact and cheap: for a
linear plant (constant ``J``, ``R``, ``g``; quadratic ``H``), matching
``g_perp (Jd - Rd) dHa = g_perp (Ja - Ra) dH`` has a solution iff it has a quadratic one
(the Hessian of a solution is constant), i.e. iff a linear system in the entries of a
symmetric ``S`` and a vector ``c`` is consistent.
:func:`~bondpbc.search.linear_test.edits_obstruction` tests that consistency
exactly at random parameter points (the ranks there are the generic ranks with
probability 1; the edited graph's ``Jd``, ``Rd`` are derived at those points, in residues
modulo a prime, without symbolic algebra); only the structures it does not refuse go to
the engine.  The test runs in this process (milliseconds per structure); the engine's
derivations of independent structures run in forked worker processes when the caller may
have children (``workers``).

The engine's numeric side checks during a derivation run at the parameter values of the
first graph that asked for the structure; each numeric instance is certified afresh at
its own values (:func:`bondpbc.search.families.certify`, against its own plant's ``A``),
so a structure whose derivation did not hold at other values is counted with its
failing check, never ranked.

Examples
--------
>>> from bondpbc.bondgraph import load_model
>>> from bondpbc.designs.edits import AddDamping
>>> a, b = load_model("quarter_car"), load_model("quarter_car_table51")
>>> structure_key(a, (AddDamping("1_s", "r1"),)) == structure_key(b, (AddDamping("1_s", "r1"),))
True
>>> s = derive_structures(a, [(AddDamping("1_s", "r1"),)], {"r1": 100.0, "Kp": 10.0})[0]
>>> s.solved, s.how
(False, 'linear matching test')
"""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable, Hashable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import sympy as sp

from bondpbc._fork import available_cpus, pool_worker_init
from bondpbc.errors import BondPBCError
from bondpbc.ph.system import PHSystem
from bondpbc.search.linear_test import edits_obstruction

__all__ = [
    "DerivedStructure",
    "cache_size",
    "clear_cache",
    "default_workers",
    "derive_structures",
    "design_family",
    "structure_key",
]

#: process-wide cache: structure key -> derived structure (symbolic, parameter-free)
_CACHE: dict[Hashable, DerivedStructure] = {}


def structure_key(graph: Any, edits: Sequence[Any], extra: Hashable = ()) -> Hashable:
    """A key of ``graph``'s topology and ``edits`` that ignores parameter values.

    Elements (name, kind, law, value expression, states, inputs, roles) and bonds count;
    source lines, the graph's name, description and the parameter values do not (the
    parameter *names* do).  ``extra`` adds settings of the derivation (target, nominal
    design-parameter values).

    Examples
    --------
    >>> from bondpbc.bondgraph import load_model
    >>> structure_key(load_model("quarter_car"), ()) == structure_key(
    ...     load_model("mass_spring"), ())
    False
    """
    return (*_graph_key(graph), tuple(edits), extra)


def _graph_key(graph: Any) -> tuple[Hashable, Hashable, Hashable]:
    """The graph's part of :func:`structure_key`, once per graph object (a frozen
    ``BondGraph``: every edit set of a search asks for the same graph's)."""
    got = _GRAPH_KEYS.get(id(graph))
    if got is not None and got[0] is graph:
        return got[1]
    els = tuple(replace(e, line=None) for e in graph.elements)
    bonds = tuple(replace(b, line=None) for b in graph.bonds)
    key = (els, bonds, tuple(sorted(graph.params)))
    if len(_GRAPH_KEYS) > 64:
        _GRAPH_KEYS.clear()
    _GRAPH_KEYS[id(graph)] = (graph, key)
    return key


#: id(graph) -> (graph, its part of structure_key)
_GRAPH_KEYS: dict[int, tuple[Any, tuple[Hashable, Hashable, Hashable]]] = {}


@dataclass(frozen=True)
class DerivedStructure:
    """One edit structure, derived once: symbolic matrices or the reason it fails.

    Attributes
    ----------
    label
        The edits in words, e.g. ``"AddDamping(1_s, resistance r1)"``.
    edits
        The edit objects (:mod:`bondpbc.designs.edits`).
    design_params
        ``theta``'s names: the edits' moduli / resistances, then ``Kp``.
    plant_params
        The plant's parameter names, symbols in ``matrices``.
    matrices
        ``(law gain row, Jd, Rd, Hessian of Hd)`` symbolic in both name sets (``None``
        when the structure fails).
    reason
        Why the structure is incompatible (``""`` when solved).
    how
        ``"engine"`` or ``"linear matching test"``: what decided it.

    Examples
    --------
    >>> DerivedStructure("x", (), ("Kp",), (), None, "no", "engine").solved
    False
    """

    label: str
    edits: tuple[Any, ...]
    design_params: tuple[str, ...]
    plant_params: tuple[str, ...]
    matrices: tuple[sp.ImmutableMatrix, ...] | None
    reason: str
    how: str
    _fns: list[Any] = field(default_factory=list, repr=False, compare=False)

    @property
    def solved(self) -> bool:
        """The engine solved the structure (it has matrices)."""
        return self.matrices is not None

    def family(self, plant_values: Mapping[str, float], origin: str = "edits") -> Any:
        """The structure bound to one plant's parameter values: an ``EngineFamily``.

        The lambdified functions are built once per structure and shared by every
        binding; a binding holds only the values.

        Examples
        --------
        >>> from bondpbc.bondgraph import load_model
        >>> from bondpbc.designs.edits import Couple
        >>> g = load_model("quarter_car")
        >>> s = derive_structures(g, [(Couple("1_rel", "0_s", "a1"),)],
        ...                       {"a1": 0.003, "Kp": 10.0})[0]
        >>> s.solved
        True
        >>> s.family(g.params).matrices([[0.003, 10.0]])[0].shape
        (1, 4)
        """
        from bondpbc.search.families import EngineFamily

        if self.matrices is None:
            raise BondPBCError(f"structure {self.label} is incompatible: {self.reason}")
        if not self._fns:
            self._fns.extend(
                EngineFamily.compile(self.matrices, self.plant_params, self.design_params)
            )
        missing = [k for k in self.plant_params if k not in plant_values]
        if missing:
            raise BondPBCError(
                f"structure {self.label}: no value for the plant parameters {missing}; "
                "bind it to a plant of the same bond graph"
            )
        fixed = tuple(float(plant_values[k]) for k in self.plant_params)
        return EngineFamily(
            self.design_params,
            origin,
            self.label,
            self.edits,
            None,
            tuple(self._fns),
            fixed,
            self.plant_params,
        )


def clear_cache() -> None:
    """Forget every derived structure (tests, or a changed engine in a session).

    Examples
    --------
    >>> clear_cache(); cache_size()
    0
    """
    _CACHE.clear()
    _FAMILIES.clear()


def cache_size() -> int:
    """How many structures this process has derived.

    Examples
    --------
    >>> cache_size() >= 0
    True
    """
    return len(_CACHE)


# ------------------------------------------------------------------ derivation
def _names(edits: tuple[Any, ...], graph: Any) -> tuple[str, tuple[str, ...], tuple[str, ...]]:
    """The label, ``theta``'s names and the plant's parameter names of a structure."""
    label = " + ".join(str(e) for e in edits)
    pnames = tuple(str(getattr(e, "modulus", getattr(e, "resistance", ""))) for e in edits)
    return label, (*pnames, "Kp"), tuple(sorted(graph.params))


def _screen_one(
    graph: Any, edits: tuple[Any, ...], nominal: Mapping[str, float], plant: PHSystem | None
) -> DerivedStructure | None:
    """The structure refused by the linear matching test, or ``None`` (the engine decides).

    ``Jd``, ``Rd`` are derived at the test's random points, not symbolically
    (:func:`~bondpbc.search.linear_test.edits_obstruction`): milliseconds per structure.
    """
    from bondpbc.ph import to_ph

    try:
        if plant is None:
            plant = to_ph(graph)
        reason = edits_obstruction(plant, graph, edits, dict(nominal))
    except BondPBCError:  # the engine says what is wrong, naming the edit
        reason = None
    if reason is None:
        return None
    label, theta, plant_params = _names(edits, graph)
    return DerivedStructure(
        label, edits, theta, plant_params, None, f"DesignError: {reason}", "linear matching test"
    )


def _engine_one(
    graph: Any, edits: tuple[Any, ...], nominal: Mapping[str, float], target: Mapping[str, float]
) -> DerivedStructure:
    """The engine's derivation of one structure (module level: runs in a forked worker too)."""
    from bondpbc.designs import DesignSpec, IDAEdits, Quadratic, design
    from bondpbc.search.families import EngineFamily

    label, theta, plant_params = _names(edits, graph)

    def failed(reason: str) -> DerivedStructure:
        return DerivedStructure(label, edits, theta, plant_params, None, reason, "engine")

    spec = DesignSpec(
        graph, dict(target), IDAEdits(edits), Quadratic(Kp="Kp"), params=dict(nominal)
    )
    try:
        d = design(spec)
    except BondPBCError as exc:
        return failed(f"{type(exc).__name__}: {exc}")
    mats = EngineFamily.symbolic(d)
    known = {*plant_params, *theta, *(x.name for x in d.plant.states)}
    extra = sorted({str(v) for m in mats for v in m.free_symbols} - known)
    if extra:
        return failed(
            f"DesignError: the design uses names {extra} that are neither plant nor design "
            "parameters; it cannot be evaluated per instance"
        )
    return DerivedStructure(label, edits, theta, plant_params, mats, "", "engine")


def _derive_one(
    graph: Any,
    edits: tuple[Any, ...],
    nominal: Mapping[str, float],
    target: Mapping[str, float],
    plant: PHSystem | None = None,
) -> DerivedStructure:
    """Derive one structure: the linear matching test, then the engine if it passes."""
    refused = _screen_one(graph, edits, nominal, plant)
    return refused if refused is not None else _engine_one(graph, edits, nominal, target)


def design_family(spec: Any, param_names: Sequence[str], origin: str, label: str) -> Any:
    """The engine's design of ``spec`` as an ``EngineFamily``, derived once per structure.

    Specs that differ only in the plant's parameter values (the same bond graph) and in
    the values of ``param_names`` share one derivation, bound to each plant's values
    (:meth:`EngineFamily.with_values`).  A spec whose plant is not a bond graph is
    derived on its own.

    Examples
    --------
    >>> from bondpbc.designs import load_spec
    >>> a = design_family(load_spec("quarter_car_thesis"), ("alpha", "Kp"), "thesis", "")
    >>> b = design_family(load_spec("quarter_car_table51_thesis"), ("alpha", "Kp"), "thesis", "")
    >>> a._fns is b._fns, a.fixed == b.fixed
    (True, False)
    """
    from bondpbc.bondgraph.graph import BondGraph
    from bondpbc.designs import design
    from bondpbc.search.families import EngineFamily

    graph = spec.plant
    if isinstance(graph, str):
        from bondpbc.bondgraph import load_model

        graph = load_model(graph)
    if not isinstance(graph, BondGraph):
        return EngineFamily.build(design(spec), param_names, origin, label)
    what = (
        "design",
        repr(spec.method),
        repr(spec.energy),
        repr(spec.invariants),
        repr(sorted((spec.law or {}).items())),
        repr(sorted(spec.target.items())),
        repr(sorted(spec.box.items())),
        tuple(sorted(spec.params)),
        tuple(param_names),
    )
    key = structure_key(graph, (), what)
    fam = _FAMILIES.get(key)
    if fam is None:
        fam = EngineFamily.build(design(spec), param_names, origin, label)
        _FAMILIES[key] = fam
    return replace(fam, origin=origin, label=label, spec=spec).with_values(graph.params)


#: structure key -> EngineFamily of a whole design spec (:func:`design_family`)
_FAMILIES: dict[Hashable, Any] = {}


#: the jobs of the running pool: forked workers inherit them (graphs need no pickling)
_JOBS: list[tuple[Any, ...]] = []


def _worker(i: int) -> DerivedStructure:  # pragma: no cover - child process
    return _engine_one(*_JOBS[i])


#: the CPUs this process may use (the default number of derivation workers)
default_workers = available_cpus


def _may_fork(workers: int, jobs: int) -> bool:
    if workers <= 1 or jobs < 2 or "fork" not in mp.get_all_start_methods():
        return False
    return not mp.current_process().daemon  # a daemon (a report task) may have no children


def derive_structures(
    graph: Any,
    edit_sets: Sequence[Sequence[Any]],
    nominal: Mapping[str, float],
    target: Mapping[str, float] | None = None,
    workers: int = 1,
    meanwhile: Callable[[], object] | None = None,
) -> list[DerivedStructure]:
    """Every edit set's structure on ``graph``, each derived at most once per process.

    Parameters
    ----------
    graph
        The plant's bond graph (its values are used only for the engine's side checks).
    edit_sets
        Edit sets (tuples of :class:`~bondpbc.designs.edits.Couple` /
        :class:`~bondpbc.designs.edits.AddDamping`).
    nominal
        Values of the design parameters (moduli, resistances, ``Kp``) for the engine.
    target
        The design target: the states given, the rest solved by the engine (default
        ``{"q_s": 0.0}``, the edits generator's).
    workers
        Forked processes for the engine's derivations of the structures not cached yet
        and not refused by the linear matching test (1: this process).
    meanwhile
        Work of this process's own to do while forked workers derive (e.g.
        :func:`bondpbc.search.engine.warm`), called once in every case (after the
        derivations when none is forked).

    Returns
    -------
    list of DerivedStructure
        In the order of ``edit_sets``.

    Examples
    --------
    >>> from bondpbc.bondgraph import load_model
    >>> from bondpbc.designs.edits import Couple
    >>> g = load_model("quarter_car")
    >>> [s.solved for s in derive_structures(g, [(Couple("0_t", "1_us", "a1"),)],
    ...                                      {"a1": 0.003, "Kp": 10.0})]
    [False]
    """
    tgt = dict(target if target is not None else {"q_s": 0.0})
    from bondpbc.ph import to_ph

    jobs: list[tuple[Hashable, tuple[Any, ...]]] = []
    pending: set[Hashable] = set()  # the jobs' keys (a linear scan was quadratic)
    keys: list[Hashable] = []
    plant: PHSystem | None = None
    for es in edit_sets:
        es = tuple(es)
        pn = [str(getattr(e, "modulus", getattr(e, "resistance", ""))) for e in es]
        nom = {k: float(nominal[k]) for k in (*pn, "Kp")}
        key = structure_key(graph, es, (tuple(sorted(nom.items())), tuple(sorted(tgt.items()))))
        keys.append(key)
        if key not in _CACHE and key not in pending:
            if plant is None:
                plant = to_ph(graph)  # once: every edit set's linear test uses it
            refused = _screen_one(graph, es, nom, plant)  # here: milliseconds each
            if refused is not None:
                _CACHE[key] = refused
            else:
                jobs.append((key, (graph, es, nom, tgt)))
                pending.add(key)
    failed: Exception | None = None  # of ``meanwhile``: raised once the derivations are kept
    if _may_fork(workers, len(jobs)):  # the engine's derivations: a fork pool
        ctx = mp.get_context("fork")
        _JOBS[:] = [j for _, j in jobs]
        try:
            with ctx.Pool(min(workers, len(jobs)), initializer=pool_worker_init) as pool:
                running = pool.map_async(_worker, range(len(jobs)), chunksize=1)
                failed = _call(meanwhile)  # here, while the workers derive
                done = running.get()
        finally:
            _JOBS.clear()
    else:
        done = [_engine_one(*j) for _, j in jobs]
        failed = _call(meanwhile)
    for (key, _), s in zip(jobs, done, strict=True):
        _CACHE[key] = s
    if failed is not None:
        raise failed
    return [_CACHE[k] for k in keys]


def _call(fn: Callable[[], object] | None) -> Exception | None:
    """Call ``fn`` (if any); the exception it raised, or ``None``."""
    if fn is None:
        return None
    try:
        fn()
    except Exception as exc:  # re-raised by the caller after it kept its own results
        return exc
    return None
