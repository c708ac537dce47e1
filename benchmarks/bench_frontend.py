"""Front-end benchmark: parse + AST of a generated 10,000-instruction scenario, side by side
with a bare Lark LALR parse of the same text with the same grammar (positions on, parse tree
built): the ceiling. Also the whole-process time of `choreo check` on a small file.

Run: .venv/bin/python benchmarks/bench_frontend.py [--instructions N] [--repeat R]
"""

from __future__ import annotations

import argparse
import gc
import statistics
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from _machine import machine  # noqa: E402

from choreolang.parser import bare_parser, parse  # noqa: E402
from choreolang.source import SourceFile  # noqa: E402


def generate(instructions: int) -> str:
    """A scenario of `instructions` body lines using every kind of statement."""
    lines = [
        "# generated benchmark scenario",
        "robots R1:husky R2:husky R3:tradr R4:tradr",
        "groups",
        "left R1 R3",
        "right R2 R4",
        "start",
    ]
    cycle = [
        "square R1,R2;R3,R4 2.0 1.6",
        "move 2.5 0          # straight on",
        "move 1.5 -30",
        "circle 4 90 0.15",
        "wait 1.5",
        "spin 180",
        'say "Hello, world"',
        "speed 0.4",
        "column R1;R3 2.0 0",
        "column R2;R4 2.0 0",
        "newVL",
        "move 1 30 left",
        "move 1 -30 right",
        "square R1,R2;R3,R4 2.0 1.6",
        "newVL",
    ]
    body = [cycle[i % len(cycle)] for i in range(instructions)]
    return "\n".join(lines + body) + "\n"


def best_of(fn, repeat: int) -> float:  # type: ignore[no-untyped-def]
    times = []
    for _ in range(repeat):
        gc.collect()
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def peak_mib(fn) -> float:  # type: ignore[no-untyped-def]
    gc.collect()
    tracemalloc.start()
    fn()
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak / 2**20


def check_process_s(path: Path, runs: int) -> tuple[float, float]:
    exe = Path(sys.executable).parent / "choreo"
    command = [str(exe)] if exe.exists() else [sys.executable, "-m", "choreolang"]
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        subprocess.run([*command, "check", str(path)], capture_output=True, check=False)
        times.append(time.perf_counter() - start)
    return statistics.median(times), min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--instructions", type=int, default=10_000)
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()

    text = generate(args.instructions)
    source = SourceFile("bench.choreo", text)
    bare = bare_parser()
    parse(source)  # build and cache the parser before timing
    bare.parse(text, start="file")

    result = parse(source)
    assert result.program is not None and not result.diagnostics, result.diagnostics[:3]
    assert len(result.program.body) == args.instructions

    ours = best_of(lambda: parse(source), args.repeat)
    ceiling = best_of(lambda: bare.parse(text, start="file"), args.repeat)
    ours_mib = peak_mib(lambda: parse(source))
    bare_mib = peak_mib(lambda: bare.parse(text, start="file"))
    small = ROOT / "examples" / "thesis-7.1.choreo"
    median_s, best_s = check_process_s(small, 10)

    print(f"machine: {machine()}")
    print(f"scenario: {args.instructions} instructions, {len(text):,} bytes; best of {args.repeat}")
    print(
        f"front end (parse + AST + structure): {ours * 1e3:8.1f} ms  "
        f"{args.instructions / ours:10,.0f} instructions/s  peak {ours_mib:6.1f} MiB"
    )
    print(
        f"bare Lark LALR parse (tree, positions): {ceiling * 1e3:5.1f} ms  "
        f"{args.instructions / ceiling:10,.0f} instructions/s  peak {bare_mib:6.1f} MiB"
    )
    print(f"ratio front end / bare parse: {ours / ceiling:.2f}x (target <= 1.3x)")
    print(
        f"`choreo check {small.relative_to(ROOT)}` whole process: median {median_s:.3f} s, "
        f"best {best_s:.3f} s over 10 runs (target < 0.3 s)"
    )


if __name__ == "__main__":
    main()
