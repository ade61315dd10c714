"""The bundled models and design specs (``src/bondpbc/models/*.toml``).

Examples
--------
>>> from bondpbc.bondgraph.library import list_models, model_path
>>> "quarter_car" in [m.name for m in list_models()]
True
>>> model_path("lugre_reduced").name
'lugre_reduced.toml'
"""

from __future__ import annotations

import difflib
import os
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Literal

from bondpbc.errors import ModelFileError

__all__ = ["ModelInfo", "list_models", "model_path", "resolve"]

ModelKind = Literal["bondgraph", "ph", "design", "problem"]


@dataclass(frozen=True)
class ModelInfo:
    """One bundled file: its name (file stem), kind, one-line description and path.

    ``kind`` is ``"bondgraph"`` or ``"ph"`` (from ``[model].kind``) or ``"design"``
    (a design spec: a file with a top-level ``[design]`` table).
    """

    name: str
    kind: str
    description: str
    path: Path


def _models_dir() -> Path:
    return Path(str(resources.files("bondpbc").joinpath("models")))


def _bundled() -> dict[str, Path]:
    folder = _models_dir()
    if not folder.is_dir():
        return {}
    return {p.stem: p for p in sorted(folder.glob("*.toml"))}


def _info(name: str, path: Path) -> ModelInfo:
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError) as exc:
        return ModelInfo(name, "invalid", f"cannot be read: {exc}", path)
    if isinstance(doc.get("design"), dict):
        table, kind = doc["design"], "design"
    elif isinstance(doc.get("problem"), dict):  # a design-search problem (bondpbc.search)
        table, kind = doc["problem"], "problem"
    else:
        model = doc.get("model")
        table = model if isinstance(model, dict) else {}
        kind = str(table.get("kind", "unknown"))
    text = str(table.get("description", ""))
    first = " ".join(text.split())
    first = first.split(". ")[0].rstrip(".") + "." if first else ""
    return ModelInfo(name, kind, first, path)


def list_models() -> tuple[ModelInfo, ...]:
    """Every bundled model and design spec, sorted by name.

    Returns
    -------
    tuple of ModelInfo
        The description is the first sentence of the file's description.

    Examples
    --------
    >>> info = {m.name: m.kind for m in list_models()}
    >>> info["quarter_car"], info["lugre_wheel"]
    ('bondgraph', 'ph')
    """
    return tuple(_info(name, path) for name, path in _bundled().items())


def model_path(name: str) -> Path:
    """The path of the bundled model or design spec called ``name``.

    Parameters
    ----------
    name
        A bundled name such as ``"quarter_car"`` (a trailing ``.toml`` is allowed).

    Raises
    ------
    ModelFileError
        No bundled file of that name; the message suggests near names.

    Examples
    --------
    >>> model_path("mass_spring").suffix
    '.toml'
    >>> model_path("mass_sprung")
    Traceback (most recent call last):
    ...
    bondpbc.errors.ModelFileError: key 'mass_sprung': no bundled model called 'mass_sprung'; \
did you mean 'mass_spring'?
    """
    bundled = _bundled()
    stem = name[:-5] if name.endswith(".toml") else name
    if stem in bundled:
        return bundled[stem]
    near = difflib.get_close_matches(stem, list(bundled), n=3)
    hint = (
        "; did you mean " + " or ".join(repr(x) for x in near) + "?"
        if near
        else "; bundled: " + ", ".join(bundled)
    )
    raise ModelFileError(f"no bundled model called '{stem}'{hint}", key=name)


def _kind_of(path: Path) -> str:
    """What a path that exists but is not a regular file is (for error messages)."""
    import stat

    mode = path.stat().st_mode
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISFIFO(mode):
        return "a named pipe (FIFO)"
    if stat.S_ISSOCK(mode):
        return "a socket"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    return "not a regular file"


def resolve(name_or_path: str | os.PathLike[str]) -> Path:
    """A model file's path: ``name_or_path`` itself if that file exists, else a bundled name.

    Parameters
    ----------
    name_or_path
        A path to a TOML file, or a bundled model's name.

    Raises
    ------
    ModelFileError
        Neither an existing file nor a bundled name.

    Examples
    --------
    >>> resolve("quarter_car") == model_path("quarter_car")
    True
    >>> resolve(5)
    Traceback (most recent call last):
    ...
    bondpbc.errors.ModelFileError: a model, spec or problem is named by a path or a bundled \
name (text); got int 5
    """
    if not isinstance(name_or_path, str | os.PathLike) or isinstance(name_or_path, bytes):
        shown = repr(name_or_path)
        shown = shown if len(shown) <= 60 else shown[:57] + "..."
        raise ModelFileError(
            "a model, spec or problem is named by a path or a bundled name (text); got "
            f"{type(name_or_path).__name__} {shown}"
        )
    path = Path(name_or_path)
    if path.is_file():
        return path
    text = os.fspath(name_or_path)
    if path.exists() and (path.suffix == ".toml" or "/" in text or text not in _bundled()):
        raise ModelFileError(
            f"is {_kind_of(path)}, not a regular file; give a .toml file", path=text
        )
    if os.sep in text or "/" in text or (path.suffix == ".toml" and path.stem not in _bundled()):
        raise ModelFileError(
            "no such file (and not a bundled model name; see `bondpbc models`)", path=text
        )
    return model_path(text)
