"""Re-record the ride-metric keys of ``reproduce_reference.json`` that moved on purpose.

Usage (from the repository root, after ``bondpbc reproduce --no-search --out DIR``)::

    python tests/data/rerecord_ride_metrics.py DIR/report.json

Only ``/baselines/<set>/<road>/<controller>/`` ``peak_acceleration``,
``wk_rms_acceleration`` and ``wk_rms_acceleration_min`` / ``_max`` are copied from the
new report; the script refuses if any other value differs from the reference (the
comparison of ``tests/test_reproduce_identity.py``), and appends to ``_recorded`` which
keys moved, by how much (largest relative change per key) and why.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from test_reproduce_identity import REFERENCE, differences

KEYS = (
    "peak_acceleration",
    "wk_rms_acceleration",
    "wk_rms_acceleration_min",
    "wk_rms_acceleration_max",
)
WHY = (
    "session 11: the suspension baselines' ride metrics from one exact batch per loop "
    "(sim.metrics.suspension_metrics_batch) moved {n} values, only these keys of "
    "/baselines/<set>/<bump_v2|bump_v10|iso8608_C_20>/<controller>/: {moves}. Why the new "
    "values are right: wk_rms_acceleration filtered the sampled acceleration with a "
    "first-order hold (exact only for a piecewise-linear signal; the acceleration's slope "
    "jumps at every road-profile sample and at the bump's ends), now the Wk filter is part "
    "of the loop and exact at every output time; peak_acceleration was a quartic through "
    "five samples, now the peak of the continuous exact trajectory. Independent check "
    "(tests/test_iso_batch.py): bondpbc.simulate on a 20x finer grid filtered by scipy "
    "lsim agrees with the new values to 2e-5 and the dense sampled maximum lies within "
    "1e-5 below the new peak, while the old first-order hold is off by more than 0.1 %. "
    "Every other value unchanged to 1e-9 (checked by this script: "
    "tests/data/rerecord_ride_metrics.py)"
)


def main(path: str) -> None:
    ref = json.loads(REFERENCE.read_text())
    new = json.loads(Path(path).read_text())
    moved = differences(new, ref)
    wrong = [
        d
        for d in moved
        if not (d.startswith("/baselines/") and d.split(":")[0].rsplit("/", 1)[1] in KEYS)
    ]
    if wrong:
        raise SystemExit(f"{len(wrong)} other values differ, first: {wrong[:3]}")
    worst: dict[str, float] = {}
    count = 0
    for s, roads in ref["baselines"].items():
        for road, rows in roads.items():
            for ctrl, row in rows.items():
                for k in KEYS:
                    if k in row:
                        old, got = row[k], new["baselines"][s][road][ctrl][k]
                        if old != got:
                            count += 1
                            worst[k] = max(worst.get(k, 0.0), abs(got / old - 1))
                        row[k] = got
    moves = ", ".join(f"{k} by up to {100 * v:.3g} %" for k, v in sorted(worst.items()))
    ref["_recorded"] += "; " + WHY.format(n=count, moves=moves)
    REFERENCE.write_text(json.dumps(ref, indent=1) + "\n")
    print(f"re-recorded {count} values: {moves}")


if __name__ == "__main__":
    main(sys.argv[1])
