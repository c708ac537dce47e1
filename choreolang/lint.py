"""`choreo lint`: everything `choreo check` reports, plus the style rules (L1xx–L3xx).

Which warnings are shown is a `Selection` of code prefixes (`--select`/`--ignore`, or the
`[tool.choreo.lint]` configuration, see choreolang.config). Errors are always shown: a
selection can quieten advice, never hide a scenario that cannot run.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from choreolang import codes, timeline
from choreolang.checker import make_context
from choreolang.diagnostics import Diagnostic, sort_key
from choreolang.models import RobotModel
from choreolang.pipeline import CheckResult, check_source, decode
from choreolang.rules import Stage, rules_of
from choreolang.source import SourceFile

_PREFIX = re.compile(r"[A-Z][0-9]{0,3}")


class CodeSelectionError(ValueError):
    """A `--select`/`--ignore` item that names no registered code."""


def code_prefixes(items: Iterable[str]) -> tuple[str, ...]:
    """Validated code prefixes from items such as `L1`, `C235` or `L101,L102`.

    Raises CodeSelectionError for anything that is no registered code's prefix.
    """
    prefixes: list[str] = []
    for item in items:
        for part in item.split(","):
            prefix = part.strip().upper()
            if not prefix:
                continue
            if not _PREFIX.fullmatch(prefix) or not any(
                c.startswith(prefix) for c in codes.REGISTRY
            ):
                raise CodeSelectionError(
                    f"`{part.strip()}` is not a diagnostic code or a prefix of one "
                    "(e.g. `L`, `L1`, `L101`, `C235`)"
                )
            prefixes.append(prefix)
    return tuple(prefixes)


@dataclass(frozen=True)
class Selection:
    """Which warnings to report: those matching `select` (all when empty), minus `ignore`."""

    select: tuple[str, ...] = ()
    ignore: tuple[str, ...] = ()

    def allows(self, diagnostic: Diagnostic) -> bool:
        """True when the diagnostic is reported; errors always are."""
        if diagnostic.is_error:
            return True
        code = diagnostic.code
        if self.select and not any(code.startswith(p) for p in self.select):
            return False
        return not any(code.startswith(p) for p in self.ignore)


def style_diagnostics(
    source: SourceFile, result: CheckResult, models: Mapping[str, RobotModel] | None = None
) -> list[Diagnostic]:
    """The style rules' diagnostics for a checked file (none when it did not parse)."""
    program = result.program
    if program is None:
        return []
    show, structure = timeline.build(program)
    context = make_context(source, program, show, structure, models)
    return [d for rule in rules_of(Stage.STYLE) for d in rule.run(context)]


def lint_source(
    source: SourceFile,
    models: Mapping[str, RobotModel] | None = None,
    selection: Selection | None = None,
) -> CheckResult:
    """Check `source` and run the style rules; the selected diagnostics in source order."""
    result = check_source(source, models)
    found = list(result.diagnostics) + style_diagnostics(source, result, models)
    chosen = selection or Selection()
    kept = tuple(sorted((d for d in found if chosen.allows(d)), key=sort_key))
    return CheckResult(source, result.program, kept)


def lint_bytes(
    name: str,
    data: bytes,
    models: Mapping[str, RobotModel] | None = None,
    selection: Selection | None = None,
) -> CheckResult:
    """Decode, then lint; undecodable input stops after its P001."""
    source, error = decode(name, data)
    if error is not None:
        return CheckResult(source, None, (error,))
    return lint_source(source, models, selection)
