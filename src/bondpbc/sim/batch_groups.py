"""Scenario groups of :func:`bondpbc.sim.batch.simulate_batch` (internal).

A *group* is a set of scenarios that share their breakpoints and, on every piece, the
structure of their input generators ``(A_w, C_w)`` (normalised so that only the
generator values ``w0`` differ): bumps of any height at one speed and length, or ISO
8608 roads of one speed, length and ``dx`` with any seed or class.  One group is
stepped as one matrix of columns; different speeds make different groups.

Examples
--------
>>> import numpy as np
>>> from bondpbc.sim.inputs import HalfSineBump
>>> from bondpbc.sim.batch_groups import build_groups
>>> te = np.linspace(0.0, 1.0, 11)
>>> gs = build_groups([{"vin": HalfSineBump(0.05, 1, 2)}, {"vin": HalfSineBump(0.1, 1, 2)},
...                    {"vin": HalfSineBump(0.05, 1, 10)}], ("vin",), te)
>>> [g.members for g in gs]
[[0, 1], [2]]
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from bondpbc.errors import SimulationError
from bondpbc.sim.inputs import Constant, HalfSineBump, PiecewiseConstant, Signal, Step
from bondpbc.sim.roads import ISO8608Road

__all__ = ["Group", "build_groups"]

#: signals whose generator is the constant ``value(t)`` until the next breakpoint
_CONSTANT_KINDS = (ISO8608Road, PiecewiseConstant, Step, Constant)


@dataclass(frozen=True, eq=False)
class Group:
    """Scenarios stepped together (see the module docstring).

    Attributes
    ----------
    members
        Scenario indices (columns of this group, in order).
    U
        Union grid: output times and piece starts.
    out_at, reset_at
        Per union point: output row (or -1); piece whose generator values load there
        (or -1).
    ptype
        Per union interval: piece type (index into ``types``).
    hidx
        Per union interval: step-length class (index into ``hs``).
    hs
        Distinct step lengths.
    types
        Per piece type: ``(A_w, C_w)`` of the stacked generators.
    W0
        Generator values per piece and member (``pieces x nw x S``).
    row_u, rowtype
        Per output row: its union point, and the piece type in force there.
    step_type, step_h, eidx
        The distinct (piece type, step length) pairs, and the pair of each union
        interval: one ``expm`` per pair and loop.
    """

    members: list[int]
    U: np.ndarray
    out_at: np.ndarray
    reset_at: np.ndarray
    ptype: np.ndarray
    hidx: np.ndarray
    hs: np.ndarray
    types: list[tuple[np.ndarray, np.ndarray]]
    W0: np.ndarray
    row_u: np.ndarray
    rowtype: np.ndarray
    step_type: np.ndarray
    step_h: np.ndarray
    eidx: np.ndarray

    @property
    def nw(self) -> int:
        """Generator states (padded to the largest piece)."""
        return int(self.W0.shape[1])


def _starts(sigs: Sequence[Signal], t0: float, t1: float) -> np.ndarray:
    """Piece starts as :func:`bondpbc.sim.simulate` cuts them (vectorised)."""
    parts = [np.array([t0, t1])]
    for s in sigs:
        b = np.asarray(s.breakpoints(t0, t1), dtype=float)
        parts.append(b[(b > t0) & (b < t1)])
    srt = np.unique(np.concatenate(parts))
    tol = 1e-12 * max(1.0, t1 - t0)
    keep = np.ones(len(srt), dtype=bool)
    keep[1:] = np.diff(srt) > tol
    kept = srt[keep]
    return kept[:-1]


def _pieces(
    sigs: Sequence[Signal], starts: np.ndarray, where: str
) -> tuple[list[bytes], list[tuple[np.ndarray, np.ndarray]], np.ndarray, list[np.ndarray]]:
    """Piece types of one scenario: keys, ``(A_w, C_w)``, type per piece, ``w0`` per piece.

    ``w0`` is a list of per-piece vectors (padded later), or one ``pieces x d`` array
    when every signal is piecewise constant.
    """
    npc = len(starts)
    nd = len(sigs)
    if all(isinstance(sig, _CONSTANT_KINDS) for sig in sigs):
        vals = np.empty((npc, nd))
        for j, sig in enumerate(sigs):
            vals[:, j] = np.asarray(sig.value(starts), dtype=float).reshape(npc)
        Aw, Cw = np.zeros((nd, nd)), np.eye(nd)
        key = Aw.tobytes() + b"|" + Cw.tobytes()
        return [key], [(Aw, Cw)], np.zeros(npc, dtype=np.int64), [vals]
    per_sig: list[Any] = []
    for j, sig in enumerate(sigs):
        if isinstance(sig, _CONSTANT_KINDS):
            per_sig.append(np.asarray(sig.value(starts), dtype=float).reshape(npc))
            continue
        gens = []
        for a in starts:
            g = sig.generator(float(a))
            if g is None:
                raise SimulationError(
                    f"{where}: input {j} ({type(sig).__name__}) has no linear generator at "
                    f"t = {a:g}; batch simulation needs generator inputs (bumps, steps, "
                    "tables, ISO roads); simulate it alone with bondpbc.simulate"
                )
            A, C, w0 = g
            scale = float(np.abs(C).max()) if C.size else 0.0
            if scale > 0.0:
                C, w0 = C / scale, w0 * scale
            gens.append((A, C, w0))
        per_sig.append(gens)
    tkeys: dict[bytes, int] = {}
    mats: list[tuple[np.ndarray, np.ndarray]] = []
    pidx = np.empty(npc, dtype=np.int64)
    w0s: list[np.ndarray] = []
    one = (np.zeros((1, 1)), np.ones((1, 1)))
    for p in range(npc):
        blocks = []
        pvals: list[np.ndarray] = []
        for item in per_sig:
            if isinstance(item, np.ndarray):
                blocks.append(one)
                pvals.append(item[p : p + 1])
            else:
                A, C, w0 = item[p]
                blocks.append((A, C))
                pvals.append(w0)
        key = b"".join(A.tobytes() + b"|" + C.tobytes() + b";" for A, C in blocks)
        t = tkeys.get(key)
        if t is None:
            nw = sum(b[0].shape[0] for b in blocks)
            Aw = np.zeros((nw, nw))
            Cw = np.zeros((nd, nw))
            k = 0
            for i, (A, C) in enumerate(blocks):
                d = A.shape[0]
                Aw[k : k + d, k : k + d] = A
                Cw[i, k : k + d] = C[0]
                k += d
            t = tkeys[key] = len(mats)
            mats.append((Aw, Cw))
        pidx[p] = t
        w0s.append(np.concatenate(pvals) if len(pvals) > 1 else np.asarray(pvals[0], dtype=float))
    return list(tkeys), mats, pidx, w0s


def build_groups(
    scenarios: Sequence[Mapping[str, Signal]], names: Sequence[str], te: np.ndarray
) -> list[Group]:
    """Group scenarios (each a mapping disturbance name -> Signal) for batch stepping.

    Examples
    --------
    >>> from bondpbc.sim.roads import ISO8608Road
    >>> te = np.linspace(0.0, 2.0, 201)
    >>> roads = [{"vin": ISO8608Road("C", 20.0, 30.0, seed=s)} for s in range(3)]
    >>> [len(g.members) for g in build_groups(roads, ("vin",), te)]
    [3]
    """
    t0, t1 = float(te[0]), float(te[-1])
    span = max(t1 - t0, 1e-300)
    buckets: dict[tuple[bytes, ...], list[int]] = {}
    firsts: dict[tuple[bytes, ...], tuple[np.ndarray, list, np.ndarray]] = {}
    values: list[Any] = []  # per scenario: w0 per piece, or (unit W, height) for bumps
    memo: dict[tuple[float, ...], tuple[Any, ...]] = {}
    for s, sc in enumerate(scenarios):
        sigs = [sc[k] for k in names]
        bump = sigs[0] if len(sigs) == 1 and type(sigs[0]) is HalfSineBump else None
        if bump is not None and bump.height > 0:
            # bumps of one speed, length and start share everything but a scale
            bkey = (bump.length, bump.speed, bump.start)
            if bkey not in memo:
                unit = HalfSineBump(1.0, bump.length, bump.speed, bump.start)
                st = _starts([unit], t0, t1)
                keys, mats, pidx, unit_w0 = _pieces([unit], st, f"scenario {s}")
                nwu = max(len(w) for w in unit_w0)
                unit_W = np.zeros((len(st), nwu))
                for p, w in enumerate(unit_w0):
                    unit_W[p, : len(w)] = w
                memo[bkey] = (st, mats, pidx, unit_W, (st.tobytes(), pidx.tobytes(), *keys))
            starts, mats, pidx, unit_W, gkey = memo[bkey]
            val: Any = (unit_W, bump.height)
        else:
            starts = _starts(sigs, t0, t1)
            keys, mats, pidx, val = _pieces(sigs, starts, f"scenario {s}")
            gkey = (starts.tobytes(), pidx.tobytes(), *keys)
        if gkey not in buckets:
            buckets[gkey] = []
            firsts[gkey] = (starts, mats, pidx)
        buckets[gkey].append(s)
        values.append(val)
    nd = len(names)
    groups = []
    for gkey, members in buckets.items():
        starts, mats, pidx = firsts[gkey]
        npc = len(starts)
        nw = max(m[0].shape[0] for m in mats)
        types: list[tuple[np.ndarray, np.ndarray]] = []
        for Aw, Cw in mats:
            A2 = np.zeros((nw, nw))
            C2 = np.zeros((nd, nw))
            d = Aw.shape[0]
            A2[:d, :d] = Aw
            C2[:, :d] = Cw
            types.append((A2, C2))
        W0 = np.zeros((npc, nw, len(members)))
        if all(isinstance(values[s], tuple) for s in members):  # bumps: unit W x heights
            unit_W = values[members[0]][0]
            heights = np.array([values[s][1] for s in members])
            W0[:, : unit_W.shape[1], :] = unit_W[:, :, None] * heights[None, None, :]
        else:
            for c, s in enumerate(members):
                w0s = values[s]
                if isinstance(w0s, tuple):
                    W0[:, : w0s[0].shape[1], c] = w0s[0] * w0s[1]
                elif len(w0s) == 1 and w0s[0].ndim == 2:  # piecewise-constant fast path
                    W0[:, :nd, c] = w0s[0]
                else:
                    for p, w in enumerate(w0s):
                        W0[p, : len(w), c] = w
        U = np.union1d(te, starts)
        out_at = np.full(len(U), -1, dtype=np.int64)
        row_u = np.searchsorted(U, te)
        out_at[row_u] = np.arange(len(te))
        reset_at = np.full(len(U), -1, dtype=np.int64)
        reset_at[np.searchsorted(U, starts)] = np.arange(npc)
        piece_of_u = np.searchsorted(starts, U, side="right") - 1
        ptype_u = pidx[np.clip(piece_of_u, 0, npc - 1)]
        ptype = ptype_u[:-1] if len(U) > 1 else ptype_u
        hs, hidx = _classes(np.diff(U), 1e-12 * span)
        rowtype = ptype_u[row_u]
        nh = max(len(hs), 1)
        uniq, inv = np.unique(ptype * nh + hidx, return_inverse=True)
        step_type, step_hk = np.divmod(uniq, nh)
        groups.append(
            Group(
                members,
                U,
                out_at,
                reset_at,
                ptype,
                hidx,
                hs,
                types,
                W0,
                row_u,
                rowtype,
                step_type.astype(np.int64),
                hs[step_hk] if len(hs) else np.zeros(0),
                inv.astype(np.int64).ravel(),
            )
        )
    return groups


def _classes(h: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Distinct step lengths (within ``tol``) and the class of each step."""
    if len(h) == 0:
        return np.zeros(0), np.zeros(0, dtype=np.int64)
    order = np.argsort(h, kind="stable")
    hsorted = h[order]
    new = np.empty(len(h), dtype=bool)
    new[0] = True
    new[1:] = np.diff(hsorted) > tol
    cls_sorted = np.cumsum(new) - 1
    reps = hsorted[new]
    idx = np.empty(len(h), dtype=np.int64)
    idx[order] = cls_sorted
    return reps, idx


def augmented(lp: Any, g: Group) -> tuple[np.ndarray, np.ndarray, bool]:
    """``(Ms, Wz, has_c)``: one loop's state matrix augmented by each input type of ``g``
    (``Ms[p]``: the loop's ``A``, the input's generator ``Aw`` through ``E Cw``, and a
    constant state when the loop has an affine term ``c`` or output offset ``y0``) and the
    outputs' matrix on that state (``Wz[p]``).  Shared by :mod:`bondpbc.sim.batch` and
    :mod:`bondpbc.sim._exact_batch`.
    """
    n, nw = lp.n, g.nw
    has_c = bool(np.any(lp.c) or np.any(lp.y0))
    N = n + nw + (1 if has_c else 0)
    nt = len(g.types)
    Ms = np.zeros((nt, N, N))
    Wz = np.zeros((nt, lp.k, N))
    for p, (Aw, Cw) in enumerate(g.types):
        Ms[p, :n, :n] = lp.A
        Ms[p, :n, n : n + nw] = lp.E @ Cw
        Ms[p, n : n + nw, n : n + nw] = Aw
        Wz[p, :, :n] = lp.C
        Wz[p, :, n : n + nw] = lp.D @ Cw
        if has_c:
            Ms[p, :n, N - 1] = lp.c
            Wz[p, :, N - 1] = lp.y0
    return Ms, Wz, has_c
