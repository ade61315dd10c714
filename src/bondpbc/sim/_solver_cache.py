"""The compiled RODAS integrator, loaded on first use, and whether numba's on-disk cache
already holds it (internal; :mod:`bondpbc.sim._run` re-exports both).

The cache check is numba's own (:func:`bondpbc.sim._numba_cache.fresh_in_cache`): an
index of ``_numba._rodas_core`` (the integration loop) that this numba would load for
this checkout's ``_numba.py``, not merely some cache file (another checkout's or a
stale one counted before).

Examples
--------
>>> from bondpbc.sim._solver_cache import _solver_cached
>>> isinstance(_solver_cached(), bool)
True
"""

from __future__ import annotations

from typing import Any

_RODAS: list[Any] = []


def _rodas() -> Any:
    """The compiled integrator, imported on first use (loading it takes a moment)."""
    if not _RODAS:
        import sys
        import warnings

        from numba.core.errors import NumbaExperimentalFeatureWarning

        if not _solver_cached():
            print("bondpbc: compiling the solver (first run only) ...", file=sys.stderr)
        with warnings.catch_warnings():  # "first-class function type ... is experimental"
            warnings.simplefilter("ignore", NumbaExperimentalFeatureWarning)
            from bondpbc.sim._numba import _core, rodas

            _core()  # loaded from numba's cache, or compiled, now: after the notice
        _RODAS.append(rodas)
    return _RODAS[0]


def _solver_cached() -> bool:
    """Whether numba's on-disk cache holds the compiled RODAS integrator in a form numba
    would load (:func:`bondpbc.sim._numba_cache.fresh_in_cache`: this numba, this
    checkout, the current ``_numba.py``)."""
    from pathlib import Path

    from bondpbc.sim._numba_cache import fresh_in_cache

    return fresh_in_cache(Path(__file__).with_name("_numba.py"), "_rodas_core")
