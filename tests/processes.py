"""Whether a process still runs: for the tests that start or watch processes (the language
server's deep workers, the ROS nodes)."""

from __future__ import annotations

import os
from pathlib import Path


def is_running(pid: int) -> bool:
    """True while process `pid` exists and is not a zombie (an orphan nobody reaped yet)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    if not Path("/proc/self").exists():
        return True  # no /proc to tell a zombie by
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False  # gone meanwhile
    return state != "Z"
