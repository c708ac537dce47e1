"""`choreo check --timeline`: the timelines after the diagnostics, the summary line last, and no
padding after a timeline's title."""

from __future__ import annotations

import json

import pytest

from tests.conftest import EXAMPLES
from tests.conftest import run_cli as run

FILES = [str(EXAMPLES / "thesis-7.1.choreo"), str(EXAMPLES / "triangle-arc.choreo")]


def test_summary_comes_after_the_timelines(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(["check", "--timeline", "--color", "never", *FILES], capsys)
    lines = out.splitlines()
    assert code == 0 and lines[-1] == "checked 2 files: no problems found"
    titles = [i for i, line in enumerate(lines) if line.endswith(".choreo: 13.9 s")]
    assert titles and titles[0] < len(lines) - 1
    assert sum("checked" in line for line in lines) == 1


def test_timeline_lines_carry_no_trailing_spaces(capsys: pytest.CaptureFixture[str]) -> None:
    for argv in (["check", "--timeline", *FILES], ["compile", "--timeline", FILES[1]]):
        _, out, _ = run([*argv[:1], "--color", "never", *argv[1:]], capsys)
        title = [line for line in out.splitlines() if ".choreo: " in line]
        assert title and all(line == line.rstrip() for line in title), argv


def test_without_timeline_the_summary_still_closes_the_output(
    capsys: pytest.CaptureFixture[str],
) -> None:
    code, out, _ = run(["check", "--color", "never", *FILES], capsys)
    assert code == 0 and out.splitlines() == ["checked 2 files: no problems found"]


@pytest.mark.parametrize(
    "argv",
    [["check", *FILES], ["compile", FILES[1]]],
    ids=["check", "compile"],
)
def test_with_json_diagnostics_the_timeline_goes_to_stderr(
    argv: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    """stdout stays one JSON document (it was the JSON, then the human table)."""
    code, out, err = run([argv[0], "--timeline", "--format", "json", *argv[1:]], capsys)
    assert code == 0
    assert json.loads(out) == []
    assert ".choreo: " in err and "duration" in err
