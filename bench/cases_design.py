"""Benchmark case ``design_quarter_car``: full IDA-PBC design plus certificate.

The quarter car of the thesis (bundled ``quarter_car``, appendix A.1 values) is designed
by energy shaping with ``Kp = 10`` and ``x* = 0`` -- the engine's holding design
(``xi = p_s + b q_s``, ``Vc = Kp (p_s + b q_s)``): annihilator, invariants, particular
solution, equilibrium assignment, control law and the whole certificate (matching rows,
closed loop, Hessian, eigenvalues, ``dHd/dt``). Loading the model is done once in the
untimed setup. Target: <= 1 s median (issue 3).

``design_bundled``: the report's design work (issue 11): the 11 bundled specs
(``bundled_specs()`` and ``ENGINE_SPECS``) in the report's groups
(:func:`bondpbc.report.design_groups.group_specs`), each group in a process forked from
one that holds what the report's parent holds when it forks them (numba's registries, the
designs' preload, cvxpy), one group after the other: each run starts from the same sympy
state as the report's workers (nothing derived by an earlier run is reused).

Examples
--------
>>> [c.name for c in cases()]
['design_quarter_car', 'design_bundled']
"""

from __future__ import annotations

from typing import Any

from harness import Case

_STATE: dict[str, Any] = {}


def _setup() -> None:
    from bondpbc.bondgraph import load_model
    from bondpbc.designs import DesignSpec, EnergyShaping, Quadratic
    from bondpbc.ph.from_bondgraph import to_ph

    plant = to_ph(load_model("quarter_car"))
    _STATE["spec"] = DesignSpec(
        plant, {}, EnergyShaping(), Quadratic(Kp="Kp"), params={"Kp": 10.0}, name="bench"
    )


def _run() -> None:
    from bondpbc.designs import design

    d = design(_STATE["spec"])
    if not d.certificate.holds:  # the benchmark must time a real, holding design
        raise RuntimeError("design_quarter_car: certificate fails")


def _setup_bundled() -> None:
    from bondpbc.report import designs as rd
    from bondpbc.report.design_groups import group_specs, max_group_size
    from bondpbc.report.reproduce import _numba_registries

    _numba_registries()
    names = [*rd.bundled_specs(), *rd.ENGINE_SPECS]
    specs = rd.preload(names)
    rd._import_cvxpy()
    groups = group_specs(names, specs, max_group_size(len(names), 2))
    _STATE["groups"] = [[names[i] for i in g] for g in groups]


def _run_bundled() -> None:
    import os

    from bondpbc.report.designs import design_task

    for group in _STATE["groups"]:
        pid = os.fork()
        if pid == 0:  # pragma: no cover - the child
            code = 0
            try:
                for name in group:
                    if design_task(name)["status"] != "ok":
                        code = 1
            except BaseException:
                code = 2
            os._exit(code)
        _, status = os.waitpid(pid, 0)
        if os.waitstatus_to_exitcode(status) != 0:
            raise RuntimeError(f"design_bundled: the group {group} failed")


def cases() -> list[Case]:
    """The design benchmark cases."""
    return [
        Case(
            "design_quarter_car",
            _run,
            target="<= 1 s median (full design + certificate)",
            target_seconds=1.0,
            setup=_setup,
        ),
        Case(
            "design_bundled",
            _run_bundled,
            target="<= 1.4 s (the report's 11 designs in its 3 groups, one after the other)",
            target_seconds=1.4,
            repeat=3,
            setup=_setup_bundled,
        ),
    ]
