"""Compile time: a 4-robot 10-minute show, a 1,024-robot (32 × 32 grid) show, `choreo check`.

Prints, for each show, the compile time (best of --repeat runs, smooth leader, including the
100 Hz verification and sealing), the show's length, the plan's size and sample count; then the
wall time of a whole `choreo check` process on a small file (Listing 7.1; bench_frontend's
measurement, median and best of 10); and the machine it ran on.

    .venv/bin/python benchmarks/bench_compile.py [--repeat 3] [--minutes 10] [--side 32]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "runtime")]

import numpy as np  # noqa: E402
from _machine import machine  # noqa: E402
from bench_frontend import check_process_s  # noqa: E402
from choreo_runtime import canonical_bytes  # noqa: E402

from choreolang.compiler import compile_program  # noqa: E402
from choreolang.parser import parse  # noqa: E402
from choreolang.source import SourceFile  # noqa: E402
from choreolang.timeline import build  # noqa: E402

_BLOCK = """\
move 4 0
move 4 60
circle 3 120 0.2
move 3 -90
wait 1
spin 90
move 2 0
say "half way"
row R1,R2 0 1.6
row R3,R4 0 1.6
newVL
move 3 20 front
move 3 -20 front
wait 2 back
move 3 0 back
square R1,R2;R3,R4 2.5 1.6
newVL
speed 0.3
move 3 0
move 3 -60
speed 0.35
move 2 0
"""


_HEADER = (
    "robots R1:husky R2:husky R3:tradr R4:tradr\ngroups\nfront R1 R2\nback R3 R4\nstart\n"
    "square R1,R2;R3,R4 2.5 1.6\n"
)


def four_robot_show(minutes: float) -> str:
    """Two HUSKYs and two TRADRs: corners, arcs, waits, spins, a split and a merge, repeated
    until the show lasts about `minutes`."""
    _, one = compile_once(_HEADER + _BLOCK)
    blocks = max(1, math.ceil(minutes * 60.0 / one["duration"]))
    return _HEADER + _BLOCK * blocks


def grid_show(side: int) -> str:
    """side × side sim2d robots 2 m apart driving straights, two turns and a wide arc."""
    names = [f"R{k + 1}" for k in range(side * side)]
    rows = ";".join(",".join(names[r * side : (r + 1) * side]) for r in range(side))
    return (
        f"robots {' '.join(names)}\ngrid {rows} 2.0 2.0\n"
        "move 10 0\nmove 20 15\nmove 20 -15\ncircle 80 60 0.05\nmove 20 0\n"
    )


def compile_once(text: str) -> tuple[float, dict]:
    """(seconds, sealed plan) of one full compile, parsing excluded."""
    source = SourceFile("bench.choreo", text)
    program = parse(source).program
    assert program is not None
    show, _ = build(program)
    start = time.perf_counter()
    result = compile_program(source, program, show)
    elapsed = time.perf_counter() - start
    assert result.plan is not None, [d.message for d in result.diagnostics]
    return elapsed, result.plan


def report(name: str, text: str, repeat: int) -> None:
    times = []
    plan: dict = {}
    for _ in range(repeat):
        seconds, plan = compile_once(text)
        times.append(seconds)
    samples = sum(len(ld["samples"]) for ld in plan["leaders"])
    size = len(canonical_bytes(plan))
    print(
        f"{name}: compile {min(times):.2f} s "
        f"(best of {repeat}; median {float(np.median(times)):.2f} s) "
        f"| show {plan['duration'] / 60:.1f} min, {len(plan['robots'])} robots, "
        f"{len(plan['leaders'])} leaders, {samples} leader samples, plan {size / 1e6:.2f} MB"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--side", type=int, default=32)
    args = parser.parse_args()
    report(f"4 robots, {args.minutes:g}-minute show", four_robot_show(args.minutes), args.repeat)
    report(
        f"{args.side * args.side} robots ({args.side} x {args.side} grid)", grid_show(args.side), 1
    )
    median_s, best_s = check_process_s(ROOT / "examples" / "thesis-7.1.choreo", 10)
    print(
        f"choreo check of Listing 7.1, whole process: median {median_s:.2f} s, "
        f"best {best_s:.2f} s over 10 runs"
    )
    print(f"machine: {machine()}")


if __name__ == "__main__":
    main()
