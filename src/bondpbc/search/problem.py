"""A design problem as data: :class:`DesignProblem` and the TOML loader :func:`load_problem`.

A problem says what a good controller is for a plant: the scenarios it must ride, the
objectives to minimise, the limits it must respect and which candidate generators to
try.  The file format is documented in ``docs/search-format.md``; bundled problems
(``quarter_car_comfort``, ``quarter_car_table51_comfort``, ``traction_robust``) live in
``src/bondpbc/models/`` and are accepted by name.

Examples
--------
>>> p = load_problem("quarter_car_table51_comfort")
>>> p.plant, p.primary.metric, len(p.scenarios)
('quarter_car_table51', 'wk_rms_acceleration', 10)
>>> [(c.metric, c.bound, c.limit) for c in p.constraints][:2]
[('peak_control', 'max', 1.0), ('rms_tyre_load_fraction', 'max', 0.3333333333333333)]
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, Literal

from bondpbc.errors import ParameterError

__all__ = [
    "CONSTRAINT_METRICS",
    "METRICS",
    "Bump",
    "Constraint",
    "DesignProblem",
    "FrictionDraws",
    "GeneratorSpec",
    "Objective",
    "Road",
    "load_problem",
]

#: per-scenario metrics the evaluator computes (name -> meaning, unit)
METRICS: Mapping[str, str] = MappingProxyType(
    {
        "wk_rms_acceleration": "ISO 2631-1 Wk-weighted RMS body acceleration [m/s^2]",
        "rms_acceleration": "RMS body acceleration [m/s^2]",
        "peak_acceleration": "peak |body acceleration| [m/s^2]",
        "peak_body_velocity": "peak |body velocity| p_s/M [m/s]",
        "rms_body_velocity": "RMS body velocity [m/s]",
        "settling_time": "last time |body velocity| exceeds 2 % of its peak [s]",
        "peak_travel": "peak |suspension travel| q_s + actuator stroke [m]",
        "rms_tyre_load_fraction": "RMS dynamic tyre load kt q_t over the static load (M+m) g",
        "peak_tyre_load_fraction": "peak |kt q_t| over the static load",
        "peak_control": "peak |actuator velocity Vc| (commanded) [m/s]",
        "rms_control": "RMS actuator velocity [m/s]",
        "peak_stroke": "peak |actuator stroke| (integral of Vc) [m]",
        "peak_force": "peak |actuator force| k q_s [N]",
        "peak_power": "peak |actuator power| Vc k q_s [W]",
    }
)
#: traction metrics (``friction_draws`` scenarios)
TRACTION_METRICS: Mapping[str, str] = MappingProxyType(
    {
        "worst_settling_time": "worst 2 % settling time over draws x scenarios [s]",
        "median_settling_time": "median 2 % settling time [s]",
    }
)
#: metrics of the closed loop itself (not of a scenario)
LOOP_METRICS: Mapping[str, str] = MappingProxyType(
    {"min_damping_ratio": "smallest modal damping ratio -Re(s)/|s| of the closed loop"}
)
CONSTRAINT_METRICS = (*METRICS, *LOOP_METRICS)
GENERATORS = (
    "passive",
    "state_feedback",
    "h2",
    "h2_optimal",
    "edits",
    "thesis",
    "skyhook",
    "traction",
)


@dataclass(frozen=True)
class Bump:
    """A half-sine bump of ``height`` and ``length`` [m] crossed at ``speed`` [m/s].

    Examples
    --------
    >>> Bump("bump", 0.05, 1.0, 10.0, 3.0).label
    'bump h=0.05 m at 10 m/s'
    """

    group: str
    height: float
    length: float
    speed: float
    duration: float

    def __post_init__(self) -> None:
        from bondpbc.search.problem_checks import check_fields

        fields = [("group", "name"), ("height", "positive"), ("length", "positive")]
        check_fields(
            "bump scenario", self, [*fields, ("speed", "positive"), ("duration", "positive")]
        )

    @property
    def label(self) -> str:
        """A short human label."""
        return f"bump h={self.height:g} m at {self.speed:g} m/s"


@dataclass(frozen=True)
class Road:
    """An ISO 8608 random road of class ``road_class``, ``length`` [m], at ``speed``.

    Examples
    --------
    >>> Road("road", "C", 20.0, 200.0, 3, 1.0).label
    'ISO 8608 C, 200 m at 20 m/s, seed 3'
    """

    group: str
    road_class: str
    speed: float
    length: float
    seed: int
    tail: float

    def __post_init__(self) -> None:
        from bondpbc.search.problem_checks import check_choice, check_fields

        check_choice("iso8608 scenario", "road_class", self.road_class, tuple("ABCDEFGH"))
        fields = [("group", "name"), ("speed", "positive"), ("length", "positive")]
        check_fields("iso8608 scenario", self, [*fields, ("seed", "seed"), ("tail", "nonnegative")])

    @property
    def label(self) -> str:
        """A short human label."""
        return (
            f"ISO 8608 {self.road_class}, {self.length:g} m at {self.speed:g} m/s, seed {self.seed}"
        )

    @property
    def duration(self) -> float:
        """Simulated time: the road plus ``tail`` seconds of flat road."""
        return self.length / self.speed + self.tail


@dataclass(frozen=True)
class FrictionDraws:
    """Monte-Carlo LuGre friction draws for the traction problem (``friction_draws``).

    Examples
    --------
    >>> FrictionDraws("traction", 200, 0.3, 0).label
    '200 friction draws, +-30 %'
    """

    group: str
    draws: int
    spread: float
    seed: int

    def __post_init__(self) -> None:
        from bondpbc.search.problem_checks import check_fields

        fields = [("group", "name"), ("draws", "count"), ("spread", "fraction"), ("seed", "seed")]
        check_fields("friction_draws scenario", self, fields)

    @property
    def label(self) -> str:
        """A short human label."""
        return f"{self.draws} friction draws, +-{100 * self.spread:g} %"


Scenario = Bump | Road | FrictionDraws


@dataclass(frozen=True)
class Objective:
    """Minimise ``metric`` aggregated (``mean`` or ``max``) over scenario groups ``over``.

    Examples
    --------
    >>> Objective("wk_rms_acceleration", ("road",), "mean").label
    'wk_rms_acceleration (mean over road)'
    """

    metric: str
    over: tuple[str, ...] = ()
    aggregate: Literal["mean", "max"] = "mean"

    def __post_init__(self) -> None:
        from bondpbc.search.problem_checks import check_choice, check_over

        check_choice("objective", "metric", self.metric, (*METRICS, *TRACTION_METRICS))
        check_choice(f"objective {self.metric!r}", "aggregate", self.aggregate, ("mean", "max"))
        object.__setattr__(self, "over", check_over(f"objective {self.metric!r}", self.over))

    @property
    def label(self) -> str:
        """A short human label."""
        return f"{self.metric} ({self.aggregate} over {', '.join(self.over) or 'all'})"


@dataclass(frozen=True)
class Constraint:
    """``metric`` (worst case over ``over``) must stay ``<= limit`` (``max``) or ``>=`` (``min``).

    Examples
    --------
    >>> c = Constraint("peak_control", "max", 1.0)
    >>> c.holds(0.9), c.holds(1.2)
    (True, False)
    """

    metric: str
    bound: Literal["max", "min"]
    limit: float
    over: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        from bondpbc.search.problem_checks import check_choice, check_fields, check_over

        what = f"constraint {self.metric!r}"
        check_choice("constraint", "metric", self.metric, CONSTRAINT_METRICS)
        check_choice(what, "bound", self.bound, ("max", "min"))
        check_fields(what, self, [("limit", "finite")])
        object.__setattr__(self, "over", check_over(what, self.over))

    def holds(self, value: float) -> bool:
        """Whether ``value`` respects the limit (NaN never does)."""
        if not math.isfinite(value):
            return False
        return value <= self.limit if self.bound == "max" else value >= self.limit


@dataclass(frozen=True)
class GeneratorSpec:
    """One candidate generator: ``kind`` and its options (ranges, sample counts, optimiser).

    Examples
    --------
    >>> GeneratorSpec("skyhook", {"c_sky": [0.0, 1e4]}).option("grid", 20)
    20
    >>> GeneratorSpec("skyhook", {"gird": 20})
    Traceback (most recent call last):
    ...
    bondpbc.errors.ParameterError: generator 'skyhook': unknown option 'gird'; did you mean 'grid'?

    Every option is checked here (:mod:`bondpbc.search.generator_options`): an unknown
    key or a value the generator cannot use is refused now, not when the search runs.
    """

    kind: str
    options: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        from bondpbc.search.generator_options import option_problems

        object.__setattr__(self, "options", MappingProxyType(dict(self.options)))
        if self.kind not in GENERATORS:
            from bondpbc.search.problem_checks import check_choice

            check_choice("generator", "kind", self.kind, GENERATORS)
        bad = option_problems(self.kind, self.options)
        if bad:
            raise ParameterError(f"generator {self.kind!r}: " + "; ".join(m for _, m in bad))

    def option(self, key: str, default: Any) -> Any:
        """An option's value, or ``default``."""
        return self.options.get(key, default)


@dataclass(frozen=True)
class DesignProblem:
    """A design-search problem: plant, scenarios, objectives, constraints, generators.

    Parameters
    ----------
    name
        Label of the problem.
    plant
        A bundled model name or a model path.
    scenarios
        :class:`Bump` and :class:`Road` scenarios.
    objectives
        The first is the primary objective (the ranking key).
    constraints
        Limits every ranked design must respect.
    generators
        Candidate generators to run, in order.
    dt
        Sample step of the evaluator [s] (roads are sampled exactly when ``dt`` divides
        ``dx / speed``).
    seed
        Seed of every random choice of the search.
    parameter_set
        The thesis's quarter-car parameter set (``appendix`` / ``table51``), for the
        thesis-law baseline.
    top
        How many best designs to keep in the result.

    Examples
    --------
    >>> p = DesignProblem("t", "quarter_car", (Bump("bump", 0.05, 1.0, 2.0, 3.0),),
    ...                   (Objective("peak_body_velocity"),))
    >>> p.primary.metric, p.groups
    ('peak_body_velocity', ('bump',))
    >>> DesignProblem("t", "quarter_car", p.scenarios, (Objective("rms_control", ("road",)),))
    Traceback (most recent call last):
    ...
    bondpbc.errors.ParameterError: problem 't': objective 'rms_control' is taken over the \
scenario group(s) ['road'], but no scenario is in them (groups: ['bump']); add such a \
scenario or change its 'over'
    """

    name: str
    plant: str
    scenarios: tuple[Scenario, ...]
    objectives: tuple[Objective, ...]
    constraints: tuple[Constraint, ...] = ()
    generators: tuple[GeneratorSpec, ...] = ()
    dt: float = 0.0025
    seed: int = 0
    parameter_set: str = "appendix"
    top: int = 5
    description: str = ""
    source: str = ""

    def __post_init__(self) -> None:
        from bondpbc.search.problem_checks import check_problem

        for k in ("scenarios", "objectives", "constraints", "generators"):
            object.__setattr__(self, k, tuple(getattr(self, k)))
        if isinstance(self.plant, Path):
            object.__setattr__(self, "plant", str(self.plant))
        check_problem(self)
        known = self.groups
        for kind, items in (("objective", self.objectives), ("constraint", self.constraints)):
            for item in items:
                missing = [g for g in item.over if g not in known]
                if missing:
                    raise ParameterError(
                        f"problem '{self.name}': {kind} '{item.metric}' is taken over the "
                        f"scenario group(s) {missing}, but no scenario is in them (groups: "
                        f"{list(known)}); add such a scenario or change its 'over'"
                    )

    @property
    def primary(self) -> Objective:
        """The ranking objective."""
        return self.objectives[0]

    @property
    def groups(self) -> tuple[str, ...]:
        """Scenario group names, in order of first appearance."""
        return tuple(dict.fromkeys(s.group for s in self.scenarios))


def load_problem(source: str | Path) -> DesignProblem:
    """Read a design-problem TOML file, or a bundled problem by name.

    Parameters
    ----------
    source
        A path to a TOML file with a top-level ``[problem]`` table, or a bundled name
        (``quarter_car_comfort``, ``quarter_car_table51_comfort``, ``traction_robust``).

    Returns
    -------
    DesignProblem

    Raises
    ------
    ModelFileError
        Unreadable file, unknown keys, metrics or scenario groups, bad numbers; the
        message names the file, line and key.

    Examples
    --------
    >>> load_problem("quarter_car_comfort").constraints[0].metric
    'peak_control'
    >>> import tempfile, os
    >>> with tempfile.TemporaryDirectory() as d:
    ...     path = os.path.join(d, "p.toml")
    ...     _ = open(path, "w").write('[problem]\\nplant = "quarter_car"\\nspeed = 3\\n')
    ...     load_problem(path)
    Traceback (most recent call last):
    ...
    bondpbc.errors.ModelFileError: ...p.toml:3, key 'problem.speed': unknown key 'speed' in \
[problem]; did you mean 'seed'?
    """
    from bondpbc.search.problem_file import read_problem

    return read_problem(source)
