"""Numeric data of a linear port-Hamiltonian plant, for LMI synthesis.

``x' = A x + c + G u`` with ``A = (J - R) Q`` (``Q`` the constant Hessian of ``H``),
``c = (J - R) dH/dx(0)`` and ``G`` the control columns of ``g``.

Examples
--------
>>> import sympy as sp
>>> from bondpbc.ph.system import PHSystem
>>> from bondpbc.symbols import sym
>>> p, q = sym("p"), sym("q")
>>> pl = PHSystem((p, q), p**2 / 2 + 4 * q**2 / 2, sp.Matrix([[0, -1], [1, 0]]),
...               sp.zeros(2, 2), sp.Matrix([1, 0]), (sym("F"),))
>>> A, G, c, Q = linear_data(pl)
>>> Q.tolist()
[[1.0, 0.0], [0.0, 4.0]]
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import sympy as sp

from bondpbc.designs.matching import hessian
from bondpbc.errors import DesignError, ParameterError
from bondpbc.ph.system import PHSystem


def numeric_matrix(plant: PHSystem, mat: sp.MatrixBase, what: str) -> np.ndarray:
    """``mat`` with the plant's parameters substituted, as a float array.

    Raises :class:`~bondpbc.errors.DesignError` if ``mat`` depends on the states and
    :class:`~bondpbc.errors.ParameterError` if a symbol has no value.

    Examples
    --------
    >>> import sympy as sp
    >>> from bondpbc.ph.system import PHSystem
    >>> from bondpbc.symbols import sym
    >>> p = sym("p")
    >>> pl = PHSystem((p,), p**2 / 2, sp.zeros(1, 1), sp.Matrix([[sym("b")]]),
    ...               sp.Matrix([1]), (sym("F"),), {"b": 0.5})
    >>> numeric_matrix(pl, pl.R, "R")
    array([[0.5]])
    """
    states = set(plant.states)
    if any(mat.has(x) for x in states):
        dep = sorted(x.name for x in states if mat.has(x))
        raise DesignError(
            f"plant '{plant.name}' is not linear: {what} depends on the states {dep}; "
            "LMI synthesis needs a linear PH plant, linearise it first "
            "(bondpbc.ph.linear.linearize_ph(plant, x_eq, u_eq) is a PH system that synthesize "
            "and design accept; design with method 'lmi' does this at x* itself)"
        )
    num = sp.Matrix(mat).subs(plant.param_symbols)
    free = sorted(s.name for s in num.free_symbols)
    if free:
        raise ParameterError(
            f"plant '{plant.name}': {what} has symbols without a value: {free}; give them in params"
        )
    return np.array(num.evalf(), dtype=float)


def linear_data(plant: PHSystem) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(A, G, c, Q)`` of a linear PH plant: ``x' = A x + c + G u`` (control columns only).

    ``Q`` is the Hessian of ``H``, ``A = (J - R) Q`` and ``c = (J - R) dH/dx(0)`` (non-zero
    when ``H`` has linear terms).  Raises :class:`~bondpbc.errors.DesignError` for a
    non-linear plant.

    Examples
    --------
    >>> import sympy as sp
    >>> from bondpbc.ph.system import PHSystem
    >>> from bondpbc.symbols import sym
    >>> p, q = sym("p"), sym("q")
    >>> pl = PHSystem((p, q), p**2 / 2 + 4 * q**2 / 2, sp.Matrix([[0, -1], [1, 0]]),
    ...               sp.zeros(2, 2), sp.Matrix([1, 0]), (sym("F"),))
    >>> A, G, c, Q = linear_data(pl)
    >>> A.tolist(), G.ravel().tolist()
    ([[0.0, -4.0], [1.0, 0.0]], [1.0, 0.0])
    """
    from bondpbc.designs.feedthrough import refuse_feedthrough

    refuse_feedthrough(plant, "LMI synthesis (linear_data)")
    xs = list(plant.states)
    hess = hessian(plant.H, xs)  # sympy.hessian's entries, derived once per plant
    if any(hess.has(x) for x in xs):
        dep = sorted(x.name for x in xs if hess.has(x))
        raise DesignError(
            f"plant '{plant.name}' is not linear: the Hessian of H depends on {dep}; "
            "LMI synthesis needs a quadratic H and constant J, R, g, linearise it first "
            "(bondpbc.ph.linear.linearize_ph(plant, x_eq, u_eq) is a PH system that synthesize "
            "and design accept; design with method 'lmi' does this at x* itself)"
        )
    Q = numeric_matrix(plant, hess, "the Hessian of H")
    J = numeric_matrix(plant, plant.J, "J")
    R = numeric_matrix(plant, plant.R, "R")
    ctrl = plant.indices("control")
    if not ctrl:
        raise DesignError(f"plant '{plant.name}' has no control input; nothing to design")
    g = numeric_matrix(plant, plant.g, "g")
    G = g[:, list(ctrl)]
    grad0 = plant.grad_H().subs(dict.fromkeys(xs, 0))
    g0 = numeric_matrix(plant, grad0, "dH/dx at 0")
    c = ((J - R) @ g0).ravel()
    return (J - R) @ Q, G, c, Q


def annihilator(G: np.ndarray, tol: float = 1e-10) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal ``G_perp`` (rows span the left null space) and ``G_plus = pinv(G)``.

    Examples
    --------
    >>> G_perp, G_plus = annihilator(np.array([[0.0], [0.0], [-1.0], [0.0]]))
    >>> G_perp.shape, float(abs(G_perp @ [0, 0, -1.0, 0]).max()), (G_plus @ [0, 0, -1, 0]).tolist()
    ((3, 4), 0.0, [1.0])
    """
    u, s, _ = np.linalg.svd(G)
    rank = int(np.sum(s > tol * max(1.0, s[0] if s.size else 1.0)))
    return u[:, rank:].T, np.linalg.pinv(G)


def equilibrium(
    plant: PHSystem,
    A: np.ndarray,
    c: np.ndarray,
    G_perp: np.ndarray,
    x_star: Mapping[str, float],
    Q: np.ndarray,
) -> np.ndarray:
    """``x*`` from the given components; the others solve ``G_perp (A x + c) = 0``.

    Least norm (in coordinates scaled by ``|Q_ii|^{1/2}``) where that does not fix them;
    :class:`~bondpbc.errors.DesignError` when no constant input can hold the result.

    Examples
    --------
    >>> import sympy as sp
    >>> from bondpbc.ph.system import PHSystem
    >>> from bondpbc.symbols import sym
    >>> p, q = sym("p"), sym("q")
    >>> pl = PHSystem((p, q), p**2 / 2 + 4 * q**2 / 2, sp.Matrix([[0, -1], [1, 0]]),
    ...               sp.zeros(2, 2), sp.Matrix([1, 0]), (sym("F"),))
    >>> A, G, c, Q = linear_data(pl)
    >>> equilibrium(pl, A, c, annihilator(G)[0], {"q": 0.5}, Q).tolist()
    [0.0, 0.5]
    """
    names = plant.state_names
    n = len(names)
    xs = np.zeros(n)
    for k, v in x_star.items():
        if k not in names:
            raise DesignError(
                f"x_star names '{k}', which is not a state of '{plant.name}' "
                f"(states: {', '.join(names)})"
            )
        xs[names.index(k)] = float(v)
    free = [i for i in range(n) if names[i] not in x_star]
    if free and G_perp.shape[0]:
        d = np.abs(np.diag(Q))[free]
        col = np.where(d > 0, 1.0 / np.sqrt(np.where(d > 0, d, 1.0)), 1.0)
        M = G_perp @ A[:, free] * col
        sol, *_ = np.linalg.lstsq(M, -G_perp @ (A @ xs + c), rcond=None)
        xs[free] = sol * col
    resid = G_perp @ (A @ xs + c)
    scale = max(1.0, float(np.linalg.norm(A)) * float(np.linalg.norm(xs)))
    if float(np.linalg.norm(resid)) > 1e-9 * scale:
        raise DesignError(
            f"no constant input holds x* = {dict(zip(names, xs.tolist()))}: "
            f"g_perp f(x*) = {resid.tolist()} is not zero; choose another x* "
            "(or leave out components to have them solved for)"
        )
    return xs


def disturbance_columns(
    plant: PHSystem, names: Sequence[str] | None = None
) -> tuple[np.ndarray, tuple[str, ...]]:
    """``(E, names)``: the numeric ``g`` columns of the disturbance inputs.

    Parameters
    ----------
    plant
        A PH plant with constant ``g``.
    names
        Disturbance input names (default: every input with role ``"disturbance"``); a
        name that is not a disturbance input is a :class:`~bondpbc.errors.DesignError`.

    Examples
    --------
    >>> from bondpbc.cases.suspension import plant
    >>> E, names = disturbance_columns(plant("appendix"))
    >>> names, E.ravel().tolist()
    (('vin',), [0.0, 0.0, 0.0, 1.0])
    """
    from bondpbc.designs.feedthrough import refuse_feedthrough

    refuse_feedthrough(plant, "disturbance_columns")
    dist = plant.indices("disturbance")
    known = tuple(plant.input_names[i] for i in dist)
    chosen = known if names is None else tuple(names)
    bad = [n for n in chosen if n not in known]
    if bad:
        raise DesignError(
            f"{bad} are not disturbance inputs of '{plant.name}' (disturbance inputs: "
            f"{list(known) or 'none'}); give the input role 'disturbance' in the model"
        )
    if not chosen:
        raise DesignError(
            f"plant '{plant.name}' has no disturbance input; an H2 design needs one "
            "(an input with role 'disturbance')"
        )
    g = numeric_matrix(plant, plant.g, "g")
    cols = [plant.input_names.index(n) for n in chosen]
    return g[:, cols], chosen
