"""ISO 8608 road profiles: the harmonic sum against the direct cosine sum and a
long-double sum, the PSD the profile carries, and the flat run-out."""

from __future__ import annotations

import numpy as np
import pytest

from bondpbc.sim.roads import ISO8608Road, _harmonic_sum, iso8608_psd


def _draws(seed: int, n_waves: int = 1000, lo: float = 0.011, hi: float = 2.83):
    rng = np.random.default_rng(seed)  # the road's own draws, in its order
    dn = (hi - lo) / n_waves
    n = lo + (np.arange(n_waves) + rng.random(n_waves)) * dn
    phi = rng.uniform(0.0, 2 * np.pi, n_waves)
    return n, phi, np.sqrt(2.0 * iso8608_psd("C", n) * dn)


@pytest.mark.parametrize("seed", [0, 5])
def test_profile_equals_the_direct_cosine_sum(seed: int) -> None:
    road = ISO8608Road("C", speed=20.0, length=200.0, seed=seed)
    x, z = road.profile()
    n, phi, amp = _draws(seed)
    direct = np.cos(2 * np.pi * np.outer(x, n) + phi) @ amp
    direct -= direct[0]
    assert np.abs(z - direct).max() <= 1e-12 * np.abs(direct).max()


def test_harmonic_sum_within_round_off_of_a_long_double_sum() -> None:
    n, phi, amp = _draws(3)
    dx, samples = 0.05, 4001
    got = _harmonic_sum(samples, dx, 2 * np.pi * n, phi, amp)
    j = np.arange(0, samples, 37)
    pi = np.longdouble("3.14159265358979323846264338327950288")
    xl = j.astype(np.longdouble) * np.longdouble(dx)
    kl = 2 * pi * n.astype(np.longdouble)
    exact = np.cos(np.outer(xl, kl) + phi.astype(np.longdouble)) @ amp.astype(np.longdouble)
    scale = float(np.abs(exact).max())
    # the phases' rounding, as in the direct sum (measured 1.9e-14)
    assert float(np.abs(got[j] - exact).max()) <= 5e-14 * scale


@pytest.mark.parametrize("samples", [1, 31, 32, 33, 100])
def test_harmonic_sum_any_length(samples: int) -> None:
    k, phi, amp = np.array([0.7, 3.1, 9.0]), np.array([0.1, 2.0, -0.5]), np.ones(3)
    x = np.arange(samples) * 0.02
    got = _harmonic_sum(samples, 0.02, k, phi, amp)
    assert got.shape == (samples,)
    assert np.allclose(got, np.cos(np.outer(x, k) + phi) @ amp, rtol=0, atol=1e-13)


def test_profile_variance_is_the_psd_integral_and_the_road_ends_flat() -> None:
    road = ISO8608Road("C", speed=20.0, length=2000.0, seed=1, dx=0.05)
    _, z = road.profile()
    n = np.linspace(0.011, 2.83, 200_001)
    var = float(np.trapezoid(iso8608_psd("C", n), n))
    # a 2 km sample of 1000 harmonics: the variance within 15 % of the PSD's integral
    assert abs(np.var(z) / var - 1.0) < 0.15
    assert road.value(2000.0 / 20.0 + 1.0) == 0.0
