"""``report.schedule``: which compiled code a run must compile first (numba's cache test).

A group counts as compiled only when numba would *use* its cache: an index in the folder
numba looks in for that source file, written by this numba version for the file's
current content.  (Before, any ``rodas-*.nbi`` anywhere under ``NUMBA_CACHE_DIR`` counted,
so a cache filled from another checkout made a first run skip its compile tasks and
compile in the parent instead.)
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numba
import pytest

from bondpbc.report import schedule

MODULE = """
import numba

@numba.njit(cache=True)
def twice(x):
    return 2.0 * x
"""


def _compile_in_fresh_process(folder: Path, cache: Path) -> None:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), PYTHONPATH=str(folder))
    subprocess.run(
        [sys.executable, "-c", "import tiny; assert tiny.twice(1.5) == 3.0"],
        env=env,
        check=True,
        capture_output=True,
    )


def test_fresh_stale_and_elsewhere(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    src, cache = tmp_path / "src", tmp_path / "cache"
    src.mkdir()
    mod = src / "tiny.py"
    mod.write_text(MODULE)
    monkeypatch.setattr(numba.config, "CACHE_DIR", str(cache))
    assert not schedule.fresh_in_cache(mod, "twice")  # nothing compiled yet
    _compile_in_fresh_process(src, cache)
    assert schedule.fresh_in_cache(mod, "twice")
    assert not schedule.fresh_in_cache(mod, "thrice")
    # the same file in another folder: numba keys its cache folder on the path
    other = tmp_path / "other"
    other.mkdir()
    (other / "tiny.py").write_text(MODULE)
    assert not schedule.fresh_in_cache(other / "tiny.py", "twice")
    # the source edited: numba's stamp (a hash of the file) no longer matches
    mod.write_text(MODULE + "# edited\n")
    assert not schedule.fresh_in_cache(mod, "twice")


def test_empty_cache_queues_every_group(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from bondpbc.report.tasks import TaskPool

    monkeypatch.setattr(numba.config, "CACHE_DIR", str(tmp_path / "empty"))
    assert not any(schedule.cached(g) for g in schedule.GROUPS)

    class Recorder(TaskPool):
        def __init__(self) -> None:
            super().__init__(1)
            self.seen: list[str] = []

        def submit_all(self, tasks, first=False):  # type: ignore[no-untyped-def]
            self.seen.extend(t.name for t in tasks)  # recorded, not run

    pool = Recorder()
    got = schedule.submit_compilations(pool)
    assert got == {g: f"compile:{g}" for g in schedule.GROUPS}
    assert pool.seen == list(got.values())


@pytest.mark.parametrize("group", sorted(schedule.GROUPS))
def test_every_group_names_cached_compiled_functions_where_they_live(group: str) -> None:
    """A moved function (a module split) must move here too: else the group never counts
    as compiled and every warm run queues its compile task again."""
    import importlib

    from numba.core.caching import NullCache
    from numba.core.registry import CPUDispatcher

    for file, name in schedule.GROUPS[group]:
        module = "bondpbc." + file.removesuffix(".py").replace("/", ".")
        fn = getattr(importlib.import_module(module), name)
        assert isinstance(fn, CPUDispatcher), (file, name)
        assert fn.__module__ == module, (file, name, fn.__module__)
        assert not isinstance(fn._cache, NullCache), f"{file}:{name} is not cached"
