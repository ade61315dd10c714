"""Cold path: importing compiles nothing, heavy modules load only when used (issue 11).

Each check runs in a fresh interpreter (``sys.modules`` and numba's dispatchers of this
test process are shared with every other test), with an empty ``NUMBA_CACHE_DIR`` where
compilation matters.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import warnings
from pathlib import Path

import pytest

SRC = str(Path(__file__).resolve().parents[1] / "src")


def _fresh(code: str, tmp_path: Path) -> dict[str, object]:
    """Run ``code`` (which prints one JSON line last) in a fresh interpreter."""
    env = dict(
        os.environ,
        NUMBA_CACHE_DIR=str(tmp_path / "numba"),
        PYTHONPATH=os.pathsep.join([SRC, os.environ.get("PYTHONPATH", "")]),
        OPENBLAS_NUM_THREADS="1",
    )
    got = subprocess.run(
        [sys.executable, "-W", "ignore", "-c", textwrap.dedent(code)],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert got.returncode == 0, got.stderr[-2000:]
    return dict(json.loads(got.stdout.strip().splitlines()[-1]))


_LISTEN = """
    import json, sys
    from numba.core import event
    compiled = []

    class _L(event.Listener):
        def on_start(self, e):
            compiled.append(e.data["dispatcher"].py_func.__qualname__)

        def on_end(self, e):
            pass

    event.register("numba:compile", _L())
"""


def test_importing_the_solver_module_compiles_nothing(tmp_path: Path) -> None:
    out = _fresh(
        _LISTEN
        + """
    import bondpbc.sim._numba as m
    from bondpbc.sim._kernels import KERNEL_SIG
    print(json.dumps({"compiled": compiled, "sigs": len(m._rodas_core.signatures),
                      "same_sig": m.KERNEL_SIG == KERNEL_SIG}))
    """,
        tmp_path,
    )
    assert out == {"compiled": [], "sigs": 0, "same_sig": True}


def test_solver_compiled_once_for_its_one_signature() -> None:
    import numpy as np
    from numba.core.errors import NumbaExperimentalFeatureWarning

    from bondpbc.sim import _numba
    from bondpbc.sim._rodas_tab import _RODAS_SIG

    with warnings.catch_warnings():  # "first-class function type ... is experimental"
        warnings.simplefilter("ignore", NumbaExperimentalFeatureWarning)
        core = _numba._core()

    assert core is _numba._rodas_core
    # the integrator's arguments, then its work buffer and pivots
    assert core.signatures == [
        (*_RODAS_SIG.args, _numba._CORE_SIG.args[-2], _numba._CORE_SIG.args[-1])
    ]
    # compilation is disabled after that one signature: other argument types are refused
    # rather than silently compiling a second specialisation
    with pytest.raises(TypeError):
        core(*([np.zeros(1, dtype=np.float32)] * 21))
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        _numba.nothing  # noqa: B018


@pytest.mark.parametrize(
    ("module", "absent"),
    [
        ("bondpbc", ("numba", "sympy", "scipy", "matplotlib", "pandas", "dask", "pint")),
        ("bondpbc.cli", ("numba", "scipy", "matplotlib", "pandas", "dask", "cvxpy", "pint")),
        (
            "bondpbc.sim.metrics",
            ("scipy.signal", "matplotlib", "pandas", "dask", "cvxpy", "pint"),
        ),
        ("bondpbc.sim", ("scipy.signal", "matplotlib", "pandas", "dask", "cvxpy", "pint")),
    ],
)
def test_heavy_modules_load_only_when_used(
    module: str, absent: tuple[str, ...], tmp_path: Path
) -> None:
    out = _fresh(
        f"""
    import json, sys
    import {module}
    print(json.dumps({{"loaded": [m for m in {absent!r} if m in sys.modules]}}))
    """,
        tmp_path,
    )
    assert out == {"loaded": []}


def test_wk_filter_still_filters_after_deferred_import(tmp_path: Path) -> None:
    # scipy.signal is imported inside wk_filter: a fresh process that only imports
    # iso2631 and filters gets the textbook |Wk(4 Hz)| = 0.97 (ISO 2631-1 table)
    out = _fresh(
        """
    import json, sys
    import numpy as np
    from bondpbc.sim.iso2631 import wk_filter, wk_magnitude
    before = "scipy.signal" in sys.modules
    t = np.linspace(0.0, 20.0, 20001)
    aw = wk_filter(t, np.sin(2 * np.pi * 4.0 * t))
    print(json.dumps({"before": before, "after": "scipy.signal" in sys.modules,
                      "peak": float(np.abs(aw[t > 10]).max()),
                      "mag": float(wk_magnitude(np.array([4.0]))[0])}))
    """,
        tmp_path,
    )
    assert out["before"] is False and out["after"] is True
    assert abs(float(out["peak"]) - float(out["mag"])) < 2e-3  # steady state = |Wk|
    assert round(float(out["peak"]), 2) == 0.97
