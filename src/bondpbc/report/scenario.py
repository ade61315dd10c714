"""``bondpbc simulate``: a model or a design spec, inputs from short text, and the outputs.

Input text (one per ``--input NAME=SIGNAL``):

* ``bump:H,D,V`` -- half-sine bump (5.11) of height ``H`` [m], length ``D`` [m] at ``V`` [m/s]
  (road *velocity* input, as ``vin`` of the quarter car);
* ``step:A@T`` -- step of amplitude ``A`` at time ``T`` (``step:A`` at 0);
* ``iso:CLASS,V[,LENGTH[,SEED]]`` -- ISO 8608 road of class A..H at ``V`` [m/s];
* ``const:A`` or a bare number -- a constant;
* anything else -- an expression of ``t`` read by :func:`bondpbc.expr.parse`
  (``0.1*sin(2*pi*t)``).

Numbers in these forms are read with :func:`float` only (no expression evaluation).

Examples
--------
>>> parse_signal("vin", "bump:0.05,1,10")
HalfSineBump(height=0.05, length=1.0, speed=10.0, start=0.0)
>>> parse_signal("F", "step:2@0.5")
Step(amplitude=2.0, time=0.5)
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from bondpbc.errors import ParameterError, SimulationError
from bondpbc.sim import SimResult
from bondpbc.sim.inputs import Constant, ExpressionSignal, HalfSineBump, Signal, Step

__all__ = [
    "Scenario",
    "load_system",
    "parse_limits",
    "parse_numbers",
    "parse_pairs",
    "parse_signal",
    "result_csv",
    "result_json",
]


def _num(name: str, text: str, what: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise ParameterError(f"input {name}: {what} must be a number, got {text!r}") from None
    if not math.isfinite(v):
        raise ParameterError(f"input {name}: {what} must be finite, got {text!r}")
    return v


def parse_signal(name: str, text: str) -> Signal:
    """One input signal from its short text form (see the module docstring).

    Raises
    ------
    ParameterError
        A malformed form, naming the input; ExpressionError for a bad expression.

    Examples
    --------
    >>> parse_signal("u", "3").value(1.0)
    3.0
    >>> round(float(parse_signal("u", "sin(t)").value(0.5)), 6)
    0.479426
    >>> parse_signal("vin", "bump:0.05,1")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    bondpbc.errors.ParameterError: input vin: 'bump:H,D,V' needs 3 numbers (height, ...
    """
    t = text.strip()
    kind, _, rest = t.partition(":")
    kind = kind.strip().lower()
    if kind == "bump" and rest:
        parts = [p.strip() for p in rest.split(",")]
        if len(parts) != 3:
            raise ParameterError(
                f"input {name}: 'bump:H,D,V' needs 3 numbers (height, length, speed), got {rest!r}"
            )
        h, d, v = (_num(name, p, w) for p, w in zip(parts, ("height", "length", "speed")))
        return HalfSineBump(height=h, length=d, speed=v)
    if kind == "step" and rest:
        amp, _, at = rest.partition("@")
        return Step(_num(name, amp, "amplitude"), _num(name, at, "time") if at else 0.0)
    if kind == "iso" and rest:
        from bondpbc.sim.roads import ISO8608Road

        parts = [p.strip() for p in rest.split(",")]
        if len(parts) < 2:
            raise ParameterError(f"input {name}: 'iso:CLASS,V[,LENGTH[,SEED]]', got {rest!r}")
        speed = _num(name, parts[1], "speed")
        length = _num(name, parts[2], "length") if len(parts) > 2 else 100.0
        seed = int(_num(name, parts[3], "seed")) if len(parts) > 3 else 0
        return ISO8608Road(road_class=parts[0].upper(), speed=speed, length=length, seed=seed)
    if kind == "const" and rest:
        return Constant(_num(name, rest, "value"))
    try:
        return Constant(float(t))
    except ValueError:
        return ExpressionSignal(t)


def parse_pairs(items: Sequence[str], what: str) -> dict[str, str]:
    """``["a=1", "b=x"]`` -> ``{"a": "1", "b": "x"}``; a malformed item names itself.

    Examples
    --------
    >>> parse_pairs(["vin=bump:0.05,1,2"], "--input")
    {'vin': 'bump:0.05,1,2'}
    >>> parse_pairs(["vin=1", "vin=2"], "--input")
    Traceback (most recent call last):
    ...
    bondpbc.errors.ParameterError: --input vin is given twice ('1' and '2'); give it once
    """
    out: dict[str, str] = {}
    for it in items:
        k, eq, v = it.partition("=")
        if not eq or not k.strip():
            raise ParameterError(f"{what} {it!r}: write NAME=VALUE")
        if k.strip() in out:  # the later one would silently win
            raise ParameterError(
                f"{what} {k.strip()} is given twice ({out[k.strip()]!r} and {v.strip()!r}); "
                "give it once"
            )
        out[k.strip()] = v.strip()
    return out


def parse_numbers(items: Sequence[str], what: str) -> dict[str, float]:
    """``["q=0.1"]`` -> ``{"q": 0.1}`` (plain numbers only).

    Examples
    --------
    >>> parse_numbers(["p_s=0.5"], "--x0")
    {'p_s': 0.5}
    """
    return {k: _num(k, v, f"{what} value") for k, v in parse_pairs(items, what).items()}


def parse_limits(items: Sequence[str]) -> dict[str, tuple[float, float]]:
    """``["Vc=-1,1"]`` -> ``{"Vc": (-1.0, 1.0)}``; ``LO < HI`` is required.

    Examples
    --------
    >>> parse_limits(["tau=-2000,2000"])
    {'tau': (-2000.0, 2000.0)}
    """
    out: dict[str, tuple[float, float]] = {}
    for k, v in parse_pairs(items, "--saturation").items():
        lo, comma, hi = v.partition(",")
        if not comma:
            raise ParameterError(f"--saturation {k}={v}: write {k}=LO,HI")
        a, b = _num(k, lo, "saturation LO"), _num(k, hi, "saturation HI")
        if not a < b:
            raise ParameterError(f"--saturation {k}: LO = {a:g} must be below HI = {b:g}")
        out[k] = (a, b)
    return out


@dataclass(frozen=True)
class Scenario:
    """What ``bondpbc simulate`` runs: the system, its inputs, horizon, x0, saturation.

    Examples
    --------
    >>> s = Scenario(load_system("mass_spring"), {"F": Constant(1.0)}, 2.0)
    >>> round(float(s.run().state("q")[-1]), 4)
    0.4134
    """

    system: Any
    inputs: Mapping[str, Signal]
    horizon: float
    x0: Mapping[str, float] | None = None
    saturation: Mapping[str, tuple[float, float]] | None = None
    samples: int = 1001

    def run(self) -> SimResult:
        """Simulate.

        Examples
        --------
        >>> Scenario(load_system("mass_spring"), {"F": Constant(0.0)}, 1.0).run().status.success
        True
        """
        from bondpbc.sim import simulate

        if not (math.isfinite(self.horizon) and self.horizon > 0):
            raise SimulationError(
                f"--horizon must be a positive number of seconds, got {self.horizon}"
            )
        te = np.linspace(0.0, self.horizon, self.samples)
        return simulate(
            self.system,
            (0.0, self.horizon),
            x0=dict(self.x0) if self.x0 else None,
            inputs=dict(self.inputs),
            t_eval=te,
            saturation=dict(self.saturation) if self.saturation else None,
        )


def load_system(source: str) -> Any:
    """A design spec (its closed loop), a bond-graph model (its PH form) or a PH model.

    Examples
    --------
    >>> load_system("mass_spring").state_names
    ('p', 'q')
    """
    from bondpbc.bondgraph import load_model
    from bondpbc.bondgraph.graph import BondGraph
    from bondpbc.bondgraph.library import list_models
    from bondpbc.ph import to_ph

    kinds = {i.name: i.kind for i in list_models()}
    is_spec = kinds.get(source) == "design"
    if not is_spec and source.endswith(".toml"):
        try:
            with open(source, "rb") as fh:
                is_spec = b"[design]" in fh.read()
        except OSError:
            pass
    if is_spec:
        from bondpbc.designs import design, load_spec

        return design(load_spec(source)).closed_loop
    m = load_model(source)
    return to_ph(m) if isinstance(m, BondGraph) else m


def result_csv(result: SimResult) -> str:
    """``t`` then every state and input, one row per output time.

    Examples
    --------
    >>> r = Scenario(load_system("mass_spring"), {"F": Constant(1.0)}, 1.0, samples=3).run()
    >>> result_csv(r).splitlines()[0]
    't,p,q,F'
    """
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["t", *result.state_names, *result.input_names])
    for i, t in enumerate(result.t):
        w.writerow(
            [
                repr(float(t)),
                *(repr(float(v)) for v in result.x[i]),
                *(repr(float(v)) for v in result.u[i]),
            ]
        )
    return buf.getvalue()


def result_json(result: SimResult, extra: Mapping[str, Any] | None = None) -> str:
    """Status, names, arrays and peaks as JSON (non-finite numbers as null).

    Examples
    --------
    >>> r = Scenario(load_system("mass_spring"), {"F": Constant(1.0)}, 1.0, samples=3).run()
    >>> json.loads(result_json(r))["status"]["success"]
    True
    """

    def fin(a: Any) -> Any:
        return [None if not math.isfinite(float(v)) else float(v) for v in np.asarray(a).ravel()]

    doc: dict[str, Any] = {
        "status": {"success": bool(result.status.success), "reason": result.status.reason},
        "t": fin(result.t),
        "states": {n: fin(result.state(n)) for n in result.state_names},
        "inputs": {n: fin(result.input(n)) for n in result.input_names},
        "peaks": {
            n: float(np.max(np.abs(result.state(n)))) if len(result.t) else None
            for n in result.state_names
        },
        **dict(extra or {}),
    }
    return json.dumps(doc)


#: ``--limit`` names -> :class:`bondpbc.sim.plausibility.Limits` fields
LIMIT_NAMES = ("actuator_velocity", "actuator_stroke", "actuator_power")


def parse_plausibility_limits(items: Sequence[str]) -> Any:
    """``["actuator_velocity=0.5"]`` -> :class:`bondpbc.sim.plausibility.Limits` with
    that field changed (each limit a number > 0).

    Examples
    --------
    >>> parse_plausibility_limits(["actuator_velocity=0.5"]).actuator_velocity
    0.5
    >>> parse_plausibility_limits(["speed=2"])
    Traceback (most recent call last):
    ...
    bondpbc.errors.ParameterError: --limit speed: use actuator_velocity, actuator_stroke or \
actuator_power
    """
    from bondpbc.sim.plausibility import Limits

    given = parse_numbers(items, "--limit")
    for k, v in given.items():
        if k not in LIMIT_NAMES:
            raise ParameterError(
                f"--limit {k}: use {', '.join(LIMIT_NAMES[:-1])} or {LIMIT_NAMES[-1]}"
            )
        if not v > 0:
            raise ParameterError(f"--limit {k} = {v:g}: give a number > 0")
    return Limits(**given)


def plausibility_of(system: Any, result: SimResult, limits: Any) -> Any:
    """:func:`bondpbc.sim.plausibility.check_plausibility` of ``result``, ``system`` a
    closed loop or a plain model (its own parameters).

    Examples
    --------
    >>> from bondpbc.sim.plausibility import Limits
    >>> r = Scenario(load_system("mass_spring"), {"F": Constant(1.0)}, 1.0, samples=3).run()
    >>> [f.ok for f in plausibility_of(load_system("mass_spring"), r, Limits()).flags]
    [None, None, None]
    """
    from types import SimpleNamespace

    from bondpbc.sim.plausibility import check_plausibility

    loop = system if hasattr(system, "plant") else SimpleNamespace(plant=system, params={})
    return check_plausibility(result, loop, limits)


def plausibility_lines(check: Any, limits: Any) -> list[str]:
    """The applicable flags of ``check`` as text lines (none when no check applies).

    Examples
    --------
    >>> from bondpbc.sim.plausibility import Flag, Limits, Plausibility
    >>> bad = Flag("actuator velocity", "m/s", 3.0, 1.0, False, "peak |Vc| 3 m/s EXCEEDS 1")
    >>> print("\\n".join(plausibility_lines(Plausibility((bad,)), Limits())))
    plausibility (stated limits --limit: actuator 1 m/s, stroke 0.1 m, power 5000 W):
      actuator velocity: peak |Vc| 3 m/s EXCEEDS 1 -> IMPLAUSIBLE
    """
    shown = [f for f in check.flags if f.ok is not None]
    if not shown:
        return []
    head = (
        f"plausibility (stated limits --limit: actuator {limits.actuator_velocity:g} m/s, "
        f"stroke {limits.actuator_stroke:g} m, power {limits.actuator_power:g} W):"
    )
    return [head] + [f"  {f.name}: {f.detail} -> {'ok' if f.ok else 'IMPLAUSIBLE'}" for f in shown]
