"""Ride metrics of linear quarter-car loops in one exact batch (sim.metrics).

``suspension_metrics_batch`` runs a loop on many roads in one exact batch with the
ISO 2631-1 Wk filter as extra states of the loop.  Where both methods are exact (peaks
of states and controls, RMS of sampled states) it must equal the per-run
``suspension_metrics`` to round-off.  Two metrics differ on purpose, and both are checked
here against an independent computation (``bondpbc.simulate`` on a 20x finer output grid,
filtered by ``scipy.signal.lsim`` on the companion form of ``wk_transfer``, which
converges as dt^2 to the continuous filter):

- ``wk_rms_acceleration``: the per-run value filters the *sampled* acceleration with a
  first-order hold (exact only for a piecewise-linear signal); on an ISO 8608 road the
  acceleration's slope jumps at every profile sample, and the hold is 0.1-0.3 % low at
  400 samples/s.  The batch filters the continuous acceleration exactly;
- ``peak_acceleration``: the per-run value fits a quartic through five samples (the
  acceleration is not a named signal), the batch refines the continuous trajectory.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp

from bondpbc.cases import suspension
from bondpbc.errors import SimulationError
from bondpbc.ph.closed_loop import ClosedLoop
from bondpbc.ph.system import PHSystem
from bondpbc.report import baselines as bl
from bondpbc.report import runs
from bondpbc.sim import simulate
from bondpbc.sim.compile import model_of
from bondpbc.sim.iso2631 import weighted_rms, wk_transfer
from bondpbc.sim.metrics import suspension_metrics, suspension_metrics_batch, wk_cascade
from bondpbc.symbols import sym

EXACT_BOTH = (
    "peak_velocity",
    "rms_velocity",
    "rms_acceleration",
    "rms_travel",
    "peak_travel",
    "rms_tyre_load",
    "peak_tyre_load",
    "tyre_load_fraction_rms",
    "tyre_load_fraction_peak",
    "rms_control",
    "peak_control",
    "rms_actuator_power",
    "peak_actuator_power",
)


def _acc(loop: ClosedLoop, n_out: int, t_end: float, road: object) -> tuple[np.ndarray, ...]:
    te = np.linspace(0.0, t_end, n_out)
    r = simulate(loop, (0.0, t_end), inputs={"vin": road}, t_eval=te)
    mdl = model_of(loop)
    f = mdl.plant_rhs(r.x, r.u, mdl.param_vector())
    return te, f[:, r.state_names.index("p_s")] / loop.plant.params["M"], r  # type: ignore[return-value]


def test_wk_cascade_is_the_wk_transfer_function() -> None:
    Af, Bf, Cf, Df = wk_cascade()
    num, den = wk_transfer()
    for f in (0.1, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 40.0, 80.0):
        s = 2j * math.pi * f
        g = Cf @ np.linalg.solve(s * np.eye(len(Bf)) - Af, Bf) + Df
        ref = np.polyval(num, s) / np.polyval(den, s)
        assert abs(g - ref) <= 1e-10 * abs(ref), f
    assert np.all(np.linalg.eigvals(Af).real < 0)


@pytest.mark.parametrize("which", ["appendix", "table51"])
def test_batch_equals_per_run_where_both_are_exact(which: str) -> None:
    loops = suspension.baselines(which)
    roads = [bl.iso_roads()[0], runs.bump_input(which, 10)]
    t_end, n_out = 5.0, 2001
    for name in ("thesis", "groundhook", "passive"):
        loop = loops[name]
        got = suspension_metrics_batch([loop], roads, t_end, t_end / (n_out - 1))[0]
        for road, new in zip(roads, got, strict=True):
            te = np.linspace(0.0, t_end, n_out)
            r = simulate(loop, (0.0, t_end), inputs={"vin": road}, t_eval=te)
            old = suspension_metrics(r, loop).as_dict()
            for k in EXACT_BOTH:
                assert math.isclose(new.as_dict()[k], old[k], rel_tol=1e-9, abs_tol=1e-12), (
                    name,
                    k,
                )


@pytest.mark.parametrize(
    ("which", "name", "road"),
    [
        ("appendix", "passive", "iso"),
        ("appendix", "thesis", "iso"),
        ("table51", "lqr", "bump"),
    ],
)
def test_wk_and_peak_acceleration_against_a_dense_independent_run(
    which: str, name: str, road: str
) -> None:
    loop = suspension.baselines(which)[name]
    sig = bl.iso_roads()[0] if road == "iso" else runs.bump_input(which, 10)
    t_end, n_out = 5.0, 2001
    ((new,),) = suspension_metrics_batch([loop], [sig], t_end, t_end / (n_out - 1))
    # independent: exact per-run solver on a 20x finer grid, scipy lsim (first-order hold)
    te, acc, _ = _acc(loop, 20 * (n_out - 1) + 1, t_end, sig)
    dense_wk = weighted_rms(te, acc)
    assert abs(new.wk_rms_acceleration / dense_wk - 1) < 2e-5
    # a sampled maximum is below the continuous peak, and close to it on the fine grid
    dense_peak = float(np.abs(acc).max())
    assert dense_peak <= new.peak_acceleration * (1 + 1e-12)
    assert new.peak_acceleration / dense_peak - 1 < 1e-5
    # the first-order hold on the coarse grid (the per-run method) is off by > 0.1 %,
    # 50x more than the batch: the reason the report's Wk numbers moved
    tc, ac, r = _acc(loop, n_out, t_end, sig)
    old_wk = suspension_metrics(r, loop).wk_rms_acceleration
    assert old_wk == weighted_rms(tc, ac)
    assert abs(old_wk / dense_wk - 1) > 1e-3
    assert abs(old_wk / dense_wk - 1) > 50 * abs(new.wk_rms_acceleration / dense_wk - 1)


def test_iso_rows_are_the_means_of_the_batch_over_the_seeds() -> None:
    loop = suspension.thesis_loop("appendix")
    row = bl.iso_rows({"thesis": loop})["thesis"]
    te, acc, _ = _acc(loop, 20001, bl.ISO_ROAD["duration"], bl.iso_roads()[3])
    # one seed's dense independent Wk lies inside the spread the row reports
    assert row["wk_rms_acceleration_min"] * (1 - 2e-5) <= weighted_rms(te, acc)
    assert weighted_rms(te, acc) <= row["wk_rms_acceleration_max"] * (1 + 2e-5)
    assert row["seeds"] == len(bl.iso_roads()) and row["status"] == "success"
    assert row["peak_sprung_velocity"] == row["peak_velocity"]


def test_a_loop_without_the_quarter_car_states_is_refused() -> None:
    p, q = sym("p"), sym("q")
    ms = PHSystem(
        (p, q),
        p**2 / 2 + q**2 / 2,
        sp.Matrix([[0, -1], [1, 0]]),
        sp.zeros(2, 2),
        sp.Matrix([[1], [0]]),
        (sym("vin"),),
        {},
        input_roles=("disturbance",),
    )
    loop = ClosedLoop(ms, {}, {}, name="spring")
    with pytest.raises(SimulationError, match=r"'spring'.*p_s"):
        suspension_metrics_batch([loop], [runs.bump_input("appendix", 2)], 1.0, 0.01)


def test_exact_outputs_equal_simulate_batch_on_roads_and_bumps() -> None:
    from bondpbc.sim._exact_batch import exact_outputs
    from bondpbc.sim.batch import LinearLoop, simulate_batch

    loop = suspension.baselines("table51")["skyhook"]
    lp = LinearLoop.from_closed_loop(
        loop, {"v": sym("p_s") / sym("M"), "q_t": "q_t"}, rates={"a": sym("p_s") / sym("M")}
    )
    scs = [bl.iso_roads()[1], bl.iso_roads()[5], runs.bump_input("table51", 10)]
    ref = simulate_batch(lp, scs, 2.0, 0.0025, keep="outputs")
    Y, pk = exact_outputs(lp, [{"vin": s} for s in scs], ref.t, range(lp.k))
    assert ref.y is not None
    scale = np.abs(ref.y).max(axis=(0, 1, 2))
    assert np.all(np.abs(Y - ref.y[0]).max(axis=(0, 1)) <= 1e-12 * scale)
    assert np.allclose(pk, ref.peak[0], rtol=1e-12, atol=0)
