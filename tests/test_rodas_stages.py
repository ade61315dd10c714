"""The compiled RODAS runs its six stages in one loop over coefficient tables
(``sim._numba``: ``TA``, ``CK``, ``TC``, ``TD``); every accepted step must be the step of
the written-out method (Hairer & Wanner's ``rodas.f``, METH = 1), recomputed here in
numpy from the named coefficients of ``sim._rodas_tab``, stage by stage.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

from bondpbc.sim import _rodas_tab as T
from bondpbc.sim._interp import program_kernel
from bondpbc.sim._solver_cache import _rodas

t = sp.Symbol("t")
X, U, P = sp.IndexedBase("X"), sp.IndexedBase("U"), sp.IndexedBase("P")
# a stiff-ish, non-autonomous nonlinear system (df/dt != 0 exercises the D-terms)
F = [-(X[0] ** 3) + X[1] + sp.sin(3 * t), -20 * X[1] + X[0] * X[1] - sp.cos(t) * X[0]]
FX = sp.Matrix(F).jacobian([X[0], X[1]])
FT = [sp.diff(e, t) for e in F]
f_np = sp.lambdify([t, X], F, "numpy")
fx_np = sp.lambdify([t, X], FX, "numpy")
ft_np = sp.lambdify([t, X], FT, "numpy")


def _run(x0: np.ndarray, t_end: float, rtol: float) -> tuple[int, np.ndarray, np.ndarray]:
    k = program_kernel([t, X, U, P], [F + FT, list(FX), [], F], npar=0)
    n = len(x0)
    tout = np.linspace(0.0, t_end, 21)
    out = np.zeros((len(tout), n))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = _rodas()(
            k,
            0,
            0,
            np.zeros(0, dtype=np.int64),
            np.array([0.0, t_end]),
            np.ascontiguousarray(k.params(np.zeros((1, 0)))),
            np.zeros((1, 0, 0)),
            np.zeros((1, 0, 0)),
            np.zeros((1, 0)),
            np.zeros(0),
            np.zeros(0),
            x0,
            tout,
            rtol,
            rtol * 1e-3,
            0.0,
            100000,
            1e150,
            out,
        )
    status, nd, dense = res[0], res[6], res[7]
    return status, dense[:nd], out


def _written_out_step(tt: float, h: float, y: np.ndarray) -> tuple[np.ndarray, ...]:
    """One RODAS step, the six stages written out (rodas.f, METH = 1)."""
    n = len(y)
    J = np.array(fx_np(tt, y), dtype=float)
    ft = np.array(ft_np(tt, y), dtype=float)
    W = np.eye(n) / (T.GAM * h) - J

    def f(s: float, z: np.ndarray) -> np.ndarray:
        return np.array(f_np(s, z), dtype=float)

    sol = np.linalg.solve
    k1 = sol(W, f(tt, y) + h * T.D1 * ft)
    k2 = sol(W, f(tt + T.C2 * h, y + T.A21 * k1) + h * T.D2 * ft + T.C21 * k1 / h)
    y3 = y + T.A31 * k1 + T.A32 * k2
    k3 = sol(W, f(tt + T.C3 * h, y3) + h * T.D3 * ft + (T.C31 * k1 + T.C32 * k2) / h)
    y4 = y + T.A41 * k1 + T.A42 * k2 + T.A43 * k3
    r4 = (T.C41 * k1 + T.C42 * k2 + T.C43 * k3) / h
    k4 = sol(W, f(tt + T.C4 * h, y4) + h * T.D4 * ft + r4)
    y5 = y + T.A51 * k1 + T.A52 * k2 + T.A53 * k3 + T.A54 * k4
    k5 = sol(W, f(tt + h, y5) + (T.C51 * k1 + T.C52 * k2 + T.C53 * k3 + T.C54 * k4) / h)
    y6 = y5 + k5
    r6 = (T.C61 * k1 + T.C62 * k2 + T.C63 * k3 + T.C64 * k4 + T.C65 * k5) / h
    ke = sol(W, f(tt + h, y6) + r6)
    c3 = T.D21 * k1 + T.D22 * k2 + T.D23 * k3 + T.D24 * k4 + T.D25 * k5
    c4 = T.D31 * k1 + T.D32 * k2 + T.D33 * k3 + T.D34 * k4 + T.D35 * k5
    return y6 + ke, c3, c4


def test_every_step_is_the_written_out_method() -> None:
    status, dense, _ = _run(np.array([1.5, -0.5]), 2.0, 1e-6)
    assert status == 0
    assert len(dense) > 10  # many steps, accepted after rejections or not
    n = 2
    for row in dense:
        tt, h, y = row[0], row[1], row[2 : 2 + n]
        ynew, c3, c4 = _written_out_step(tt, h, y)
        # the in-house LU against numpy's: rounding only
        np.testing.assert_allclose(row[2 + n : 2 + 2 * n], ynew, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(row[2 + 2 * n : 2 + 3 * n], c3, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(row[2 + 3 * n : 2 + 4 * n], c4, rtol=1e-9, atol=1e-12)
    # consecutive steps join: each starts where the last ended
    np.testing.assert_array_equal(dense[1:, 2 : 2 + n], dense[:-1, 2 + n : 2 + 2 * n])


@pytest.mark.parametrize("rtol", [1e-6, 1e-9])
def test_solution_matches_an_independent_integrator(rtol: float) -> None:
    x0 = np.array([1.5, -0.5])
    status, _, out = _run(x0, 2.0, rtol)
    assert status == 0
    tout = np.linspace(0.0, 2.0, 21)
    ref = solve_ivp(
        lambda s, z: f_np(s, z),
        (0.0, 2.0),
        x0,
        method="Radau",
        t_eval=tout,
        rtol=1e-12,
        atol=1e-14,
    )
    assert ref.success
    err = np.abs(out - ref.y.T).max()
    assert err < 200 * rtol, err  # the error of a tolerance-controlled 4th-order method


def test_the_helpers_compiled_into_rodas_are_stamped_in_numba_py() -> None:
    """numba keys the on-disk cache of ``rodas`` on ``_numba.py``'s content alone, yet
    ``_rodas_field.py`` and ``_rodas_tab.py`` are compiled into it: an edit there must
    change ``_numba.py`` too (its ``_HELPERS_SHA256``), or every cache keeps loading the
    integrator compiled from the old helpers."""
    import hashlib
    from pathlib import Path

    import bondpbc.sim._numba as integrator

    here = Path(integrator.__file__).parent
    h = hashlib.sha256()
    for name in integrator._HELPERS:
        h.update((here / name).read_bytes())
    assert h.hexdigest() == integrator._HELPERS_SHA256, (
        f"{', '.join(integrator._HELPERS)} changed: set _HELPERS_SHA256 in _numba.py to "
        f"{h.hexdigest()!r}"
    )
