"""IDA-PBC synthesis for linear port-Hamiltonian plants by linear matrix inequalities.

The plant is linear PH, ``x' = (J - R) Q x + G u`` (``Q`` the constant Hessian of ``H``,
``G`` the *control* columns of ``g``; disturbances are ignored).  A design is a target
``x' = F Pd (x - x*)`` with ``F = Jd - Rd``, ``Jd = -Jd^T``, ``Rd = Rd^T >= 0``,
``Pd > 0`` (so ``Hd = 1/2 (x - x*)^T Pd (x - x*)``), reached by the static law
``u = u* + K (x - x*)`` (Prajna, van der Schaft & Meinsma, *Systems & Control Letters*
45 (2002); Ortega, Liu & Su's 2012 tutorial: feasible iff the plant is stabilisable).

Derivation (with ``A = (J - R) Q``, ``X = Pd^{-1}``)
----------------------------------------------------
Matching ``A + G K = F Pd`` holds for some ``K`` iff ``G_perp (F X^{-1} - A) = 0``,
i.e. iff ``F - A X = G Y`` for some ``Y`` (the rows of ``G_perp`` span the left null
space of ``G``); then ``K = Y Pd = G_plus (F Pd - A)``.  So instead of imposing the
matching equation as an equality we *parametrise* every matching ``F`` as
``F = A X + G Y``: matching is exact by construction, and ``Jd``, ``Rd`` are the skew and
(negated) symmetric parts of ``F``.  What remains is linear in ``(X, Y)``:

* ``X >= I`` (``Pd > 0``; the problem is a cone, so this normalisation costs nothing),
* ``F + F^T + 2 margin X <= 0``, i.e. ``Rd >= margin X``.  With ``Vd = Hd``,
  ``dVd/dt = -(x-x*)^T Pd Rd Pd (x-x*) <= -2 margin Vd``: every closed-loop eigenvalue has
  real part ``<= -margin``.  ``margin = 0`` only asks ``Rd >= 0`` (stability, asymptotic
  only if the damping is detectable; read ``closed_loop_eigenvalues``),
* optional :class:`LMIStructure` constraints: fixed entries or zero patterns of ``Jd``
  and ``Rd``.

Held constant sources (inputs of role ``"source"``, ``plant.held``) are folded into the
plant first (:func:`bondpbc.designs.local.local_plant`): they enter ``x*``, ``u*`` and the
drift ``c``, and ``u_star`` is then of the local plant's inputs (the controls, plus the
part of the source only the control can hold, when ``J - R`` does not reach it).

The LMI is solved in scaled coordinates ``x = S z`` with ``S = diag(|Q_ii|^{-1/2})``
(a congruence, which keeps skew/symmetric/definite and zero patterns), because physical
plants mix stiffnesses of 1e5 with masses of 1e2.

Examples
--------
>>> import sympy as sp
>>> from bondpbc.ph.system import PHSystem
>>> from bondpbc.symbols import sym
>>> p, q = sym("p"), sym("q")
>>> plant = PHSystem((p, q), p**2 / 2 + 4 * q**2 / 2, sp.Matrix([[0, -1], [1, 0]]),
...                  sp.zeros(2, 2), sp.Matrix([1, 0]), (sym("F"),))
>>> res = synthesize(plant, {"q": 0.5})
>>> res.feasible, bool(res.min_eig_Pd > 0), bool(max(res.closed_loop_eigenvalues.real) < 0)
(True, True, True)
>>> round(float(res.u_star[0]), 6)  # the spring force to hold q = 0.5
2.0
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import sympy as sp

from bondpbc.designs._cvx import sdp_solver, solve_sdp
from bondpbc.designs.certificate import Check
from bondpbc.designs.linear_plant import annihilator, equilibrium, linear_data, numeric_matrix
from bondpbc.ph.system import PHSystem

Objective = Literal["min_gain", "feasibility"]

_OK = ("optimal", "optimal_inaccurate")


@dataclass(frozen=True)
class LMIStructure:
    """Optional constraints on the synthesised ``Jd``, ``Rd`` and the objective.

    Parameters
    ----------
    Jd_fixed
        ``(i, j) -> value``: entries of ``Jd`` to fix (the skew partner ``(j, i)`` is fixed
        to ``-value`` automatically).  Use :meth:`keep_J` to fix all of ``Jd = J``.
    Rd_fixed
        ``(i, j) -> value``: entries of ``Rd`` to fix (``(j, i)`` follows by symmetry).
    Jd_zero, Rd_zero
        Index pairs forced to zero (shorthand for fixing to 0).
    Rd_pattern
        If given, the only ``(i, j)`` (with their transposes) where ``Rd`` may be non-zero.
    objective
        ``"min_gain"`` (default): minimise ``||Y||_F`` in the scaled coordinates, a bound on
        the feedback gain; ``"feasibility"``: any feasible point.

    Examples
    --------
    >>> s = LMIStructure(Rd_pattern=((0, 0),), objective="feasibility")
    >>> s.Rd_pattern, s.objective
    (((0, 0),), 'feasibility')
    """

    Jd_fixed: Mapping[tuple[int, int], float] = field(default_factory=dict)
    Rd_fixed: Mapping[tuple[int, int], float] = field(default_factory=dict)
    Jd_zero: tuple[tuple[int, int], ...] = ()
    Rd_zero: tuple[tuple[int, int], ...] = ()
    Rd_pattern: tuple[tuple[int, int], ...] | None = None
    objective: Objective = "min_gain"

    @staticmethod
    def keep_J(plant: PHSystem, **kwargs: object) -> LMIStructure:
        """A structure with ``Jd = J`` fixed (numeric ``J`` of ``plant``), only ``Rd`` free.

        Examples
        --------
        >>> import sympy as sp
        >>> from bondpbc.ph.system import PHSystem
        >>> from bondpbc.symbols import sym
        >>> p, q = sym("p"), sym("q")
        >>> pl = PHSystem((p, q), p**2 / 2 + q**2 / 2, sp.Matrix([[0, -1], [1, 0]]),
        ...               sp.zeros(2, 2), sp.Matrix([1, 0]), (sym("F"),))
        >>> LMIStructure.keep_J(pl).Jd_fixed[(0, 1)]
        -1.0
        """
        J = numeric_matrix(plant, plant.J, "J")
        fixed = {(i, j): float(J[i, j]) for i in range(plant.n) for j in range(i + 1, plant.n)}
        return LMIStructure(Jd_fixed=fixed, **kwargs)  # type: ignore[arg-type]


@dataclass(frozen=True)
class LMIResult:
    """The outcome of :func:`synthesize` (numeric; check ``feasible`` first).

    Attributes
    ----------
    Pd, Jd, Rd
        ``Hd = 1/2 (x - x*)^T Pd (x - x*)``, closed loop ``x' = (Jd - Rd) Pd (x - x*)``.
    K
        Gain (control inputs x states): ``u = u_star + K (x - x_star)``.
    feasible
        True when the solver found a point *and* every numerical post-check holds.
    status
        The solver status, plus the failing post-checks when there are any.
    solver
        The cvxpy solver used.
    min_eig_Pd
        Smallest eigenvalue of ``Pd``.
    closed_loop_eigenvalues
        Eigenvalues of ``A + G K`` (equal to those of ``(Jd - Rd) Pd``).
    x_star, u_star
        The target state and the constant input that holds it.
    matching_residual
        ``||G_perp (F Pd - A)|| / max(||A||, 1)`` (Frobenius).
    min_eig_Rd
        Smallest eigenvalue of ``Rd``.
    checks
        The post-checks as :class:`~bondpbc.designs.certificate.Check` objects.
    states, inputs
        State names and control-input names, in the order of the matrices.
    """

    Pd: np.ndarray
    Jd: np.ndarray
    Rd: np.ndarray
    K: np.ndarray
    feasible: bool
    status: str
    solver: str
    min_eig_Pd: float
    closed_loop_eigenvalues: np.ndarray
    x_star: np.ndarray = field(default_factory=lambda: np.zeros(0))
    u_star: np.ndarray = field(default_factory=lambda: np.zeros(0))
    matching_residual: float = float("nan")
    min_eig_Rd: float = float("nan")
    checks: tuple[Check, ...] = ()
    states: tuple[str, ...] = ()
    inputs: tuple[str, ...] = ()

    def law(self) -> dict[str, sp.Expr]:
        """The control law as ``input name -> expression`` in the state symbols.

        Examples
        --------
        >>> import numpy as np
        >>> r = LMIResult(np.eye(1), np.zeros((1, 1)), np.eye(1), np.array([[-2.0]]),
        ...               True, "optimal", "CLARABEL", 1.0, np.array([-1.0]),
        ...               np.array([0.0]), np.array([0.5]), states=("q",), inputs=("u",))
        >>> r.law()
        {'u': 0.5 - 2.0*q}
        """
        from bondpbc.symbols import sym

        xs = [sym(s) for s in self.states]
        out: dict[str, sp.Expr] = {}
        for i, name in enumerate(self.inputs):
            e = sp.Float(float(self.u_star[i]))
            for j, x in enumerate(xs):
                e = e + sp.Float(float(self.K[i, j])) * (x - sp.Float(float(self.x_star[j])))
            out[name] = sp.expand(e)
        return out

    def Hd(self) -> sp.Expr:
        """The desired energy ``1/2 (x - x*)^T Pd (x - x*)`` as a sympy expression.

        Examples
        --------
        >>> import numpy as np
        >>> r = LMIResult(np.eye(1) * 2, np.zeros((1, 1)), np.eye(1), np.zeros((1, 1)),
        ...               True, "optimal", "CLARABEL", 2.0, np.array([-1.0]),
        ...               np.array([0.0]), np.array([0.0]), states=("q",), inputs=("u",))
        >>> r.Hd()
        1.0*q**2
        """
        from bondpbc.symbols import sym

        dx = sp.Matrix([sym(s) - sp.Float(float(v)) for s, v in zip(self.states, self.x_star)])
        return sp.expand((dx.T * sp.Matrix(self.Pd) * dx)[0, 0] / 2)


# --------------------------------------------------------------------- the verb
def synthesize(
    plant: PHSystem,
    x_star: Mapping[str, float] | None = None,
    structure: LMIStructure | None = None,
    *,
    margin: float = 1e-3,
    solver: str | None = None,
    tol: float = 1e-7,
) -> LMIResult:
    """Find ``Pd > 0``, ``Jd``, ``Rd`` and a gain ``K`` that match a linear PH plant.

    Parameters
    ----------
    plant
        A linear PH plant (quadratic ``H``, constant ``J``, ``R``, ``g``; parameters numeric).
    x_star
        Target state, name -> value; the states left out are solved from
        ``G_perp (A x* + c) = 0`` (least norm in the scaled coordinates when that does not
        fix them); default: every state solved for, which gives the origin when ``c = 0``.
    structure
        Optional constraints on ``Jd``/``Rd`` and the objective (:class:`LMIStructure`).
    margin
        Required decay rate: ``Rd >= margin Pd^{-1}``, so every closed-loop eigenvalue has
        ``Re <= -margin``.  ``0`` asks only ``Rd >= 0``.
    solver
        A cvxpy solver name; default CLARABEL if installed, else SCS.
    tol
        Tolerance of the post-checks (relative matching residual, ``Rd`` eigenvalues
        relative to ``||Rd||``).

    Returns
    -------
    LMIResult
        ``feasible`` False (with the solver status, e.g. ``'infeasible'``) when no design
        exists, e.g. for a plant with an uncontrollable mode of ``Re > -margin``.

    Raises
    ------
    DesignError
        Non-linear plant, no control input, an ``x_star`` that no constant input holds,
        unknown state names.

    Examples
    --------
    >>> import sympy as sp
    >>> from bondpbc.ph.system import PHSystem
    >>> from bondpbc.symbols import sym
    >>> x1, x2 = sym("x1"), sym("x2")
    >>> bad = PHSystem((x1, x2), x1**2 / 2 - x2**2 / 2, sp.zeros(2, 2),
    ...                sp.diag(0, 1), sp.Matrix([1, 0]), (sym("u"),))
    >>> r = synthesize(bad)          # x2' = x2 is unstable and not actuated
    >>> r.feasible, r.status.startswith("infeasible")
    (False, True)
    """
    import cvxpy as cp

    if plant.indices("source"):  # held sources: designed on the plant with them folded in
        from bondpbc.designs.local import local_plant

        plant = local_plant(plant, x_star or {})[0]
    structure = structure or LMIStructure()
    A, G, c, Q = linear_data(plant)
    n, m = G.shape
    names = plant.state_names
    ctrl_names = tuple(plant.input_names[i] for i in plant.indices("control"))
    G_perp, G_plus = annihilator(G)
    xs = equilibrium(plant, A, c, G_perp, x_star or {}, Q)
    u_star = -G_plus @ (A @ xs + c)

    # scaled coordinates x = S z
    d = np.abs(np.diag(Q))
    s = np.where(d > 0, 1.0 / np.sqrt(np.where(d > 0, d, 1.0)), 1.0)
    S = np.diag(s)
    Si = np.diag(1.0 / s)
    Az, Gz = Si @ A @ S, Si @ G

    Xz = cp.Variable((n, n), symmetric=True)
    Yz = cp.Variable((m, n))
    Fz = Az @ Xz + Gz @ Yz
    Fx = S @ Fz @ S  # F in the plant's coordinates (S diagonal)
    Jx = (Fx - Fx.T) / 2
    Rx = -(Fx + Fx.T) / 2
    cons = [Xz >> np.eye(n), Fz + Fz.T + 2 * margin * Xz << 0]
    for (i, j), v in structure.Jd_fixed.items():
        cons.append(Jx[i, j] == v)
    for i, j in structure.Jd_zero:
        cons.append(Jx[i, j] == 0)
    for (i, j), v in structure.Rd_fixed.items():
        cons.append(Rx[i, j] == v)
    zero_r = set(structure.Rd_zero)
    if structure.Rd_pattern is not None:
        allowed = {tuple(p) for p in structure.Rd_pattern}
        allowed |= {(j, i) for i, j in allowed}
        zero_r |= {(i, j) for i in range(n) for j in range(i, n) if (i, j) not in allowed}
    for i, j in sorted(zero_r):
        cons.append(Rx[i, j] == 0)
    gain = cp.norm(Yz, "fro") if structure.objective == "min_gain" else 0
    obj = cp.Minimize(gain)
    prob = cp.Problem(obj, cons)
    chosen = sdp_solver(solver)
    try:
        solve_sdp(prob, chosen)
        status = str(prob.status)
    except cp.error.SolverError as exc:
        status = f"solver_error: {exc}"

    nan = np.full((n, n), np.nan)
    if status not in _OK or Xz.value is None or Yz.value is None:
        word = "infeasible" if "infeasible" in status else status
        return LMIResult(
            Pd=nan,
            Jd=nan,
            Rd=nan,
            K=np.full((m, n), np.nan),
            feasible=False,
            status=f"{word}: no Pd > 0, Jd, Rd match '{plant.name}' with decay margin "
            f"{margin} (solver status {status}); the plant may not be stabilisable",
            solver=chosen,
            min_eig_Pd=float("nan"),
            closed_loop_eigenvalues=np.full(n, np.nan),
            x_star=xs,
            u_star=u_star,
            states=names,
            inputs=ctrl_names,
        )
    return _post_check(
        plant,
        A,
        G,
        G_perp,
        S,
        Xz.value,
        Yz.value,
        xs,
        u_star,
        status,
        chosen,
        margin,
        tol,
        names,
        ctrl_names,
    )


def _post_check(
    plant: PHSystem,
    A: np.ndarray,
    G: np.ndarray,
    G_perp: np.ndarray,
    S: np.ndarray,
    Xz: np.ndarray,
    Yz: np.ndarray,
    xs: np.ndarray,
    u_star: np.ndarray,
    status: str,
    solver: str,
    margin: float,
    tol: float,
    names: tuple[str, ...],
    inputs: tuple[str, ...],
) -> LMIResult:
    Xz = (Xz + Xz.T) / 2
    Si = np.diag(1.0 / np.diag(S))
    Pdz = np.linalg.inv(Xz)
    Pdz = (Pdz + Pdz.T) / 2
    Pd = Si @ Pdz @ Si  # Pd = S^{-T} Pdz S^{-1}
    Kz = Yz @ Pdz
    K = Kz @ Si
    Fz = (Si @ A @ S) @ Xz + (Si @ G) @ Yz
    F = S @ Fz @ S
    Jd = (F - F.T) / 2
    Rd = -(F + F.T) / 2
    Fcl = (Jd - Rd) @ Pd
    resid = float(np.linalg.norm(G_perp @ (Fcl - A)) / max(float(np.linalg.norm(A)), 1.0))
    eig_pd = float(np.min(np.linalg.eigvalsh(Pd)))
    eig_rd = float(np.min(np.linalg.eigvalsh(Rd)))
    cl = np.linalg.eigvals(A + G @ K)
    cl = cl[np.lexsort((cl.imag, cl.real))]
    rd_scale = max(float(np.linalg.norm(Rd, 2)), 1e-300)
    checks = (
        Check(
            "matching",
            resid < tol,
            f"||G_perp (F Pd - A)|| / ||A|| = {resid:.3e}",
            {"relative_residual": resid},
        ),
        Check("Pd > 0", eig_pd > 0, f"min eig Pd = {eig_pd:.6g}", {"min_eig": eig_pd}),
        Check("Jd skew", True, "Jd = (F - F^T)/2 by construction"),
        Check(
            "Rd >= 0", eig_rd >= -tol * rd_scale, f"min eig Rd = {eig_rd:.6g}", {"min_eig": eig_rd}
        ),
        Check(
            "closed-loop eigenvalues",
            bool(np.all(cl.real < 0)) if margin > 0 else True,
            "max Re = " + f"{float(np.max(cl.real)):.6g}",
            {"real": cl.real.tolist(), "imag": cl.imag.tolist()},
        ),
    )
    failed = [c.name for c in checks if not c.holds]
    stat = status if not failed else f"{status} but post-checks failed: {', '.join(failed)}"
    return LMIResult(
        Pd=Pd,
        Jd=Jd,
        Rd=Rd,
        K=K,
        feasible=not failed,
        status=stat,
        solver=solver,
        min_eig_Pd=eig_pd,
        closed_loop_eigenvalues=cl,
        x_star=xs,
        u_star=u_star,
        matching_residual=resid,
        min_eig_Rd=eig_rd,
        checks=checks,
        states=names,
        inputs=inputs,
    )


def from_factors(
    A: np.ndarray,
    G: np.ndarray,
    S: np.ndarray,
    Xz: np.ndarray,
    Yz: np.ndarray,
    x_star: np.ndarray,
    u_star: np.ndarray,
    *,
    status: str = "optimal",
    solver: str = "",
    margin: float = 0.0,
    tol: float = 1e-7,
    states: tuple[str, ...] = (),
    inputs: tuple[str, ...] = (),
) -> LMIResult:
    """The design ``(Pd, Jd, Rd, K)`` of Prajna's factors ``X = S Xz S``, ``Y = Yz S``.

    ``Pd = X^-1``, ``F = A X + G Y`` (so matching holds by construction), ``Jd``/``Rd``
    the skew / negated symmetric parts of ``F``, ``K = Y Pd``; the same post-checks as
    :func:`synthesize` (for factors from another synthesis, e.g. H2, or from a given
    gain with ``Xz`` from a Lyapunov equation).

    Examples
    --------
    >>> A = np.array([[0.0, -1.0], [1.0, 0.0]]); G = np.array([[1.0], [0.0]])
    >>> r = from_factors(A, G, np.eye(2), np.eye(2), np.array([[-1.0, 0.0]]),
    ...                  np.zeros(2), np.zeros(1), states=("p", "q"), inputs=("F",))
    >>> r.K.tolist(), bool(r.min_eig_Rd >= 0), round(r.matching_residual, 12)
    ([[-1.0, 0.0]], True, 0.0)
    """
    from bondpbc.designs.linear_plant import annihilator

    G_perp, _ = annihilator(G)
    return _post_check(
        None,  # type: ignore[arg-type]
        A,
        G,
        G_perp,
        S,
        Xz,
        Yz,
        x_star,
        u_star,
        status,
        solver,
        margin,
        tol,
        states,
        inputs,
    )
