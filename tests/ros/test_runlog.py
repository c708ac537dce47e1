"""The run log keeps a step line every 0.1 s, every step that carries events, and reads back."""

from __future__ import annotations

import json
import math

import pytest
from choreo_ros.runlog import RunLog, read_run_log
from choreo_runtime.control import VelocityCommand
from choreo_runtime.robot import StepRecord
from choreo_runtime.safety import RuntimeEvent, SafetyState


def record(t: float, events=()) -> StepRecord:
    return StepRecord(
        t,
        t - 1.0,
        "running",
        (t, 0.0, 0.0),
        (t - 0.01, 0.02, 0.0),
        VelocityCommand(0.5, 0.1),
        VelocityCommand(0.0, 0.0) if events else VelocityCommand(0.5, 0.1),
        SafetyState(
            stop_front=bool(events), nearest_front_m=0.4 if events else math.inf, front_limit_m=0.75
        ),
        bool(events),
        tuple(events),
    )


def test_steps_are_logged_at_10_hz_and_no_event_is_thinned_out(tmp_path):
    path = tmp_path / "logs" / "R1.jsonl"
    log = RunLog(str(path), {"role": "R1", "plan_digest": "sha256:00"})
    say = RuntimeEvent(1.05, "say", "Obstacle is too close, I have to stop", "safety")
    written = [log.step(record(1.0 + 0.05 * k, [say] if k == 1 else ())) for k in range(40)]
    log.note(2.0, "operator command", command="pause")
    log.close()
    assert sum(written) == 21  # 20 at 10 Hz over 2 s of 20 Hz steps, plus the one with the event
    contents = read_run_log(str(path))
    assert contents.header["role"] == "R1" and contents.header["version"] == 1
    assert contents.events() == [
        {"t": 1.05, "kind": "say", "text": say.text, "source": "safety", "line": None}
    ]
    step = contents.steps[1]
    assert step["blocked"] and step["command"] == [0.0, 0.0] and step["desired"] == [0.5, 0.1]
    assert step["held"] is False
    assert step["safety"]["stop_front"] and step["safety"]["nearest_front_m"] == 0.4
    assert contents.steps[0]["safety"]["nearest_front_m"] is None  # inf has no JSON
    assert contents.notes[-1]["command"] == "pause"
    for line in path.read_text().splitlines():
        json.loads(line)  # every line is strict JSON


def test_a_line_cut_short_by_a_crash_is_ignored_but_a_broken_middle_is_not(tmp_path):
    path = tmp_path / "R1.jsonl"
    log = RunLog(str(path), {"role": "R1"})
    log.step(record(1.0))
    log.close()
    with open(path, "a") as handle:
        handle.write('{"kind": "step", "t": 1.1, "pla')
    assert len(read_run_log(str(path)).steps) == 1
    lines = path.read_text().splitlines()
    path.write_text("\n".join([lines[0], "garbage", lines[1]]) + "\n")
    with pytest.raises(ValueError, match=r"R1.jsonl:2: not a JSON line"):
        read_run_log(str(path))


def test_a_file_that_is_not_a_run_log_is_named(tmp_path):
    path = tmp_path / "plan.json"
    path.write_text('{"format": "choreo-plan"}\n')
    with pytest.raises(ValueError, match="not a choreo run log"):
        read_run_log(str(path))
