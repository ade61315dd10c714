"""Step 2 of :func:`bondpbc.designs.design`: the plant and the desired structure.

The PH plant (and, when known, its bond graph) from the spec, and ``Jd``, ``Rd`` from the
design method, validated (``Jd`` skew, the symmetric part of ``Rd`` not indefinite, finite
entries of reasonable size); the method's own checks and raw result ride along.

Examples
--------
>>> from bondpbc.designs import load_spec
>>> plant, graph = _resolve_plant(load_spec("quarter_car_thesis"))
>>> plant.n
4
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import lru_cache
from typing import Any

import numpy as np
import sympy as sp

from bondpbc.designs import checks as _checks
from bondpbc.designs.energy import scalar
from bondpbc.designs.methods import (
    IDA,
    ControlByInterconnection,
    EnergyShaping,
    IDAEdits,
    LMISynthesis,
    MatrixLike,
    MechanicalIDA,
)
from bondpbc.designs.spec import DesignSpec
from bondpbc.errors import DesignError
from bondpbc.ph.system import PHSystem


def _resolve_plant(spec: DesignSpec) -> tuple[PHSystem, Any]:
    """The PH plant and, when known, its bond graph (feedthrough refused by control by
    interconnection only: see :mod:`bondpbc.designs.feedthrough`)."""
    from bondpbc.designs.feedthrough import refuse_feedthrough

    plant, graph = _resolve_plant_any(spec)
    if isinstance(spec.method, ControlByInterconnection):  # state feedback takes g - P
        refuse_feedthrough(plant, "design", output=True)
    return plant, graph


def _resolve_plant_any(spec: DesignSpec) -> tuple[PHSystem, Any]:
    """The PH plant and, when known, its bond graph."""
    plant = spec.plant
    if isinstance(plant, PHSystem):
        return plant, None
    from bondpbc.bondgraph.graph import BondGraph
    from bondpbc.ph.from_bondgraph import to_ph

    if isinstance(plant, BondGraph):
        return to_ph(plant), plant
    if isinstance(plant, str):
        from bondpbc.bondgraph import load_model
        from bondpbc.bondgraph.library import resolve

        path = resolve(plant)  # an unknown name: the error load_model gives
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError):  # load_model says why
            loaded = load_model(plant)
            return to_ph(loaded), (loaded if isinstance(loaded, BondGraph) else None)
        return _plant_of_file(text, str(path))
    raise DesignError(f"plant must be a PHSystem, a BondGraph or a model name, not {plant!r}")


@lru_cache(maxsize=32)
def _plant_of_file(text: str, path: str) -> tuple[PHSystem, Any]:
    """``to_ph`` of the model file ``path`` whose content is ``text``, and its bond graph:
    derived once per process for each content (the results are immutable), so that
    designs on one plant -- and design workers forked after :func:`plant_of` -- share it."""
    from bondpbc.bondgraph.fileformat import loads_model
    from bondpbc.bondgraph.graph import BondGraph
    from bondpbc.ph.from_bondgraph import to_ph

    loaded = loads_model(text, path=path)
    return to_ph(loaded), (loaded if isinstance(loaded, BondGraph) else None)


def plant_of(spec: DesignSpec) -> tuple[PHSystem, Any]:
    """The spec's PH plant and, when known, its bond graph, as :func:`design` derives them
    (a model name: loaded once per process for each content of its file).

    Examples
    --------
    >>> from bondpbc.designs import load_spec
    >>> a, _ = plant_of(load_spec("quarter_car_es"))
    >>> b, _ = plant_of(load_spec("quarter_car_lmi"))
    >>> a is b, a.n
    (True, 4)
    """
    return _resolve_plant_any(spec)


def _matrix(value: MatrixLike, n: int, what: str, names: Mapping[str, sp.Symbol]) -> sp.Matrix:
    if isinstance(value, sp.MatrixBase):
        mat = sp.Matrix(value)
    else:
        rows = [list(r) for r in value]
        if any(len(r) != len(rows[0]) for r in rows):
            raise DesignError(f"{what}: rows of different lengths {[len(r) for r in rows]}")
        mat = sp.Matrix([[scalar(e, names) for e in r] for r in rows])
    if mat.shape != (n, n):
        raise DesignError(
            f"{what} is {mat.shape[0]}x{mat.shape[1]}, expected {n}x{n} (one row and column "
            "per state, in the plant's state order)"
        )
    for (i, j), e in mat.todok().items():
        if e.has(sp.oo, -sp.oo, sp.zoo, sp.nan) or (e.is_Number and not abs(e) < MAX_ENTRY):
            raise DesignError(
                f"{what}[{i + 1},{j + 1}] = {e} is not a finite number of reasonable size "
                f"(|entry| < {MAX_ENTRY:.0e}); give finite entries (scale the states instead)"
            )
    return mat


#: the largest magnitude of a numeric ``Jd`` / ``Rd`` entry (beyond, products overflow)
MAX_ENTRY = 1e100


def _check_structure(Jd: sp.Matrix, Rd: sp.Matrix, ctx: _checks.Numeric) -> None:
    """DesignError for a user-given Jd that is not skew or an indefinite Rd."""
    skew = (Jd + Jd.T).applyfunc(sp.expand)
    bad = [(i, j) for i in range(Jd.rows) for j in range(i, Jd.cols) if skew[i, j] != 0]
    if bad:
        i, j = bad[0]
        raise DesignError(
            "Jd is not skew-symmetric: "
            + ", ".join(f"Jd[{a + 1},{b + 1}] + Jd[{b + 1},{a + 1}] = {skew[a, b]}" for a, b in bad)
            + f" (first: Jd[{i + 1},{j + 1}] = {Jd[i, j]}, Jd[{j + 1},{i + 1}] = {Jd[j, i]})"
        )
    sym_part = (Rd + Rd.T) / 2
    for pt in ctx.points(sym_part, samples=16):
        eig = np.linalg.eigvalsh(pt)
        scale = max(1.0, float(np.max(np.abs(eig))))
        if eig[0] < -1e-9 * scale:
            vec = np.linalg.eigh(pt)[1][:, 0]
            raise DesignError(
                f"Rd is indefinite: its symmetric part has eigenvalue {eig[0]:.6g} "
                f"(eigenvector {np.round(vec, 4).tolist()}); damping must be >= 0"
            )


def _stated_center(spec: DesignSpec, plant: PHSystem, ctx: _checks.Numeric) -> _checks.Numeric:
    """``ctx`` centred at ``x*`` when the spec states every component of it (a
    state-dependent ``Rd`` need only be >= 0 around ``x*``), else ``ctx`` itself.

    A target or box naming a state the plant does not have is refused here, first: it
    would otherwise leave the checks of ``Rd`` uncentred and fail them for that reason."""
    from bondpbc.designs._equilibrium import _check_names

    _check_names(plant, spec)
    if set(spec.target) != set(plant.state_names):
        return ctx
    return ctx.with_center({x: scalar(spec.target[x.name], ctx.names) for x in plant.states})


def _structure(
    spec: DesignSpec, plant: PHSystem, graph: Any, ctx: _checks.Numeric
) -> tuple[sp.Matrix, sp.Matrix, list[Any], Any]:
    """``Jd``, ``Rd``, method-specific checks and the method's raw result."""
    method = spec.method
    J, R, n = sp.Matrix(plant.J), sp.Matrix(plant.R), plant.n
    if isinstance(method, EnergyShaping):
        return J, R, [], None
    if method.name == "no_pde":  # Hd built algebraically (designs.no_pde, Borja 2024)
        from bondpbc.designs.no_pde import no_pde_structure

        return no_pde_structure(plant, method, ctx)
    if isinstance(method, IDA):
        Jd = _matrix(method.Jd, n, "Jd", ctx.names)
        Rd = _matrix(method.Rd, n, "Rd", ctx.names)
        _check_structure(Jd, Rd, _stated_center(spec, plant, ctx))
        return Jd, Rd, [], None
    if isinstance(method, MechanicalIDA):
        from bondpbc.designs.mechanical import mechanical_structure
        from bondpbc.designs.mechanical_matching import mechanical_plan

        Jd, Rd, extra = mechanical_structure(plant, method, ctx.names, ctx.param_values)
        _check_structure(Jd, Rd, ctx)
        return Jd, Rd, list(extra), mechanical_plan(plant, Jd, extra[0].detail)
    if isinstance(method, IDAEdits):
        if graph is None:
            raise DesignError(
                "IDAEdits needs the plant's bond graph: give the plant as a bundled model "
                "name, a model path or a BondGraph, not a PHSystem"
            )
        from bondpbc.designs.edits import matrices_from_edits

        edited = matrices_from_edits(graph, method.edits, dict(spec.params))
        return sp.Matrix(edited.Jd), sp.Matrix(edited.Rd), [], edited
    if isinstance(method, LMISynthesis):
        from bondpbc.designs.lmi import synthesize
        from bondpbc.designs.local import local_plant

        x_star = {k: float(ctx.value(scalar(v, ctx.names))) for k, v in spec.target.items()}
        lin, local = local_plant(plant, x_star)  # nonlinear plant: its linearisation at x*
        solve = getattr(method, "solve", None)  # LMI-method subclasses (e.g. designs.h2)
        if solve is not None:
            res = solve(lin, x_star)
        else:
            res = synthesize(lin, x_star, method.structure, margin=method.margin)
        extra = [
            _checks.Check(
                "LMI feasible",
                bool(res.feasible),
                f"status {res.status}, min eig Pd = {res.min_eig_Pd:.3g}",
            )
        ]
        extra.extend(getattr(res, "extra_checks", ()))
        if local is not None:
            extra.append(local)
        return sp.Matrix(res.Jd), sp.Matrix(res.Rd), extra, res
    if isinstance(method, ControlByInterconnection):
        from bondpbc.designs.cbi import casimir_checks

        F = [scalar(f, ctx.names) for f in method.F]
        extra = list(casimir_checks(plant, method.controller, F))
        return J, R, extra, F
    raise DesignError(f"unknown design method {method!r}")
