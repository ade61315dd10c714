"""Independent pieces of the report run side by side in forked worker processes.

A :class:`TaskPool` runs :class:`Task` s (a top-level function and its arguments) in
child processes made by ``fork``: a child starts from the parent's memory, so it
re-imports nothing and sees every object the parent built before the task was submitted.
At most ``workers`` children run at once (default: the CPUs this process may use), so the
machine is not oversubscribed; the parent keeps working meanwhile and collects results
with :meth:`TaskPool.result`.  A task may have its own time limit, counted from its start:
a child still running then is terminated by its handle and reported as ``"timeout"``.
Children ignore Ctrl-C (it reaches the whole process group); the pool terminates every
child it started when it is left, normally or not.  Where ``fork`` is not available the
tasks run in the parent, one after the other (no time limit).  While the pool is open the
heap is frozen for the cyclic collector (:func:`bondpbc._fork.freeze_heap`, again before
each fork), so that neither the parent nor a child walks the inherited objects.

Examples
--------
>>> with TaskPool(workers=2) as pool:
...     pool.submit(Task("a", pow, (2, 10)))
...     pool.submit(Task("b", divmod, (7, 0)))
...     a, b = pool.result("a"), pool.result("b")
>>> a.status, a.value
('ok', 1024)
>>> b.status, b.message
('error', 'ZeroDivisionError: integer division or modulo by zero')
"""

from __future__ import annotations

import multiprocessing as mp
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from types import TracebackType
from typing import Any

from bondpbc._fork import (
    available_cpus,
    freeze_heap,
    fresh_tqdm_locks,
    heap_frozen,
    unfreeze_heap,
)

__all__ = ["Task", "TaskOutcome", "TaskPool", "available_cpus"]


@dataclass(frozen=True)
class Task:
    """One independent piece of work: ``fn(*args)``, its value picklable.

    Attributes
    ----------
    name
        Unique key of the task in its pool.
    fn, args
        A module-level function and its arguments.
    timeout
        Seconds allowed from the task's start (None: no limit).
    after
        Names of tasks that must have finished (whatever their outcome) before this one
        starts: e.g. the task that compiles and caches the code this one loads.  A queued
        task waiting for others lets the tasks behind it start first.

    Examples
    --------
    >>> Task("sum", sum, ([1, 2],)).name
    'sum'
    """

    name: str
    fn: Callable[..., Any]
    args: tuple[Any, ...] = ()
    timeout: float | None = None
    after: tuple[str, ...] = ()


@dataclass(frozen=True)
class TaskOutcome:
    """What a task gave.

    Attributes
    ----------
    name
        The task's name.
    status
        ``"ok"``, ``"error"`` (it raised, or its process died) or ``"timeout"``.
    value
        The function's value when ok.
    message
        Why, when not ok (``ErrorType: message``).
    seconds
        Wall time from the task's start to its end (or to the time limit).
    cpu_seconds
        CPU time (user + system) the task's process spent on it (0.0 when unknown: a
        timeout, a crash); on a loaded machine the figure that says what the work costs.
    started
        When the task started (``time.perf_counter()`` of the pool's process; 0.0 when
        unknown): with ``seconds``, where it sat in the run (``TaskPool.spans``).
    here
        The task ran in the pool's own process (no ``fork`` on this platform, or
        :meth:`TaskPool.result` with ``here``): its CPU time is then also the caller's.

    Examples
    --------
    >>> TaskOutcome("x", "ok", 1).ok
    True
    """

    name: str
    status: str
    value: Any = None
    message: str = ""
    seconds: float = 0.0
    cpu_seconds: float = 0.0
    started: float = 0.0
    here: bool = False

    @property
    def ok(self) -> bool:
        """The task finished and returned a value."""
        return self.status == "ok"


def _call(task: Task) -> tuple[str, Any, str, float]:
    c0 = time.process_time()
    try:
        status, value, message = "ok", task.fn(*task.args), ""
    except Exception as exc:  # reported as the task's outcome, never raised in the child
        status, value, message = "error", None, f"{type(exc).__name__}: {exc}"
    return status, value, message, time.process_time() - c0


_fresh_locks = fresh_tqdm_locks


def _child(task: Task, conn: Connection) -> None:  # pragma: no cover - child process
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent stops children by handle
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # not a handler the parent set for itself
    _fresh_locks()
    status, value, message, cpu = _call(task)
    try:
        conn.send((status, value, message, cpu))
    except Exception as exc:  # the value does not pickle
        conn.send(("error", None, f"{type(exc).__name__} sending the result: {exc}", cpu))
    conn.close()


@dataclass
class _Running:
    task: Task
    proc: Any
    conn: Connection
    start: float


class TaskPool:
    """Run :class:`Task` s in at most ``workers`` forked children; see the module docstring.

    Parameters
    ----------
    workers
        Children running at once (default :func:`available_cpus`).

    Examples
    --------
    >>> with TaskPool(1) as pool:
    ...     pool.submit(Task("slow", time.sleep, (5.0,), timeout=0.2))
    ...     pool.result("slow").status
    'timeout'
    """

    def __init__(self, workers: int | None = None) -> None:
        self.workers = max(1, workers or available_cpus())
        self._fork = "fork" in mp.get_all_start_methods()
        self._queue: list[Task] = []
        self._running: dict[str, _Running] = {}
        self._done: dict[str, TaskOutcome] = {}
        self._names: set[str] = set()
        #: whether this pool started the heap's freeze (_freeze): close then ends it
        self._froze: bool | None = None

    def __enter__(self) -> TaskPool:
        self._freeze()  # and again before each fork (_start)
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def submit(self, task: Task, first: bool = False) -> None:
        """Queue ``task``; it starts as soon as a worker is free (``first``: before the
        tasks already queued).

        Examples
        --------
        >>> with TaskPool(1) as pool:
        ...     pool.submit(Task("t", len, ("abc",)))
        ...     pool.result("t").value
        3
        """
        self.submit_all([task], first)

    def submit_all(self, tasks: Sequence[Task], first: bool = False) -> None:
        """Queue ``tasks`` in their order (``first``: all of them before the tasks already
        queued), then start what the free workers can take.

        One call, not one :meth:`submit` per task: a worker that falls free between two
        submits would otherwise take a task queued earlier before the later ones of
        ``tasks`` are queued.

        Examples
        --------
        >>> with TaskPool(1) as pool:
        ...     pool.submit(Task("slow", time.sleep, (0.2,)))
        ...     pool.submit(Task("last", abs, (-1,)))
        ...     pool.submit_all([Task("a", abs, (-2,)), Task("b", abs, (-3,))], first=True)
        ...     _ = [pool.result(n) for n in ("slow", "a", "b", "last")]
        ...     [n for n, _ in sorted(pool.spans(0.0).items(), key=lambda kv: kv[1])]
        ['slow', 'a', 'b', 'last']
        """
        batch: list[Task] = []
        for task in tasks:
            if task.name in self._names or task.name in {t.name for t in batch}:
                raise ValueError(f"task '{task.name}' was already submitted; give each a new name")
            known = self._names | {t.name for t in batch}
            unknown = [a for a in task.after if a not in known]
            if unknown:
                raise ValueError(
                    f"task '{task.name}' waits for {unknown}, which were not submitted; "
                    "submit them first"
                )
            batch.append(task)
        self._names.update(t.name for t in batch)
        if first:
            self._queue[:0] = batch
        else:
            self._queue.extend(batch)
        self._pump(0.0)

    @property
    def names(self) -> frozenset[str]:
        """Every task submitted so far.

        Examples
        --------
        >>> TaskPool(1).names
        frozenset()
        """
        return frozenset(self._names)

    def seconds(self) -> dict[str, float]:
        """Wall time of every task finished so far, by name (its start to its end).

        Examples
        --------
        >>> with TaskPool(1) as pool:
        ...     pool.submit(Task("t", abs, (-2,)))
        ...     _ = pool.result("t")
        ...     sorted(pool.seconds())
        ['t']
        """
        return {name: out.seconds for name, out in self._done.items()}

    def cpu_seconds(self) -> dict[str, float]:
        """CPU time of every task finished so far, by name (see :class:`TaskOutcome`).

        Examples
        --------
        >>> with TaskPool(1) as pool:
        ...     pool.submit(Task("t", sum, (range(10**5),)))
        ...     _ = pool.result("t")
        ...     pool.cpu_seconds()["t"] >= 0.0
        True
        """
        return {name: out.cpu_seconds for name, out in self._done.items()}

    def spans(self, origin: float) -> dict[str, tuple[float, float]]:
        """Start and end of every task finished so far, in seconds after ``origin`` (a
        ``time.perf_counter()`` of this process), by name.

        Examples
        --------
        >>> t0 = time.perf_counter()
        >>> with TaskPool(1) as pool:
        ...     pool.submit(Task("t", abs, (-2,)))
        ...     _ = pool.result("t")
        ...     a, b = pool.spans(t0)["t"]
        >>> 0.0 <= a <= b
        True
        """
        return {
            name: (out.started - origin, out.started - origin + out.seconds)
            for name, out in self._done.items()
        }

    def poll(self) -> None:
        """Collect the tasks that finished and start queued ones on the freed workers, now,
        without waiting (call it between pieces of work done in this process: otherwise a
        worker that finishes stays idle until the next ``submit`` or ``result``).

        Examples
        --------
        >>> with TaskPool(1) as pool:
        ...     pool.submit(Task("a", time.sleep, (0.1,)))
        ...     pool.submit(Task("b", abs, (-1,)))
        ...     time.sleep(0.5)
        ...     pool.poll()  # "a" is collected, "b" starts
        ...     sorted(pool.seconds())
        ['a']
        """
        self._pump(0.0)

    def result(self, name: str, here: bool = False) -> TaskOutcome:
        """Wait for the task ``name`` and return its outcome.

        ``here``: if the task has not started yet (every worker busy) but could (the
        tasks it waits for are done) and has no time limit, run it in this process now
        instead of waiting for a worker: a caller with nothing else to do then works
        instead of idling (its outcome says ``here``).

        Examples
        --------
        >>> with TaskPool(1) as pool:
        ...     pool.submit(Task("t", abs, (-2,)))
        ...     pool.result("t").seconds >= 0.0
        True
        >>> with TaskPool(1) as pool:
        ...     pool.submit(Task("busy", time.sleep, (0.5,)))
        ...     pool.submit(Task("next", abs, (-3,)))
        ...     out = pool.result("next", here=True)
        ...     out.value, out.here, pool.result("busy").here
        (3, True, False)
        """
        if name not in self._names:
            raise KeyError(f"no task named '{name}' was submitted")
        if here and name not in self._done:
            self._pump(0.0)
            task = next((t for t in self._queue if t.name == name), None)
            if (
                task is not None
                and task.timeout is None
                and all(a in self._done for a in task.after)
            ):
                self._queue.remove(task)
                self._run_here(task)
        while name not in self._done:
            self._pump(0.5)
        return self._done[name]

    def close(self) -> None:
        """Terminate every child still running (by its handle) and drop queued tasks."""
        self._queue.clear()
        for r in self._running.values():
            if r.proc.is_alive():
                r.proc.terminate()
        for r in self._running.values():
            r.proc.join(5)
            r.conn.close()
        self._running.clear()
        if self._froze:  # frozen by this pool (not by a caller or an outer pool)
            unfreeze_heap()
        self._froze = None

    # -------------------------------------------------------------- internals
    def _start(self, task: Task) -> None:
        if not self._fork:  # no fork here: run in this process
            self._run_here(task)
            return
        ctx = mp.get_context("fork")
        recv, send = ctx.Pipe(duplex=False)
        proc = ctx.Process(target=_child, args=(task, send), daemon=True)
        self._freeze()  # the heap so far: not walked by the collector here or in the child
        proc.start()
        send.close()
        self._running[task.name] = _Running(task, proc, recv, time.perf_counter())

    def _freeze(self) -> None:
        """The heap frozen (:func:`bondpbc._fork.freeze_heap`); the first time, whether it
        was frozen already (by a caller or an outer pool: then not unfrozen by close)."""
        if self._froze is None:
            self._froze = not heap_frozen()
        freeze_heap()

    def _finish(
        self, name: str, status: str, value: Any = None, message: str = "", cpu: float = 0.0
    ) -> None:
        r = self._running.pop(name)
        self._done[name] = TaskOutcome(
            name, status, value, message, time.perf_counter() - r.start, cpu, r.start
        )
        if r.proc.is_alive() and status == "timeout":
            r.proc.terminate()
        r.proc.join(5)
        r.conn.close()

    def _run_here(self, task: Task) -> None:
        t0 = time.perf_counter()
        status, value, message, cpu = _call(task)
        self._done[task.name] = TaskOutcome(
            task.name, status, value, message, time.perf_counter() - t0, cpu, t0, here=True
        )

    def _next(self) -> Task | None:
        """The first queued task whose ``after`` tasks are all done (removed), or None."""
        for i, task in enumerate(self._queue):
            if all(a in self._done for a in task.after):
                return self._queue.pop(i)
        return None

    def _fill(self) -> None:
        while self._queue and len(self._running) < self.workers:
            task = self._next()
            if task is None:
                return
            self._start(task)

    def _pump(self, wait_s: float) -> None:
        self._fill()
        if not self._running:
            return
        now = time.perf_counter()
        limits = [
            r.start + r.task.timeout - now
            for r in self._running.values()
            if r.task.timeout is not None
        ]
        ready = wait([r.conn for r in self._running.values()], max(0.0, min([wait_s, *limits])))
        for name, r in list(self._running.items()):
            if r.conn in ready:
                try:
                    status, value, message, cpu = r.conn.recv()
                except EOFError:  # the child died without a word
                    r.proc.join(5)
                    status, value, cpu = "error", None, 0.0
                    message = f"worker process exited with code {r.proc.exitcode}"
                self._finish(name, status, value, message, cpu)
            elif r.task.timeout is not None and time.perf_counter() - r.start >= r.task.timeout:
                self._finish(name, "timeout", message=f"did not finish within {r.task.timeout:g} s")
        self._fill()
