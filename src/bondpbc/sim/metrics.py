"""Ride and traction metrics from a :class:`~bondpbc.sim.result.SimResult`.

Examples
--------
>>> import math
>>> import sympy as sp
>>> from bondpbc.symbols import sym
>>> from bondpbc.ph.system import PHSystem
>>> from bondpbc.sim import HalfSineBump, simulate
>>> from bondpbc.sim.metrics import suspension_metrics
>>> names = ("p_s", "p_us", "q_s", "q_t")
>>> p_s, p_us, q_s, q_t = (sym(n) for n in names)
>>> M, m, k, kt, b = (sym(n) for n in ("M", "m", "k", "kt", "b"))
>>> H = p_s**2 / (2*M) + p_us**2 / (2*m) + k*q_s**2 / 2 + kt*q_t**2 / 2
>>> J = sp.Matrix([[0, 0, 1, 0], [0, 0, -1, 1], [-1, 1, 0, 0], [0, -1, 0, 0]])
>>> R = sp.Matrix([[b, -b, 0, 0], [-b, b, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0]])
>>> g = sp.Matrix([[0, 0], [0, 0], [-1, 0], [0, 1]])
>>> car = PHSystem((p_s, p_us, q_s, q_t), H, J, R, g, (sym("Vc"), sym("vin")),
...                {"M": 320, "m": 40, "k": 37899.0, "kt": 189495.0, "b": 738.7})
>>> res = simulate(car, (0, 10), inputs={"vin": HalfSineBump(0.05, 1, 2), "Vc": 0.0})
>>> sm = suspension_metrics(res, car)
>>> round(sm.peak_velocity, 3), round(sm.tyre_load_fraction_rms, 4)
(0.682, 0.1295)
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from bondpbc.errors import SimulationError
from bondpbc.ph.closed_loop import ClosedLoop
from bondpbc.ph.system import PHSystem
from bondpbc.sim.compile import model_of
from bondpbc.sim.iso2631 import weighted_rms
from bondpbc.sim.result import SimResult

__all__ = [
    "SuspensionMetrics",
    "TractionMetrics",
    "suspension_metrics",
    "suspension_metrics_batch",
    "traction_metrics",
    "wk_cascade",
]

GRAVITY = 9.81


def _rms(t: np.ndarray, v: np.ndarray) -> float:
    if len(t) < 2:
        return float(abs(v[0])) if len(v) else 0.0
    return float(np.sqrt(np.trapezoid(v**2, t) / (t[-1] - t[0])))


def _params(system: PHSystem | ClosedLoop, params: dict[str, float] | None) -> dict[str, float]:
    out = dict(system.all_params if isinstance(system, ClosedLoop) else system.params)
    out.update(params or {})
    return out


@dataclass(frozen=True)
class SuspensionMetrics:
    """Ride comfort, road holding and actuator effort of a quarter-car run.

    Attributes
    ----------
    peak_velocity, rms_velocity
        Sprung-mass velocity ``p_s / M`` [m/s] (peak of the continuous trajectory).
    peak_acceleration, rms_acceleration
        Sprung-mass acceleration ``(dp_s/dt) / M`` from the vector field [m/s^2].
    wk_rms_acceleration
        ISO 2631-1 Wk-weighted RMS acceleration ``a_w`` [m/s^2].
    rms_travel, peak_travel
        Suspension deflection ``q_s`` [m].
    rms_tyre_load, peak_tyre_load
        Dynamic tyre force ``kt q_t`` [N].
    tyre_load_fraction_rms, tyre_load_fraction_peak
        The same over the static load ``(M + m) g``.
    rms_control, peak_control
        The actuator input (``Vc``), in its units.
    rms_actuator_power, peak_actuator_power
        Power through the actuator port ``u y`` [W] (0 for a passive run).

    Examples
    --------
    >>> sorted(SuspensionMetrics.__dataclass_fields__)[:3]
    ['peak_acceleration', 'peak_actuator_power', 'peak_control']
    """

    peak_velocity: float
    rms_velocity: float
    peak_acceleration: float
    rms_acceleration: float
    wk_rms_acceleration: float
    rms_travel: float
    peak_travel: float
    rms_tyre_load: float
    peak_tyre_load: float
    tyre_load_fraction_rms: float
    tyre_load_fraction_peak: float
    rms_control: float
    peak_control: float
    rms_actuator_power: float
    peak_actuator_power: float

    def as_dict(self) -> dict[str, float]:
        """The metrics as a plain dict (for JSON)."""
        return asdict(self)


def suspension_metrics(
    result: SimResult,
    system: PHSystem | ClosedLoop,
    *,
    control: str = "Vc",
    params: dict[str, float] | None = None,
) -> SuspensionMetrics:
    """Metrics of a quarter-car run (states ``p_s, p_us, q_s, q_t``; params ``M, m, kt``).

    Parameters
    ----------
    result
        The simulation of ``system``.
    system
        The plant or closed loop simulated (for the vector field and parameters).
    control
        Name of the actuator input.
    params
        The ``params=`` overrides the run used, if any.

    Examples
    --------
    See the module docstring (a passive bump run: peak velocity 0.682 m/s).

    >>> callable(suspension_metrics)
    True
    """
    need = {"p_s", "q_s", "q_t"}
    if not need <= set(result.state_names):
        raise SimulationError(f"suspension metrics need states {sorted(need)}")
    P = _params(system, params)
    M, m, kt = P["M"], P["m"], P["kt"]
    t = result.t
    v = result.state("p_s") / M
    mdl = model_of(system)
    pv = mdl.param_vector(params)
    f = mdl.plant_rhs(result.x, result.u, pv)
    acc = f[:, result.state_names.index("p_s")] / M
    q_s = result.state("q_s")
    tyre = kt * result.state("q_t")
    static = (M + m) * GRAVITY
    if control in result.input_names:
        uc = result.input(control)
        power = uc * result.y[:, result.input_names.index(control)]
    else:
        uc = np.zeros_like(t)
        power = np.zeros_like(t)
    return SuspensionMetrics(
        peak_velocity=result.peak("p_s") / M,
        rms_velocity=_rms(t, v),
        peak_acceleration=result.peak(acc),
        rms_acceleration=_rms(t, acc),
        wk_rms_acceleration=weighted_rms(t, acc) if len(t) > 2 else 0.0,
        rms_travel=_rms(t, q_s),
        peak_travel=result.peak("q_s"),
        rms_tyre_load=_rms(t, tyre),
        peak_tyre_load=result.peak("q_t") * kt,
        tyre_load_fraction_rms=_rms(t, tyre) / static,
        tyre_load_fraction_peak=result.peak("q_t") * kt / static,
        rms_control=_rms(t, uc),
        peak_control=result.peak(control) if control in result.input_names else 0.0,
        rms_actuator_power=_rms(t, power),
        peak_actuator_power=float(np.abs(power).max()) if len(power) else 0.0,
    )


@functools.lru_cache(maxsize=1)
def wk_cascade() -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """A well-scaled state space ``(Af, Bf, Cf, Df)`` of ISO 2631-1 Wk (8 states).

    The cascade of the four second-order factors of
    :func:`bondpbc.sim.iso2631.wk_sections`, each in controllable form with its second
    state scaled by ``sqrt(a2)`` (entries of the order of the section's corner frequency),
    instead of the badly conditioned eighth-order companion form.  Read-only (cached).

    Examples
    --------
    >>> from bondpbc.sim.iso2631 import wk_magnitude
    >>> Af, Bf, Cf, Df = wk_cascade()
    >>> s = 2j * np.pi * 6.3
    >>> g = Cf @ np.linalg.solve(s * np.eye(8) - Af, Bf) + Df
    >>> bool(abs(abs(g) - wk_magnitude(np.array([6.3]))[0]) < 1e-12)
    True
    """
    from bondpbc.sim.iso2631 import wk_sections

    A = np.zeros((0, 0))
    B = np.zeros(0)
    C = np.zeros(0)
    D = 1.0
    for num, den in wk_sections():
        b = np.concatenate([np.zeros(3 - len(num)), num]) / den[0]
        a1, a2 = den[1] / den[0], den[2] / den[0]
        w = float(np.sqrt(a2))
        As = np.array([[-a1, -w], [w, 0.0]])
        Bs = np.array([1.0, 0.0])
        Cs = np.array([b[1] - b[0] * a1, (b[2] - b[0] * a2) / w])
        n = len(B)
        # this section's input is the previous output C x + D u
        A = np.block([[A, np.zeros((n, 2))], [np.outer(Bs, C), As]])
        B = np.concatenate([B, Bs * D])
        C = np.concatenate([b[0] * C, Cs])
        D = float(b[0] * D)
    for arr in (A, B, C):
        arr.flags.writeable = False
    return A, B, C, D


def _with_wk(lp: Any, acc: str, name: str) -> Any:
    """``lp`` with the Wk filter of its output ``acc`` as extra states and output ``name``."""
    from bondpbc.sim.batch_loop import LinearLoop

    Af, Bf, Cf, Df = wk_cascade()
    i = lp.output_names.index(acc)
    ca, da, ya = lp.C[i], lp.D[i], float(lp.y0[i])
    n, nf = lp.n, len(Bf)
    A = np.block([[lp.A, np.zeros((n, nf))], [np.outer(Bf, ca), Af]])
    E = np.vstack([lp.E, np.outer(Bf, da)])
    C = np.vstack([np.hstack([lp.C, np.zeros((lp.k, nf))]), np.concatenate([Df * ca, Cf])[None, :]])
    D = np.vstack([lp.D, Df * da[None, :]])
    return LinearLoop(
        A=A,
        E=E,
        C=C,
        D=D,
        output_names=(*lp.output_names, name),
        state_names=(*lp.state_names, *(f"wk{j}" for j in range(nf))),
        disturbance_names=lp.disturbance_names,
        c=np.concatenate([lp.c, Bf * ya]),
        y0=np.concatenate([lp.y0, [Df * ya]]),
        x0=np.concatenate([lp.x0, np.zeros(nf)]),
        name=lp.name,
    )


def suspension_metrics_batch(
    loops: Sequence[ClosedLoop],
    scenarios: Sequence[Any],
    t_end: float,
    dt: float,
    *,
    control: str = "Vc",
) -> tuple[tuple[SuspensionMetrics, ...], ...]:
    """:class:`SuspensionMetrics` of every linear quarter-car loop on every scenario.

    One exact batch run per loop (the method of :func:`bondpbc.sim.batch.simulate_batch`
    on the exact solver's compiled code, ``bondpbc.sim._exact_batch``; output grid
    ``dt`` on ``[0, t_end]``) with the ISO 2631-1 Wk filter (:func:`wk_cascade`) as extra
    states of the loop, driven by the body acceleration: the weighted acceleration is
    exact at every output time, where :func:`suspension_metrics` filters the *sampled*
    acceleration with a first-order hold (exact only for a piecewise-linear signal; on
    an ISO 8608 road, whose velocity steps every profile sample, that hold is 0.1-0.3 %
    low at 400 samples/s, measured against a 20x finer grid in tests/test_iso_batch.py).
    Peaks (velocity, acceleration, travel, tyre load, control) are those of the
    continuous exact trajectory, RMS values the trapezoid over the output grid as in
    :func:`suspension_metrics`, the actuator power ``u y`` its samples.

    Parameters
    ----------
    loops
        Affine closed loops of a quarter car (states ``p_s, q_s, q_t``, params
        ``M, m, kt``).
    scenarios
        Signals of the one disturbance, or mappings disturbance name -> Signal (as
        :func:`bondpbc.sim.batch.simulate_batch`).
    t_end, dt
        Runs cover ``[0, t_end]`` with outputs every ``dt``.
    control
        Name of the actuator input.

    Returns
    -------
    tuple of tuple of SuspensionMetrics
        ``[loop][scenario]``.

    Raises
    ------
    SimulationError
        A loop that is not affine, or without the quarter car's states.

    Examples
    --------
    >>> from bondpbc.cases import suspension
    >>> from bondpbc.sim import HalfSineBump
    >>> loop = suspension.passive_loop("appendix")
    >>> (m,), = suspension_metrics_batch([loop], [HalfSineBump(0.05, 1.0, 2.0)], 10.0, 0.005)
    >>> round(m.peak_velocity, 3)
    0.682
    """
    from bondpbc.sim._exact_batch import exact_outputs
    from bondpbc.sim.batch_loop import LinearLoop
    from bondpbc.symbols import sym

    t_end, dt = float(t_end), float(dt)
    if not (math.isfinite(t_end) and t_end > 0 and math.isfinite(dt) and 0 < dt <= t_end):
        raise SimulationError(
            f"t_end = {t_end}, dt = {dt}: give a positive end time and a step no longer"
        )
    t = np.linspace(0.0, t_end, round(t_end / dt) + 1)
    out = []
    for loop in loops:
        need = {"p_s", "q_s", "q_t"}
        have = {s.name for s in loop.plant.states}
        if not need <= have:
            raise SimulationError(
                f"closed loop '{loop.name}': suspension metrics need states {sorted(need)}, "
                f"it has {sorted(have)}"
            )
        P = _params(loop, None)
        M, m, kt = P["M"], P["m"], P["kt"]
        outputs: dict[str, Any] = {"v": sym("p_s") / sym("M"), "q_s": "q_s", "q_t": "q_t"}
        names = [u.name for u in loop.plant.inputs]
        has_control = control in names
        if has_control:
            outputs["y_control"] = loop.plant.output()[names.index(control)]
        lp = LinearLoop.from_closed_loop(loop, outputs, rates={"a": sym("p_s") / sym("M")})
        if has_control and control not in lp.output_names:
            raise SimulationError(
                f"closed loop '{loop.name}': '{control}' is not one of its controls "
                f"{[u for u in lp.output_names if u not in outputs]}; give control="
            )
        lpw = _with_wk(lp, "a", "a_w")
        col = {nm: i for i, nm in enumerate(lpw.output_names)}
        peaks = ["v", "a", "q_s", "q_t", *([control] if has_control else [])]
        scs = [
            dict(sc) if isinstance(sc, Mapping) else dict.fromkeys(lpw.disturbance_names, sc)
            for sc in scenarios
        ]
        Ys, pks = exact_outputs(lpw, scs, t, [col[p] for p in peaks])
        static = (M + m) * GRAVITY
        row = []
        for Y, pkv in zip(Ys, pks, strict=True):
            pk = dict(zip(peaks, pkv, strict=True))
            acc, q_s, tyre = Y[:, col["a"]], Y[:, col["q_s"]], kt * Y[:, col["q_t"]]
            if has_control:
                uc = Y[:, col[control]]
                power = uc * Y[:, col["y_control"]]
            else:
                uc = power = np.zeros_like(t)
            row.append(
                SuspensionMetrics(
                    peak_velocity=float(pk["v"]),
                    rms_velocity=_rms(t, Y[:, col["v"]]),
                    peak_acceleration=float(pk["a"]),
                    rms_acceleration=_rms(t, acc),
                    wk_rms_acceleration=_rms(t, Y[:, col["a_w"]]),
                    rms_travel=_rms(t, q_s),
                    peak_travel=float(pk["q_s"]),
                    rms_tyre_load=_rms(t, tyre),
                    peak_tyre_load=float(pk["q_t"]) * kt,
                    tyre_load_fraction_rms=_rms(t, tyre) / static,
                    tyre_load_fraction_peak=float(pk["q_t"]) * kt / static,
                    rms_control=_rms(t, uc),
                    peak_control=float(pk[control]) if has_control else 0.0,
                    rms_actuator_power=_rms(t, power),
                    peak_actuator_power=float(np.abs(power).max()),
                )
            )
        out.append(tuple(row))
    return tuple(out)


@dataclass(frozen=True)
class TractionMetrics:
    """Slip-velocity tracking of a traction run.

    Attributes
    ----------
    target_relative_velocity, final_relative_velocity
        Target and last value of ``v_r = r p_w / Iw - p_v / m`` [m/s].
    final_error, rms_error
        ``v_r - target`` at the end, and its RMS over the run.
    settling_time
        First time after which ``|v_r - target| <= band |target|`` holds to the end
        (``inf`` if never).
    band
        The settling band (fraction of the target).
    peak_torque, rms_torque
        The drive torque ``tau``.
    peak_friction_force
        Peak of ``k0 z = sigma0 Fn z`` [N].

    Examples
    --------
    >>> TractionMetrics(0.5, 0.5, 0.0, 0.01, 1.2, 0.02, 1600.0, 1550.0, 5100.0).settling_time
    1.2
    """

    target_relative_velocity: float
    final_relative_velocity: float
    final_error: float
    rms_error: float
    settling_time: float
    band: float
    peak_torque: float
    rms_torque: float
    peak_friction_force: float

    def as_dict(self) -> dict[str, float]:
        """The metrics as a plain dict (for JSON)."""
        return asdict(self)


def traction_metrics(
    result: SimResult,
    system: PHSystem | ClosedLoop,
    target: float,
    *,
    band: float = 0.02,
    torque: str = "tau",
    params: dict[str, Any] | None = None,
) -> TractionMetrics:
    """Metrics of a LuGre wheel run (states ``p_v, p_w, z``; params ``m, Iw, r, sigma0, Fn``).

    Examples
    --------
    >>> from bondpbc.sim.result import SimResult, SimStatus
    >>> t = np.linspace(0, 5, 501)
    >>> x = np.column_stack([np.zeros(501), (1 - np.exp(-t)) / 0.3, np.zeros(501)])
    >>> class _Sys:  # a stand-in with the parameters the metric reads
    ...     params = {"m": 350.0, "Iw": 1.0, "r": 0.3, "sigma0": 100.0, "Fn": 3433.5}
    >>> r = SimResult(t, x, np.zeros((501, 1)), ("p_v", "p_w", "z"), ("tau",),
    ...               SimStatus(True))
    >>> tm = traction_metrics(r, _Sys(), target=1.0)   # type: ignore[arg-type]
    >>> round(tm.settling_time, 2)    # exp(-t) < 0.02 from t = ln 50 = 3.912 (next sample)
    3.92
    """
    P = dict(getattr(system, "all_params", None) or system.params)
    P.update({k: v for k, v in (params or {}).items() if isinstance(v, (int, float))})
    t = result.t
    v_r = P["r"] * result.state("p_w") / P["Iw"] - result.state("p_v") / P["m"]
    err = v_r - target
    tol = band * abs(target) if target != 0 else band
    outside = np.flatnonzero(np.abs(err) > tol)
    if len(outside) == 0:
        settle = float(t[0])
    elif outside[-1] == len(t) - 1:
        settle = float("inf")
    else:
        settle = float(t[outside[-1] + 1])
    tau = result.input(torque) if torque in result.input_names else np.zeros_like(t)
    F = P["sigma0"] * P["Fn"] * result.state("z")
    return TractionMetrics(
        target_relative_velocity=float(target),
        final_relative_velocity=float(v_r[-1]),
        final_error=float(err[-1]),
        rms_error=_rms(t, err),
        settling_time=settle,
        band=band,
        peak_torque=float(np.abs(tau).max()),
        rms_torque=_rms(t, tau),
        peak_friction_force=float(np.abs(F).max()),
    )
