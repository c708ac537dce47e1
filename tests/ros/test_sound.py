"""The sound backend is chosen once, in the documented order, and the choice is logged."""

from __future__ import annotations

import stat
import time

import pytest
from choreo_ros import sound
from choreo_ros.sound import EspeakSpeaker, LogSpeaker, choose_speaker


@pytest.fixture
def no_sound_play(monkeypatch):
    monkeypatch.setattr(sound, "_sound_play_available", lambda: False)


def test_without_sound_play_espeak_ng_is_chosen_and_logged(no_sound_play):
    lines = []
    speaker = choose_speaker("auto", lines.append, which=lambda exe: "/usr/bin/" + exe)
    try:
        assert isinstance(speaker, EspeakSpeaker) and lines == ["sound: using espeak-ng"]
    finally:
        speaker.close()


def test_without_either_only_the_log_remains(no_sound_play):
    lines = []
    speaker = choose_speaker("auto", lines.append, which=lambda exe: None)
    assert isinstance(speaker, LogSpeaker) and lines == ["sound: using log"]
    lines.clear()
    choose_speaker("sound_play", lines.append, which=lambda exe: None)
    assert lines == [
        "sound: sound_play is not installed",
        "sound: espeak-ng is not installed",
        "sound: using log",
    ]


def test_an_unknown_backend_is_refused():
    with pytest.raises(ValueError, match="unknown sound backend 'beeper'"):
        choose_speaker("beeper")


def test_espeak_speaks_say_lines_in_order_and_drops_beeps_while_busy(tmp_path):
    spoken = tmp_path / "spoken.txt"
    fake = tmp_path / "espeak-ng"
    fake.write_text(f'#!/bin/sh\nsleep 0.2\necho "$@" >> {spoken}\n')
    fake.chmod(fake.stat().st_mode | stat.S_IEXEC)
    speaker = EspeakSpeaker(str(fake))
    try:
        speaker.say("Obstacle is too close, I have to stop")
        speaker.beep()  # the sentence is still being spoken: dropped
        speaker.say("Dobrý den")
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline:
            if spoken.exists() and len(spoken.read_text().splitlines()) == 2:
                break
            time.sleep(0.05)
        time.sleep(0.3)
        assert spoken.read_text().splitlines() == [
            "-- Obstacle is too close, I have to stop",
            "-- Dobrý den",
        ]
        speaker.beep()
        time.sleep(0.6)
        assert spoken.read_text().splitlines()[-1].endswith("-- beep")
    finally:
        speaker.close()
