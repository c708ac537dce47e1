"""The `choreo` command line. Only this module prints and chooses exit codes."""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, TextIO

from choreolang import __version__

if TYPE_CHECKING:
    from choreolang.pipeline import CheckResult
    from choreolang.render import FileReport

EXIT_OK = 0
EXIT_ERRORS = 1
EXIT_USAGE = 2  # usage, I/O or internal errors

FORMATS = ("human", "short", "json", "github")
STDIN = "-"


_BLAS_THREADS = ("OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS", "OMP_NUM_THREADS")


def main(argv: Sequence[str] | None = None) -> int:
    """Run `choreo` with `argv` (default: the process arguments); returns the exit code."""
    _one_blas_thread()
    parser = _argument_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exit_:  # argparse has printed its usage message
        return int(exit_.code) if isinstance(exit_.code, int) else EXIT_USAGE
    handler = getattr(args, "handler", None)
    if handler is None:
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    try:
        code: int = handler(args)
    except KeyboardInterrupt:  # Ctrl-C: one line, not a traceback, and the shell's code
        print("choreo: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `choreo check ... | head`
        sys.stderr.close()
        return EXIT_OK
    return code


def _one_blas_thread() -> None:
    """Before numpy is first imported: one OpenBLAS thread, unless the environment says how many.

    numpy's OpenBLAS starts a thread per core when it loads: on two cores that cost about a
    fifth of `choreo check`'s whole time (docs/benchmarks.md). choreo's matrices are small (3×3
    solves, 2×M products), which OpenBLAS works on in one thread anyway, and the simulator ran
    no faster with more. Worker processes inherit the setting."""
    if "numpy" not in sys.modules and not any(name in os.environ for name in _BLAS_THREADS):
        os.environ["OPENBLAS_NUM_THREADS"] = "1"


def _argument_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="choreo",
        description="Check, compile and simulate choreographies of robots driving in formation.",
    )
    parser.add_argument("--version", action="version", version=f"choreo {__version__}")
    commands = parser.add_subparsers(title="commands", metavar="COMMAND")

    check = commands.add_parser(
        "check",
        help="parse and check scenarios; exit 1 when any has errors",
        description="Parse and check scenario files (`-` reads standard input).",
    )
    check.add_argument("files", nargs="+", metavar="FILE", help="scenario files, or - for stdin")
    _add_output_options(check)
    __import__("choreolang.cli_verify").cli_verify.add_check_options(check)
    __import__("choreolang.cli_compile").cli_compile.add_leader_options(check)
    __import__("choreolang.cli_lint").cli_lint.add_fleet_option(check)
    check.set_defaults(handler=_run_check)

    demo = commands.add_parser(
        "demo",
        help="print a commented tutorial scenario",
        description="Print a commented scenario that uses every instruction and passes check.",
    )
    demo.set_defaults(handler=_run_demo)

    from choreolang import cli_fmt, cli_lint, cli_lsp, cli_simulate

    cli_lint.add_parser(commands)
    cli_fmt.add_parser(commands)
    cli_lsp.add_parser(commands)
    cli_simulate.add_parser(commands)
    __import__("choreolang.cli_compile").cli_compile.add_parser(commands)
    return parser


def _add_output_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--format", choices=FORMATS, default="human", help="diagnostic format (default: human)"
    )
    parser.add_argument(
        "--color",
        choices=("auto", "always", "never"),
        default="auto",
        help="colour human output (default: auto; NO_COLOR is honoured)",
    )


# ---------------------------------------------------------------------------- check


def _read(path: str) -> bytes | None:
    """The file's bytes, or None after printing one line saying why it cannot be read."""
    try:
        if path == STDIN:
            return sys.stdin.buffer.read()
        with open(path, "rb") as f:
            return f.read()
    except OSError as error:
        reason = error.strerror or str(error)
        print(f"choreo: error: cannot read '{path}': {reason}", file=sys.stderr)
        return None


def _check_one(name: str, data: bytes, **options: Any) -> CheckResult:
    """Check one file; an exception inside choreo becomes an E001 diagnostic, not a traceback."""
    from choreolang.pipeline import check_bytes

    return guarded(name, data, lambda: check_bytes(name, data, **options))


def guarded(name: str, data: bytes, run: Callable[[], CheckResult]) -> CheckResult:
    """`run()`, or, when it raises, the file's one E001 diagnostic (the one catch-all of the
    commands that read scenarios: never a traceback; CHOREO_DEBUG=1 re-raises)."""
    from choreolang import codes
    from choreolang.pipeline import CheckResult, decode
    from choreolang.source import Span

    try:
        return run()
    except Exception as error:  # report, never crash: this is the one catch-all
        if os.environ.get("CHOREO_DEBUG"):
            raise
        source, _ = decode(name, data)
        diagnostic = codes.INTERNAL_ERROR.at(
            Span(0, 0),
            f"internal error: {type(error).__name__}: {error}",
            hint="this is a bug in choreo; set CHOREO_DEBUG=1 for the traceback and report it",
        )
        return CheckResult(source, None, (diagnostic,))


def _run_check(args: argparse.Namespace) -> int:
    from choreolang import cli_compile, cli_lint, cli_verify
    from choreolang.render import FileReport

    options = cli_verify.check_options(args)
    if options is None:
        return EXIT_USAGE
    options["leader"] = args.leader
    models, fleet_report, fleet_ok = cli_lint.load_fleet_option(args.fleet)
    if not fleet_ok:
        return EXIT_USAGE
    options["models"] = models
    reports: list[FileReport] = [fleet_report] if fleet_report and fleet_report.diagnostics else []
    results: list[CheckResult] = []
    io_failed = internal = False
    for path in args.files:
        data = _read(path)
        if data is None:
            io_failed = True
            continue
        result = _check_one("<stdin>" if path == STDIN else path, data, **options)
        internal |= any(d.code.startswith("E") for d in result.diagnostics)
        reports.append(FileReport(result.source, result.diagnostics))
        results.append(result)
    _emit(reports, args.format, args.color, sys.stdout, summary=not args.timeline)
    if args.timeline:
        for result in results:
            if result.compiled is not None and result.compiled.plan is not None:
                cli_compile.print_timeline(
                    result.compiled, result.source.name, args.color, cli_compile.timeline_out(args)
                )
        _emit_summary(reports, args.format, args.color, sys.stdout)
    io_failed |= not cli_verify.write_reports(args, results)
    if io_failed or internal:
        return EXIT_USAGE
    has_errors = any(d.is_error for r in reports for d in r.diagnostics)
    return EXIT_ERRORS if has_errors else EXIT_OK


def _emit(
    reports: list[FileReport], fmt: str, color: str, out: TextIO, *, summary: bool = True
) -> None:
    """Print the reports in `fmt`; in human format, the summary line last (unless `summary` is
    False: then the caller prints it with `_emit_summary` after what it adds)."""
    from choreolang import render

    if fmt == "json":
        out.write(render.render_json(reports))
        return
    if fmt in ("short", "github"):
        one = render.render_short if fmt == "short" else render.render_github
        out.write("".join(one(r) for r in reports))
        return
    if not reports:
        return
    console = _console(color, out)
    for report in reports:
        render.render_human(report, console)
    if summary:
        _emit_summary(reports, fmt, color, out)


def _emit_summary(reports: list[FileReport], fmt: str, color: str, out: TextIO) -> None:
    """The human format's closing line ("checked 2 files: ..."); nothing in other formats."""
    from choreolang import render

    if fmt != "human" or not reports:
        return
    text, style = render.summary_line(reports)
    # plain text: no markup or emoji codes to look for (rich's emoji table is a big import)
    _console(color, out).print(text, style=style, highlight=False, markup=False, emoji=False)


def _console(color: str, out: TextIO) -> Any:
    from rich.console import Console

    return Console(
        file=out,
        force_terminal=True if color == "always" else None,
        no_color=color == "never" or None,
        highlight=False,
        soft_wrap=True,
    )


# ---------------------------------------------------------------------------- demo


def _run_demo(args: argparse.Namespace) -> int:
    from choreolang.demo import demo_text

    sys.stdout.write(demo_text())
    return EXIT_OK
