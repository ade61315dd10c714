"""Safe report folders: checked before the work, written aside, swapped in whole.

A report is written into a fresh temporary sibling of the output folder and moved into
place only when complete, so that an interrupted run (Ctrl-C, a crash) leaves either the
old report or the new one, never a mix (a ``SIGTERM`` while the folder is open is turned
into ``SystemExit(143)`` in this process, so that the staging folder is removed then
too; Python drops an exception raised while a finaliser or an at-fork hook runs, so a
dropped one is raised again as soon as that hook returns, and a folder closed after a
dropped one is removed, never swapped in).  Every file is written
through a temporary file
and :func:`os.replace`, which replaces a symbolic link standing where the file goes
instead of writing through it.  A marker file (:data:`MARKER`) says "this folder is a
bondpbc report"; a non-empty folder without it is refused unless ``force``.

Examples
--------
>>> import tempfile, pathlib
>>> with tempfile.TemporaryDirectory() as d:
...     target = pathlib.Path(d) / "rep"
...     with ReportFolder(target) as work:
...         _ = atomic_write(work / "report.md", "# hi\\n")
...     sorted(p.name for p in target.iterdir())
['.bondpbc-report', 'report.md']
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import sys
import tempfile
import threading
import time
from pathlib import Path
from types import FrameType, TracebackType
from typing import Any

from bondpbc.errors import OutputError

__all__ = ["MARKER", "ReportFolder", "atomic_write", "check_output_folder"]

#: the file that marks a folder as a bondpbc report (may be replaced by a new report)
MARKER = ".bondpbc-report"


def _umask() -> int:
    try:  # Linux: read it without changing it (os.umask would set it, process-wide)
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    return 0o022


def atomic_write(path: str | Path, data: str | bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename.

    A link at ``path`` is replaced, never followed; readers see the old or the new content.

    Examples
    --------
    >>> import tempfile, pathlib, os
    >>> with tempfile.TemporaryDirectory() as d:
    ...     keep = pathlib.Path(d, "precious.txt"); _ = keep.write_text("keep")
    ...     os.symlink(keep, pathlib.Path(d, "report.md"))
    ...     _ = atomic_write(pathlib.Path(d, "report.md"), "new")
    ...     keep.read_text(), pathlib.Path(d, "report.md").is_symlink()
    ('keep', False)
    """
    path = Path(path)
    raw = data.encode("utf-8") if isinstance(data, str) else data
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, 0o666 & ~_umask())  # mkstemp makes 0600; a report is to be read
        with os.fdopen(fd, "wb") as fh:
            fh.write(raw)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def check_output_folder(out_dir: str | Path, force: bool = False) -> Path:
    """The output folder as an absolute path, after every check that can be made up front.

    Raises
    ------
    OutputError
        Empty name; a path that exists and is not a folder; a non-empty folder that is not
        an earlier bondpbc report (no :data:`MARKER`) unless ``force``; a folder (or its
        parent) that cannot be written.

    Examples
    --------
    >>> check_output_folder("")
    Traceback (most recent call last):
    ...
    bondpbc.errors.OutputError: the output folder name is empty; give a folder (--out DIR)
    """
    if str(out_dir).strip() == "":
        raise OutputError("the output folder name is empty; give a folder (--out DIR)")
    out = Path(out_dir).expanduser()
    if out.is_symlink() and out.resolve().is_dir():
        out = out.resolve()
    out = Path(os.path.abspath(out))
    if out.exists() and not out.is_dir():
        raise OutputError(f"'{out}' exists and is not a folder; choose another --out")
    if out.is_dir():
        entries = [p.name for p in out.iterdir()]
        if entries and MARKER not in entries and not force:
            shown = ", ".join(sorted(entries)[:5]) + (", ..." if len(entries) > 5 else "")
            raise OutputError(
                f"'{out}' is not empty ({shown}) and is not an earlier bondpbc report (no "
                f"{MARKER} file); choose an empty or new folder, or pass --force to replace it"
            )
        if not os.access(out, os.W_OK | os.X_OK):
            raise OutputError(
                f"cannot write into '{out}' (permission denied); choose another --out"
            )
    parent = out.parent
    probe = parent
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir() or not os.access(probe, os.W_OK | os.X_OK):
        raise OutputError(
            f"cannot create '{out}': '{probe}' is not a writable folder; choose another --out"
        )
    return out


def _signal_later(thread: int | None, signum: int) -> None:
    """Send ``signum`` to ``thread`` 10 ms from now: a real signal, so that a ``sleep`` or
    a wait there is interrupted, sent once the hook that asked for it has returned."""
    time.sleep(0.01)
    if thread is not None:
        signal.pthread_kill(thread, signum)


class ReportFolder:
    """Context manager: a temporary sibling folder to write into, swapped in on success.

    On a clean exit the old folder (if any) is moved aside, the new one renamed into place
    and the old one deleted; on any exception (``KeyboardInterrupt`` too) the temporary
    folder is deleted and the old report is left untouched.

    Parameters
    ----------
    out_dir
        The final folder.
    force
        Replace a non-empty folder that is not an earlier bondpbc report.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     try:
    ...         with ReportFolder(pathlib.Path(d) / "r") as work:
    ...             _ = atomic_write(work / "half.md", "x")
    ...             raise KeyboardInterrupt
    ...     except KeyboardInterrupt:
    ...         pass
    ...     sorted(p.name for p in pathlib.Path(d).iterdir())
    []
    """

    def __init__(self, out_dir: str | Path, force: bool = False) -> None:
        self.out = check_output_folder(out_dir, force)
        self.work: Path | None = None
        self._pid = os.getpid()
        self._old_term: Any = None
        self._term: int | None = None  # the SIGTERM received while the folder was open
        self._old_hook: Any = None

    def _on_term(self, signum: int, frame: FrameType | None) -> None:
        if os.getpid() != self._pid:  # a forked child that kept the handler: just stop
            os._exit(128 + signum)
        self._term = signum
        raise SystemExit(128 + signum)  # unwinds through __exit__: the staging folder goes

    def _unraisable(self, unraisable: Any) -> None:
        """``sys.unraisablehook`` while the folder is open: a SIGTERM's ``SystemExit`` that
        Python dropped is raised again.

        An exception raised by a signal handler while a finaliser (``__del__``, a weakref
        callback) or an at-fork hook runs is printed as "Exception ignored" and dropped
        by Python.  Seen: logging's at-fork ``_releaseLock`` while the report forked its
        workers; the run then went on to write its report and exit with code 0.
        """
        if (
            unraisable.exc_type is SystemExit
            and self._term is not None
            and os.getpid() == self._pid
        ):
            main, signum = threading.main_thread().ident, self._term
            threading.Thread(target=_signal_later, args=(main, signum), daemon=True).start()
            return
        self._old_hook(unraisable)

    def _catch_term(self) -> None:
        """SIGTERM -> ``SystemExit`` while the folder is open (main thread only: a signal
        handler cannot be set elsewhere, and is delivered there)."""
        if threading.current_thread() is threading.main_thread():
            self._old_term = signal.signal(signal.SIGTERM, self._on_term)
            self._old_hook, sys.unraisablehook = sys.unraisablehook, self._unraisable

    def _release_term(self) -> None:
        if self._old_term is not None:
            signal.signal(signal.SIGTERM, self._old_term)
            self._old_term = None
        if self._old_hook is not None:
            sys.unraisablehook, self._old_hook = self._old_hook, None

    def __enter__(self) -> Path:
        self._catch_term()
        try:
            return self._enter()
        except BaseException:
            self._release_term()
            raise

    def _enter(self) -> Path:
        try:  # the real test of writability (os.access says yes to root everywhere)
            self.out.parent.mkdir(parents=True, exist_ok=True)
            tmp = tempfile.mkdtemp(dir=self.out.parent, prefix=f".{self.out.name}.new-")
        except OSError as exc:
            raise OutputError(
                f"cannot write the report next to '{self.out}' ({exc.strerror or exc}); "
                "choose another --out"
            ) from exc
        self.work = Path(tmp)
        marker = {"tool": "bondpbc", "written": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
        try:
            atomic_write(self.work / MARKER, json.dumps(marker) + "\n")
        except BaseException:
            shutil.rmtree(self.work, ignore_errors=True)
            raise
        return self.work

    def __exit__(
        self,
        kind: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        pending: list[int] = []
        if self._old_term is not None:  # no exception in the middle of the swap: deferred
            signal.signal(signal.SIGTERM, lambda signum, frame: pending.append(signum))
        swallowed = kind is None and self._term is not None  # its SystemExit was dropped
        try:
            self._exit(SystemExit if swallowed else kind)
        finally:
            self._release_term()
        if swallowed:
            raise SystemExit(128 + (self._term or 0))
        if pending and kind is None:
            raise SystemExit(128 + pending[0])

    def _exit(self, kind: type[BaseException] | None) -> None:
        assert self.work is not None
        if kind is not None:
            shutil.rmtree(self.work, ignore_errors=True)
            return
        old: Path | None = None
        if self.out.exists():
            old = Path(tempfile.mkdtemp(dir=self.out.parent, prefix=f".{self.out.name}.old-"))
            old.rmdir()
            os.rename(self.out, old)
        try:
            os.rename(self.work, self.out)
        except BaseException:
            if old is not None:
                os.rename(old, self.out)
            shutil.rmtree(self.work, ignore_errors=True)
            raise
        self.out.chmod(0o777 & ~_umask())
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
