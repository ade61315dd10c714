"""Design-spec files (``docs/design-format.md``) that reproduce a search's designs.

* ``edits`` designs: ``method = "ida_edits"`` with the edits and their moduli and ``Kp``;
* the thesis's law: the bundled thesis spec with the candidate's ``alpha``, ``Kp``;
* the traction candidates (IDA-PBC designs and the PI, which is one):
  :mod:`bondpbc.search.specfile_traction`;
* state feedbacks (``state_feedback``, ``skyhook``, ``h2``, ``passive``):
  ``method = "ida"`` with ``Jd - Rd = (A + Bu K) X`` (``A = (J - R) Q``, ``K`` and
  ``X ~ Pd^-1`` exact rationals, so the matching equations hold exactly), target
  ``q_s = 0`` and the quadratic
  energy's ``Kp`` solved from one engine run so that the engine's ``Hd`` is
  ``x' X^-1 x / 2``.  The plant is written beside the spec as a PH model file with the
  parameter values as exact rationals (12 digits): with symbolic parameters the engine
  takes minutes, with numbers seconds.

Examples
--------
>>> callable(write_spec)
True
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import sympy as sp

from bondpbc.ph.system import PHSystem
from bondpbc.search.problem import DesignProblem
from bondpbc.search.result import Candidate

__all__ = ["numeric_plant", "spec_reason", "state_feedback_spec", "write_spec"]


def _q(text: str) -> str:
    return '"' + text.replace('"', '\\"') + '"'


def _rows(M: sp.Matrix) -> str:
    rows = ["  [" + ", ".join(_q(str(M[i, j])) for j in range(M.cols)) + "]" for i in range(M.rows)]
    return "[\n" + ",\n".join(rows) + ",\n]"


def _rational(v: float) -> sp.Rational:
    return sp.Rational(float(f"{v:.12g}"))


def numeric_plant(problem: DesignProblem) -> PHSystem:
    """The problem's plant with its parameter values as exact rationals (12 digits).

    Examples
    --------
    >>> from bondpbc.search import load_problem
    >>> dict(numeric_plant(load_problem("quarter_car_comfort")).params)
    {}
    """
    from bondpbc.search.families import linear_plant
    from bondpbc.symbols import sym

    ph = linear_plant(problem.plant).ph
    sub = {sym(k): _rational(v) for k, v in ph.params.items()}
    return PHSystem(
        ph.states,
        sp.expand(ph.H.subs(sub)),
        sp.Matrix(ph.J).subs(sub),
        sp.Matrix(ph.R).subs(sub),
        sp.Matrix(ph.g).subs(sub),
        ph.inputs,
        {},
        f"{ph.name}_numeric",
        ph.input_roles,
    )


def state_feedback_spec(c: Candidate, problem: DesignProblem, plant_file: Path) -> str:
    """The TOML text of an ``ida`` spec reproducing the state feedback ``c``.

    ``plant_file`` receives the numeric plant (:func:`numeric_plant`, written with
    ``bondpbc.bondgraph._dump.dump``); the spec names it relative to itself.

    Examples
    --------
    >>> callable(state_feedback_spec)
    True
    """
    from bondpbc.bondgraph._dump import dump
    from bondpbc.designs import IDA, DesignSpec, Quadratic, design
    from bondpbc.symbols import sym

    ph = numeric_plant(problem)
    plant_file.write_text(dump(ph), encoding="utf-8")
    xs = list(ph.states)
    A = (sp.Matrix(ph.J) - sp.Matrix(ph.R)) * sp.hessian(ph.H, xs)
    Bu = sp.Matrix(ph.g[:, ph.indices("control")[0]])
    K = sp.Matrix([[_rational(v) for v in c.K]])
    Xn = np.linalg.inv(c.Pd)
    X = sp.Matrix(4, 4, lambda i, j: _rational(float(Xn[i, j] + Xn[j, i]) / 2))
    F = (A + Bu * K) * X
    Jd = ((F - F.T) / 2).applyfunc(sp.expand)
    Rd = (-(F + F.T) / 2).applyfunc(sp.expand)
    spec = DesignSpec(
        str(plant_file), {"q_s": 0.0}, IDA(Jd=Jd, Rd=Rd), Quadratic(Kp="Kp"), params={"Kp": 1.0}
    )
    H = sp.hessian(design(spec).Hd, xs)
    kp = sym("Kp")
    H0 = np.array(H.subs(kp, 0).evalf(), dtype=float)
    D = np.array(H.diff(kp).evalf(), dtype=float)
    Pd = np.array(X.inv().evalf(), dtype=float)
    kp_value = float(np.sum((Pd - H0) * D) / np.sum(D * D))
    return "\n".join(
        [
            "# Written by `bondpbc search`: reproduces the design",
            f"# {c.name} [{c.origin}] {c.structure}",
            "# Jd - Rd = (A + Bu K) X with X ~ Pd^-1 exact rationals; Hd = x' X^-1 x / 2.",
            "[design]",
            f"name = {_q(c.name)}",
            f"description = {_q('Search result of problem ' + problem.name + ': ' + c.structure)}",
            f"plant = {_q(plant_file.name)}",
            'method = "ida"',
            "Jd = " + _rows(Jd),
            "Rd = " + _rows(Rd),
            "",
            "[design.energy]",
            'kind = "quadratic"',
            'Kp = "Kp"',
            "",
            "[design.params]",
            f"Kp = {kp_value!r}",
            "",
            "[design.target]",
            "q_s = 0.0",
            "",
        ]
    )


def _edits_spec(c: Candidate, problem: DesignProblem) -> str:
    lines = [
        "# Written by `bondpbc search`: reproduces the design",
        f"# {c.name} [{c.origin}] {c.structure}",
        "[design]",
        f"name = {_q(c.name)}",
        f"plant = {_q(problem.plant)}",
        'method = "ida_edits"',
        "",
        "[design.energy]",
        'kind = "quadratic"',
        'Kp = "Kp"',
        "",
        "[design.params]",
        *[f"{k} = {v!r}" for k, v in c.params.items()],
        "",
        "[design.target]",
        "q_s = 0.0",
        "",
    ]
    for e in c.edits:
        m = re.match(r"Couple\((\S+), (\S+), modulus (\S+)\)", e)
        if m:
            lines += [
                "[[design.edits]]",
                f"couple = [{_q(m[1])}, {_q(m[2])}]",
                f"modulus = {_q(m[3])}",
            ]
            continue
        m = re.match(r"AddDamping\((\S+), resistance (\S+)\)", e)
        if m:
            lines += ["[[design.edits]]", f"damping = {_q(m[1])}", f"resistance = {_q(m[2])}"]
    return "\n".join(lines) + "\n"


def _thesis_spec(c: Candidate, problem: DesignProblem) -> str:
    from bondpbc.bondgraph.library import model_path
    from bondpbc.search.generators import quarter_car_set, thesis_spec_name

    name = thesis_spec_name(problem.parameter_set)
    text = model_path(name).read_text(encoding="utf-8")
    which = quarter_car_set(problem)
    if not isinstance(which, str):  # the searched car, not the bundled one
        text = re.sub(r'(?m)^plant = ".*"$', f"plant = {_q(which.model)}", text, count=1)
    head, sep, tail = text.partition("[design.params]")
    nxt = re.search(r"(?m)^\[", tail)
    table, after = (tail[: nxt.start()], tail[nxt.start() :]) if nxt else (tail, "")
    for k in ("alpha", "Kp"):  # only the [design.params] values (not energy.Kp = "Kp")
        table = re.sub(rf"(?m)^{k} = .*$", f"{k} = {c.params[k]!r}", table, count=1)
    text = head + sep + table + after
    return f"# Written by `bondpbc search` from the bundled {name}\n" + text


def _text_or_reason(
    c: Candidate, problem: DesignProblem, path: str | Path, solve: bool
) -> tuple[str | None, str]:
    """The spec text of ``c``, or ``None`` and why there is none."""
    from bondpbc.search.traction import TRACTION_ORIGINS

    if c.origin in TRACTION_ORIGINS:  # on the nominal reduced model (search.traction)
        from bondpbc.search.specfile_traction import no_spec_reason, traction_spec
        from bondpbc.search.traction import REFUSED

        if c.failed_check.startswith(REFUSED):  # no file that `bondpbc design` accepts
            return None, f"the design engine refuses this candidate's spec: {c.failed_check}"
        bound = float(c.constraints["peak_torque"][1])
        found = traction_spec(c.name, c.origin, c.structure, c.params, bound)
        if found is None:
            why = no_spec_reason(c.name)
            return None, why or f"no design-spec form for a '{c.origin}' candidate"
        return found, ""
    if c.origin == "edits":
        return _edits_spec(c, problem), ""
    if c.origin == "thesis":
        return _thesis_spec(c, problem), ""
    if not c.certified:
        return None, (
            f"not certified ({c.failed_check or 'no certificate'}): a spec is written only for "
            "a design whose certificate holds"
        )
    if not solve:
        return None, "not written (solve=False)"
    p = Path(path)
    return state_feedback_spec(c, problem, p.with_name(p.stem + "_plant.toml")), ""


def spec_reason(c: Candidate, problem: DesignProblem) -> str | None:
    """Why ``c`` has no design-spec file (``None``: :func:`write_spec` writes one).

    Examples
    --------
    >>> callable(spec_reason)
    True
    """
    from bondpbc.search.traction import TRACTION_ORIGINS

    if c.origin in TRACTION_ORIGINS or not c.certified:  # decided without solving
        text, why = _text_or_reason(c, problem, "unused.toml", solve=False)
        return None if text is not None else why
    return None


def write_spec(
    c: Candidate, problem: DesignProblem, path: str | Path, solve: bool = True
) -> Path | None:
    """Write the design spec of ``c`` to ``path`` (``None`` when there is none to write:
    :func:`spec_reason` says why).

    Examples
    --------
    >>> callable(write_spec)
    True
    """
    text, _ = _text_or_reason(c, problem, path, solve)
    if text is None:
        return None
    p = Path(path)
    p.write_text(text, encoding="utf-8")
    return p
