"""The linear matching test's exact pieces against independent computations.

``_ranks`` (elimination modulo the prime, on the columns right of each pivot only) is
compared with sympy's rank over GF(p); the unknown layout of ``K S`` (``S`` symmetric)
with the product computed directly; ``g_perp (J - R)`` cached per point with the
product recomputed.
"""

from __future__ import annotations

import random

from sympy.polys.domains import GF
from sympy.polys.matrices import DomainMatrix

from bondpbc.search.linear_test import (
    PRIME,
    _mul,
    _plant_k,
    _ranks,
    _sub,
    _unknown_columns,
)


def _gf_rank(rows: list[list[int]]) -> int:
    dom = GF(PRIME)
    return int(
        DomainMatrix([[dom(v) for v in r] for r in rows], (len(rows), len(rows[0])), dom).rank()
    )


def test_ranks_equal_sympy_over_gf_p() -> None:
    rng = random.Random(3)
    for trial in range(40):
        n_rows, n_cols = rng.randint(2, 9), rng.randint(2, 9)
        # low-rank products, zero columns and repeated rows: the cases elimination skips
        k = rng.randint(1, min(n_rows, n_cols))
        a = [[rng.randrange(PRIME) for _ in range(k)] for _ in range(n_rows)]
        b = [
            [rng.randrange(PRIME) if rng.random() < 0.7 else 0 for _ in range(n_cols)]
            for _ in range(k)
        ]
        rows = _mul(a, b)
        if trial % 3 == 0:
            rows[-1] = list(rows[0])
        rhs = [rng.randrange(PRIME) if rng.random() < 0.5 else 0 for _ in range(n_rows)]
        rank, aug = _ranks(rows, rhs)
        assert rank == _gf_rank(rows)
        assert aug == _gf_rank([[*r, c] for r, c in zip(rows, rhs, strict=True)])
        assert _ranks(rows, None) == (rank, rank)


def test_unknown_columns_give_k_times_symmetric_s() -> None:
    rng = random.Random(5)
    for n in (1, 2, 4, 5):
        pairs = [(i, j) for i in range(n) for j in range(i, n)]
        vals = [rng.randrange(PRIME) for _ in pairs]
        S = [[0] * n for _ in range(n)]
        for v, (i, j) in zip(vals, pairs, strict=True):
            S[i][j] = S[j][i] = v
        K = [[rng.randrange(PRIME) for _ in range(n)] for _ in range(3)]
        KS = _mul(K, S)
        where = _unknown_columns(n)
        for r in range(3):
            for col in range(n):
                got = sum(K[r][i] * vals[u] for u, i in where[col]) % PRIME
                assert got == KS[r][col]
            # every unknown appears at most once per column
            for col in range(n):
                us = [u for u, _ in where[col]]
                assert len(us) == len(set(us))


def test_plant_k_cached_per_point_and_exact() -> None:
    rng = random.Random(7)
    gp = [[rng.randrange(PRIME) for _ in range(4)] for _ in range(3)]
    J = [[rng.randrange(PRIME) for _ in range(4)] for _ in range(4)]
    R = [[rng.randrange(PRIME) for _ in range(4)] for _ in range(4)]
    k = _plant_k(gp, J, R)
    assert k == _mul(gp, _sub(J, R))
    assert _plant_k(gp, J, R) is k  # the same point's lists: cached
    J2 = [list(r) for r in J]
    J2[0][0] = (J2[0][0] + 1) % PRIME
    assert _plant_k(gp, J2, R) == _mul(gp, _sub(J2, R))  # other lists: recomputed
