"""No code from strings (issue 12, section 2): every public entry point that takes text
parses it with :func:`bondpbc.expr.parse` or refuses it with a typed error.

Each payload would create a canary file if Python evaluated it (``sympify`` does); each
test checks the error is a :class:`~bondpbc.errors.BondPBCError` and that no canary
appeared.  A sweep over every public callable of the package puts the payload in each
parameter in turn and checks that nothing ran, whatever the outcome.
"""

from __future__ import annotations

import importlib
import inspect
import itertools
import os
import pkgutil
import signal
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
import sympy as sp

import bondpbc
from bondpbc.errors import BondPBCError
from bondpbc.symbols import sym

CANARY = Path("/tmp") / f"PWNED_g1_{os.getpid()}"
PAYLOAD = f"__import__('os').system('touch {CANARY}') or x**2"
# the same without a dunder (sympify evaluates it through its namespace)
PAYLOAD2 = f"exec(\"import os; os.system('touch {CANARY}')\") or x"
PAYLOADS = [PAYLOAD, PAYLOAD2]
# the payload alone, as a matrix entry, as a mapping value (laws, inputs, params)
NESTED: list[Any] = [PAYLOAD, [[PAYLOAD]], {"F": PAYLOAD, "x": PAYLOAD}]


@pytest.fixture(autouse=True)
def _canary() -> Iterator[None]:
    CANARY.unlink(missing_ok=True)
    yield
    assert not CANARY.exists(), "a payload ran: code was executed from a string"


def _plant() -> Any:
    return bondpbc.to_ph(bondpbc.load_model("mass_spring"))


def _refused(call: Callable[[], Any]) -> BondPBCError:
    with pytest.raises(BondPBCError) as info:
        call()
    assert not CANARY.exists()
    return info.value


def _x() -> sp.Symbol:
    return sym("x")


def _ph(**over: Any) -> Any:
    from bondpbc.ph.system import PHSystem

    args: dict[str, Any] = {
        "states": (_x(),),
        "H": "x^2/2",
        "J": [[0]],
        "R": [[0]],
        "g": [[1]],
        "inputs": (sym("u"),),
    }
    args.update(over)
    return PHSystem(**args)


@pytest.mark.parametrize("payload", PAYLOADS)
@pytest.mark.parametrize("key", ["H", "J", "R", "g"])
def test_phsystem_entries(key: str, payload: str) -> None:
    value = payload if key == "H" else [[payload]]
    err = _refused(lambda: _ph(**{key: value}))
    assert key in str(err)


def test_phsystem_text_is_parsed_not_evaluated() -> None:
    s = _ph(H="k*x^2/2", R=[["c"]], params={"k": 3.0, "c": 0.5})
    x, k, c, u = _x(), sym("k"), sym("c"), sym("u")
    assert sp.simplify(s.rhs()[0] - (-c * k * x + u)) == 0
    # a whole-matrix string is refused, not handed to sympy
    _refused(lambda: _ph(J="Matrix([[0]])"))


@pytest.mark.parametrize("payload", PAYLOADS)
def test_phsystem_numeric_and_with_params(payload: str) -> None:
    plant = _plant()
    _refused(lambda: plant.numeric(payload))
    _refused(lambda: plant.with_params(m=payload))  # type: ignore[arg-type]


@pytest.mark.parametrize("payload", PAYLOADS)
def test_closed_loop_law_and_params(payload: str) -> None:
    from bondpbc.ph.closed_loop import ClosedLoop

    plant = _plant()
    err = _refused(lambda: ClosedLoop(plant, {"F": payload}, {}))
    assert "law for 'F'" in str(err)
    _refused(lambda: ClosedLoop(plant, {"F": "-kd*p"}, {"kd": payload}))  # type: ignore[dict-item]
    # the safe path works: text is parsed with the plant's and the law's names
    loop = ClosedLoop(plant, {"F": "-kd*p"}, {"kd": 2.0})
    assert sp.simplify(loop.law["F"] + 2 * sym("kd") * sym("p") / 2 * 1) == 0


@pytest.mark.parametrize("payload", PAYLOADS)
def test_design_methods_and_spec(payload: str) -> None:
    from bondpbc.designs import design
    from bondpbc.designs.methods import IDA, ExpressionEnergy, Quadratic
    from bondpbc.designs.spec import DesignSpec

    plant = _plant()
    good = [["0", "-1"], ["1", "0"]]
    specs = [
        DesignSpec(plant, {"q": 0.1}, IDA(Jd=[[payload, "-1"], ["1", "0"]], Rd=good)),
        DesignSpec(plant, {"q": 0.1}, IDA(Jd=good, Rd=[["0", payload], ["0", "0"]])),
        DesignSpec(plant, {"q": 0.1}, energy=Quadratic(Kp=payload)),
        DesignSpec(plant, {"q": 0.1}, energy=ExpressionEnergy(payload)),
        DesignSpec(plant, {"q": payload}),
        DesignSpec(plant, {"q": 0.1}, invariants=[payload]),
        DesignSpec(plant, {"q": 0.1}, law={"F": payload}),
    ]
    for spec in specs:
        _refused(lambda spec=spec: design(spec))
    _refused(lambda: DesignSpec(plant, params={"Kp": payload}))  # type: ignore[dict-item]
    _refused(lambda: DesignSpec(plant, box={"q": payload}))  # type: ignore[dict-item]


@pytest.mark.parametrize("payload", PAYLOADS)
def test_control_by_interconnection(payload: str) -> None:
    from bondpbc.designs import design
    from bondpbc.designs.methods import ControlByInterconnection
    from bondpbc.designs.spec import DesignSpec

    plant = _plant()
    xc = sym("xc")
    ctrl = _ph(states=(xc,), H="xc^2/2", inputs=(sym("uc"),))
    spec = DesignSpec(plant, {"q": 0.1}, ControlByInterconnection(ctrl, (payload,)))
    _refused(lambda: design(spec))


@pytest.mark.parametrize("payload", PAYLOADS)
def test_simulate_arguments(payload: str) -> None:
    from bondpbc.sim import simulate
    from bondpbc.sim.inputs import ExpressionSignal, as_signal

    plant = _plant()
    _refused(lambda: simulate(plant, (0.0, 1.0), inputs={"F": payload}))
    # numeric arguments given text: refused without running it (their error types are
    # issue 12 section 4's: typed errors for simulate's arguments)
    for kwargs in (
        {"x0": {"p": payload}, "inputs": {"F": 0.0}},
        {"x0": payload, "inputs": {"F": 0.0}},
        {"inputs": {"F": 0.0}, "params": {"m": payload}},
    ):
        with pytest.raises(Exception):  # noqa: B017
            simulate(plant, (0.0, 1.0), **kwargs)  # type: ignore[arg-type]
        assert not CANARY.exists()
    _refused(lambda: ExpressionSignal(payload))
    _refused(lambda: as_signal("F", payload))


@pytest.mark.parametrize("payload", PAYLOADS)
def test_text_loaders_and_parser(payload: str, tmp_path: Path) -> None:
    from bondpbc.bondgraph import loads_model
    from bondpbc.designs.spec import load_spec
    from bondpbc.expr import evaluate_params, parse

    _refused(lambda: parse(payload, {"x": _x()}))
    _refused(lambda: evaluate_params({"a": payload}))
    quoted = payload.replace('"', '\\"')
    model = f'states = ["x"]\nH = "{quoted}"\nJ = [["0"]]\n[model]\nname = "m"\nkind = "ph"\n'
    _refused(lambda: loads_model(model))
    spec = tmp_path / "s.toml"
    spec.write_text(f'[design]\nplant = "mass_spring"\n[design.target]\nq = "{quoted}"\n')
    _refused(lambda: bondpbc.design(load_spec(spec)))


# ------------------------------------------------------------------------- the sweep
# modules whose public functions run whole reports, write files or read argv
_SKIP_MODULES = ("bondpbc.report", "bondpbc.cli", "bondpbc.__main__")


def _public_callables() -> list[tuple[str, Callable[..., Any]]]:
    out = []
    for info in pkgutil.walk_packages(bondpbc.__path__, "bondpbc."):
        if info.name.startswith(_SKIP_MODULES):
            continue
        mod = importlib.import_module(info.name)
        for name, obj in sorted(vars(mod).items()):
            if name.startswith("_") or getattr(obj, "__module__", "") != info.name:
                continue
            if inspect.isfunction(obj) or (
                inspect.isclass(obj) and not issubclass(obj, BaseException)
            ):
                out.append((f"{info.name}.{name}", obj))
    return out


def _fill(name: str, plant: Any) -> Any:
    """A plausible value for a parameter, by its name (the sweep's other arguments)."""
    if name in ("system", "plant", "ph", "model", "loop"):
        return plant
    if name in ("states", "wrt"):
        return plant.states
    if name in ("params", "values", "definitions"):
        return {}
    if name in ("symbols", "names"):
        return {"x": _x()}
    return 1.0


class _Slow(Exception):
    pass


def _alarm(signum: int, frame: Any) -> None:
    raise _Slow


def _sweep(payloads: list[Any], limit: float) -> tuple[int, list[str]]:
    """Call every public callable with each payload in each parameter in turn."""
    plant = _plant()
    callables = _public_callables()
    assert len(callables) > 100  # the package's public surface, enumerated
    old = signal.signal(signal.SIGPROF, _alarm)  # CPU time; SIGALRM is the design budget's
    calls = 0
    ran: list[str] = []
    try:
        for qualname, obj in callables:
            try:
                params = list(inspect.signature(obj).parameters.values())
            except (TypeError, ValueError):
                continue
            params = [p for p in params if p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)]
            for (i, target), payload in itertools.product(enumerate(params), payloads):
                kwargs = {
                    p.name: payload if j == i else _fill(p.name, plant)
                    for j, p in enumerate(params)
                    if j == i or p.default is inspect.Parameter.empty
                }
                signal.setitimer(signal.ITIMER_PROF, limit)
                try:
                    obj(**kwargs)
                except _Slow:
                    pass
                except Exception:  # only whether the payload ran matters
                    pass
                finally:
                    signal.setitimer(signal.ITIMER_PROF, 0)
                calls += 1
                if CANARY.exists():
                    ran.append(f"{qualname}({target.name}={payload!r})")
                    CANARY.unlink()
    finally:
        signal.signal(signal.SIGPROF, old)
    return calls, ran


def test_sweep_every_public_callable_with_the_payload_in_each_parameter(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)  # a callable taking a path creates it: not in the checkout
    calls, ran = _sweep([PAYLOAD], limit=0.5)
    assert calls > 300
    assert ran == [], ran


@pytest.mark.slow
def test_sweep_with_the_payload_nested_in_matrices_and_mappings(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)  # a callable taking a path creates it: not in the checkout
    calls, ran = _sweep(NESTED[1:], limit=1.0)
    assert calls > 600
    assert ran == [], ran


def test_text_inside_sets_dict_keys_and_numpy_arrays_is_refused() -> None:
    """sympy converts a set, a dict key and a NumPy array element by element, so text
    inside them would be parsed (an object array with a payload ran it); as_sympy
    refuses them as it refuses text at the top or in lists, and keeps numbers."""
    import numpy as np

    from bondpbc.errors import ExpressionError
    from bondpbc.expr import as_sympy

    payload = "__import__('os').getcwd()"
    for v in (
        {payload},
        frozenset({"y"}),
        {payload: 1},
        np.array([payload], dtype=object),
        np.array(["1 + x"]),
        [np.array([[1.0, 2.0]]), (np.array([payload], dtype=object),)],
    ):
        with pytest.raises(ExpressionError, match="is text"):
            as_sympy(v)
    assert list(as_sympy(np.array([1.0, 2.0]))) == [1.0, 2.0]
    assert as_sympy({1: 2}) == {sp.Integer(1): sp.Integer(2)}


def test_string_like_and_unconvertible_objects_are_typed_errors() -> None:
    """A UserString is text in all but type (refused as text); an object sympy cannot
    convert was a bare SympifyError; both are ExpressionErrors now."""
    from collections import UserString

    from bondpbc.errors import ExpressionError
    from bondpbc.expr import as_sympy

    with pytest.raises(ExpressionError, match="is text"):
        as_sympy([UserString("__import__('os').getcwd()")])
    with pytest.raises(ExpressionError, match="is a object, not a number"):
        as_sympy(object())
