"""The show's timeline as a table: per formation, each instruction's start, end and duration.

So a choreographer can time the show against music (`choreo compile --timeline`). Rows come
from the compiler; this module only formats them (rich is imported when rendering).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from rich.console import Console


@dataclass(frozen=True)
class TimelineRow:
    """One instruction on one formation's timeline."""

    unit: int
    formation: str
    line: int
    source: str
    start_s: float
    end_s: float

    @property
    def duration_s(self) -> float:
        """How long the instruction takes (0 for `say`, `speed`, ...)."""
        return self.end_s - self.start_s


def clock(seconds: float) -> str:
    """`m:ss.s`, as a choreographer reads a music player."""
    tenths = round(seconds * 10)
    minutes, tenths = divmod(tenths, 600)
    return f"{minutes}:{tenths / 10:04.1f}"


def render_timeline(rows: Sequence[TimelineRow], console: Console, title: str = "") -> None:
    """Print the timeline: one section per formation, in the order they start."""
    from rich.table import Table

    table = Table(title=title or None, title_justify="left", show_edge=False, pad_edge=False)
    table.add_column("formation", no_wrap=True)
    table.add_column("line", justify="right")
    table.add_column("instruction")
    table.add_column("start", justify="right")
    table.add_column("end", justify="right")
    table.add_column("duration", justify="right")
    previous = None
    for row in sorted(rows, key=lambda r: (r.unit, r.start_s, r.line)):
        if previous is not None and row.unit != previous:
            table.add_section()
        label = row.formation if row.unit != previous else ""
        previous = row.unit
        table.add_row(
            label,
            str(row.line),
            row.source,
            clock(row.start_s),
            clock(row.end_s),
            f"{row.duration_s:.1f} s",
        )
    console.print(table)


def timeline_text(rows: Sequence[TimelineRow]) -> str:
    """The timeline as plain tab-separated text (one row per line), for files and tests."""
    out = ["formation\tline\tinstruction\tstart_s\tend_s\tduration_s"]
    for row in sorted(rows, key=lambda r: (r.unit, r.start_s, r.line)):
        out.append(
            f"{row.formation}\t{row.line}\t{row.source}\t{row.start_s:.2f}\t{row.end_s:.2f}\t"
            f"{row.duration_s:.2f}"
        )
    return "\n".join(out) + "\n"
