"""The certificate's control-authority check: the law is finite and ``g`` has full rank.

A matching closed loop says nothing about whether the input can produce it: where the
control columns ``g_c(x)`` lose rank (``g(x*) = 0``, say) the law ``u = g_+ (...)``
divides by zero, and a simulation from inside the box meets ``u = inf``.  The check
evaluates ``g_c`` and the law at ``x*`` and on the sample box of
:class:`~bondpbc.designs.checks.Numeric`; it fails, naming the point, where ``g_c`` has
rank below the number of control inputs or the law is not finite.

Examples
--------
>>> from bondpbc.designs import design, load_spec
>>> c = design(load_spec("quarter_car_thesis")).certificate
>>> next(x for x in c.checks if x.name == "control authority").holds
True
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import sympy as sp

from bondpbc.designs.certificate import Check
from bondpbc.ph.system import PHSystem


def _point(states: tuple[sp.Symbol, ...], p: np.ndarray) -> str:
    return "{" + ", ".join(f"{x.name}: {v:.6g}" for x, v in zip(states, p, strict=True)) + "}"


def _finite_everywhere(exprs: list[sp.Expr], states: tuple[sp.Symbol, ...], pts: Any) -> bool:
    """Whether every expression is a finite real number at every point (False also when
    they cannot be evaluated so: the caller then evaluates them with ``lambdify``)."""
    from bondpbc.designs.numeval import evaluate

    if not exprs:
        return True
    if set().union(*[e.free_symbols for e in exprs]) - set(states):
        return False
    try:
        got = evaluate(exprs, states, pts)
    except (ArithmeticError, TypeError, ValueError, NameError):
        return False
    return all(
        np.isrealobj(v) and bool(np.all(np.isfinite(np.asarray(v, dtype=float)))) for v in got
    )


def authority_check(plant: PHSystem, law: Mapping[str, sp.Expr], ctx: Any) -> Check:
    """``rank g_c = m_c`` and a finite law at ``x*`` and on the sample box.

    Parameters
    ----------
    plant
        The PH plant.
    law
        Control-input name -> feedback law.
    ctx
        The design's :class:`~bondpbc.designs.checks.Numeric` context (centred at ``x*``).

    Returns
    -------
    Check
        Named ``"control authority"``; its detail names the first point where the rank
        drops or the law is not finite, and ``data`` holds the smallest singular value
        of ``g_c`` over the points.

    Examples
    --------
    >>> import sympy as sp
    >>> from bondpbc.designs.checks import Numeric
    >>> from bondpbc.symbols import sym
    >>> x, y, u = sym("x"), sym("y"), sym("u")
    >>> plant = PHSystem((x, y), (x**2 + y**2) / 2, sp.zeros(2, 2), sp.zeros(2, 2),
    ...                  sp.Matrix([x, 0]), (u,))
    >>> ctx = Numeric((x, y), {"x": x, "y": y}, {}, center={x: 0.0, y: 0.0})
    >>> c = authority_check(plant, {"u": 2 * (y - x) / x}, ctx)
    >>> c.holds, c.detail.split(";")[0]
    (False, 'g_c has rank 0 < 1 at x* {x: 0, y: 0} (the input has no authority there)')
    """
    controls = plant.indices("control")
    states = tuple(plant.states)
    pts = ctx.samples()
    if not controls:
        return Check("control authority", True, "no control inputs")
    gc = sp.Matrix.hstack(*[sp.Matrix(plant.g[:, i]) for i in controls])
    laws = [ctx.numeric(law[plant.inputs[i].name]) for i in controls if plant.inputs[i].name in law]
    m = len(controls)
    ones = np.ones(len(pts))
    # the law is only tested for finiteness: evaluated without lambdify's printing, and
    # printed (lambdify, as g_c) only when a value is not finite, for the detail's numbers
    finite = _finite_everywhere(laws, states, pts)
    exprs = [ctx.numeric(e) for e in gc] + ([] if finite else laws)
    f = sp.lambdify(states, exprs, "numpy")
    with np.errstate(all="ignore"):
        values = [np.asarray(v, dtype=float) * ones for v in f(*pts.T)]
    G = np.stack(values[: gc.rows * m], axis=-1).reshape(len(pts), gc.rows, m)
    U = np.stack(values[gc.rows * m :], axis=-1) if len(values) > gc.rows * m else None
    smallest = np.inf
    for k, p in enumerate(pts):
        where = "x* " if k == 0 else ""
        if not np.all(np.isfinite(G[k])):
            return Check(
                "control authority",
                False,
                f"g_c is not finite at {where}{_point(states, p)}",
                {"min_singular_value": None},
            )
        sv = np.linalg.svd(G[k], compute_uv=False)
        scale = max(1.0, float(np.abs(G[0]).max()))
        smallest = min(smallest, float(sv[-1]))
        rank = int(np.sum(sv > 1e-9 * scale))
        if rank < m:
            return Check(
                "control authority",
                False,
                f"g_c has rank {rank} < {m} at {where}{_point(states, p)} (the input has no "
                "authority there); move x* or shrink the box away from it",
                {"min_singular_value": float(sv[-1])},
            )
        if U is not None and not np.all(np.isfinite(U[k])):
            return Check(
                "control authority",
                False,
                f"the law is not finite at {where}{_point(states, p)} (u = {U[k].tolist()})",
                {"min_singular_value": float(sv[-1])},
            )
    return Check(
        "control authority",
        True,
        f"g_c has full rank {m} and the law is finite at x* and {len(pts) - 1} box points "
        f"(smallest singular value of g_c {smallest:.6g})",
        {"min_singular_value": smallest},
    )
