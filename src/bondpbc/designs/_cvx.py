"""One way to solve the designs' convex programs (the LMI, H2 and saturation-region SDPs).

:func:`solve_sdp` picks the solver (CLARABEL when installed, else SCS) and runs CLARABEL
on one thread.  Clarabel's default (``max_threads = 0``: as many as it likes) starts a
thread pool inside its Rust library on a large enough problem; a process forked after
that (bondpbc's report and search pools fork their workers) inherits the pool's state
but not its threads, and its next CLARABEL solve waits for them for ever.  Measured on
the quarter car's H2 design: the parent's solve left two extra threads, and the forked
child's solve never returned; with one thread, same gain to the printed digits, and the
child finished.  These programs are small (tens of variables), so one thread costs
nothing measurable.

Examples
--------
>>> import cvxpy as cp
>>> x = cp.Variable()
>>> prob = cp.Problem(cp.Minimize(x), [x >= 2])
>>> solve_sdp(prob, None) in ("CLARABEL", "SCS"), round(float(x.value), 6)
(True, 2.0)
"""

from __future__ import annotations

from typing import Any

__all__ = ["sdp_solver", "solve_sdp"]


def sdp_solver(solver: str | None) -> str:
    """``solver``, or the default: CLARABEL if installed, else SCS.

    Examples
    --------
    >>> sdp_solver("SCS"), sdp_solver(None) in ("CLARABEL", "SCS")
    ('SCS', True)
    """
    import cvxpy as cp

    return solver or ("CLARABEL" if "CLARABEL" in cp.installed_solvers() else "SCS")


def solve_sdp(prob: Any, solver: str | None) -> str:
    """Solve the cvxpy problem ``prob`` with ``solver`` (or the default); returns its name.

    Parameters
    ----------
    prob
        A ``cvxpy.Problem``.
    solver
        A cvxpy solver name, or ``None`` for CLARABEL if installed, else SCS.

    Returns
    -------
    str
        The solver used.  cvxpy's ``SolverError`` propagates.

    Examples
    --------
    >>> import cvxpy as cp
    >>> x = cp.Variable()
    >>> solve_sdp(cp.Problem(cp.Minimize(x), [x >= 1]), "SCS")
    'SCS'
    """
    chosen = sdp_solver(solver)
    if chosen.upper() == "CLARABEL":
        prob.solve(solver=chosen, max_threads=1)
    else:
        prob.solve(solver=chosen)
    return chosen
