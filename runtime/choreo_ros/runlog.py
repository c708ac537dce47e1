"""The run log: one JSON object per line, per robot, so that nothing about a run is lost.

Line 1 is the header (`"kind": "header"`: format, version, role, robot, plan digest, controller,
plan origin, sound backend, …). Then `"kind": "step"` lines at 10 Hz — plan time, mode, slot,
pose, the follower's wish and the command sent, the safety state, whether an obstacle held the
robot back (`blocked`) and whether the plan clock stood for a formation hold (`held`) — and
*every* step that carries events, whatever the rate, so no event is ever thinned out.
`"kind": "note"` lines record what the node saw besides (operator commands, dropped messages).
Lines are flushed as they are written: a robot that loses power keeps its log up to the last
0.1 s.

Infinite distances (an empty stop lane) are written as null: JSON has no infinity.
"""

from __future__ import annotations

import json
import math
import os
import threading
from dataclasses import dataclass
from typing import Any, Dict, List, Optional, Sequence

from choreo_runtime.robot import StepRecord

RUN_LOG_FORMAT = "choreo-run-log"
RUN_LOG_VERSION = 1


def _num(value: float) -> Optional[float]:
    return float(value) if math.isfinite(value) else None


def _pose(pose: Optional[Sequence[float]]) -> Optional[List[float]]:
    return None if pose is None else [float(v) for v in pose]


def record_to_dict(record: StepRecord) -> Dict[str, Any]:
    """A `StepRecord` as the JSON object of a step line."""
    s = record.safety
    return {
        "kind": "step",
        "t": record.t_s,
        "plan_time": record.plan_time_s,
        "mode": record.mode,
        "slot": _pose(record.slot),
        "pose": _pose(record.pose),
        "desired": [record.desired.v_m_s, record.desired.omega_rad_s],
        "command": [record.command.v_m_s, record.command.omega_rad_s],
        "safety": {
            "label": s.label,
            "stop_front": s.stop_front,
            "stop_rear": s.stop_rear,
            "nearest_front_m": _num(s.nearest_front_m),
            "nearest_rear_m": _num(s.nearest_rear_m),
            "front_limit_m": _num(s.front_limit_m),
            "rear_limit_m": _num(s.rear_limit_m),
        },
        "blocked": record.blocked,
        "held": record.held,
        "events": [
            {"t": e.t_s, "kind": e.kind, "text": e.text, "source": e.source, "line": e.line}
            for e in record.events
        ],
    }


class RunLog:
    """Writes one robot's run log to `path` (its directory is created)."""

    def __init__(self, path: str, header: Dict[str, Any], period_s: float = 0.1) -> None:
        directory = os.path.dirname(os.path.abspath(path))
        os.makedirs(directory, exist_ok=True)
        self.path = path
        self.period_s = period_s
        self._last_step_s: Optional[float] = None
        self._lock = threading.Lock()  # the node's control loop and its shutdown hook write
        # Line-buffered and held open for the run: every line reaches the file as it is written.
        self._file = open(path, "w", encoding="utf-8", buffering=1)  # noqa: SIM115
        line = dict(header)
        line.update(kind="header", format=RUN_LOG_FORMAT, version=RUN_LOG_VERSION)
        self._write(line)

    def _write(self, obj: Dict[str, Any]) -> None:
        line = json.dumps(obj, ensure_ascii=False, allow_nan=False) + "\n"
        with self._lock:
            if not self._file.closed:
                self._file.write(line)

    def step(self, record: StepRecord, sync_status: Optional[str] = None) -> bool:
        """Log `record` if 0.1 s have passed since the last step line or it carries events;
        whether it was written. `sync_status` (while waiting) says what the start waits for."""
        due = self._last_step_s is None or record.t_s - self._last_step_s >= 0.9 * self.period_s
        if not due and not record.events:
            return False
        if due:
            self._last_step_s = record.t_s
        line = record_to_dict(record)
        if sync_status is not None:
            line["sync"] = sync_status
        self._write(line)
        return True

    def note(self, t_s: Optional[float], text: str, **fields: Any) -> None:
        """A line about something other than a control step."""
        self._write(dict({"kind": "note", "t": t_s, "text": text}, **fields))

    def close(self) -> None:
        """Flush and close the file (further writes are ignored)."""
        with self._lock:
            if not self._file.closed:
                self._file.close()


@dataclass(frozen=True)
class RunLogContents:
    """A run log read back: the header, the step lines and the note lines, in order."""

    header: Dict[str, Any]
    steps: List[Dict[str, Any]]
    notes: List[Dict[str, Any]]

    def events(self) -> List[Dict[str, Any]]:
        """Every event of the run, in order."""
        return [event for step in self.steps for event in step["events"]]


def read_run_log(path: str) -> RunLogContents:
    """Read a run log; ValueError naming the line if it is not one. A last line cut short by
    a crash is ignored."""
    with open(path, encoding="utf-8") as handle:
        lines = handle.read().split("\n")
    objects = []
    for number, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            objects.append(json.loads(line))
        except ValueError:
            if number == len(lines) or (number == len(lines) - 1 and not lines[-1]):
                break  # the line being written when the robot stopped
            raise ValueError("{}:{}: not a JSON line".format(path, number)) from None
    if not objects or objects[0].get("kind") != "header":
        raise ValueError("{}: not a choreo run log (no header line)".format(path))
    if objects[0].get("format") != RUN_LOG_FORMAT:
        raise ValueError(
            "{}: format is {!r}, expected {!r}".format(
                path, objects[0].get("format"), RUN_LOG_FORMAT
            )
        )
    steps = [o for o in objects[1:] if o.get("kind") == "step"]
    notes = [o for o in objects[1:] if o.get("kind") == "note"]
    return RunLogContents(objects[0], steps, notes)
