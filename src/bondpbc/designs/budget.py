"""Budgets on symbolic work: a size pre-check and a time limit around one sympy call.

A sympy call such as ``solve`` cannot be stopped from outside safely in every case; the
two guards here are the ones that work:

* :func:`check_size` refuses expressions past a size (operation count, polynomial degree)
  *before* the call, at no cost;
* :func:`bounded` runs the call under a wall-clock limit: in the main thread with
  ``SIGALRM`` (``signal.setitimer``), which interrupts the pure-Python sympy code the way
  Ctrl-C does (the exception derives from ``BaseException`` so that no ``except
  Exception`` inside sympy swallows it); the previous handler and timer are restored.
  Outside the main thread (or without ``SIGALRM``) only the size pre-check applies.

Either way the step stops with a :class:`BudgetExceeded` (a
:class:`~bondpbc.errors.DesignError`) naming the step and saying what to try.

Examples
--------
>>> import sympy as sp
>>> from bondpbc.designs.budget import Budget, bounded
>>> x = sp.Symbol("x")
>>> bounded("solve x^2 = 4", sp.solve, x**2 - 4, x, budget=Budget(seconds=10))
[-2, 2]
>>> check_size("solve", [x**999], Budget(max_degree=100), hint="give every state in target")
Traceback (most recent call last):
...
bondpbc.designs.budget.BudgetExceeded: solve: the expressions are too large for symbolic \
work (degree 999 > 100); give every state in target
"""

from __future__ import annotations

import math
import signal
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any, TypeVar

import sympy as sp

from bondpbc.errors import DesignError
from bondpbc.expr import as_sympy, refuse_text

__all__ = [
    "DEFAULT",
    "TARGET",
    "Budget",
    "BudgetExceeded",
    "alarm_call",
    "bounded",
    "check_size",
    "solve",
]

T = TypeVar("T")


class BudgetExceeded(DesignError):
    """A symbolic step went past its time or size budget (the message names the step).

    Examples
    --------
    >>> issubclass(BudgetExceeded, DesignError)
    True
    """


@dataclass(frozen=True)
class Budget:
    """Limits for one symbolic step.

    Attributes
    ----------
    seconds
        Wall-clock limit of the call (main thread only).
    max_ops
        Largest ``count_ops`` of the expressions handed to the call.
    max_degree
        Largest polynomial degree in any one symbol.

    Examples
    --------
    >>> Budget().seconds
    20.0
    """

    seconds: float = 20.0
    max_ops: int = 5000
    max_degree: int = 60

    def __post_init__(self) -> None:
        if not (self.seconds > 0 and math.isfinite(self.seconds)):
            raise DesignError(f"Budget(seconds={self.seconds!r}): give a positive number")


#: the budget of the engine's symbolic steps unless told otherwise
DEFAULT = Budget()


class _Expired(BaseException):
    """Raised by the alarm inside the bounded call (BaseException: not swallowed)."""


def _degree(e: sp.Expr) -> int:
    """The largest exponent of a symbol in ``e`` (integer powers; 0 when none)."""
    top = 0
    for p in e.atoms(sp.Pow):
        if p.base.free_symbols and p.exp.is_Integer:
            top = max(top, abs(int(p.exp)))
    return top


def check_size(
    step: str, exprs: Iterable[sp.Expr], budget: Budget = DEFAULT, hint: str = ""
) -> None:
    """Refuse expressions too large for symbolic work, before calling anything.

    Examples
    --------
    >>> x = sp.Symbol("x")
    >>> check_size("solve", [x**2 - 1])   # small: nothing happens
    """
    exprs = [as_sympy(e, step) for e in exprs]
    ops = sum(sp.count_ops(e) for e in exprs)
    deg = max([_degree(e) for e in exprs] or [0])
    what = []
    if ops > budget.max_ops:
        what.append(f"{ops} operations > {budget.max_ops}")
    if deg > budget.max_degree:
        what.append(f"degree {deg} > {budget.max_degree}")
    if what:
        raise BudgetExceeded(
            f"{step}: the expressions are too large for symbolic work ({'; '.join(what)})"
            + (f"; {hint}" if hint else "")
        )


def bounded(
    step: str,
    fn: Callable[..., T],
    *args: Any,
    budget: Budget = DEFAULT,
    hint: str = "",
    **kwargs: Any,
) -> T:
    """``fn(*args, **kwargs)`` within ``budget.seconds`` of wall-clock time.

    Raises
    ------
    BudgetExceeded
        When the time is up (the message names ``step``, the limit and ``hint``).

    Examples
    --------
    >>> bounded("sum", sum, [1, 2, 3])
    6
    """
    try:
        return alarm_call(budget.seconds, _Expired, fn, *args, **kwargs)
    except _Expired as exc:
        raise BudgetExceeded(
            f"{step}: stopped after {exc.args[0]:g} s (time budget)" + (f"; {hint}" if hint else "")
        ) from None


def alarm_call(
    seconds: float, error: type[BaseException], fn: Callable[..., T], *args: Any, **kwargs: Any
) -> T:
    """``fn(*args, **kwargs)``, stopped by ``error(limit)`` raised after ``seconds`` of wall
    time (``limit``: ``seconds``, or less when an outer alarm ends sooner).

    A ``SIGALRM`` that repeats every 0.05 s once the time is up: Python runs a signal
    handler at the next bytecode, which may be inside a ``__del__`` or a GC callback,
    where an exception is printed and dropped; the next alarm then stops the call.  After
    the call a late alarm does nothing.  An outer alarm (another ``alarm_call`` around
    this one) gets back what is left of its time.  Outside the main thread, or where
    ``SIGALRM`` does not exist, ``fn`` runs without a limit.

    Examples
    --------
    >>> import time
    >>> try:
    ...     alarm_call(0.05, TimeoutError, time.sleep, 5.0)
    ... except TimeoutError as exc:
    ...     print("stopped after", exc.args[0])
    stopped after 0.05
    """
    usable = threading.current_thread() is threading.main_thread() and hasattr(signal, "SIGALRM")
    if not usable:
        return fn(*args, **kwargs)
    armed = [True]
    old_delay, old_interval = signal.getitimer(signal.ITIMER_REAL)
    limit = min(seconds, old_delay) if old_delay > 0 else seconds
    limit = max(float(limit), 1e-3)

    def expire(signum: int, frame: Any) -> None:
        if armed[0]:
            raise error(limit)

    previous = signal.signal(signal.SIGALRM, expire)
    t0 = time.monotonic()
    try:
        signal.setitimer(signal.ITIMER_REAL, limit, _REPEAT)
        return fn(*args, **kwargs)
    finally:
        armed[0] = False
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
        if old_delay > 0:  # an outer timer: give it back what is left of it
            left = max(old_delay - (time.monotonic() - t0), 1e-3)
            signal.setitimer(signal.ITIMER_REAL, left, old_interval)


#: seconds between repeated alarms once a budget has run out
_REPEAT = 0.05


#: the budget of one ``solve`` for the target equilibrium (two may run: symbolic, numeric)
TARGET = Budget(seconds=10.0)


def solve(step: str, eqs: list[sp.Expr], unknowns: list[sp.Symbol], budget: Budget = TARGET) -> Any:
    """``sympy.solve(eqs, unknowns, dict=True)`` under :func:`check_size` and :func:`bounded`.

    Examples
    --------
    >>> x = sp.Symbol("x")
    >>> solve("x*", [x - 1], [x])
    [{x: 1}]
    """
    hint = (
        "give every state in [design.target] (then nothing is solved), simplify H, "
        "or give [design.box] so a numeric root can be searched"
    )
    refuse_text(eqs, unknowns, what=step)
    check_size(step, eqs, budget, hint)
    return bounded(step, sp.solve, eqs, unknowns, dict=True, budget=budget, hint=hint)
