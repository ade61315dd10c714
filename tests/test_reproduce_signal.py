"""A ``reproduce`` stopped by SIGTERM leaves no hidden staging folder next to ``--out``.

The report is written into ``.<out>.new-*`` beside the output folder and swapped in at
the end (:class:`bondpbc.report.output.ReportFolder`); an exception removes it, and a
SIGTERM is turned into one while the folder is open.  Before that, a ``kill`` (the
default SIGTERM: what a CI timeout or a closed terminal sends) left the staging folder
behind.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

SRC = str(Path(__file__).resolve().parents[1] / "src")


def _env() -> dict[str, str]:
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    env["PYTHONPATH"] = os.pathsep.join([SRC, env.get("PYTHONPATH", "")])
    return env


def _staging(parent: Path, name: str) -> list[str]:
    return sorted(p.name for p in parent.iterdir() if p.name.startswith(f".{name}."))


def _wait_for_staging(proc: subprocess.Popen[bytes], parent: Path, name: str) -> None:
    deadline = time.monotonic() + 120
    while not _staging(parent, name):
        if proc.poll() is not None:
            pytest.fail(f"the process ended ({proc.returncode}) before writing anything")
        if time.monotonic() > deadline:
            proc.kill()
            pytest.fail("no staging folder appeared within 120 s")
        time.sleep(0.05)


def test_report_folder_sigterm_removes_staging(tmp_path: Path) -> None:
    """The folder alone, in a process that is killed while it holds it open."""
    script = textwrap.dedent(
        f"""
        import time
        from bondpbc.report.output import ReportFolder, atomic_write
        with ReportFolder({str(tmp_path / "rep")!r}) as work:
            atomic_write(work / "half.md", "x")
            print("open", flush=True)
            time.sleep(60)
        """
    )
    proc = subprocess.Popen([sys.executable, "-c", script], env=_env(), stdout=subprocess.PIPE)
    assert proc.stdout is not None
    assert proc.stdout.readline().strip() == b"open"
    assert _staging(tmp_path, "rep"), "the staging folder should exist while the folder is open"
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(30) == 128 + signal.SIGTERM
    assert _staging(tmp_path, "rep") == []
    assert not (tmp_path / "rep").exists()  # nothing half-written took its place


@pytest.mark.parametrize("then", ["works on", "closes the folder"])
def test_report_folder_sigterm_inside_a_finaliser_is_not_lost(tmp_path: Path, then: str) -> None:
    """A SIGTERM whose ``SystemExit`` Python drops (raised while a ``__del__`` or an at-fork
    hook runs: seen in CI, logging's ``_releaseLock`` while the report forked its workers,
    and the run then wrote its report with exit code 0) still stops the run, and the
    folder is removed, whether the work goes on or the folder is closed at once."""
    rest = "time.sleep(30)" if then == "works on" else "pass"
    script = textwrap.dedent(
        f"""
        import os, signal, time
        from bondpbc.report.output import ReportFolder, atomic_write

        class Dropper:
            def __del__(self):
                os.kill(os.getpid(), signal.SIGTERM)
                for _ in range(1000):  # the handler runs here, inside the finaliser
                    pass

        with ReportFolder({str(tmp_path / "rep")!r}) as work:
            atomic_write(work / "half.md", "x")
            d = Dropper()
            del d
            {rest}
        """
    )
    t0 = time.monotonic()
    proc = subprocess.run(
        [sys.executable, "-c", script], env=_env(), capture_output=True, timeout=60
    )
    assert proc.returncode == 128 + signal.SIGTERM, proc.stderr.decode()
    assert time.monotonic() - t0 < 20  # stopped, not left to finish its sleep
    assert _staging(tmp_path, "rep") == []
    assert not (tmp_path / "rep").exists()


def test_report_folder_restores_the_unraisable_hook(tmp_path: Path) -> None:
    from bondpbc.report.output import ReportFolder

    before = sys.unraisablehook
    with ReportFolder(tmp_path / "rep"):
        assert sys.unraisablehook is not before
    assert sys.unraisablehook is before


def test_report_folder_restores_the_handler(tmp_path: Path) -> None:
    from bondpbc.report.output import ReportFolder

    before = signal.getsignal(signal.SIGTERM)
    with ReportFolder(tmp_path / "rep"):
        assert signal.getsignal(signal.SIGTERM) is not before
    assert signal.getsignal(signal.SIGTERM) is before
    assert (tmp_path / "rep").is_dir() and _staging(tmp_path, "rep") == []


def test_reproduce_killed_with_sigterm_leaves_no_staging_folder(tmp_path: Path) -> None:
    """The real command, killed in the middle of its work (workers running)."""
    out = tmp_path / "report"
    proc = subprocess.Popen(
        [sys.executable, "-m", "bondpbc", "reproduce", "--out", str(out), "--no-search"],
        env=_env(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        _wait_for_staging(proc, tmp_path, "report")
        time.sleep(1.0)  # into the work: workers forked, simulations running
        assert proc.poll() is None, "reproduce finished before it could be interrupted"
        proc.send_signal(signal.SIGTERM)
        code = proc.wait(60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert code == 128 + signal.SIGTERM
    assert _staging(tmp_path, "report") == []
    assert not out.exists()
