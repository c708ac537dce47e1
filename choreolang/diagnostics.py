"""The one diagnostic model: a code, a severity, a one-line message, spans, a hint and notes.

Stages return diagnostics; only the CLI (and the language server) render them. Every code is
registered once in `choreolang.codes`; a diagnostic is made from its code (`code.at(span, ...)`)
so that its severity and documentation can never disagree with the registry.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from enum import Enum

from choreolang.source import Span


class Severity(Enum):
    """How bad a diagnostic is; errors make `check` exit 1."""

    ERROR = "error"
    WARNING = "warning"
    INFO = "info"


@dataclass(frozen=True)
class Label:
    """A secondary span with a short message, shown under the source line."""

    span: Span
    message: str = ""


@dataclass(frozen=True)
class Diagnostic:
    """One finding about a source text."""

    code: str
    severity: Severity
    message: str
    span: Span
    label: str = ""
    hint: str | None = None
    labels: tuple[Label, ...] = ()
    notes: tuple[str, ...] = ()

    @property
    def is_error(self) -> bool:
        """True for errors."""
        return self.severity is Severity.ERROR


@dataclass(frozen=True)
class Code:
    """A registered diagnostic code: the stable identity of one kind of finding."""

    code: str
    name: str
    severity: Severity
    summary: str
    explanation: str = ""
    bad_example: str = ""
    good_example: str = ""

    def at(
        self,
        span: Span,
        message: str,
        *,
        label: str = "",
        hint: str | None = None,
        labels: Iterable[Label] = (),
        notes: Iterable[str] = (),
    ) -> Diagnostic:
        """A diagnostic of this code at `span`."""
        return Diagnostic(
            code=self.code,
            severity=self.severity,
            message=message,
            span=span,
            label=label,
            hint=hint,
            labels=tuple(labels),
            notes=tuple(notes),
        )


def sort_key(diagnostic: Diagnostic) -> tuple[int, int, str]:
    """Source order: by position, then by code."""
    return (diagnostic.span.start, diagnostic.span.end, diagnostic.code)


def count_by_severity(diagnostics: Iterable[Diagnostic]) -> dict[Severity, int]:
    """How many diagnostics there are of each severity."""
    counts = dict.fromkeys(Severity, 0)
    for d in diagnostics:
        counts[d.severity] += 1
    return counts
