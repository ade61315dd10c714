"""Step 3 of :func:`bondpbc.designs.design`: the equilibrium ``x*`` and ``u*``.

The given target components, the rest solved from ``g_perp f(x*) = 0`` (``f = (J - R) dH``;
symbolically where sympy can, else a numeric root search in the box), refused when several
solutions exist or no constant control holds the target; ``u* = -g_plus f(x*)``. Also the
checks of the spec's names and box against the plant.

Examples
--------
>>> import sympy as sp
>>> from bondpbc.symbols import sym
>>> q = sym("q")
>>> _linear_in(2 * q + 1, [q]), _linear_in(q**2, [q])
(True, False)
"""

from __future__ import annotations

import re
from collections.abc import Mapping

import numpy as np
import sympy as sp

from bondpbc.designs import budget as _budget
from bondpbc.designs import checks as _checks
from bondpbc.designs.energy import scalar
from bondpbc.designs.sources import input_values
from bondpbc.designs.spec import DesignSpec
from bondpbc.errors import DesignError
from bondpbc.expr import as_sympy
from bondpbc.ph.system import PHSystem


def _linear_in(e: sp.Expr, unknowns: list[sp.Symbol]) -> bool:
    try:
        return bool(sp.Poly(e, *unknowns).total_degree() <= 1)
    except sp.PolynomialError:
        return False


def _target(
    plant: PHSystem, spec: DesignSpec, g_perp: sp.Matrix, g_plus: sp.Matrix, ctx: _checks.Numeric
) -> tuple[dict[sp.Symbol, sp.Expr], sp.Matrix]:
    """``x*`` (symbolic in parameters where possible) and ``u*``."""
    _check_names(plant, spec)
    x_star: dict[sp.Symbol, sp.Expr] = {}
    for x in plant.states:
        if x.name in spec.target:
            v = spec.target[x.name]
            x_star[x] = sp.Rational(str(v)) if isinstance(v, float) else scalar(v, ctx.names)
            in_states = sorted(s.name for s in x_star[x].free_symbols & set(plant.states))
            if in_states or not ctx.is_real(x_star[x]):
                raise DesignError(
                    f"design.target.{x.name} = {v!r} is not a real number of the parameters"
                    + (f" (it uses the states {in_states})" if in_states else "")
                    + "; give a number or an expression of parameters only"
                )
    free = [x for x in plant.states if x not in x_star]
    f = plant.rhs().subs(input_values(plant))  # sources held, other inputs 0
    cond = (g_perp * f).subs(x_star)
    fixed = [(i, e) for i, e in enumerate(cond) if not (e.free_symbols & set(free))]
    scale = max(1.0, ctx.scale(f.subs(x_star))) if not free else 1.0
    fixed_values = [(i, ctx.value(e)) for i, e in fixed]  # each evaluated once
    bad_fixed = [(i, v) for i, v in fixed_values if abs(v) > 1e-9 * scale]
    if bad_fixed:
        raise DesignError(
            "no constant control holds the target "
            + str({k: v for k, v in spec.target.items()})
            + ": g_perp f(x*) != 0 in "
            + ", ".join(f"row {i + 1} (residual {v:.6g})" for i, v in bad_fixed)
            + "; pick x* on the plant's equilibrium set or give fewer components"
        )
    if free:
        eqs = [e for e in cond if e != 0]
        sol: list[dict[sp.Symbol, sp.Expr]] = []
        # non-rational pieces free of the unknowns are frozen as atoms: solve stays rational
        back = _checks.freeze(sp.Add(*[sp.Dummy() * e for e in eqs]))[1]
        fset = set(free)
        if any(v.free_symbols & fset for v in back.values()):
            frozen_eqs, back = eqs, {}
        else:
            rev = {v: k for k, v in back.items()}
            frozen_eqs = [e.xreplace(rev) for e in eqs]
        try:
            if not eqs:
                sol = [{}]
            elif all(_linear_in(e, free) for e in frozen_eqs):
                lin = sp.linsolve(frozen_eqs, free)
                sol = [dict(zip(free, t, strict=True)) for t in lin]
            else:
                sol = _budget.solve("target x*: solve g_perp f(x*) = 0", frozen_eqs, free)
            sol = [{k: v.xreplace(back) for k, v in s.items()} for s in sol]
        except (NotImplementedError, _budget.BudgetExceeded):
            sol = []
        if not sol:
            num = [ctx.value(e, partial=True) for e in eqs]
            try:
                sol = _budget.solve("target x*: solve g_perp f(x*) = 0 (numeric)", num, free)
            except (NotImplementedError, _budget.BudgetExceeded):
                sol = []
        # a family of equilibria: its free components (parameters of the family) are 0
        zero_free = {y: 0 for y in free}
        sol = [
            {x: as_sympy(s.get(x, x), "an equilibrium").subs(zero_free) for x in free} for s in sol
        ]
        sol = [s for s in sol if all(ctx.is_real(v) for v in s.values())]
        if not sol:
            sol = _numeric_roots(eqs, free, x_star, spec, ctx)
        chosen = _one_solution(sol, free, ctx)
        for x in free:
            x_star[x] = chosen.get(x, sp.Integer(0))
    residual = (g_perp * f).subs(x_star)
    worst = [(i, ctx.value(e)) for i, e in enumerate(residual)]
    fs = f.subs(x_star)  # f(x*): its scale once (it was evaluated again for every row)
    lim = 1e-9 * max(1.0, ctx.scale(fs)) if worst else 0.0
    bad = [(i, v) for i, v in worst if abs(v) > lim]
    if bad:
        raise DesignError(
            "no constant control holds x* = "
            + str({k.name: ctx.value(v) for k, v in x_star.items()})
            + ": g_perp f(x*) != 0 in "
            + ", ".join(f"row {i + 1} (residual {v:.6g})" for i, v in bad)
            + "; pick x* on the plant's equilibrium set or give fewer components"
        )
    _check_box(plant, spec, {x: ctx.value(v) for x, v in x_star.items()})
    u_star = -g_plus.subs(x_star) * fs  # g may depend on x (then cancel)
    u_star = u_star.applyfunc(sp.cancel if g_plus.free_symbols & set(free) else sp.expand)
    return x_star, u_star


_LAW_NAME = re.compile(r"^(xi\d*|xi\d*_star|lc\d*)$")
#: smallest accepted box half-width, relative to max(1, |x*_i|)
MIN_BOX = 1e-6


def _check_names(plant: PHSystem, spec: DesignSpec) -> None:
    """Refuse design names that would silently change the design's meaning: design
    parameters that are plant names, names the law namespace defines (``<state>_star``,
    ``<input>_star``, ``xi``, ``lc``), and target or box entries for unknown states."""
    plant_names = {*plant.state_names, *plant.input_names, *plant.params}
    for k, v in spec.params.items():
        if k in plant.params:
            raise DesignError(
                f"design.params.{k} = {v:g} has the name of a parameter of '{plant.name}' "
                f"({k} = {plant.params[k]:g}): it would replace the plant's value in the "
                "closed loop only; rename the design parameter, or change the plant "
                "parameter in the model (or with PHSystem.with_params)"
            )
        if k in plant_names:
            raise DesignError(
                f"design.params.{k} has the name of a state or input of '{plant.name}'; rename it"
            )
    star = {f"{n}_star": n for n in (*plant.state_names, *plant.input_names)}
    for name in sorted(plant_names | set(spec.params)):
        if name in star:
            raise DesignError(
                f"'{name}' in '{plant.name}' or design.params collides with the law name "
                f"'{name}' (the target value of '{star[name]}'); rename it"
            )
        if _LAW_NAME.match(name):
            raise DesignError(
                f"'{name}' in '{plant.name}' or design.params collides with the names the "
                "design defines (xi, xi1.., xi_star, lc, lc1..); rename it"
            )
    unknown = set(spec.target) - set(plant.state_names)
    if unknown:
        raise DesignError(
            f"target names {sorted(unknown)} are not states of '{plant.name}' "
            f"(states: {list(plant.state_names)})"
        )
    unknown = set(spec.box) - set(plant.state_names)
    if unknown:
        raise DesignError(
            f"design.box names {sorted(unknown)}, which are not states of '{plant.name}' "
            f"(states: {list(plant.state_names)})"
        )


def _check_box(plant: PHSystem, spec: DesignSpec, x_star: Mapping[sp.Symbol, float]) -> None:
    """A box must contain a neighbourhood of ``x*`` scaled to the states: half-widths of
    at least ``MIN_BOX * max(1, |x*_i|)`` (else the sampled checks pass vacuously)."""
    for x in plant.states:
        if x.name not in spec.box:
            continue
        h, c = spec.box[x.name], float(x_star.get(x, 0.0))
        floor = MIN_BOX * max(1.0, abs(c))
        if h < floor:
            raise DesignError(
                f"design.box.{x.name} = {h:g} is too small around {x.name}* = {c:g}: the "
                f"sampled checks would pass vacuously; give a half-width of at least "
                f"{floor:g} (the default is max(1, |{x.name}*|))"
            )


def _numeric_roots(
    eqs: list[sp.Expr],
    free: list[sp.Symbol],
    x_star: Mapping[sp.Symbol, sp.Expr],
    spec: DesignSpec,
    ctx: _checks.Numeric,
) -> list[dict[sp.Symbol, sp.Expr]]:
    """When ``sympy`` finds no solution of ``g_perp f(x*) = 0``: a numeric root search
    (``scipy.optimize.least_squares`` from a grid of starts in the box); every distinct
    root found, or a DesignError that says the symbolic solve failed and none was found."""
    from scipy.optimize import least_squares

    given = {x: ctx.value(v) for x, v in x_star.items()}
    num = [ctx.numeric(e).xreplace({x: sp.Float(v) for x, v in given.items()}) for e in eqs]
    f = sp.lambdify(free, num, "numpy")
    half = np.array([spec.box.get(x.name, 1.0) for x in free], dtype=float)

    def res(z: np.ndarray) -> np.ndarray:
        return np.array(f(*z), dtype=float).ravel()

    grid = np.linspace(-1.0, 1.0, 5)
    starts = np.array(np.meshgrid(*[grid] * len(free))).reshape(len(free), -1).T * half
    roots: list[np.ndarray] = []
    with np.errstate(all="ignore"):
        for z0 in starts[:243]:
            try:
                r = least_squares(res, z0, xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=200)
            except (ValueError, ArithmeticError, TypeError):
                continue
            if not np.all(np.isfinite(r.x)) or np.max(np.abs(r.fun), initial=0.0) > 1e-10:
                continue
            if np.any(np.abs(r.x) > 10 * half):
                continue
            if not any(np.allclose(r.x, q, rtol=1e-6, atol=1e-9 * max(1.0, *half)) for q in roots):
                roots.append(r.x)
    names = [x.name for x in free]
    if not roots:
        raise DesignError(
            f"no equilibrium with constant control found for the target {dict(spec.target)}:"
            f" g_perp f(x*) = 0 was not solved symbolically (no real solution found) for {names},"
            " and a numeric root "
            "search (least squares from 5 starts per state in the box) found no root; give "
            "these components in [design.target] or widen [design.box]"
        )
    return [{x: sp.Float(v) for x, v in zip(free, q, strict=True)} for q in roots]


def _one_solution(
    sol: list[dict[sp.Symbol, sp.Expr]], free: list[sp.Symbol], ctx: _checks.Numeric
) -> dict[sp.Symbol, sp.Expr]:
    """The one solution for the unstated target components; several distinct ones are
    listed and refused (the user picks one in [design.target])."""
    distinct: list[dict[sp.Symbol, sp.Expr]] = []
    seen: list[list[float]] = []
    for s in sol:
        key = [float(ctx.value(s.get(x, 0))) for x in free]
        if not any(np.allclose(key, k, rtol=1e-9, atol=1e-12) for k in seen):
            seen.append(key)
            distinct.append(s)
    if len(distinct) > 1:
        listed = "; ".join(
            ", ".join(f"{x.name} = {v:.10g}" for x, v in zip(free, k, strict=True)) for k in seen
        )
        raise DesignError(
            f"the target components {[x.name for x in free]} are not given and "
            f"g_perp f(x*) = 0 has {len(distinct)} solutions: {listed}; pick one in "
            f"[design.target] (e.g. {free[0].name} = {seen[0][0]:.10g})"
        )
    return distinct[0]
