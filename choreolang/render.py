"""Render diagnostics for people (`human`), for tools (`short`, `json`) and for CI (`github`).

Line and column are worked out here, from the spans, and nowhere else. Columns are 1-based and
count characters; `end_line`/`end_column` point just past the span's last character.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from enum import Enum
from typing import TYPE_CHECKING, Any

from choreolang.diagnostics import Diagnostic, Severity, count_by_severity
from choreolang.source import Position, SourceFile, Span

if TYPE_CHECKING:  # rich is imported only when rendering for people
    from rich.console import Console
    from rich.text import Text


class OutputFormat(Enum):
    """The values of `--format`."""

    HUMAN = "human"
    SHORT = "short"
    JSON = "json"
    GITHUB = "github"


@dataclass(frozen=True)
class FileReport:
    """The diagnostics found in one source file."""

    source: SourceFile
    diagnostics: tuple[Diagnostic, ...]


def _range(source: SourceFile, span: Span) -> tuple[Position, Position]:
    return source.position(span.start), source.position(span.end)


# ---------------------------------------------------------------------------- machine formats


def render_short(report: FileReport) -> str:
    """`file:line:col: severity[CODE]: message`, one line each."""
    out = []
    for d in report.diagnostics:
        start = report.source.position(d.span.start)
        out.append(
            f"{report.source.name}:{start.line}:{start.column}: "
            f"{d.severity.value}[{d.code}]: {d.message}\n"
        )
    return "".join(out)


def json_object(report: FileReport, d: Diagnostic) -> dict[str, Any]:
    """One diagnostic as the JSON object of design §4 (exactly these keys)."""
    start, end = _range(report.source, d.span)
    return {
        "file": report.source.name,
        "line": start.line,
        "column": start.column,
        "end_line": end.line,
        "end_column": end.column,
        "code": d.code,
        "severity": d.severity.value,
        "message": d.message,
        "hint": d.hint,
    }


def render_json(reports: Iterable[FileReport]) -> str:
    """One JSON array with every diagnostic of every file."""
    objects = [json_object(r, d) for r in reports for d in r.diagnostics]
    return json.dumps(objects, indent=2, ensure_ascii=False) + "\n"


_GITHUB_COMMAND = {Severity.ERROR: "error", Severity.WARNING: "warning", Severity.INFO: "notice"}


def _gh_escape(value: str, *, prop: bool) -> str:
    value = value.replace("%", "%25").replace("\r", "%0D").replace("\n", "%0A")
    if prop:
        value = value.replace(":", "%3A").replace(",", "%2C")
    return value


def render_github(report: FileReport) -> str:
    """GitHub Actions workflow commands: `::error file=…,line=…,col=…::message`."""
    out = []
    for d in report.diagnostics:
        start, end = _range(report.source, d.span)
        props = ",".join(
            [
                f"file={_gh_escape(report.source.name, prop=True)}",
                f"line={start.line}",
                f"col={start.column}",
                f"endLine={end.line}",
                f"endColumn={end.column}",
                f"title={d.code}",
            ]
        )
        message = d.message + (f" (hint: {d.hint})" if d.hint else "")
        out.append(f"::{_GITHUB_COMMAND[d.severity]} {props}::{_gh_escape(message, prop=False)}\n")
    return "".join(out)


# ---------------------------------------------------------------------------- for people

_STYLE = {Severity.ERROR: "bold red", Severity.WARNING: "bold yellow", Severity.INFO: "bold cyan"}


def render_human(report: FileReport, console: Console) -> None:
    """Each diagnostic with its source line, a caret span under the exact token and the hint."""
    for d in report.diagnostics:
        console.print(_human_diagnostic(report.source, d), soft_wrap=True)


def _human_diagnostic(source: SourceFile, d: Diagnostic) -> Text:
    from rich.text import Text

    style = _STYLE[d.severity]
    start = source.position(d.span.start)
    marks = [(d.span, d.label, True)] + [(lab.span, lab.message, False) for lab in d.labels]
    lines = sorted({source.position(span.start).line for span, _, _ in marks})
    gutter = len(str(max(lines)))
    pad = " " * gutter

    text = Text()
    text.append(f"{d.severity.value}[{d.code}]", style)
    text.append(f": {d.message}\n", "bold")
    text.append(f"{pad}--> ", "blue")
    text.append(f"{source.name}:{start.line}:{start.column}\n")
    text.append(f"{pad} |\n", "blue")
    previous = None
    for line in lines:
        if previous is not None and line > previous + 1:
            text.append(f"{pad} ...\n", "blue")
        previous = line
        line_text = source.line_text(line).replace("\t", " ") if line <= source.line_count else ""
        text.append(f"{line:>{gutter}} | ", "blue")
        text.append(line_text + "\n")
        for span, message, primary in marks:
            if source.position(span.start).line != line:
                continue
            text.append(f"{pad} | ", "blue")
            text.append(_underline(source, line, line_text, span, message, primary), style)
            text.append("\n")
    text.append(f"{pad} |\n", "blue")
    if d.hint:
        text.append(f"{pad} = ", "blue")
        text.append("hint", "bold")
        text.append(f": {d.hint}\n")
    for note in d.notes:
        text.append(f"{pad} = ", "blue")
        text.append("note", "bold")
        text.append(f": {note}\n")
    return text


def _underline(
    source: SourceFile, line: int, line_text: str, span: Span, message: str, primary: bool
) -> str:
    from rich.cells import cell_len

    line_start = source.line_span(line).start
    first = span.start - line_start
    last = min(span.end - line_start, len(line_text))  # a span over several lines: this line
    indent = cell_len(line_text[:first])
    width = max(1, cell_len(line_text[first:last]))
    mark = ("^" if primary else "-") * width
    return " " * indent + mark + (f" {message}" if message else "")


def summary_line(reports: Sequence[FileReport]) -> tuple[str, str]:
    """The closing line (text, rich style) after all diagnostics."""
    counts = count_by_severity(d for r in reports for d in r.diagnostics)
    files = len(reports)
    noun = "file" if files == 1 else "files"
    errors, warnings = counts[Severity.ERROR], counts[Severity.WARNING]
    infos = counts[Severity.INFO]

    def plural(n: int, word: str) -> str:
        return f"{n} {word}{'' if n == 1 else 's'}"

    # Infos (e.g. V301: the thesis leader beyond a robot's limits) are no problems, but a
    # summary that hid them would read as if nothing had been said.
    notes = f" ({plural(infos, 'note')} above)" if infos else ""
    if not errors and not warnings:
        return f"checked {files} {noun}: no problems found{notes}", "bold green"
    found = f"{plural(errors, 'error')} and {plural(warnings, 'warning')}"
    return f"checked {files} {noun}: {found}{notes}", "bold red" if errors else "bold yellow"
