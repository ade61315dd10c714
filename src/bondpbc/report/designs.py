"""Run the design engine on every bundled design spec in forked workers, with a time limit.

A spec the engine cannot finish in time (or that raises) becomes a labelled row ("design
engine did not finish within N s" / the error), never an invented certificate.  The worker
returns plain data: the design's JSON (``Design.as_dict()``), and, for plants the report
can simulate (the quarter car), the closed-loop law as sympy expressions with its
parameters.

Examples
--------
>>> "quarter_car_thesis" in bundled_specs()
True
"""

from __future__ import annotations

import importlib
import json
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from bondpbc.bondgraph.library import list_models
from bondpbc.designs import design, load_spec
from bondpbc.designs.methods import LMISynthesis
from bondpbc.errors import BondPBCError
from bondpbc.report.design_groups import design_group_task, group_specs, max_group_size
from bondpbc.report.tasks import Task, TaskOutcome, TaskPool

__all__ = [
    "ENGINE_SPECS",
    "DesignOutcome",
    "bundled_specs",
    "collect_designs",
    "design_task",
    "holding_specs",
    "numeric_law",
    "preload",
    "run_designs",
    "submit_designs",
]


@dataclass(frozen=True)
class DesignOutcome:
    """What the engine gave for one spec.

    Attributes
    ----------
    spec
        The bundled spec name.
    status
        ``"ok"``, ``"timeout"`` or ``"error"``.
    message
        Why, when not ok.
    seconds
        Wall time of the engine call (or of the wait).
    data
        ``Design.as_dict()`` when ok.
    plant, law, law_params
        Plant model name, ``{input: sympy expr}`` and law parameters of the closed loop.
    numeric
        :func:`numeric_law` of the closed loop: the law with numbers, gains when linear.
    """

    spec: str
    status: str
    message: str = ""
    seconds: float = 0.0
    data: dict[str, Any] = field(default_factory=dict)
    plant: str = ""
    law: dict[str, Any] = field(default_factory=dict)
    law_params: dict[str, float] = field(default_factory=dict)
    numeric: dict[str, Any] = field(default_factory=dict)

    @property
    def holds(self) -> bool | None:
        """The certificate verdict, or None when there is no design."""
        if self.status != "ok":
            return None
        return bool(self.data.get("certificate", {}).get("holds"))


#: the engine's own holding designs, bundled as specs (``bondpbc design quarter_car_es``)
ENGINE_SPECS: tuple[str, ...] = (
    "quarter_car_es",
    "quarter_car_lmi",
    "quarter_car_table51_es",
    "quarter_car_table51_lmi",
    "coupled_masses_es",
    "coupled_masses_gyrator",
)


def bundled_specs() -> list[str]:
    """Names of the bundled design specs of the thesis (``*thesis*``; not the engine's own,
    :data:`ENGINE_SPECS`, nor the other benchmarks bundled beside them).

    Examples
    --------
    >>> "quarter_car_thesis" in bundled_specs(), "quarter_car_es" in bundled_specs()
    (True, False)
    """
    return sorted(
        i.name
        for i in list_models()
        if i.kind == "design" and "thesis" in i.name and i.name not in ENGINE_SPECS
    )


def holding_specs() -> list[tuple[str, Any]]:
    """The engine's holding designs shown beside the thesis's, as ``(name, DesignSpec)``.

    Loaded from the bundled spec files of :data:`ENGINE_SPECS`: quarter car (both parameter
    sets) energy shaping with ``Quadratic(Kp = 10)`` and LMI synthesis with decay margin 1;
    coupled masses: energy shaping, and the thesis's gyrator ``Jd`` (4.3) with a damping
    ``Rd`` made consistent with it (``alpha = 0.5``).

    Examples
    --------
    >>> [label for label, _ in holding_specs()][:2]
    ['quarter_car_es', 'quarter_car_lmi']
    """
    return [(name, load_spec(name)) for name in ENGINE_SPECS]


def numeric_law(law: Any, plant: Any, law_params: Any) -> dict[str, Any]:
    """The law with every parameter replaced by its value, and its state gains when linear.

    Returns ``{"law": {input: text}, "gains": {input: {state: value}} or None}``; the gains
    are ``d u / d x`` (constant when the law is affine in the states).

    Examples
    --------
    >>> from bondpbc.designs import design, load_spec
    >>> d = design(load_spec("quarter_car_thesis"))
    >>> g = numeric_law(d.closed_loop.law, d.plant, d.closed_loop.params)["gains"]["Vc"]
    >>> round(g["p_s"], 6), round(g["q_t"], 3)
    (0.005, 94.753)
    """
    import sympy as sp

    from bondpbc.expr import as_sympy
    from bondpbc.symbols import sym

    values = {sym(str(k)): float(v) for k, v in {**plant.params, **law_params}.items()}
    states = list(plant.states)
    text: dict[str, str] = {}
    gains: dict[str, dict[str, float]] | None = {}
    for name, expr in law.items():
        e = as_sympy(expr, f"the law for '{name}'").xreplace(values)
        text[str(name)] = str(sp.N(e, 8))
        if gains is None:
            continue
        grad = [sp.diff(e, x) for x in states]
        if all(g.free_symbols == set() and g.is_number for g in grad):
            gains[str(name)] = {str(x): float(g) for x, g in zip(states, grad)}
        else:
            gains = None
    return {"law": text, "gains": gains}


def design_task(source: Any) -> dict[str, Any]:
    """Run the engine on one spec (a bundled name or a ``DesignSpec``): plain data back.

    The value is what :class:`DesignOutcome` holds (``Design.as_dict()``, the numeric law
    and, when it pickles as plain sympy, the law itself); run in a worker process by
    :func:`submit_designs`.

    Examples
    --------
    >>> d = design_task("quarter_car_es")
    >>> d["status"], d["plant"], sorted(d["law"])
    ('ok', 'quarter_car', ['Vc'])
    """
    import pickle

    t0 = time.perf_counter()
    d = design(load_spec(source) if isinstance(source, str) else source)
    law = {str(k): v for k, v in d.closed_loop.law.items()}
    try:  # only plain sympy (no numeric primitives) crosses the process boundary
        pickle.dumps(law)
    except Exception:
        law = {}
    return {
        "status": "ok",
        "numeric_law": numeric_law(d.closed_loop.law, d.plant, d.closed_loop.params),
        "seconds": time.perf_counter() - t0,
        "data": d.as_dict(),
        "plant": d.plant.name,
        "law": law,
        "law_params": {str(k): float(v) for k, v in d.closed_loop.params.items()},
    }


def _items(names: Sequence[str | tuple[str, Any]] | None) -> list[tuple[str, Any]]:
    chosen = bundled_specs() if names is None else names
    return [(n, n) if isinstance(n, str) else (str(n[0]), n[1]) for n in chosen]


def submit_designs(
    pool: TaskPool, names: Sequence[str | tuple[str, Any]] | None = None, timeout: float = 60.0
) -> list[str]:
    """Queue the engine on each spec in ``pool``; the labels back.

    Specs on one plant structure run in one task, one after the other, each under its
    own ``timeout`` (task ``design:["<label>", ...]``, :mod:`bondpbc.report.design_groups`:
    the later ones reuse what sympy cached for the first), at most ``ceil(n / workers)``
    per task; a spec alone is task ``design:<label>``.  Collect with
    :func:`collect_designs`.

    Examples
    --------
    >>> with TaskPool(1) as pool:
    ...     labels = submit_designs(pool, ["quarter_car_es"], timeout=60)
    ...     collect_designs(pool, labels)[0].holds
    True
    """
    items = _items(names)
    specs = preload([source for _, source in items])
    labels = [label for label, _ in items]
    groups = group_specs(labels, specs, max_group_size(len(items), pool.workers))
    # cvxpy (0.5 CPU s an import, three quarters of it scipy.stats, which scipy.signal
    # imports too: a report's parent needs it anyway) imported here once when a task solves
    # LMIs, so that the workers forked after share it: before queueing when such a task
    # starts at once, else while the first tasks run (the later ones start from this
    # process when it next calls the pool: after the import)
    lmi = [
        k
        for k, group in enumerate(groups)
        if any(isinstance(getattr(specs[i], "method", None), LMISynthesis) for i in group)
    ]
    early = bool(lmi) and lmi[0] < pool.workers
    if early:
        _import_cvxpy()
    for group in groups:
        if len(group) == 1:
            label, source = items[group[0]]
            pool.submit(Task(f"design:{label}", design_task, (source,), timeout=timeout))
            continue
        # one worker, one spec after the other, each under its own limit (SIGALRM); the
        # pool's own limit (all of theirs and a second) only stops a worker stuck in C code
        pool.submit(
            Task(
                _group_name([labels[i] for i in group]),
                design_group_task,
                ([items[i][1] for i in group], timeout, design_task),
                timeout=timeout * len(group) + 1.0,
            )
        )
    if lmi and not early:
        _import_cvxpy()
    return labels


def _import_cvxpy() -> None:
    """cvxpy and the C++ back end its first ``Problem.solve`` loads (else once per LMI
    worker)."""
    importlib.import_module("cvxpy")
    importlib.import_module("cvxpy.cvxcore.python.cppbackend")


def _group_name(labels: Sequence[str]) -> str:
    """The task name of a group of specs: ``design:`` and the labels as a JSON list."""
    return "design:" + json.dumps(list(labels))


def _task_of(pool: TaskPool, label: str) -> tuple[str, int | None]:
    """The task that runs ``label``: its own (index None) or a group's, and its index."""
    for name in pool.names:
        if name.startswith("design:["):
            members = json.loads(name[len("design:") :])
            if label in members:
                return name, members.index(label)
    return f"design:{label}", None


def _spec_or_none(source: Any) -> Any:
    """The spec (a name loaded), or None when it does not load (its worker says why)."""
    try:
        return load_spec(source) if isinstance(source, str) else source
    except (BondPBCError, OSError):
        return None


def preload(sources: Sequence[Any]) -> list[Any]:
    """Build here, once, what each design worker would otherwise build for itself; the
    specs back (None for a source that does not load: its worker reports why).

    The workers are forked from this process when they start, so what it holds then is
    theirs at no cost: the unit registry (pint; every model with units parses them, 0.2-0.4
    CPU s per process, measured; :func:`bondpbc.expr.quantity.registry`), the modules the
    engine and sympy's code printer import on first use and each
    plant named by ``sources`` (spec names or ``DesignSpec`` s; ``to_ph`` once per
    model, not once per spec: :func:`bondpbc.designs.engine.plant_of`).  Nothing of a
    design is computed here.

    Examples
    --------
    >>> [s.name for s in preload(["quarter_car_es"])]
    ['quarter_car_es']
    >>> from bondpbc.expr.quantity import registry
    >>> registry.cache_info().currsize
    1
    """
    import sympy.codegen.ast  # noqa: F401  (sympy's code printer imports it on first use)

    import bondpbc.designs.authority
    import bondpbc.designs.jet
    import bondpbc.designs.local
    import bondpbc.designs.numeval  # noqa: F401  (imported by the engine on first use)
    from bondpbc.designs.engine import plant_of
    from bondpbc.expr.quantity import registry

    registry()
    specs = [_spec_or_none(s) for s in sources]
    for name in sorted({s.plant for s in specs if s is not None and isinstance(s.plant, str)}):
        try:
            plant_of(next(s for s in specs if s is not None and s.plant == name))
        except BondPBCError:  # the worker of that spec reports it
            continue
    return specs


def collect_designs(pool: TaskPool, labels: Sequence[str]) -> list[DesignOutcome]:
    """Wait for the designs :func:`submit_designs` queued; one :class:`DesignOutcome` each.

    Examples
    --------
    >>> with TaskPool(1) as pool:
    ...     out = collect_designs(pool, submit_designs(pool, ["no_such_spec"], timeout=30))
    >>> out[0].status, out[0].message.split(":")[0]
    ('error', 'ModelFileError')
    """
    out = []
    for label in labels:
        name, index = _task_of(pool, label)
        got = pool.result(name)
        if index is not None and got.ok:  # one spec of a group: its own outcome
            one = got.value[index]
            got = TaskOutcome(
                got.name,
                "ok" if one["status"] == "ok" else one["status"],
                one if one["status"] == "ok" else None,
                one.get("message", ""),
                float(one["seconds"]),
            )
        if got.status == "timeout":
            out.append(
                DesignOutcome(
                    label,
                    "timeout",
                    f"design engine {got.message}",
                    got.seconds,
                )
            )
            continue
        if not got.ok:
            out.append(DesignOutcome(label, "error", got.message, got.seconds))
            continue
        msg = got.value
        out.append(
            DesignOutcome(
                spec=label,
                status=msg["status"],
                seconds=float(msg["seconds"]),
                data=msg.get("data", {}),
                plant=msg.get("plant", ""),
                numeric=msg.get("numeric_law", {}),
                law=msg.get("law", {}),
                law_params=msg.get("law_params", {}),
            )
        )
    return out


def run_designs(
    names: Sequence[str | tuple[str, Any]] | None = None, timeout: float = 60.0
) -> list[DesignOutcome]:
    """Run the engine on each spec in forked worker processes, at most ``timeout`` s each.

    At most as many specs run at once as there are CPUs (:class:`TaskPool`).

    Parameters
    ----------
    names
        Spec names, or ``(label, DesignSpec)`` pairs (default: :func:`bundled_specs`).
    timeout
        Seconds allowed per spec, counted from its start; a worker still running then is
        terminated (by its handle) and reported as ``"timeout"``.

    Examples
    --------
    >>> out = run_designs(["no_such_spec_anywhere"], timeout=30)
    >>> out[0].status
    'error'
    """
    with TaskPool() as pool:
        return collect_designs(pool, submit_designs(pool, names, timeout))
