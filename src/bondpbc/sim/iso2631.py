"""ISO 2631-1 frequency weighting Wk (vertical whole-body vibration) as analog filters.

``Wk(s) = H_h(s) H_l(s) H_t(s) H_s(s)``: band limiting high-pass (f1 = 0.4 Hz) and
low-pass (f2 = 100 Hz), both with Q = 1/sqrt(2); acceleration-velocity transition
(f3 = f4 = 12.5 Hz, Q4 = 0.63); upward step (f5 = 2.37 Hz, Q5 = 0.91, f6 = 3.35 Hz,
Q6 = 0.91).  Time signals are filtered exactly for piecewise-linear input by
:func:`scipy.signal.lsim` on the analog state-space realisation.

Examples
--------
>>> import numpy as np
>>> from bondpbc.sim.iso2631 import wk_magnitude
>>> np.round(wk_magnitude(np.array([1.0, 4.0, 6.3, 16.0])), 2)
array([0.48, 0.97, 1.05, 0.77])
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["weighted_rms", "wk_filter", "wk_magnitude", "wk_sections", "wk_transfer"]

F1, F2, F3, F4, F5, F6 = 0.4, 100.0, 12.5, 12.5, 2.37, 3.35
Q1 = Q2 = 1.0 / math.sqrt(2.0)
Q4, Q5, Q6 = 0.63, 0.91, 0.91


def wk_sections() -> tuple[tuple[np.ndarray, np.ndarray], ...]:
    """The four second-order factors ``(num, den)`` of Wk: high-pass, low-pass,
    acceleration-velocity transition, upward step (their product is :func:`wk_transfer`).

    Each factor is well scaled on its own; a cascade of their state spaces realises Wk
    without the badly conditioned eighth-order companion form.

    Examples
    --------
    >>> [len(a) - 1 for _, a in wk_sections()]
    [2, 2, 2, 2]
    """
    w1, w2, w3, w4, w5, w6 = (2 * math.pi * f for f in (F1, F2, F3, F4, F5, F6))
    hp = (np.array([1.0, 0.0, 0.0]), np.array([1.0, w1 / Q1, w1**2]))
    lp = (np.array([w2**2]), np.array([1.0, w2 / Q2, w2**2]))
    # transition: (1 + s/w3) / (1 + s/(Q4 w4) + s^2/w4^2)
    tr = (np.array([1.0 / w3, 1.0]) * w4**2, np.array([1.0, w4 / Q4, w4**2]))
    # upward step: (s^2 + w5 s/Q5 + w5^2)/(s^2 + w6 s/Q6 + w6^2) (gain w5^2/w6^2 -> 1)
    st = (np.array([1.0, w5 / Q5, w5**2]), np.array([1.0, w6 / Q6, w6**2]))
    return hp, lp, tr, st


def wk_transfer() -> tuple[np.ndarray, np.ndarray]:
    """Numerator and denominator (descending powers of s) of Wk.

    Examples
    --------
    >>> num, den = wk_transfer()
    >>> len(den) - 1   # order of the weighting filter
    8
    """
    num, den = np.array([1.0]), np.array([1.0])
    for b, a in wk_sections():
        num = np.polymul(num, b)
        den = np.polymul(den, a)
    return num, den


def wk_magnitude(f: np.ndarray) -> np.ndarray:
    """``|Wk(j 2 pi f)|`` at frequencies ``f`` [Hz].

    Examples
    --------
    >>> round(float(wk_magnitude(np.array([8.0]))[0]), 3)
    1.036
    """
    num, den = wk_transfer()
    s = 2j * math.pi * np.asarray(f, dtype=float)
    return np.abs(np.polyval(num, s) / np.polyval(den, s))


def wk_filter(t: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Wk-weighted acceleration on a uniform time grid (zero initial filter state).

    Examples
    --------
    >>> t = np.linspace(0.0, 20.0, 20001)
    >>> aw = wk_filter(t, np.sin(2 * np.pi * 4.0 * t))
    >>> round(float(np.abs(aw[t > 10]).max()), 2)    # |Wk(4 Hz)|
    0.97
    """
    t = np.asarray(t, dtype=float)
    a = np.asarray(a, dtype=float)
    dt = np.diff(t)
    if len(t) < 2 or np.any(dt <= 0):
        raise ValueError("wk_filter needs at least two strictly increasing times")
    if np.ptp(dt) > 1e-9 * dt.mean():
        tu = np.linspace(t[0], t[-1], len(t))
        a = np.interp(tu, t, a)
        t = tu
    from scipy import signal  # imported here: ~1 s that only filtering needs

    num, den = wk_transfer()
    sys = signal.StateSpace(*signal.tf2ss(num, den))
    _, y, _ = signal.lsim(sys, a, t - t[0])
    return np.asarray(y, dtype=float)


def weighted_rms(t: np.ndarray, a: np.ndarray) -> float:
    """ISO 2631-1 weighted RMS acceleration ``a_w`` over the whole record.

    Examples
    --------
    >>> t = np.linspace(0.0, 60.0, 60001)
    >>> round(weighted_rms(t, np.sqrt(2) * np.sin(2 * np.pi * 6.3 * t)), 2)
    1.05
    """
    aw = wk_filter(t, a)
    return float(np.sqrt(np.trapezoid(aw**2, t) / (t[-1] - t[0])))
