"""The ``bondpbc`` command line: thin, flags -> public functions -> printed or JSON result.

Every failure prints ``ErrorType: message`` on stderr and exits non-zero, with no
traceback (``--debug`` shows one).

The ``ph`` sub-command's printing is in :mod:`bondpbc.cli_ph`, terminal-safe text and
strict JSON in :mod:`bondpbc.cli_output`; their names are re-exported here.

Examples
--------
>>> from bondpbc.cli import main
>>> main(["--version"])  # doctest: +ELLIPSIS
bondpbc ...
0
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence

import bondpbc
from bondpbc.cli_output import clean, json_text
from bondpbc.cli_ph import PH_JSON_DENSE_STATES as PH_JSON_DENSE_STATES
from bondpbc.cli_ph import PH_SUMMARY_STATES, _cmd_ph
from bondpbc.cli_ph import _matrix_rows as _matrix_rows
from bondpbc.cli_ph import _nonzero as _nonzero
from bondpbc.cli_ph import _ph_latex as _ph_latex
from bondpbc.cli_ph import _print_ph_text as _print_ph_text
from bondpbc.cli_ph import _rhs_rows as _rhs_rows
from bondpbc.cli_ph import ph_as_dict as ph_as_dict
from bondpbc.errors import BondPBCError, ParameterError

EXIT_ERROR = 2
EXIT_FAILED_CERTIFICATE = 3
EXIT_INTERNAL = 70


def _cmd_models(args: argparse.Namespace) -> int:
    from bondpbc.bondgraph.library import list_models

    infos = list_models()
    if args.json:
        print(
            json.dumps(
                [{"name": i.name, "kind": i.kind, "description": i.description} for i in infos],
                indent=2,
            )
        )
        return 0
    width = max((len(i.name) for i in infos), default=4)
    for info in infos:
        print(clean(f"{info.name:<{width}}  {info.kind:<9}  {info.description}"))
    return 0


def _cmd_search(args: argparse.Namespace) -> int:
    from bondpbc.search.command import search_command

    text, _ = search_command(
        args.problem,
        as_json=args.json,
        out=args.out,
        scheduler=args.scheduler,
        workers=args.workers,
    )
    print(text)
    return 0


def _cmd_design(args: argparse.Namespace) -> int:
    from bondpbc.designs import design, load_spec

    result = design(load_spec(args.spec))
    if args.json:
        print(json_text(result.as_dict()))
    elif args.latex:
        print(clean(result.to_latex()))
    else:
        print(clean(result.summary()))
    if not result.certificate.holds and not args.allow_failed:
        failed = ", ".join(c.name for c in result.certificate.failed())
        print(clean(f"CertificateFailed: design '{result.name}' fails: {failed}"), file=sys.stderr)
        return EXIT_FAILED_CERTIFICATE
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from bondpbc._gc import long_run, no_gc

    with no_gc():  # the imports' collections walk what they build: 0.1 CPU s (measured)
        from bondpbc.report.reproduce import reproduce

    progress = args.progress or sys.stderr.isatty()
    search = () if args.no_search else None  # None: the bundled problems
    with long_run():  # the collector set for the run (bondpbc._gc.long_run), then restored
        report = reproduce(out_dir=args.out, force=args.force, progress=progress, search=search)
    if args.json:
        print(json.dumps(report.as_dict(), indent=2))
    else:
        print(report.summary())
    return 0


def _cmd_draw(args: argparse.Namespace) -> int:
    from bondpbc.bondgraph import load_model
    from bondpbc.drawing import save_drawing

    print(save_drawing(load_model(args.model), args.out))
    return 0


def _cmd_simulate(args: argparse.Namespace) -> int:
    from bondpbc.report.scenario import (
        Scenario,
        load_system,
        parse_limits,
        parse_numbers,
        parse_pairs,
        parse_plausibility_limits,
        parse_signal,
        plausibility_lines,
        plausibility_of,
        result_csv,
        result_json,
    )

    suffix = args.plot.rsplit(".", 1)[-1].lower() if args.plot else ""
    if args.plot and (suffix not in ("png", "svg") or "." not in args.plot):
        raise ParameterError(
            f"--plot {args.plot!r}: give a file name ending in .png or .svg (the formats "
            "the plot is written in)"
        )
    system = load_system(args.model)
    inputs = {k: parse_signal(k, v) for k, v in parse_pairs(args.input, "--input").items()}
    x0 = parse_numbers(args.x0, "--x0")
    sat = parse_limits(args.saturation)
    limits = parse_plausibility_limits(args.limit)
    result = Scenario(system, inputs, args.horizon, x0, sat, args.samples).run()
    check = plausibility_of(system, result, limits)
    if args.plot:
        import io

        from bondpbc.report.output import atomic_write

        buf = io.BytesIO()
        result.plot().savefig(buf, format="svg" if suffix == "svg" else "png", dpi=100)
        atomic_write(args.plot, buf.getvalue())
    if args.csv:
        print(result_csv(result), end="")
        for f in check.problems():  # beside the data, where a reader of the CSV sees it
            print(f"bondpbc simulate: implausible: {f.name}: {f.detail}", file=sys.stderr)
    elif args.json:
        print(result_json(result, {"plausibility": check.as_dict()}))
    else:
        print(f"{system.name if hasattr(system, 'name') else args.model}: {result.status.reason}")
        for n in (*result.state_names, *result.input_names):
            print(f"  peak |{n}| = {result.peak(n, refine=False):.6g}")
        for line in plausibility_lines(check, limits):
            print(line)
    return 0 if result.status.success else EXIT_ERROR


def _cmd_export(args: argparse.Namespace) -> int:
    from bondpbc.export import export

    for path in export(args.spec, args.out, args.lang):
        print(path)
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``bondpbc`` command.

    Examples
    --------
    >>> build_parser().parse_args(["ph", "quarter_car", "--json"]).json
    True
    """
    parser = argparse.ArgumentParser(
        prog="bondpbc",
        description="Bond graphs -> port-Hamiltonian models -> verified IDA-PBC controllers.",
    )
    parser.add_argument("--version", action="store_true", help="print the version and exit")
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command")

    p = sub.add_parser("ph", help="derive and print the port-Hamiltonian form of a model")
    p.add_argument("model", help="a model file or a bundled model name (see 'bondpbc models')")
    fmt = p.add_mutually_exclusive_group()
    fmt.add_argument("--json", action="store_true", help="print JSON")
    fmt.add_argument("--latex", action="store_true", help="print LaTeX")
    p.add_argument(
        "--full",
        action="store_true",
        help=f"print every non-zero entry of a large model (more than {PH_SUMMARY_STATES} "
        "states print a summary by default)",
    )
    p.set_defaults(func=_cmd_ph)

    p = sub.add_parser("models", help="list the bundled models and design specs")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=_cmd_models)

    p = sub.add_parser("design", help="design an IDA-PBC controller and print its certificate")
    p.add_argument("spec", help="a design spec file or a bundled spec name")
    fmt = p.add_mutually_exclusive_group()
    fmt.add_argument("--json", action="store_true", help="print JSON")
    fmt.add_argument("--latex", action="store_true", help="print LaTeX")
    p.add_argument(
        "--allow-failed", action="store_true", help="exit 0 even when the certificate fails"
    )
    p.set_defaults(func=_cmd_design)

    p = sub.add_parser("search", help="search certified designs within a problem's limits")
    p.add_argument("problem", help="a design-problem file or a bundled problem name")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.add_argument("--out", default=None, help="folder for the table, design specs and plots")
    p.add_argument("--scheduler", default=None, help="address of a dask.distributed scheduler")
    p.add_argument("--workers", type=int, default=None, help="dask LocalCluster workers")
    p.set_defaults(func=_cmd_search)

    p = sub.add_parser("reproduce", help="reproduce the thesis's results into a report")
    p.add_argument("--out", default="bondpbc-report", help="output folder (default: %(default)s)")
    p.add_argument("--json", action="store_true", help="print the report's JSON")
    p.add_argument(
        "--force",
        action="store_true",
        help="replace a non-empty --out folder that is not an earlier bondpbc report",
    )
    p.add_argument(
        "--progress", action="store_true", help="show a progress bar (default: on a terminal)"
    )
    p.add_argument(
        "--no-search",
        action="store_true",
        help="leave the design-search section out (it runs the bundled quarter-car searches)",
    )
    p.set_defaults(func=_cmd_reproduce)

    p = sub.add_parser("draw", help="draw a bond-graph model (SVG or PNG)")
    p.add_argument("model", help="a bond-graph model file or bundled name")
    p.add_argument("--out", required=True, help="output file, .svg or .png")
    p.set_defaults(func=_cmd_draw)

    p = sub.add_parser("simulate", help="simulate a model or a design spec's closed loop")
    p.add_argument("model", help="a model or design spec (file or bundled name)")
    p.add_argument(
        "--input",
        action="append",
        default=[],
        help="NAME=SIGNAL: bump:H,D,V | step:A@T | iso:CLASS,V[,LENGTH[,SEED]] | const:A | "
        "an expression of t (repeatable)",
    )
    p.add_argument("--horizon", type=float, default=10.0, help="end time [s] (default 10)")
    p.add_argument("--samples", type=int, default=1001, help="output samples (default 1001)")
    p.add_argument("--x0", action="append", default=[], help="STATE=VALUE (repeatable)")
    p.add_argument("--saturation", action="append", default=[], help="INPUT=LO,HI actuator limits")
    p.add_argument(
        "--limit",
        action="append",
        default=[],
        help="NAME=VALUE stated limit of the plausibility check: actuator_velocity [m/s] (1), "
        "actuator_stroke [m] (0.1), actuator_power [W] (5000) (repeatable)",
    )
    out = p.add_mutually_exclusive_group()
    out.add_argument("--csv", action="store_true", help="print t, states, inputs as CSV")
    out.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--plot", default=None, help="also save a plot (.png or .svg)")
    p.set_defaults(func=_cmd_simulate)

    p = sub.add_parser("export", help="export a design's control law as C or NumPy code")
    p.add_argument("spec", help="a design spec file or bundled spec name")
    p.add_argument("--lang", default="c", help="c (header + source) or numpy")
    p.add_argument("--out", required=True, help="output folder")
    p.set_defaults(func=_cmd_export)
    return parser


EXIT_BROKEN_PIPE = 141  # 128 + SIGPIPE, what a shell reports for a tool killed by SIGPIPE


def _broken_pipe() -> int:
    """Point stdout at /dev/null so that the interpreter's final flush cannot raise again."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):  # no real stdout (e.g. captured): nothing to redirect
        pass
    return EXIT_BROKEN_PIPE


def _exit_without_teardown(code: int) -> None:
    """Flush stdout and stderr and end the process now, skipping the interpreter's teardown.

    Used by ``bondpbc reproduce`` run as the program: when it returns, the report folder
    is complete and closed and every worker has been joined, and what is left is the
    interpreter freeing what the run built (sympy's caches, compiled code, the models):
    1.5-3.3 s of wall time after the last line was printed, measured on the shared
    2-core machine (no Python code runs then; nothing is written).  ``main(argv)``
    called with arguments (tests, scripts) returns as before.
    """
    import os

    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code.

    Parameters
    ----------
    argv
        Arguments without the program name (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        0 on success, 2 on a bondpbc error, 3 on a failed design certificate.

    Examples
    --------
    >>> main(["ph", "no_such_model_anywhere"])
    2
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.version:
        print(f"bondpbc {bondpbc.__version__}")
        return 0
    func: Callable[[argparse.Namespace], int] | None = getattr(args, "func", None)
    if func is None:
        parser.print_help()
        return EXIT_ERROR
    try:
        code = func(args)
        if argv is None and func is _cmd_reproduce:
            _exit_without_teardown(code)
        return code
    except BrokenPipeError:  # `bondpbc ... | head`: the reader left; quiet exit like SIGPIPE
        return _broken_pipe()
    except BondPBCError as exc:
        if args.debug:
            raise
        print(clean(f"{type(exc).__name__}: {exc}"), file=sys.stderr)
        return EXIT_ERROR
    except (OSError, UnicodeDecodeError) as exc:
        if args.debug:
            raise
        print(f"{type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_ERROR
    except KeyboardInterrupt:
        print("Interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # a bug: say so plainly, no traceback unless --debug
        if args.debug:
            raise
        print(
            f"InternalError: {type(exc).__name__}: {exc} "
            "(this is a bug in bondpbc; rerun with --debug and report it)",
            file=sys.stderr,
        )
        return EXIT_INTERNAL


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
