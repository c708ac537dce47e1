"""The JSON on /sync, the state broadcast and the operator topics survives the trip, and a
malformed message is refused with a reason instead of crashing a node."""

from __future__ import annotations

import dataclasses
import json

import pytest
from choreo_ros.messages import (
    MessageError,
    operator_from_text,
    operator_to_text,
    state_from_json,
    state_to_json,
    sync_from_json,
    sync_to_json,
)
from choreo_runtime.robot import OperatorCommand, RobotState
from choreo_runtime.sync import PROTOCOL_VERSION, Echo, StartSync, SyncMessage, SyncPhase


def test_a_sync_message_round_trips_exactly():
    msg = SyncMessage(
        "R1",
        1718000000.123456789,
        "sha256:" + "ab" * 32,
        (Echo("R2", 1718000000.05, 1718000000.0712), Echo("R3", 17.5, 17.6)),
        1718000004.1,
        None,
        False,
    )
    assert sync_from_json(sync_to_json(msg)) == msg
    refusing = SyncMessage("R2", 3.0, "sha256:00", (), None, "R2 refuses to start: stopped", True)
    assert sync_from_json(sync_to_json(refusing)) == refusing
    assert json.loads(sync_to_json(msg))["protocol"] == PROTOCOL_VERSION
    later = dataclasses.replace(msg, protocol=PROTOCOL_VERSION + 1)
    assert sync_from_json(sync_to_json(later)) == later


# A /sync message exactly as a runtime from before the protocol field sent it.
OLD_SYNC = (
    '{"sender":"R3","sent_at":12.5,"digest":"sha256:' + "a" * 64 + '",'
    '"echoes":[["R1",12.41,12.43]],"proposal":null,"refusal":null,"started":false}'
)


def test_a_sync_message_without_a_protocol_is_version_1():
    old = sync_from_json(OLD_SYNC)
    assert old.protocol == 1 and old.sender == "R3" and old.echoes == (Echo("R1", 12.41, 12.43),)
    assert sync_from_json(OLD_SYNC[:-1] + ',"protocol":null}').protocol == 1


def test_a_robot_hearing_an_old_runtime_refuses_naming_it_and_its_version():
    sync = StartSync("R1", ["R1", "R2", "R3"], "sha256:" + "a" * 64)
    sync.poll(12.4)
    current = SyncMessage("R2", 12.45, "sha256:" + "a" * 64)
    sync.on_message(12.46, sync_from_json(sync_to_json(current)))
    assert sync.refusal is None
    sync.on_message(12.51, sync_from_json(OLD_SYNC))
    assert sync.phase == SyncPhase.REFUSED and sync.culprits == ("R3",)
    assert sync.refusal == (
        "runtime protocol mismatch: R3 runs a different runtime (protocol 1) than R1, R2 "
        f"(protocol {PROTOCOL_VERSION})"
    )


def test_a_state_round_trips_exactly():
    state = RobotState(
        "R1",
        12.5,
        (1.0, -2.0, 0.5),
        3.25,
        True,
        "stop_front",
        "running",
        None,
        (0.1, 0.2, 0.3),
        12.48,
    )
    assert state_from_json(state_to_json(state)) == state
    waiting = RobotState("R2", 1.0, None, None, False, "clear", "waiting")
    assert state_from_json(state_to_json(waiting)) == waiting
    holding = dataclasses.replace(state, hold_from_s=3.55, resume_at_s=None)
    assert state_from_json(state_to_json(holding)) == holding
    resumed = dataclasses.replace(state, hold_from_s=3.55, resume_at_s=14.0)
    assert state_from_json(state_to_json(resumed)) == resumed


def test_a_state_of_a_runtime_without_the_formation_hold_holds_nothing():
    older = (
        '{"role": "R1", "t": 1, "pose": null, "plan_time": 0.5, "on_plan": true, '
        '"safety": "clear", "mode": "running"}'
    )
    state = state_from_json(older)
    assert state.hold_from_s is None and state.resume_at_s is None
    with pytest.raises(MessageError, match="'hold_from' must be a number"):
        state_from_json(older[:-1] + ', "hold_from": "soon"}')


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("not json", "not JSON"),
        ("[1, 2]", "must be a JSON object"),
        ('{"sender": "R1", "digest": "d"}', "'sent_at' must be a number"),
        ('{"sender": "R1", "sent_at": "1", "digest": "d"}', "'sent_at' must be a number"),
        ('{"sender": 7, "sent_at": 1, "digest": "d"}', "'sender' must be a string"),
        ('{"sender": "R1", "sent_at": 1, "digest": "d", "echoes": [["R2", 1]]}', "an echo must be"),
        ('{"sender": "R1", "sent_at": 1, "digest": "d", "started": 1}', "'started' must be true"),
        ('{"sender": "R1", "sent_at": 1e999, "digest": "d"}', "must be finite"),
        ('{"sender": "R1", "sent_at": 1, "digest": "d", "protocol": "2"}', "'protocol' must be"),
        ('{"sender": "R1", "sent_at": 1, "digest": "d", "protocol": 2.5}', "'protocol' must be"),
        ('{"sender": "R1", "sent_at": 1, "digest": "d", "protocol": 0}', "'protocol' must be"),
        ('{"sender": "R1", "sent_at": 1, "digest": "d", "protocol": true}', "'protocol' must be"),
    ],
)
def test_malformed_sync_messages_are_refused_with_the_reason(text, message):
    with pytest.raises(MessageError, match=message):
        sync_from_json(text)


def test_malformed_states_are_refused_with_the_reason():
    with pytest.raises(MessageError, match="'on_plan' must be true or false"):
        state_from_json('{"role": "R1", "t": 1, "safety": "clear", "mode": "running"}')
    with pytest.raises(MessageError, match=r"'pose' must be \[x, y, theta\]"):
        state_from_json(
            '{"role": "R1", "t": 1, "on_plan": true, "safety": "clear", "mode": "running", '
            '"pose": [1, 2]}'
        )


def test_operator_commands_are_bare_words_or_stamped_json():
    assert operator_from_text("pause") == OperatorCommand("pause")
    assert operator_from_text("  Resume\n") == OperatorCommand("resume")
    assert operator_from_text(operator_to_text("stop", 12.5)) == OperatorCommand("stop", 12.5)
    assert operator_to_text("reset") == "reset"
    with pytest.raises(MessageError, match="unknown operator command 'halt'"):
        operator_from_text("halt")
    with pytest.raises(MessageError, match="unknown operator command 'go'"):
        operator_from_text('{"command": "go"}')
    with pytest.raises(MessageError, match="unknown operator command"):
        operator_to_text("launch")
