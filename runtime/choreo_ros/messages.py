"""The JSON carried in std_msgs/String on /sync, the state broadcast and the operator topics.

std_msgs/String keeps the thesis's message type on /sync and needs no generated message
packages, so a Melodic robot, rostopic and any relay (nimbro_network) handle it as it is.
Decoding never trusts the wire: a malformed message raises `MessageError` saying what is
wrong, and the node drops it with a log line instead of crashing.
"""

from __future__ import annotations

import json
import math
from typing import Any, Dict, List, Optional, Sequence

from choreo_runtime.robot import OPERATOR_COMMANDS, OperatorCommand, RobotState
from choreo_runtime.sync import Echo, SyncMessage, is_protocol_version


class MessageError(ValueError):
    """A message on a choreo topic that cannot be decoded."""


def _dumps(obj: Dict[str, Any]) -> str:
    # allow_nan=False: a NaN on the wire would only move the problem to the receiver.
    return json.dumps(obj, separators=(",", ":"), allow_nan=False)


def _object(text: str, what: str) -> Dict[str, Any]:
    try:
        obj = json.loads(text)
    except ValueError as exc:
        raise MessageError("{} is not JSON: {}".format(what, exc)) from None
    if not isinstance(obj, dict):
        raise MessageError("{} must be a JSON object, got {}".format(what, type(obj).__name__))
    return obj


def _number(obj: Dict[str, Any], key: str, what: str, optional: bool = False) -> Optional[float]:
    value = obj.get(key)
    if value is None and optional:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise MessageError("{}: {!r} must be a number, got {!r}".format(what, key, value))
    if not math.isfinite(value):
        raise MessageError("{}: {!r} must be finite, got {!r}".format(what, key, value))
    return float(value)


def _text(obj: Dict[str, Any], key: str, what: str, optional: bool = False) -> Optional[str]:
    value = obj.get(key)
    if value is None and optional:
        return None
    if not isinstance(value, str):
        raise MessageError("{}: {!r} must be a string, got {!r}".format(what, key, value))
    return value


def _pose(value: Any, key: str, what: str) -> Optional[tuple]:
    if value is None:
        return None
    if (
        not isinstance(value, list)
        or len(value) != 3
        or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
    ):
        raise MessageError("{}: {!r} must be [x, y, theta], got {!r}".format(what, key, value))
    return (float(value[0]), float(value[1]), float(value[2]))


def _list_pose(pose: Optional[Sequence[float]]) -> Optional[List[float]]:
    return None if pose is None else [float(v) for v in pose]


# --- /sync ---------------------------------------------------------------------------------


def sync_to_json(msg: SyncMessage) -> str:
    """The wire form of a `SyncMessage`."""
    return _dumps(
        {
            "sender": msg.sender,
            "sent_at": msg.sent_at_s,
            "digest": msg.digest,
            "echoes": [[e.role, e.sent_at_s, e.received_at_s] for e in msg.echoes],
            "proposal": msg.proposal_s,
            "refusal": msg.refusal,
            "started": msg.started,
            "protocol": msg.protocol,
        }
    )


def sync_from_json(text: str) -> SyncMessage:
    """A `SyncMessage` from its wire form; MessageError if it is not one."""
    what = "sync message"
    obj = _object(text, what)
    echoes = obj.get("echoes", [])
    if not isinstance(echoes, list):
        raise MessageError("{}: 'echoes' must be a list, got {!r}".format(what, echoes))
    parsed = []
    for echo in echoes:
        if (
            not isinstance(echo, list)
            or len(echo) != 3
            or not isinstance(echo[0], str)
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in echo[1:])
        ):
            raise MessageError(
                "{}: an echo must be [role, sent_at, received_at], got {!r}".format(what, echo)
            )
        parsed.append(Echo(echo[0], float(echo[1]), float(echo[2])))
    started = obj.get("started", False)
    if not isinstance(started, bool):
        raise MessageError("{}: 'started' must be true or false, got {!r}".format(what, started))
    # Absent from the messages of runtimes from before the field: protocol version 1.
    protocol = obj.get("protocol")
    if protocol is None:
        protocol = 1
    if not is_protocol_version(protocol):
        raise MessageError(
            "{}: 'protocol' must be a version number >= 1, got {!r}".format(what, protocol)
        )
    sender = _text(obj, "sender", what)
    sent_at = _number(obj, "sent_at", what)
    digest = _text(obj, "digest", what)
    assert sender is not None and sent_at is not None and digest is not None
    return SyncMessage(
        sender,
        sent_at,
        digest,
        tuple(parsed),
        _number(obj, "proposal", what, optional=True),
        _text(obj, "refusal", what, optional=True),
        started,
        protocol,
    )


# --- the state broadcast -------------------------------------------------------------------


def state_to_json(state: RobotState) -> str:
    """The wire form of a `RobotState`."""
    return _dumps(
        {
            "role": state.role,
            "t": state.t_s,
            "pose": _list_pose(state.pose),
            "plan_time": state.plan_time_s,
            "on_plan": state.on_plan,
            "safety": state.safety,
            "mode": state.mode,
            "reason": state.reason,
            "plan_pose": _list_pose(state.plan_pose),
            "pose_t": state.pose_t_s,
            "hold_from": state.hold_from_s,
            "resume_at": state.resume_at_s,
        }
    )


def state_from_json(text: str) -> RobotState:
    """A `RobotState` from its wire form; MessageError if it is not one."""
    what = "state message"
    obj = _object(text, what)
    on_plan = obj.get("on_plan")
    if not isinstance(on_plan, bool):
        raise MessageError("{}: 'on_plan' must be true or false, got {!r}".format(what, on_plan))
    role = _text(obj, "role", what)
    t = _number(obj, "t", what)
    safety = _text(obj, "safety", what)
    mode = _text(obj, "mode", what)
    assert role is not None and t is not None and safety is not None and mode is not None
    return RobotState(
        role,
        t,
        _pose(obj.get("pose"), "pose", what),
        _number(obj, "plan_time", what, optional=True),
        on_plan,
        safety,
        mode,
        _text(obj, "reason", what, optional=True),
        _pose(obj.get("plan_pose"), "plan_pose", what),
        _number(obj, "pose_t", what, optional=True),
        # Absent from the messages of runtimes without the formation hold.
        _number(obj, "hold_from", what, optional=True),
        _number(obj, "resume_at", what, optional=True),
    )


# --- operator commands ---------------------------------------------------------------------


def operator_to_text(kind: str, at_s: Optional[float] = None) -> str:
    """The wire form of an operator command: the bare word, or JSON when it carries `at_s`."""
    if kind not in OPERATOR_COMMANDS:
        raise MessageError(
            "unknown operator command {!r}: expected one of {}".format(
                kind, ", ".join(OPERATOR_COMMANDS)
            )
        )
    if at_s is None:
        return kind
    return _dumps({"command": kind, "at": at_s})


def operator_from_text(text: str) -> OperatorCommand:
    """An `OperatorCommand` from "pause" (and the like) or {"command": "pause", "at": t}."""
    word = text.strip()
    if word.startswith("{"):
        what = "operator command"
        obj = _object(word, what)
        kind = _text(obj, "command", what)
        at = _number(obj, "at", what, optional=True)
    else:
        kind, at = word.lower(), None
    if kind not in OPERATOR_COMMANDS:
        raise MessageError(
            "unknown operator command {!r}: expected one of {}".format(
                kind, ", ".join(OPERATOR_COMMANDS)
            )
        )
    return OperatorCommand(kind, at)
