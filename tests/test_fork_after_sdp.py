"""A process that has solved a design SDP can still fork workers that solve one.

Clarabel's default thread pool, started by a large enough solve, is inherited by a
forked child without its threads, and the child's next solve waited for ever (found by
forking after ``cases.suspension_h2.h2_optimal``, the search's H2-bounds start: the
child never returned).  The designs run Clarabel on one thread
(:func:`bondpbc.designs._cvx.solve_sdp`).
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

SRC = str(Path(__file__).resolve().parents[1] / "src")


def test_forked_child_solves_after_the_parent_solved() -> None:
    script = textwrap.dedent(
        """
        import os
        from bondpbc.cases.suspension_baselines import SuspensionLimits
        from bondpbc.cases.suspension_h2 import h2_optimal

        K = h2_optimal("appendix", SuspensionLimits(1.0, 0.3, 0.08)).K
        threads = len(os.listdir("/proc/self/task"))
        pid = os.fork()
        if pid == 0:
            k2 = h2_optimal("table51", SuspensionLimits(0.9, 0.3, 0.08)).K
            os._exit(0 if k2.shape == K.shape else 1)
        _, status = os.waitpid(pid, 0)
        print(threads, os.waitstatus_to_exitcode(status))
        """
    )
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    env["PYTHONPATH"] = os.pathsep.join([SRC, env.get("PYTHONPATH", "")])
    out = subprocess.run(
        [sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    threads, child = out.stdout.split()
    assert child == "0"
    assert threads == "1"  # no solver thread pool left behind in the parent
