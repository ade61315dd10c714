"""Numbers with units: ``"320 kg"``, ``"2.1e4 N/m"`` (pint for the unit, never eval).

A *quantity* is a decimal number, whitespace, then a unit: the number is read by our own
pattern, the unit by pint's unit parser (its own tokenizer; nothing is evaluated), and the
value converted to SI base units.  Units of one registry (:func:`registry`) are used
everywhere, so their dimensions compare.  Offset units (``degC``) are refused: give
temperatures in ``K``.  pint is imported on first use only (files without units never
load it).

Examples
--------
>>> split_quantity("2.1e4 N/m")
(21000.0, 'N/m')
>>> split_quantity("M/8") is None             # an expression, not a quantity
True
>>> to_si(72.0, "km/h", "v")
20.0
>>> to_si(1.0, "parsec/fortnight^2", "a") > 0
True
>>> parse_unit("kilogramm", "m")
Traceback (most recent call last):
...
bondpbc.errors.ParameterError: m: unknown unit 'kilogramm' ('kilogramm' is not defined in \
the unit registry); write SI or pint unit names such as kg, N/m, N*s/m, kg*m^2, rad/s, V, \
A, ohm, Pa, m^3/s
"""

from __future__ import annotations

import math
import re
from functools import lru_cache
from typing import Any

from bondpbc.errors import ParameterError

__all__ = ["MAX_UNIT_CHARS", "parse_unit", "registry", "split_quantity", "to_si", "unit_text"]

#: the longest unit text read (longer text is refused before pint sees it)
MAX_UNIT_CHARS = 80

_QUANTITY = re.compile(
    r"^\s*([+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?)\s+([A-Za-z(\u00b5\u03a9\u2126\u00b0].*|1\s*/.*)$",
    re.DOTALL,
)
_UNIT_CHARS = re.compile(r"^[A-Za-z0-9_ */^().\-\u00b5\u03a9\u2126\u00b0\u00b7]+$")
# an exponent: ^ or ** then a small integer, decimal or fraction (optionally in
# parentheses), not followed by another digit or another exponent
_POWER = re.compile(
    r"(\^|\*\*)\s*(\(\s*-?\d{1,2}(\s*/\s*\d{1,2}|\.\d{1,3})?\s*\)|-?\d{1,2}(\.\d{1,3})?)"
    r"(?![0-9.A-Za-z_])(?!\s*(\^|\*\*))"
)
# what may remain once exponents are removed: names (digits after a letter), operators, 1
_TOKEN = re.compile(
    r"\s+|[*/().\u00b7]|(?<![A-Za-z0-9_])1(?![0-9.])|[A-Za-z_\u00b5\u03a9\u2126\u00b0][A-Za-z0-9_]*"
)
_EXAMPLES = "kg, N/m, N*s/m, kg*m^2, rad/s, V, A, ohm, Pa, m^3/s"


@lru_cache(maxsize=1)
def registry() -> Any:
    """The one pint ``UnitRegistry`` (created on first use).

    pint reads its definition file through its own disk cache (``cache_folder=":auto:"``,
    the user cache folder, e.g. ``~/.cache/pint``; keyed by the file's content): the
    parsed definitions, not any unit of ours, so the registry is the same one; building
    it takes 0.02 instead of 0.2-0.25 CPU s once the cache exists (measured).  Where that
    folder cannot be written or read (read-only home, a file half-written by another
    process) the definitions are parsed here, as without the cache.

    Examples
    --------
    >>> str(registry().parse_units("N*m"))
    'meter * newton'
    """
    import pint

    try:
        return pint.UnitRegistry(cache_folder=":auto:")
    except Exception:  # flexcache: OSError, a truncated pickle (EOFError, UnpicklingError)
        return pint.UnitRegistry()


def split_quantity(text: str) -> tuple[float, str] | None:
    """``(number, unit text)`` when ``text`` is a number followed by a unit, else ``None``.

    The number is any decimal literal (``320``, ``2.1e4``, ``-0.5``); the unit starts
    with a letter, ``(``, ``1/``, ``µ`` or ``Ω`` after at least one space.  A product of
    a number and a parameter needs ``*`` (``"2*k"``): ``"2 k"`` would be read as a unit.

    Examples
    --------
    >>> split_quantity("100 1/m"), split_quantity("3*M"), split_quantity("5")
    ((100.0, '1/m'), None, None)
    """
    m = _QUANTITY.match(text)
    if m is None:
        return None
    return float(m.group(1)), m.group(2).strip()


def parse_unit(text: str, what: str) -> Any:
    """The pint unit of ``text``; ``what`` names the culprit in errors.

    Raises
    ------
    ParameterError
        Text with characters other than letters, digits, ``_ * / ^ ( ) . -`` and space,
        longer than :data:`MAX_UNIT_CHARS`, unknown to pint, or an offset unit.

    Examples
    --------
    >>> str(parse_unit("N*s/m", "b"))
    'newton * second / meter'
    """
    if not isinstance(text, str):
        raise ParameterError(f"{what}: a unit must be text like 'kg' or 'N/m', got {text!r}")
    unit, problem = _parse_unit(text)
    if problem:
        raise ParameterError(f"{what}: {problem}")
    return unit


@lru_cache(maxsize=4096)
def _parse_unit(text: str) -> tuple[Any, str]:
    """``(unit, "")`` or ``(None, what is wrong)``: one pint parse per distinct text."""
    if len(text) > MAX_UNIT_CHARS or not _UNIT_CHARS.match(text):
        return None, (
            f"unit {text[:MAX_UNIT_CHARS]!r} is not a unit text (letters, digits, "
            f"'_ * / ^ ( ) . -' and spaces, at most {MAX_UNIT_CHARS} characters); write "
            f"e.g. {_EXAMPLES}"
        )
    if not _only_tokens(_POWER.sub(" ", text)):
        return None, (
            f"unit {text!r}: a unit is names joined by * and /, with exponents of at most two "
            "digits (m^3, s^-2, m^(1/2)) and no other numbers than 1 (1/m); write "
            f"e.g. {_EXAMPLES}"
        )
    ureg = registry()
    try:
        unit = ureg.parse_units(text)
        offset = ureg.Quantity(0.0, unit).to_base_units().magnitude
    except Exception as exc:  # pint raises several types (undefined, syntax, overflow)
        return None, (
            f"unknown unit {text!r} ({exc}); write SI or pint unit names such as {_EXAMPLES}"
        )
    if offset != 0.0:
        return None, (
            f"{text!r} is an offset unit (its zero is not 0); give the value in an "
            "absolute unit (K, not degC)"
        )
    return unit, ""


def _only_tokens(text: str) -> bool:
    """Whether ``text`` is names, operators and the number 1 only (a linear scan)."""
    pos = 0
    for m in _TOKEN.finditer(text):
        if m.start() != pos:
            return False
        pos = m.end()
    return pos == len(text)


@lru_cache(maxsize=4096)
def _si_factor(unit: str) -> float:
    """The factor from ``unit`` to SI base units (pint's ``to_base_units``), once per text."""
    ureg = registry()
    return float(ureg.Quantity(1.0, _parse_unit(unit)[0]).to_base_units().magnitude)


def to_si(value: float, unit: str, what: str) -> float:
    """``value`` in ``unit`` converted to SI base units (pint's ``to_base_units``).

    Examples
    --------
    >>> to_si(2.0, "kN/m", "k"), to_si(3.0, "kg", "m")
    (2000.0, 3.0)
    """
    parse_unit(unit, what)
    try:
        out = float(value) * _si_factor(unit)
    except (ArithmeticError, ValueError) as exc:
        raise ParameterError(
            f"{what}: {value!r} {unit} cannot be converted to SI ({exc})"
        ) from None
    if not math.isfinite(out):
        raise ParameterError(f"{what}: {value!r} {unit} is not a finite number in SI")
    return out


def unit_text(unit: Any) -> str:
    """A short readable form of a pint unit (``'N / m'``; ``'1'`` when dimensionless).

    Examples
    --------
    >>> unit_text(parse_unit("newton/meter", "k")), unit_text(parse_unit("1", "x"))
    ('N / m', '1')
    """
    text = f"{unit:~}"
    return text or "1"
