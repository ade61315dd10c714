"""The certified region under actuator saturation (thesis ch. 6, open problem).

For a design with bounded inputs ``lo_i <= u_i <= hi_i``, the largest sublevel set
``{Hd - Hd(x*) <= c}`` of the desired energy on which the law does not saturate (levels
are measured from ``Hd(x*)``; for the quadratic ``Hd`` of LMI / H2 designs it is 0).  Inside it the
closed loop *is* the designed one, so when ``dHd/dt <= 0`` the set is positively
invariant: every solution that starts in it stays in it, never saturates, and keeps the
certificate's guarantees.

Closed form (quadratic ``Hd``, affine law)
------------------------------------------
``Hd = 1/2 (x - x*)^T Pd (x - x*)``, ``u = u* + K (x - x*)``.  On the ellipsoid
``{Hd <= c}`` the extreme of ``K_i (x - x*)`` is ``+- sqrt(2 c K_i Pd^-1 K_i^T)``
(Cauchy-Schwarz in the ``Pd`` metric, attained at ``x - x* = +- Pd^-1 K_i^T t``).  So the
set is saturation-free iff ``|u*_i| + sqrt(2 c K_i Pd^-1 K_i^T) <= u_max,i`` for every
``i``, i.e. (with ``lo, hi`` bounds: the nearer one)

``c* = min_i min(hi_i - u*_i, u*_i - lo_i)^2 / (2 K_i Pd^-1 K_i^T)``.

Its semi-axes are ``sqrt(2 c* / lambda_j(Pd))`` along the eigenvectors of ``Pd``.

Numeric (otherwise)
-------------------
``c* = min Hd(x) - Hd(x*)`` over the saturation boundary ``u_i(x) = hi_i`` or ``lo_i``,
each side minimised by SLSQP from 8 seeded starts uniform in the design's sample box:
"numeric, multi-start, not a bound" (a local minimiser may miss a lower point; the true
``c*`` is at most the value stated).

Largest region of a fixed law
-----------------------------
``c*`` belongs to a design's ``Hd``.  For a linear law the storage function is a choice:
:func:`largest_region` picks the ``Pd`` whose invariant, saturation-free ellipsoid has the
largest volume (an LMI in ``Pd^-1``), with the same law and closed loop.

The closed form and :class:`SaturationRegion` are in
:mod:`bondpbc.designs.saturation_ellipsoid` (re-exported here).

Examples
--------
>>> import numpy as np
>>> r = saturation_level(np.diag([2.0, 8.0]), np.array([[-1.0, -2.0]]), np.zeros(1), [1.0])
>>> round(r.c_star, 6), r.active_input, r.method   # 1 / (2 (1/2 + 4/8))
(0.5, 0, 'closed form')
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import sympy as sp

from bondpbc.designs._cvx import sdp_solver, solve_sdp
from bondpbc.designs.certificate import Certificate, Check
from bondpbc.designs.saturation_ellipsoid import (
    BoundLike,
    SaturationRegion,
    _bounds,
    saturation_level,
)
from bondpbc.errors import DesignError
from bondpbc.expr import as_sympy

__all__ = [
    "LargestRegion",
    "SaturationRegion",
    "ellipsoid_volume",
    "largest_region",
    "saturation_check",
    "saturation_level",
    "saturation_region",
    "with_saturation_entry",
]


def _linear_data(design: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str]] | None:
    """``(Pd, K, u*, input names)`` when ``Hd`` is quadratic and the law affine, else None."""
    from bondpbc.designs.result import Design

    if not isinstance(design, Design):
        res = getattr(design, "lmi", design)  # an H2Result carries its LMIResult
        if not all(hasattr(res, a) for a in ("Pd", "K", "u_star", "inputs")):
            raise DesignError(
                f"saturation_region needs a Design or an LMI/H2 result, not {type(design).__name__}"
            )
        return np.asarray(res.Pd), np.asarray(res.K), np.asarray(res.u_star), list(res.inputs)
    states = list(design.plant.states)
    names = list(design.control_law)
    sub = {sp.Symbol(k, real=True): v for k, v in design.equilibrium.items()}
    hess = sp.hessian(as_sympy(design.Hd, "Hd"), states)
    laws = [as_sympy(design.control_law[n], f"law {n}") for n in names]
    jac = sp.Matrix(laws).jacobian(states)
    if hess.free_symbols & set(states) or jac.free_symbols & set(states):
        return None
    pv = {**{sp.Symbol(k, real=True): v for k, v in design.plant.params.items()}}
    pv.update({sp.Symbol(k, real=True): v for k, v in design.spec.params.items()})
    try:
        Pd = np.array(hess.xreplace(pv).evalf(), dtype=float)
        K = np.array(jac.xreplace(pv).evalf(), dtype=float)
        u = np.array([float(as_sympy(e, "law").xreplace(sub).xreplace(pv)) for e in laws])
    except (TypeError, ValueError):
        return None
    return Pd, K, u, names


def saturation_region(design: Any, bounds: Mapping[str, BoundLike]) -> SaturationRegion:
    """The largest saturation-free sublevel set of ``Hd`` for a design with bounded inputs.

    Parameters
    ----------
    design
        A :class:`~bondpbc.designs.result.Design`, or an LMI / H2 result (``Pd``, ``K``,
        ``u_star``; numbers only, the cheap path).
    bounds
        Control input name -> ``u_max`` (``|u| <= u_max``) or ``(lo, hi)``; every control
        input must be given.

    Returns
    -------
    SaturationRegion
        Closed form for quadratic ``Hd`` and an affine law; otherwise numeric
        (module docstring).

    Examples
    --------
    >>> import sympy as sp
    >>> from bondpbc.designs import design, DesignSpec, LMISynthesis
    >>> from bondpbc.ph.system import PHSystem
    >>> from bondpbc.symbols import sym
    >>> p, q = sym("p"), sym("q")
    >>> pl = PHSystem((p, q), p**2 / 2 + q**2 / 2, sp.Matrix([[0, -1], [1, 0]]),
    ...               sp.zeros(2, 2), sp.Matrix([1, 0]), (sym("F"),))
    >>> d = design(DesignSpec(pl, {"q": 0.5}, LMISynthesis()))
    >>> r = saturation_region(d, {"F": 2.0})
    >>> r.method, bool(r.c_star > 0)
    ('closed form', True)
    """
    lin = _linear_data(design)
    if lin is not None:
        Pd, K, u, names = lin
        missing = [n for n in names if n not in bounds]
        extra = sorted(set(bounds) - set(names))
        if missing or extra:
            raise DesignError(
                f"actuator bounds must name every control input {names}"
                + (f"; missing {missing}" if missing else "")
                + (f"; not control inputs: {extra}" if extra else "")
            )
        return saturation_level(Pd, K, u, [bounds[n] for n in names], names)
    return _numeric_region(design, bounds)


def _numeric_region(design: Any, bounds: Mapping[str, BoundLike]) -> SaturationRegion:
    from scipy.optimize import minimize

    states = list(design.plant.states)
    names = list(design.control_law)
    missing = [n for n in names if n not in bounds]
    if missing or set(bounds) - set(names):
        raise DesignError(f"actuator bounds must name exactly the control inputs {names}")
    bnd = _bounds([bounds[n] for n in names], len(names))
    pv = {sp.Symbol(k, real=True): v for k, v in design.plant.params.items()}
    pv.update({sp.Symbol(k, real=True): v for k, v in design.spec.params.items()})
    Hd = as_sympy(design.Hd, "Hd").xreplace(pv)
    laws = [as_sympy(design.control_law[n], f"law {n}").xreplace(pv) for n in names]
    nmap = {p.integral: p.function for p in getattr(design, "primitives", ())}
    if nmap:  # exact invariants' integrals -> their numeric primitives (as the closed loop)
        from bondpbc.designs.invariants import replace_integrals

        Hd, laws = replace_integrals(Hd, nmap), [replace_integrals(e, nmap) for e in laws]
    f_H = sp.lambdify([states], Hd, "numpy")
    g_H = sp.lambdify([states], [sp.diff(Hd, x) for x in states], "numpy")
    f_u = [sp.lambdify([states], e, "numpy") for e in laws]
    g_u = [sp.lambdify([states], [sp.diff(e, x) for x in states], "numpy") for e in laws]
    xs = np.array([float(design.equilibrium[x.name]) for x in states])
    box = np.array(
        [float(design.spec.box.get(x.name, max(1.0, abs(v)))) for x, v in zip(states, xs)]
    )
    H0 = float(f_H(xs))
    rng = np.random.default_rng(0)
    levels = []
    for i in range(len(names)):
        best = math.inf
        for side in bnd[i]:
            cons = {
                "type": "eq",
                "fun": lambda x, i=i, s=side: float(f_u[i](x)) - s,
                "jac": lambda x, i=i: np.asarray(g_u[i](x), dtype=float),
            }
            for _ in range(8):
                x0 = xs + box * rng.uniform(-1.0, 1.0, len(xs))
                res = minimize(
                    lambda x: float(f_H(x)) - H0,
                    x0,
                    jac=lambda x: np.asarray(g_H(x), dtype=float),
                    constraints=[cons],
                    method="SLSQP",
                )
                if res.success and abs(float(f_u[i](res.x)) - side) <= 1e-6 * max(1.0, abs(side)):
                    best = min(best, float(res.fun))
        levels.append(best)
    i_min = int(np.argmin(levels))
    return SaturationRegion(
        c_star=float(levels[i_min]),
        active_input=i_min if math.isfinite(levels[i_min]) else -1,
        input_name=names[i_min],
        method="numeric, multi-start, not a bound",
        levels=tuple(levels),
        semi_axes=(),
        bounds=bnd,
    )


def saturation_check(region: SaturationRegion, hd_decreasing: bool) -> Check:
    """The certificate entry of a saturation region.

    Holds when ``c* > 0`` and ``dHd/dt <= 0`` holds (then ``{Hd <= c*}`` is positively
    invariant and saturation-free).

    Examples
    --------
    >>> r = saturation_level(np.eye(1), np.array([[-2.0]]), np.zeros(1), [1.0])
    >>> saturation_check(r, True).holds, saturation_check(r, False).holds
    (True, False)
    """
    ok = region.c_star > 0 and hd_decreasing
    why = (
        "positively invariant (dHd/dt <= 0) and saturation-free"
        if ok
        else "NOT certified invariant (dHd/dt <= 0 fails)"
        if region.c_star > 0
        else "empty"
    )
    return Check(
        "saturation region",
        bool(ok),
        f"{region.describe()}: {why}",
        {
            "c_star": region.c_star,
            "active_input": region.input_name or region.active_input,
            "method": region.method,
            "levels": list(region.levels),
            "semi_axes": list(region.semi_axes),
            "bounds": [list(b) for b in region.bounds],
        },
    )


def with_saturation_entry(design: Any, bounds: Mapping[str, BoundLike] | None = None) -> Any:
    """The design with its certificate's ``saturation region`` entry appended.

    ``bounds`` default to ``design.spec.actuator_bounds``.

    Examples
    --------
    >>> import sympy as sp
    >>> from bondpbc.designs import design, DesignSpec, LMISynthesis
    >>> from bondpbc.ph.system import PHSystem
    >>> from bondpbc.symbols import sym
    >>> p, q = sym("p"), sym("q")
    >>> pl = PHSystem((p, q), p**2 / 2 + q**2 / 2, sp.Matrix([[0, -1], [1, 0]]),
    ...               sp.zeros(2, 2), sp.Matrix([1, 0]), (sym("F"),))
    >>> d = with_saturation_entry(design(DesignSpec(pl, {}, LMISynthesis())), {"F": 1.0})
    >>> d.certificate.checks[-1].name
    'saturation region'
    """
    b = bounds if bounds is not None else getattr(design.spec, "actuator_bounds", None)
    if not b:
        return design
    dec = next((c.holds for c in design.certificate.checks if c.name == "dHd/dt <= 0"), False)
    check = saturation_check(saturation_region(design, b), dec)
    return replace(design, certificate=Certificate((*design.certificate.checks, check)))


@dataclass(frozen=True)
class LargestRegion:
    """A storage function chosen for the largest certified region of a fixed linear law.

    Attributes
    ----------
    design
        The IDA-PBC data with that ``Pd`` (:class:`~bondpbc.designs.lmi.LMIResult`;
        ``Rd = -sym((A + G K) Pd^-1) >= 0``, matching exact, the law unchanged).
    region
        Its :class:`SaturationRegion` (``c* = 1/2``: the ellipsoid ``dx^T Pd dx <= 1``).
    volume
        Volume of ``{Hd <= c*}`` in the plant's coordinates.
    status
        Solver status.
    """

    design: Any
    region: SaturationRegion
    volume: float
    status: str


def ellipsoid_volume(Pd: np.ndarray, c: float) -> float:
    """Volume of ``{1/2 dx^T Pd dx <= c}``.

    Examples
    --------
    >>> round(ellipsoid_volume(np.eye(2), 0.5), 6)   # the unit disc
    3.141593
    """
    n = Pd.shape[0]
    unit = math.pi ** (n / 2) / math.gamma(n / 2 + 1)
    sign, logdet = np.linalg.slogdet(np.asarray(Pd, dtype=float) / (2.0 * c))
    if sign <= 0 or not math.isfinite(c) or c <= 0:
        return math.inf if math.isinf(c) else 0.0
    return float(unit * math.exp(-0.5 * logdet))


def largest_region(
    A: np.ndarray,
    G: np.ndarray,
    K: np.ndarray,
    x_star: np.ndarray,
    u_star: np.ndarray,
    bounds: Sequence[BoundLike],
    *,
    names: Sequence[str] = (),
    states: Sequence[str] = (),
    scaling: np.ndarray | None = None,
    solver: str | None = None,
) -> LargestRegion:
    """For a fixed law ``u = u* + K dx``: the ``Pd`` whose certified region is largest.

    ``max log det X`` over ``X = Pd^-1 > 0`` subject to ``(A + G K) X + X (A + G K)^T <= 0``
    (``Hd = 1/2 dx^T Pd dx`` decreases: the ellipsoid is invariant) and
    ``K_i X K_i^T <= room_i^2`` (no saturation on ``dx^T Pd dx <= 1``): the classic
    maximum-volume invariant ellipsoid (Boyd et al., *LMIs in System and Control Theory*,
    1994, ch. 5), linear in ``X`` because ``K`` is fixed.  The law, and so the closed
    loop, are unchanged; only the certificate's storage function is chosen.  ``scaling``
    (``x = diag(scaling) z``, e.g. ``H2Problem.scaling``) conditions the solve; default
    ``1 / max_i |K_ij|`` per state.

    Examples
    --------
    >>> A = np.array([[0.0, -1.0], [1.0, 0.0]]); G = np.array([[1.0], [0.0]])
    >>> r = largest_region(A, G, np.array([[-1.0, -1.0]]), np.zeros(2), np.zeros(1), [1.0])
    >>> round(r.region.c_star, 6), bool(r.design.min_eig_Rd >= -1e-9)
    (0.5, True)
    """
    import cvxpy as cp

    from bondpbc.designs.lmi import from_factors

    K = np.atleast_2d(np.asarray(K, dtype=float))
    u_star = np.atleast_1d(np.asarray(u_star, dtype=float))
    bnd = _bounds(bounds, K.shape[0])
    n = A.shape[0]
    Acl = A + G @ K
    # scale to comparable state magnitudes (volume ratios are unchanged by a fixed scaling)
    s = (
        1.0 / np.maximum(np.abs(K).max(axis=0), 1e-12)
        if scaling is None
        else np.asarray(scaling, dtype=float)[:n]
    )
    S, Si = np.diag(s), np.diag(1.0 / s)
    Az, Kz = Si @ Acl @ S, K @ S
    X = cp.Variable((n, n), symmetric=True)
    L = Az @ X + X @ Az.T
    cons = [X >> 1e-12 * np.eye(n), (L + L.T) / 2 << 0]
    for i, (lo, hi) in enumerate(bnd):
        room = min(hi - u_star[i], u_star[i] - lo)
        if room <= 0:
            raise DesignError(f"input {i}: u* = {u_star[i]:.6g} is outside [{lo:g}, {hi:g}]")
        cons.append(Kz[i] @ X @ Kz[i] <= room**2)
    prob = cp.Problem(cp.Maximize(cp.log_det(X)), cons)
    chosen = sdp_solver(solver)
    solve_sdp(prob, chosen)
    if X.value is None:
        raise DesignError(f"largest_region: no invariant ellipsoid (solver status {prob.status})")
    Xz = (X.value + X.value.T) / 2
    Yz = Kz @ Xz
    lmi = from_factors(
        A,
        G,
        S,
        Xz,
        Yz,
        np.asarray(x_star, dtype=float),
        u_star,
        status=str(prob.status),
        solver=chosen,
        states=tuple(states),
        inputs=tuple(names),
    )
    region = saturation_level(lmi.Pd, K, u_star, bounds, names)
    return LargestRegion(lmi, region, ellipsoid_volume(lmi.Pd, region.c_star), str(prob.status))
