"""Modes of linear models: natural frequency and damping ratio, plant and closed loop.

Importable from :mod:`bondpbc.ph.linear` too (where :func:`~bondpbc.ph.linear.linearize`
gives the models).

Examples
--------
>>> import numpy as np
>>> from bondpbc.ph.modal import modes
>>> [round(m.zeta, 6) for m in modes(np.array([[0.0, 1.0], [-4.0, -0.4]]))]
[0.1]
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import sympy as sp

from bondpbc.ph.closed_loop import ClosedLoop
from bondpbc.ph.system import PHSystem

if TYPE_CHECKING:
    from bondpbc.ph.linear import LinearModel

__all__ = ["ModalTable", "Mode", "modal_table", "modes"]

Point = Mapping[str, float] | Sequence[float] | np.ndarray | None


@dataclass(frozen=True)
class Mode:
    """One mode of a linear model: an eigenvalue (one per complex pair).

    Attributes
    ----------
    eigenvalue
        The eigenvalue (``Im >= 0`` for a pair).
    wn
        Natural frequency ``|lambda|`` in rad/s.
    zeta
        Damping ratio ``-Re(lambda)/|lambda|`` (``nan`` for ``lambda = 0``).
    oscillatory
        Whether the eigenvalue is one of a complex pair.

    Examples
    --------
    >>> m = Mode(complex(-1.0, 1.0), 2**0.5, 2**-0.5, True)
    >>> round(m.hz, 4)
    0.2251
    """

    eigenvalue: complex
    wn: float
    zeta: float
    oscillatory: bool

    @property
    def hz(self) -> float:
        """Natural frequency in Hz."""
        return float(self.wn / (2 * np.pi))


def modes(model: LinearModel | np.ndarray) -> tuple[Mode, ...]:
    """The modes of a linear model (or a state matrix), by increasing natural frequency.

    Examples
    --------
    >>> ms = modes(np.array([[0.0, 1.0], [-4.0, -0.4]]))
    >>> [(round(m.wn, 6), round(m.zeta, 6)) for m in ms]
    [(2.0, 0.1)]
    """
    A = np.asarray(getattr(model, "A", model), dtype=float)
    eig = np.linalg.eigvals(A) if A.size else np.zeros(0, dtype=complex)
    out = []
    scale = max(1.0, float(np.max(np.abs(eig)))) if eig.size else 1.0
    for lam in eig:
        if lam.imag < -1e-12 * scale:
            continue  # the pair is listed once, with Im >= 0
        wn = float(abs(lam))
        zeta = float(-lam.real / wn) + 0.0 if wn > 0 else float("nan")  # no -0.0
        out.append(Mode(complex(lam), wn, zeta, bool(abs(lam.imag) > 1e-12 * scale)))
    return tuple(sorted(out, key=lambda m: (m.wn, m.eigenvalue.real)))


@dataclass(frozen=True)
class ModalTable:
    """Modes of a plant and its closed loop side by side (natural frequency, damping).

    Attributes
    ----------
    plant, closed_loop
        :class:`Mode` tuples of each, by increasing natural frequency.
    labels
        Column labels.
    about
        The operating point both were linearised at and where it came from (the loop's
        equilibrium, a given ``x_eq``, or ``x = 0`` with no equilibrium known); printed
        first by ``str`` when set.

    Examples
    --------
    >>> t = ModalTable(modes(np.array([[0.0, 1.0], [-4.0, -0.4]])),
    ...                modes(np.array([[0.0, 1.0], [-4.0, -2.0]])))
    >>> print(t)
    mode | plant f [Hz] | plant zeta | closed loop f [Hz] | closed loop zeta
       1 |       0.3183 |     0.1000 |             0.3183 |           0.5000
    """

    plant: tuple[Mode, ...]
    closed_loop: tuple[Mode, ...]
    labels: tuple[str, str] = ("plant", "closed loop")
    #: the operating point both were linearised at, and where it came from ("" unknown)
    about: str = ""

    def rows(self) -> list[tuple[int, Mode | None, Mode | None]]:
        """``(index, plant mode, closed-loop mode)``, paired by frequency order."""
        n = max(len(self.plant), len(self.closed_loop))
        return [
            (
                i + 1,
                self.plant[i] if i < len(self.plant) else None,
                self.closed_loop[i] if i < len(self.closed_loop) else None,
            )
            for i in range(n)
        ]

    def __str__(self) -> str:
        a, b = self.labels
        head = [f"{a} f [Hz]", f"{a} zeta", f"{b} f [Hz]", f"{b} zeta"]
        lines = [self.about] if self.about else []
        lines.append("mode | " + " | ".join(head))
        for i, m1, m2 in self.rows():
            cells = []
            for m in (m1, m2):
                cells += ["-", "-"] if m is None else [f"{m.hz:.4f}", f"{m.zeta:.4f}"]
            lines.append(
                f"{i:>4} | " + " | ".join(c.rjust(len(h)) for c, h in zip(cells, head, strict=True))
            )
        return "\n".join(lines)


def _law_at(plant: PHSystem, loop: ClosedLoop, point: Mapping[str, float]) -> dict[str, float]:
    """The fed-back inputs of ``plant`` at the state ``point``: the law with its gains and
    the plant's parameters substituted (inputs the law does not give are left out)."""
    from bondpbc.errors import ParameterError
    from bondpbc.expr import as_sympy
    from bondpbc.symbols import sym

    vals = {sym(k): sp.Float(v) for k, v in loop.all_params.items()}
    vals.update({sym(k): sp.Float(v) for k, v in point.items()})
    held = {plant.input_names[k] for k in plant.indices("source")}
    out: dict[str, float] = {}
    for name, expr in loop.law.items():
        if name not in plant.input_names or name in held:
            continue
        value = as_sympy(expr, f"the law of '{name}'").xreplace(vals)  # text refused
        if not value.is_number:
            value = value.evalf()
        if not value.is_number or not value.is_real:
            raise ParameterError(
                f"modal_table: the law for input {name!r} is {value} at the operating point, "
                "not a real number; give u_eq (the plant's inputs there)"
            )
        out[name] = float(value)
    return out


def _describe(
    about: str, x_eq: Mapping[str, float], u_eq: Mapping[str, float], residual: float
) -> str:
    """The point, the loop's ``max |x'|`` there (0: an equilibrium) and the plant inputs."""
    pt = ", ".join(f"{k} = {v:.6g}" for k, v in x_eq.items())
    us = ", ".join(f"{k} = {v:.6g}" for k, v in u_eq.items())
    head = f"linearised {about} ({pt}; loop max |x'| = {residual:.3g})"
    return head + (f"; plant inputs there: {us}" if us else "")


def modal_table(
    plant: PHSystem, loop: ClosedLoop, x_eq: Point = None, u_eq: Point = None
) -> ModalTable:
    """Modes of ``plant`` and of ``loop`` side by side, both about one operating point.

    Parameters
    ----------
    plant
        The open-loop PH system (states named as the loop's).
    loop
        The closed loop (e.g. ``design.closed_loop``).
    x_eq
        Operating point.  Default: the loop's equilibrium when it carries one
        (``loop.equilibrium``: every design's loop does), else ``x = 0``, which the
        table then says (``about``): modes about a point that is not an equilibrium
        mean nothing.
    u_eq
        The plant's inputs at the operating point.  Default: the law's values there
        (gains and parameters substituted: ``u*`` at the design's ``x*``); inputs the
        law does not give (disturbances) at 0, held sources at their values.

    Raises
    ------
    ParameterError
        The law does not evaluate to a real number at the point (give ``u_eq``).

    Examples
    --------
    >>> import sympy as sp
    >>> from bondpbc.symbols import sym
    >>> p, q, F = sym("p"), sym("q"), sym("F")
    >>> s = PHSystem((p, q), p**2 / 2 + 4 * q**2 / 2, sp.Matrix([[0, -1], [1, 0]]),
    ...     sp.zeros(2, 2), sp.Matrix([1, 0]), (F,))
    >>> t = modal_table(s, ClosedLoop(s, {"F": -2 * p}))
    >>> round(t.plant[0].zeta, 6), round(t.closed_loop[0].zeta, 6)
    (0.0, 0.5)
    >>> print(t.about)  # doctest: +NORMALIZE_WHITESPACE
    linearised about x = 0 (no equilibrium known) (p = 0, q = 0; loop max |x'| = 0);
    plant inputs there: F = 0

    A loop holding ``q* = 1`` (``F = 4 q* - 2 p``) is linearised there by default:

    >>> held = ClosedLoop(s, {"F": 4 - 2 * p}, equilibrium={"p": 0, "q": 1})
    >>> print(modal_table(s, held).about)  # doctest: +NORMALIZE_WHITESPACE
    linearised about the loop's equilibrium x* (p = 0, q = 1; loop max |x'| = 0);
    plant inputs there: F = 4
    """
    from bondpbc.ph.linear import linearize

    lin_loop = linearize(loop, x_eq)
    point = {k: float(v) for k, v in zip(lin_loop.states, lin_loop.x_eq, strict=True)}
    given = u_eq is not None
    u_point: Point = u_eq if given else _law_at(plant, loop, point)
    lin_plant = linearize(plant, point, u_point)
    shown = {k: float(v) for k, v in zip(lin_plant.inputs, lin_plant.u_eq, strict=True)}
    shown.update({f"{k} (held)": v for k, v in lin_plant.held})
    return ModalTable(
        modes(lin_plant),
        modes(lin_loop),
        about=_describe(lin_loop.about, point, shown, lin_loop.residual),
    )
