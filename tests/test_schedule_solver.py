"""The first-run task of the solver group (``report.schedule.compile_solver``) loads the
integrator and the interpreter instead of simulating a model: it must still leave both
in numba's cache, fresh, so that the run's other processes load them instead of
compiling them again."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

CHECK = """
from bondpbc.report import schedule
assert not schedule.cached("solver"), "the cache was not empty"
schedule.compile_solver()
import bondpbc.sim._numba as integrator
core = integrator._rodas_core
assert core.signatures == [integrator._CORE_SIG.args], core.signatures
assert schedule.cached("solver")
"""

LOAD = """
import time
from bondpbc.report import schedule
assert schedule.cached("solver")
c0 = time.process_time()
schedule.compile_solver()  # from the cache now
print(time.process_time() - c0)
"""


@pytest.mark.slow
def test_compile_solver_fills_the_cache(tmp_path: Path) -> None:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba"), OPENBLAS_NUM_THREADS="1")
    got = subprocess.run(
        [sys.executable, "-c", CHECK], env=env, capture_output=True, text=True, timeout=600
    )
    assert got.returncode == 0, got.stderr[-2000:]
    assert "compiling the solver" in got.stderr  # the first-run notice, said once
    again = subprocess.run(
        [sys.executable, "-c", LOAD], env=env, capture_output=True, text=True, timeout=600
    )
    assert again.returncode == 0, again.stderr[-2000:]
    assert "compiling" not in again.stderr
    assert float(again.stdout.strip()) < 2.0  # loaded, not compiled (6-10 CPU s)
