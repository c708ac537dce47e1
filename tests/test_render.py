"""Snapshot tests of every diagnostic format (tests/snapshots/, `--update-golden` rewrites)."""

from __future__ import annotations

from pathlib import Path

import pytest

from choreolang import render
from choreolang.diagnostics import Label
from choreolang.pipeline import check_bytes
from choreolang.render import FileReport
from choreolang.source import SourceFile, Span
from tests.conftest import Golden

HERE = Path(__file__).resolve().parent
CASE = HERE / "cases" / "snapshot-several-errors.choreo"
SNAPSHOTS = HERE / "snapshots"


def _report(path: Path = CASE) -> FileReport:
    result = check_bytes(f"cases/{path.name}", path.read_bytes())
    return FileReport(result.source, result.diagnostics)


def _human(report: FileReport) -> str:
    from rich.console import Console

    console = Console(record=True, width=100, no_color=True, force_terminal=False)
    with console.capture() as captured:
        render.render_human(report, console)
        text, _ = render.summary_line([report])
        console.print(text)
    return captured.get()


@pytest.mark.parametrize("fmt", ["human", "short", "json", "github"])
def test_snapshot(fmt: str, golden: Golden) -> None:
    report = _report()
    assert len(report.diagnostics) == 6
    rendered = {
        "human": lambda: _human(report),
        "short": lambda: render.render_short(report),
        "json": lambda: render.render_json([report]),
        "github": lambda: render.render_github(report),
    }[fmt]()
    golden.check(SNAPSHOTS / f"several-errors.{fmt}.txt", rendered)


def test_carets_sit_under_the_token_after_wide_characters() -> None:
    source = SourceFile("t.choreo", 'say "🤖🤖" R$\n')
    from choreolang import codes

    d = codes.BAD_NAME.at(Span(9, 11), "bad", label="here")
    out = _human(FileReport(source, (d,)))
    line, carets = [x for x in out.splitlines() if "|" in x][1:3]
    # the emoji are two cells wide each: the carets must still start under `R`
    assert carets.index("^") == line.index("R$") + 2


def test_secondary_labels_on_other_lines_are_shown_in_order() -> None:
    from choreolang import codes

    source = SourceFile("t.choreo", "robots A\nrow A 0 0\nmove 1 0\n")
    d = codes.DUPLICATE_ROBOTS.at(
        Span(19, 23), "primary", label="p", labels=[Label(Span(0, 6), "first")]
    )
    out = _human(FileReport(source, (d,)))
    assert out.index("1 | robots A") < out.index("------ first") < out.index("3 | move 1 0")
    assert "^^^^ p" in out
