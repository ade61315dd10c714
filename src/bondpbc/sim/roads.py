"""ISO 8608 random road profiles as velocity inputs ``vin(t) = dz/dt``.

The displacement PSD of class ``c`` is ``Gd(n) = Gd(n0) (n / n0)^-2`` with
``n0 = 0.1`` cycle/m and ``Gd(n0)`` = 16e-6 m^3 for class A, times 4 per class up to H
(262144e-6 m^3): the geometric means of ISO 8608 (also tabulated by Agostinacchio,
Ciampa & Olita, Eur. Transp. Res. Rev. 2014).  The profile is a harmonic superposition
``z(x) = sum A_i cos(2 pi n_i x + phi_i)``, ``A_i = sqrt(2 Gd(n_i) dn)``, with seeded
random phases and jittered frequencies over ``[n_min, n_max]`` (default 0.011-2.83
cycle/m, the ISO band), sampled every ``dx`` and linearly interpolated.  The velocity at
speed ``v`` is therefore piecewise constant, so the exact solver is exact for it.

Examples
--------
>>> import numpy as np
>>> from bondpbc.sim.roads import ISO8608Road, iso8608_psd
>>> road = ISO8608Road("C", speed=20.0, length=50.0, seed=1)
>>> float(iso8608_psd("C", 0.1))
0.000256
>>> len(road.breakpoints(0.0, 1.0)) > 100    # every dx / v = 2.5 ms
True
>>> bool(np.isclose(road.displacement(np.array([0.5]))[0], np.interp(10.0, *road.profile())))
True
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bondpbc.errors import SimulationError
from bondpbc.sim.inputs import Generator, Signal, _constant_generator

__all__ = ["GD_N0", "N0", "ISO8608Road", "iso8608_psd"]

#: reference spatial frequency [cycle/m]
N0 = 0.1
#: Gd(n0) [m^3] per class (geometric mean of the class)
GD_N0 = {c: 16e-6 * 4**i for i, c in enumerate("ABCDEFGH")}


def iso8608_psd(road_class: str, n: Any) -> Any:
    """``Gd(n)`` [m^3] of an ISO 8608 class at spatial frequency ``n`` [cycle/m].

    Examples
    --------
    >>> float(iso8608_psd("A", 0.2))
    4e-06
    """
    if road_class not in GD_N0:
        raise SimulationError(f"ISO 8608 road class {road_class!r}: use one of A..H")
    return GD_N0[road_class] * (np.asarray(n, dtype=float) / N0) ** -2


#: samples per block of :func:`_harmonic_sum` (fastest on this machine kind, measured)
_BLOCK = 32


def _harmonic_sum(
    samples: int, dx: float, k: np.ndarray, phi: np.ndarray, amp: np.ndarray
) -> np.ndarray:
    """``z_j = sum_i amp_i cos(k_i x_j + phi_i)`` at ``x_j = j dx``, ``j < samples``.

    With ``j = b B + m`` (blocks of ``B`` samples), ``cos(k x_j + phi) = Re(e^{i (k b B dx
    + phi)} e^{i k m dx})``: the sum is the real part of one complex matrix product
    ``C T`` (``C[b, i] = amp_i e^{i (k_i b B dx + phi_i)}``, ``T[i, m] = e^{i k_i m dx}``),
    so ``samples * len(k) / B`` plus ``len(k) * B`` exponentials instead of ``samples *
    len(k)`` cosines (12x faster on a 200 m road, 1000 harmonics).  Error: the rounding of
    the phases, as in the direct sum (both within 3e-14 of the peak against a long-double
    sum; ``tests/test_roads.py``).

    Examples
    --------
    >>> k, phi, amp = np.array([1.0, 2.5]), np.array([0.3, -1.0]), np.array([2.0, 0.5])
    >>> x = np.arange(70) * 0.1
    >>> direct = np.cos(np.outer(x, k) + phi) @ amp
    >>> bool(np.allclose(_harmonic_sum(70, 0.1, k, phi, amp), direct, rtol=0, atol=1e-13))
    True
    """
    blocks = -(-samples // _BLOCK)
    C = amp * np.exp(1j * (np.outer(np.arange(blocks) * (_BLOCK * dx), k) + phi))
    T = np.exp(1j * np.outer(k, np.arange(_BLOCK) * dx))
    return np.ascontiguousarray((C @ T).real.ravel()[:samples])


@dataclass(frozen=True)
class ISO8608Road(Signal):
    """A seeded ISO 8608 random road, as the road velocity seen by the tyre.

    Parameters
    ----------
    road_class
        ``"A"`` (very good) to ``"H"`` (very poor).
    speed
        Vehicle speed [m/s].
    length
        Road length [m]; beyond it the road is flat (velocity 0).
    seed
        Seed of the random phases (same seed, same road).
    dx
        Sampling step of the profile [m]; the velocity is constant on each step.
    n_min, n_max
        Spatial frequency band [cycle/m].
    n_waves
        Number of harmonics.
    start
        Time the wheel enters the road [s].

    Examples
    --------
    >>> road = ISO8608Road("D", speed=15.0, length=30.0, seed=7)
    >>> x, z = road.profile()
    >>> float(x[-1]), z.shape == x.shape, road.value(10.0) == 0.0   # flat after 2 s
    (30.0, True, True)
    """

    road_class: str
    speed: float
    length: float = 100.0
    seed: int = 0
    dx: float = 0.05
    n_min: float = 0.011
    n_max: float = 2.83
    n_waves: int = 1000
    start: float = 0.0
    _x: np.ndarray = field(init=False, repr=False, compare=False)
    _z: np.ndarray = field(init=False, repr=False, compare=False)
    _v: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.road_class not in GD_N0:
            raise SimulationError(f"ISO 8608 road class {self.road_class!r}: use one of A..H")
        for key in ("speed", "length", "dx", "n_min", "n_max"):
            v = float(getattr(self, key))
            if not (math.isfinite(v) and v > 0):
                raise SimulationError(f"ISO8608Road {key} = {v!r}: give a positive number")
        if self.n_max <= self.n_min:
            raise SimulationError("ISO8608Road needs n_min < n_max")
        if self.n_max > 0.5 / self.dx:
            raise SimulationError(
                f"ISO8608Road: n_max = {self.n_max} cycle/m is above the profile's Nyquist "
                f"frequency 1/(2 dx) = {0.5 / self.dx}; lower dx"
            )
        rng = np.random.default_rng(self.seed)
        dn = (self.n_max - self.n_min) / self.n_waves
        n = self.n_min + (np.arange(self.n_waves) + rng.random(self.n_waves)) * dn
        phi = rng.uniform(0.0, 2 * np.pi, self.n_waves)
        amp = np.sqrt(2.0 * iso8608_psd(self.road_class, n) * dn)
        x = np.arange(0.0, self.length + 0.5 * self.dx, self.dx)
        z = _harmonic_sum(len(x), self.dx, 2 * np.pi * n, phi, amp)
        z -= z[0]  # the road starts level with the approach
        object.__setattr__(self, "_x", x)
        object.__setattr__(self, "_z", z)
        object.__setattr__(self, "_v", np.diff(z) / np.diff(x) * self.speed)

    def profile(self) -> tuple[np.ndarray, np.ndarray]:
        """``(x, z)``: the sampled displacement profile [m]."""
        return self._x.copy(), self._z.copy()

    def _times(self) -> np.ndarray:
        return self.start + self._x / self.speed

    def value(self, t: Any) -> Any:
        """Road velocity ``dz/dt`` at ``t`` (piecewise constant)."""
        tt = np.asarray(t, dtype=float)
        k = np.searchsorted(self._times(), tt, side="right") - 1
        on = (k >= 0) & (k < len(self._v))
        out = np.where(on, self._v[np.clip(k, 0, len(self._v) - 1)], 0.0)
        return out if np.ndim(t) else float(out)

    def displacement(self, t: Any) -> Any:
        """Road height under the tyre at ``t`` (piecewise linear)."""
        return np.interp(
            np.asarray(t, dtype=float), self._times(), self._z, left=0.0, right=float(self._z[-1])
        )

    def breakpoints(self, t0: float, t1: float) -> tuple[float, ...]:
        """The sample times of the profile inside ``[t0, t1]``."""
        ts = self._times()
        return tuple(ts[(ts >= t0) & (ts <= t1)].tolist())

    def generator(self, t: float) -> Generator:
        """Constant velocity until the next profile sample."""
        return _constant_generator(float(self.value(t)))

    def generators(self, ts: Sequence[float]) -> list[Generator | None]:
        """:meth:`generator` at each of ``ts``, the profile looked up once for all.

        Examples
        --------
        >>> road = ISO8608Road("C", speed=10.0, length=5.0, seed=1)
        >>> ts = [0.0, 0.01, 0.2]
        >>> [g[2].tolist() for g in road.generators(ts)] == [
        ...     road.generator(t)[2].tolist() for t in ts]
        True
        """
        return [_constant_generator(float(v)) for v in self.value(np.asarray(ts, dtype=float))]
