"""Suspension baselines on the same roads: peaks on the thesis bumps, metrics, random road.

The ride metrics (RMS and Wk-weighted acceleration, suspension travel, dynamic tyre load,
actuator effort) come from :mod:`bondpbc.sim.metrics` and the random road is the seeded
ISO 8608 road of :mod:`bondpbc.sim.roads`.

Examples
--------
>>> ISO_ROAD["class"], ISO_ROAD["speed"]
('C', 20.0)
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from typing import Any

import numpy as np

from bondpbc.ph.closed_loop import ClosedLoop
from bondpbc.report.runs import N_OUT, SPEEDS, T_END, BumpRun, bump_input
from bondpbc.sim import SimResult, simulate
from bondpbc.sim.compile import model_of
from bondpbc.sim.metrics import suspension_metrics, suspension_metrics_batch
from bondpbc.sim.roads import ISO8608Road

__all__ = [
    "ISO_ROAD",
    "baseline_metrics",
    "iso_key",
    "iso_roads",
    "iso_rows",
    "max_real_eigenvalue",
    "ride_metrics",
    "road_psd_check",
]

#: the random roads of the comparison: ISO 8608 class C at 20 m/s, 5 s (100 m) each, on 8
#: seeded realisations (metrics are the mean over the seeds, the spread is printed)
ISO_ROAD: Mapping[str, Any] = {
    "class": "C",
    "speed": 20.0,
    "duration": 5.0,  # s: each road's 100 m at 20 m/s
    "seeds": tuple(range(8608, 8616)),
    "dx": 0.1,  # m: profile step, below the Nyquist step 1/(2 * 2.83) of the ISO band
}
#: output samples of each ISO road run (every 2.5 ms: two per profile step)
ISO_N_OUT = 2001


def max_real_eigenvalue(loop: ClosedLoop) -> float:
    """The largest real part of the eigenvalues of the closed loop's linearisation.

    Examples
    --------
    >>> from bondpbc.cases import suspension
    >>> max_real_eigenvalue(suspension.passive_loop("appendix")) < 0
    True
    """
    mdl = model_of(loop)
    A = mdl.linear_matrices(mdl.param_vector())[0]
    return float(np.max(np.linalg.eigvals(A).real))


def ride_metrics(result: SimResult, loop: ClosedLoop) -> dict[str, Any]:
    """The :func:`bondpbc.sim.metrics.suspension_metrics` of one run, as a dict.

    Examples
    --------
    >>> from bondpbc.cases import suspension
    >>> from bondpbc.sim import HalfSineBump
    >>> loop = suspension.passive_loop("appendix")
    >>> r = simulate(loop, (0.0, 10.0), inputs={"vin": HalfSineBump(0.05, 1.0, 2.0)})
    >>> round(ride_metrics(r, loop)["peak_velocity"], 3)
    0.682
    """
    return dict(suspension_metrics(result, loop).as_dict())


def road_psd_check(
    road_class: str, length: float, dx: float, seeds: tuple[int, ...]
) -> dict[str, Any]:
    """Welch estimate of ``Gd(n0)`` of the seeded ISO 8608 profiles against the class value.

    Per road, ``Gd(n0)`` (``n0`` = 0.1 cycle/m) is estimated as the median over ``n`` in
    [0.05, 1] cycle/m of ``S(n) (n / n0)^2`` (the class PSD is ``Gd(n0) (n / n0)^-2``),
    ``S`` by Welch with 256-sample Hann segments; the pooled estimate takes the median of
    the seeds' mean ``S``.  Ratios are estimate / class value.

    Examples
    --------
    >>> c = road_psd_check("C", 100.0, 0.1, (1, 2))
    >>> 0.5 < c["pooled_ratio"] < 2.0 and len(c["ratios"]) == 2
    True
    """
    from scipy.signal import welch

    from bondpbc.sim.roads import GD_N0, N0

    # the profile does not depend on the speed: the comparison's roads when they match
    built = {(r.road_class, r.length, r.dx, r.seed): r for r in iso_roads()}
    spectra = []
    for seed in seeds:
        road = built.get((road_class, float(length), float(dx), seed)) or ISO8608Road(
            road_class=road_class, speed=1.0, length=length, seed=seed, dx=dx
        )
        _, z = road.profile()
        n, S = welch(z, fs=1.0 / dx, nperseg=min(256, len(z)), detrend="linear")
        spectra.append(S)
    band = (n >= 0.05) & (n <= 1.0)
    gd = GD_N0[road_class]

    def estimate(S: np.ndarray) -> float:
        return float(np.median(S[band] * (n[band] / N0) ** 2))

    ratios = [estimate(S) / gd for S in spectra]
    pooled = estimate(np.mean(spectra, axis=0))
    text = (
        f"ISO 8608 PSD check (Welch, 256-sample Hann segments; Gd(n0) at n0 = {N0:g} "
        f"cycle/m as the median of S(n) (n/n0)^2 over 0.05-1 cycle/m): the {len(seeds)} roads "
        f"simulated ({length:g} m each, seeds {', '.join(str(x) for x in seeds)}) give, "
        f"pooled, Gd(n0) = {pooled:.4g} m^3 against the class-{road_class} value {gd:.4g} "
        f"m^3, a deviation of {100 * (pooled / gd - 1):+.1f} %; single roads range "
        f"{100 * (min(ratios) - 1):+.0f} % to {100 * (max(ratios) - 1):+.0f} % (the metrics "
        "below are means over these roads; a difference between controllers smaller than "
        "their spread over the seeds is not significant)."
    )
    return {
        "gd_class": gd,
        "gd_pooled": pooled,
        "pooled_ratio": pooled / gd,
        "deviation_percent": 100 * (pooled / gd - 1),
        "ratios": ratios,
        "seeds": list(seeds),
        "text": text,
    }


@functools.lru_cache(maxsize=1)
def iso_roads() -> tuple[ISO8608Road, ...]:
    """The seeded ISO 8608 roads of :data:`ISO_ROAD`, built once per process (immutable;
    a worker forked after the first call shares them).

    Examples
    --------
    >>> [r.seed for r in iso_roads()] == list(ISO_ROAD["seeds"])
    True
    >>> iso_roads() is iso_roads()
    True
    """
    return tuple(
        ISO8608Road(
            road_class=ISO_ROAD["class"],
            speed=ISO_ROAD["speed"],
            length=ISO_ROAD["speed"] * ISO_ROAD["duration"],
            seed=seed,
            dx=ISO_ROAD["dx"],
        )
        for seed in ISO_ROAD["seeds"]
    )


def iso_rows(by_name: Mapping[str, ClosedLoop]) -> dict[str, Any]:
    """Every controller on every seeded ISO 8608 road of :data:`ISO_ROAD`.

    Each metric is the mean over the seeds; ``wk_rms_acceleration_min`` / ``_max`` give
    its spread, ``status`` the worst run's, ``seeds`` how many roads.  An affine loop
    runs all its roads in one exact batch with the Wk filter in the loop
    (:func:`bondpbc.sim.metrics.suspension_metrics_batch`); any other loop is simulated
    road by road (:func:`bondpbc.simulate`, Wk by a first-order hold on the samples).

    Examples
    --------
    >>> from bondpbc.cases import suspension
    >>> rows = iso_rows({"passive": suspension.passive_loop("appendix")})
    >>> r = rows["passive"]
    >>> r["seeds"], r["wk_rms_acceleration_min"] <= r["wk_rms_acceleration"]
    (8, True)
    """
    seeds = tuple(ISO_ROAD["seeds"])
    roads = iso_roads()
    t_end = float(ISO_ROAD["duration"])
    te = np.linspace(0.0, t_end, ISO_N_OUT)
    rows: dict[str, Any] = {}
    for name, loop in by_name.items():
        per: list[dict[str, Any]] = []
        status = "success"
        if model_of(loop).affine:
            # every controller here is linear: all roads in one exact batch, Wk in the loop
            (runs,) = suspension_metrics_batch(
                [loop], [{"vin": r} for r in roads], t_end, t_end / (ISO_N_OUT - 1)
            )
            for met in runs:
                d = met.as_dict()
                if not all(np.isfinite(v) for v in d.values()):
                    status = "non-finite trajectory"
                per.append({"peak_sprung_velocity": met.peak_velocity} | d)
        else:
            for road in roads:
                r = simulate(loop, (0.0, t_end), inputs={"vin": road}, t_eval=te)
                if not r.status.success:
                    status = r.status.reason
                per.append(
                    {"peak_sprung_velocity": r.peak("p_s") / loop.plant.params["M"]}
                    | ride_metrics(r, loop)
                )
        row: dict[str, Any] = {
            "status": status,
            "seeds": len(seeds),
            "max_real_eigenvalue": max_real_eigenvalue(loop),
        }
        for k, v in per[0].items():
            if isinstance(v, (int, float)) and not isinstance(v, bool):
                row[k] = float(np.mean([p[k] for p in per]))
            else:
                row[k] = v
        wk = [p["wk_rms_acceleration"] for p in per if "wk_rms_acceleration" in p]
        if wk:
            row["wk_rms_acceleration_min"] = float(min(wk))
            row["wk_rms_acceleration_max"] = float(max(wk))
        rows[name] = row
    return rows


def iso_key() -> str:
    """The roads' key in :func:`baseline_metrics` (``iso8608_C_20``).

    Examples
    --------
    >>> iso_key()
    'iso8608_C_20'
    """
    return f"iso8608_{ISO_ROAD['class']}_{int(ISO_ROAD['speed'])}"


def baseline_metrics(
    loops: Mapping[str, Mapping[str, ClosedLoop]],
    bumps: Mapping[tuple[str, str, int], BumpRun],
    random_road: bool = True,
    iso: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Per parameter set and road: every controller's peaks and ride metrics.

    The ride metrics of an affine loop on the bumps come from one exact batch with the
    Wk filter in the loop (:func:`bondpbc.sim.metrics.suspension_metrics_batch`, the
    bump runs' output grid); the peaks of the bump rows are the bump runs' own.

    Parameters
    ----------
    loops, bumps
        The controllers and their bump runs (:func:`bondpbc.report.runs.bump_runs`).
    random_road
        Also run every controller on the ISO 8608 roads of :data:`ISO_ROAD` (seconds).
    iso
        Those roads' :func:`iso_rows` per parameter set when already computed (in a worker).

    Examples
    --------
    >>> baseline_metrics({}, {})
    {}
    """
    key = iso_key()
    out: dict[str, Any] = {}
    dt = T_END / (N_OUT - 1)  # the bump runs' output grid
    for s, by_name in loops.items():
        ride: dict[str, list[dict[str, Any]]] = {}
        for name, loop in by_name.items():
            if model_of(loop).affine:
                # exact, Wk filter in the loop (see suspension_metrics_batch): both bumps
                (mets,) = suspension_metrics_batch(
                    [loop], [{"vin": bump_input(s, v)} for v in SPEEDS], T_END, dt
                )
                ride[name] = [m.as_dict() for m in mets]
            else:
                ride[name] = [ride_metrics(bumps[s, name, v].result, loop) for v in SPEEDS]
        entry: dict[str, Any] = {}
        for i, v in enumerate(SPEEDS):
            rows = {}
            for name, loop in by_name.items():
                b = bumps[s, name, v]
                rows[name] = {
                    "max_real_eigenvalue": max_real_eigenvalue(loop),
                    "peak_sprung_velocity": b.peak_velocity,
                    "peak_tyre_force": b.peak_tyre_force,
                    "peak_actuator_velocity": b.peak_actuator,
                    **ride[name][i],
                }
            entry[f"bump_v{v}"] = rows
        if iso is not None and s in iso:
            entry[key] = iso[s]
        elif random_road:
            entry[key] = iso_rows(by_name)
        out[s] = entry
    return out
