"""Speaking and beeping: sound_play when installed, else espeak-ng, else a log line.

The backend is chosen once, at start, and the choice is logged. Speech never blocks the
control loop: sound_play is asynchronous by itself, and espeak-ng runs from one worker thread
that speaks queued lines in order (a `say` line is never dropped; a beep that finds the
speaker busy is, since the next one follows 3 s later). Every line is also logged by the
node, whatever the backend — the log is what stays after the show.
"""

from __future__ import annotations

import contextlib
import queue
import shutil
import subprocess
import threading
from typing import Any, Callable, List, Optional

BACKENDS = ("auto", "sound_play", "espeak-ng", "log")

Log = Callable[[str], None]


class Speaker:
    """The interface: `say(text)`, `beep()`, `close()`; `backend` names the choice."""

    backend = "log"

    def say(self, text: str) -> None:
        """Speak `text` (or not: the log-only speaker)."""

    def beep(self) -> None:
        """Play the warning beep."""

    def close(self) -> None:
        """Release the backend (stop the worker thread)."""


class LogSpeaker(Speaker):
    """No sound at all: the node's log lines are the only trace."""

    backend = "log"


class SoundPlaySpeaker(Speaker):
    """ROS sound_play (the thesis's choice): needs the sound_play node on the robot."""

    backend = "sound_play"

    def __init__(self) -> None:
        from sound_play.libsoundplay import SoundClient
        from sound_play.msg import SoundRequest

        self._client = SoundClient(blocking=False)
        self._beep_sound = SoundRequest.NEEDS_PLUGGING

    def say(self, text: str) -> None:
        self._client.say(text)

    def beep(self) -> None:
        self._client.play(self._beep_sound)


class EspeakSpeaker(Speaker):
    """espeak-ng through a worker thread; `command` is the executable (tests give a fake).

    espeak-ng cannot beep, so the beep is the word "beep", spoken short and high.
    """

    backend = "espeak-ng"

    def __init__(self, command: str = "espeak-ng", log: Optional[Log] = None) -> None:
        self.command = command
        self._log = log
        self._queue: "queue.Queue[Optional[List[str]]]" = queue.Queue(maxsize=16)
        self._busy = threading.Event()
        self._thread = threading.Thread(target=self._work, name="espeak", daemon=True)
        self._thread.start()

    def _work(self) -> None:
        while True:
            args = self._queue.get()
            if args is None:
                return
            self._busy.set()
            try:
                subprocess.run(
                    [self.command, *args],
                    stdin=subprocess.DEVNULL,
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL,
                    timeout=30,
                    check=False,
                )
            except (OSError, subprocess.SubprocessError) as exc:
                if self._log is not None:
                    self._log("espeak-ng failed: {}".format(exc))
            finally:
                self._busy.clear()

    def say(self, text: str) -> None:
        try:
            self._queue.put_nowait(["--", text])
        except queue.Full:
            if self._log is not None:
                self._log("speech queue full, not spoken: {}".format(text))

    def beep(self) -> None:
        if self._busy.is_set() or not self._queue.empty():
            return
        with contextlib.suppress(queue.Full):
            self._queue.put_nowait(["-s", "220", "-p", "90", "--", "beep"])

    def close(self) -> None:
        with contextlib.suppress(queue.Full):
            self._queue.put_nowait(None)
        self._thread.join(timeout=1.0)


def _sound_play_available() -> bool:
    try:
        import sound_play.libsoundplay  # noqa: F401
    except ImportError:
        return False
    return True


def choose_speaker(
    preference: str = "auto",
    log: Optional[Log] = None,
    espeak_command: str = "espeak-ng",
    which: Callable[[str], Any] = shutil.which,
) -> Speaker:
    """The speaker for `preference` ("auto": sound_play, else espeak-ng, else log only).

    Asking for a backend that is not installed falls back the same way, with a log line
    saying so; the chosen backend is always logged.
    """
    if preference not in BACKENDS:
        raise ValueError(
            "unknown sound backend {!r}: expected one of {}".format(preference, ", ".join(BACKENDS))
        )
    say = log or (lambda text: None)
    order = ["sound_play", "espeak-ng", "log"]
    if preference != "auto":
        order = order[order.index(preference) :]
    speaker: Speaker = LogSpeaker()
    for backend in order:
        if backend == "sound_play":
            if _sound_play_available():
                speaker = SoundPlaySpeaker()
                break
            if preference == "sound_play":
                say("sound: sound_play is not installed")
        elif backend == "espeak-ng":
            if which(espeak_command) is not None:
                speaker = EspeakSpeaker(espeak_command, log)
                break
            if preference in ("sound_play", "espeak-ng"):
                say("sound: {} is not installed".format(espeak_command))
        else:
            speaker = LogSpeaker()
    say("sound: using {}".format(speaker.backend))
    return speaker
