"""Building a design's :class:`~bondpbc.designs.certificate.Certificate`.

Beside it: :mod:`bondpbc.designs.symbolic_zero` (``tidy``, ``freeze``: canonical forms and
exact-zero tests) and :mod:`bondpbc.designs.numeric_context` (:class:`Numeric`: values,
the sample box); both re-exported here.

Checks, in order: ``Jd skew``; ``Rd symmetric >= 0``; ``invariants`` (``K dxi = 0`` per
invariant, ``K = g_perp (Jd - Rd)``); ``matching`` (every row of
``g_perp ([Ja - Ra] dH + [Jd - Rd] dHa)``, residual per row); ``matching: closed loop =
(Jd - Rd) dHd`` (the plant with the law minus ``(Jd - Rd) dHd + g_d d``); ``dHd(x*) = 0``;
``Hd Hessian > 0 at x*``; ``closed-loop stability at x*`` (linearised closed loop at
``x*``, its largest real eigenvalue stated, all ``Re < 0``); ``dHd/dt <= 0`` (along the
closed loop: derived exactly when the loop matches with a constant ``Rd >= 0``, the exact
maximum on the box when ``dHd/dt`` is a quadratic form in the states, else sampled and
said so); then the method's own checks.

A residual is "exactly zero" when its expansion (or rational cancellation) is 0; otherwise
it is evaluated on 256 points drawn uniformly (seed 0) in the box ``x* +- half-width`` (plus
``x*``) and the check holds when that sampled maximum is below ``1e-9`` relative to the size
of the terms; the detail says "sampled".  ``cancel`` is not attempted on a row that is
clearly nonzero at one box point (its value there above ``1e-6`` of the sum of its terms'
magnitudes: no identity hides behind round-off that large), since it could only say "not
zero".

Speed (issues 9, 11): the Jacobian of the closed loop and the Hessian of ``Hd`` at ``x*``
are numbers from forward-mode differentiation (:mod:`bondpbc.designs.jet`, the symbolic
``jacobian`` only as a fallback); the sampled values come from
:mod:`bondpbc.designs.numeval` (the expression graph evaluated once in numpy, no
``lambdify`` printing); each residual is expanded once.  Shortcuts that cannot change a
verdict or a text (``tests/test_engine_speed_identity.py`` holds each against the route
it replaces, and whole designs with all of them off): a sampled row's verdict is taken
from the rough size of its terms (:meth:`Numeric.rough_max_abs_many`: no substitution,
no expansion) when the residual is tenfold clear of the threshold either way, the tidy
size only nearer (:func:`_held`); the ``cancel`` screen evaluates the terms with the
parameters as numbers beside the point; an exact zero without floats is proved by its
expanded numerator before ``cancel``; ``Numeric.numeric`` and ``gradient`` remember
what they derived; a residual is printed once.

Examples
--------
>>> import sympy as sp
>>> from bondpbc.designs.checks import tidy
>>> from bondpbc.symbols import sym
>>> x = sym("x")
>>> tidy((x + 1) ** 2 - x**2)
2*x + 1
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np
import sympy as sp

from bondpbc.designs.certificate import MATCHING_LOOP, STABILITY, Certificate, Check
from bondpbc.designs.hdot import _hdot_check as _hdot_check  # re-exported (tests)
from bondpbc.designs.hdot import box_max_quadratic
from bondpbc.designs.matching import gradient, matching_rows
from bondpbc.designs.numeric_context import _SAMPLES, Numeric
from bondpbc.designs.point_checks import (
    hessian_check,
    linear_stability,
    skew_check,
    stationary_check,
)
from bondpbc.designs.symbolic_zero import (
    _cancels_unless_clear,
    _expanded,
    _tidy_frozen,
    printed,
    tidy,
)
from bondpbc.designs.symbolic_zero import freeze as freeze  # re-exported
from bondpbc.ph.system import PHSystem
from bondpbc.symbols import sym

_REL = 1e-9

__all__ = [
    "MATCHING_LOOP",
    "STABILITY",
    "Certificate",
    "Check",
    "Numeric",
    "box_max_quadratic",
    "certificate",
    "rows",
    "tidy",
]


def rows(
    g_perp: sp.Matrix,
    Ja: sp.Matrix,
    Ra: sp.Matrix,
    Jd: sp.Matrix,
    Rd: sp.Matrix,
    dH: sp.Matrix,
    dHa: sp.Matrix,
    states: Sequence[sp.Symbol] | None = None,
    w: sp.MatrixBase | None = None,
) -> list[sp.Expr]:
    """Matching rows, tidied; ``w``: ``(Ja - Ra) dH + (Jd - Rd) dHa`` when the caller has
    it (the rows are then ``g_perp w``, the same product).

    Examples
    --------
    >>> import sympy as sp
    >>> Z = sp.zeros(1, 1)
    >>> rows(sp.Matrix([[1]]), Z, Z, Z, Z, sp.Matrix([1]), sp.Matrix([1]))
    [0]
    """
    out = []
    found = matching_rows(g_perp, Ja, Ra, Jd, Rd, dH, dHa) if w is None else sp.Matrix(g_perp) * w
    for e in found:
        row, frozen = _tidy_frozen(e, states)
        _remember_frozen(row, frozen)
        out.append(row)
    return out


#: tidied matching row -> its frozen expansion (:func:`rows` made it; the certificate's
#: residual check then does not expand the row again); bounded, cleared when full
_FROZEN: dict[sp.Expr, sp.Expr] = {}


def _remember_frozen(row: sp.Expr, frozen: sp.Expr) -> None:
    if len(_FROZEN) >= 256:
        _FROZEN.clear()
    _FROZEN[row] = frozen


def _residual_check(
    name: str,
    exprs: Sequence[sp.Expr],
    ctx: Numeric,
    label: str,
    size: Sequence[sp.Expr] | Callable[[], Sequence[sp.Expr]] | None = None,
    frozen_forms: Sequence[sp.Expr] | None = None,
) -> Check:
    """Per row: exactly 0 (expansion, then ``cancel``), else its sampled max on the box
    against ``1e-9`` of the size of the terms (``size`` rows, or a function giving them,
    called only when a row is sampled; else 1).

    A row that expansion leaves is tried with ``cancel`` unless it is clearly nonzero at
    one box point (:func:`_cancels_unless_clear`).  ``frozen_forms`` are the rows'
    :func:`_expanded` forms when the caller has them (:func:`_tidy_frozen`); a ``size``
    row is tidied only where its row is not exactly 0."""
    frozen = {
        i: (frozen_forms[i] if frozen_forms is not None else _FROZEN.get(e) or _expanded(e))
        for i, e in enumerate(exprs)
        if e != 0
    }
    nonzero = [
        i for i, f in frozen.items() if f != 0 and not _cancels_unless_clear(exprs[i], f, ctx)
    ]
    maxima = dict(zip(nonzero, ctx.max_abs_many([exprs[i] for i in nonzero]), strict=True))
    sizes = size() if callable(size) and maxima else size  # built only when a row is sampled
    if sizes and not callable(sizes):
        verdicts = _held(maxima, sizes, ctx)
    else:
        verdicts = {i: m <= _REL for i, m in maxima.items()}
    parts, data, ok = [], [], True
    for i, e in enumerate(exprs):
        if i not in maxima:
            parts.append(f"{label} {i + 1}: 0 (exact)")
            data.append({"row": i + 1, "residual": "0", "max_abs": 0.0})
            continue
        m = maxima[i]
        held = bool(verdicts[i])
        ok = ok and held
        text = printed(e)  # printed once: a large residual prints slowly (as_dict again)
        parts.append(f"{label} {i + 1}: {text} (sampled max |.| = {m:.3e} on the box)")
        data.append({"row": i + 1, "residual": text, "max_abs": m})
    box = ", ".join(f"{x}: [{a:.4g}, {b:.4g}]" for x, (a, b) in ctx.box.items())
    pts = f" ({_SAMPLES + 1} points, seed 0)" if maxima else ""
    return Check(name, ok, "; ".join(parts) + f"; box {box}{pts}", data)


#: a row's verdict is taken from the rough size of its terms
#: (:meth:`Numeric.rough_max_abs_many`) when its residual is this factor clear of the
#: threshold that size gives; nearer, the size is tidied and sampled exactly
_MARGIN = 10.0


def _held(maxima: Mapping[int, float], size: Sequence[sp.Expr], ctx: Numeric) -> dict[int, bool]:
    """Per sampled row ``i``: ``maxima[i] <= 1e-9 max(1, ref_i)`` with ``ref_i`` the sampled
    max of ``|size[i]|`` tidied (the check's rule).

    The tidy form and the rough one (the row as it stands, the parameters as numbers) are
    the same function, so their sampled maxima agree up to round-off; where the residual
    is a factor :data:`_MARGIN` clear of the rough threshold on either side, the exact
    threshold gives the same verdict (unless round-off alone moved the size tenfold) and
    the tidy form is not built.  Rows nearer the threshold, or whose rough size is not a
    finite number (a division by zero that ``tidy`` cancels), take the exact route."""
    rough = dict(zip(maxima, ctx.rough_max_abs_many([size[i] for i in maxima]), strict=True))
    out: dict[int, bool] = {}
    for i, m in maxima.items():
        lim = _REL * max(1.0, rough[i])
        if np.isfinite(lim) and np.isfinite(m):
            if m * _MARGIN <= lim:
                out[i] = True
            elif m > _MARGIN * lim:
                out[i] = False
    near = [i for i in maxima if i not in out]
    exact = ctx.max_abs_many([tidy(size[i], ctx.states) for i in near])
    for i, ref in zip(near, exact, strict=True):
        out[i] = bool(maxima[i] <= _REL * max(1.0, ref))
    return out


def _jacobian_at_star(exprs: sp.Matrix, ctx: Numeric) -> np.ndarray:
    """The Jacobian of ``exprs`` with respect to the states at ``x*``, by forward-mode
    differentiation (:mod:`bondpbc.designs.jet`: each node once, no symbolic
    derivative); symbolic ``jacobian`` then ``at_star`` where a node is not covered."""
    from bondpbc.designs.jet import JetUnsupported, value_and_jacobian

    point = [float(ctx.center.get(x, 0.0)) for x in ctx.states]
    try:
        return value_and_jacobian([ctx.numeric(e) for e in exprs], ctx.states, point)[1]
    except (JetUnsupported, ArithmeticError, TypeError, ValueError):  # then the symbolic way
        return ctx.at_star(sp.Matrix(exprs).jacobian(sp.Matrix(ctx.states)))


def certificate(
    *,
    plant: PHSystem,
    ctx: Numeric,
    g_perp: sp.Matrix,
    Jd: sp.Matrix,
    Rd: sp.Matrix,
    Ja: sp.Matrix,
    Ra: sp.Matrix,
    K: sp.Matrix,
    xi: Sequence[sp.Expr],
    Ha: sp.Expr,
    Hd: sp.Expr,
    law: Mapping[str, sp.Expr],
    x_star: Mapping[sp.Symbol, sp.Expr],
    primitives: Sequence[Any],
    extra: Sequence[Check],
    mrows: Sequence[sp.Expr],
) -> Certificate:
    """All checks of a design (see the module docstring).

    Examples
    --------
    >>> from bondpbc.designs import design, load_spec
    >>> c = design(load_spec("quarter_car_thesis")).certificate
    >>> [x.name for x in c.checks][:4]
    ['Jd skew', 'Rd symmetric >= 0', 'invariants', 'matching']
    """
    states = plant.states
    out: list[Check] = []
    out.append(skew_check("Jd skew", "Jd", Jd))
    asym = (Rd - Rd.T).applyfunc(sp.expand)
    bad = [
        f"Rd[{i + 1},{j + 1}] = {Rd[i, j]} but Rd[{j + 1},{i + 1}] = {Rd[j, i]}"
        for i in range(Rd.rows)
        for j in range(i + 1, Rd.cols)
        if asym[i, j] != 0
    ]
    rd_points = ctx.points(Rd)
    mins = [float(np.linalg.eigvalsh((p + p.T) / 2)[0]) for p in rd_points]
    scale = max([1.0] + [float(np.abs(p).max()) for p in rd_points])
    psd = bool(min(mins) >= -1e-9 * scale)
    detail = ("symmetric" if not bad else "NOT symmetric: " + "; ".join(bad)) + (
        f"; min eigenvalue of the symmetric part {min(mins):.6g}"
    )
    out.append(Check("Rd symmetric >= 0", (not bad) and psd, detail))
    if xi:
        pairs = [_tidy_frozen(e, states) for x in xi for e in (K * gradient(x, states))]
        res, fz = [a for a, _ in pairs], [b for _, b in pairs]
        out.append(_residual_check("invariants", res, ctx, "K dxi row", None, fz))
    dH, dHa = gradient(plant.H, states), gradient(Ha, states)

    def size() -> list[sp.Expr]:  # the rows' terms: built only when a row is sampled
        return list(g_perp * (Jd - Rd) * dHa)

    out.append(_residual_check("matching", mrows, ctx, "row", size))
    subs = {sym(k): v for k, v in law.items()}
    subs.update(plant.held_values())  # constant sources at their held values
    f_cl = sp.Matrix(plant.rhs()).subs(subs)
    dist = plant.indices("disturbance")
    g_d = (
        sp.Matrix.hstack(*[sp.Matrix(plant.g[:, i]) for i in dist])
        if dist
        else sp.zeros(plant.n, 0)
    )
    d = sp.Matrix([plant.inputs[i] for i in dist]) if dist else sp.zeros(0, 1)
    dHd = gradient(Hd, states)
    target = (Jd - Rd) * dHd + (g_d * d if dist else sp.zeros(plant.n, 1))
    pairs = [_tidy_frozen(e, states) for e in (f_cl - target)]
    diff = [a for a, _ in pairs]
    ctx_d = replace(ctx, param_values={**ctx.param_values, **{u: 0.0 for u in d}})
    out.append(
        _residual_check(MATCHING_LOOP, diff, ctx_d, "state", list(target), [b for _, b in pairs])
    )
    gscale = max(1.0, float(np.max(np.abs(ctx.at_star(dH)))))
    out.append(stationary_check("dHd(x*) = 0", "dHd(x*)", ctx.at_star(dHd)[:, 0], gscale))
    Hn = _jacobian_at_star(dHd, ctx)  # the Hessian of Hd: the Jacobian of dHd
    out.append(hessian_check("Hd Hessian > 0 at x*", Hn))
    f0 = f_cl.subs({u: 0 for u in d})
    lam, top, stable = linear_stability(_jacobian_at_star(f0, ctx))
    out.append(
        Check(
            STABILITY,
            stable,
            f"max Re(eigenvalue) = {top:.6g} "
            f"({'stable' if top < 0 else 'NOT stable'}); linearised closed loop at x*: "
            f"{np.array2string(np.sort_complex(lam), precision=6)}",
            [[float(z.real), float(z.imag)] for z in lam],
        )
    )
    loop = next(c for c in out if c.name == MATCHING_LOOP)
    loop_exact = all(d["max_abs"] == 0.0 for d in loop.data)
    rd_const = not (Rd.free_symbols & set(states))
    if loop_exact and rd_const and out[1].holds:
        # closed loop = (Jd - Rd) dHd exactly, so dHd/dt = -dHd^T Rd dHd <= 0 as Rd >= 0
        out.append(
            Check(
                "dHd/dt <= 0",
                True,
                "dHd/dt = -dHd^T Rd dHd (closed loop exactly (Jd - Rd) dHd) and Rd >= 0",
            )
        )
    else:
        out.append(_hdot_check(dHd, f0, ctx))
    for p in primitives:
        out.append(Check("numeric invariant", True, p.describe(), {"error_bound": p.error_bound}))
    from bondpbc.designs.authority import authority_check

    out.append(authority_check(plant, law, ctx))
    out.extend(extra)
    return Certificate(tuple(out))
