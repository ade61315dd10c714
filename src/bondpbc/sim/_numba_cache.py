"""Whether numba's on-disk cache holds a compiled function that numba would use (internal).

"Some cache file exists" is not that test: a cache written by another checkout of the
package (numba keys its cache folder on the source folder's path), by another numba
version, or for an earlier content of the source file is one numba would not load, and
then a first run compiles after all.  :func:`fresh_in_cache` applies numba's own
test: an index for the function, in a folder numba looks in for that file, written by
this numba version, stamped with the hash of the file's current content.

The solver's "compiling ..." notice (:mod:`bondpbc.sim._solver_cache`), the
interpreter's (:mod:`bondpbc.sim.compile`) and the first-run schedule of ``reproduce``
(:mod:`bondpbc.report.schedule`) all ask it.

Examples
--------
>>> from pathlib import Path
>>> import bondpbc.sim.linear as linear
>>> fresh_in_cache(Path(linear.__file__), "no_such_function")
False
"""

from __future__ import annotations

import hashlib
import os
import pickle
import sys
from pathlib import Path

__all__ = ["cache_dirs", "fresh_in_cache"]


def cache_dirs(py_file: Path) -> list[Path]:
    """Where numba looks for ``py_file``'s cache, in its own order (its cache locators:
    ``NUMBA_CACHE_DIR``, else the ``__pycache__`` beside the file, then the user-wide
    folder).

    Examples
    --------
    >>> import numba
    >>> here = Path("/some/where/mod.py")
    >>> dirs = cache_dirs(here)
    >>> (dirs[0].name.startswith("where_") if numba.config.CACHE_DIR
    ...  else dirs[0] == Path("/some/where/__pycache__"))
    True
    """
    import numba

    py_file = Path(os.path.abspath(py_file))  # numba's own: absolute, links not resolved
    folder = str(py_file.parent)
    sub = f"{py_file.parent.name}_{hashlib.sha1(folder.encode()).hexdigest()}"
    cache_dir = getattr(numba.config, "CACHE_DIR", "")
    if cache_dir:
        return [Path(cache_dir) / sub]
    out = [py_file.parent / "__pycache__"]
    try:
        from numba.misc.appdirs import AppDirs

        out.append(Path(AppDirs(appname="numba", appauthor=False).user_cache_dir) / sub)
    except Exception:  # numba's layout changed: the in-tree folder only
        pass
    return out


def fresh_in_cache(py_file: Path, qualname: str) -> bool:
    """Whether numba's cache holds an index for ``qualname`` of ``py_file`` that numba
    would use: written by this numba version for the file's current content (numba's own
    test: the version and the source stamp, a hash of the file, in the index).

    Examples
    --------
    >>> import bondpbc.sim.linear as linear
    >>> fresh_in_cache(Path(linear.__file__), "no_such_function")
    False
    """
    import numba

    stem = py_file.stem
    ver = f"py{sys.version_info.major}{sys.version_info.minor}"
    try:
        stamp = hashlib.sha256(py_file.read_bytes()).digest()
    except OSError:
        return False
    for folder in cache_dirs(py_file):
        for index in folder.glob(f"{stem}.{qualname}-*.{ver}.nbi"):
            try:
                with open(index, "rb") as fh:
                    if pickle.load(fh) != numba.__version__:
                        continue
                    got, _ = pickle.loads(fh.read())
            except Exception:  # unreadable: numba would recompile too
                continue
            if got == stamp:
                return True
    return False
