"""The solver's and the interpreter's "compiling ..." notices decide "cached" by numba's own
test (``sim._numba_cache.fresh_in_cache``), not by "some cache file exists".

Before, any ``_numba.rodas-*.nbi`` (the loop is ``_numba._rodas_core`` today) under
``NUMBA_CACHE_DIR`` counted: an index written by another checkout of the package (numba
keys its cache folder on the source folder's path) or for an earlier ``_numba.py`` made
a first run skip the notice and then compile for 6-20 s without a word.
"""

from __future__ import annotations

import hashlib
import pickle
import sys
from pathlib import Path

import numba
import pytest

import bondpbc.sim._interp as interp_module
import bondpbc.sim._numba as numba_module
from bondpbc.report import schedule
from bondpbc.sim import _numba_cache
from bondpbc.sim._kernel_choice import _interpreter_cached
from bondpbc.sim._solver_cache import _solver_cached

VER = f"py{sys.version_info.major}{sys.version_info.minor}"


def _write_index(folder: Path, stem: str, qualname: str, stamp: bytes, version: str) -> None:
    """An index in numba's layout: its version pickled, then (source stamp, overloads)."""
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / f"{stem}.{qualname}-1.{VER}.nbi", "wb") as fh:
        pickle.dump(version, fh, protocol=-1)
        fh.write(pickle.dumps((stamp, {}), protocol=-1))


def _folder_for(py_file: Path, cache: Path) -> Path:
    """numba's cache folder for ``py_file`` under ``NUMBA_CACHE_DIR = cache``, computed
    here from numba's rule (the parent folder's name and the hash of its absolute path)."""
    parent = str(Path(py_file).absolute().parent)
    return cache / f"{Path(parent).name}_{hashlib.sha1(parent.encode()).hexdigest()}"


@pytest.mark.parametrize(
    ("module", "qualname", "check"),
    [
        (numba_module, "_rodas_core", _solver_cached),
        (interp_module, "interpret", _interpreter_cached),
    ],
)
def test_cached_means_an_index_numba_would_load(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, module: object, qualname: str, check: object
) -> None:
    assert callable(check)
    py_file = Path(str(getattr(module, "__file__", "")))
    stem = py_file.stem
    stamp = hashlib.sha256(py_file.read_bytes()).digest()
    cache = tmp_path / "cache"
    monkeypatch.setattr(numba.config, "CACHE_DIR", str(cache))
    assert check() is False  # empty

    # another checkout's index (same file name, another source folder): not ours
    _write_index(cache / "sim_0123456789abcdef", stem, qualname, stamp, numba.__version__)
    assert check() is False
    # ours, but for an earlier content of the file
    ours = _folder_for(py_file, cache)
    _write_index(ours, stem, qualname, b"an older stamp", numba.__version__)
    assert check() is False
    # ours, the current content, another numba
    _write_index(ours, stem, qualname, stamp, "0.0.0")
    assert check() is False
    # ours, the current content, this numba: the one numba loads
    _write_index(ours, stem, qualname, stamp, numba.__version__)
    assert check() is True
    assert schedule.fresh_in_cache(py_file, qualname) is True  # the schedule's own test


def test_cache_folder_rule_is_numbas(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The folder computed by ``cache_dirs`` is the one numba writes (a real compile)."""
    import os
    import subprocess

    src = tmp_path / "pkg"
    src.mkdir()
    (src / "tiny2.py").write_text(
        "import numba\n\n@numba.njit(cache=True)\ndef thrice(x):\n    return 3.0 * x\n"
    )
    cache = tmp_path / "cache"
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), PYTHONPATH=str(src))
    subprocess.run(
        [sys.executable, "-c", "import tiny2; assert tiny2.thrice(2.0) == 6.0"],
        env=env,
        check=True,
        capture_output=True,
    )
    monkeypatch.setattr(numba.config, "CACHE_DIR", str(cache))
    (folder,) = _numba_cache.cache_dirs(src / "tiny2.py")
    assert list(folder.glob(f"tiny2.thrice-*.{VER}.nbi")), sorted(cache.rglob("*"))
    assert _numba_cache.fresh_in_cache(src / "tiny2.py", "thrice")
