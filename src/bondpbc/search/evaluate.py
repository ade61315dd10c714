"""Batch evaluation of linear quarter-car loops ``u = K x`` on many scenarios at once.

Every candidate of a quarter-car search is a linear state feedback ``Vc = K x`` on the
linear plant ``x' = A x + Bu Vc + Bv vin``.  On the sample grid ``t_k = k dt`` the road
velocity is taken as its exact mean over each step (``(z(t_{k+1}) - z(t_k)) / dt``), so
an ISO 8608 road sampled at ``dt = dx / speed`` is reproduced exactly and a half-sine
bump keeps its exact displacement at every sample.  Unsaturated steps use the exact
zero-order-hold discretisation of the closed loop (one ``expm`` per candidate), augmented
with the actuator stroke ``s' = Vc``; a step where ``|K x|`` exceeds the actuator bound
uses the open-loop discretisation with the saturated input held over the step (first
order in ``dt``; only such steps are approximate).  The Wk weighting is the exact
discretisation ``scipy.signal.lsim`` makes of :func:`bondpbc.sim.iso2631.weighted_rms`'s
filter on the same grid (linear interpolation between samples), run in modal form inside
the same compiled loop; the closed loop's ``expm`` is computed there too, once per
candidate for all its scenarios, by :func:`bondpbc.sim.linear.expm_pade13` (the
exponential of :mod:`bondpbc.sim.linear` and :mod:`bondpbc.sim.batch`), and the Wk
discretisation is :func:`bondpbc.sim.batch_kernels.wk_foh` (theirs too).  For the
quarter car (4 states, 4 Wk modes) the same recurrences run in
:func:`bondpbc.search._qc_lanes.lane_kernel`, a candidate's scenarios in lock-step as
SIMD lanes (equal to rounding; :func:`bondpbc.search._qc_kernel.fixed_kernel`, the same
on scalars one scenario at a time, is kept as its baseline); everything that does not
depend on the gains (the open-loop step, the body-acceleration row, the constants, the
scenario inputs and their lane layout) is built once per evaluator.

Examples
--------
>>> import numpy as np
>>> from bondpbc.search.problem import Bump
>>> ev = Evaluator.for_plant("quarter_car", (Bump("bump", 0.05, 1.0, 10.0, 3.0),), 0.0025)
>>> m = ev.evaluate(np.zeros((1, 4)))          # the passive car
>>> round(float(m["peak_body_velocity"][0, 0]), 3)
0.353
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
import scipy.linalg

from bondpbc.errors import SimulationError
from bondpbc.search._inputs import _cached_input, _wk_modal, scenario_input
from bondpbc.search._qc_lanes import CHUNK, lane_kernel, lane_layout
from bondpbc.search._raw import _RAW, metrics_of, raw_column
from bondpbc.search.problem import METRICS, Bump, Road, Scenario

__all__ = ["METRICS", "Evaluator", "raw_column", "scenario_input"]

GRAVITY = 9.81
#: a chunk longer than any scenario: a batch's run bounds nothing before a block's end
_WHOLE = 2**62


#: what the quarter-car evaluator reads of a plant: its states in this order, its
#: control and disturbance inputs and the parameters of its metrics
QUARTER_CAR_STATES = ("p_s", "p_us", "q_s", "q_t")
QUARTER_CAR_PARAMS = ("M", "m", "k", "kt")


def _check_quarter_car(plant: str, lp: Any) -> None:
    """ParameterError unless ``lp`` is a quarter car the evaluator can run (else its
    arrays would not fit the kernels, a bare broadcasting error deep in the search)."""
    from bondpbc.errors import ParameterError

    missing = [k for k in QUARTER_CAR_PARAMS if k not in lp.params]
    has_road = bool(lp.ph.indices("disturbance"))
    if tuple(lp.state_names) != QUARTER_CAR_STATES or lp.control != "Vc" or missing or not has_road:
        raise ParameterError(
            f"plant {plant!r} is not a quarter car the search can evaluate: it has states "
            f"{list(lp.state_names)}, control {lp.control!r}"
            + (f", no parameters {missing}" if missing else "")
            + ("" if has_road else ", no disturbance input")
            + f"; the quarter-car search needs states {list(QUARTER_CAR_STATES)} (in this "
            f"order), the control Vc, the road input as a disturbance and the parameters "
            f"{list(QUARTER_CAR_PARAMS)} (as the bundled quarter_car model)"
        )


@dataclass(frozen=True)
class Evaluator:
    """Compiled evaluator of state feedbacks ``Vc = K x`` on a scenario set.

    Build it with :meth:`for_plant`; :meth:`evaluate` takes a ``(C, n)`` array of gain
    rows and returns every metric of :data:`bondpbc.search.problem.METRICS` as a
    ``(C, S)`` array (candidates x scenarios).

    Attributes
    ----------
    A, Bu, Bv
        The linear plant ``x' = A x + Bu Vc + Bv vin`` (states ``p_s, p_us, q_s, q_t``).
    params
        Plant parameter values (``M, m, k, kt``).
    scenarios
        The scenarios, in order.
    dt
        Sample step [s].
    saturation
        ``(lo, hi)`` actuator velocity bound applied in simulation (``inf`` for none).

    Examples
    --------
    >>> from bondpbc.search.problem import Road
    >>> ev = Evaluator.for_plant("quarter_car", (Road("road", "C", 20.0, 50.0, 1, 1.0),), 0.0025)
    >>> ev.vin.shape, ev.offsets.tolist()
    ((1400,), [0, 1400])
    """

    A: np.ndarray
    Bu: np.ndarray
    Bv: np.ndarray
    params: dict[str, float]
    scenarios: tuple[Scenario, ...]
    dt: float
    saturation: tuple[float, float] = (-math.inf, math.inf)
    vin: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    offsets: np.ndarray = field(default_factory=lambda: np.zeros(1, dtype=np.int64), repr=False)
    wk: np.ndarray = field(default_factory=lambda: np.zeros((5, 0), complex), repr=False)

    @classmethod
    def for_plant(
        cls,
        plant: str,
        scenarios: Sequence[Scenario],
        dt: float,
        saturation: tuple[float, float] = (-math.inf, math.inf),
    ) -> Evaluator:
        """The evaluator of a bundled (or file) quarter-car model on ``scenarios``.

        Examples
        --------
        >>> from bondpbc.search.problem import Bump
        >>> Evaluator.for_plant("quarter_car", (Bump("b", 0.05, 1.0, 2.0, 1.0),), 0.01).A.shape
        (4, 4)
        """
        from bondpbc.search.families import linear_plant

        lp = linear_plant(plant)
        _check_quarter_car(plant, lp)
        return cls.from_arrays(lp.A, lp.Bu, lp.Bv, lp.params, scenarios, dt, saturation)

    @classmethod
    def from_arrays(
        cls,
        A: np.ndarray,
        Bu: np.ndarray,
        Bv: np.ndarray,
        params: dict[str, float],
        scenarios: Sequence[Scenario],
        dt: float,
        saturation: tuple[float, float] = (-math.inf, math.inf),
    ) -> Evaluator:
        """The evaluator from plant arrays (states ``p_s, p_us, q_s, q_t``).

        Examples
        --------
        >>> from bondpbc.search.families import linear_plant
        >>> lp = linear_plant("quarter_car")
        >>> Evaluator.from_arrays(lp.A, lp.Bu, lp.Bv, lp.params, (), 0.01).dt
        0.01
        """
        scen = tuple(scenarios)
        inputs = []
        for s in scen:
            if not isinstance(s, Bump | Road):
                raise SimulationError(
                    f"scenario {s!r}: the quarter-car evaluator takes bumps and ISO 8608 roads"
                )
            inputs.append(_cached_input(s, float(dt)))
        offsets = np.cumsum([0, *(len(u) for u in inputs)]).astype(np.int64)
        vin = np.concatenate(inputs) if inputs else np.zeros(0)
        return cls(
            np.asarray(A, float),
            np.asarray(Bu, float).ravel(),
            np.asarray(Bv, float).ravel(),
            dict(params),
            scen,
            float(dt),
            (float(saturation[0]), float(saturation[1])),
            vin,
            offsets,
            _wk_modal(float(dt)),
        )

    @cached_property
    def _fixed(self) -> tuple[np.ndarray, ...]:
        """What every :meth:`evaluate` call shares: open loop, rows, constants, durations."""
        n = self.A.shape[0]
        big = np.zeros((n + 3, n + 3))
        big[:n, :n] = self.A
        big[:n, n + 1] = self.Bu
        big[:n, n + 2] = self.Bv
        big[n, n + 1] = 1.0  # stroke' = Vc
        e = scipy.linalg.expm(big * self.dt)
        p = self.params
        static = (p["M"] + p["m"]) * GRAVITY
        consts = np.array(
            [
                1.0 / p["M"],
                p["kt"] / static,
                p["k"],
                self.saturation[0],
                self.saturation[1],
                self.dt,
            ]
        )
        out = (
            e[: n + 1, : n + 1].copy(),
            e[: n + 1, n + 1].copy(),
            e[: n + 1, n + 2].copy(),
            np.ascontiguousarray(self.A[0] / p["M"]),
            consts,
            np.diff(self.offsets) * self.dt,
        )
        for a in out:
            a.flags.writeable = False
        return out

    @cached_property
    def _lanes(self) -> tuple[np.ndarray, ...]:
        """The scenarios as SIMD lanes (:func:`bondpbc.search._qc_lanes.lane_layout`)."""
        out = lane_layout(self.offsets, self.vin)
        for a in out:
            a.flags.writeable = False
        return out

    def _open_loop(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        phi_ol, gu_ol, gv_ol = self._fixed[:3]
        return phi_ol, gu_ol, gv_ol

    def augmented(self, gains: np.ndarray) -> np.ndarray:
        """``dt [[A + Bu K, 0, Bv], [K, 0, 0], [0, 0, 0]]`` per gain row (its expm is the ZOH).

        Examples
        --------
        >>> ev = Evaluator.for_plant("quarter_car", (), 0.01)
        >>> ev.augmented(np.zeros((2, 4))).shape
        (2, 6, 6)
        """
        K = np.atleast_2d(np.asarray(gains, dtype=float))
        C, n = K.shape
        big = np.zeros((C, n + 2, n + 2))
        big[:, :n, :n] = self.A + self.Bu[None, :, None] * K[:, None, :]
        big[:, n, :n] = K
        big[:, :n, n + 1] = self.Bv
        return big * self.dt

    def evaluate(
        self, gains: np.ndarray, *, general: bool = False, kernel: str = "lanes"
    ) -> dict[str, np.ndarray]:
        """Every scenario metric for every gain row: name -> ``(C, S)`` array.

        The quarter car (4 states, 4 Wk modes) runs its scenarios in lock-step as SIMD
        lanes (:func:`bondpbc.search._qc_lanes.lane_kernel`); ``kernel="fixed"`` runs
        them one by one on scalars (:func:`bondpbc.search._qc_kernel.fixed_kernel`, the
        previous kernel) and ``general=True`` (or ``kernel="general"``) the general-size
        kernel (the same recurrences; cross-checks and baselines).  Any other size takes
        the general kernel.

        Examples
        --------
        >>> from bondpbc.search.problem import Bump
        >>> ev = Evaluator.for_plant("quarter_car", (Bump("b", 0.05, 1.0, 2.0, 3.0),), 0.0025)
        >>> m = ev.evaluate(np.zeros((1, 4)))
        >>> sorted(m) == sorted(METRICS)
        True
        """
        K = np.ascontiguousarray(np.atleast_2d(np.asarray(gains, dtype=float)))
        raw = np.zeros((K.shape[0], len(self.scenarios), len(_RAW)))
        if K.shape[0] and len(self.scenarios):
            if kernel not in ("lanes", "fixed", "general"):
                raise ValueError(f"kernel={kernel!r}; give 'lanes', 'fixed' or 'general'")
            how = "general" if general or not self._quarter_car(K) else kernel
            self._simulate(K, raw, how, None)
        return self._metrics(raw)

    def _quarter_car(self, K: np.ndarray) -> bool:
        return K.shape[1] == 4 and self.wk.shape[1] == 4

    def lanes_for(self, gains: np.ndarray) -> bool:
        """Whether ``gains`` run on the lane kernel by :attr:`stages` (:meth:`run_stage`).

        Examples
        --------
        >>> Evaluator.for_plant("quarter_car", (), 0.01).lanes_for(np.zeros((1, 4)))
        False
        """
        K = np.atleast_2d(gains)
        return bool(K.shape[0] and len(self.scenarios) and self._quarter_car(K))

    @property
    def raw_width(self) -> int:
        """Columns of the kernel's raw output per scenario (``raw`` of :meth:`run_stage`).

        Examples
        --------
        >>> Evaluator.for_plant("quarter_car", (), 0.01).raw_width
        14
        """
        return len(_RAW)

    @property
    def durations(self) -> np.ndarray:
        """``(S,)`` the scenarios' durations [s] (the rms metrics' denominators).

        Examples
        --------
        >>> from bondpbc.search.problem import Bump
        >>> Evaluator.for_plant("quarter_car", (Bump("b", 0.05, 1.0, 2.0, 1.0),), 0.01).durations
        array([1.])
        """
        return self._fixed[5]

    def run_stage(self, gains: np.ndarray, raw: np.ndarray, blocks: slice) -> None:
        """Simulate the lane blocks ``blocks`` (a stage of :attr:`stages`) into ``raw``.

        ``raw`` is ``(C, S, raw_width)``; the scenarios of those blocks are written, the
        others left alone (see :func:`bondpbc.search._score.penalised_raw`).

        Examples
        --------
        >>> from bondpbc.search.problem import Bump
        >>> ev = Evaluator.for_plant("quarter_car", (Bump("b", 0.05, 1.0, 2.0, 1.0),), 0.01)
        >>> raw = np.zeros((1, 1, ev.raw_width))
        >>> ev.run_stage(np.zeros((1, 4)), raw, ev.stages[0][0])
        >>> bool(raw[0, 0, 0] > 0)
        True
        """
        K = np.ascontiguousarray(np.atleast_2d(np.asarray(gains, dtype=float)))
        self._simulate(K, raw, "lanes", blocks)

    def _simulate(self, K: np.ndarray, raw: np.ndarray, how: str, blocks: slice | None) -> None:
        """Run kernel ``how`` for the gain rows ``K`` into ``raw`` (lanes: ``blocks`` only)."""
        phi_ol, gu_ol, gv_ol, arow, consts, _ = self._fixed
        acl = np.ascontiguousarray(self.augmented(K))
        if how == "lanes":
            stages = self._stage_arrays
            if blocks is not None:  # those blocks only (the masks: unread, no threshold)
                ran = np.arange(self._lanes[0].shape[0], dtype=np.int64)[blocks]
                done = np.zeros((ran.size + 1, len(self.scenarios)), dtype=bool)
                ran.flags.writeable = done.flags.writeable = False  # the batch's types
                stages = (ran, done)
            lane_kernel(
                acl,
                K,
                (phi_ol, gu_ol, gv_ol, arow, consts),
                (*self._lanes, self.wk),
                stages,
                self._no_score,
                math.nan,
                0.0,
                0.0,
                math.inf,
                _WHOLE,
                raw,
            )
            return
        if how == "fixed":
            from bondpbc.search._qc_kernel import fixed_kernel as run
        else:
            from bondpbc.search._general_kernel import general_kernel as run
        run(acl, K, phi_ol, gu_ol, gv_ol, arow, self.vin, self.offsets, self.wk, consts, raw)

    @cached_property
    def stages(self) -> tuple[tuple[slice, np.ndarray], ...]:
        """The lane blocks, shortest first, with the scenarios done after each.

        ``(blocks, done)`` per stage: the lane kernel's blocks of that stage (a slice)
        and the ``(S,)`` mask of the scenarios simulated once it has run (every scenario
        after the last stage).  :meth:`evaluate_staged` runs them in this order.

        Examples
        --------
        >>> from bondpbc.search.problem import Bump
        >>> b = Bump("b", 0.05, 1.0, 10.0, 1.0)
        >>> ev = Evaluator.for_plant("quarter_car", (b, b), 0.01)
        >>> [done.tolist() for _, done in ev.stages]
        [[True, True]]
        """
        order, steps, _ = self._lanes
        done = np.zeros(len(self.scenarios), dtype=bool)
        out = []
        for b in sorted(range(order.shape[0]), key=lambda b: int(steps[b, 0])):
            done = done.copy()
            done[order[b][order[b] >= 0]] = True
            done.flags.writeable = False
            out.append((slice(b, b + 1), done))
        return tuple(out)

    @cached_property
    def _stage_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """:attr:`stages` as arrays: the blocks in run order, ``(G + 1, S)`` done masks
        (row ``g``: the scenarios finished before stage ``g``; the last row: all)."""
        blocks = np.array([blk.start for blk, _ in self.stages], dtype=np.int64)
        done = np.zeros((len(self.stages) + 1, len(self.scenarios)), dtype=bool)
        for g, (_, d) in enumerate(self.stages):
            done[g + 1] = d
        blocks.flags.writeable = False
        done.flags.writeable = False
        return blocks, done

    def lazy_penalised(
        self,
        gains: np.ndarray,
        score: tuple[np.ndarray, ...],
        f: float,
        zeta: float,
        penalty: float,
        above: float = math.inf,
    ) -> float:
        """One gain row's penalised cost if at most ``above``, else a bound above ``above``.

        The lane kernel's run of :attr:`stages` in one compiled call
        (:func:`bondpbc.search._qc_lanes.lane_kernel` with a threshold), bounded every
        :data:`bondpbc.search._qc_lanes.CHUNK` steps by
        :func:`bondpbc.search._score.penalised_raw` of the sums so far and stopped once
        the bound exceeds ``above``.  ``score`` is that function's ``(T, prim, prim_idx,
        cons, limits, ptr, idx)``; ``f`` the primary objective when given (NaN: from the
        simulation), ``zeta`` the smallest damping ratio.  Quarter-car gains only
        (:meth:`lanes_for`).

        Examples
        --------
        >>> from bondpbc.search.problem import Bump
        >>> ev = Evaluator.for_plant("quarter_car", (Bump("b", 0.05, 1.0, 2.0, 1.0),), 0.01)
        >>> one = np.zeros(1, dtype=np.int64)
        >>> spec = (ev.durations, np.array([0, 0, 0]), np.zeros(1, np.int64),
        ...         np.zeros((0, 3), np.int64), np.zeros(0), one, np.zeros(0, np.int64))
        >>> v = ev.lazy_penalised(np.zeros((1, 4)), spec, math.nan, 0.0, 10.0)
        >>> bool(v == ev.evaluate(np.zeros((1, 4)))["peak_body_velocity"][0, 0])
        True
        """
        K = np.ascontiguousarray(np.atleast_2d(np.asarray(gains, dtype=float)))
        phi_ol, gu_ol, gv_ol, arow, consts, _ = self._fixed
        raw = np.zeros((1, len(self.scenarios), len(_RAW)))
        return float(
            lane_kernel(
                self.augmented(K),
                K,
                (phi_ol, gu_ol, gv_ol, arow, consts),
                (*self._lanes, self.wk),
                self._stage_arrays,
                score,
                float(f),
                float(zeta),
                float(penalty),
                float(above),
                CHUNK,
                raw,
            )[0]
        )

    @cached_property
    def _no_score(self) -> tuple[np.ndarray, ...]:
        """A penalised cost for a batch's run (no limits; the cost itself unread): the
        argument types of :meth:`lazy_penalised`'s, so one compiled kernel serves both."""
        one = np.zeros(1, dtype=np.int64)
        return (
            self.durations,
            np.zeros(3, dtype=np.int64),
            one,
            np.zeros((0, 3), dtype=np.int64),
            np.zeros(0),
            one.copy(),
            np.zeros(0, dtype=np.int64),
        )

    def evaluate_staged(
        self, gains: np.ndarray, names: frozenset[str] | None = None
    ) -> Iterator[tuple[dict[str, np.ndarray], np.ndarray]]:
        """:meth:`evaluate` of one or more gain rows by :attr:`stages`, shortest first.

        Yields ``(metrics, done)`` after each stage: the metrics of the scenarios simulated
        so far (zero for the others; only those in ``names`` when given) and their mask.
        After the last stage the metrics are those of :meth:`evaluate`, to the bit (every
        scenario's run is the same arithmetic, whichever call of the kernel takes it).  A
        caller that needs only a lower bound stops early (every metric is a magnitude, at
        least zero, and each scenario's value is final once its stage has run).  Plants
        other than the quarter car take one stage.

        Examples
        --------
        >>> from bondpbc.search.problem import Bump
        >>> ev = Evaluator.for_plant("quarter_car", (Bump("b", 0.05, 1.0, 2.0, 1.0),
        ...                                          Bump("c", 0.05, 1.0, 2.0, 3.0)), 0.01)
        >>> *_, (m, done) = ev.evaluate_staged(np.zeros((1, 4)))
        >>> bool(done.all()), bool(np.array_equal(m["peak_travel"],
        ...                                       ev.evaluate(np.zeros((1, 4)))["peak_travel"]))
        (True, True)
        """
        K = np.ascontiguousarray(np.atleast_2d(np.asarray(gains, dtype=float)))
        raw = np.zeros((K.shape[0], len(self.scenarios), len(_RAW)))
        if not (K.shape[0] and len(self.scenarios)) or not self._quarter_car(K):
            if K.shape[0] and len(self.scenarios):
                self._simulate(K, raw, "general", None)
            yield self._metrics(raw, names), np.ones(len(self.scenarios), dtype=bool)
            return
        for blocks, done in self.stages:
            self._simulate(K, raw, "lanes", blocks)
            yield self._metrics(raw, names), done

    def _metrics(
        self, raw: np.ndarray, names: frozenset[str] | None = None
    ) -> dict[str, np.ndarray]:
        """Every metric (or those in ``names``) from the kernel's raw sums and peaks
        (``(C, S, len(_RAW))``): :func:`bondpbc.search._raw.metrics_of`."""
        return metrics_of(raw, self.dt, self._fixed[5], names)
