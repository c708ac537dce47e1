"""Source text and spans: offsets everywhere, line and column only when rendering."""

from __future__ import annotations

import bisect
from dataclasses import dataclass, field
from functools import cached_property


@dataclass(frozen=True, slots=True, order=True)
class Span:
    """A half-open range [start, end) of character offsets into a source text."""

    start: int
    end: int

    def __post_init__(self) -> None:
        if not 0 <= self.start <= self.end:
            raise ValueError(f"bad span {self.start}..{self.end}")

    def cover(self, other: Span) -> Span:
        """The smallest span containing both."""
        return Span(min(self.start, other.start), max(self.end, other.end))

    def shifted(self, delta: int) -> Span:
        """The same span `delta` characters further on."""
        return Span(self.start + delta, self.end + delta)


@dataclass(frozen=True, slots=True)
class Position:
    """A 1-based line and column (columns count characters)."""

    line: int
    column: int


@dataclass(frozen=True)
class SourceFile:
    """A named source text. `name` is what diagnostics print (a path or `<stdin>`)."""

    name: str
    text: str
    _line_starts: tuple[int, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        starts = [0]
        find = self.text.find
        i = find("\n")
        while i >= 0:
            starts.append(i + 1)
            i = find("\n", i + 1)
        object.__setattr__(self, "_line_starts", tuple(starts))

    @property
    def line_count(self) -> int:
        """Number of lines; a final newline does not start another line."""
        n = len(self._line_starts)
        return n - 1 if self.text.endswith("\n") else n

    def position(self, offset: int) -> Position:
        """Line and column (1-based) of a character offset."""
        offset = max(0, min(offset, len(self.text)))
        index = bisect.bisect_right(self._line_starts, offset) - 1
        return Position(index + 1, offset - self._line_starts[index] + 1)

    def line_span(self, line: int) -> Span:
        """The span of line `line` (1-based) without its line break."""
        start = self._line_starts[line - 1]
        end = self._line_starts[line] - 1 if line < len(self._line_starts) else len(self.text)
        if end > start and self.text[end - 1] == "\r":
            end -= 1
        return Span(start, max(start, end))

    def line_text(self, line: int) -> str:
        """The text of line `line` (1-based) without its line break."""
        span = self.line_span(line)
        return self.text[span.start : span.end]

    @cached_property
    def lines(self) -> tuple[str, ...]:
        """Every line's text, without line breaks."""
        return tuple(self.line_text(n) for n in range(1, self.line_count + 1))
