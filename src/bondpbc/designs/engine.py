"""The public verb of the design stage: ``design(spec) -> Design``.

Steps (thesis (2.20)-(2.28); Ortega, van der Schaft, Maschke & Escobar, Automatica 38
(2002)):

1. plant and its control columns ``g``; ``g_perp`` (all ``n - m`` rows) and ``g_plus``;
2. ``Jd``, ``Rd`` from the method (validated: ``Jd`` skew, the symmetric part of ``Rd``
   not indefinite -- a non-symmetric ``Rd`` is kept as given and flagged by the
   certificate), ``Ja = Jd - J``, ``Ra = Rd - R``;
3. ``x*``: the given components, the rest solved from ``g_perp f(x*) = 0``
   (``f = (J - R) dH``); ``u* = -g_plus f(x*)``;
4. ``Ha = Phi(xi(x)) + Hp(x)``: invariants from the homogeneous part (or the user's),
   particular part ``Hp`` for the forcing ``g_perp (Ja - Ra) dH`` (not added when the user
   states invariants: the design is then run exactly as stated);
5. equilibrium assignment: ``lc`` with ``dHd(x*) = 0``;
6. the law ``beta = g_plus ([Ja - Ra] dH + [Jd - Rd] dHa)`` (or the user's), the closed
   loop and its certificate (:mod:`bondpbc.designs.checks`).

Steps 1-2 (plant, ``Jd``, ``Rd``) are in :mod:`bondpbc.designs._structure`, step 3 (``x*``,
``u*``) in :mod:`bondpbc.designs._equilibrium`; their names are re-exported here.

Examples
--------
>>> import sympy as sp
>>> from bondpbc.designs import design, DesignSpec, EnergyShaping, Quadratic
>>> from bondpbc.ph.system import PHSystem
>>> from bondpbc.symbols import sym
>>> p, q, F = sym("p"), sym("q"), sym("F")
>>> plant = PHSystem((p, q), p**2 / 2 + 4 * q**2 / 2, sp.Matrix([[0, -1], [1, 0]]),
...                  sp.zeros(2, 2), sp.Matrix([1, 0]), (F,), name="ms")
>>> d = design(DesignSpec(plant, {"q": 0.5}, EnergyShaping(), Quadratic(Kp=2.0)))
>>> d.xi, d.control_law["F"]
((q,), 3.0 - 2.0*q)
>>> d.certificate.holds
False
>>> [c.name for c in d.certificate.failed()]  # no damping: not asymptotically stable
['closed-loop stability at x*']
"""

from __future__ import annotations

from collections.abc import Mapping

import sympy as sp

from bondpbc.designs import checks as _checks
from bondpbc.designs._equilibrium import _LAW_NAME as _LAW_NAME
from bondpbc.designs._equilibrium import MIN_BOX as MIN_BOX
from bondpbc.designs._equilibrium import _check_box as _check_box
from bondpbc.designs._equilibrium import _check_names as _check_names
from bondpbc.designs._equilibrium import _linear_in as _linear_in
from bondpbc.designs._equilibrium import _numeric_roots as _numeric_roots
from bondpbc.designs._equilibrium import _one_solution as _one_solution
from bondpbc.designs._equilibrium import _target
from bondpbc.designs._structure import MAX_ENTRY as MAX_ENTRY
from bondpbc.designs._structure import _check_structure as _check_structure
from bondpbc.designs._structure import _matrix as _matrix
from bondpbc.designs._structure import _resolve_plant, _structure
from bondpbc.designs._structure import _resolve_plant_any as _resolve_plant_any
from bondpbc.designs._structure import plant_of as plant_of
from bondpbc.designs.annihilator import control_columns, left_annihilator, left_inverse
from bondpbc.designs.energy import added_energy, invariant_names, scalar
from bondpbc.designs.feedthrough import feedthrough_checks, state_plant, with_port_feedthrough
from bondpbc.designs.invariants import FirstIntegrals, first_integrals, replace_integrals
from bondpbc.designs.matching import gradient
from bondpbc.designs.methods import (
    ControlByInterconnection,
    LMISynthesis,
    MechanicalIDA,
)
from bondpbc.designs.pde import solve_matching
from bondpbc.designs.result import Design
from bondpbc.designs.sources import source_drift
from bondpbc.designs.spec import DesignSpec
from bondpbc.errors import DesignError
from bondpbc.ph.closed_loop import ClosedLoop
from bondpbc.ph.system import PHSystem
from bondpbc.symbols import sym


def design(spec: DesignSpec) -> Design:
    """Design an IDA-PBC controller and certify it.

    Parameters
    ----------
    spec
        The design request (:class:`~bondpbc.designs.spec.DesignSpec`).

    Returns
    -------
    Design
        Always returned when the request is well-formed; ``design.certificate.holds`` says
        whether the design is verified, and each failing check is named.

    Raises
    ------
    DesignError
        Bad input: ``Jd`` not skew, ``Rd`` indefinite, wrong dimensions, an ``x*`` no
        constant control holds, no invariant / incompatible matching rows (derived
        designs), unknown junctions or broken causality (from the edits module).

    Examples
    --------
    >>> from bondpbc.designs import design, load_spec
    >>> d = design(load_spec("quarter_car_thesis"))
    >>> d.certificate.holds
    False
    """
    plant, graph = _resolve_plant(spec)
    full, plant = plant, state_plant(plant)  # feedthrough: design on x' (input g - P)
    ctx = _checks.Numeric.for_design(plant, spec)
    states = plant.states
    g = control_columns(plant)
    g_perp, g_plus = left_annihilator(g), left_inverse(g)
    Jd, Rd, extra, raw = _structure(spec, plant, graph, ctx)
    J, R = sp.Matrix(plant.J), sp.Matrix(plant.R)
    Ja, Ra = Jd - J, Rd - R
    x_star, u_star = _target(plant, spec, g_perp, g_plus, ctx)
    ctx = ctx.with_center(x_star)
    dH = gradient(plant.H, states)
    K = g_perp * (Jd - Rd)
    src = source_drift(plant)  # held constant sources (zero without them)
    forcing = g_perp * ((Ja - Ra) * dH - src)
    fi = FirstIntegrals((), ())
    Hp: sp.Expr = sp.Integer(0)
    route = "invariants stated" if spec.invariants is not None else "no forcing"
    if isinstance(spec.method, LMISynthesis):
        dx = sp.Matrix([x - x_star[x] for x in states])
        Hd_lmi = sp.expand((dx.T * sp.Matrix(raw.Pd) * dx)[0] / 2)
        Ha, xi = Hd_lmi - plant.H, ()
        lc_values: dict[str, sp.Expr] = {}
    else:
        if isinstance(spec.method, ControlByInterconnection):
            xi = tuple(raw)
        if isinstance(spec.method, ControlByInterconnection):
            ctrl = spec.method.controller
            Ha, lc_values = ctrl.H.subs(dict(zip(ctrl.states, xi, strict=True))), {}
        elif spec.method.name == "no_pde":  # designs.no_pde: no PDE is solved
            fi, Hp, route = raw.energy(ctx, x_star)
            xi = fi.invariants
        elif getattr(spec, "Hd", None) is not None:  # stated Hd: no PDE, matching checked
            xi, Hp = (), scalar(spec.Hd, ctx.names) - plant.H
            route = "Hd stated: no matching PDE solved (the matching rows are the check)"
        elif spec.invariants is not None:
            xi = tuple(scalar(v, ctx.names) for v in spec.invariants)
        elif isinstance(spec.method, MechanicalIDA) and raw is not None:
            fi, Hp, route, more = raw.matching(ctx, spec.energy, x_star)  # mechanical_matching
            xi, extra = fi.invariants, [*extra, *more]
        else:
            fi = first_integrals(K, states, ctx.param_values, ctx.box)
            xi = fi.invariants
            msol = solve_matching(K, forcing, states, ctx.param_values, ctx.box, base=x_star)
            Hp, route = msol.Hp, msol.route
        ctx = ctx.with_map(fi.numeric_map())
        if not isinstance(spec.method, ControlByInterconnection):
            Ha, lc_values = added_energy(spec.energy, plant.states, xi, Hp, x_star, dH, ctx)
    Hd = plant.H + Ha
    dHa = gradient(Ha, states)
    v = (Ja - Ra) * dH + (Jd - Rd) * dHa  # built once: the law's and the rows' vector
    w = v - src
    derived = (g_plus * w).applyfunc(lambda e: _checks.tidy(e, states))
    if g.free_symbols & set(states):  # state-dependent g: one row of g u = w, not g_plus
        from bondpbc.designs.scaled_rows import compact, pivot_law

        at = {**ctx.param_values, **x_star}
        derived = pivot_law(g, w, at, states) or derived.applyfunc(compact)
    controls = [plant.inputs[i] for i in plant.indices("control")]
    law = {u.name: derived[k] for k, u in enumerate(controls)}
    if isinstance(spec.method, LMISynthesis):
        # the synthesised static gain, u = u* + K (x - x*), numeric like Pd
        dx = sp.Matrix([x - x_star[x] for x in states])
        gain = sp.Matrix(raw.K) * dx
        law = {u.name: sp.expand(ctx.numeric(u_star[k]) + gain[k]) for k, u in enumerate(controls)}
    if isinstance(spec.method, ControlByInterconnection):
        law = _cbi_law(spec.method, plant, xi, controls)
    if spec.law is not None:
        law = _user_law(spec, plant, xi, x_star, u_star, controls, ctx)
    name = spec.name or f"{plant.name}_{spec.method.name}"
    dist = plant.indices("disturbance")
    g_d = (
        sp.Matrix.hstack(*[sp.Matrix(plant.g[:, i]) for i in dist])
        if dist
        else sp.zeros(plant.n, 0)
    )
    all_params = dict(plant.params)
    all_params.update(spec.params)
    target = PHSystem(
        states,
        Hd,
        Jd,
        Rd,
        g_d,
        tuple(plant.inputs[i] for i in dist),
        all_params,
        f"{name} target",
        tuple("disturbance" for _ in dist),
    )
    target = with_port_feedthrough(target, full)  # the ports' direct terms, if any
    nmap = fi.numeric_map()
    sim_law = {k: replace_integrals(v, nmap) for k, v in law.items()}
    x_eq = {x.name: float(ctx.value(v)) for x, v in x_star.items()}  # the loop knows x*
    loop = ClosedLoop(
        full, sim_law, params=dict(spec.params), name=name, target=target, equilibrium=x_eq
    )
    mrows = _checks.rows(g_perp, Ja, Ra, Jd, Rd, dH, dHa, states, w=v)
    if plant.indices("source"):  # the held sources' term of every row
        mrows = [_checks.tidy(r - e, states) for r, e in zip(mrows, g_perp * src, strict=True)]
    if isinstance(spec.method, LMISynthesis):  # numeric design: numeric rows
        mrows = [sp.expand(ctx.numeric(r)) for r in mrows]
    cert = _checks.certificate(
        plant=plant,
        ctx=ctx,
        g_perp=g_perp,
        Jd=Jd,
        Rd=Rd,
        Ja=Ja,
        Ra=Ra,
        K=K,
        xi=xi,
        Ha=Ha,
        Hd=Hd,
        law=law,
        x_star=x_star,
        primitives=fi.primitives,
        extra=[*extra, *feedthrough_checks(full, Rd, ctx)],  # P != 0: [[R, P], [P^T, S]]
        mrows=mrows,
    )
    result = Design(
        name=name,
        method=spec.method.name,
        spec=spec,
        plant=full,
        Jd=Jd,
        Rd=Rd,
        Ja=Ja,
        Ra=Ra,
        g_perp=g_perp,
        g_plus=g_plus,
        matching_rows=tuple(mrows),
        xi=xi,
        xi_how=fi.how,
        primitives=fi.primitives,
        Ha=Ha,
        Hd=Hd,
        equilibrium={x.name: ctx.value(v) for x, v in x_star.items()},
        x_star={x.name: v for x, v in x_star.items()},
        u_star={u.name: u_star[k] for k, u in enumerate(controls)},
        lc=lc_values,
        control_law=law,
        closed_loop=loop,
        certificate=cert,
        raw=raw,
        matching_route=route,
    )
    if getattr(spec, "actuator_bounds", None):  # certified region under saturation
        from bondpbc.designs.saturation import with_saturation_entry

        result = with_saturation_entry(result)
    if getattr(spec, "integral", None) is not None:  # integral action on the passive output
        from bondpbc.designs.integral import add_integral_action

        result = add_integral_action(result, spec.integral)
    return result


def _user_law(
    spec: DesignSpec,
    plant: PHSystem,
    xi: tuple[sp.Expr, ...],
    x_star: Mapping[sp.Symbol, sp.Expr],
    u_star: sp.Matrix,
    controls: list[sp.Symbol],
    ctx: _checks.Numeric,
) -> dict[str, sp.Expr]:
    assert spec.law is not None
    names = dict(ctx.names)
    inv = invariant_names(len(xi)) if xi else ()
    subs: dict[sp.Symbol, sp.Expr] = {}
    for nm, x in zip(inv, xi, strict=True):
        names[nm], names[nm + "_star"] = sym(nm), sym(nm + "_star")
        subs[sym(nm)] = x
        subs[sym(nm + "_star")] = ctx.exactish(x.subs(dict(x_star)))
    for x, v in x_star.items():
        names[x.name + "_star"] = sym(x.name + "_star")
        subs[sym(x.name + "_star")] = v
    for k, u in enumerate(controls):
        names[u.name + "_star"] = sym(u.name + "_star")
        subs[sym(u.name + "_star")] = u_star[k]
    missing = {u.name for u in controls} - set(spec.law)
    extra = set(spec.law) - {u.name for u in controls}
    if missing or extra:
        raise DesignError(
            f"the stated law must give every control input {[u.name for u in controls]}"
            + (f"; missing {sorted(missing)}" if missing else "")
            + (f"; not control inputs: {sorted(extra)}" if extra else "")
        )
    return {k: scalar(v, names).subs(subs) for k, v in spec.law.items()}


def _cbi_law(
    method: ControlByInterconnection,
    plant: PHSystem,
    F: tuple[sp.Expr, ...],
    controls: list[sp.Symbol],
) -> dict[str, sp.Expr]:
    """``u = -gc^T dHc(xi)`` at ``xi = F(x)`` (negative feedback, thesis (2.8))."""
    ctrl: PHSystem = method.controller
    on = dict(zip(ctrl.states, F, strict=True))
    yc = (ctrl.g.T * ctrl.grad_H()).subs(on)
    return {u.name: sp.expand(-yc[k]) for k, u in enumerate(controls)}
