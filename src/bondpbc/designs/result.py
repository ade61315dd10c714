"""The result of :func:`bondpbc.designs.design`: an immutable :class:`Design`.

Examples
--------
>>> from bondpbc.designs import design, load_spec
>>> d = design(load_spec("quarter_car_thesis"))
>>> d.as_dict()["xi"]
['-alpha*b*q_s + p_s + p_us + q_t']
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import sympy as sp

from bondpbc.designs.certificate import Certificate
from bondpbc.designs.symbolic_zero import printed
from bondpbc.expr import as_sympy
from bondpbc.ph.closed_loop import ClosedLoop
from bondpbc.ph.system import PHSystem

if TYPE_CHECKING:
    from bondpbc.ph.modal import ModalTable


@dataclass(frozen=True)
class Design:
    """A designed (and certified, or not) IDA-PBC controller.

    Attributes
    ----------
    name, method
        Label and method name (``"energy_shaping"``, ``"ida"``, ``"ida_edits"``, ``"lmi"``,
        ``"control_by_interconnection"``).
    spec, plant
        The request and the plant it was run on.
    Jd, Rd, Ja, Ra
        Desired and added interconnection / damping (``Ja = Jd - J``, ``Ra = Rd - R``).
    g_perp, g_plus
        Left annihilator (all ``n - m`` rows) and left inverse of the control columns.
    matching_rows
        ``g_perp ([Ja - Ra] dH + [Jd - Rd] dHa)`` per row with the design's ``Ha``.
    xi, xi_how
        Invariants (may hold an exact ``sympy.Integral``) and how each was obtained.
    primitives
        Numeric primitives behind integrals without closed form.
    Ha, Hd
        Added and desired energy.
    equilibrium
        State name -> numeric ``x*``; ``x_star`` the same, symbolic where solved so.
    u_star, lc
        Control at the equilibrium; equilibrium-assignment coefficients.
    control_law
        Input name -> exact sympy law (the user's when stated, else the derived one).
    closed_loop
        :class:`~bondpbc.ph.closed_loop.ClosedLoop` with the law (integrals replaced by
        their numeric primitives, so it compiles); its ``target`` is the PH system
        ``(Jd, Rd, Hd)`` with the disturbance columns.
    certificate
        Every check (see :mod:`bondpbc.designs.checks`).
    raw
        The method's own result (e.g. ``LMIResult``, ``EditResult``), or ``None``.
    matching_route
        How the particular part of ``Ha`` was found (:mod:`bondpbc.designs.pde`):
        ``"closed form: characteristics + line integral"``, ``"numeric: ..."``, ...
    """

    name: str
    method: str
    spec: Any
    plant: PHSystem
    Jd: sp.Matrix
    Rd: sp.Matrix
    Ja: sp.Matrix
    Ra: sp.Matrix
    g_perp: sp.Matrix
    g_plus: sp.Matrix
    matching_rows: tuple[sp.Expr, ...]
    xi: tuple[sp.Expr, ...]
    xi_how: tuple[str, ...]
    primitives: tuple[Any, ...]
    Ha: sp.Expr
    Hd: sp.Expr
    equilibrium: Mapping[str, float]
    x_star: Mapping[str, sp.Expr]
    u_star: Mapping[str, sp.Expr]
    lc: Mapping[str, sp.Expr]
    control_law: Mapping[str, sp.Expr]
    closed_loop: ClosedLoop
    certificate: Certificate
    raw: Any = field(default=None, compare=False)
    matching_route: str = ""

    def __post_init__(self) -> None:
        for key in ("Jd", "Rd", "Ja", "Ra", "g_perp", "g_plus"):
            object.__setattr__(self, key, sp.ImmutableMatrix(as_sympy(getattr(self, key), key)))
        for key in ("equilibrium", "x_star", "u_star", "lc", "control_law"):
            object.__setattr__(self, key, MappingProxyType(dict(getattr(self, key))))

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready result (issue 3, item 5); expressions in sympy's printed syntax.

        Examples
        --------
        >>> from bondpbc.designs import design, load_spec
        >>> d = design(load_spec("quarter_car_thesis"))
        >>> d.as_dict()["method"], d.as_dict()["certificate"]["holds"]
        ('ida', False)
        """
        return {
            "name": self.name,
            "method": self.method,
            "plant": self.plant.name,
            "states": list(self.plant.state_names),
            "xi": [str(x) for x in self.xi],
            "Ha": str(self.Ha),
            "Hd": str(self.Hd),
            "Jd": [[str(e) for e in row] for row in self.Jd.tolist()],
            "Rd": [[str(e) for e in row] for row in self.Rd.tolist()],
            "g_perp": [[str(e) for e in row] for row in self.g_perp.tolist()],
            "matching_rows": [printed(r) for r in self.matching_rows],  # as its check did
            "control_law": {k: str(v) for k, v in self.control_law.items()},
            "equilibrium": {k: float(v) for k, v in self.equilibrium.items()},
            "u_star": {k: str(v) for k, v in self.u_star.items()},
            "certificate": self.certificate.as_dict(),
        }

    def _repr_html_(self) -> str:
        """Jupyter: the certificate table (:func:`bondpbc.report.notebook.design_html`)."""
        from bondpbc.report.notebook import design_html

        return design_html(self)

    def _repr_latex_(self) -> str:
        """Jupyter: :meth:`to_latex` in display math."""
        from bondpbc.report.notebook import design_latex

        return design_latex(self)

    def summary(self) -> str:
        """Human-readable multi-line summary with the certificate.

        Examples
        --------
        >>> from bondpbc.designs import design, load_spec
        >>> print(design(load_spec("quarter_car_thesis")).summary().splitlines()[0])
        design quarter_car_thesis (ida) on quarter_car: certificate FAILS
        """
        verdict = "holds" if self.certificate.holds else "FAILS"
        lines = [f"design {self.name} ({self.method}) on {self.plant.name}: certificate {verdict}"]
        for x in self.xi:
            lines.append(f"  xi = {x}")
        lines.append(f"  Hd = {self.Hd}")
        for k, v in self.control_law.items():
            lines.append(f"  {k} = {v}")
        lines.append("  x* = " + ", ".join(f"{k} = {v:.6g}" for k, v in self.equilibrium.items()))
        for c in self.certificate.checks:
            lines.append(f"  [{'ok' if c.holds else 'FAIL'}] {c.name}: {c.detail}")
        return "\n".join(lines)

    def modal_table(self) -> ModalTable:
        """Modes of the plant and of the closed loop side by side, both about ``x*``.

        :func:`bondpbc.ph.modal.modal_table` of the plant and the closed loop, which
        carries ``x*`` (``closed_loop.equilibrium``): the plant with its inputs at the
        law's values there (``u*``, gains substituted) and held sources at their values,
        the loop at ``x*`` with disturbances at 0 (issue 9, item 5).  The table's
        ``about`` names the point.

        Raises
        ------
        ParameterError
            When the law does not evaluate to a number at ``x*``.

        Examples
        --------
        >>> from bondpbc.designs import design, load_spec
        >>> t = design(load_spec("maglev_ph_ida")).modal_table()
        >>> len(t.plant), len(t.closed_loop)
        (2, 2)
        >>> t.about.startswith("linearised about the loop's equilibrium x*")
        True
        """
        from dataclasses import replace

        from bondpbc.ph.modal import modal_table

        loop = self.closed_loop
        if loop.equilibrium is None:  # a loop built without it (e.g. integral action)
            loop = replace(loop, equilibrium=dict(self.equilibrium))
        return modal_table(self.plant, loop)

    def to_latex(self) -> str:
        """LaTeX of the design: invariants, ``Hd``, ``Jd``, ``Rd``, the law, the verdict.

        Examples
        --------
        >>> from bondpbc.designs import design, load_spec
        >>> "\\\\xi" in design(load_spec("quarter_car_thesis")).to_latex()
        True
        """
        out = [r"\begin{align*}"]
        for i, x in enumerate(self.xi):
            lab = r"\xi" if len(self.xi) == 1 else rf"\xi_{{{i + 1}}}"
            out.append(rf"{lab} &= {sp.latex(x)} \\")
        out.append(rf"H_d &= {sp.latex(self.Hd)} \\")
        out.append(rf"J_d &= {sp.latex(self.Jd)} \\")
        out.append(rf"R_d &= {sp.latex(self.Rd)} \\")
        for k, v in self.control_law.items():
            out.append(rf"{sp.latex(sp.Symbol(k))} &= {sp.latex(v)} \\")
        out.append(r"\end{align*}")
        verdict = "holds" if self.certificate.holds else "fails"
        failed = ", ".join(c.name for c in self.certificate.failed())
        out.append(f"% certificate {verdict}" + (f": {failed}" if failed else ""))
        return "\n".join(out)
