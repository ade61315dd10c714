"""Which kernel a nonlinear run uses: the shared interpreter or a system's own compiled
kernel (internal; :meth:`bondpbc.sim.compile.Model.kernels` asks).

``BONDPBC_KERNEL`` chooses: ``auto`` (the interpreter for a system's first
:data:`SPECIALISE_AFTER` runs, then its own kernel), ``program`` or ``compiled``.

Examples
--------
>>> SPECIALISE_AFTER >= 1
True
"""

from __future__ import annotations

from bondpbc.errors import SimulationError

__all__ = ["SPECIALISE_AFTER"]


#: ``auto`` runs: the shared interpreter (no compilation) for a system's first
#: :data:`SPECIALISE_AFTER` simulations, its own compiled kernel from then on
SPECIALISE_AFTER = 2


def _kernel_mode() -> str:
    """``BONDPBC_KERNEL``: ``auto`` (default), ``program`` (always the interpreter) or
    ``compiled`` (always the specialised kernel, the path before the interpreter).

    Examples
    --------
    >>> _kernel_mode() in ("auto", "program", "compiled")
    True
    """
    import os

    mode = os.environ.get("BONDPBC_KERNEL", "auto").strip().lower() or "auto"
    if mode not in ("auto", "program", "compiled"):
        raise SimulationError(
            f"BONDPBC_KERNEL={mode!r}: use 'auto', 'program' (interpreted, no compilation) "
            "or 'compiled' (one compiled kernel per system)"
        )
    return mode


def _interpreter_cached() -> bool:
    """Whether numba's on-disk cache holds the compiled interpreter in a form numba would
    load (:func:`bondpbc.sim._numba_cache.fresh_in_cache`, as
    :func:`bondpbc.sim._run._solver_cached`)."""
    from pathlib import Path

    from bondpbc.sim._numba_cache import fresh_in_cache

    return fresh_in_cache(Path(__file__).with_name("_interp.py"), "interpret")


def _is_program(kernel: object) -> bool:
    """Whether ``kernel`` is the interpreter's (without importing it: importing compiles)."""
    import sys

    mod = sys.modules.get("bondpbc.sim._interp")
    return mod is not None and isinstance(kernel, mod.ProgramKernel)
