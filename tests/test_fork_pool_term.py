"""A fork pool's workers under a parent that handles SIGTERM in Python (the report folder
does): ``Pool.terminate`` must end them (``bondpbc._fork.pool_worker_init``)."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest

_CYCLES = textwrap.dedent(
    """
    import multiprocessing as mp, os, signal, sys
    from bondpbc._fork import pool_worker_init
    PID = os.getpid()
    def on_term(signum, frame):  # as bondpbc.report.output.ReportFolder's
        if os.getpid() != PID:
            os._exit(128 + signum)
        raise SystemExit(128 + signum)
    signal.signal(signal.SIGTERM, on_term)
    init = pool_worker_init if sys.argv[1] == "init" else None
    ctx = mp.get_context("fork")
    for k in range(int(sys.argv[2])):
        with ctx.Pool(2, initializer=init) as pool:  # exits by Pool.terminate
            pool.map_async(sum, [range(20000)] * 2, chunksize=1).get()
    print("done")
    """
)


@pytest.mark.skipif(not hasattr(os, "fork"), reason="fork pools only")
def test_pool_terminate_ends_workers_with_the_initializer() -> None:
    # without the initializer this hung after 61 and 66 cycles (two runs, measured): an
    # idle worker that missed the SIGTERM waits on the queue's lock for ever
    got = subprocess.run(
        [sys.executable, "-c", _CYCLES, "init", "300"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert got.returncode == 0, got.stderr
    assert got.stdout.strip() == "done"
