"""The report's computed sections: quarter car, holding designs, traction, LuGre numbers,
the independent cross-check, units and plausibility (plain data for ``report.json``).

Used by :func:`bondpbc.report.reproduce.reproduce`; every figure is computed from the
run's simulations and designs.

Examples
--------
>>> sorted(LIMITS.__dict__)[:2]
['actuator_power', 'actuator_stroke']
"""

from __future__ import annotations

from typing import Any

import numpy as np

from bondpbc.cases import suspension, traction
from bondpbc.ph.closed_loop import ClosedLoop
from bondpbc.report import runs
from bondpbc.report.claims import pi_breakaway
from bondpbc.report.designs import DesignOutcome
from bondpbc.report.tables import verdict
from bondpbc.sim.plausibility import (
    Limits,
    Plausibility,
    check_plausibility,
    compare_modes,
    modes,
)

__all__ = [
    "LIMITS",
    "SETS",
    "cross_check",
    "design_rows",
    "holding_quarter_car",
    "lugre_numbers",
    "plausibility",
    "quarter_car",
    "traction_entries",
    "units_check",
]

SETS = tuple(suspension.PARAMETER_SETS)
#: the stated actuator limits of the plausibility checks
LIMITS = Limits()


def quarter_car(bumps: dict[tuple[str, str, int], runs.BumpRun]) -> dict[str, Any]:
    """The quarter-car section's figures from the bump runs, per parameter set."""
    out: dict[str, Any] = {}
    for s in SETS:
        ps = suspension.PARAMETER_SETS[s]
        entry: dict[str, Any] = {
            "parameters": {
                **dict(suspension.plant(s).params),
                "alpha": ps.alpha,
                "Kp": ps.Kp,
                "h": ps.h,
                "d": ps.d,
            },
            "source": ps.source,
        }
        for v in runs.SPEEDS:
            pas, ctl = bumps[s, "passive", v], bumps[s, "thesis", v]
            red = 100.0 * (1.0 - ctl.peak_velocity / pas.peak_velocity)
            claimed = runs.CLAIMED_REDUCTION[v]
            entry[f"v{v}"] = {
                "peak_passive": pas.peak_velocity,
                "peak_controlled": ctl.peak_velocity,
                "reduction_percent": red,
                "claimed_reduction_percent": claimed,
                "verdict": verdict(red, claimed),
                "peak_tyre_force_passive": pas.peak_tyre_force,
                "peak_tyre_force_controlled": ctl.peak_tyre_force,
                "peak_actuator_velocity": ctl.peak_actuator,
            }
        out[s] = entry
    return out


def holding_quarter_car(outcomes: list[DesignOutcome], qc: dict[str, Any]) -> dict[str, Any]:
    """Simulate every holding quarter-car design on the same bumps."""
    by_model = {suspension.PARAMETER_SETS[s].model: s for s in SETS}
    out: dict[str, Any] = {}
    for o in outcomes:
        if not o.holds or o.plant not in by_model or not o.law:
            continue
        s = by_model[o.plant]
        loop = ClosedLoop(suspension.plant(s), o.law, o.law_params, name=o.spec)
        entry = {}
        for v in runs.SPEEDS:
            r = runs.run_bump(loop, s, o.spec, v)
            passive = qc[s][f"v{v}"]["peak_passive"]
            entry[f"v{v}"] = {
                "peak_controlled": r.peak_velocity,
                "peak_passive": passive,
                "reduction_percent": 100.0 * (1.0 - r.peak_velocity / passive),
                "peak_tyre_force": r.peak_tyre_force,
            }
        out[o.spec] = {"set": s, **entry}
    return out


def design_rows(outcomes: list[DesignOutcome], engine: set[str]) -> list[dict[str, Any]]:
    """One table row per design outcome: certificate verdicts, route and timings."""
    rows = []
    for o in outcomes:
        cert = o.data.get("certificate", {})
        rows.append(
            {
                "spec": o.spec,
                "kind": "engine" if o.spec in engine else "thesis",
                "status": o.status,
                "message": o.message,
                "seconds": o.seconds,
                "method": o.data.get("method"),
                "plant": o.data.get("plant", o.plant),
                "holds": o.holds,
                "failed": [c["name"] for c in cert.get("checks", []) if not c["holds"]],
                "checks": cert.get("checks", []),
                "control_law": o.data.get("control_law", {}),
                "numeric_law": o.numeric,
                "design_params": o.law_params,
                "Hd": o.data.get("Hd"),
                "Jd": o.data.get("Jd"),
                "Rd": o.data.get("Rd"),
            }
        )
    return rows


def traction_entries(tr: dict[str, runs.TractionRun]) -> dict[str, Any]:
    """The traction section's figures per run, beside the friction-limit torque."""
    lim = traction.friction_limit_torque(traction.vehicle_params())
    out: dict[str, Any] = {}
    for k, r in tr.items():
        out[k] = {
            "target_relative_velocity": r.target,
            "final_relative_velocity": r.final,
            "settling_time": r.settling,
            "within_2_percent": abs(r.final - r.target) <= 0.02 * abs(r.target),
            "t_end": float(r.result.t[-1]) if len(r.result.t) else 0.0,
            **dict(r.details),
            **pi_breakaway(r.result.t, r.v_r, r.torque, lim),
        }
    return out


def lugre_numbers() -> dict[str, Any]:
    """The LuGre section's numbers computed from the vehicle parameters."""
    p = traction.vehicle_params()
    mr = traction.relative_mass(p)
    es = traction.energy_shaping_tuning()
    G = traction.primitive(es.p_r_star, p)
    f_quad = es.p_r_star**2 / (2 * mr**2 * p["mu_s"])
    return {
        "m_r": mr,
        "Fn": p["Fn"],
        "h_max": p["theta"] * p["mu_s"],
        "h_min": p["theta"] * p["mu_c"],
        "thesis_upper_bound_of_h": p["mu_s"] - p["mu_c"],
        "p_r_star": es.p_r_star,
        "exact_integral_G": G,
        "bound_quadratic_term": f_quad,
        "bound_over_exact": f_quad / G,
        "small_p_exact_form": "p_r^2 / (2 m_r Fn theta mu_s)",
    }


def cross_check(bumps: dict[tuple[str, str, int], runs.BumpRun]) -> dict[str, Any]:
    """Appendix v = 2 controlled peak re-computed by an independent integrator (scipy's
    DOP853, rtol 1e-11; the peak of its dense output refined by a bounded scalar search)
    on the closed loop's linear vector field, against the exact-solution peak."""
    from scipy.integrate import solve_ivp
    from scipy.optimize import minimize_scalar

    from bondpbc.sim import HalfSineBump
    from bondpbc.sim.compile import model_of

    ref = bumps["appendix", "thesis", 2]
    loop = suspension.thesis_loop("appendix")
    ps = suspension.PARAMETER_SETS["appendix"]
    bump = HalfSineBump(height=ps.h, length=ps.d, speed=2.0)
    mdl = model_of(loop)
    A, B, c = mdl.linear_matrices(mdl.param_vector())[:3]
    t_bump = ps.d / 2.0

    start, duration, b0 = bump.start, bump.duration, B[:, 0]  # read once, not per call

    def f(t: float, x: np.ndarray) -> np.ndarray:
        tt = t - start
        if tt < 0.0 or tt > duration:  # off the bump vin = 0 (bump.value's own test):
            return A @ x + c  # the same numbers without its numpy call (95 % of the calls)
        return A @ x + b0 * float(bump.value(t)) + c

    x0 = np.zeros(A.shape[0])
    first = solve_ivp(
        f, (0.0, t_bump), x0, method="DOP853", rtol=1e-11, atol=1e-13, dense_output=True
    )
    second = solve_ivp(
        f,
        (t_bump, runs.T_END),
        first.y[:, -1],
        method="DOP853",
        rtol=1e-11,
        atol=1e-13,
        dense_output=True,
    )
    i = loop.plant.state_names.index("p_s")
    t1 = np.linspace(0.0, t_bump, 1001)
    t2 = np.linspace(t_bump, runs.T_END, 20001)
    tt = np.concatenate([t1, t2])
    p_s = np.concatenate([first.sol(t1)[i], second.sol(t2)[i]])
    k = int(np.argmax(np.abs(p_s)))
    sol = first.sol if tt[k] <= t_bump else second.sol
    lo, hi = tt[max(k - 1, 0)], tt[min(k + 1, len(tt) - 1)]
    lo, hi = (max(lo, 0.0), min(hi, t_bump)) if tt[k] <= t_bump else (max(lo, t_bump), hi)
    best = minimize_scalar(
        lambda t: -abs(float(sol(t)[i])),
        bounds=(lo, hi),
        method="bounded",
        options={"xatol": 1e-12},
    )
    other = max(float(-best.fun), float(np.abs(p_s[k]))) / loop.plant.params["M"]
    return {
        "exact_peak": ref.peak_velocity,
        "independent_peak": other,
        "relative_difference": abs(other - ref.peak_velocity) / ref.peak_velocity,
    }


def units_check(outcomes: list[DesignOutcome]) -> list[str]:
    """Dimensional check (pint) of the quarter-car thesis laws, design parameters taken
    dimensionless (their units are not stated in the thesis)."""
    from bondpbc.errors import ParameterError
    from bondpbc.report.units import QUARTER_CAR_UNITS, check_law

    out = []
    for o in outcomes:
        if not o.law or "thesis" not in o.spec or not o.spec.startswith("quarter_car"):
            continue
        for u, e in o.law.items():
            try:
                got = check_law(u, e, QUARTER_CAR_UNITS)
                out.append(f"{o.spec}: the law for {u} is consistent ([{got}])")
            except ParameterError as exc:
                out.append(f"{o.spec}: {exc}")
    return out


def plausibility(
    loops: dict[str, dict[str, ClosedLoop]], bumps: dict[tuple[str, str, int], runs.BumpRun]
) -> tuple[dict[str, Any], list[str]]:
    """Plausibility of every bump run, modes of every controller beside the free plant's.

    The free plant's modes are computed once per parameter set (``check_plausibility``
    with ``plant=`` would recompute them per controller; the pairs are the same
    ``compare_modes`` of the same modes).
    """
    out: dict[str, Any] = {}
    summary: list[str] = []
    for s, by_name in loops.items():
        passive = by_name["passive"]
        free = modes(passive)
        entry: dict[str, Any] = {}
        for name, loop in by_name.items():
            own = free if loop is passive else modes(loop)
            pairs = Plausibility((), compare_modes(free, own, LIMITS)).as_dict()["modes"]
            rs: dict[str, Any] = {}
            for v in runs.SPEEDS:
                res = bumps[s, name, v].result
                chk = check_plausibility(res, loop, LIMITS)
                d = chk.as_dict()
                rs[f"v{v}"] = {"flags": d["flags"]}
                for f in chk.problems():
                    summary.append(f"{s}, {name}, v = {v} m/s: {f.name}: {f.detail}.")
            entry[name] = {"runs": rs, "modes": pairs}
            for m in pairs:
                if m["flagged"]:
                    summary.append(
                        f"{s}, {name}: the mode at {m['plant_frequency_hz']:.3g} Hz has damping "
                        f"ratio {m['plant_damping_ratio']:.3g} in the free plant and "
                        f"{m['loop_damping_ratio']:.3g} in closed loop "
                        f"({m['loop_frequency_hz']:.3g} Hz): the law removes its damping."
                    )
        out[s] = entry
    return out, summary
