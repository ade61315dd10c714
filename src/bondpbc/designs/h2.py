"""H2 / generalized-H2 synthesis of IDA-PBC designs for linear PH plants.

The problem (:mod:`bondpbc.designs.h2_problem`): minimise the H2 norm from the
disturbance ``w`` to weighted outputs (e.g. the Wk-weighted body acceleration) over
*plant-state* feedback ``u = u* + K (x - x*)``, subject to :class:`Limit` s
``scale * sqrt(c W c^T) <= limit`` on other outputs (RMS on a white disturbance, or
energy-to-peak: the actuator bound), a decay rate ``margin`` and a minimum modal damping
ratio ``min_damping`` of the plant's closed-loop modes.  Two solvers:

``method="lmi"`` (Prajna-style, everything linear)
    ``X = diag(X1, X2)`` (``X1`` on the plant states, ``X2`` on the filter states),
    ``Y = [Y1, 0]``, ``K = Y1 X1^-1``.  LMIs (Schur complements):
    ``Aa X + X Aa^T + Ga Y + Y^T Ga^T + Ea Ea^T <= 0``;
    ``[[w_j, c_j X + d_j Y], [., X]] >= 0`` with ``sum w_j`` minimised (objective);
    ``[[gamma^2, c X + d Y], [., X]] >= 0`` per limit.  The block-diagonal ``X`` is the
    standard *conservative* restriction that keeps ``K`` on the plant states (the filter
    states are not measured): the optimum is an upper bound on the true plant-state
    optimum.  The design is ``Pd = X1^-1``, ``F = A X1 + G Y1`` (matching exact by
    construction), ``Jd``/``Rd`` its skew / negated symmetric parts; the (1,1) block of the
    first LMI gives ``Rd >= Ea Ea^T / 2 >= 0``.  On the plant block, ``M = A X1 + G Y1``:
    ``M + M^T + 2 margin X1 <= 0`` (decay rate) and the conic sector of Chilali & Gahinet
    (IEEE TAC 41, 1996), ``[[sin t (M + M^T), cos t (M - M^T)], [cos t (M^T - M),
    sin t (M + M^T)]] <= 0`` with ``cos t = min_damping``, with the same ``X1``.
``method="direct"`` (:func:`h2_optimal`)
    The exact H2 cost ``sum_j c_j W(K) c_j^T`` (Lyapunov equation) and the exact limits,
    minimised over the ``m x n`` gains by SLSQP with analytic gradients
    (``dJ/dK = 2 (Ga^T L + d^T C) W P^T``, ``L`` the adjoint Lyapunov solution), started
    from the LMI solution: the true optimum over plant-state feedback (locally; checked by
    first-order optimality).  ``Pd`` then comes from ``Acl^T Pd + Pd Acl = -S^-2``
    (``S`` the energy scaling), so ``Rd = X S^-2 X / 2 > 0``: for a linear plant every
    stabilising feedback is an IDA-PBC design.  ``margin`` and ``min_damping`` are
    constraints on the plant modes' eigenvalues (gradients by eigenvalue perturbation).

Examples
--------
>>> from bondpbc.cases.suspension import plant
>>> from bondpbc.designs.h2_problem import Output, h2_problem
>>> pl = plant("appendix")
>>> a = Output.from_text(pl, "a_w", "p_s/M", derivative=True, weighting="wk")
>>> pr = h2_problem(pl, [a])
>>> r = h2_synthesis(pr, limits=[Limit("Vc", 1.0, scale=0.0318)])
>>> r.feasible, bool(r.h2_norm <= r.bound * (1 + 1e-6))
(True, True)
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np

from bondpbc.designs._cvx import sdp_solver, solve_sdp
from bondpbc.designs.h2_direct import cost_and_gradient, h2_optimal, problem_scale
from bondpbc.designs.h2_problem import H2Problem, Limit, Output, OutputText, h2_problem
from bondpbc.designs.h2_result import H2Result, _as_problem, _equilibrium, _finish, _infeasible
from bondpbc.designs.lmi import from_factors
from bondpbc.designs.methods import LMISynthesis
from bondpbc.errors import DesignError
from bondpbc.ph.system import PHSystem

__all__ = [
    "H2Result",
    "H2Synthesis",
    "Limit",
    "Output",
    "cost_and_gradient",
    "h2_design",
    "h2_optimal",
    "h2_synthesis",
    "problem_scale",
]

Approach = Literal["lmi", "direct"]
_OK = ("optimal", "optimal_inaccurate")


def h2_synthesis(
    plant: PHSystem | H2Problem,
    *,
    objective: Sequence[Output] = (),
    limits: Sequence[Limit] = (),
    margin: float = 0.0,
    min_damping: float = 0.0,
    control_weight: float = 0.0,
    x_star: Sequence[float] | None = None,
    solver: str | None = None,
) -> H2Result:
    """H2-optimal IDA-PBC design by LMIs with a plant-state gain (block-diagonal ``X``).

    Parameters
    ----------
    plant
        An :class:`~bondpbc.designs.h2_problem.H2Problem` (built once), or a linear PH plant
        together with ``objective``.
    objective
        Objective outputs when ``plant`` is a plant.
    limits
        :class:`Limit` s on outputs or control inputs (RMS or energy-to-peak).
    margin
        Decay rate: every closed-loop eigenvalue of the plant has ``Re <= -margin``.
    min_damping
        Minimum damping ratio of the plant's closed-loop modes (``0 <= .. < 1``).
    control_weight
        ``rho``: adds ``rho^2 * ||u||_2^2`` to the objective (default 0).
    x_star
        Target state (default the origin); ``u*`` is the constant input that holds it.
    solver
        cvxpy solver (default CLARABEL, else SCS).

    Returns
    -------
    H2Result
        ``feasible`` False with the solver status when the LMIs have no solution.

    Examples
    --------
    >>> from bondpbc.cases.suspension import h2_comfort_problem
    >>> pr = h2_comfort_problem("appendix")
    >>> r = h2_synthesis(pr, limits=[Limit("Vc", 1e-9, scale=1.0)])   # nearly no actuator
    >>> r.feasible
    False
    """
    import cvxpy as cp

    t0 = time.perf_counter()
    problem = _as_problem(plant, objective)
    limits = tuple(limits)
    for lim in limits:
        problem.row(lim.output)
    n, m = problem.n, len(problem.controls)
    na = problem.Aa.shape[0]
    s = problem.scaling
    S, Si = np.diag(s), np.diag(1.0 / s)
    At, Gt, Et = Si @ problem.Aa @ S, Si @ problem.Ga, Si @ problem.Ea
    # conditioning: X stands for the Gramian bound / e0^2 and each Schur row is normalised
    e0 = float(np.linalg.norm(Et, 2)) or 1.0
    Et = Et / e0
    X1 = cp.Variable((n, n), symmetric=True)
    X2 = cp.Variable((na - n, na - n), symmetric=True) if na > n else None
    Y1 = cp.Variable((m, n))
    X = X1 if X2 is None else cp.bmat([[X1, np.zeros((n, na - n))], [np.zeros((na - n, n)), X2]])
    Y = Y1 if X2 is None else cp.hstack([Y1, np.zeros((m, na - n))])
    eps = 1e-9
    lyap = At @ X + X @ At.T + Gt @ Y + Y.T @ Gt.T + Et @ Et.T
    cons = [X1 >> eps * np.eye(n), (lyap + lyap.T) / 2 << 0]
    Mp = At[:n, :n] @ X1 + Gt[:n] @ Y1  # plant block: modal constraints
    if margin > 0:
        cons.append(Mp + Mp.T + 2 * margin * X1 << 0)
    if min_damping > 0:
        if not min_damping < 1:
            raise DesignError(f"min_damping = {min_damping}: give a ratio in [0, 1)")
        th = math.acos(min_damping)
        sym_, skw = Mp + Mp.T, Mp - Mp.T
        sector = cp.bmat(
            [[math.sin(th) * sym_, math.cos(th) * skw], [-math.cos(th) * skw, math.sin(th) * sym_]]
        )
        cons.append((sector + sector.T) / 2 << 0)
    if X2 is not None:
        cons.append(X2 >> eps * np.eye(na - n))

    def eta(name: str) -> float:
        crow, d = problem.row(name)
        return float(np.linalg.norm(np.concatenate([crow * s, d]))) or 1.0

    def schur(bound: Any, name: str) -> Any:
        # r X r^T <= bound, with X = Gramian / e0^2 and r = row / eta
        crow, d = problem.row(name)
        h = eta(name)
        r = cp.reshape(((crow * s) @ X + d @ Y) / h, (1, na), order="C")
        M = cp.bmat([[cp.reshape(bound, (1, 1), order="C"), r], [r.T, X]])
        return (M + M.T) / 2 >> 0

    ws = []
    obj_names = problem.objective + (problem.controls if control_weight > 0 else ())
    ref = max(eta(nm) for nm in obj_names) ** 2
    for name in obj_names:
        w = cp.Variable(nonneg=True)  # (norm^2) / (e0 eta)^2
        cons.append(schur(w, name))
        wt = control_weight**2 if name in problem.controls else 1.0
        ws.append(w * (wt * eta(name) ** 2 / ref))
    for lim in limits:
        cons.append(schur(lim.gamma**2 / (e0 * eta(lim.output)) ** 2, lim.output))
    prob = cp.Problem(cp.Minimize(sum(ws)), cons)
    chosen = sdp_solver(solver)
    try:
        solve_sdp(prob, chosen)
        status = str(prob.status)
    except cp.error.SolverError as exc:
        status = f"solver_error: {exc}"
    if status not in _OK or X1.value is None or Y1.value is None:
        word = "infeasible" if "infeasible" in status else status
        return _infeasible(
            problem,
            f"{word}: no plant-state H2 design of '{problem.plant_name}' meets the limits "
            f"{[lim.describe() for lim in limits]} (solver {chosen} status {status})",
            limits,
            t0,
        )
    xs, us = _equilibrium(problem, x_star)
    lmi = from_factors(
        problem.A,
        problem.G,
        S[:n, :n],
        X1.value * e0**2,
        Y1.value * e0**2,
        xs,
        us,
        status=status,
        solver=chosen,
        margin=margin,
        states=problem.states,
        inputs=problem.controls,
    )
    bound = e0 * math.sqrt(max(float(prob.value), 0.0) * ref)
    return _finish(problem, lmi, "lmi", status, bound, limits, t0, margin, min_damping)


@dataclass(frozen=True)
class H2Synthesis(LMISynthesis):
    """Design method ``"h2"``: H2 synthesis (:func:`h2_synthesis` / :func:`h2_optimal`).

    Parameters
    ----------
    objective, outputs
        :class:`Output` s: the objective and the further outputs limits may name.
    limits
        :class:`Limit` s.
    disturbance
        Disturbance input names (default: all).
    level
        White level the objective's RMS is reported at.
    approach
        ``"lmi"`` (block-diagonal ``X``) or ``"direct"`` (exact cost from the LMI start).
    margin, min_damping
        Decay rate (default 0 here) and minimum damping ratio of the plant's modes.
    result
        A precomputed :class:`H2Result` to use instead of solving (:func:`h2_design`).

    Examples
    --------
    >>> H2Synthesis().name
    'h2'
    """

    objective: tuple[Output | OutputText, ...] = ()
    outputs: tuple[Output | OutputText, ...] = ()
    limits: tuple[Limit, ...] = ()
    disturbance: tuple[str, ...] | None = None
    level: float = 1.0
    approach: Approach = "lmi"
    control_weight: float = 0.0
    margin: float = 0.0
    min_damping: float = 0.0
    result: H2Result | None = field(default=None, compare=False)

    @property
    def name(self) -> str:
        """Method name used in results and JSON."""
        return "h2"

    def solve(self, plant: PHSystem, x_star: Mapping[str, float]) -> H2Result:
        """Run the synthesis on ``plant`` (the engine calls this).

        Examples
        --------
        >>> from bondpbc.cases.suspension import plant, h2_comfort_outputs
        >>> obj, outs = h2_comfort_outputs("appendix")
        >>> r = H2Synthesis(objective=obj, outputs=outs).solve(plant("appendix"), {})
        >>> r.feasible
        True
        """
        if self.result is not None:
            return self.result
        dist = self.disturbance

        def num(o: Output | OutputText) -> Output:
            return o.resolve(plant, dist) if isinstance(o, OutputText) else o

        problem = h2_problem(
            plant,
            [num(o) for o in self.objective],
            [num(o) for o in self.outputs],
            disturbance=dist,
            level=self.level,
        )
        xs = [float(x_star.get(nm, 0.0)) for nm in problem.states]
        fn = h2_optimal if self.approach == "direct" else h2_synthesis
        return fn(
            problem,
            limits=self.limits,
            control_weight=self.control_weight,
            x_star=xs,
            margin=self.margin,
            min_damping=self.min_damping,
        )


def h2_design(plant: PHSystem, result: H2Result, *, name: str = "", **spec: Any) -> H2Result:
    """Carry an H2 result through the design engine: the certified IDA-PBC ``Design``.

    The engine builds ``Hd = 1/2 (x - x*)^T Pd (x - x*)``, the law ``u = u* + K (x - x*)``
    and the certificate (matching, ``Jd`` skew, ``Rd >= 0``, eigenvalues, ``dHd/dt``, and
    the H2 entries of :attr:`H2Result.extra_checks`).  Costs sympy time: call it for the
    designs you keep, not per candidate.

    Examples
    --------
    >>> from bondpbc.cases.suspension import h2_comfort_problem, plant
    >>> r = h2_design(plant("appendix"), h2_synthesis(h2_comfort_problem("appendix")))
    >>> r.design.method, r.design.certificate.holds
    ('h2', True)
    """
    from bondpbc.designs.engine import design
    from bondpbc.designs.spec import DesignSpec

    target = {nm: float(v) for nm, v in zip(result.lmi.states, result.lmi.x_star)}
    d = design(
        DesignSpec(
            plant,
            target,
            H2Synthesis(result=result),
            name=name or f"{plant.name}_h2_{result.method}",
            **spec,
        )
    )
    return replace(result, design=d)
