"""`choreo compile FILE -o PLAN.json [--leader smooth|thesis] [--timeline]`.

Writes the plan only when `choreo check` with the same `--leader` would report no error for
FILE (warnings are shown and allowed). Exit codes as `choreo check`: 0 written (or nothing to
write and no errors), 1 errors (nothing written), 2 usage, I/O or internal errors.
Diagnostics go to standard output, or to standard error when the plan itself goes to standard
output (`-o -`).
"""

from __future__ import annotations

import argparse
import os
import sys
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from choreolang.compiler import CompileResult


def add_parser(commands: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register `compile`."""
    from choreolang.cli import _add_output_options
    from choreolang.cli_lint import add_fleet_option

    compile_ = commands.add_parser(
        "compile",
        help="compile a scenario into a plan (JSON); refuses when check reports errors",
        description="Compile a scenario (`-` reads standard input) into a time-parametrised "
        "plan of leader trajectories (docs/plan-format.md). Nothing is written when "
        "`choreo check` reports an error.",
    )
    compile_.add_argument("file", metavar="FILE", help="scenario file, or - for stdin")
    compile_.add_argument(
        "-o", "--output", metavar="PLAN.json", help="where to write the plan (- for stdout)"
    )
    add_leader_options(compile_)
    add_fleet_option(compile_)
    _add_output_options(compile_)
    compile_.set_defaults(handler=run_compile)


def add_leader_options(parser: argparse.ArgumentParser) -> None:
    """`--leader smooth|thesis` and `--timeline` (on `compile` and `check`)."""
    from choreolang.compiler import LEADERS

    parser.add_argument(
        "--leader",
        choices=LEADERS,
        default="smooth",
        help="leader generator: smooth (default; continuous curvature within every robot's "
        "limits) or thesis (the thesis's 10 Hz controllers, the baseline)",
    )
    parser.add_argument(
        "--timeline",
        action="store_true",
        help="print each formation's instructions with start, end and duration (on stderr "
        "with --format json or -o -)",
    )


def run_compile(args: argparse.Namespace) -> int:
    """The `compile` handler."""
    from choreolang.cli import EXIT_ERRORS, EXIT_OK, EXIT_USAGE, STDIN, _check_one, _emit, _read
    from choreolang.cli_lint import load_fleet_option
    from choreolang.render import FileReport

    if args.output is None and not args.timeline:
        print(
            "choreo compile: error: nothing to do: give -o PLAN.json or --timeline", file=sys.stderr
        )
        return EXIT_USAGE
    models, fleet_report, fleet_ok = load_fleet_option(args.fleet)
    if not fleet_ok:
        return EXIT_USAGE
    data = _read(args.file)
    if data is None:
        return EXIT_USAGE
    name = "<stdin>" if args.file == STDIN else args.file
    checked = _check_one(name, data, models=models, leader=args.leader)
    compiled = checked.compiled
    diagnostics = checked.diagnostics
    reports = [fleet_report] if fleet_report and fleet_report.diagnostics else []
    reports.append(FileReport(checked.source, diagnostics))
    to_stdout = args.output == STDIN
    shown = [r for r in reports if r.diagnostics]
    if shown or args.format == "json":
        _emit(shown, args.format, args.color, sys.stderr if to_stdout else sys.stdout)
    if any(d.code.startswith("E") for d in diagnostics):
        return EXIT_USAGE
    failed = any(d.is_error for r in reports for d in r.diagnostics)
    if failed or compiled is None or compiled.plan is None:
        return EXIT_ERRORS
    if args.output is not None:
        if not _write(args.output, compiled.plan):
            return EXIT_USAGE
        if args.format == "human" and args.output != STDIN:
            plan = compiled.plan
            print(
                f"wrote {args.output}: {len(plan['robots'])} robots, {plan['duration']:.1f} s, "
                f"plan {str(plan['digest'])[:19]}…",
                file=sys.stderr,
            )
    if args.timeline:
        print_timeline(compiled, name, args.color, timeline_out(args))
    return EXIT_OK


def timeline_out(args: argparse.Namespace) -> Any:
    """Where `--timeline` prints its table: stdout, unless stdout carries the plan (`-o -`)
    or the JSON diagnostics (`--format json`: one JSON document, a human table after it
    would break every reader)."""
    if getattr(args, "output", None) == "-" or args.format == "json":
        return sys.stderr
    return sys.stdout


def _write(path: str, plan: dict[str, Any]) -> bool:
    """Write the plan's canonical bytes; False after saying why it could not be written."""
    from choreo_runtime import canonical_bytes

    data = canonical_bytes(plan)
    if path == "-":
        sys.stdout.buffer.write(data)
        sys.stdout.flush()
        return True
    try:
        temporary = f"{path}.tmp-{os.getpid()}"
        with open(temporary, "wb") as f:
            f.write(data)
        os.replace(temporary, path)  # never a half-written plan under the real name
    except OSError as error:
        print(f"choreo: error: cannot write '{path}': {error.strerror or error}", file=sys.stderr)
        return False
    return True


def print_timeline(compiled: CompileResult, name: str, color: str, out: Any) -> None:
    """The `--timeline` table of a compiled scenario."""
    from rich.console import Console

    from choreolang.compiler.timetable import render_timeline

    console = Console(
        file=out,
        force_terminal=True if color == "always" else None,
        no_color=color == "never" or None,
        highlight=False,
        soft_wrap=False,
        width=120,
    )
    duration = compiled.plan["duration"] if compiled.plan else 0.0
    console.print(f"{name}: {duration:.1f} s", style="italic")  # a table's title is padded
    render_timeline(compiled.timeline, console)
