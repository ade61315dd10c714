"""Tests of the safe expression parser ``bondpbc.expr``."""

from __future__ import annotations

import math
from dataclasses import dataclass

import pytest
import sympy as sp
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bondpbc.errors import ExpressionError, ParameterError
from bondpbc.expr import ALLOWED_FUNCTIONS, evaluate_params, free_names, parse
from bondpbc.symbols import sym

x, y, z = sym("x"), sym("y"), sym("z")
S = {"x": x, "y": y, "z": z}


def P(text: str) -> sp.Expr:
    return parse(text, S)


# --- numbers ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "value"),
    [
        ("0", sp.Integer(0)),
        ("007", sp.Integer(7)),
        ("0.3", sp.Rational(3, 10)),
        ("1.26e4", sp.Integer(12600)),
        ("5E-3", sp.Rational(1, 200)),
        (".5", sp.Rational(1, 2)),
        ("1.", sp.Integer(1)),
        ("1e+2", sp.Integer(100)),
        ("2.5e-1", sp.Rational(1, 4)),
        ("6.674e-11", sp.Rational(6674, 10**14)),
        ("1e-300", sp.Rational(1, 10**300)),
    ],
)
def test_decimal_literals_are_exact_rationals(text: str, value: sp.Expr) -> None:
    result = P(text)
    assert result == value
    assert isinstance(result, sp.Rational)


def test_decimal_identities_stay_exact() -> None:
    assert P("0.1 + 0.2 - 0.3") == 0
    assert P("0.3*2*sqrt(x)") == sp.Rational(3, 5) * sp.sqrt(x)


# --- precedence and associativity --------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("-x^2", -(x**2)),
        ("-x**2", -(x**2)),
        ("(-x)^2", x**2),
        ("x^-2", x ** (-2)),
        ("x^-y^2", x ** (-(y**2))),
        ("2^3^2", sp.Integer(512)),
        ("2**3**2", sp.Integer(512)),
        ("(2^3)^2", sp.Integer(64)),
        ("x^y^z", x ** (y**z)),
        ("2^-x*3", 3 * 2 ** (-x)),
        ("x - y - z", x - y - z),
        ("x - (y - z)", x - y + z),
        ("x / y / z", x / (y * z)),
        ("x / (y / z)", x * z / y),
        ("x + y*z", x + y * z),
        ("(x + y)*z", (x + y) * z),
        ("x*-y", -x * y),
        ("x - -y", x + y),
        ("--x", x),
        ("+x", x),
        ("-+-x", x),
        ("x/2*y", x * y / 2),
        ("1 - x^2/2 + x^4/24", 1 - x**2 / 2 + x**4 / 24),
        ("-2^2", sp.Integer(-4)),
        ("e^x", sp.exp(x)),
        ("2*pi", 2 * sp.pi),
        ("  x\t+\n y ", x + y),
    ],
)
def test_precedence_and_associativity(text: str, expected: sp.Expr) -> None:
    assert P(text) == expected


def test_symbols_are_the_given_objects() -> None:
    k = sp.Symbol("k", positive=True)
    assert parse("k", {"k": k}) is k


def test_declared_pi_and_e_win_over_the_constants() -> None:
    pi_sym, e_sym = sym("pi"), sym("e")
    assert parse("pi + e", {"pi": pi_sym, "e": e_sym}) == pi_sym + e_sym
    assert parse("pi + e", {}) == sp.pi + sp.E


# --- functions ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("abs(x)", sp.Abs(x)),
        ("sign(x)", sp.sign(x)),
        ("sqrt(x)", sp.sqrt(x)),
        ("exp(x)", sp.exp(x)),
        ("log(x)", sp.log(x)),
        ("sin(x)", sp.sin(x)),
        ("cos(x)", sp.cos(x)),
        ("tan(x)", sp.tan(x)),
        ("tanh(x)", sp.tanh(x)),
        ("atan(x)", sp.atan(x)),
        ("atan2(y, x)", sp.atan2(y, x)),
        ("min(x, y)", sp.Min(x, y)),
        ("min(x, y, z, 1)", sp.Min(x, y, z, 1)),
        ("max(x, y)", sp.Max(x, y)),
        ("max(x, 2*y, -z)", sp.Max(x, 2 * y, -z)),
        ("sqrt(4)", sp.Integer(2)),
        ("sin(pi/6)", sp.Rational(1, 2)),
        ("abs(-3)", sp.Integer(3)),
        ("exp(log(x))", x),
        ("sqrt(x^2)", sp.Abs(x)),  # x is real
        ("-sin(x)^2", -(sp.sin(x) ** 2)),
    ],
)
def test_every_function(text: str, expected: sp.Expr) -> None:
    assert P(text) == expected


def test_allowed_functions_are_the_documented_set() -> None:
    assert set(ALLOWED_FUNCTIONS) == {
        "abs",
        "sign",
        "sqrt",
        "exp",
        "log",
        "sin",
        "cos",
        "tan",
        "tanh",
        "atan",
        "atan2",
        "min",
        "max",
        "integral",
        "divdiff",
    }


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("sqrt(x, y)", "sqrt() takes 1 argument, got 2"),
        ("sin()", "sin() takes 1 argument, got 0"),
        ("atan2(x)", "atan2() takes 2 arguments, got 1"),
        ("atan2(x, y, z)", "atan2() takes 2 arguments, got 3"),
        ("min(x)", "min() takes 2 or more arguments, got 1"),
        ("max()", "max() takes 2 or more arguments, got 0"),
    ],
)
def test_wrong_argument_count_names_function_and_count(text: str, fragment: str) -> None:
    with pytest.raises(ExpressionError, match=fragment.replace("(", r"\(").replace(")", r"\)")):
        P(text)


# --- refusals, each with its column -----------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "column", "fragment"),
    [
        # the injection attempts of the issue
        ("__import__('os').system('x')", 1, "dunder"),
        ("().__class__", 3, "attribute access"),
        ("lambda: 0", 1, "keyword"),
        ("a.b", 2, "attribute access"),
        # attribute access, subscripts, strings, keywords, dunders
        ("x.real", 2, "attribute access"),
        ("x .real", 3, "attribute access"),
        ("sin(x).y", 7, "attribute access"),
        ("x[0]", 2, "subscripts"),
        ("'x'", 1, "strings"),
        ('x + "y"', 5, "strings"),
        ("x if y else z", 3, "keyword"),
        ("not x", 1, "keyword"),
        ("x and y", 3, "keyword"),
        ("x + __class__", 5, "dunder"),
        ("{x}", 1, "braces"),
        # names and functions
        ("x + kk", 5, "unknown name 'kk'"),
        ("foo(x)", 1, "unknown function 'foo'"),
        ("x(2)", 1, "'x' is not a function"),
        ("pi(2)", 1, "'pi' is not a function"),
        ("2 + sin", 5, "'sin' is a function"),
        # structure
        ("", 1, "empty expression"),
        ("   ", 1, "empty expression"),
        ("()", 2, "empty parentheses"),
        ("(x + y", 1, "never closed"),
        ("sin(x", 4, "never closed"),
        ("x + y)", 6, "unmatched ')'"),
        ("x y", 3, "implicit multiplication"),
        ("2x", 2, "write '2*x'"),
        ("2(x)", 2, "write '2*('"),
        ("(x)(y)", 4, "implicit multiplication"),
        ("x 2", 3, "write 'x*2'"),
        ("x +", 4, "value was expected"),
        ("* x", 1, "expected a value"),
        ("x ^^ 2", 4, "expected a value"),
        ("x, y", 2, "',' is only allowed between function arguments"),
        ("(x, y)", 3, "',' is only allowed between function arguments"),
        # operators outside the language
        ("x == y", 3, "comparisons ('==')"),
        ("x != y", 3, "comparisons"),
        ("x < y", 3, "comparisons"),
        ("x = 1", 3, "assignment"),
        ("x; y", 2, "only one expression"),
        ("x @ y", 3, "'@'"),
        ("x % 2", 3, "modulo"),
        ("x!", 2, "'!'"),
        ("x & y", 3, "bitwise"),
        ("x # note", 3, "comments"),
        ("x $ y", 3, "unexpected character '$'"),
        ("x\x00", 2, "control character"),
        # non-ASCII, with hints
        ("2*π", 3, "write 'pi'"),
        ("x − y", 3, "non-ASCII"),
        ("xé", 2, "non-ASCII"),
        ("x²", 2, "write '^2'"),
        # numbers
        ("1.2.3", 4, "malformed number"),
        ("1..2", 3, "malformed number"),
        ("1e", 2, "exponent needs digits"),
        ("2e+x", 2, "exponent needs digits"),
        ("1e99999", 1, "out of range"),
        ("9" * 1001, 1, "more than 1000 digits"),
        # sizes and undefined values
        ("10^10^10", 3, "number too large"),
        ("2^100000", 2, "number too large"),
        ("(2^9000 + 1)^(1/2)", 13, "exact root"),
        ("2^9000*2^9000", 7, "number too large"),
        ("sqrt(2^600 + 1)", 1, "exact root"),
        # found by bench/fuzz_expr.py: sympy hangs or builds huge integers on these
        ("(4.4e-2)^(2.0e-6)", 9, "denominator above 100"),
        ("x/-6.9e10^5.5e-7", 10, "denominator above 100"),
        ("2^0.1234", 2, "denominator above 100"),
        ("min(pi - sqrt(-72.55), 1)", 1, "min() cannot be formed"),
        ("max(log(-5.2e9), x)", 1, "max() cannot be formed"),
        ("sign(tan(exp(exp(12))))", 6, "is too large"),
        ("sin(exp(91000))", 1, "is too large"),
        ("x^tanh(13^9.2e10^14^614.2)", 10, "is too large"),  # was an OverflowError
        ("x + sin(pi^9000)", 5, "is too large"),
        ("min(1, tanh(y^709.21^8), z)", 14, "exponent"),  # hung in a polynomial gcd
        ("x^10001", 2, "exponent"),
        ("x^0.0001", 2, "exponent"),
        ("(x^999)^999", 8, "exponent"),
        ("atan(tan(sqrt(18) + 10^abs(784.80)))", 1, "cannot be formed"),  # sympy bug
        ("1/0", 2, "undefined value"),
        ("x/(y - y)", 2, "undefined value"),
        ("0^-1", 2, "undefined value"),
        ("log(0)", 1, "undefined value"),
        ("atan2(0, 0)", 1, "undefined value"),
    ],
)
def test_refused_with_column(text: str, column: int, fragment: str) -> None:
    with pytest.raises(ExpressionError) as info:
        parse(text, S | {"a": sym("a"), "b": sym("b")})
    err = info.value
    assert fragment in err.message
    assert err.column == column
    assert err.text == text


def test_unknown_name_suggests_close_match_and_says_what_to_do() -> None:
    with pytest.raises(ExpressionError) as info:
        parse("kk*x", {"k": sym("k"), "x": x})
    assert "did you mean 'k'" in info.value.message
    assert "declare it as a parameter or state" in info.value.message.lower()


def test_unknown_function_lists_allowed_ones() -> None:
    with pytest.raises(ExpressionError) as info:
        P("sinh(x)")
    assert "did you mean" in info.value.message
    assert all(name in info.value.message for name in ALLOWED_FUNCTIONS)


def test_non_string_input_is_refused() -> None:
    with pytest.raises(ExpressionError, match="must be a string"):
        parse(3, S)  # type: ignore[arg-type]


def test_injection_does_nothing() -> None:
    """No name from the text reaches Python: builtins stay unreachable."""
    for text in ["__import__('os')", "eval('1')", "exec", "open('f')", "globals()"]:
        with pytest.raises(ExpressionError):
            P(text)


# --- resource limits ------------------------------------------------------------------------


@pytest.mark.parametrize(
    "text",
    [
        "(" * 10_000 + "x" + ")" * 10_000,
        "(" * 10_000,
        "-" * 10_000 + "x",
        "x^" * 10_000 + "x",
        "sin(" * 10_000 + "x" + ")" * 10_000,
    ],
)
def test_deep_nesting_is_an_expression_error_not_recursion(text: str) -> None:
    with pytest.raises(ExpressionError, match="nested too deeply") as info:
        P(text)
    assert info.value.column is not None


def test_max_depth_is_respected() -> None:
    assert P("(" * 150 + "x" + ")" * 150) == x
    with pytest.raises(ExpressionError, match="more than 10 levels"):
        parse("(" * 20 + "x" + ")" * 20, S, max_depth=10)


def test_huge_max_depth_still_never_raises_recursion_error() -> None:
    with pytest.raises(ExpressionError, match="nested too deeply"):
        parse("(" * 20_000 + "x" + ")" * 20_000, S, max_depth=10**6)


def test_max_length() -> None:
    text = "x+" * 60_000 + "x"
    with pytest.raises(ExpressionError, match="longer than 100000") as info:
        P(text)
    assert info.value.column == 100_001
    assert parse("x+" * 50 + "x", S, max_length=101) == 51 * x
    with pytest.raises(ExpressionError):
        parse("x+" * 50 + "x", S, max_length=100)


def test_modest_fractional_powers_stay_exact() -> None:
    assert P("16^0.25") == 2
    assert P("x^0.125") == x ** sp.Rational(1, 8)
    assert P("(2*x)^(1/3)") == sp.Pow(2 * x, sp.Rational(1, 3))
    assert P("pi^0.123") == sp.pi ** sp.Rational(123, 1000)


def test_long_flat_sum_is_fine() -> None:
    assert P("+".join(["x"] * 20_000)) == 20_000 * x


# --- free_names ---------------------------------------------------------------------------


def test_free_names() -> None:
    assert free_names(P("x*sin(y) + pi + e")) == {"x", "y"}
    assert free_names(P("2")) == set()


# --- evaluate_params --------------------------------------------------------------------------

THESIS = {  # appendix A.1, deliberately out of dependency order
    "b": "0.3*2*sqrt(k*m)",
    "kt": "5*k",
    "k": "3*M*(2*pi)^2",
    "m": "M/8",
    "M": 320,
}


def test_thesis_appendix_parameters() -> None:
    p = evaluate_params(THESIS)
    assert list(p) == list(THESIS)
    assert all(type(v) is float for v in p.values())
    assert p["M"] == 320.0
    assert p["m"] == 40.0
    k = 3 * 320 * (2 * math.pi) ** 2
    assert p["k"] == pytest.approx(k, rel=1e-15)
    assert p["k"] == pytest.approx(37899.2809, abs=1e-4)
    assert p["kt"] == pytest.approx(5 * k, rel=1e-15)
    assert p["b"] == pytest.approx(0.3 * 2 * math.sqrt(k * 40), rel=1e-15)
    assert p["b"] == pytest.approx(738.7487, abs=1e-4)


def test_numbers_pass_through_and_floats_work_in_expressions() -> None:
    assert evaluate_params({"a": 1.5, "b": "a*2", "c": 3}) == {"a": 1.5, "b": 3.0, "c": 3.0}
    assert evaluate_params({}) == {}


def test_long_chain_resolves_without_recursion() -> None:
    defs: dict[str, float | int | str] = {f"p{i}": f"p{i + 1} + 1" for i in range(1000)}
    defs["p1000"] = 0
    assert evaluate_params(defs)["p0"] == 1000.0


@pytest.mark.parametrize(
    ("defs", "cycle"),
    [
        ({"a": "a + 1"}, "a -> a"),
        ({"a": "b", "b": "a"}, "a -> b -> a"),
        ({"x0": 1, "a": "b*x0", "b": "c", "c": "a"}, "a -> b -> c -> a"),
    ],
)
def test_cycles_are_named(defs: dict[str, float | int | str], cycle: str) -> None:
    with pytest.raises(ExpressionError, match="cycle") as info:
        evaluate_params(defs)
    assert cycle in info.value.message


def test_unknown_name_in_parameter_names_the_parameter() -> None:
    with pytest.raises(ExpressionError) as info:
        evaluate_params({"mass": 1, "k": "2*mas"})
    assert "parameter 'k'" in info.value.message
    assert "did you mean 'mass'" in info.value.message
    assert info.value.column == 3


@pytest.mark.parametrize(
    ("defs", "culprit", "fragment"),
    [
        ({"z": 0, "a": "1/z"}, "'a'", "not finite"),
        ({"z": 0.0, "a": "1/z"}, "'a'", "not finite"),
        ({"z": -1, "a": "log(z)"}, "'a'", "not a real number"),
        ({"z": -4, "a": "sqrt(z)"}, "'a'", "not a real number"),
        ({"a": "exp(1000)"}, "'a'", "not finite"),
        ({"a": 1, "b": "a/(a - 1)"}, "'b'", "not finite"),
    ],
)
def test_non_finite_results_name_the_parameter(
    defs: dict[str, float | int | str], culprit: str, fragment: str
) -> None:
    with pytest.raises(ExpressionError) as info:
        evaluate_params(defs)
    assert culprit in info.value.message
    assert fragment in info.value.message


@pytest.mark.parametrize("value", [True, False, None, [1.0], float("nan"), float("inf")])
def test_non_numbers_are_refused(value: object) -> None:
    with pytest.raises(ParameterError, match="parameter 'a'"):
        evaluate_params({"a": value})  # type: ignore[dict-item]


# --- property tests ---------------------------------------------------------------------------
# A tiny expression-tree language of our own: printed to text, parsed back, compared.


@dataclass(frozen=True)
class Node:
    op: str  # "leaf", "neg", "+", "-", "*", "/", "^", or a function name
    args: tuple[Node, ...] = ()
    text: str = ""
    value: sp.Expr = sp.S.Zero


ATOM, POW, UNARY, MUL, ADD = 5, 4, 3, 2, 1
_PREC = {"+": ADD, "-": ADD, "*": MUL, "/": MUL, "^": POW, "neg": UNARY}


def leaves() -> st.SearchStrategy[Node]:
    names = st.sampled_from([("x", x), ("y", y), ("z", z), ("pi", sp.pi), ("e", sp.E)])
    ints = st.integers(0, 12).map(lambda n: (str(n), sp.Integer(n)))
    decimals = st.sampled_from(
        [("0.5", sp.Rational(1, 2)), ("2.5e-1", sp.Rational(1, 4)), (".75", sp.Rational(3, 4))]
    )
    return st.one_of(names, ints, decimals).map(lambda tv: Node("leaf", text=tv[0], value=tv[1]))


def extend(children: st.SearchStrategy[Node]) -> st.SearchStrategy[Node]:
    small_exponent = st.integers(-3, 3).map(
        lambda n: (
            Node("leaf", text=str(n), value=sp.Integer(n))
            if n >= 0
            else Node("neg", (Node("leaf", text=str(-n), value=sp.Integer(-n)),))
        )
    )
    binary = st.tuples(st.sampled_from(["+", "-", "*", "/"]), children, children)
    return st.one_of(
        binary.map(lambda t: Node(t[0], (t[1], t[2]))),
        st.tuples(children, st.one_of(small_exponent, children)).map(lambda t: Node("^", t)),
        children.map(lambda c: Node("neg", (c,))),
        st.tuples(st.sampled_from(["sin", "cos", "exp", "atan", "abs", "tanh"]), children).map(
            lambda t: Node(t[0], (t[1],))
        ),
        st.tuples(children, children).map(lambda t: Node("atan2", t)),
        st.tuples(st.sampled_from(["min", "max"]), st.lists(children, min_size=2, max_size=3)).map(
            lambda t: Node(t[0], tuple(t[1]))
        ),
    )


trees = st.recursive(leaves(), extend, max_leaves=8)

_FUNCS = {
    "sin": sp.sin,
    "cos": sp.cos,
    "exp": sp.exp,
    "atan": sp.atan,
    "abs": sp.Abs,
    "tanh": sp.tanh,
    "atan2": sp.atan2,
    "min": sp.Min,
    "max": sp.Max,
}


def build(node: Node) -> sp.Expr:
    """The expected sympy expression, built with constructors only."""
    if node.op == "leaf":
        return node.value
    a = [build(c) for c in node.args]
    if node.op == "neg":
        return -a[0]
    if node.op == "+":
        return a[0] + a[1]
    if node.op == "-":
        return a[0] - a[1]
    if node.op == "*":
        return a[0] * a[1]
    if node.op == "/":
        return a[0] / a[1]
    if node.op == "^":
        return a[0] ** a[1]
    return _FUNCS[node.op](*a)


def show(node: Node, minimal: bool, pow_op: str = "^") -> tuple[str, int]:
    """Print ``node``; with ``minimal`` use only the parentheses precedence needs."""
    if node.op == "leaf":
        return node.text, ATOM
    parts = [show(c, minimal, pow_op) for c in node.args]
    if node.op in _FUNCS:
        return f"{node.op}({', '.join(p for p, _ in parts)})", ATOM

    def wrap(part: tuple[str, int], need: bool) -> str:
        return f"({part[0]})" if need or not minimal else part[0]

    prec = _PREC[node.op]
    if node.op == "neg":
        return "-" + wrap(parts[0], parts[0][1] < UNARY), UNARY
    left, right = parts
    if node.op == "^":  # right-associative; a signed exponent needs no parentheses
        return f"{wrap(left, left[1] <= POW)}{pow_op}{wrap(right, right[1] < UNARY)}", POW
    return f"{wrap(left, left[1] < prec)} {node.op} {wrap(right, right[1] <= prec)}", prec


def _defined(expr: sp.Expr) -> bool:
    return not expr.has(sp.zoo, sp.nan, sp.oo, -sp.oo)


# the parser's documented refusals of values sympy cannot handle cheaply or at all
_LIMITS = ("undefined value", "denominator above", "out of range", "too large", "exact root")


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(trees, st.booleans(), st.sampled_from(["^", "**"]))
def test_printed_trees_parse_back_equal(tree: Node, minimal: bool, pow_op: str) -> None:
    try:
        expected = build(tree)
    except (ZeroDivisionError, ValueError):  # pragma: no cover - sympy refusing itself
        return
    text, _ = show(tree, minimal, pow_op)
    if not _defined(expected):
        with pytest.raises(ExpressionError):
            P(text)  # an undefined piece such as 1/0 is refused, never returned
        return
    try:
        parsed = P(text)
    except ExpressionError as err:
        # only the documented refusals are acceptable
        assert any(limit in err.message for limit in _LIMITS), (text, err)
        return
    assert parsed == expected or sp.simplify(parsed - expected) == 0, (text, parsed, expected)


_PRINTABLE = st.characters(min_codepoint=32, max_codepoint=126)
_OPERATOR_HEAVY = st.sampled_from(list("xyz()+-*/^.,e0123456789 _[]'\"=;:@%!"))
_TOKENS = st.sampled_from(
    [
        "x",
        "y",
        "pi",
        "e",
        "1",
        "0",
        "2.5",
        "1e3",
        ".5",
        "(",
        ")",
        ",",
        "+",
        "-",
        "*",
        "/",
        "^",
        "**",
        "sin(",
        "min(",
        "atan2(",
        "sqrt(",
        "log(",
        "__",
        ".",
        "[",
        "lambda",
        "0^",
        " ",
    ]
)


def _parse_or_refuse(text: str) -> None:
    try:
        result = P(text)
    except ExpressionError as err:
        assert err.column is None or 1 <= err.column <= len(text) + 1
        return
    assert isinstance(result, sp.Basic)


@settings(max_examples=300, deadline=None)
@given(st.text(_PRINTABLE, max_size=40))
def test_random_printable_text_only_raises_expression_error(text: str) -> None:
    _parse_or_refuse(text)


@settings(max_examples=300, deadline=None)
@given(st.text(_OPERATOR_HEAVY, max_size=40))
def test_operator_heavy_text_only_raises_expression_error(text: str) -> None:
    _parse_or_refuse(text)


@settings(max_examples=300, deadline=None)
@given(st.lists(_TOKENS, max_size=25).map("".join))
def test_token_soup_only_raises_expression_error(text: str) -> None:
    _parse_or_refuse(text)


@pytest.mark.parametrize("text", ["0^-x", "0^(-x)", "0**-(x*y)", "x + 0^(-z)"])
def test_zero_to_a_negative_power_is_refused_as_undefined(text: str) -> None:
    # sympy folds 0^(-x) for a positive x into zoo^x: undefined, found by the fuzz test
    with pytest.raises(ExpressionError, match="undefined value"):
        P(text)
    assert P("0^x") == 0**x  # 0 to a positive power stays a value
