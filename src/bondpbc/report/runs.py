"""The simulations behind the report: thesis bumps, baselines, traction (plain results).

Each ``*_runs`` function returns immutable records holding the numbers the report
prints and the :class:`~bondpbc.sim.SimResult` objects the figures draw.  Nothing here is
tuned: every parameter comes from :mod:`bondpbc.cases` (thesis values or documented
choices made before simulating).

Examples
--------
>>> CLAIMED_REDUCTION[2], CLAIMED_REDUCTION[10]
(95.28, 88.58)
>>> settling_time(np.array([0.0, 1.0, 2.0, 3.0]), np.array([0.0, 1.1, 0.99, 1.0]), 1.0)
2.0
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bondpbc.cases import suspension, traction
from bondpbc.ph.closed_loop import ClosedLoop
from bondpbc.sim import HalfSineBump, Rosenbrock, SimResult, simulate, traction_metrics

__all__ = [
    "CLAIMED_REDUCTION",
    "SPEEDS",
    "BumpRun",
    "TractionRun",
    "bump_input",
    "bump_runs",
    "settling_time",
    "traction_runs",
]

#: thesis section 5.2.1: peak sprung-mass velocity reduction [%] per speed [m/s]
CLAIMED_REDUCTION: Mapping[int, float] = {2: 95.28, 10: 88.58}
SPEEDS = (2, 10)
T_END = 10.0  # s, appendix A.1 tspan
N_OUT = 2001  # output samples over [0, 10] s (peaks are refined between them anyway)
TRACTION_T_END = 3.0
TRACTION_N_OUT = 3001


@dataclass(frozen=True)
class BumpRun:
    """One controller on one half-sine bump (5.11) for one parameter set.

    Attributes
    ----------
    set_key, controller, speed
        Parameter-set key, controller key, vehicle speed [m/s].
    result
        The simulation.
    peak_velocity
        Refined continuous peak of ``|p_s / M|`` [m/s] (``SimResult.peak``).
    peak_tyre_force
        Refined peak of ``|kt q_t|`` [N].
    peak_actuator
        Refined peak of ``|Vc|`` [m/s].
    """

    set_key: str
    controller: str
    speed: float
    result: SimResult
    peak_velocity: float
    peak_tyre_force: float
    peak_actuator: float


def bump_input(which: str, speed: float) -> HalfSineBump:
    """The set's half-sine bump (5.11) crossed at ``speed`` [m/s] (the road input ``vin``).

    Examples
    --------
    >>> b = bump_input("appendix", 10)
    >>> b.speed
    10.0
    """
    ps = suspension.PARAMETER_SETS[which]
    return HalfSineBump(height=ps.h, length=ps.d, speed=float(speed))


def run_bump(loop: ClosedLoop, which: str, controller: str, speed: float) -> BumpRun:
    """Simulate ``loop`` over ``[0, 10]`` s on the set's bump at ``speed``, zero initial state.

    Examples
    --------
    >>> r = run_bump(suspension.passive_loop("appendix"), "appendix", "passive", 2)
    >>> round(r.peak_velocity, 6)
    0.682228
    """
    te = np.linspace(0.0, T_END, N_OUT)
    res = simulate(loop, (0.0, T_END), inputs={"vin": bump_input(which, speed)}, t_eval=te)
    pv = loop.plant.params
    return BumpRun(
        set_key=which,
        controller=controller,
        speed=float(speed),
        result=res,
        peak_velocity=res.peak("p_s") / pv["M"],
        peak_tyre_force=res.peak("q_t") * pv["kt"],
        peak_actuator=res.peak("Vc"),
    )


def bump_runs(
    loops: Mapping[str, Mapping[str, ClosedLoop]] | None = None,
) -> dict[tuple[str, str, int], BumpRun]:
    """Every controller of every set on both thesis bumps, keyed ``(set, controller, speed)``.

    Parameters
    ----------
    loops
        ``set -> controller -> ClosedLoop``; default :func:`bondpbc.cases.suspension.baselines`
        for both parameter sets.

    Examples
    --------
    >>> runs = bump_runs({"appendix": {"thesis": suspension.thesis_loop("appendix")}})
    >>> round(runs["appendix", "thesis", 10].peak_velocity, 6)
    0.163171
    """
    if loops is None:
        loops = {k: suspension.baselines(k) for k in suspension.PARAMETER_SETS}
    out: dict[tuple[str, str, int], BumpRun] = {}
    for which, by_name in loops.items():
        for name, loop in by_name.items():
            for v in SPEEDS:
                out[which, name, v] = run_bump(loop, which, name, v)
    return out


def settling_time(t: np.ndarray, y: np.ndarray, target: float, band: float = 0.02) -> float | None:
    """First time after which ``|y - target| <= band |target|`` holds to the end; else None.

    Examples
    --------
    >>> settling_time(np.arange(3.0), np.array([0.0, 2.0, 5.0]), 1.0) is None
    True
    """
    tol = band * abs(target)
    outside = np.flatnonzero(np.abs(np.asarray(y) - target) > tol)
    if outside.size == 0:
        return float(t[0])
    last = int(outside[-1])
    if last == len(t) - 1:
        return None
    return float(t[last + 1])


@dataclass(frozen=True)
class TractionRun:
    """One slip controller on the full LuGre wheel model, from rest.

    Attributes
    ----------
    controller
        ``"energy_shaping"``, ``"open_loop"`` or ``"pi"``.
    result
        The simulation (states include the controller's integrator, if any).
    target, final, settling
        Target relative velocity, ``v_r`` at the end, 2 % settling time (None: never).
    v_r, torque, friction
        ``r p_w / Iw - p_v / m`` [m/s], ``tau`` [N m], ``k0 z`` [N] along ``result.t``.
    details
        Controller numbers for the report (gains, equilibrium, integrator drift, ...).
    """

    controller: str
    result: SimResult
    target: float
    final: float
    settling: float | None
    v_r: np.ndarray
    torque: np.ndarray
    friction: np.ndarray
    details: Mapping[str, Any] = field(default_factory=dict)


def _traction(name: str, loop: ClosedLoop, target: float, details: dict[str, Any]) -> TractionRun:
    te = np.linspace(0.0, TRACTION_T_END, TRACTION_N_OUT)
    res = simulate(loop, (0.0, TRACTION_T_END), t_eval=te, solver=Rosenbrock(rtol=1e-8, atol=1e-10))
    p = loop.plant.params
    v_r = p["r"] * res.state("p_w") / p["Iw"] - res.state("p_v") / p["m"]
    fric = p["sigma0"] * p["Fn"] * res.state("z")
    tau = res.input("tau")
    info = dict(details)
    info["status"] = res.status.reason
    info["peak_torque"] = float(np.max(np.abs(tau))) if len(tau) else float("nan")
    info["final_vehicle_speed"] = float(res.state("p_v")[-1] / p["m"]) if len(tau) else 0.0
    info["metrics"] = traction_metrics(res, loop, target).as_dict()
    if "w_zeta" in res.state_names and len(tau):
        g_exact = traction.primitive(traction.relative_mass(p) * float(v_r[-1]), p)
        info["zeta_integrator_drift"] = float(res.state("w_zeta")[-1] - g_exact)
    return TractionRun(
        controller=name,
        result=res,
        target=float(target),
        final=float(v_r[-1]) if len(v_r) else float("nan"),
        settling=settling_time(res.t, v_r, target) if res.status.success else None,
        v_r=v_r,
        torque=tau,
        friction=fric,
        details=info,
    )


def traction_runs(v_r_star: float = traction.V_R_STAR) -> dict[str, TractionRun]:
    """Energy shaping, open-loop torque, PI and PI with feedforward on the full model,
    ``t`` in ``[0, 3]`` s.

    Examples
    --------
    >>> runs = traction_runs()  # doctest: +SKIP
    >>> abs(runs["energy_shaping"].final - 0.5) < 0.01  # doctest: +SKIP
    True
    """
    es = traction.energy_shaping_tuning(v_r_star)
    pi = traction.pi_tuning(v_r_star)
    tau_ol = traction.open_loop()
    lim = traction.friction_limit_torque(traction.vehicle_params())
    return {
        "energy_shaping": _traction(
            "energy_shaping",
            traction.energy_shaping_loop(es),
            v_r_star,
            {
                "a": es.a,
                "a_min": es.a_min,
                "b": es.b,
                "z_star": es.z_star,
                "zeta_star": es.zeta_star,
                "u_star": es.u_star,
                "rule": f"a = 4 a_min = {es.a:.6g} (a fixed margin over the least a making x* "
                "a strict minimum of Hd), b = -k0 z*, zeta* = z* + G(p_r*) at v_r* "
                "(energy_shaping_tuning)",
            },
        ),
        "open_loop": _traction(
            "open_loop",
            tau_ol,
            v_r_star,
            {
                "tau": tau_ol.params["tau_ol"],
                "friction_limit_torque": lim,
                "rule": "constant torque 1.1 x the friction-limit torque "
                "theta mu_s Fn Iw / (m_r r) (open_loop: shows wheel spin)",
            },
        ),
        "pi": _traction(
            "pi",
            traction.pi_loop(pi),
            v_r_star,
            {
                "kp": pi.kp,
                "ki": pi.ki,
                "omega": pi.omega,
                "unstable_pole": pi.unstable_pole,
                "rule": f"pole placement on the quasi-static slip loop, double pole at "
                f"-{pi.omega:g} rad/s: (r/Iw) kp = 2 omega + lambda_u, (r/Iw) ki = omega^2, "
                "no feedforward (pi_tuning)",
            },
        ),
        **_pi_feedforward(v_r_star),
    }


def _pi_feedforward(v_r_star: float) -> dict[str, TractionRun]:
    """The fair PI baseline: the same gains plus the equilibrium torque as feedforward
    (:func:`bondpbc.cases.traction_robust.pi_ff_loop`, tuned for the nominal target)."""
    from bondpbc.cases.traction_robust import pi_ff_loop

    loop = pi_ff_loop()
    if abs(loop.params["v_r_star"] - v_r_star) > 1e-12:
        return {}  # its feedforward is the nominal target's equilibrium torque
    info: dict[str, Any] = {k: float(v) for k, v in loop.params.items()}
    info["rule"] = "PI gains of pi_tuning, tau_ff = u* of energy_shaping_tuning (nominal)"
    return {"pi_feedforward": _traction("pi_feedforward", loop, v_r_star, info)}


def reduced_law_run(
    name: str, law: Mapping[str, Any], params: Mapping[str, float], p_r_star: float
) -> TractionRun:
    """A law ``tau(p_r, z)`` designed on ``lugre_reduced`` run on the full wheel model.

    ``p_r`` is replaced by ``m_r (r p_w / Iw - p_v / m)``; the target is ``p_r* / m_r``.
    Used for the engine's ``lugre_thesis_bound`` design (the thesis's bound (5.7) as the
    invariant), which has a closed-form law.

    Examples
    --------
    >>> from bondpbc.symbols import sym
    >>> r = reduced_law_run("const", {"tau": sym("z") * 0 + 500.0}, {}, 1.0)  # doctest: +SKIP
    """
    from bondpbc.expr import as_sympy
    from bondpbc.symbols import sym

    s = {n: sym(n) for n in ("p_v", "p_w", "m", "Iw", "r")}
    mr = 1 / (1 / s["m"] + s["r"] ** 2 / s["Iw"])
    pr = mr * (s["r"] * s["p_w"] / s["Iw"] - s["p_v"] / s["m"])
    full = {k: as_sympy(v, f"the law for '{k}'").subs(sym("p_r"), pr) for k, v in law.items()}
    loop = ClosedLoop(traction.wheel_plant(), full, dict(params), name=name)
    target = p_r_star / traction.relative_mass(traction.vehicle_params())
    return _traction(name, loop, target, {"law_from": "design engine, " + name, **dict(params)})
