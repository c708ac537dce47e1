"""The language server: end to end over stdio with a real LSP client (pytest-lsp) speaking to
`python -m choreolang lsp`, and its position, completion and outline logic directly."""

from __future__ import annotations

import asyncio
import functools
import os
import re
import signal
import sys
import threading
from collections.abc import AsyncIterator, Callable, Sequence
from pathlib import Path
from typing import Any

import pytest
import pytest_lsp
from hypothesis import given, settings
from hypothesis import strategies as st
from lsprotocol import types
from pygls.lsp.client import LanguageClient as BaseLanguageClient
from pygls.protocol import default_converter
from pygls.workspace import Workspace
from pytest_lsp import ClientServerConfig, LanguageClient, client_capabilities
from pytest_lsp.client import DEFAULT_CLIENT_FEATURES, register_lsp_features

from choreolang import codes, fmt, language, lsp
from choreolang.parser import parse
from choreolang.source import SourceFile, Span
from tests import lsp_support
from tests.conftest import EXAMPLES, ROOT
from tests.processes import is_running

PUBLISH = types.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS
WAIT_S = 20.0  # how long a test waits for diagnostics; no test measures their latency
# (benchmarks/bench_lsp.py does; the compile stage of an error-free scenario can take a while
# on a loaded machine)

# ---------------------------------------------------------------------------- end to end


# Every publishDiagnostics the client receives, in order: tests wait on this list, which
# cannot miss a notification that arrives between two waits.
PUBLISHED: list[types.PublishDiagnosticsParams] = []
_taken: dict[str, int] = {}  # per document: how many of its notifications tests have taken


def _recording_client() -> LanguageClient:
    """pytest-lsp's test client, with publishDiagnostics also appended to PUBLISHED."""
    features = dict(DEFAULT_CLIENT_FEATURES)
    keep = features[PUBLISH]

    def publish(client: LanguageClient, params: types.PublishDiagnosticsParams) -> None:
        PUBLISHED.append(params)
        keep(client, params)

    features[PUBLISH] = publish
    client = LanguageClient(converter_factory=default_converter)
    register_lsp_features(client, features)
    return client


@pytest_lsp.fixture(
    scope="module",
    config=ClientServerConfig(
        server_command=[sys.executable, "-m", "choreolang", "lsp", "--stdio"],  # as VS Code
        client_factory=_recording_client,
    ),
)
async def client(lsp_client: LanguageClient) -> AsyncIterator[None]:
    await lsp_client.initialize_session(
        types.InitializeParams(
            capabilities=client_capabilities("visual-studio-code"),
            root_uri=ROOT.as_uri(),
        )
    )
    yield
    await lsp_client.shutdown_session()


_counter = iter(range(1_000_000))


def _uri() -> str:
    """A fresh document URI per test (the server is shared by the module)."""
    return (ROOT / "tests" / f"lsp-{next(_counter)}.choreo").as_uri()


def _open(client: LanguageClient, uri: str, text: str, version: int = 1) -> None:
    client.text_document_did_open(
        types.DidOpenTextDocumentParams(
            text_document=types.TextDocumentItem(
                uri=uri, language_id="choreo", version=version, text=text
            )
        )
    )


def _replace(client: LanguageClient, uri: str, text: str, version: int) -> None:
    client.text_document_did_change(
        types.DidChangeTextDocumentParams(
            text_document=types.VersionedTextDocumentIdentifier(uri=uri, version=version),
            content_changes=[types.TextDocumentContentChangeWholeDocument(text=text)],
        )
    )


async def _published(
    client: LanguageClient, uri: str, timeout_s: float
) -> types.PublishDiagnosticsParams:
    """The next diagnostics published for `uri` (not yet taken), waiting at most `timeout_s`."""
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout_s
    while True:
        mine = [p for p in PUBLISHED if p.uri == uri]
        taken = _taken.get(uri, 0)
        if len(mine) > taken:
            _taken[uri] = taken + 1
            return mine[taken]
        if loop.time() > deadline:
            raise TimeoutError(f"no diagnostics for {uri} within {timeout_s} s")
        await asyncio.sleep(0.002)


async def _settled(
    client: LanguageClient, uri: str, timeout_s: float = WAIT_S
) -> types.PublishDiagnosticsParams:
    """The full diagnostics of the next check of `uri`: when the fast stages found no error, the
    server publishes twice (fast, then with compile and verify), and this is the second."""
    fast = await _published(client, uri, timeout_s)
    if any(d.severity == types.DiagnosticSeverity.Error for d in fast.diagnostics):
        return fast
    deep = await _published(client, uri, timeout_s)
    assert deep.version == fast.version
    return deep


def _codes(params: types.PublishDiagnosticsParams) -> list[str]:
    return [str(d.code) for d in params.diagnostics]


def _pipeline_codes(text: str) -> list[str]:
    """What `choreo check` reports for `text`: the server must publish the same."""
    return [d.code for d in lsp.check_text(SourceFile("t", text)).diagnostics]


def _pipeline_codes_fast(text: str) -> list[str]:
    """What the fast stages report for `text`: the server's first publication of it."""
    return [d.code for d in lsp.check_text(SourceFile("t", text), "check").diagnostics]


def _rng(line: int, start: int, end: int) -> types.Range:
    return types.Range(
        start=types.Position(line=line, character=start),
        end=types.Position(line=line, character=end),
    )


@pytest.mark.asyncio(loop_scope="module")
async def test_opening_a_file_with_an_error_publishes_it(client: LanguageClient) -> None:
    uri = _uri()
    _open(client, uri, "robots R1 R2\nrow R1,R2 0 1.2\nmove 2 0\nmvoe 1 0\n")
    params = await _published(client, uri, WAIT_S)
    assert params.version == 1
    [diagnostic] = params.diagnostics
    assert diagnostic.code == codes.UNKNOWN_WORD.code
    assert diagnostic.range == _rng(3, 0, 4)
    assert diagnostic.severity == types.DiagnosticSeverity.Error
    assert diagnostic.source == "choreo"
    assert "did you mean `move`?" in diagnostic.message  # the hint travels with the message


@pytest.mark.asyncio(loop_scope="module")
async def test_ranges_count_utf16_code_units(client: LanguageClient) -> None:
    uri = _uri()
    # 🤖 is one character but two UTF-16 code units: `extra` starts at character 15
    _open(client, uri, 'robots R1\nrow R1 0 0\nsay "🤖 hi" R1 extra\n')
    [diagnostic] = (await _published(client, uri, WAIT_S)).diagnostics
    assert diagnostic.code == codes.EXTRA_ARGUMENT.code
    assert diagnostic.range == _rng(2, 15, 20)


@pytest.mark.asyncio(loop_scope="module")
async def test_a_burst_of_changes_is_checked_at_most_twice(client: LanguageClient) -> None:
    uri = _uri()
    valid = "robots R1 R2\nrow R1,R2 0 1.2\nmove 2 0\n"
    _open(client, uri, valid)
    assert _codes(await _settled(client, uri)) == _pipeline_codes(valid)
    for version, line in enumerate(["move 2 0 R", "move 2", "move"], 2):  # keystrokes
        _replace(client, uri, f"robots R1 R2\nrow R1,R2 0 1.2\n{line}\n", version)
    seen = [await _published(client, uri, WAIT_S)]
    while seen[-1].version != 4:
        seen.append(await _published(client, uri, WAIT_S))
    # the burst's first change may be checked at once (leading edge), the rest once after it
    assert len(seen) <= 2
    assert [p.version for p in seen] == sorted(p.version for p in seen)
    [diagnostic] = seen[-1].diagnostics
    assert diagnostic.code == codes.MISSING_ARGUMENT.code
    assert diagnostic.range == _rng(2, 4, 4)
    _replace(client, uri, valid, 5)
    params = await _settled(client, uri)
    assert (params.version, _codes(params)) == (5, _pipeline_codes(valid))


@pytest.mark.asyncio(loop_scope="module")
async def test_incremental_changes_in_utf16_columns(client: LanguageClient) -> None:
    uri = _uri()
    text = 'robots R1\nrow R1 0 0\nsay "🤖" R1\n'
    _open(client, uri, text)
    assert _codes(await _settled(client, uri)) == _pipeline_codes(text)
    client.text_document_did_change(  # `R1` after the emoji is at UTF-16 columns 9..11
        types.DidChangeTextDocumentParams(
            text_document=types.VersionedTextDocumentIdentifier(uri=uri, version=2),
            content_changes=[
                types.TextDocumentContentChangePartial(range=_rng(2, 9, 11), text="R1 extra")
            ],
        )
    )
    params = await _published(client, uri, WAIT_S)
    [diagnostic] = params.diagnostics
    assert diagnostic.code == codes.EXTRA_ARGUMENT.code
    assert diagnostic.range == _rng(2, 12, 17)


@pytest.mark.asyncio(loop_scope="module")
async def test_show_structure_errors_are_published_too(client: LanguageClient) -> None:
    uri = _uri()
    _open(client, uri, "robots R1 R2\nmove 2 0\n")
    [diagnostic] = (await _published(client, uri, WAIT_S)).diagnostics
    assert diagnostic.code == codes.FIRST_NOT_FORMATION.code


SHOW = """robots R1 R2:husky R3
groups
left R1 R3
right R2
start
square R1,R2;R3,R1 1 1
move 2 0
"""


async def _completion_labels(client: LanguageClient, uri: str, line: int, column: int) -> set[str]:
    result = await client.text_document_completion_async(
        types.CompletionParams(
            text_document=types.TextDocumentIdentifier(uri=uri),
            position=types.Position(line=line, character=column),
        )
    )
    assert isinstance(result, types.CompletionList)
    return {item.label for item in result.items}


@pytest.mark.asyncio(loop_scope="module")
async def test_completion_offers_the_defined_roles(client: LanguageClient) -> None:
    uri = _uri()
    # the user is typing an arrangement: the document does not parse at the moment
    _open(client, uri, SHOW + "row R1,")
    labels = await _completion_labels(client, uri, 7, len("row R1,"))
    assert labels == {"R1", "R2", "R3"}


@pytest.mark.asyncio(loop_scope="module")
async def test_completion_offers_groups_after_the_numbers(client: LanguageClient) -> None:
    uri = _uri()
    _open(client, uri, SHOW + "move 2 0 ")
    assert await _completion_labels(client, uri, 7, len("move 2 0 ")) == {"left", "right"}
    assert await _completion_labels(client, uri, 7, len("move 2")) == set()  # a number


@pytest.mark.asyncio(loop_scope="module")
async def test_completion_offers_keywords_at_the_start_of_a_line(client: LanguageClient) -> None:
    uri = _uri()
    _open(client, uri, SHOW + "mo")
    labels = await _completion_labels(client, uri, 7, 2)
    assert labels == language.SHAPES | language.INSTRUCTIONS


@pytest.mark.asyncio(loop_scope="module")
async def test_hover_returns_the_reference_text(client: LanguageClient) -> None:
    uri = _uri()
    _open(client, uri, SHOW)
    for line, column, keyword in [(6, 1, "move"), (5, 3, "square")]:
        hover = await client.text_document_hover_async(
            types.HoverParams(
                text_document=types.TextDocumentIdentifier(uri=uri),
                position=types.Position(line=line, character=column),
            )
        )
        assert hover is not None
        assert isinstance(hover.contents, types.MarkupContent)
        assert hover.contents.kind == types.MarkupKind.Markdown
        assert language.BY_WORD[keyword].signature in hover.contents.value
        assert language.BY_WORD[keyword].summary in hover.contents.value


@pytest.mark.asyncio(loop_scope="module")
async def test_go_to_definition_of_roles_and_groups(client: LanguageClient) -> None:
    uri = _uri()
    _open(client, uri, SHOW + "move 1 0 left\n")
    for (line, column), expected in [((5, 14), _rng(0, 19, 21)), ((7, 10), _rng(2, 0, 4))]:
        location = await client.text_document_definition_async(
            types.DefinitionParams(
                text_document=types.TextDocumentIdentifier(uri=uri),
                position=types.Position(line=line, character=column),
            )
        )
        assert isinstance(location, types.Location)
        assert (location.uri, location.range) == (uri, expected)


@pytest.mark.asyncio(loop_scope="module")
async def test_the_outline_lists_the_formation_changes(client: LanguageClient) -> None:
    uri = _uri()
    _open(client, uri, (EXAMPLES / "six-split-merge.choreo").read_text(encoding="utf-8"))
    result = await client.text_document_document_symbol_async(
        types.DocumentSymbolParams(text_document=types.TextDocumentIdentifier(uri=uri))
    )
    await _settled(client, uri)  # let its checks finish before the next test
    assert result is not None
    names = [s.name for s in result]
    assert names == [
        "robots",
        "groups",
        "grid R1,R2,R3;R4,R5,R6 2.0 1.5",
        "column R1;R4 2.0 0 + column R2;R5 2.0 0 + column R3;R6 2.0 0",
        "grid R1,R2,R3;R4,R5,R6 2.0 1.5",
    ]
    split = result[3]
    assert isinstance(split, types.DocumentSymbol) and split.children is not None
    assert [c.name for c in split.children][3:5] == ["newVL", "move 1.5 30 left"]


def _apply(text: str, edits: Sequence[types.TextEdit]) -> str:
    """Apply LSP edits to an ASCII text (where UTF-16 columns are characters)."""
    starts = [0]
    for line in text.split("\n"):
        starts.append(starts[-1] + len(line) + 1)

    def offset(position: types.Position) -> int:
        return min(starts[position.line] + position.character, len(text))

    for edit in sorted(edits, key=lambda e: offset(e.range.start), reverse=True):
        text = text[: offset(edit.range.start)] + edit.new_text + text[offset(edit.range.end) :]
    return text


MESSY = "robots   R1 R2\n\n\n\nrow R1,R2 0 1.2\nmove 2 0   #forward\nmove 1 0\nwait  .5\n"


@pytest.mark.asyncio(loop_scope="module")
async def test_formatting_returns_edits(client: LanguageClient) -> None:
    uri = _uri()
    _open(client, uri, MESSY)
    edits = await client.text_document_formatting_async(
        types.DocumentFormattingParams(
            text_document=types.TextDocumentIdentifier(uri=uri),
            options=types.FormattingOptions(tab_size=4, insert_spaces=True),
        )
    )
    assert edits, "formatting a messy scenario returns edits"
    assert _apply(MESSY, edits) == fmt.format_text(MESSY)
    untouched = "row R1,R2 0 1.2\n"  # only the lines that change are edited
    assert all(untouched not in edit.new_text for edit in edits)


@pytest.mark.asyncio(loop_scope="module")
async def test_formatting_a_formatted_or_broken_file_changes_nothing(
    client: LanguageClient,
) -> None:
    tidy, broken = _uri(), _uri()
    formatted = fmt.format_text(MESSY)
    assert formatted is not None
    _open(client, tidy, formatted)
    _open(client, broken, MESSY + "mvoe 1 0\n")
    for uri, expected in [(tidy, ()), (broken, None)]:
        edits = await client.text_document_formatting_async(
            types.DocumentFormattingParams(
                text_document=types.TextDocumentIdentifier(uri=uri),
                options=types.FormattingOptions(tab_size=4, insert_spaces=True),
            )
        )
        assert edits == expected


@pytest.mark.asyncio(loop_scope="module")
async def test_broken_text_and_odd_requests_never_kill_the_server(
    client: LanguageClient,
) -> None:
    uri = _uri()
    _open(client, uri, 'robots\n"""\n\t# \x00\n,;:\ngroups\nstart\nstart\n' + "#" * 5000)
    params = await _published(client, uri, WAIT_S)
    assert params.diagnostics
    doc = types.TextDocumentIdentifier(uri=uri)
    for position in [types.Position(line=999, character=0), types.Position(line=1, character=99)]:
        await client.text_document_hover_async(
            types.HoverParams(text_document=doc, position=position)
        )
        await client.text_document_completion_async(
            types.CompletionParams(text_document=doc, position=position)
        )
        await client.text_document_definition_async(
            types.DefinitionParams(text_document=doc, position=position)
        )
    await client.text_document_document_symbol_async(types.DocumentSymbolParams(text_document=doc))
    # still alive and well: the next document is checked as usual
    good = _uri()
    _open(client, good, "robots R1\nrow R1 0 0\nmvoe 1 0\n")
    assert _codes(await _published(client, good, WAIT_S)) == [codes.UNKNOWN_WORD.code]


@pytest.mark.asyncio(loop_scope="module")
async def test_closing_a_document_clears_its_diagnostics(client: LanguageClient) -> None:
    uri = _uri()
    _open(client, uri, "robots R1\nmvoe\n")
    assert (await _published(client, uri, WAIT_S)).diagnostics
    client.text_document_did_close(
        types.DidCloseTextDocumentParams(text_document=types.TextDocumentIdentifier(uri=uri))
    )
    assert (await _published(client, uri, WAIT_S)).diagnostics == ()


@pytest.mark.asyncio(loop_scope="module")
async def test_a_verifier_finding_is_published_after_the_fast_diagnostics(
    client: LanguageClient,
) -> None:
    uri = _uri()
    text = (EXAMPLES / "thesis-7.4.choreo").read_text(encoding="utf-8")
    fast_codes = _pipeline_codes_fast(text)
    assert codes.ROBOTS_COLLIDE.code not in fast_codes  # only the verifier finds it
    _open(client, uri, text)
    fast = await _published(client, uri, WAIT_S)
    assert (fast.version, _codes(fast)) == (1, fast_codes)
    deep = await _published(client, uri, WAIT_S)
    assert deep.version == 1
    assert codes.ROBOTS_COLLIDE.code in _codes(deep)
    assert _codes(deep) == _pipeline_codes(text)


LONG = lsp_support.long_scenario(600)  # its deep check takes seconds: it is still running
# when the edit that supersedes it arrives (the server logs when it starts)


async def _logged(
    messages: Callable[[], Sequence[str]], pattern: str, timeout_s: float = WAIT_S
) -> re.Match[str]:
    """The first log line matching `pattern`, waiting at most `timeout_s` for it."""
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout_s
    while True:
        for message in messages():
            found = re.search(pattern, message)
            if found:
                return found
        if loop.time() > deadline:
            raise TimeoutError(f"nothing like {pattern!r} logged within {timeout_s} s")
        await asyncio.sleep(0.005)


def _log_of(client: LanguageClient) -> Callable[[], list[str]]:
    return lambda: [m.message for m in client.log_messages]


def _deep_started(uri: str, version: int) -> str:
    return rf"deep check of {re.escape(uri)} version {version} started \(worker pid (\d+)\)"


@pytest.mark.asyncio(loop_scope="module")
async def test_an_edit_stops_the_deep_check_of_a_long_scenario(client: LanguageClient) -> None:
    uri = _uri()
    _open(client, uri, LONG)
    fast = await _published(client, uri, WAIT_S)
    assert (fast.version, _codes(fast)) == (1, _pipeline_codes_fast(LONG))
    pid = int((await _logged(_log_of(client), _deep_started(uri, 1)))[1])
    text = (EXAMPLES / "thesis-7.4.choreo").read_text(encoding="utf-8")
    _replace(client, uri, text, 2)
    stopped = rf"deep check of {re.escape(uri)} abandoned \(.*\): worker pid {pid} stopped"
    await _logged(_log_of(client), stopped)
    assert await _gone(pid)  # the superseded check holds no core any more
    deep = await _settled(client, uri)
    assert (deep.version, _codes(deep)) == (2, _pipeline_codes(text))
    assert codes.ROBOTS_COLLIDE.code in _codes(deep)  # the latest text's deep diagnostics
    assert [p.version for p in PUBLISHED if p.uri == uri] == [1, 2, 2]  # none of version 1's


@pytest.mark.asyncio(loop_scope="module")
async def test_the_server_survives_a_crash_of_its_deep_worker(client: LanguageClient) -> None:
    uri = _uri()
    _open(client, uri, LONG)
    await _published(client, uri, WAIT_S)
    pid = int((await _logged(_log_of(client), _deep_started(uri, 1)))[1])
    os.kill(pid, signal.SIGKILL if hasattr(signal, "SIGKILL") else signal.SIGTERM)
    died = rf"deep checker died .* checking {re.escape(uri)} version 1; .*worker pid (\d+)"
    restarted = int((await _logged(_log_of(client), died))[1])
    assert restarted != pid and is_running(restarted)
    _replace(client, uri, VALID, 2)  # the next deep check runs in the new worker
    deep = await _settled(client, uri)
    assert (deep.version, _codes(deep)) == (2, _pipeline_codes(VALID))
    assert [p.version for p in PUBLISHED if p.uri == uri] == [1, 2, 2]


# A server whose deep worker holds every deep check at a gate that never opens: it stays busy
HELD_SERVER = (
    "import functools, sys; from choreolang import lsp; from tests import lsp_support; "
    "lsp.create_server(deep_check=functools.partial(lsp_support.held_deep_check, sys.argv[1]))"
    ".start_io()"
)


@pytest.mark.parametrize("ending", ["exit", "client gone", "server killed"])
@pytest.mark.asyncio
async def test_no_deep_worker_outlives_the_server(ending: str, tmp_path: Path) -> None:
    client = BaseLanguageClient("test", "1")
    logged: list[str] = []
    client.feature(types.WINDOW_LOG_MESSAGE)(lambda params: logged.append(params.message))
    await client.start_io(sys.executable, "-c", HELD_SERVER, str(tmp_path), cwd=ROOT)
    await client.initialize_async(types.InitializeParams(capabilities=types.ClientCapabilities()))
    client.initialized(types.InitializedParams())
    uri = _uri()
    _open(client, uri, VALID)
    pid = int((await _logged(lambda: logged, _deep_started(uri, 1)))[1])
    started = tmp_path / "started"
    while not started.exists() or not started.read_text().strip():
        await asyncio.sleep(0.005)  # the worker is in the deep check now, held for 60 s
    server = client._server
    assert server is not None and server.stdin is not None
    spawned = lsp_support.children(server.pid) | {pid}  # the worker; "spawn"'s resource tracker
    assert len(spawned) >= 2 or not sys.platform.startswith("linux"), spawned
    if ending == "exit":
        await client.shutdown_async(None)
        client.exit(None)
    elif ending == "client gone":  # no shutdown, no exit: the pipe closes
        server.stdin.close()
    else:
        server.kill()
    await asyncio.wait_for(server.wait(), WAIT_S)
    for child in spawned:
        assert await _gone(child), child
    await client.stop()


# ---------------------------------------------------------------------------- two phases


class _InProcess:
    """A `ChoreoLanguageServer` driven directly (no client), its deep stage held at a gate: a
    file that the deep check (`lsp_support.held_deep_check`, in the worker process) waits for."""

    def __init__(
        self, monkeypatch: pytest.MonkeyPatch, folder: Path, deep: lsp.DeepCheck | None = None
    ) -> None:
        self.folder = folder
        self.published: list[types.PublishDiagnosticsParams] = []
        self.logged: list[str] = []
        deep = deep or functools.partial(lsp_support.held_deep_check, str(folder))
        self.server = lsp.ChoreoLanguageServer(debounce_s=0.05, deep_check=deep)
        monkeypatch.setattr(self.server.protocol, "_workspace", Workspace(None))
        monkeypatch.setattr(self.server, "text_document_publish_diagnostics", self.published.append)
        monkeypatch.setattr(
            self.server, "window_log_message", lambda params: self.logged.append(params.message)
        )
        self.uri = _uri()

    def open_gate(self) -> None:
        (self.folder / "gate").touch()

    async def deep_started(self, count: int) -> int:
        """The pid of the worker that ran the `count`th deep check, once it has started: the
        server has handed it to the worker (which is held at the gate now)."""
        started = self.folder / "started"
        loop = asyncio.get_running_loop()
        deadline = loop.time() + WAIT_S
        while True:
            pids = started.read_text().split() if started.exists() else []
            if len(pids) >= count:
                return int(pids[count - 1])
            if loop.time() > deadline:
                raise TimeoutError(f"deep check {count} not started within {WAIT_S} s")
            await asyncio.sleep(0.005)

    def open(self, text: str, uri: str | None = None) -> None:
        uri = uri or self.uri
        item = types.TextDocumentItem(uri=uri, language_id="choreo", version=1, text=text)
        self.server.workspace.put_text_document(item)
        self.server.opened(uri)

    def change(self, text: str, version: int) -> None:
        self.server.workspace.update_text_document(
            types.VersionedTextDocumentIdentifier(uri=self.uri, version=version),
            types.TextDocumentContentChangeWholeDocument(text=text),
        )
        self.server.schedule_check(self.uri)

    async def close(self) -> None:
        """Stop the worker process and thread, before the event loop closes."""
        self.server.shutdown_deep_checks()
        await asyncio.to_thread(self.server._checker.shutdown)
        while self.server._running:  # the tasks that were waiting on them
            await asyncio.sleep(0.002)

    async def publication(self, count: int, timeout_s: float) -> types.PublishDiagnosticsParams:
        """The `count`th publication (1-based), waiting at most `timeout_s` for it."""
        loop = asyncio.get_running_loop()
        deadline = loop.time() + timeout_s
        while len(self.published) < count:
            if loop.time() > deadline:
                raise TimeoutError(f"publication {count} not within {timeout_s} s")
            await asyncio.sleep(0.002)
        return self.published[count - 1]


VALID = "robots R1 R2\nrow R1,R2 0 1.2\nmove 2 0\n"
BROKEN = "robots R1 R2\nrow R1,R2 0 1.2\nmove 2 0x\n"


async def _gone(pid: int, timeout_s: float = WAIT_S) -> bool:
    """Whether process `pid` ends within `timeout_s`."""
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout_s
    while is_running(pid):
        if loop.time() > deadline:
            return False
        await asyncio.sleep(0.01)
    return True


@pytest.mark.asyncio
async def test_a_slow_deep_check_does_not_delay_the_next_edits_diagnostics(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    run = _InProcess(monkeypatch, tmp_path)
    run.open(VALID)
    fast = await run.publication(1, WAIT_S)
    assert (fast.version, _codes(fast)) == (1, [])
    await run.deep_started(1)  # and held at the gate (60 s, longer than WAIT_S): the edit's
    # diagnostics arriving within WAIT_S show that they do not wait for it
    run.change(BROKEN, 2)
    broken = await run.publication(2, WAIT_S)
    assert broken.version == 2
    assert _codes(broken) == _pipeline_codes(BROKEN)
    assert any(code.startswith("P") for code in _codes(broken))
    await run.close()


@pytest.mark.asyncio
async def test_a_superseded_deep_check_is_stopped_and_its_result_never_published(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    edited = VALID.replace("move 2 0", "move 3 0")
    run = _InProcess(monkeypatch, tmp_path)
    run.open(VALID)
    await run.publication(1, WAIT_S)
    first = await run.deep_started(1)  # version 1's, held at the gate
    run.change(edited, 2)  # error-free too: it wants a deep check of its own
    assert await _gone(first)  # version 1's worker was killed: its core is free
    assert (await run.publication(2, WAIT_S)).version == 2
    second = await run.deep_started(2)  # version 2's, in a new worker
    assert second != first
    run.open_gate()
    deep = await run.publication(3, WAIT_S)
    assert (deep.version, _codes(deep)) == (2, _pipeline_codes(edited))
    await run.close()
    assert [p.version for p in run.published] == [1, 2, 2]
    assert any(f"worker pid {first} stopped" in line for line in run.logged)
    assert await _gone(second)  # and closing the server leaves no worker behind


@pytest.mark.asyncio
async def test_a_deep_check_of_another_document_is_not_stopped(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    run = _InProcess(monkeypatch, tmp_path)
    run.open(VALID)
    await run.publication(1, WAIT_S)
    first = await run.deep_started(1)
    run.open(BROKEN, _uri())  # another document opens meanwhile
    assert (await run.publication(2, WAIT_S)).uri != run.uri
    assert is_running(first)
    run.open_gate()
    deep = await run.publication(3, WAIT_S)
    assert (deep.uri, deep.version, _codes(deep)) == (run.uri, 1, _pipeline_codes(VALID))
    await run.close()


@pytest.mark.asyncio
async def test_a_failing_deep_check_is_logged_and_the_worker_stays(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    run = _InProcess(monkeypatch, tmp_path, lsp_support.failing_deep_check)
    run.open(VALID)
    await run.publication(1, WAIT_S)
    await _logged(lambda: run.logged, r"(?s)checking .* failed: .*no deep check of .* today")
    pid = run.server._deep_worker.pid
    assert pid is not None and is_running(pid)
    run.open(BROKEN, _uri())  # the server carries on
    assert any(code.startswith("P") for code in _codes(await run.publication(2, WAIT_S)))
    await run.close()
    assert len(run.published) == 2  # the fast diagnostics stand for the failed deep check


@pytest.mark.asyncio
async def test_a_document_closed_and_opened_again_never_shows_the_old_texts_diagnostics(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    reopened = "robots R1 R2\nrow R1,R2 0 1.2\nmove 2 0 0 0 0\nwaitx\n"
    assert _pipeline_codes(reopened) != _pipeline_codes(BROKEN)
    checked: list[str] = []  # the texts the checker thread checked, in order
    check = lsp._check_and_convert

    def recording(name: str, text: str, *rest: Any) -> Any:
        checked.append(text)
        return check(name, text, *rest)

    monkeypatch.setattr(lsp, "_check_and_convert", recording)
    run = _InProcess(monkeypatch, tmp_path)
    hold = threading.Event()
    run.server._checker.submit(hold.wait)  # the checker thread is busy until `hold` is set
    run.open(BROKEN)
    await asyncio.sleep(0)  # one turn of the loop: the check has read BROKEN, and waits
    run.server.workspace.remove_text_document(run.uri)  # closed (as pygls's didClose) ...
    run.server.forget(run.uri)
    run.open(reopened)  # ... and opened again, at version 1 again, with another text
    hold.set()
    params = await run.publication(1, WAIT_S)
    assert checked == [BROKEN, reopened]  # BROKEN's check ran to its end, then the new text's
    await run.close()
    assert [(p.version, _codes(p)) for p in run.published] == [(1, _pipeline_codes(reopened))]
    assert params.version == 1


# ---------------------------------------------------------------------------- positions


@pytest.mark.parametrize(
    ("encoding", "expected"),
    [(lsp.UTF16, 12), (lsp.UTF8, 15), (lsp.UTF32, 11)],
)
def test_columns_are_counted_in_the_negotiated_encoding(encoding: str, expected: int) -> None:
    # é is 1 UTF-16 unit and 2 UTF-8 bytes; 🤖 is 2 UTF-16 units and 4 UTF-8 bytes
    source = SourceFile("t", 'robots R1\nsay "é🤖 R" R1\n')
    offset = source.text.index("R1", 10)
    position = lsp.lsp_position(source, offset, encoding)
    assert (position.line, position.character) == (1, expected)
    assert lsp.source_offset(source, position, encoding) == offset


def test_positions_at_the_ends_of_the_text() -> None:
    source = SourceFile("t", "robots R1\n")
    end = lsp.lsp_position(source, len(source.text))
    assert (end.line, end.character) == (1, 0)
    assert lsp.source_offset(source, types.Position(line=0, character=99)) == len("robots R1")
    assert lsp.source_offset(source, types.Position(line=7, character=0)) == len(source.text)


def test_diagnostics_carry_hint_labels_and_code() -> None:
    text = "robots R1\nrobots R2\n"
    source = SourceFile("t", text)
    [diagnostic] = parse(source).diagnostics
    converted = lsp.lsp_diagnostic(source, diagnostic, "file:///t.choreo")
    assert converted.code == codes.DUPLICATE_ROBOTS.code
    assert converted.range == _rng(1, 0, 6)
    assert converted.message.endswith(f"\nhint: {diagnostic.hint}")
    assert converted.related_information is not None
    [related] = converted.related_information
    assert related.location.range == _rng(0, 0, 9)


# ---------------------------------------------------------------------------- analysis


def test_the_tolerant_program_keeps_the_real_offsets() -> None:
    text = SHOW + "move 2 0 lef$t\nrow R1,\n"
    source = SourceFile("t", text)
    assert parse(source).program is None
    program = lsp.tolerant_program(source)
    assert program is not None
    assert program.roles == ("R1", "R2", "R3")
    role = program.robots.robots[2].role
    assert source.text[role.span.start : role.span.end] == "R3"
    assert len(program.body) == 2  # the broken lines are left out


def _labels(text: str, program_text: str = SHOW) -> set[str]:
    lines = (program_text + text).split("\n")
    program = lsp.tolerant_program(SourceFile("t", program_text))
    items = lsp.completion_items(lines, len(lines) - 1, len(lines[-1]), program)
    return {item.label for item in items}


@pytest.mark.parametrize(
    ("typed", "expected"),
    [
        ("square R1,R2;", {"R1", "R2", "R3"}),
        ("square R1,R2;R3,R1 ", set()),  # ROW_GAPS: numbers
        ("circle 2 90 0.1 ", {"left", "right"}),
        ("wait 1 ", {"left", "right"}),
        ('say "hi" ', {"left", "right", "R1", "R2", "R3"}),
        ('say "hi ', set()),  # inside the string
        ("move 2 0 # ", set()),  # inside a comment
        ("newVL ", set()),
        ("bogus ", set()),
    ],
)
def test_completion_in_context(typed: str, expected: set[str]) -> None:
    assert _labels(typed) == expected


def test_completion_in_the_header() -> None:
    assert _labels("", "") == {"robots"}
    assert _labels("robots R1:", "") == {"husky", "tradr", "sim2d"}
    assert _labels("st", "robots R1 R2\ngroups\n") == {"start"}
    assert _labels("g1 R", "robots R1 R2\ngroups\n") == {"R1", "R2"}
    assert "groups" in _labels("", "robots R1 R2\n")
    assert "groups" not in _labels("", SHOW)


def test_hover_names_roles_groups_and_models() -> None:
    source = SourceFile("t", SHOW + "move 1 0 left\n")
    program = parse(source).program

    def hover(word: str, start: int = 0) -> str | None:
        return lsp.hover_markdown(source, source.text.index(word, start) + 1, program)

    assert hover("R2") == "**role** `R2`: robot model `husky`; in group `right`"
    assert hover("left", len(SHOW)) == "**group** `left`: `R1`, `R3`"
    text = hover("husky")
    assert text is not None and "v_max 1.0 m/s" in text
    assert lsp.hover_markdown(source, source.text.index("2 0"), program) is None  # a number


def test_a_failing_handler_answers_its_default_and_logs() -> None:
    logged: list[Any] = []

    class Server:
        def window_log_message(self, params: types.LogMessageParams) -> None:
            logged.append(params)

    @lsp._guarded("default")
    def broken(ls: Any, params: Any) -> str:
        raise RuntimeError("boom")

    assert broken(Server(), None) == "default"
    [message] = logged
    assert "broken failed: RuntimeError: boom" in message.message


def test_an_internal_error_becomes_an_e001(monkeypatch: pytest.MonkeyPatch) -> None:
    def explode(source: SourceFile, **options: Any) -> Any:
        raise ZeroDivisionError("deep inside")

    monkeypatch.setattr(lsp, "check_source", explode)
    result = lsp.check_text(SourceFile("t", "robots R1\n"))
    [diagnostic] = result.diagnostics
    assert diagnostic.code == codes.INTERNAL_ERROR.code
    assert diagnostic.span == Span(0, 0)


def test_the_examples_have_an_outline() -> None:
    for path in sorted(Path(EXAMPLES).glob("*.choreo")):
        source = SourceFile(path.name, path.read_text(encoding="utf-8"))
        program = lsp.tolerant_program(source)
        assert program is not None, path.name
        symbols = lsp.document_symbols(source, program)
        assert symbols[0].name == "robots"
        formation_changes = [s for s in symbols if s.kind == types.SymbolKind.Struct]
        assert formation_changes, path.name


_PIECES = [
    "robots ",
    "groups",
    "start",
    "square ",
    "row ",
    "move ",
    "say ",
    "newVL",
    "R1",
    "R2:husky",
    "g1",
    "1.5",
    "-30",
    ",",
    ";",
    ":",
    '"',
    "#",
    " ",
    "  ",
    "\n",
    "\t",
    "é",
    "🤖",
    "\r\n",
]


@settings(max_examples=150, deadline=None)
@given(st.lists(st.sampled_from(_PIECES), max_size=40))
def test_no_feature_raises_on_any_text(pieces: list[str]) -> None:
    source = SourceFile("t", "".join(pieces))
    program = lsp.tolerant_program(source)
    lines = [*source.lines, ""]
    for line_index, line in enumerate(lines):
        for column in range(len(line) + 1):
            lsp.completion_items(lines, line_index, column, program)
    for offset in range(len(source.text) + 1):
        lsp.hover_markdown(source, offset, program)
        position = lsp.lsp_position(source, offset)
        if source.text[offset - 1 : offset + 1] != "\r\n":  # inside a line break: no column
            assert lsp.source_offset(source, position) == offset
        if program is not None:
            lsp.definition_span(source, offset, program)
    if program is not None:
        lsp.document_symbols(source, program)
    lsp.formatting_edits(source)
