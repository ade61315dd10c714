"""The traction problem: ``robust_traction`` (``bondpbc.cases.traction_robust``) as a search.

A problem whose scenarios are ``kind = "friction_draws"`` runs
:func:`bondpbc.cases.traction_robust.robust_traction`: energy shaping (thesis 5.1) and a
PI with the equilibrium torque as feedforward, each tuned by the same grid + Nelder-Mead
search for the worst 2 % settling time over Monte-Carlo friction draws (``mu_s, mu_c,
sigma0, v_s`` each +-30 %) under the same wheel-torque bound (saturation in simulation).
Each design becomes a :class:`~bondpbc.search.result.Candidate` with objectives
``worst_settling_time`` and ``median_settling_time`` and the constraints
``peak_torque <= bound`` and ``settled_fraction >= 1``.  Every candidate that is a
design (all but the "friction known" reference, redesigned on each draw) is written as a
design spec on the nominal reduced model ``lugre_reduced``
(:mod:`bondpbc.search.specfile_traction`: the searched gains, the target, the torque bound
as ``[design.actuator_bounds]``), and its certificate is the engine's on that spec
(:func:`bondpbc.designs.design`): energy shaping (thesis 5.1; exact invariant, numeric
primitive), energy shaping with passive-output integral action, the IDA-PBC slip design
(:mod:`bondpbc.cases.traction_slip`; stated ``Hd``, ``Jd - Rd`` with the divided
difference ``divdiff``, matching sampled), and the PI with feedforward, which *is* the
slip design with the same ``kp``, ``ki``.  ``certified`` is that certificate (every check,
including ``saturation region``), ``failed_check`` its first failing check; a candidate is
ranked only if it also meets every constraint (every draw settles).  The certificate is of
the nominal plant: the draws are what the simulations measure.

Examples
--------
>>> callable(run_traction)
True
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from bondpbc.errors import ParameterError
from bondpbc.search.problem import DesignProblem
from bondpbc.search.result import Candidate, SearchResult

__all__ = ["REFUSED", "TRACTION_ORIGINS", "run_traction", "spec_certificate"]

#: candidate origins of the traction problem (their spec files:
#: :mod:`bondpbc.search.specfile_traction`)
TRACTION_ORIGINS = (
    "energy_shaping",
    "energy_shaping_integral",
    "ida_pbc_slip_integral",
    "pi_feedforward",
)
#: start of ``failed_check`` when the engine refuses the candidate's spec (no spec written)
REFUSED = "spec refused by the design engine"
NOT_CERTIFIED = "not certified by the search: nonlinear LuGre loop (no linear certificate)"


def run_traction(problem: DesignProblem) -> SearchResult:
    """Run the robust traction tuning described by ``problem``.

    Examples
    --------
    >>> callable(run_traction)
    True
    """
    from bondpbc.bondgraph.library import resolve
    from bondpbc.cases.traction_robust import robust_traction

    if resolve(problem.plant).resolve() != resolve("lugre_wheel").resolve():
        raise ParameterError(
            f"problem {problem.name!r}: plant = {problem.plant!r}; the traction search "
            "(friction_draws scenarios) runs on the bundled lugre_wheel (the thesis's "
            'vehicle data, bondpbc.cases.traction): give plant = "lugre_wheel"'
        )
    t0 = time.perf_counter()
    sc = problem.scenarios[0]
    gen = problem.generators[0].options if problem.generators else {}
    res = robust_traction(
        draws=int(getattr(sc, "draws", 200)),
        torque_bound=float(gen.get("torque_bound", 2500.0)),
        seed=int(getattr(sc, "seed", 0)),
        spread=float(getattr(sc, "spread", 0.3)),
        grid=int(gen.get("grid", 4)),
        maxfev=int(gen.get("maxfev", 30)),
        anti_windup=float(gen.get("anti_windup", 0.0)),
    )
    frame = res.to_frame()
    rows = []
    for d in res.designs:
        sub = frame[frame["controller"] == d.controller]
        peak = float(sub["peak_torque"].max()) if len(sub) else math.nan
        origin = "energy_shaping" if d.controller.startswith("energy") else "pi_feedforward"
        if d.controller.startswith("IDA-PBC slip"):
            origin = "ida_pbc_slip_integral"
        elif "integral" in d.controller:
            origin = "energy_shaping_integral"
        certified, failed = spec_certificate(
            d.controller, origin, d.how, d.gains, float(res.torque_bound)
        )
        rows.append(
            Candidate(
                name=d.controller,
                origin=origin,
                structure=d.how,
                params={k: float(v) for k, v in d.gains.items()},
                certified=certified,
                failed_check=failed,
                objectives={
                    "worst_settling_time": float(d.worst_settling),
                    "median_settling_time": float(d.median_settling),
                },
                constraints={
                    "peak_torque": (peak, res.torque_bound, bool(peak <= res.torque_bound + 1e-9)),
                    "settled_fraction": (
                        float(d.settled_fraction),
                        1.0,
                        bool(d.settled_fraction >= 1.0),
                    ),
                },
                K=(),
                Jd=np.zeros((0, 0)),
                Rd=np.zeros((0, 0)),
                Pd=np.zeros((0, 0)),
            )
        )
    seconds = time.perf_counter() - t0
    base: dict[str, Any] = {c.name: c for c in rows}
    return SearchResult.collect(problem, rows, [], base, len(rows), len(rows), seconds)


def spec_certificate(
    name: str, origin: str, how: str, gains: Any, torque_bound: float
) -> tuple[bool, str]:
    """``(holds, first failing check)`` of the engine's design of the candidate's spec.

    The spec is :func:`bondpbc.search.specfile_traction.traction_spec` (written to a
    temporary file and read back with :func:`bondpbc.designs.load_spec`, as
    ``bondpbc design`` reads the one under ``--out``); a candidate without one, or whose
    spec the engine refuses (:data:`REFUSED`, e.g. an ``Rd`` indefinite at ``x*``), gets
    ``(False, reason)``.

    Examples
    --------
    >>> spec_certificate("energy shaping (friction known)", "energy_shaping", "", {}, 2500.0)[0]
    False
    """
    import tempfile
    from pathlib import Path

    from bondpbc.designs import design, load_spec
    from bondpbc.errors import DesignError
    from bondpbc.search.specfile_traction import no_spec_reason, traction_spec

    text = traction_spec(name, origin, how, {k: float(v) for k, v in gains.items()}, torque_bound)
    if text is None:
        return False, f"not certified: {no_spec_reason(name) or NOT_CERTIFIED}"
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "candidate.toml"
        path.write_text(text, encoding="utf-8")
        try:
            cert = design(load_spec(path)).certificate
        except DesignError as exc:  # e.g. Rd indefinite at x*: kp below kp_min
            return False, f"{REFUSED}: {exc}"
    bad = cert.failed()
    return cert.holds, (
        "" if not bad else f"{bad[0].name} (nominal reduced model: {bad[0].detail})"
    )


def _es_integral_certificate(gains: Any) -> tuple[bool, str]:
    """PH certificate of energy shaping + integral on the nominal reduced model."""
    from bondpbc.cases.traction import V_R_STAR, energy_shaping_tuning
    from bondpbc.cases.traction_integral import es_integral_design

    a_ratio = float(gains["a_es"]) / energy_shaping_tuning(V_R_STAR).a_min
    cert = es_integral_design(Ki=float(gains["ki_es"]), a_ratio=a_ratio).certificate
    bad = cert.failed()
    return cert.holds, (
        "" if not bad else f"{bad[0].name} (nominal reduced model: {bad[0].detail})"
    )


def _slip_certificate(gains: Any) -> tuple[bool, str]:
    """Certificate of the IDA-PBC slip design (passive-output integral), nominal model."""
    from bondpbc.cases.traction_slip import slip_integral_design

    cert = slip_integral_design(float(gains["kp_sl"]), float(gains["ki_sl"])).certificate
    bad = cert.failed()
    return cert.holds, (
        "" if not bad else f"{bad[0].name} (nominal reduced model: {bad[0].detail})"
    )
