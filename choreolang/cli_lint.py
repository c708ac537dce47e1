"""`choreo lint FILE...`: check plus style rules, with code selection and configuration.

Exit codes as `choreo check`: 0 no errors (warnings allowed), 1 errors, 2 usage, I/O,
configuration or internal errors.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from choreolang.config import LintConfig
    from choreolang.lint import Selection
    from choreolang.models import RobotModel
    from choreolang.pipeline import CheckResult
    from choreolang.render import FileReport


def add_parser(commands: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register `lint` (and its `--fleet`, `--select`, `--ignore` options)."""
    from choreolang.cli import _add_output_options

    lint = commands.add_parser(
        "lint",
        help="check scenarios and report style problems too",
        description="Everything `check` reports, plus style rules (L codes). `-` reads "
        "standard input. Settings come from [tool.choreo.lint] in the nearest pyproject.toml "
        "or [lint] in the nearest choreo.toml, looked for from the file's folder upwards "
        "(for `-`, from the current folder).",
    )
    lint.add_argument("files", nargs="+", metavar="FILE", help="scenario files, or - for stdin")
    lint.add_argument(
        "--select",
        action="append",
        metavar="CODES",
        help="report only warnings whose code starts with one of these (comma-separated, "
        "e.g. L1,C235); replaces the configured selection. Errors are always reported",
    )
    lint.add_argument(
        "--ignore",
        action="append",
        default=[],
        metavar="CODES",
        help="do not report warnings whose code starts with one of these (comma-separated); "
        "adds to the configured ones",
    )
    add_fleet_option(lint)
    _add_output_options(lint)
    lint.set_defaults(handler=run_lint)


def add_fleet_option(parser: argparse.ArgumentParser) -> None:
    """`--fleet FILE`: robot model overrides (choreolang.fleet)."""
    parser.add_argument(
        "--fleet",
        metavar="FILE",
        help="a TOML file of robot models overriding or adding to the catalogue",
    )


def load_fleet_option(
    path: str | None,
) -> tuple[Mapping[str, RobotModel] | None, FileReport | None, bool]:
    """(models, the fleet file's report, ok): ok is False when the file cannot be read."""
    if path is None:
        return None, None, True
    from choreolang.cli import _read
    from choreolang.fleet import load_fleet
    from choreolang.pipeline import decode
    from choreolang.render import FileReport

    data = _read(path)
    if data is None:
        return None, None, False
    source, error = decode(path, data)
    if error is not None:
        return None, FileReport(source, (error,)), True
    fleet = load_fleet(source)
    return fleet.models, FileReport(source, fleet.diagnostics), True


def run_lint(args: argparse.Namespace) -> int:
    """The `lint` handler."""
    from choreolang.cli import EXIT_ERRORS, EXIT_OK, EXIT_USAGE, STDIN, _emit, _read
    from choreolang.config import ConfigError, load_config
    from choreolang.lint import CodeSelectionError, code_prefixes
    from choreolang.render import FileReport

    try:
        select = code_prefixes(args.select) if args.select is not None else None
        ignore = code_prefixes(args.ignore)
    except CodeSelectionError as error:
        print(f"choreo lint: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    models, fleet_report, fleet_ok = load_fleet_option(args.fleet)
    reports: list[FileReport] = [fleet_report] if fleet_report and fleet_report.diagnostics else []
    failed = not fleet_ok
    configs: dict[Path, LintConfig] = {}
    for path in args.files:
        folder = Path.cwd() if path == STDIN else Path(path).parent
        try:
            if folder not in configs:
                configs[folder] = load_config(folder)
        except ConfigError as error:
            print(f"choreo lint: error: {error}", file=sys.stderr)
            return EXIT_USAGE
        data = _read(path)
        if data is None:
            failed = True
            continue
        selection = configs[folder].selection(select, ignore)
        result = _lint_one("<stdin>" if path == STDIN else path, data, models, selection)
        failed |= any(d.code.startswith("E") for d in result.diagnostics)
        reports.append(FileReport(result.source, result.diagnostics))
    _emit(reports, args.format, args.color, sys.stdout)
    if failed:
        return EXIT_USAGE
    return EXIT_ERRORS if any(d.is_error for r in reports for d in r.diagnostics) else EXIT_OK


def _lint_one(
    name: str, data: bytes, models: Mapping[str, RobotModel] | None, selection: Selection
) -> CheckResult:
    """Lint one file; an exception inside choreo becomes an E001 diagnostic, not a traceback."""
    from choreolang.cli import guarded
    from choreolang.lint import lint_bytes

    return guarded(name, data, lambda: lint_bytes(name, data, models, selection))
