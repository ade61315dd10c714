"""C and NumPy export of design laws, on every bundled design spec.

Each exported law is compared, on 200 random states in the design's certificate box and,
for laws with tabulated primitives, 50 more beyond each table (where both sides
integrate), with the design's own law -- ``Design.closed_loop.law``, not the exporter's
sympy copy -- two ways:

* evaluated at 30 digits (mpmath; parameters and every constant at their exact double
  values, the primitives through the engine's own spline and quadrature): to 1e-12
  relative plus 1e-12 absolute;
* as the simulator computes it (``model_of(loop).control_values``): to 1e-12 relative plus
  1e-12 of the law's scale on the samples -- sympy's ``lambdify`` writes the law's
  constants with 15 significant digits, so the simulator's law is itself ~1e-11 off the
  exact one where terms of ~1e4 cancel (lugre_thesis); the export writes 17.

All C sources are compiled in one ``cc`` call.
"""

from __future__ import annotations

import ctypes
import functools
import importlib.util
import json
import re
import shutil
import subprocess
from dataclasses import replace
from pathlib import Path
from types import ModuleType
from typing import Any

import mpmath
import numpy as np
import pytest
import sympy as sp

from bondpbc.bondgraph.library import list_models
from bondpbc.cli import main
from bondpbc.designs import design, load_spec
from bondpbc.errors import BondPBCError, DesignError, OutputError
from bondpbc.export import export, law_of, to_c
from bondpbc.export.tables import collect_primitives, print_c, print_numpy
from bondpbc.expr import as_sympy
from bondpbc.sim.compile import model_of
from bondpbc.symbols import sym

SPECS = sorted(i.name for i in list_models() if i.kind == "design")
#: bundled designs whose laws contain tabulated primitives (checked, not assumed, below)
TABULATED = {"lugre_thesis", "lugre_no_pde", "tora_ida"}
CC = shutil.which("cc")


@functools.cache
def _design(spec: str) -> Any:
    return design(load_spec(spec))


def _reference(spec: str, X: np.ndarray) -> np.ndarray:
    """The design's own numeric law at the rows of ``X`` (N x n) -> (N x m)."""
    mdl = model_of(_design(spec).closed_loop)
    return np.asarray(mdl.control_values(X, mdl.param_vector()), dtype=float)


@functools.cache
def _law_mp(spec: str) -> Any:
    """The design's law as an mpmath function, every constant at its exact double value."""
    loop = _design(spec).closed_loop
    pv = {sym(k): sp.Float(float(v), 30) for k, v in loop.all_params.items()}
    exprs = []
    for e in loop.law.values():
        e = e.xreplace({f: sp.Float(f, 30) for f in e.atoms(sp.Float)}).xreplace(pv)
        exprs.append(e)
    return sp.lambdify(loop.plant.states, exprs, "mpmath")


def _exact(spec: str, X: np.ndarray) -> np.ndarray:
    """The design's law at 30 digits at the rows of ``X`` (N x n) -> (N x m)."""
    f = _law_mp(spec)
    with mpmath.workdps(30):
        return np.array([[float(v) for v in f(*map(mpmath.mpf, map(float, x)))] for x in X])


def _box(spec: str) -> tuple[np.ndarray, np.ndarray]:
    """Centre ``x*`` and half-widths of the certificate's sample box."""
    d = _design(spec)
    vals = {sym(k): sp.Float(v) for k, v in d.closed_loop.all_params.items()}
    c = np.array(
        [float(sp.N(as_sympy(d.x_star.get(x.name, 0)).xreplace(vals))) for x in d.plant.states]
    )
    h = np.array([d.spec.box.get(x.name, max(1.0, abs(ci))) for x, ci in zip(d.plant.states, c)])
    return c, h


def _states(spec: str, n: int = 200, seed: int = 1) -> np.ndarray:
    """``n`` random states in the box, plus 50 beyond every primitive table."""
    c, h = _box(spec)
    rng = np.random.default_rng(seed)
    X = c + h * rng.uniform(-1.0, 1.0, size=(n, len(c)))
    law = law_of(_design(spec))
    names = [x.name for x in _design(spec).plant.states]
    for p in law.primitives:
        var = [str(a) for f in law.exprs for a in _args_of(f, p.label)]
        for arg in var:
            if arg not in names:
                continue
            k = names.index(arg)
            lo, hi = p.knots[0], p.knots[-1]
            span = hi - lo
            out = c + h * rng.uniform(-1.0, 1.0, size=(50, len(c)))
            side = rng.random(50) < 0.5
            out[:, k] = np.where(
                side, hi + span * rng.uniform(0.01, 0.5, 50), lo - span * rng.uniform(0.01, 0.5, 50)
            )
            X = np.vstack([X, out])
    return X


def _args_of(expr: sp.Expr, label: str) -> list[sp.Expr]:
    return [f.args[0] for f in expr.atoms(sp.Function) if str(f.func) == label]


def _close(got: np.ndarray, spec: str, X: np.ndarray) -> None:
    """``got`` against the design's law: exact (1e-12 rel + abs) and as simulated."""
    np.testing.assert_allclose(got, _exact(spec, X), rtol=1e-12, atol=1e-12)
    ref = _reference(spec, X)
    scale = max(1.0, float(np.max(np.abs(ref))))
    np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12 * scale)


@pytest.fixture(scope="module")
def c_library(tmp_path_factory: pytest.TempPathFactory) -> ctypes.CDLL:
    """Every design's exported C law, compiled into one shared library (one cc call)."""
    if CC is None:
        pytest.skip("no C compiler (cc) on this machine")
    out = tmp_path_factory.mktemp("c_export")
    sources = []
    for spec in SPECS:
        name = law_of(_design(spec)).name
        export(_design(spec), out / spec, "c")
        sources.append(str(out / spec / f"{name}_law.c"))
    lib = out / "liblaws.so"
    cmd = [CC, "-std=c99", "-O2", "-Wall", "-Werror", "-shared", "-fPIC"]
    subprocess.run([*cmd, *sources, "-o", str(lib), "-lm"], check=True)
    return ctypes.CDLL(str(lib))


@pytest.mark.slow  # designs all bundled specs (~40 s on an idle core), shared by the file
@pytest.mark.parametrize("spec", SPECS)
def test_c_export_compiles_and_matches_the_design_law(spec: str, c_library: ctypes.CDLL) -> None:
    d = _design(spec)
    law = law_of(d)
    assert bool(law.primitives) == (spec in TABULATED)
    fn = getattr(c_library, f"{law.name}_law")
    n, m = len(law.states), len(law.inputs)
    X = _states(spec)
    got = np.empty((len(X), m))
    for i, x in enumerate(X):
        us = (ctypes.c_double * m)()
        fn((ctypes.c_double * n)(*x), us)
        got[i] = us[:]
    _close(got, spec, X)


def _load(path: Path) -> ModuleType:
    mod_spec = importlib.util.spec_from_file_location(f"exported_{path.stem}", path)
    assert mod_spec is not None and mod_spec.loader is not None
    mod = importlib.util.module_from_spec(mod_spec)
    mod_spec.loader.exec_module(mod)
    return mod


@pytest.mark.slow
@pytest.mark.parametrize("spec", SPECS)
def test_numpy_export_matches_the_design_law(spec: str, tmp_path: Path) -> None:
    (path,) = [p for p in export(_design(spec), tmp_path, "numpy") if p.suffix == ".py"]
    mod = _load(path)
    X = _states(spec, seed=2)
    _close(np.asarray(mod.law(X.T), dtype=float).T, spec, X)  # vectorised over columns
    k = len(X) - 1  # one state at a time (scalars through the primitives)
    _close(np.asarray(mod.law(X[k]), dtype=float)[None, :], spec, X[k : k + 1])


def test_tables_are_written_at_full_precision() -> None:
    """Every knot, value and slope of lugre_thesis's primitive reads back exactly."""
    law = law_of(_design("lugre_thesis"))
    header, source = to_c(law)
    (p,) = law.primitives
    table = _design("lugre_thesis").primitives[0].table
    for what, expect in (
        ("knots", table.knots),
        ("values", table.values),
        ("slopes", table.slopes),
    ):
        m = re.search(rf"{p.ident}_{what}\[(\d+)\] = \{{(.*?)\}};", source, re.S)
        assert m is not None and int(m.group(1)) == len(expect) == 801
        assert tuple(float(v) for v in m.group(2).split(",")) == expect
    assert f"cubic Hermite spline on [0, {p.knots[-1]:.6g}]" in header


@pytest.fixture(scope="module")
def c_primitives(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """Every exported tabulated primitive of the bundled designs, callable from Python:
    a probe file includes each law's C source (its static functions) and wraps them."""
    if CC is None:
        pytest.skip("no C compiler (cc) on this machine")
    out = tmp_path_factory.mktemp("c_primitives")
    lines, probes = [], {}
    for spec in sorted(TABULATED):
        law = law_of(_design(spec))
        export(_design(spec), out, "c")
        lines.append(f'#include "{law.name}_law.c"')
        for p in law.primitives:
            lines.append(f"double probe_{p.ident}(double x) {{ return {p.ident}(x); }}")
            probes[f"probe_{p.ident}"] = (spec, p.label)
    (out / "probe.c").write_text("\n".join(lines) + "\n")
    lib = out / "libprobe.so"
    cmd = [CC, "-std=c99", "-O2", "-ffp-contract=off", "-Wall", "-Werror", "-shared", "-fPIC"]
    subprocess.run([*cmd, str(out / "probe.c"), "-o", str(lib), "-lm"], check=True, cwd=out)
    so = ctypes.CDLL(str(lib))
    fns = {}
    for name, key in probes.items():
        fn = getattr(so, name)
        fn.restype, fn.argtypes = ctypes.c_double, [ctypes.c_double]
        fns[name] = (key, fn)
    return fns


def _engine_primitive(spec: str, label: str) -> Any:
    """The engine's own numeric G (the implemented function's numpy implementation)."""
    prim = next(p for p in _design(spec).primitives if str(p.function.func) == label)
    return prim.function.func._imp_, prim.table


def test_c_primitives_repeat_the_engine_spline_exactly(c_primitives: dict[str, Any]) -> None:
    """Inside its table the C piece repeats scipy's arithmetic (same coefficients, same
    summation order): equal to the last bit; outside, both integrate (1e-13 relative)."""
    # lugre_thesis, lugre_no_pde: G_p_r_0; tora_ida: G_q2_0 and G_q2_1 (G_q2_2 is in Vd only)
    assert len(c_primitives) == 4
    rng = np.random.default_rng(4)
    for (spec, label), fn in c_primitives.values():
        G, table = _engine_primitive(spec, label)
        lo, hi = table.knots[0], table.knots[-1]
        inside = np.concatenate([rng.uniform(lo, hi, 300), table.knots])
        c = np.array([fn(float(v)) for v in inside])
        assert np.array_equal(c, np.asarray(G(inside), dtype=float)), (spec, label)
        span = hi - lo
        outside = np.concatenate(
            [lo - span * rng.uniform(0.01, 1.0, 20), hi + span * rng.uniform(0.01, 1.0, 20)]
        )
        c = np.array([fn(float(v)) for v in outside])
        ref = np.array([G(float(v)) for v in outside])
        np.testing.assert_allclose(c, ref, rtol=1e-13, atol=1e-13 * np.max(np.abs(ref)))


def test_numpy_primitives_repeat_the_engine_spline_exactly(tmp_path: Path) -> None:
    for spec in sorted(TABULATED):
        law = law_of(_design(spec))
        (path,) = export(_design(spec), tmp_path / spec, "numpy")
        mod = _load(path)
        for p in law.primitives:
            G, table = _engine_primitive(spec, p.label)
            lo, hi = table.knots[0], table.knots[-1]
            x = np.concatenate([np.linspace(lo, hi, 997), table.knots, [lo - 0.3, hi + 0.7]])
            assert np.array_equal(getattr(mod, p.ident)(x), G(x)), (spec, p.label)
            assert getattr(mod, p.ident)(hi + 0.7) == G(hi + 0.7)


def test_a_function_without_a_table_is_refused_by_name() -> None:
    d = _design("lugre_thesis")
    with pytest.raises(DesignError, match=r"uses G_p_r_0, a function with no closed form"):
        law_of(replace(d, primitives=()))
    x = sym("x")
    with pytest.raises(DesignError, match=r"uses mystery, a function with no closed form"):
        collect_primitives([sp.Function("mystery")(x) + 1], [], "law")


def test_what_code_cannot_express_is_refused_by_name() -> None:
    x = sym("x")
    for printer in (print_c, print_numpy):
        with pytest.raises(DesignError, match=r"the law for u cannot be written as code.*Integral"):
            printer(sp.Integral(sp.exp(-(x**2)), (x, 0, 1)) + x, (), "the law for u")


def test_gain_matrix_of_a_linear_law(tmp_path: Path) -> None:
    """quarter_car_thesis: Vc = alpha Kp xi + alpha kt q_t, xi = p_s + p_us - alpha b q_s + q_t."""
    paths = export("quarter_car_thesis", tmp_path, "c")
    doc = json.loads(next(p for p in paths if p.name.endswith("gains.json")).read_text())
    p = _design("quarter_car_thesis").closed_loop.all_params
    a, kp = p["alpha"], p["Kp"]
    expect = [a * kp, a * kp, -a * kp * a * p["b"], a * kp + a * p["kt"]]
    np.testing.assert_allclose(doc["K"][0], expect, rtol=1e-14)
    assert doc["u0"] == [0.0] and doc["states"] == ["p_s", "p_us", "q_s", "q_t"]


def test_no_gain_matrix_for_a_law_with_primitives(tmp_path: Path) -> None:
    names = sorted(p.name for p in export(_design("tora_ida"), tmp_path, "numpy"))
    assert names == ["tora_ida_law.py"] and law_of(_design("tora_ida")).gains is None


def test_cli_export(tmp_path: Path) -> None:
    assert main(["export", "coupled_masses_thesis", "--lang", "numpy", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "coupled_masses_thesis_law.py").is_file()
    assert (
        main(["export", "coupled_masses_thesis", "--lang", "fortran", "--out", str(tmp_path)]) == 2
    )


def test_every_bundled_design_designs() -> None:
    """The export tests above cover every design spec: none is skipped for want of a design."""
    failed = []
    for spec in SPECS:
        try:
            _design(spec)
        except BondPBCError as exc:
            failed.append(f"{spec}: {exc}")
    assert not failed and len(SPECS) >= 19


def test_a_primitive_of_a_primitive_is_exported_after_it(tmp_path: Path) -> None:
    """As the TORA's int F^l f_j / c_s: G2(x) = int_0^x G1(s) cos(s) ds with G1 tabulated;
    G1 is emitted first and G2's integrand (inside and beyond its table) calls it."""
    from bondpbc.designs.invariants import build_primitive

    x, s1, s2 = sym("x"), sym("s1"), sym("s2")
    g1 = build_primitive(sp.exp(-(s1**2)), s1, x, {}, -1.0, 1.0, "G_inner", knots=101)
    inner = g1.function.func
    g2 = build_primitive(inner(s2) * sp.cos(s2), s2, x, {}, -1.0, 1.0, "G_outer", knots=101)
    prims = collect_primitives([g2.function + x], [g2, g1], "nest")
    assert [p.label for p in prims] == ["G_inner", "G_outer"]
    pts = np.array([-1.7, -1.0, -0.3, 0.0, 0.4, 0.99, 1.0, 1.3, 2.5])
    ref = np.array([float(g2.function.func._imp_(v)) for v in pts])
    from bondpbc.export.tables import c_functions, numpy_functions

    src = tmp_path / "nest.py"
    src.write_text("import numpy\n\n\n" + numpy_functions(prims) + "\n", encoding="utf-8")
    mod = _load(src)
    np.testing.assert_allclose(mod.nest_G1(pts), ref, rtol=1e-14, atol=1e-16)
    if CC is None:
        pytest.skip("no C compiler (cc) on this machine")
    c = tmp_path / "nest.c"
    c.write_text(
        "#include <math.h>\n"
        + c_functions(prims)
        + "\ndouble probe(double x) { return nest_G1(x); }\n",
        encoding="utf-8",
    )
    lib = tmp_path / "libnest.so"
    subprocess.run(
        [
            CC,
            "-std=c99",
            "-O2",
            "-Wall",
            "-Werror",
            "-shared",
            "-fPIC",
            str(c),
            "-o",
            str(lib),
            "-lm",
        ],
        check=True,
    )
    fn = ctypes.CDLL(str(lib)).probe
    fn.restype, fn.argtypes = ctypes.c_double, [ctypes.c_double]
    got = np.array([fn(float(v)) for v in pts])
    np.testing.assert_allclose(got, ref, rtol=1e-14, atol=1e-16)


def test_laws_with_min_max_and_special_functions(tmp_path: Path) -> None:
    """Functions no bundled law has but a law can (max/min of the expression parser, erf
    of a closed-form primitive, a Piecewise of an integration): both exports import what
    they use and agree with the law at 30 digits (mpmath)."""
    from bondpbc.export import ExportedLaw, to_numpy

    a, b = sym("a"), sym("b")
    exprs = (
        sp.Max(a, 0.3 * b) - sp.Min(a, -b, 0.1),
        sp.erf(a) * sp.atan2(b, 1 + a**2) + sp.Piecewise((a * b, a > 0), (sp.tanh(b), True)),
    )
    law = ExportedLaw("special", ("a", "b"), ("u", "v"), exprs, None, None)
    X = np.random.default_rng(5).uniform(-2.0, 2.0, size=(200, 2))
    f = sp.lambdify(
        (a, b),
        [e.xreplace({c: sp.Float(c, 30) for c in e.atoms(sp.Float)}) for e in exprs],
        "mpmath",
    )
    with mpmath.workdps(30):
        ref = np.array([[float(v) for v in f(*map(mpmath.mpf, x))] for x in X])
    path = tmp_path / "special_law.py"
    path.write_text(to_numpy(law), encoding="utf-8")
    np.testing.assert_allclose(_load(path).law(X.T).T, ref, rtol=1e-13, atol=1e-14)
    if CC is None:
        pytest.skip("no C compiler (cc) on this machine")
    h, c = to_c(law)
    (tmp_path / "special_law.h").write_text(h, encoding="utf-8")
    (tmp_path / "special_law.c").write_text(c, encoding="utf-8")
    lib = tmp_path / "libspecial.so"
    cmd = [CC, "-std=c99", "-O2", "-Wall", "-Werror", "-shared", "-fPIC"]
    subprocess.run([*cmd, str(tmp_path / "special_law.c"), "-o", str(lib), "-lm"], check=True)
    fn = ctypes.CDLL(str(lib)).special_law
    got = np.empty_like(ref)
    for i, x in enumerate(X):
        us = (ctypes.c_double * 2)()
        fn((ctypes.c_double * 2)(*x), us)
        got[i] = us[:]
    np.testing.assert_allclose(got, ref, rtol=1e-13, atol=1e-14)


def test_an_out_folder_that_cannot_be_made_is_an_output_error(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(OutputError, match=r"cannot create the folder .*choose another --out"):
        export("coupled_masses_thesis", blocker / "sub", "c")  # a file where a folder must be
    assert blocker.read_text() == "x"
