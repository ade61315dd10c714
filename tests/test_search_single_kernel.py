"""The compiled one-gain certificate against the batched one, on thousands of gains.

:func:`bondpbc.search.single.certify_gain` runs every check but the eigenvalues' in
:func:`bondpbc.search._single_kernel.checks_hold` (its own Lyapunov solve and
factorisations: other rounding than numpy's LAPACK).  Its verdict and first failing
check must be :func:`bondpbc.search.families.certify`'s on gains certified and not, far
from and near the optimisers' region, and its eigenvalues numpy's bits; the numpy path
(:func:`bondpbc.search.single._certify_gain_numpy`, plants past ``MAX_STATES``) too.
"""

from __future__ import annotations

import warnings
from dataclasses import replace

import numpy as np
import pytest

from bondpbc.search._single_kernel import CHECK_NAMES, checks_hold
from bondpbc.search.families import TOL, StateFeedbackFamily, certify, linear_plant
from bondpbc.search.single import _certify_gain_numpy, certify_gain


def _gains(seed: int) -> np.ndarray:
    """Around an H2-like gain at three spreads, wide random ones, and degenerate rows."""
    rng = np.random.default_rng(seed)
    k0 = np.array([-0.0025, 0.012, 3.0, 30.0])
    near = [k0 * (1 + s * rng.standard_normal((600, 4))) for s in (0.3, 1.0, 3.0)]
    wide = rng.standard_normal((600, 4)) * np.array([0.01, 0.05, 50.0, 100.0])
    odd = np.array([np.zeros(4), [0, 0, -50.0, 0], np.full(4, np.nan), np.full(4, np.inf)])
    return np.concatenate([*near, wide, odd])


@pytest.mark.parametrize("plant", ["quarter_car", "quarter_car_table51"])
def test_compiled_certificate_is_the_batched_one(plant: str) -> None:
    lp = linear_plant(plant)
    Ks = _gains(11)
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # trsyl's near-singular notices
        cert = certify(lp, *StateFeedbackFamily(lp).matrices(Ks))
    held = 0
    for i, K in enumerate(Ks):
        holds, eig = certify_gain(lp, K)
        assert holds == bool(cert.holds[i]), (i, K.tolist(), str(cert.failed[i]))
        if holds:
            held += 1
            assert np.array_equal(eig, cert.eigenvalues[i : i + 1])
        elif np.isfinite(K).all():
            code = checks_hold(lp.A, lp.Bu, K, lp.Q, np.ascontiguousarray(lp.G_perp), TOL)
            assert (CHECK_NAMES[code] or "eigenvalues") == str(cert.failed[i])
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            ref, ref_eig = _certify_gain_numpy(lp, K)
        assert ref == holds and (not holds or np.array_equal(ref_eig, eig))
    # both verdicts occur in quantity (the comparison is not vacuous)
    assert 0.2 * len(Ks) < held < 0.8 * len(Ks)
    assert {"Hd Hessian > 0 at x*", "Jd skew"} <= set(cert.failed.tolist())


def test_the_compiled_checks_fail_as_the_batched_ones_on_a_wrong_annihilator() -> None:
    # G_perp + 1 no longer annihilates Bu: G_perp (FP - A) = G_perp Bu k is not zero for
    # k != 0, so the matching check fails (batched and compiled alike); at k = 0 it holds
    lp = linear_plant("quarter_car")
    bad = replace(lp, G_perp=lp.G_perp + 1.0)
    fam = StateFeedbackFamily(bad)
    for k, expect in ((np.zeros(4), ""), (np.array([0.0, 0.0, 0.5, 0.0]), "matching")):
        code = checks_hold(bad.A, bad.Bu, k, bad.Q, np.ascontiguousarray(bad.G_perp), TOL)
        cert = certify(bad, *fam.matrices(k[None]))
        assert CHECK_NAMES[code] == str(cert.failed[0]) == expect
        assert certify_gain(bad, k)[0] == bool(cert.holds[0]) == (expect == "")


@pytest.mark.parametrize("which", ["appendix", "table51"])
def test_the_optimisers_h2_objective_is_output_norms_to_the_bit(which: str) -> None:
    from bondpbc.cases.suspension_baselines import h2_comfort_problem
    from bondpbc.designs.h2_problem import output_norms
    from bondpbc.search.generators import _h2_objective

    pr = h2_comfort_problem(which)
    lp = linear_plant("quarter_car" if which == "appendix" else "quarter_car_table51")
    Ks = _gains(5)[:1200]
    stable = [K for K in Ks if certify_gain(lp, K)[0]]
    assert len(stable) > 300
    for K in stable:
        assert _h2_objective(pr, K[None]) == output_norms(pr, K[None])["objective"]
