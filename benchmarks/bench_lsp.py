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
written.

The deep phase, on an error-free scenario (`tests/lsp_support.long_scenario`, --deep-lines
long), whose compile and verify stages the server runs after publishing the fast diagnostics:
* an edit after its deep check is done: the time to its fast, then its deep diagnostics;
* a superseding edit: an edit made while the previous edit's deep check has run for half as
  long as one takes; the time from it to its own deep diagnostics (the superseded check is
  stopped at once: about one deep check; a design that lets it run to its end: about 1.5),
  and to its fast diagnostics while the superseded check runs or is being stopped.
With --compare REV, every case also runs against the server of commit REV (its
choreolang/lsp.py, with today's stages), one after the other in one run: compare the ratios.

Run: .venv/bin/python benchmarks/bench_lsp.py [--lines N] [--repeat R] [--deep-lines N]
     [--deep-repeat R] [--compare REV] [--no-fast] [--no-deep]
"""

from __future__ import annotations

import argparse
import asyncio
import os
import statistics
import subprocess
import sys
import tempfile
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
from tests.lsp_support import long_scenario  # noqa: E402

HEADER_LINES = 6  # bench_frontend.generate writes a comment, robots, a 3-line groups block
PAUSE_S = 0.4  # longer than the debounce: the next edit counts as "after a pause"
KEYSTROKE_S = 0.04  # 25 keystrokes a second: a fast typist


SERVER = [sys.executable, "-m", "choreolang", "lsp", "--stdio"]


class Session:
    """A client connected to `choreo lsp`, timing diagnostics per document version: the first
    publication of a version (fast stages) and the second (deep stages, if they ran)."""

    def __init__(self, server: list[str] | None = None) -> None:
        self.client = LanguageClient("bench-lsp", "1")
        self.server = server or SERVER
        self.uri = (ROOT / "bench-2000.choreo").as_uri()
        self.version = 0
        self.arrived: dict[int, asyncio.Future[tuple[float, list[str]]]] = {}
        self.deep: dict[int, asyncio.Future[tuple[float, list[str]]]] = {}

        @self.client.feature(types.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS)
        def published(params: types.PublishDiagnosticsParams) -> None:
            now = time.perf_counter()
            version = params.version or 0
            found = (now, [str(d.code) for d in params.diagnostics])
            for futures in (self.arrived, self.deep):  # the first, then the second
                future = self._future(version, futures)
                if not future.done():
                    future.set_result(found)
                    break

        @self.client.feature(types.WINDOW_LOG_MESSAGE)
        def logged(params: types.LogMessageParams) -> None:
            pass  # the server's log: not timed

    def _future(
        self,
        version: int,
        futures: dict[int, asyncio.Future[tuple[float, list[str]]]] | None = None,
    ) -> asyncio.Future[tuple[float, list[str]]]:
        futures = self.arrived if futures is None else futures
        if version not in futures:
            futures[version] = asyncio.get_running_loop().create_future()
        return futures[version]

    async def start(self, text: str) -> None:
        await self.client.start_io(*self.server)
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

    async def deep_latency_s(self, sent: float, version: int) -> tuple[float, list[str]]:
        """Seconds from `sent` until the deep diagnostics of `version` arrived, and their codes."""
        arrived, found = await asyncio.wait_for(self._future(version, self.deep), DEEP_TIMEOUT_S)
        return arrived - sent, found

    async def stop(self) -> None:
        await self.client.shutdown_async(None)
        self.client.exit(None)
        await self.client.stop()


async def run_lsp(
    text: str, line: int, repeat: int, server: list[str] | None = None
) -> dict[str, list[float]]:
    lines = text.split("\n")
    original = lines[line]
    assert original.startswith("move 1.5 -30"), original
    valid = [original, original.replace("-30", "-31")]
    broken = original.replace("-30", "-30x")  # a malformed number
    session = Session(server)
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


DEEP_TIMEOUT_S = 600  # a deep check of 2,000 lines takes tens of seconds, more on a busy machine


async def run_deep(
    text: str, repeat: int, server: list[str] | None = None
) -> dict[str, list[float]]:
    """The deep cases (see the module docstring) on an error-free `text`."""
    lines = text.split("\n")
    line = next(i for i in range(len(lines) // 2, len(lines)) if lines[i] == "move 1.5 -30")
    numbers = iter(range(31, 10_000))
    session = Session(server)
    await session.start(text)
    times: dict[str, list[float]] = {
        case: [] for case in ("fast", "deep", "superseding fast", "superseding deep")
    }
    current = lines[line]
    try:
        await session.deep_latency_s(0.0, 1)  # the opening's deep check
        for _ in range(repeat):
            await asyncio.sleep(PAUSE_S)
            new = f"move 1.5 -{next(numbers)}"
            sent, version = session.change_line(line, current, new)
            current = new
            fast_s, found = await session.latency_s(sent, version)
            assert not any(code.startswith(("P", "C1")) for code in found), found
            deep_s, _ = await session.deep_latency_s(sent, version)
            times["fast"].append(fast_s)
            times["deep"].append(deep_s)
            await asyncio.sleep(PAUSE_S)
            new = f"move 1.5 -{next(numbers)}"
            sent, version = session.change_line(line, current, new)
            current = new
            await asyncio.sleep(deep_s / 2)  # its deep check is half done
            new = f"move 1.5 -{next(numbers)}"
            sent, version = session.change_line(line, current, new)
            current = new
            times["superseding fast"].append((await session.latency_s(sent, version))[0])
            times["superseding deep"].append((await session.deep_latency_s(sent, version))[0])
    finally:
        await session.stop()
    return times


def old_server(revision: str, folder: Path) -> list[str]:
    """The command of the language server of `revision`: its lsp.py with today's stages."""
    old = subprocess.run(
        ["git", "-C", str(ROOT), "show", f"{revision}:choreolang/lsp.py"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    (folder / "choreo_lsp_old.py").write_text(old, encoding="utf-8")
    code = f"import sys; sys.path.insert(0, {str(folder)!r}); import choreo_lsp_old as m; "
    code += "m.serve_stdio()"
    return [sys.executable, "-c", code]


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
        "--deep-lines", type=int, default=2000, help="error-free scenario length (default 2000)"
    )
    parser.add_argument("--deep-repeat", type=int, default=2, help="deep cases (default 2)")
    parser.add_argument("--compare", metavar="REV", help="also run every case on REV's server")
    parser.add_argument("--no-fast", action="store_true", help="skip the fast cases")
    parser.add_argument("--no-deep", action="store_true", help="skip the deep cases")
    args = parser.parse_args(argv)

    print(f"machine: {machine()}")
    print(f"debounce {DEBOUNCE_S * 1000:.0f} ms (trailing edge; an edit after a pause: none)\n")
    with tempfile.TemporaryDirectory() as folder:
        servers: dict[str, list[str] | None] = {"this server": None}
        if args.compare is not None:
            servers[f"server of {args.compare}"] = old_server(args.compare, Path(folder))
        if not args.no_fast:
            fast_cases(args.lines, args.repeat, servers)
        if not args.no_deep:
            deep_cases(args.deep_lines, args.deep_repeat, servers)
    return 0


def fast_cases(line_count: int, repeat: int, servers: dict[str, list[str] | None]) -> None:
    text = generate(line_count - HEADER_LINES)
    lines = text.split("\n")
    middle = next(
        i for i in range(len(lines) // 2, len(lines)) if lines[i].startswith("move 1.5 -30")
    )
    broken_lines = list(lines)
    broken_lines[middle] = lines[middle].replace("-30", "-30x")
    broken = "\n".join(broken_lines)

    print(f"fast phase: {len(lines) - 1} lines, edit at line {middle + 1}")
    parses_ms, broken_ms = (in_process_s(t, 5) * 1000 for t in (text, broken))
    print(f"check_source in process, median of 5: parses {parses_ms:.0f} ms, ", end="")
    print(f"with a parse error {broken_ms:.0f} ms\n")

    keys = f"{KEYSTROKE_S * 1000:.0f} ms keystrokes"
    steady = f"{DEBOUNCE_S * 1.2 * 1000:.0f} ms keystrokes"
    cases = {
        "valid": "edit after a pause, still parses",
        "break": "edit after a pause, breaks a line",
        "fix": "edit after a pause, fixes it",
        "burst": f"end of a burst ({keys}), parses",
        "burst-broken": f"end of a burst ({keys}), line broken",
        "steady": f"end of 13 keystrokes ({steady}), line broken",
    }
    runs = {
        name: asyncio.run(run_lsp(text, middle, repeat, server)) for name, server in servers.items()
    }
    print("| change → diagnostics published | server | median | p90 | max | n |")
    print("|---|---|---|---|---|---|")
    for case, title in cases.items():
        for name, times in runs.items():
            print(describe(title, times[case]).replace(" |", f" | {name} |", 1))
    print()
    for name, times in runs.items():
        worst = max(statistics.median(v) for v in times.values()) * 1000
        verdict = "met" if worst <= 300 else "MISSED"
        print(f"{name}: worst median {worst:.0f} ms (target ≤ 300 ms): {verdict}")
    print()


def deep_cases(line_count: int, repeat: int, servers: dict[str, list[str] | None]) -> None:
    text = long_scenario(line_count)
    source = SourceFile("bench", text)
    start = time.perf_counter()
    found = check_source(source).diagnostics
    seconds = time.perf_counter() - start
    assert not any(d.is_error for d in found), [d.code for d in found if d.is_error]
    print(f"deep phase: error-free {source.line_count}-line scenario")
    print(f"check_source in process (every stage), one run: {seconds:.1f} s\n")
    runs = {name: asyncio.run(run_deep(text, repeat, server)) for name, server in servers.items()}
    print("| change → diagnostics published | server | median | p90 | max | n |")
    print("|---|---|---|---|---|---|")
    titles = {
        "fast": "edit after a pause: its fast diagnostics",
        "deep": "edit after a pause: its deep diagnostics",
        "superseding fast": "superseding edit: its fast diagnostics",
        "superseding deep": "superseding edit: its deep diagnostics",
    }
    for case, title in titles.items():
        for name, times in runs.items():
            print(describe(title, times[case]).replace(" |", f" | {name} |", 1))
    print()
    for name, times in runs.items():
        ratio = statistics.median(times["superseding deep"]) / statistics.median(times["deep"])
        print(
            f"{name}: superseding edit's deep diagnostics / an edit's after a pause: {ratio:.2f}×"
        )


if __name__ == "__main__":
    raise SystemExit(main())
