"""Generate code for a design's control law (sympy's C and NumPy printers).

The law is the engine's own sympy expression (never user text) with every parameter
replaced by its value at full double precision, so the generated code needs nothing but
the state vector.  A tabulated primitive in the law (a ``G_...`` function with no closed
form) is exported as its table and the same cubic Hermite evaluation
(:mod:`bondpbc.export.tables`); any other function with no closed form is refused by name.
:func:`export` writes ``<name>_law.h``/``<name>_law.c`` (C99, no
dependencies beyond ``math.h``), ``<name>_law.py`` (NumPy) and, for a law affine in the
states, ``<name>_gains.json`` (``u = K x + u0``).

Examples
--------
>>> law = law_of("coupled_masses_thesis")
>>> "void coupled_masses_thesis_law" in to_c(law)[0]
True
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import sympy as sp

from bondpbc.errors import DesignError, OutputError
from bondpbc.export.tables import (
    ExportedPrimitive,
    c_functions,
    collect_primitives,
    comment,
    imports_text,
    numpy_functions,
    print_c,
    print_numpy,
)

__all__ = ["ExportedLaw", "export", "law_of", "to_c", "to_numpy"]


@dataclass(frozen=True)
class ExportedLaw:
    """A law ready for code generation: ``u_j = exprs[j](x)``, every parameter a number.

    Attributes
    ----------
    name
        A C identifier (from the design's name).
    states, inputs
        State and control-input names, in order.
    exprs
        One sympy expression per input, in the state symbols only.
    gains, offset
        ``K`` (inputs x states) and ``u0`` when the law is affine in the states, else None.
    primitives
        The tabulated primitives the law uses (dependencies first), exported as tables.

    Examples
    --------
    >>> law_of("quarter_car_thesis").gains is not None
    True
    """

    name: str
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    exprs: tuple[sp.Expr, ...]
    gains: tuple[tuple[float, ...], ...] | None
    offset: tuple[float, ...] | None
    primitives: tuple[ExportedPrimitive, ...] = ()

    def __call__(self, x: Any) -> list[float]:
        """The law evaluated by sympy at full precision (the reference for the exports).

        Examples
        --------
        >>> law = law_of("quarter_car_thesis")
        >>> law([0.0, 0.0, 0.0, 0.0])
        [0.0]
        """
        sub = {sp.Symbol(n, real=True): sp.Float(float(v), 30) for n, v in zip(self.states, x)}
        return [float(sp.N(e.xreplace(sub), 30)) for e in self.exprs]


def _ident(name: str) -> str:
    s = re.sub(r"\W", "_", name)
    return s if s and not s[0].isdigit() else "law_" + s


def law_of(spec: Any) -> ExportedLaw:
    """Design ``spec`` (a name, path, DesignSpec or an existing Design) and return its law
    for export.

    Raises
    ------
    DesignError
        The law uses a function with no closed form that is not one of the design's
        tabulated primitives, or one C/NumPy cannot express; it names the function.

    Examples
    --------
    >>> law_of("quarter_car_lmi").offset
    (0.0,)
    """
    from bondpbc.designs import design, load_spec
    from bondpbc.expr import as_sympy

    if hasattr(spec, "closed_loop") and hasattr(spec, "certificate"):
        d = spec  # already a Design
    else:
        d = design(load_spec(spec) if isinstance(spec, (str, Path)) else spec)
    loop = d.closed_loop
    values = {
        sp.Symbol(str(k), real=True): sp.Float(float(v), 17) for k, v in loop.all_params.items()
    }
    states = tuple(s.name for s in loop.plant.states)
    xs = [sp.Symbol(n, real=True) for n in states]
    exprs = []
    for u, e in loop.law.items():
        e = as_sympy(e, f"the law for {u}").xreplace(values)
        extra = e.free_symbols - set(xs)
        if extra:
            raise DesignError(
                f"design '{d.name}': the law for {u} still has free symbols "
                f"{sorted(map(str, extra))}; give them values in the spec's params"
            )
        exprs.append(e)
    name = _ident(d.name)
    prims = collect_primitives(
        exprs, tuple(getattr(d, "primitives", ())), name, f"design '{d.name}': the law"
    )
    gains: list[tuple[float, ...]] | None = []
    offset: list[float] | None = []
    for e in exprs:
        grad = [sp.diff(e, x) for x in xs]
        if gains is not None and offset is not None and all(g.is_number for g in grad):
            gains.append(tuple(float(g) for g in grad))
            offset.append(float(e.xreplace(dict.fromkeys(xs, 0))))
        else:
            gains = offset = None
    return ExportedLaw(
        name=name,
        states=states,
        inputs=tuple(str(u) for u in loop.law),
        exprs=tuple(exprs),
        gains=tuple(gains) if gains is not None else None,
        offset=tuple(offset) if offset is not None else None,
        primitives=prims,
    )


def to_c(law: ExportedLaw) -> tuple[str, str]:
    """``(header, source)``: ``void NAME_law(const double x[N], double u[M])``.

    Tabulated primitives become static tables and functions in the source; the header
    comment states each one's range (quadrature outside it).

    Raises
    ------
    DesignError
        Something in the law that C cannot express (named).

    Examples
    --------
    >>> h, c = to_c(law_of("quarter_car_thesis"))
    >>> "#define QUARTER_CAR_THESIS_N_STATES 4" in h and "u[0] =" in c
    True
    """
    up = law.name.upper()
    n, m = len(law.states), len(law.inputs)
    xs = {sp.Symbol(s, real=True): sp.Symbol(f"x[{i}]") for i, s in enumerate(law.states)}
    order = ", ".join(f"{i}: {s}" for i, s in enumerate(law.states))
    outs = ", ".join(f"{i}: {s}" for i, s in enumerate(law.inputs))
    tables = "".join(comment(f"\n   {p.ident}: {p.describe}.") for p in law.primitives)
    header = (
        f"/* {law.name}: control law exported by bondpbc. States x[] = {order}; "
        f"inputs u[] = {outs}.{tables} */\n"
        f"#ifndef {up}_LAW_H\n#define {up}_LAW_H\n"
        f"#define {up}_N_STATES {n}\n#define {up}_N_INPUTS {m}\n"
        f"void {law.name}_law(const double x[{n}], double u[{m}]);\n"
        "#endif\n"
    )
    body = [f'#include <math.h>\n#include "{law.name}_law.h"\n']
    if law.primitives:
        body.append(c_functions(law.primitives) + "\n")
    body.append(f"void {law.name}_law(const double x[{n}], double u[{m}])\n{{")
    for j, e in enumerate(law.exprs):
        c_expr = print_c(e.xreplace(xs), law.primitives, f"the law for {law.inputs[j]}")
        body.append(f"    u[{j}] = {c_expr};  /* {law.inputs[j]} */")
    body.append("}\n")
    return header, "\n".join(body)


def to_numpy(law: ExportedLaw) -> str:
    """A Python module with ``law(x) -> numpy.ndarray`` (works on ``x`` of shape (N,) or
    (N, k)).

    Raises
    ------
    DesignError
        Something in the law that NumPy code cannot express (named).

    Examples
    --------
    >>> src = to_numpy(law_of("coupled_masses_thesis"))
    >>> src.splitlines()[8]
    'def law(x):'
    """
    xs = {sp.Symbol(s, real=True): sp.Symbol(f"x[{i}]") for i, s in enumerate(law.states)}
    imports: set[str] = set()
    body: list[str] = []
    if law.primitives:
        body += [numpy_functions(law.primitives, imports), "", ""]
    body += [
        "def law(x):",
        f'    """u = law(x): {", ".join(law.inputs)} from the state vector."""',
        "    x = numpy.asarray(x, dtype=float)",
    ]
    for j, e in enumerate(law.exprs):
        # constants at 17 digits, as in C (sympy prints a double-precision Float with 15)
        where = f"the law for {law.inputs[j]}"
        py = print_numpy(sp.N(e, 17).xreplace(xs), law.primitives, where, imports)
        body.append(f"    u{j} = {py} + 0.0 * x[0]")
    body.append(
        "    return numpy.array([" + ", ".join(f"u{j}" for j in range(len(law.exprs))) + "])"
    )
    head = [
        f'"""{law.name}: control law exported by bondpbc (states {", ".join(law.states)}; '
        f'inputs {", ".join(law.inputs)})."""',
        "",
        imports_text(imports),
        "",
        f"STATES = {law.states!r}",
        f"INPUTS = {law.inputs!r}",
        "",
        "",
    ]
    return "\n".join(head + body) + "\n"


def export(spec: Any, out_dir: str | Path, lang: str = "c") -> tuple[Path, ...]:
    """Write the law of ``spec`` into ``out_dir`` as C (``lang="c"``) or NumPy
    (``lang="numpy"``), plus ``<name>_gains.json`` when the law is affine.

    Raises
    ------
    OutputError
        Unknown ``lang``, an ``out_dir`` that is a file or that cannot be created.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     sorted(p.name.split("thesis_")[1] for p in export("coupled_masses_thesis", d, "c"))
    ['gains.json', 'law.c', 'law.h']
    """
    from bondpbc.report.output import atomic_write

    if lang not in ("c", "numpy"):
        raise OutputError(f"--lang {lang!r}: use 'c' or 'numpy'")
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise OutputError(f"'{out}' exists and is not a folder; choose another --out")
    law = law_of(spec)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(
            f"cannot create the folder '{out}' ({exc.strerror or exc}); choose another --out"
        ) from None
    written = []
    if lang == "c":
        h, c = to_c(law)
        written.append(atomic_write(out / f"{law.name}_law.h", h))
        written.append(atomic_write(out / f"{law.name}_law.c", c))
    else:
        written.append(atomic_write(out / f"{law.name}_law.py", to_numpy(law)))
    if law.gains is not None:
        doc = {
            "law": "u = K x + u0",
            "states": law.states,
            "inputs": law.inputs,
            "K": law.gains,
            "u0": law.offset,
        }
        written.append(atomic_write(out / f"{law.name}_gains.json", json.dumps(doc, indent=2)))
    return tuple(written)
