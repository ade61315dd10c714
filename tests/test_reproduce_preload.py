"""What ``reproduce`` builds before its workers fork is what they would build themselves:
numba's registries (a worker's first compiled call then imports no more of numba)."""

from __future__ import annotations

import os
import sys

import numpy as np
import pytest

from bondpbc.report.compute import _numba_registries


def _numba_modules() -> set[str]:
    return {m for m in sys.modules if m.split(".")[0] in ("numba", "llvmlite")}


@pytest.mark.skipif(not hasattr(os, "fork"), reason="the report's workers are forked")
def test_a_forked_workers_first_compiled_call_builds_no_registry() -> None:
    from bondpbc.sim._expm import expm_pade13

    _numba_registries()
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:  # pragma: no cover - the child reports through the pipe
        before = _numba_modules()
        got = expm_pade13(np.zeros((2, 2)))  # exp(0) = I
        new = sorted(_numba_modules() - before)
        os.write(write, f"{len(new)} {float(np.abs(got - np.eye(2)).max())}".encode())
        os._exit(0)
    os.close(write)
    out = os.read(read, 1000).decode().split()
    os.waitpid(pid, 0)
    assert out[0] == "0" and float(out[1]) < 1e-15
