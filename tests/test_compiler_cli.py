"""`choreo compile` as a user runs it: writes the plan, refuses where check errs, the timeline."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from choreo_runtime import canonical_bytes, load_plan

from choreolang.pipeline import check_bytes
from tests.compiler_support import EXAMPLES, GOLDEN
from tests.conftest import run_cli as run

GOOD = EXAMPLES / "thesis-7.1.choreo"


def test_compile_writes_the_golden_plan(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    target = tmp_path / "plan.json"
    code, out, err = run(["compile", str(GOOD), "-o", str(target)], capsys)
    assert target.read_bytes() == (GOLDEN / "thesis-7.1.plan.json").read_bytes()
    plan = load_plan(str(target))
    assert plan.duration > 0
    # stdout stays empty; one line on stderr says what was written
    assert (code, out) == (0, "")
    assert err == f"wrote {target}: 2 robots, {plan.duration:.1f} s, plan {plan.digest[:19]}…\n"
    # ... but not in the machine formats
    code, out, err = run(["compile", str(GOOD), "-o", str(target), "--format", "short"], capsys)
    assert (code, out, err) == (0, "", "")


def test_compile_refuses_where_check_reports_an_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    source = tmp_path / "bad.choreo"
    source.write_text("robots R1 R2\nrow R1,R2 0 1.2\nmove -2 0\n", "utf-8")
    target = tmp_path / "plan.json"
    code, out, _ = run(["compile", str(source), "-o", str(target), "--format", "short"], capsys)
    assert code == 1
    assert "error[C240]" in out
    assert not target.exists()


def test_compile_time_infeasibility_shows_in_check_on_its_line(
    capsys: pytest.CaptureFixture[str],
) -> None:
    text = b"robots R1 R2 R3\nrow R1,R2,R3 0 2\nmove 2 0\ncolumn R1;R2;R3 2 0\nmove 1 0\n"
    result = check_bytes("t.choreo", text)
    [d] = [d for d in result.diagnostics if d.code.startswith("C4")]
    assert d.code == "C404" and result.source.position(d.span.start).line == 4
    code, out, _ = run(["compile", "-", "-o", "-", "--format", "short"], capsys, stdin=text)
    assert code == 1 and out == ""


def test_plan_to_stdout_and_warnings_to_stderr(capsys: pytest.CaptureFixture[str]) -> None:
    text = b"robots R1 R2\nrow R1,R2 0 3\nmove 3 0\nmove 3 90\nmove 3 0\n"
    code, out, err = run(["compile", "-", "-o", "-", "--format", "short"], capsys, stdin=text)
    assert code == 0
    assert "warning[C401]" in err
    plan = json.loads(out)
    assert plan["format"] == "choreo-plan" and load_plan(out.encode()).digest == plan["digest"]


def test_thesis_leader(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    target = tmp_path / "thesis.json"
    code, out, _ = run(["compile", str(GOOD), "-o", str(target), "--leader", "thesis"], capsys)
    assert code == 0
    # what is verified is the plan written: the thesis leader's, above sim2d's limits at the
    # corners (information, so the plan is written)
    assert "info[V301]" in out
    plan = json.loads(target.read_text("utf-8"))
    assert plan["meta"] == {"leader": "thesis"}
    assert canonical_bytes(plan) != (GOLDEN / "thesis-7.1.plan.json").read_bytes()


def test_timeline_table(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(
        ["compile", str(EXAMPLES / "thesis-7.2.choreo"), "--timeline", "--color", "never"], capsys
    )
    assert code == 0
    lines = out.splitlines()
    assert lines[0].startswith(f"{EXAMPLES / 'thesis-7.2.choreo'}: ")
    assert any("group1" in line and "move 1 30 group1" in line for line in lines)
    assert any(line.split("│")[0].strip() == "all robots" for line in lines if "│" in line)
    # every row has a start, an end and a duration
    rows = [line for line in lines if "move " in line or "circle " in line]
    assert rows and all(line.rstrip().endswith(" s") for line in rows)


def test_nothing_to_do_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run(["compile", str(GOOD)], capsys)
    assert code == 2 and "nothing to do" in err


def test_unreadable_file_is_a_usage_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, _, err = run(["compile", str(tmp_path / "missing.choreo"), "-o", "-"], capsys)
    assert code == 2 and "cannot read" in err


def test_unwritable_output_is_a_usage_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, _, err = run(
        ["compile", str(GOOD), "-o", str(tmp_path / "no" / "such" / "dir.json")], capsys
    )
    assert code == 2 and "cannot write" in err
