"""One state feedback's Lyapunov design and certificate, lean: the optimisers' path.

The optimisers (Nelder-Mead, ``minimize_scalar``) evaluate one gain row at a time, and
for a 4-state plant the batched :func:`~bondpbc.search.families.certify` and
:func:`~bondpbc.search.families.lyapunov_design` spend most of their time in numpy's
handling of tiny stacked arrays.  :func:`certify_gain` runs the Lyapunov design and
every check but the last in one compiled call
(:func:`bondpbc.search._single_kernel.checks_hold`, ~18 us against ~85 us for the
numpy path on the quarter car; plants of up to ``MAX_STATES`` states) and the last, the
closed-loop eigenvalues, with numpy's ``eigvals`` on the same matrix as the batched
certificate, so its eigenvalues are the same bits; the verdict is the batched one's
(the checks' arithmetic differs in rounding only: see that module).  Larger plants take
:func:`_certify_gain_numpy`, the batched certificate's LAPACK calls and elementwise
arithmetic on the one ``n x n`` matrix, check by check.  Either stops at the first
failing check (the verdict is their conjunction).

Examples
--------
>>> import numpy as np
>>> from bondpbc.search.families import StateFeedbackFamily, certify, linear_plant
>>> lp = linear_plant("quarter_car")
>>> K = np.array([[0.0, 0.0, 0.5, 0.0]])
>>> holds, eig = certify_gain(lp, K[0])
>>> cert = certify(lp, *StateFeedbackFamily(lp).matrices(K))
>>> holds == bool(cert.holds[0]), bool(np.array_equal(eig, cert.eigenvalues))
(True, True)
"""

from __future__ import annotations

import numpy as np

from bondpbc.designs.lyapunov import solve_lyapunov
from bondpbc.search._single_kernel import MAX_STATES, checks_hold
from bondpbc.search.families import TOL, LinearPlant

__all__ = ["certify_gain"]

_NO = np.zeros((0, 0), dtype=complex)


def certify_gain(lp: LinearPlant, k: np.ndarray) -> tuple[bool, np.ndarray]:
    """``(holds, eigenvalues)`` of the certificate of ``u = k x`` (one gain row).

    ``holds`` is ``certify(lp, *StateFeedbackFamily(lp).matrices(k[None])).holds[0]``;
    ``eigenvalues`` the ``(1, n)`` closed-loop eigenvalues when it holds (an empty array
    otherwise: a failing candidate is not scored).

    Examples
    --------
    >>> import numpy as np
    >>> from bondpbc.search.families import linear_plant
    >>> lp = linear_plant("quarter_car")
    >>> certify_gain(lp, np.zeros(4))[0], certify_gain(lp, np.array([0, 0, -50.0, 0]))[0]
    (True, False)
    """
    k = np.ascontiguousarray(k, dtype=float)  # one compiled signature
    n = lp.A.shape[0]
    if n > MAX_STATES:
        return _certify_gain_numpy(lp, k)
    if not np.isfinite(k).all():
        return False, _NO  # a non-finite closed loop: no design ("Jd skew")
    try:
        code = checks_hold(lp.A, lp.Bu, k, lp.Q, np.ascontiguousarray(lp.G_perp), TOL)
    except (np.linalg.LinAlgError, ValueError, ZeroDivisionError):
        return False, _NO  # no Lyapunov design: Jd, Rd, Pd all NaN, "Jd skew" fails
    if code:
        return False, _NO
    Acl = lp.A + np.outer(lp.Bu, k)  # the eigenvalues: numpy's, the batched bits
    eig = np.linalg.eigvals(Acl)
    if not eig.real.max() < 0:
        return False, _NO
    return True, eig[None, :]


def _certify_gain_numpy(lp: LinearPlant, k: np.ndarray) -> tuple[bool, np.ndarray]:
    """:func:`certify_gain` in numpy (any plant size): the batched certificate's
    LAPACK calls and arithmetic on the one matrix, check by check."""
    k = np.asarray(k, dtype=float)
    A = lp.A
    Acl = A + np.outer(lp.Bu, k)
    try:  # lyapunov_design
        P = solve_lyapunov(Acl.T, -lp.Q)
        P = (P + P.T) / 2
        X = np.linalg.inv(P)
    except (np.linalg.LinAlgError, ValueError):
        return False, _NO  # Jd, Rd, Pd all NaN: "Jd skew" fails
    Fm = Acl @ X
    Jd = (Fm - Fm.T) / 2
    Rd = -(Fm + Fm.T) / 2
    # certify, check by check on the one matrix
    s_j = np.abs(Jd).max()
    if not np.abs(Jd + Jd.T).max() / (1.0 + s_j) <= TOL:
        return False, _NO
    s_r = np.abs(Rd).max()
    if not np.abs(Rd - Rd.T).max() / (1.0 + s_r) <= TOL:
        return False, _NO
    sym_r = (Rd + Rd.T) / 2
    if not np.isfinite(sym_r).all():
        return False, _NO
    if not np.linalg.eigvalsh(sym_r)[0] >= -TOL * (1.0 + s_r):
        return False, _NO
    FP = (Jd - Rd) @ P
    scale = np.abs(A).max() + np.abs(FP).max()
    if not np.abs(lp.G_perp @ (FP - A)).max() / (1.0 + scale) <= TOL:
        return False, _NO
    if not np.abs(Acl - FP).max() / (1.0 + scale) <= TOL:
        return False, _NO
    sym_p = (P + P.T) / 2
    if not (np.isfinite(sym_p).all() and np.linalg.eigvalsh(sym_p)[0] > 0):
        return False, _NO
    if not np.isfinite(Acl).all():
        return False, _NO
    eig = np.linalg.eigvals(Acl)
    if not eig.real.max() < 0:
        return False, _NO
    return True, eig[None, :]
