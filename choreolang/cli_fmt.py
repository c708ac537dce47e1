"""`choreo fmt FILE... [--check] [--diff]`: rewrite scenarios in the canonical layout.

Files are rewritten in place; `-` reads standard input and writes the result to standard
output. With `--check` nothing is written and the exit code says whether anything would
change; `--diff` prints what would change instead of writing it. Exit codes: 0 formatted (or,
with --check/--diff, already formatted), 1 would change (--check/--diff), 2 a file that cannot
be read or does not parse (its parse errors are printed), usage or internal errors. Messages
go to standard error, so that standard output carries only formatted text or diffs.
"""

from __future__ import annotations

import argparse
import difflib
import os
import sys


def add_parser(commands: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register `fmt`."""
    fmt = commands.add_parser(
        "fmt",
        help="rewrite scenarios in the canonical layout",
        description="Rewrite scenario files in the canonical layout (`-`: stdin to stdout). "
        "Formatting never changes what a scenario means; a file that does not parse is left "
        "alone.",
    )
    fmt.add_argument("files", nargs="+", metavar="FILE", help="scenario files, or - for stdin")
    fmt.add_argument(
        "--check",
        action="store_true",
        help="write nothing; exit 1 when any file would change",
    )
    fmt.add_argument(
        "--diff",
        action="store_true",
        help="write nothing; print a unified diff of the changes and exit 1 when there are any",
    )
    fmt.set_defaults(handler=run_fmt)


def run_fmt(args: argparse.Namespace) -> int:
    """The `fmt` handler."""
    from choreolang.cli import EXIT_ERRORS, EXIT_OK, EXIT_USAGE, STDIN, _read

    dry_run = args.check or args.diff
    failed = False
    changed: list[str] = []
    unchanged = 0
    for path in args.files:
        data = _read(path)
        if data is None:
            failed = True
            continue
        name = "<stdin>" if path == STDIN else path
        formatted = _format(name, data)
        if formatted is None:
            failed = True
            continue
        original = data.decode("utf-8")
        if formatted == original:
            unchanged += 1
            if path == STDIN and not dry_run:
                sys.stdout.write(formatted)
            continue
        changed.append(name)
        if args.diff:
            sys.stdout.writelines(
                difflib.unified_diff(
                    original.splitlines(keepends=True),
                    formatted.splitlines(keepends=True),
                    fromfile=name,
                    tofile=name,
                )
            )
        if dry_run:
            print(f"would reformat {name}", file=sys.stderr)
        elif path == STDIN:
            sys.stdout.write(formatted)
        elif not _write(path, formatted):
            failed = True
    _summary(changed, unchanged, dry_run)
    if failed:
        return EXIT_USAGE
    return EXIT_ERRORS if dry_run and changed else EXIT_OK


def _format(name: str, data: bytes) -> str | None:
    """The formatted text, or None after printing why the file cannot be formatted."""
    from choreolang import render
    from choreolang.fmt import format_source
    from choreolang.parser import parse
    from choreolang.pipeline import decode

    source, error = decode(name, data)
    try:
        formatted = format_source(source) if error is None else None
    except Exception as exc:  # report, never crash
        if os.environ.get("CHOREO_DEBUG"):
            raise
        print(
            f"choreo fmt: error: internal error on '{name}': {type(exc).__name__}: {exc} "
            "(set CHOREO_DEBUG=1 for the traceback and report it)",
            file=sys.stderr,
        )
        return None
    if formatted is not None:
        return formatted
    diagnostics = (error,) if error is not None else parse(source).diagnostics
    print(f"choreo fmt: error: cannot format '{name}': it does not parse", file=sys.stderr)
    sys.stderr.write(render.render_short(render.FileReport(source, tuple(diagnostics))))
    return None


def _write(path: str, text: str) -> bool:
    try:
        with open(path, "w", encoding="utf-8", newline="\n") as f:
            f.write(text)
    except OSError as error:
        print(f"choreo fmt: error: cannot write '{path}': {error.strerror}", file=sys.stderr)
        return False
    return True


def _summary(changed: list[str], unchanged: int, dry_run: bool) -> None:
    def files(n: int) -> str:
        return f"{n} file{'s' if n != 1 else ''}"

    verb = "would be reformatted" if dry_run else "reformatted"
    parts = [f"{files(len(changed))} {verb}"] if changed else []
    if unchanged:
        parts.append(f"{files(unchanged)} already formatted")
    if parts:
        print(", ".join(parts), file=sys.stderr)
