"""The quarter-car evaluator's inputs: road velocities per step and the modal Wk filter.

Both are cached per process (read-only arrays shared by every evaluator of the same
scenario and step); :mod:`bondpbc.search.evaluate` builds its lanes from them.

Examples
--------
>>> from bondpbc.search.problem import Bump
>>> _cached_input(Bump("b", 0.05, 1.0, 2.0, 1.0), 0.01).flags.writeable
False
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from bondpbc.search.problem import Bump, Road
from bondpbc.sim.batch_kernels import wk_foh

__all__ = ["scenario_input"]


@lru_cache(maxsize=256)
def _cached_input(scenario: Bump | Road, dt: float) -> np.ndarray:
    out = scenario_input(scenario, dt)
    out.flags.writeable = False
    return out


def scenario_input(scenario: Bump | Road, dt: float) -> np.ndarray:
    """The road velocity per step (exact mean over the step), ``round(duration / dt)`` values.

    Examples
    --------
    >>> from bondpbc.search.problem import Bump
    >>> v = scenario_input(Bump("b", 0.05, 1.0, 2.0, 1.0), 0.01)
    >>> abs(round(float(v.sum() * 0.01), 12))   # back to the road level after the bump
    0.0
    """
    from bondpbc.sim import HalfSineBump, ISO8608Road

    n = round(scenario.duration / dt)
    t = np.arange(n + 1) * dt
    if isinstance(scenario, Bump):
        z = HalfSineBump(scenario.height, scenario.length, scenario.speed).displacement(t)
    else:
        road = ISO8608Road(scenario.road_class, scenario.speed, scenario.length, scenario.seed)
        z = road.displacement(t)
    return np.diff(np.asarray(z, dtype=float)) / dt


@lru_cache(maxsize=16)
def _wk_modal(dt: float) -> np.ndarray:
    """The Wk filter of ``weighted_rms`` discretised as ``scipy.signal.lsim`` does.

    lsim interpolates the input linearly between samples (its first-order hold); in modal
    coordinates ``z_k = lam z_(k-1) + b0 a_(k-1) + b1 a_k``, ``y_k = Re(c z_k) + d a_k``,
    one mode per complex-conjugate pair (every Wk pole is complex; ``c`` doubled).
    Returns the ``(5, modes)`` complex array ``[lam, b0, b1, c, d]`` (read-only, once
    per process and step).
    """
    Ad, Bd0, Bd1, C0, D0 = wk_foh(dt)  # the one Wk discretisation (sim.batch's too)
    n = Ad.shape[0]
    lam, V = np.linalg.eig(Ad)
    Vi = np.linalg.inv(V)
    keep = lam.imag > 0
    if int(keep.sum()) * 2 != n:
        raise AssertionError("Wk has a real pole; the modal filter assumes complex pairs")
    out = np.zeros((5, int(keep.sum())), dtype=complex)
    out[0] = lam[keep]
    out[1] = (Vi @ Bd0)[keep]
    out[2] = (Vi @ Bd1)[keep]
    out[3] = 2.0 * (C0 @ V)[keep]
    out[4] = D0
    out.flags.writeable = False  # shared by every evaluator of this step (cached)
    return out
