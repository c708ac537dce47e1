"""Language server benchmark: on a generated 2,000-line scenario, the time from a change to the
published diagnostics, measured as an editor sees it: `choreo lsp` in a subprocess, a pygls
client sending incremental `didChange` notifications over stdio, the clock stopped when the
`publishDiagnostics` for that version arrives. Target: at most 300 ms.

Cases, each repeated:
* an edit after a pause that keeps the scenario parsing (one number changed), the common case;
* an edit after a pause that breaks a line, and the one that fixes it again (a text with a
  parse error takes the parser's slower line-by-line path);
* the end of a burst of typing: keystrokes 40 ms apart, timed from the last one (the trailing
  debounce plus a check), once ending with the line complete and once with it broken; and the
  end of steady typing just slower than the debounce (every keystroke starts a check: the
  server must not fall behind).
Also the in-process time of `check_source` on the same texts (no LSP, no debounce): the floor.

The generated scenario (benchmarks/bench_frontend.py's) ends in a show-structure error (C107),
so `check_source` stops before the compile stage, as it does while a scenario is being
written. An error-free scenario also goes through the compiler: its in-process `check_source`
time on 2,000 lines is printed last (one run, uncached; skip it with --no-compile).

Run: .venv/bin/python benchmarks/bench_lsp.py [--lines N] [--repeat R]
"""

from __future__ import annotations

import argparse
import asyncio
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from _machine import machine  # noqa: E402
from bench_frontend import generate  # noqa: E402
from lsprotocol import types  # noqa: E402
from pygls.lsp.client import LanguageClient  # noqa: E402

from choreolang.lsp import DEBOUNCE_S  # noqa: E402
from choreolang.pipeline import check_source  # noqa: E402
from choreolang.source import SourceFile  # noqa: E402

HEADER_LINES = 6  # bench_frontend.generate writes a comment, robots, a 3-line groups block
PAUSE_S = 0.4  # longer than the debounce: the next edit counts as "after a pause"
KEYSTROKE_S = 0.04  # 25 keystrokes a second: a fast typist


class Session:
    """A client connected to `choreo lsp`, timing diagnostics per document version."""

    def __init__(self) -> None:
        self.client = LanguageClient("bench-lsp", "1")
        self.uri = (ROOT / "bench-2000.choreo").as_uri()
        self.version = 0
        self.arrived: dict[int, asyncio.Future[tuple[float, list[str]]]] = {}

        @self.client.feature(types.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS)
        def published(params: types.PublishDiagnosticsParams) -> None:
            now = time.perf_counter()
            future = self._future(params.version or 0)
            if not future.done():
                future.set_result((now, [str(d.code) for d in params.diagnostics]))

    def _future(self, version: int) -> asyncio.Future[tuple[float, list[str]]]:
        if version not in self.arrived:
            self.arrived[version] = asyncio.get_running_loop().create_future()
        return self.arrived[version]

    async def start(self, text: str) -> None:
        await self.client.start_io(sys.executable, "-m", "choreolang", "lsp", "--stdio")
        await self.client.initialize_async(
            types.InitializeParams(capabilities=types.ClientCapabilities(), process_id=os.getpid())
        )
        self.client.initialized(types.InitializedParams())
        self.version = 1
        waiting = self._future(1)
        self.client.text_document_did_open(
            types.DidOpenTextDocumentParams(
                text_document=types.TextDocumentItem(
                    uri=self.uri, language_id="choreo", version=1, text=text
                )
            )
        )
        await asyncio.wait_for(waiting, 30)

    def change_line(self, line: int, old: str, new: str) -> tuple[float, int]:
        """Replace line `line` (0-based) holding `old` by `new`; the send time and version."""
        self.version += 1
        self._future(self.version)
        self.client.text_document_did_change(
            types.DidChangeTextDocumentParams(
                text_document=types.VersionedTextDocumentIdentifier(
                    uri=self.uri, version=self.version
                ),
                content_changes=[
                    types.TextDocumentContentChangePartial(
                        range=types.Range(
                            start=types.Position(line=line, character=0),
                            end=types.Position(line=line, character=len(old)),
                        ),
                        text=new,
                    )
                ],
            )
        )
        return time.perf_counter(), self.version

    async def latency_s(self, sent: float, version: int) -> tuple[float, list[str]]:
        """Seconds from `sent` until the diagnostics of `version` arrived, and their codes."""
        arrived, found = await asyncio.wait_for(self.arrived[version], 30)
        return arrived - sent, found

    async def stop(self) -> None:
        await self.client.shutdown_async(None)
        self.client.exit(None)
        await self.client.stop()


async def run_lsp(text: str, line: int, repeat: int) -> dict[str, list[float]]:
    lines = text.split("\n")
    original = lines[line]
    assert original.startswith("move 1.5 -30"), original
    valid = [original, original.replace("-30", "-31")]
    broken = original.replace("-30", "-30x")  # a malformed number
    session = Session()
    await session.start(text)
    times: dict[str, list[float]] = {
        case: [] for case in ("valid", "break", "fix", "burst", "burst-broken", "steady")
    }
    current = original
    try:
        for i in range(repeat):
            for case, new in [("valid", valid[(i + 1) % 2]), ("break", broken), ("fix", original)]:
                await asyncio.sleep(PAUSE_S)
                sent, version = session.change_line(line, current, new)
                seconds, found = await session.latency_s(sent, version)
                parse_error = any(code.startswith("P") for code in found)
                assert parse_error == (case == "break"), (case, found)
                times[case].append(seconds)
                current = new
            # bursts of typing that end with the line complete, and broken; and steady typing
            # just slower than the debounce, every keystroke starting a check of its own
            steady = ["move 1.5 -", "move 1.5 -3", "move 1.5 -30x", "move 1.5 -30"] * 3
            for case, burst, gap_s in [
                ("burst", ["move 1.5 -3", "move 1.5 -", "move 1.5 -3", original], KEYSTROKE_S),
                ("burst-broken", ["move 1.5 -3", "move 1.5 -", "move 1.5 -3", broken], KEYSTROKE_S),
                ("steady", [*steady, broken], DEBOUNCE_S * 1.2),
            ]:
                await asyncio.sleep(PAUSE_S)
                for index, new in enumerate(burst):
                    if index:
                        await asyncio.sleep(gap_s)
                    sent, version = session.change_line(line, current, new)  # the last counts
                    current = new
                seconds, _ = await session.latency_s(sent, version)
                times[case].append(seconds)
            await asyncio.sleep(PAUSE_S)
            sent, version = session.change_line(line, current, original)
            await session.latency_s(sent, version)
            current = original
    finally:
        await session.stop()
    return times


def in_process_s(text: str, repeat: int) -> float:
    source = SourceFile("bench", text)
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        check_source(source)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def error_free(lines: int) -> str:
    """A scenario of `lines` lines that checks without errors, so the compile stage runs."""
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


def describe(name: str, values: list[float]) -> str:
    ms = sorted(v * 1000 for v in values)
    p90 = ms[min(len(ms) - 1, round(0.9 * (len(ms) - 1)))]
    return (
        f"| {name} | {statistics.median(ms):.0f} ms | {p90:.0f} ms | {ms[-1]:.0f} ms | {len(ms)} |"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--lines", type=int, default=2000, help="scenario length (default 2000)")
    parser.add_argument("--repeat", type=int, default=12, help="edits per case (default 12)")
    parser.add_argument(
        "--no-compile", action="store_true", help="skip the error-free (compiling) scenario"
    )
    args = parser.parse_args(argv)

    text = generate(args.lines - HEADER_LINES)
    lines = text.split("\n")
    middle = next(
        i for i in range(len(lines) // 2, len(lines)) if lines[i].startswith("move 1.5 -30")
    )
    broken_lines = list(lines)
    broken_lines[middle] = lines[middle].replace("-30", "-30x")
    broken = "\n".join(broken_lines)

    print(f"choreo lsp benchmark: {len(lines) - 1} lines, edit at line {middle + 1}")
    print(f"machine: {machine()}")
    print(f"debounce {DEBOUNCE_S * 1000:.0f} ms (trailing edge; an edit after a pause: none)\n")
    parses_ms, broken_ms = (in_process_s(t, 5) * 1000 for t in (text, broken))
    print(f"check_source in process, median of 5: parses {parses_ms:.0f} ms, ", end="")
    print(f"with a parse error {broken_ms:.0f} ms\n")

    times = asyncio.run(run_lsp(text, middle, args.repeat))
    print("| change → diagnostics published | median | p90 | max | n |")
    print("|---|---|---|---|---|")
    print(describe("edit after a pause, still parses", times["valid"]))
    print(describe("edit after a pause, breaks a line", times["break"]))
    print(describe("edit after a pause, fixes it", times["fix"]))
    keys = f"{KEYSTROKE_S * 1000:.0f} ms keystrokes"
    print(describe(f"end of a burst ({keys}), parses", times["burst"]))
    print(describe(f"end of a burst ({keys}), line broken", times["burst-broken"]))
    steady = f"{DEBOUNCE_S * 1.2 * 1000:.0f} ms keystrokes"
    print(describe(f"end of 13 keystrokes ({steady}), line broken", times["steady"]))
    worst = max(statistics.median(v) for v in times.values()) * 1000
    print(f"\nworst median {worst:.0f} ms (target ≤ 300 ms): {'met' if worst <= 300 else 'MISSED'}")
    if not args.no_compile:
        source = SourceFile("bench", error_free(args.lines))
        start = time.perf_counter()
        found = check_source(source).diagnostics
        seconds = time.perf_counter() - start
        errors = sum(d.is_error for d in found)
        print(
            f"\nerror-free {source.line_count}-line scenario ({errors} errors, compile stage "
            f"included), check_source in process, one run: {seconds * 1000:.0f} ms"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
