"""Helpers for the language server's tests and benchmark: a long error-free scenario, and a deep
check held at a gate, which runs in the server's deep worker process (so it is importable)."""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

from choreolang import lsp


def long_scenario(lines: int) -> str:
    """A scenario of `lines` lines that checks without errors, so the compile stage runs
    (tens of seconds on 2,000 lines)."""
    header = ["robots R1:husky R2:husky R3:tradr R4:tradr", "square R1,R2;R3,R4 2.0 1.6"]
    cycle = [
        "move 2.5 0          # straight on",
        "move 1.5 -30",
        "circle 4 90 0.15",
        "wait 1.5",
        "spin 180",
        'say "Hello, world"',
        "speed 0.4",
        "move 1.5 30",
        "circle -4 90 0.15",
        "square R1,R2;R3,R4 2.0 1.6",
        "move 1 0",
    ]
    body = [cycle[i % len(cycle)] for i in range(lines - len(header))]
    return "\n".join(header + body) + "\n"


def held_deep_check(folder: str, name: str, text: str, uri: str, encoding: str) -> list[Any]:
    """`lsp.deep_diagnostics`, once the file `folder`/gate exists. On starting, it appends the
    worker's pid to `folder`/started, one line per deep check. (The worker's warm-up does not
    call it: a line means that the server has handed that deep check to the worker, so an edit
    from then on must stop it.)"""
    with open(Path(folder) / "started", "a", encoding="utf-8") as started:
        started.write(f"{os.getpid()}\n")
    deadline = time.monotonic() + 60
    while not (Path(folder) / "gate").exists() and time.monotonic() < deadline:
        time.sleep(0.005)
    return lsp.deep_diagnostics(name, text, uri, encoding)


def children(pid: int) -> set[int]:
    """The pids of process `pid`'s children (Linux's /proc; elsewhere none are found)."""
    found: set[int] = set()
    for listing in Path(f"/proc/{pid}/task").glob("*/children"):
        try:
            found |= {int(child) for child in listing.read_text().split()}
        except OSError:
            continue
    return found


def failing_deep_check(name: str, text: str, uri: str, encoding: str) -> list[Any]:
    """A deep check with a bug outside choreo's stages (which `lsp.check_text` catches)."""
    raise RuntimeError(f"no deep check of {name} today")
