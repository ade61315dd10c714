"""What to design: :class:`DesignSpec`, and the TOML design-spec loader :func:`load_spec`.

The file format is documented in ``docs/design-format.md``.  A design spec file has a
top-level ``[design]`` table; bundled specs (``src/bondpbc/models/*_thesis.toml``) are
accepted by name.

The checks of a spec's values and of a spec file's tables are in
:mod:`bondpbc.designs._spec_values` (re-exported here).

Examples
--------
>>> from bondpbc.designs.spec import DesignSpec
>>> from bondpbc.designs.methods import EnergyShaping, Quadratic
>>> spec = DesignSpec(plant="mass_spring", target={"q": 0.5}, method=EnergyShaping(),
...                   energy=Quadratic(Kp=2.0), name="ms")
>>> spec.name, dict(spec.target)
('ms', {'q': 0.5})
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, TypeAlias

import sympy as sp

from bondpbc.designs._spec_values import (
    _KEYS,
    _METHODS,
    _actuator_bounds,
    _box,
    _design_params,
    _edit,
    _integral,
    _is_number,
    _line_of,
    _numbers,
    _readers,
    _rows,
    _target_values,
    _unused_keys,
)
from bondpbc.designs._spec_values import _real as _real
from bondpbc.designs.methods import Energy, EnergyShaping, Method, Quadratic, ScalarLike

#: the plant as a spec may give it: a PHSystem, a BondGraph, a bundled name or a path
PlantLike: TypeAlias = Any


@dataclass(frozen=True)
class DesignSpec:
    """A design request: plant, target equilibrium, method, added energy.

    Parameters
    ----------
    plant
        A :class:`~bondpbc.ph.system.PHSystem`, a ``BondGraph`` (needed by
        :class:`~bondpbc.designs.methods.IDAEdits`), or a bundled model name / model path.
    target
        ``x*`` as state name -> value (number or expression text of parameters); only the
        components that matter may be given, the rest are solved for from the plant
        equilibrium under constant control (``g_perp f(x*) = 0``).
    method
        A method object of :mod:`bondpbc.designs.methods`.
    energy
        The added-energy choice (default :class:`~bondpbc.designs.methods.Quadratic`).
    invariants
        User-stated invariants ``xi(x)`` (text or sympy), e.g. the thesis's; the engine then
        uses them instead of deriving its own, and the certificate shows whether they solve
        the matching equations.
    law
        A user-stated control law (input name -> text or sympy), e.g. the thesis's (5.10);
        the certificate checks the closed loop with this law.  The law may use the names
        ``xi``/``xi1..``, ``<state>_star``, ``<input>_star`` and ``xi_star``.
    params
        Design parameters (``alpha``, ``Kp``, ...) name -> value.
    name
        A label for reports.
    box
        Half-widths, state name -> value, of the box around ``x*`` where numeric checks
        sample (matching residuals that are not exactly zero symbolically, ``dHd/dt``,
        ``Rd >= 0`` for state-dependent ``Rd``) and numeric invariants are tabulated;
        default ``max(1, |x*_i|)`` per state.
    actuator_bounds
        Control input name -> ``u_max`` (``|u| <= u_max``) or ``(lo, hi)``; when given, the
        certificate states the certified region under saturation
        (:mod:`bondpbc.designs.saturation`).
    integral
        An :class:`~bondpbc.designs.integral.IntegralAction` (``Ki``, ``Kp``): the design
        gets integral action on its passive output and the closed loop stays PH with the
        extended ``Hz`` (:mod:`bondpbc.designs.integral`); ``None``: none.
    Hd
        A stated closed-loop energy (text or sympy in the states and parameters), for
        ``IDA`` with given ``Jd``, ``Rd``: no matching PDE is solved, ``Ha = Hd - H``, the
        law is ``g_plus ([Ja - Ra] dH + [Jd - Rd] dHa)`` and the certificate's matching
        rows show whether ``(Jd, Rd, Hd)`` matches; ``None``: ``Ha`` is derived.

    Examples
    --------
    >>> DesignSpec(plant="quarter_car", target={}, method=EnergyShaping()).energy
    Quadratic(Kp=1.0)
    """

    plant: PlantLike
    target: Mapping[str, ScalarLike] = field(default_factory=dict)
    method: Method = field(default_factory=EnergyShaping)
    energy: Energy = field(default_factory=Quadratic)
    invariants: Sequence[ScalarLike] | None = None
    law: Mapping[str, ScalarLike] | None = None
    params: Mapping[str, float] = field(default_factory=dict)
    name: str = ""
    box: Mapping[str, float] = field(default_factory=dict)
    actuator_bounds: Mapping[str, float | tuple[float, float]] = field(default_factory=dict)
    integral: Any = None
    Hd: ScalarLike | None = None

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "actuator_bounds", MappingProxyType(_actuator_bounds(self.actuator_bounds))
        )
        object.__setattr__(self, "box", MappingProxyType(_box(self.box)))
        object.__setattr__(self, "target", MappingProxyType(_target_values(self.target)))
        object.__setattr__(self, "params", MappingProxyType(_design_params(self.params)))
        if self.invariants is not None:
            object.__setattr__(self, "invariants", tuple(self.invariants))
        if self.law is not None:
            object.__setattr__(self, "law", MappingProxyType(dict(self.law)))
        _refuse_ignored(self)

    @property
    def param_symbols(self) -> dict[sp.Symbol, float]:
        """Design parameter symbol -> value."""
        from bondpbc.symbols import sym

        return {sym(k): v for k, v in self.params.items()}


def _default_energy(energy: Any) -> bool:
    """Whether ``energy`` is the default ``Quadratic()`` (no comparison that an array
    gain could turn into an ambiguous truth value)."""
    if type(energy) is not Quadratic:
        return False
    kp = energy.Kp
    return type(kp) in (int, float) and kp == 1.0


def _refuse_ignored(spec: DesignSpec) -> None:
    """Refuse ``invariants`` / ``energy`` given to a method that does not read them."""
    from bondpbc.designs._spec_values import _METHOD_KEYS
    from bondpbc.errors import DesignError

    kind = getattr(spec.method, "name", "")
    reads = _METHOD_KEYS.get(kind)
    if reads is None:
        return
    given = []
    if spec.invariants is not None and "invariants" not in reads:
        given.append("invariants")
    if "energy" not in reads and not _default_energy(spec.energy):
        given.append("energy")
    if spec.Hd is not None and "Hd" not in reads:
        given.append("Hd")
    if given:
        raise DesignError(
            f"design.{given[0]}: method '{kind}' does not read {' or '.join(given)} "
            f"(its closed-loop energy comes from the method itself); remove "
            f"{'them' if len(given) > 1 else 'it'} or choose a method that reads "
            f"{given[0]} ({', '.join(_readers(given[0]))})"
        )


def load_spec(source: str | Any) -> DesignSpec:
    """Read a design spec file (or a bundled spec by name).

    Parameters
    ----------
    source
        A path to a TOML file with a top-level ``[design]`` table, or the name of a bundled
        spec such as ``"quarter_car_thesis"``.

    Returns
    -------
    DesignSpec

    Raises
    ------
    ModelFileError
        Unreadable file, no ``[design]`` table, unknown keys or method (file, line, key).

    Examples
    --------
    >>> spec = load_spec("quarter_car_thesis")
    >>> spec.method.name, dict(spec.params)
    ('ida', {'alpha': 0.0005, 'Kp': 10.0})
    """
    import tomllib
    from pathlib import Path

    from bondpbc.bondgraph.library import resolve
    from bondpbc.designs import methods as m
    from bondpbc.errors import ModelFileError

    path = Path(resolve(source))
    try:
        text = path.read_text(encoding="utf-8").removeprefix("\ufeff")  # BOM accepted
    except (OSError, UnicodeDecodeError) as exc:
        raise ModelFileError(f"cannot read the file: {exc}", str(path)) from exc

    def err(msg: str, key: str | None = None) -> ModelFileError:
        return ModelFileError(msg, str(path), _line_of(text, key) if key else None, key)

    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        at = re.search(r"\(at line (\d+)", str(exc))
        line = int(at.group(1)) if at else None
        raise ModelFileError(f"not valid TOML: {exc}", str(path), line) from exc
    except RecursionError:  # tomllib parses nested arrays and inline tables recursively
        raise err("not valid TOML: arrays or inline tables nested too deeply") from None
    d = doc.get("design")
    if not isinstance(d, dict):
        raise err("a design spec needs a top-level [design] table", "design")
    outside = sorted(set(doc) - {"design"})
    if outside:  # a table or key beside [design] (a typo such as [desgin.energy]) is lost
        key = outside[0]
        where = next(
            (
                i
                for i, t in enumerate(text.splitlines(), start=1)
                if re.match(rf"\s*(\[+\s*{re.escape(key)}\b|{re.escape(key)}\s*=)", t)
            ),
            None,
        )
        raise ModelFileError(
            f"{key!r} is outside [design]: every key of a design spec goes in [design] or "
            "its sub-tables ([design.energy], [design.params], ...)",
            str(path),
            where,
            key,
        )
    unknown = set(d) - _KEYS
    if unknown:
        raise err(f"unknown keys {sorted(unknown)}; known: {sorted(_KEYS)}", sorted(unknown)[0])
    if "plant" not in d:
        raise err("missing 'plant' (a bundled model name or a model path)", "plant")
    plant = _beside(path, d["plant"])
    kind = str(d.get("method", "energy_shaping"))
    if kind in _METHODS:
        unused = _unused_keys(kind, d)
        if unused:
            k = unused[0]
            raise err(
                f"'{k}' is not read by method '{kind}' (it is read by "
                f"{', '.join(repr(r) for r in _readers(k))}): remove it, or choose that "
                "method; a key the method ignores would be silently lost",
                k,
            )
    method: m.Method
    if kind == "energy_shaping":
        method = m.EnergyShaping()
    elif kind == "ida":
        if "Jd" not in d or "Rd" not in d:
            raise err("method 'ida' needs Jd and Rd (rows of strings)", "method")
        method = m.IDA(Jd=_rows(d, "Jd", err), Rd=_rows(d, "Rd", err))
    elif kind == "ida_edits":
        method = m.IDAEdits(tuple(_edit(e, err) for e in d.get("edits", [])))
    elif kind == "mechanical_ida":
        if "Md" not in d:
            raise err("method 'mechanical_ida' needs Md (rows of strings)", "method")
        kv = d.get("Kv", 0.0)
        if not (_is_number(kv) or isinstance(kv, str)):
            kv = _rows(d, "Kv", err)
        md_unknown = d.get("Md_unknown")
        if md_unknown is not None and not (
            isinstance(md_unknown, str) and md_unknown.isidentifier()
        ):
            raise err(
                f"'Md_unknown' must be a name (e.g. \"m11\"), got {md_unknown!r}", "Md_unknown"
            )
        initial = d.get("Md_initial")
        if (md_unknown is None) != (initial is None):
            raise err("'Md_unknown' and 'Md_initial' go together: give both", "Md_unknown")
        if initial is not None and not (_is_number(initial) or isinstance(initial, str)):
            raise err(f"'Md_initial' must be a number or text, got {initial!r}", "Md_initial")
        method = m.MechanicalIDA(
            Md=_rows(d, "Md", err),
            J2=_rows(d, "J2", err) if "J2" in d else None,
            Kv=kv,
            Md_unknown=md_unknown,
            Md_initial=initial,
        )
    elif kind == "no_pde":  # designs.no_pde (Borja, UKACC CONTROL 2024)
        kdi = d.get("Kdi", 0.0)
        if not (_is_number(kdi) or isinstance(kdi, str)):
            kdi = _rows(d, "Kdi", err)
        method = m.NoPDE(Kdi=kdi, Upsilon=_rows(d, "Upsilon", err) if "Upsilon" in d else None)
    elif kind == "lmi":
        margin = d.get("margin", 1e-3)
        if not _is_number(margin):
            raise err(f"'margin' must be a number, got {margin!r}", "margin")
        method = m.LMISynthesis(margin=float(margin))
    elif kind == "h2":
        from bondpbc.designs.h2_spec import method_from_table

        method = method_from_table(d.get("h2", {}), err)
    elif kind == "control_by_interconnection":
        from bondpbc.bondgraph import load_model
        from bondpbc.ph.from_bondgraph import to_ph

        if "controller" not in d or "F" not in d:
            raise err("control_by_interconnection needs 'controller' and 'F'", "method")
        controller = to_ph(load_model(_beside(path, d["controller"])))
        method = m.ControlByInterconnection(controller, d["F"])
    else:
        raise err(f"unknown method '{kind}'; use one of {list(_METHODS)}", "method")
    energy: m.Energy = m.Quadratic()
    if "energy" in d:
        e = d["energy"]
        if not isinstance(e, dict):
            raise err(
                "[design.energy] must be a table (kind = 'quadratic' or 'expression')", "energy"
            )
        ekind = str(e.get("kind", "quadratic"))
        reads = {"quadratic": ("kind", "Kp"), "expression": ("kind", "text", "linear_terms")}
        extra = sorted(set(e) - set(reads.get(ekind, e)))
        if extra:  # e.g. kp = 10 (for Kp) would leave the default gain 1
            raise err(
                f"design.energy.{extra[0]}: energy kind '{ekind}' reads only "
                f"{', '.join(reads[ekind])}; remove it or fix its name",
                extra[0],
            )
        if ekind == "quadratic":
            kp = e.get("Kp", 1.0)
            energy = m.Quadratic(Kp=tuple(kp) if isinstance(kp, list) else kp)
        elif ekind == "expression":
            if "text" not in e:
                raise err("energy kind 'expression' needs 'text'", "energy")
            energy = m.ExpressionEnergy(str(e["text"]), bool(e.get("linear_terms", True)))
        else:
            raise err(f"unknown energy kind '{ekind}'; use 'quadratic' or 'expression'", "energy")
    for key in ("params", "box", "target"):
        _numbers(d, key, err, text_ok=key == "target")
    if not isinstance(d.get("actuator_bounds", {}), dict):
        raise err(
            "[design.actuator_bounds] must map input names to u_max or [lo, hi]", "actuator_bounds"
        )
    integral = _integral(d.get("integral"), err) if "integral" in d else None
    hd = d.get("Hd")
    if hd is not None and not (isinstance(hd, str) and kind == "ida" and "invariants" not in d):
        raise err(
            "'Hd' (a stated closed-loop energy) is an expression string for method 'ida', "
            "without 'invariants'",
            "Hd",
        )
    inv = d.get("invariants")
    if inv is not None and not (isinstance(inv, list) and all(isinstance(v, str) for v in inv)):
        raise err(f"'invariants' must be a list of expression strings, got {inv!r}", "invariants")
    law = d.get("law")
    if law is not None and not (
        isinstance(law, dict) and all(isinstance(v, str) or _is_number(v) for v in law.values())
    ):
        raise err(f"[design.law] must map input names to expression strings, got {law!r}", "law")
    from bondpbc.designs.spec_texts import check_texts
    from bondpbc.errors import DesignError

    try:
        spec = DesignSpec(
            plant=plant,
            target=dict(d.get("target", {})),
            method=method,
            energy=energy,
            invariants=d.get("invariants"),
            law=d.get("law"),
            params=dict(d.get("params", {})),
            name=str(d.get("name", path.stem)),
            box=dict(d.get("box", {})),
            actuator_bounds=dict(d.get("actuator_bounds", {})),
            integral=integral,
            Hd=hd,
        )
    except DesignError as exc:
        at = re.match(r"design\.(\w+)\.(\w+)", str(exc))
        line = _table_key_line(text, at.group(1), at.group(2)) if at else None
        raise ModelFileError(str(exc), str(path), line, at.group(0) if at else None) from None
    return check_texts(spec, path, text)  # binding functions / Hd: file, line, key


def _beside(spec_path: Any, value: Any) -> str:
    """A model path of a spec file, relative to the spec file's folder (as documented);
    a bundled model name (or a path that exists only as given) is kept as it is."""
    text = str(value)
    rel = spec_path.parent / text
    return str(rel) if rel.exists() else text


def _table_key_line(text: str, table: str, key: str) -> int | None:
    """The line of ``key = ...`` inside ``[design.<table>]`` (or ``table = {key = ..}``)."""
    current = ""
    for i, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if stripped.startswith("["):
            current = stripped.strip("[] ")
            continue
        head = stripped.split("=", 1)[0].strip().strip("\"'")
        if current == f"design.{table}" and head == key:
            return i
        if current == "design" and head == table and re.search(rf"\b{re.escape(key)}\b", line):
            return i
    return None
