"""`choreo simulate`'s summary says how the run ended when it did not end by settling."""

from __future__ import annotations

from pathlib import Path

import pytest
from choreo_runtime import Plan, load_plan

from choreolang import cli_simulate
from choreolang.pipeline import check_bytes
from choreolang.sim import SimConfig, SimResult, simulate

SCENARIO = b"robots R1 R2\nrow R1,R2 0 1.6\nmove 2 0\n"


@pytest.fixture(scope="module")
def plan() -> Plan:
    compiled = check_bytes("s.choreo", SCENARIO).compiled
    assert compiled is not None and compiled.plan is not None
    return load_plan(compiled.plan)


def _first_line(result: SimResult, capsys: pytest.CaptureFixture[str]) -> str:
    cli_simulate._summary(result, Path("out"), "")
    return capsys.readouterr().out.splitlines()[0]


def test_a_settled_run_says_nothing_more(plan: Plan, capsys: pytest.CaptureFixture[str]) -> None:
    result = simulate(plan, seed=1)
    assert result.metrics["run"]["ended"] == "settled"
    line = _first_line(result, capsys)
    assert line.startswith("simulated ") and "ended" not in line


def test_an_overtime_run_says_so(plan: Plan, capsys: pytest.CaptureFixture[str]) -> None:
    # no time to settle after the plan's end: the run ends `overtime` right there
    result = simulate(plan, seed=1, config=SimConfig(settle_s=0.0, max_overtime_s=0.0))
    assert result.metrics["run"]["ended"] == "overtime"
    line = _first_line(result, capsys)
    assert "s (ended overtime: the robots had not settled 0 s after the plan's end) in " in line
