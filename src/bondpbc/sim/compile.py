"""From a PHSystem or ClosedLoop to numbers: numeric matrices, vectorised outputs, numba kernels.

Everything symbolic (sympy jacobians, the affinity check, lambdify, numba compilation) is
done once per system object and cached, so that a sweep of many scenarios pays it once.
Parameters are arguments of the compiled functions (a vector in :attr:`Model.param_names`
order), so ``params=`` overrides never recompile.

The sympy expressions compiled here come from :class:`~bondpbc.ph.system.PHSystem` objects
(built by the safe parser or by code), never from user text.

Examples
--------
>>> import sympy as sp
>>> from bondpbc.symbols import sym
>>> from bondpbc.ph.system import PHSystem
>>> from bondpbc.sim.compile import model_of
>>> p, q, F = sym("p"), sym("q"), sym("F")
>>> s = PHSystem((p, q), p**2 / 2 + q**2 / 2, sp.Matrix([[0, -1], [1, 0]]),
...              sp.zeros(2, 2), sp.Matrix([1, 0]), (F,))
>>> mdl = model_of(s)
>>> mdl.affine, mdl.external
(True, ('F',))
>>> mdl.linear_matrices(mdl.param_vector())[0]
array([[ 0., -1.],
       [ 1.,  0.]])
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
import sympy as sp

from bondpbc.errors import SimulationError
from bondpbc.expr import as_sympy
from bondpbc.ph.closed_loop import ClosedLoop
from bondpbc.ph.system import PHSystem
from bondpbc.sim._groups import _affine_jacobians, _clipped, _replaced
from bondpbc.sim._kernel_choice import SPECIALISE_AFTER as SPECIALISE_AFTER  # re-exported
from bondpbc.sim._kernel_choice import _interpreter_cached as _interpreter_cached
from bondpbc.sim._kernel_choice import _is_program, _kernel_mode
from bondpbc.sim._lambdify import FullPrecisionPrinter as FullPrecisionPrinter  # re-exported
from bondpbc.sim._lambdify import _entries_fn, _vector_fn
from bondpbc.sim._lambdify import lambdify_numpy as lambdify_numpy  # re-exported
from bondpbc.symbols import sym
from bondpbc.symbols import t as tsym

__all__ = ["Model", "model_of"]

_CACHE: OrderedDict[int, tuple[object, Model]] = OrderedDict()
_CACHE_SIZE = 64

_X = sp.IndexedBase("X")
_U = sp.IndexedBase("U")
_P = sp.IndexedBase("P")


class Model:
    """The numeric side of one system (internal; built by :func:`model_of`).

    Attributes
    ----------
    states, plant_inputs, controls, external
        Names: states, all plant inputs, fed-back controls, inputs the caller supplies.
    param_names
        Order of the parameter vector.
    affine
        Whether the (closed-loop) vector field is affine in states and external inputs
        and the law is affine in the states (then :class:`~bondpbc.sim.Exact` applies).

    Examples
    --------
    >>> isinstance(Model, type)
    True
    """

    def __init__(self, system: PHSystem | ClosedLoop):
        self.system = system
        if isinstance(system, ClosedLoop):
            plant = system.plant
            params = system.all_params
            law = dict(system.law)
        elif isinstance(system, PHSystem):
            plant = system
            params = dict(system.params)
            law = {}
        else:
            raise SimulationError(
                f"simulate needs a PHSystem or a ClosedLoop, not {type(system).__name__}"
            )
        self.plant = plant
        self.name = getattr(system, "name", "") or plant.name
        self.states = plant.state_names
        self.plant_inputs = plant.input_names
        self.controls = tuple(u for u in plant.input_names if u in law)
        self.external = tuple(u for u in plant.input_names if u not in law)
        self.external_set = frozenset(self.external)
        #: column of each external input / control in the plant's input order
        self.external_cols = [plant.input_names.index(u) for u in self.external]
        self.control_cols = [plant.input_names.index(u) for u in self.controls]
        #: ``(lo, hi)`` of an unsaturated run (shared; never written to)
        self.no_limits = (np.full(len(self.controls), -np.inf), np.full(len(self.controls), np.inf))
        self.roles = dict(zip(plant.input_names, plant.input_roles, strict=True))
        self.param_names = tuple(sorted(params))
        self.default_params = dict(params)
        self._p_default: np.ndarray | None = None
        self.n = plant.n
        self.m = plant.m
        xs = list(plant.states)
        us = list(plant.inputs)
        ps = [sym(k) for k in self.param_names]
        self._xs, self._us, self._ps = xs, us, ps

        f_plant = list(plant.rhs())
        law_exprs = [as_sympy(law[c], f"the law for '{c}'") for c in self.controls]
        known = set(xs) | set(us) | set(ps)
        for where, exprs in (("the plant", f_plant), ("the feedback law", law_exprs)):
            for e in exprs:
                extra = e.free_symbols - known
                if extra:
                    names = sorted(s.name for s in extra)
                    raise SimulationError(
                        f"{where} uses {names}, which are neither states, inputs nor "
                        f"parameters of '{self.name}'; give their values with params="
                    )
        _refuse_non_finite(self.name, plant, law_exprs, self.controls)
        for e in law_exprs:
            if e.free_symbols & set(us):
                raise SimulationError("the feedback law may use states and parameters only")
        self.f_plant = f_plant
        self.law_exprs = law_exprs
        ctrl_subs = {sym(c): e for c, e in zip(self.controls, law_exprs, strict=True)}
        f_cl = [as_sympy(e).subs(ctrl_subs) for e in f_plant]
        ext = [sym(u) for u in self.external]
        self._ext = ext
        lx = sp.Matrix(law_exprs).jacobian(xs) if law_exprs else sp.zeros(0, self.n)
        self._lx = lx
        self.f_cl = f_cl
        #: the closed loop's Jacobians in the states and the external inputs: derived by
        #: the affinity test, which stops at the first entry of the states or inputs (a
        #: nonlinear loop needs them only for :meth:`linear_matrices`: derived then)
        self._jxe = _affine_jacobians(f_cl, lx, xs, ext)
        self.affine = self._jxe is not None

        grad = list(plant.grad_H())
        gm = plant.g
        #: the numpy functions of trajectories, lambdified on first use (a run that needs
        #: only the linear matrices or the kernel never prints them): name -> (args, exprs)
        self._specs: dict[str, tuple[list[sp.Symbol], list[sp.Expr]]] = {
            "H": ([*xs, *ps], [plant.H]),
            "dH": ([*xs, *ps], grad),
            "R": ([*xs, *ps], list(plant.R)),
            "plant": ([*xs, *us, *ps], f_plant),
        }
        #: feedthrough (input-output form): y = (g + P)^T dH + (S + N) u and the
        #: dissipated power gains 2 dH^T P u + u^T S u
        self._has_ft = bool(self.m and plant.has_feedthrough)
        if self._has_ft:
            assert plant.P is not None and plant.S is not None and plant.N is not None
            gm = plant.g + plant.P
            self._specs["ft"] = ([*xs, *ps], [*plant.P, *plant.S, *(plant.S + plant.N)])
        if self.m:
            self._specs["g"] = ([*xs, *ps], list(gm))
        if law_exprs:
            self._specs["law"] = ([*xs, *ps], law_exprs)
        self._fns: dict[str, Callable[..., np.ndarray]] = {}
        self._lin: Callable[..., Any] | None = None
        self._lin_cache: dict[bytes, tuple[np.ndarray, ...]] = {}
        #: parameter vector bytes -> stability warning (or None), filled by the solvers
        self.stability_cache: dict[bytes, str | None] = {}
        self._kernels: dict[Any, Any] = {}
        self._kernel_uses: dict[Any, int] = {}
        self._group_cache: dict[Any, tuple[list[Any], list[list[sp.Expr]]]] = {}
        #: set when a compiled Jacobian had to be generalised (non-smooth law or plant)
        self.nonsmooth = False

    def _fn(self, name: str) -> Callable[..., np.ndarray]:
        """The numpy function ``name`` of :attr:`_specs`, lambdified on first use."""
        fn = self._fns.get(name)
        if fn is None:
            args, exprs = self._specs[name]
            fn = self._fns[name] = _vector_fn(args, exprs)
        return fn

    # ----------------------------------------------------------------- params
    def param_vector(self, overrides: Mapping[str, float] | None = None) -> np.ndarray:
        """The parameter vector with ``overrides`` applied (unknown names refused)."""
        if not overrides:
            if self._p_default is None:
                dv = self.default_params
                bad = [k for k in self.param_names if not np.isfinite(float(dv[k]))]
                if bad:
                    raise SimulationError(
                        f"parameter(s) {bad} of '{self.name}' are not finite "
                        f"({', '.join(f'{k} = {dv[k]}' for k in bad)}); give finite values "
                        "(or override them with params=)"
                    )
                self._p_default = np.array([dv[k] for k in self.param_names], dtype=float)
            return self._p_default.copy()
        vals = dict(self.default_params)
        for k, v in (overrides or {}).items():
            if k not in vals:
                raise SimulationError(
                    f"unknown parameter '{k}' in params=; '{self.name}' has "
                    f"{list(self.param_names)}"
                )
            try:
                fv = float(v)
            except (TypeError, ValueError, OverflowError) as exc:
                raise SimulationError(
                    f"parameter '{k}' = {v!r} in params= is not a real number; give a float"
                ) from exc
            if not np.isfinite(fv):
                raise SimulationError(f"parameter '{k}' = {v!r} is not finite")
            vals[k] = fv
        return np.array([vals[k] for k in self.param_names], dtype=float)

    # ----------------------------------------------------------------- linear
    def linear_matrices(
        self, p: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``A, B, c, K, k0`` with ``x' = A x + B e + c`` and ``u_ctrl = K x + k0``.

        Only meaningful when :attr:`affine`.
        """
        if self._lin is None:
            zero = {s: 0 for s in [*self._xs, *self._ext]}
            c = sp.Matrix(self.f_cl).subs(zero)
            k0 = sp.Matrix(self.law_exprs).subs(zero) if self.law_exprs else sp.zeros(0, 1)
            if self._jxe is None:  # not affine: the Jacobians were not all derived
                f_mat = sp.Matrix(self.f_cl)
                je = f_mat.jacobian(self._ext) if self._ext else sp.zeros(self.n, 0)
                self._jxe = (f_mat.jacobian(self._xs), je)
            mats = [*self._jxe, c, self._lx, k0]
            shapes = [mm.shape for mm in mats]
            # one function for the five (printed once; the same loop again: a hit)
            fn = _entries_fn(self._ps, [e for mm in mats for e in mm])

            def lin(pv: np.ndarray) -> tuple[np.ndarray, ...]:
                with np.errstate(all="ignore"):  # non-finite: refused by the caller
                    vals = fn(*pv)
                out, i = [], 0
                for sh in shapes:
                    k = sh[0] * sh[1]
                    out.append(vals[i : i + k].reshape(sh).copy())
                    i += k
                return tuple(out)

            self._lin = lin
        key = p.tobytes()
        hit = self._lin_cache.get(key)
        if hit is None:
            A, B, c, K, k0 = self._lin(p)
            hit = (A, B, c.ravel(), K, k0.ravel())
            if len(self._lin_cache) > 256:
                self._lin_cache.clear()
            self._lin_cache[key] = hit
        return hit  # type: ignore[return-value]

    # ---------------------------------------------------------- trajectories
    def energy(self, x: np.ndarray, p: np.ndarray) -> np.ndarray:
        """Plant Hamiltonian along ``x`` (rows = samples)."""
        return self._fn("H")(*x.T, *p)[0]

    def outputs(self, x: np.ndarray, u: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``y = (g + P)^T dH + (S + N) u`` (N x m) and the dissipated power (N).

        The dissipated power is ``dH^T R dH`` (plus ``2 dH^T P u + u^T S u`` with
        feedthrough).
        """
        cols = (*x.T, *p)
        dH = self._fn("dH")(*cols)  # (n, N)
        R = self._fn("R")(*cols).reshape(self.n, self.n, -1)
        diss = np.einsum("in,ijn,jn->n", dH, R, dH)
        if not self.m:
            return np.zeros((x.shape[0], 0)), diss
        g = self._fn("g")(*cols).reshape(self.n, self.m, -1)
        y = np.einsum("ikn,in->nk", g, dH)
        if self._has_ft:
            n, m = self.n, self.m
            ft = self._fn("ft")(*cols).reshape(n * m + 2 * m * m, -1)
            P = ft[: n * m].reshape(n, m, -1)
            S = ft[n * m : n * m + m * m].reshape(m, m, -1)
            D = ft[n * m + m * m :].reshape(m, m, -1)
            y = y + np.einsum("kjn,nj->nk", D, u)
            diss = diss + 2 * np.einsum("in,ikn,nk->n", dH, P, u)
            diss = diss + np.einsum("nk,kjn,nj->n", u, S, u)
        return y, diss

    def control_values(self, x: np.ndarray, p: np.ndarray) -> np.ndarray:
        """The feedback law along ``x`` (N x number of controls), before saturation."""
        if not self.law_exprs:
            return np.zeros((x.shape[0], 0))
        return self._fn("law")(*x.T, *p).T

    def plant_rhs(self, x: np.ndarray, u: np.ndarray, p: np.ndarray) -> np.ndarray:
        """The plant vector field along a trajectory (N x n), all inputs given."""
        return self._fn("plant")(*x.T, *u.T, *p).T

    # ------------------------------------------------------------- numba side
    def kernels(self, time_inputs: Mapping[int, sp.Expr]) -> Any:
        """The compiled kernel ``k(mode, t, X, U, P, out)`` of this system.

        Modes: 0 -> ``(f, df/dt)``, 1 -> ``(df/dx, df/du)`` (plant), 2 ->
        ``(beta, dbeta/dx)`` (law), flat and row-major.

        ``time_inputs`` maps plant-input index -> an expression of ``t`` substituted
        into the plant (inputs without a linear generator).
        """
        key = tuple(sorted((i, sp.srepr(e)) for i, e in time_inputs.items())) if time_inputs else ()
        uses = self._kernel_uses[key] = self._kernel_uses.get(key, 0) + 1
        hit = self._kernels.get(key)
        mode = _kernel_mode()
        if hit is not None and (mode == "program" or not _is_program(hit)):
            return hit
        if mode == "compiled" or (mode == "auto" and uses > SPECIALISE_AFTER):
            self._kernels[key] = self._compile(time_inputs)  # specialised: pays when reused
        elif hit is None:
            self._kernels[key] = self._program(time_inputs)
        return self._kernels[key]

    def _program(self, time_inputs: Mapping[int, sp.Expr]) -> Any:
        """The shared interpreter with this system's program (no compilation), or the
        specialised kernel when an expression is outside its instruction set."""
        import sys

        if "bondpbc.sim._interp" not in sys.modules and not _interpreter_cached():
            print("bondpbc: compiling the system interpreter (first run only) ...", file=sys.stderr)
        from bondpbc.sim._interp import Unsupported, program_kernel

        args, groups = self._groups(time_inputs)
        try:
            return program_kernel(args, groups, npar=len(self._ps))
        except Unsupported as exc:
            print(
                f"bondpbc: compiling the kernel of '{self.name}' (first run only; {exc} has "
                "no interpreter instruction) ...",
                file=sys.stderr,
            )
            return self._compile(time_inputs)

    def _compile(self, time_inputs: Mapping[int, sp.Expr]) -> Any:
        from bondpbc.sim._numba import kernel

        args, groups = self._groups(time_inputs)
        return kernel(args, groups, npar=len(self._ps))

    def _groups(self, time_inputs: Mapping[int, sp.Expr]) -> tuple[list[Any], list[list[sp.Expr]]]:
        """The kernel's arguments ``[t, X, U, P]`` and its four expression groups (see
        :data:`bondpbc.sim._numba.KERNEL_SIG`), computed once per ``time_inputs``."""
        key = tuple(sorted((i, sp.srepr(e)) for i, e in time_inputs.items())) if time_inputs else ()
        hit = self._group_cache.get(key)
        if hit is None:
            hit = self._group_cache[key] = self._make_groups(time_inputs)
        return hit

    def _make_groups(
        self, time_inputs: Mapping[int, sp.Expr]
    ) -> tuple[list[Any], list[list[sp.Expr]]]:
        n, m = self.n, self.m
        sub: dict[sp.Basic, sp.Basic] = {}
        sub.update({x: _X[i] for i, x in enumerate(self._xs)})
        sub.update({u: _U[i] for i, u in enumerate(self._us)})
        sub.update({p: _P[i] for i, p in enumerate(self._ps)})
        tsub = {self._us[i]: e for i, e in time_inputs.items()}
        f = sp.Matrix([as_sympy(e).subs(tsub) for e in self.f_plant]) if tsub else None
        f = sp.Matrix(self.f_plant) if f is None else f
        lawm = sp.Matrix(self.law_exprs) if self.law_exprs else sp.zeros(0, 1)
        mats = [
            generalised(mat)
            for mat in (
                f.jacobian(self._xs),
                f.jacobian(self._us) if m else sp.zeros(n, 0),
                f.diff(tsym),
                self._lx,  # the law's Jacobian (Model's own, the same computation)
            )
        ]
        if any(changed for _, changed in mats):
            self.nonsmooth = True
        fx, fu, ft, lx = (mat for mat, _ in mats)
        memo: dict[sp.Basic, sp.Basic] = {}  # subtrees shared between the groups: once

        def flat(mat: sp.MatrixBase) -> list[sp.Expr]:
            return [_replaced(as_sympy(e), sub, memo) for e in mat]

        args = [tsym, _X, _U, _P]
        nc = len(self.controls)
        # the saturated control Min(Max(law, lo), hi) built on the indexed law, so that
        # substituting it rebuilds (and re-evaluates) neither Min nor Max
        clip = {
            sym(cn): _clipped(as_sympy(e), _U[m + k], _U[m + nc + k], sub, memo)
            for k, (cn, e) in enumerate(zip(self.controls, self.law_exprs, strict=True))
        }
        rule = {**sub, **clip}
        fcl = [
            _replaced(as_sympy(e).subs(tsub) if tsub else as_sympy(e), rule, {})
            for e in self.f_plant
        ]
        return args, [
            flat(f) + flat(ft),
            flat(fx) + flat(fu),
            flat(lawm) + flat(lx),
            fcl,
        ]


def generalised(mat: sp.MatrixBase) -> tuple[sp.Matrix, bool]:
    """A Jacobian with its distributional parts made numeric, and whether any was:
    ``DiracDelta(...) -> 0`` and ``Heaviside(x) -> (1 + sign(x)) / 2`` (the derivative
    away from the switching surface; on it, the mean of both sides).

    Examples
    --------
    >>> from bondpbc.symbols import sym
    >>> p = sym("p")
    >>> J, changed = generalised(
    ...     sp.Matrix([[sp.diff(-2 * sp.sign(p), p), sp.diff(sp.Max(p, 0), p)]]))
    >>> J.tolist(), changed
    ([[0, sign(p)/2 + 1/2]], True)
    """
    mat = sp.Matrix(as_sympy(mat, "mat"))
    if not any(e.has(sp.DiracDelta, sp.Heaviside) for e in mat):
        return mat, False
    out = mat.applyfunc(
        lambda e: e.replace(sp.DiracDelta, lambda *a: sp.Integer(0)).replace(
            sp.Heaviside, lambda x, *a: (1 + sp.sign(x)) / 2
        )
    )
    return out, True


def _refuse_non_finite(
    name: str, plant: PHSystem, law: list[sp.Expr], controls: tuple[str, ...]
) -> None:
    """Refuse ``oo``, ``zoo`` and ``nan`` in the energy, the field or the law."""
    bad = (sp.oo, -sp.oo, sp.zoo, sp.nan)
    for c, e in zip(controls, law, strict=True):
        if as_sympy(e).has(*bad):
            raise SimulationError(
                f"the feedback law for '{c}' of '{name}' is not finite ({e}); give a law "
                "with finite values"
            )
    for what, exprs in (("H", [plant.H]), ("J", list(plant.J)), ("R", list(plant.R))):
        if any(as_sympy(e).has(*bad) for e in exprs):
            raise SimulationError(f"{what} of '{name}' has a non-finite term (oo, zoo or nan)")
    if plant.m and any(as_sympy(e).has(*bad) for e in plant.g):
        raise SimulationError(f"g of '{name}' has a non-finite term (oo, zoo or nan)")


def model_of(system: PHSystem | ClosedLoop) -> Model:
    """The cached :class:`Model` of a system (built on first use).

    Examples
    --------
    >>> import sympy as sp
    >>> from bondpbc.symbols import sym
    >>> from bondpbc.ph.system import PHSystem
    >>> x, u = sym("x"), sym("u")
    >>> s = PHSystem((x,), x**2 / 2, sp.zeros(1, 1), sp.Matrix([[x**2]]),
    ...              sp.Matrix([1]), (u,))
    >>> model_of(s).affine
    False
    >>> model_of(s) is model_of(s)
    True
    """
    key = id(system)
    hit = _CACHE.get(key)
    if hit is not None and hit[0] is system:
        _CACHE.move_to_end(key)
        return hit[1]
    mdl = Model(system)
    _CACHE[key] = (system, mdl)
    while len(_CACHE) > _CACHE_SIZE:
        _CACHE.popitem(last=False)
    return mdl
