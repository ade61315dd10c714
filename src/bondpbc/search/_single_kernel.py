"""The one-gain certificate's checks, compiled (:func:`bondpbc.search.single.certify_gain`).

:func:`checks_hold` runs the Lyapunov design and every check of
:func:`bondpbc.search.families.certify` but the last (the closed-loop eigenvalues, which
the caller computes with numpy, so that they are the batched certificate's bits) on one
``n x n`` closed loop, in one compiled call: the numpy path spends most of its ~100 us
in the handling of ~40 tiny arrays.  The Lyapunov equation ``Acl^T P + P Acl = -Q`` is
solved as its ``n^2 x n^2`` Kronecker system (LU with partial pivoting), not by the
Schur method, so ``P`` is not scipy's bits (measured on 6000 quarter-car gains: up to 1e-7
relative on ill-conditioned loops; the checks read ``P`` through ``Acl P^-1`` and its
definiteness, and LU's small residual keeps their verdicts); the eigenvalue bounds are
Cholesky factorisations (``min eig(S) >= -c`` as ``S + c I`` semidefinite); loops, not
numba's LAPACK bindings (whose compilation took ~12 s; this: ~2.2 CPU s, once per numba
cache).  The checks are the batched ones with the same tolerances, on terms that are
orders of magnitude inside or outside them for every gain but one within rounding of a
tolerance (``tests/test_search_single_kernel.py`` compares the verdict and the failing
check with the batched certificate on thousands of gains, certified and not).

Examples
--------
>>> import numpy as np
>>> from bondpbc.search.families import TOL, linear_plant
>>> lp = linear_plant("quarter_car")
>>> G_perp = np.ascontiguousarray(lp.G_perp)  # as certify_gain passes it (one signature)
>>> int(checks_hold(lp.A, lp.Bu, np.zeros(4), lp.Q, G_perp, TOL))
0
>>> int(checks_hold(lp.A, lp.Bu, np.array([0, 0, -50.0, 0]), lp.Q, G_perp, TOL))
7
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["CHECK_NAMES", "MAX_STATES", "checks_hold"]

#: the failing check each nonzero code of :func:`checks_hold` names (0: all passed;
#: 1: the Lyapunov design has no solution, so ``Jd`` is NaN and "Jd skew" fails)
CHECK_NAMES = (
    "",
    "Jd skew",
    "Jd skew",
    "Rd symmetric >= 0",
    "Rd symmetric >= 0",
    "matching",
    "closed loop",
    "Hd Hessian > 0 at x*",
    "eigenvalues",
)

#: the largest plant (states) the compiled path takes (its Kronecker system is n^2 x n^2)
MAX_STATES = 6


@numba.njit(cache=True, boundscheck=False)
def _absmax(x: np.ndarray) -> float:  # pragma: no cover - compiled
    m = 0.0
    for v in x.ravel():
        a = abs(v)
        if a != a:  # NaN, as numpy's max gives
            return a
        m = max(m, a)
    return m


@numba.njit(cache=True, boundscheck=False)
def _nanmax(m: float, a: float) -> float:  # pragma: no cover - compiled
    """``max(m, a)``, NaN once either is (numpy's max)."""
    if m != m or a != a:
        return np.nan
    return max(m, a)


@numba.njit(cache=True, boundscheck=False)
def _matmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled
    out = np.zeros((a.shape[0], b.shape[1]))
    for i in range(a.shape[0]):
        for q in range(a.shape[1]):
            aiq = a[i, q]
            for j in range(b.shape[1]):
                out[i, j] += aiq * b[q, j]
    return out


@numba.njit(cache=True, boundscheck=False)
def _lu_solve(M: np.ndarray, B: np.ndarray) -> bool:  # pragma: no cover - compiled
    """``B <- M^-1 B`` in place (``M`` overwritten by its LU factors, partial pivoting);
    False when a pivot is zero or not finite."""
    n = M.shape[0]
    for c in range(n):
        p = c
        for r in range(c + 1, n):
            if abs(M[r, c]) > abs(M[p, c]):
                p = r
        piv = M[p, c]
        if piv == 0.0 or not np.isfinite(piv):
            return False
        if p != c:
            for j in range(n):
                M[c, j], M[p, j] = M[p, j], M[c, j]
            for j in range(B.shape[1]):
                B[c, j], B[p, j] = B[p, j], B[c, j]
        for r in range(c + 1, n):
            f = M[r, c] / piv
            if f != 0.0:
                for j in range(c + 1, n):
                    M[r, j] -= f * M[c, j]
                for j in range(B.shape[1]):
                    B[r, j] -= f * B[c, j]
    for c in range(n - 1, -1, -1):
        for j in range(B.shape[1]):
            v = B[c, j]
            for q in range(c + 1, n):
                v -= M[c, q] * B[q, j]
            B[c, j] = v / M[c, c]
    return True


@numba.njit(cache=True, boundscheck=False)
def _cholesky_ok(S: np.ndarray, shift: float, strict: bool) -> bool:  # pragma: no cover
    """Whether ``S + shift I`` (symmetric) is positive definite (``strict``) or
    semidefinite: its Cholesky factorisation, a zero pivot accepted unless ``strict``."""
    n = S.shape[0]
    L = np.zeros((n, n))
    for j in range(n):
        d = S[j, j] + shift
        for q in range(j):
            d -= L[j, q] * L[j, q]
        if not (d > 0.0 or (d == 0.0 and not strict)):
            return False
        L[j, j] = np.sqrt(d)
        for i in range(j + 1, n):
            v = S[i, j]
            for q in range(j):
                v -= L[i, q] * L[j, q]
            L[i, j] = v / L[j, j] if L[j, j] > 0.0 else 0.0
    return True


@numba.njit(cache=True, boundscheck=False)
def checks_hold(
    A: np.ndarray,
    Bu: np.ndarray,
    k: np.ndarray,
    Q: np.ndarray,
    G_perp: np.ndarray,
    tol: float,
) -> int:  # pragma: no cover - compiled
    """0 when every check but the eigenvalues' holds for ``u = k x``, else the code of
    the first that fails (:data:`CHECK_NAMES`).

    ``tol``: the certificate's tolerance (``families.TOL``).

    Examples
    --------
    >>> import numpy as np
    >>> from bondpbc.search.families import TOL, linear_plant
    >>> lp = linear_plant("quarter_car")
    >>> G_perp = np.ascontiguousarray(lp.G_perp)
    >>> CHECK_NAMES[checks_hold(lp.A, lp.Bu, np.array([0, 0, -50.0, 0]), lp.Q, G_perp, TOL)]
    'Hd Hessian > 0 at x*'
    """
    n = A.shape[0]
    Acl = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            Acl[i, j] = A[i, j] + Bu[i] * k[j]
            if not np.isfinite(Acl[i, j]):
                return 1
    # Acl^T P + P Acl = -Q, unknown P[i, j] at i * n + j
    M = np.zeros((n * n, n * n))
    rhs = np.empty((n * n, 1))
    for i in range(n):
        for j in range(n):
            r = i * n + j
            rhs[r, 0] = -Q[i, j]
            for q in range(n):
                M[r, q * n + j] += Acl[q, i]
                M[r, i * n + q] += Acl[q, j]
    if not _lu_solve(M, rhs):
        return 1
    P = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            P[i, j] = (rhs[i * n + j, 0] + rhs[j * n + i, 0]) / 2
            if not np.isfinite(P[i, j]):
                return 1
    X = np.zeros((n, n))
    LU = np.empty((n, n))
    for i in range(n):
        X[i, i] = 1.0
        for j in range(n):
            LU[i, j] = P[i, j]
    if not _lu_solve(LU, X):
        return 1
    Fm = _matmul(Acl, X)
    # Jd = (Fm - Fm^T) / 2, Rd = -(Fm + Fm^T) / 2 and the checks' terms, elementwise
    Jd = np.empty((n, n))
    Rd = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            Jd[i, j] = (Fm[i, j] - Fm[j, i]) / 2
            Rd[i, j] = -(Fm[i, j] + Fm[j, i]) / 2
    s_j = _absmax(Jd)
    s_r = _absmax(Rd)
    skew = 0.0
    asym = 0.0
    sym_r = np.empty((n, n))
    F = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            skew = _nanmax(skew, abs(Jd[i, j] + Jd[j, i]))
            asym = _nanmax(asym, abs(Rd[i, j] - Rd[j, i]))
            sym_r[i, j] = (Rd[i, j] + Rd[j, i]) / 2
            F[i, j] = Jd[i, j] - Rd[i, j]
    if not skew / (1.0 + s_j) <= tol:
        return 2
    if not asym / (1.0 + s_r) <= tol:
        return 3
    for v in sym_r.ravel():
        if not np.isfinite(v):
            return 4
    # min eig(sym_r) >= -tol (1 + s_r): sym_r + tol (1 + s_r) I semidefinite
    if not _cholesky_ok(sym_r, tol * (1.0 + s_r), False):
        return 4
    FP = _matmul(F, P)
    scale = _absmax(A) + _absmax(FP)
    D = np.empty((n, n))
    closed = 0.0
    for i in range(n):
        for j in range(n):
            D[i, j] = FP[i, j] - A[i, j]
            closed = _nanmax(closed, abs(Acl[i, j] - FP[i, j]))
    if not _absmax(_matmul(G_perp, D)) / (1.0 + scale) <= tol:
        return 5
    if not closed / (1.0 + scale) <= tol:
        return 6
    if not _cholesky_ok(P, 0.0, True):  # min eig(Pd) > 0
        return 7
    return 0
