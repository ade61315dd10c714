"""The columns of the search kernels' raw output and the metrics made from them.

The kernels (:mod:`bondpbc.search._qc_lanes`, :mod:`bondpbc.search._qc_kernel`,
:mod:`bondpbc.search._general_kernel`) accumulate, per candidate and scenario, the sums
of squares and peaks of :data:`_RAW`; :func:`metrics_of` turns them into the problem's
metrics (an RMS from its sum of squares over the scenario's duration).

Examples
--------
>>> import numpy as np
>>> raw = np.zeros((1, 1, len(_RAW))); raw[0, 0, _RAW.index("ss_wk")] = 4.0
>>> float(metrics_of(raw, 0.5, np.array([2.0]))["wk_rms_acceleration"][0, 0])
1.0
"""

from __future__ import annotations

import numpy as np

__all__ = ["metrics_of", "raw_column"]

# per-scenario raw quantities the kernel accumulates (column order of its output)
_RAW = (
    "peak_v",
    "ss_v",
    "peak_a",
    "ss_a",
    "peak_travel",
    "ss_tyre",
    "peak_tyre",
    "peak_u",
    "ss_u",
    "peak_stroke",
    "peak_force",
    "peak_power",
    "settle",
    "ss_wk",
)

#: metric -> (``"rms"`` of a sum of squares or ``"raw"``, its column of _RAW), in order
_FROM_RAW = {
    "wk_rms_acceleration": ("rms", _RAW.index("ss_wk")),
    "rms_acceleration": ("rms", _RAW.index("ss_a")),
    "peak_acceleration": ("raw", _RAW.index("peak_a")),
    "peak_body_velocity": ("raw", _RAW.index("peak_v")),
    "rms_body_velocity": ("rms", _RAW.index("ss_v")),
    "settling_time": ("raw", _RAW.index("settle")),
    "peak_travel": ("raw", _RAW.index("peak_travel")),
    "rms_tyre_load_fraction": ("rms", _RAW.index("ss_tyre")),
    "peak_tyre_load_fraction": ("raw", _RAW.index("peak_tyre")),
    "peak_control": ("raw", _RAW.index("peak_u")),
    "rms_control": ("rms", _RAW.index("ss_u")),
    "peak_stroke": ("raw", _RAW.index("peak_stroke")),
    "peak_force": ("raw", _RAW.index("peak_force")),
    "peak_power": ("raw", _RAW.index("peak_power")),
}


def raw_column(metric: str) -> tuple[int, bool]:
    """``(column of the kernel's raw output, whether the metric is its rms)`` of a metric.

    Examples
    --------
    >>> raw_column("wk_rms_acceleration"), raw_column("peak_travel")
    ((13, True), (4, False))
    """
    how, col = _FROM_RAW[metric]
    return col, how == "rms"


def metrics_of(
    raw: np.ndarray, dt: float, durations: np.ndarray, names: frozenset[str] | None = None
) -> dict[str, np.ndarray]:
    """Every metric (or those in ``names``) from the raw sums and peaks ``(C, S,
    len(_RAW))`` of scenarios of ``durations`` [s] sampled every ``dt``; a scenario whose
    raw values are not all finite (a diverging run) has every metric infinite."""
    bad = ~np.all(np.isfinite(raw), axis=2)
    out_m = {}
    for name, (what, col) in _FROM_RAW.items():
        if names is not None and name not in names:
            continue
        v = raw[:, :, col].copy()  # not a view: a later stage fills raw in
        v = np.sqrt(v * dt / durations) if what == "rms" else v
        if bad.any():
            v[bad] = np.inf
        out_m[name] = v
    return out_m
