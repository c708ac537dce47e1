"""The choreo language server (`choreo lsp`): live diagnostics and editor features over LSP.

Diagnostics come from the same pipeline as `choreo check` (`pipeline.check_source`), in two
phases. The fast stages (parse, timeline, checker) run on open at once, on change debounced
(`ChoreoLanguageServer.schedule_check`: an edit after a pause is checked at once, a burst of
keystrokes once more `DEBOUNCE_S` after its last one), on one worker thread, one per document at
a time; their findings are published at once. When they have no errors, the deep stages
(compile, verify: tens of seconds on a long scenario) run in a worker process (`_DeepWorker`),
one deep check at a time, and the full set is published when they are done. A result, fast or
deep, for a text that has changed since is dropped: a newer check is already scheduled (a
document closed and opened again has changed, even at the same version number).

An edit of a document (or closing it) while its deep check runs stops that check at once: the
worker process is killed, which frees its core for the deep check of the new text, and a new
worker is started and warms up meanwhile. Being a process, the deep check never holds the
server's GIL, so the fast check of the next edit and the reading of the client's messages do
not wait for it. Workers are forked from a "forkserver" that has imported the deep stages once
(spawned where there is none, on Windows); a worker stays for the next deep checks and sends
the diagnostics back as plain data. If it dies, the server logs it, starts another, and the
document keeps its fast diagnostics until its next edit. No worker outlives the server:
`shutdown` and `exit` stop it, so does the client closing the connection, and a worker whose
server died (even killed) ends at once. The server logs to the client (`window/logMessage`,
type Log) when a deep check starts and when one is abandoned, with the worker's pid.

Formatting is `choreo fmt`'s (`fmt.format_source`), sent as edits of the changed lines only.
Positions are worked out from spans exactly as `choreolang.render` does (`SourceFile.position`),
then converted to the client's units: LSP columns count UTF-16 code units unless the client
negotiated UTF-8 or UTF-32.

Hover, completion, go to definition and the outline need the document's AST while it is being
typed, that is, while it has errors. `tolerant_program` parses it with the broken lines blanked
out (offsets unchanged, so spans still point into the real text); completion falls back to the
last program that parsed for names it cannot find otherwise.

A handler that raises is logged to the client and answers with an empty result: broken text
must never take the server down.
"""

from __future__ import annotations

import asyncio
import difflib
import functools
import itertools
import logging
import math
import multiprocessing
import multiprocessing.connection
import multiprocessing.context
import os
import re
import sys
import threading
import traceback
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from multiprocessing.connection import Connection
from multiprocessing.process import BaseProcess
from typing import Any, Literal, TypeVar

from lsprotocol import types
from lsprotocol.converters import get_converter
from pygls import uris
from pygls.lsp.server import LanguageServer

from choreolang import __version__, codes, fmt, language, models
from choreolang.ast import Formation, GroupDef, Instruction, NewVL, Program, RobotDecl
from choreolang.diagnostics import Diagnostic, Severity
from choreolang.parser import parse
from choreolang.pipeline import CheckResult, check_source
from choreolang.source import SourceFile, Span

logger = logging.getLogger(__name__)

DEBOUNCE_S = 0.1  # a burst of typing is checked this long after its last keystroke
SOURCE = "choreo"  # the `source` of every published diagnostic

UTF8 = types.PositionEncodingKind.Utf8
UTF16 = types.PositionEncodingKind.Utf16
UTF32 = types.PositionEncodingKind.Utf32

_SEVERITY = {
    Severity.ERROR: types.DiagnosticSeverity.Error,
    Severity.WARNING: types.DiagnosticSeverity.Warning,
    Severity.INFO: types.DiagnosticSeverity.Information,
}
_WORD = re.compile(r"[A-Za-z_][A-Za-z0-9_-]*")


# ---------------------------------------------------------------------------- positions


def _units(text: str, encoding: str) -> int:
    """How many code units of the client's encoding `text` takes."""
    if encoding == UTF32:
        return len(text)
    if encoding == UTF8:
        return len(text.encode("utf-8", errors="surrogatepass"))
    return len(text.encode("utf-16-le", errors="surrogatepass")) // 2


def lsp_position(source: SourceFile, offset: int, encoding: str = UTF16) -> types.Position:
    """The LSP position (0-based line, column in the client's code units) of a character offset."""
    position = source.position(offset)
    line_start = source.line_span(position.line).start
    prefix = source.text[line_start : line_start + position.column - 1]
    return types.Position(line=position.line - 1, character=_units(prefix, encoding))


def lsp_range(source: SourceFile, span: Span, encoding: str = UTF16) -> types.Range:
    """The LSP range of a span."""
    return types.Range(
        start=lsp_position(source, span.start, encoding),
        end=lsp_position(source, span.end, encoding),
    )


def source_offset(source: SourceFile, position: types.Position, encoding: str = UTF16) -> int:
    """The character offset of an LSP position; positions past a line's end clamp to it."""
    if position.line >= source.line_count:
        return len(source.text)
    span = source.line_span(position.line + 1)
    units = 0
    for index, char in enumerate(source.text[span.start : span.end]):
        if units >= position.character:
            return span.start + index
        units += _units(char, encoding)
    return span.end


def lsp_diagnostic(
    source: SourceFile, diagnostic: Diagnostic, uri: str, encoding: str = UTF16
) -> types.Diagnostic:
    """A choreo diagnostic as LSP shows it: the message, then the hint and notes below it."""
    message = diagnostic.message
    if diagnostic.hint:
        message += f"\nhint: {diagnostic.hint}"
    for note in diagnostic.notes:
        message += f"\nnote: {note}"
    related = [
        types.DiagnosticRelatedInformation(
            location=types.Location(uri=uri, range=lsp_range(source, label.span, encoding)),
            message=label.message or diagnostic.message,
        )
        for label in diagnostic.labels
    ]
    return types.Diagnostic(
        range=lsp_range(source, diagnostic.span, encoding),
        message=message,
        severity=_SEVERITY[diagnostic.severity],
        code=diagnostic.code,
        source=SOURCE,
        related_information=related or None,
    )


# ---------------------------------------------------------------------------- analysis


def check_text(source: SourceFile, through: Literal["check", "verify"] = "verify") -> CheckResult:
    """`check_source`, with an exception inside choreo turned into an E001 at the file start.

    `through="check"` runs the fast stages only (see `pipeline.check_source`).
    """
    try:
        return check_source(source, through=through)
    except Exception as error:  # the server reports, never dies
        logger.exception("internal error while checking %s", source.name)
        diagnostic = codes.INTERNAL_ERROR.at(
            Span(0, 0),
            f"internal error: {type(error).__name__}: {error}",
            hint="this is a bug in choreo; the language server log has the traceback",
        )
        return CheckResult(source, None, (diagnostic,))


def tolerant_program(source: SourceFile) -> Program | None:
    """The program of a text with errors: the lines that do not parse are blanked out.

    Blanking replaces characters with spaces, so every span still points into `source.text`.
    Gives up (None) when three rounds of blanking still leave errors.
    """
    result = parse(source)
    text = source.text
    for _ in range(3):
        if result.program is not None:
            return result.program
        broken = {source.position(d.span.start).line for d in result.diagnostics if d.is_error}
        chars = list(text)
        for line in broken:
            span = source.line_span(line)
            chars[span.start : span.end] = " " * (span.end - span.start)
        blanked = "".join(chars)
        if blanked == text:
            return None
        text = blanked
        result = parse(SourceFile(source.name, text))
    return result.program


def _declared_roles(program: Program) -> dict[str, RobotDecl]:
    return {d.role.text: d for d in program.robots.robots}


def _declared_groups(program: Program) -> dict[str, GroupDef]:
    return {g.name.text: g for g in program.groups.groups} if program.groups else {}


def _code_part(line: str) -> str:
    """The line without its comment (a `#` inside a string is no comment)."""
    in_string = False
    for index, char in enumerate(line):
        if char == '"':
            in_string = not in_string
        elif char == "#" and not in_string:
            return line[:index]
    return line


def _head(line: str) -> str | None:
    words = _code_part(line).split()
    return words[0] if words else None


@dataclass(frozen=True)
class _LineContext:
    """Where the cursor is: the block it is in and the words before it on its line."""

    robots_seen: bool  # a robots line comes before this line
    in_groups: bool  # inside an open groups block
    body_started: bool  # a shape or instruction line comes before this line
    words: tuple[str, ...]  # the complete words before the cursor
    partial: str  # the word being typed (may be empty)
    in_comment_or_string: bool


def _line_context(lines: Sequence[str], line: int, column: int) -> _LineContext:
    robots_seen = in_groups = body_started = False
    for text in lines[:line]:
        head = _head(text)
        if head == "robots":
            robots_seen = True
        elif head == "groups":
            in_groups = True
        elif head == "start":
            in_groups = False
        elif head in language.SHAPES or head in language.INSTRUCTIONS:
            in_groups, body_started = False, True
    prefix = lines[line][:column] if line < len(lines) else ""
    code = _code_part(prefix)
    blocked = code != prefix or code.count('"') % 2 == 1
    words = code.split()
    partial = "" if not words or code[-1:].isspace() else words.pop()
    return _LineContext(robots_seen, in_groups, body_started, tuple(words), partial, blocked)


# ---------------------------------------------------------------------------- hover


def keyword_markdown(keyword: language.Keyword) -> str:
    """The reference text of a keyword, as hover and completion show it."""
    lines = [f"```choreo\n{keyword.signature}\n```", "", keyword.summary]
    if keyword.params:
        lines.append("")
        lines += [f"* `{p.display}`: {p.meaning}" for p in keyword.params]
    return "\n".join(lines)


def _model_markdown(name: str) -> str | None:
    model = models.CATALOGUE.get(name)
    if model is None:
        return None
    return (
        f"**robot model** `{model.name}`: footprint {model.length_m} × {model.width_m} m, "
        f"v_max {model.v_max_m_s} m/s"
    )


def _role_markdown(decl: RobotDecl, program: Program) -> str:
    model = decl.model.text if decl.model else models.DEFAULT_MODEL
    member_of = [
        group.name.text
        for group in _declared_groups(program).values()
        if decl.role.text in {m.text for m in group.members}
    ]
    text = f"**role** `{decl.role.text}`: robot model `{model}`"
    if member_of:
        text += "; in group " + ", ".join(f"`{g}`" for g in member_of)
    return text


def _group_markdown(group: GroupDef) -> str:
    members = ", ".join(f"`{m.text}`" for m in group.members) or "no robots"
    return f"**group** `{group.name.text}`: {members}"


def _word_at(line: str, column: int) -> tuple[int, int, str] | None:
    for m in _WORD.finditer(line):
        if m.start() <= column <= m.end():
            return m.start(), m.end(), m.group()
    return None


def hover_markdown(source: SourceFile, offset: int, program: Program | None) -> str | None:
    """What hovering at `offset` shows: a keyword's reference, or what a name is."""
    line = source.position(offset).line
    line_span = source.line_span(line)
    found = _word_at(source.text[line_span.start : line_span.end], offset - line_span.start)
    if found is None:
        return None
    start, _, word = found
    first = start == len(source.line_text(line)) - len(source.line_text(line).lstrip())
    keyword = language.BY_WORD.get(word)
    if keyword is not None and first:
        return keyword_markdown(keyword)
    if program is not None:
        if word in _declared_roles(program):
            return _role_markdown(_declared_roles(program)[word], program)
        if word in _declared_groups(program):
            return _group_markdown(_declared_groups(program)[word])
    before = source.text[line_span.start + start - 1 : line_span.start + start]
    if before == ":":
        return _model_markdown(word)
    return keyword_markdown(keyword) if keyword is not None else None


# ---------------------------------------------------------------------------- completion


def _keyword_item(keyword: language.Keyword) -> types.CompletionItem:
    kind = (
        types.CompletionItemKind.Struct
        if keyword.kind is language.KeywordKind.SHAPE
        else types.CompletionItemKind.Keyword
    )
    return types.CompletionItem(
        label=keyword.word,
        kind=kind,
        detail=keyword.signature,
        documentation=types.MarkupContent(
            kind=types.MarkupKind.Markdown, value=keyword_markdown(keyword)
        ),
    )


def _name_items(
    names: Iterable[str], kind: types.CompletionItemKind, detail: str
) -> list[types.CompletionItem]:
    return [types.CompletionItem(label=n, kind=kind, detail=detail) for n in names]


def completion_items(
    lines: Sequence[str], line: int, column: int, program: Program | None
) -> list[types.CompletionItem]:
    """What to offer at (line, column) (0-based, characters): keywords at a line's start,
    roles where a role goes (arrangements, group definitions), groups after an instruction's
    numbers, models after `ROLE:` on the robots line."""
    context = _line_context(lines, line, column)
    if context.in_comment_or_string:
        return []
    roles = list(_declared_roles(program)) if program else []
    groups = list(_declared_groups(program)) if program else []
    role_items = _name_items(roles, types.CompletionItemKind.Variable, "role")
    group_items = _name_items(groups, types.CompletionItemKind.Module, "group")
    if not context.words:  # the first word of the line
        if not context.robots_seen:
            words = ["robots"]
        elif context.in_groups:
            words = ["start"]
        else:
            words = [k.word for k in language.KEYWORDS if k.kind is not language.KeywordKind.BLOCK]
            if not context.body_started:
                words.insert(0, "groups")
        return [_keyword_item(language.BY_WORD[w]) for w in words]
    head = language.BY_WORD.get(context.words[0])
    index = len(context.words) - 1  # the parameter being typed
    if head is None:
        return role_items if context.in_groups else []  # `NAME ROLE...` in the groups block
    if head.word == "robots":
        if ":" in context.partial:
            models_ = sorted(models.CATALOGUE)
            return _name_items(models_, types.CompletionItemKind.Class, "robot model")
        return []
    if head.kind is language.KeywordKind.SHAPE:
        return role_items if index == 0 else []  # the arrangement
    if index >= len(head.params):
        return []
    param = head.params[index].name
    if param == "GROUP":
        return group_items
    if param == "GROUP|ROLE":
        return group_items + role_items
    return []


# ---------------------------------------------------------------------------- definition


def definition_span(source: SourceFile, offset: int, program: Program) -> Span | None:
    """The declaration of the role or group named at `offset`: in `robots`, or in `groups`."""
    line = source.position(offset).line
    line_span = source.line_span(line)
    found = _word_at(source.text[line_span.start : line_span.end], offset - line_span.start)
    if found is None:
        return None
    word = found[2]
    if found[0] > 0 and source.text[line_span.start + found[0] - 1] == ":":
        return None  # a model name
    role = _declared_roles(program).get(word)
    if role is not None:
        return role.role.span
    group = _declared_groups(program).get(word)
    return group.name.span if group is not None else None


# ---------------------------------------------------------------------------- outline


def _statement_text(source: SourceFile, span: Span) -> str:
    return " ".join(source.text[span.start : span.end].split())


def document_symbols(
    source: SourceFile, program: Program, encoding: str = UTF16
) -> list[types.DocumentSymbol]:
    """The outline: the robots, the groups, then every formation change (a run of formation
    lines and its `newVL`) with the instructions that follow it until the next one."""

    def symbol(
        name: str,
        kind: types.SymbolKind,
        span: Span,
        selection: Span,
        children: list[types.DocumentSymbol] | None = None,
        detail: str | None = None,
    ) -> types.DocumentSymbol:
        return types.DocumentSymbol(
            name=name,
            kind=kind,
            range=lsp_range(source, span, encoding),
            selection_range=lsp_range(source, selection, encoding),
            detail=detail,
            children=children,
        )

    out: list[types.DocumentSymbol] = []
    robots = program.robots
    if robots.robots:
        roles = [
            symbol(
                d.role.text,
                types.SymbolKind.Variable,
                d.span,
                d.role.span,
                detail=d.model.text if d.model else models.DEFAULT_MODEL,
            )
            for d in robots.robots
        ]
        out.append(symbol("robots", types.SymbolKind.Namespace, robots.span, robots.keyword, roles))
    if program.groups is not None:
        block = program.groups
        groups = [
            symbol(
                g.name.text,
                types.SymbolKind.Module,
                g.span,
                g.name.span,
                detail=" ".join(m.text for m in g.members),
            )
            for g in block.groups
        ]
        end = block.close or (block.groups[-1].span if block.groups else block.open)
        out.append(
            symbol("groups", types.SymbolKind.Namespace, block.open.cover(end), block.open, groups)
        )
    for run, steps in _formation_runs(program.body):
        if not run:  # instructions before the first formation line
            out += [_instruction_symbol(source, i, encoding) for i in steps]
            continue
        lines = [i for i in run if isinstance(i, Formation)]
        name = " + ".join(_statement_text(source, f.span) for f in lines)
        children = [_instruction_symbol(source, i, encoding) for i in (run if len(run) > 1 else [])]
        children += [_instruction_symbol(source, i, encoding) for i in steps]
        last = (steps or run)[-1]
        out.append(
            symbol(
                name,
                types.SymbolKind.Struct,
                run[0].span.cover(last.span),
                run[0].keyword,
                children,
                detail="formation change" if len(lines) == 1 else f"{len(lines)} formations",
            )
        )
    return out


def _instruction_symbol(
    source: SourceFile, instruction: Instruction, encoding: str
) -> types.DocumentSymbol:
    kind = types.SymbolKind.Struct if isinstance(instruction, Formation) else types.SymbolKind.Event
    return types.DocumentSymbol(
        name=_statement_text(source, instruction.span),
        kind=kind,
        range=lsp_range(source, instruction.span, encoding),
        selection_range=lsp_range(source, instruction.keyword, encoding),
    )


def _formation_runs(
    body: Sequence[Instruction],
) -> list[tuple[list[Instruction], list[Instruction]]]:
    """The body cut into (formation lines + their newVL, the instructions after them)."""
    runs: list[tuple[list[Instruction], list[Instruction]]] = []
    for instruction in body:
        in_run = bool(runs) and not runs[-1][1] and bool(runs[-1][0])
        if isinstance(instruction, Formation):
            if in_run and not isinstance(runs[-1][0][-1], NewVL):
                runs[-1][0].append(instruction)
            else:
                runs.append(([instruction], []))
        elif isinstance(instruction, NewVL) and in_run and not isinstance(runs[-1][0][-1], NewVL):
            runs[-1][0].append(instruction)
        elif runs:
            runs[-1][1].append(instruction)
        else:
            runs.append(([], [instruction]))
    return runs


# ---------------------------------------------------------------------------- formatting


def formatting_edits(source: SourceFile, encoding: str = UTF16) -> list[types.TextEdit] | None:
    """The edits that turn the text into `choreo fmt`'s layout; None when it does not parse.

    One edit per run of changed lines (not one replacing everything), so that the editor keeps
    the cursor, the folds and the undo history of the lines that stay.
    """
    formatted = fmt.format_source(source)
    if formatted is None:
        return None
    old, new = _lines_with_ends(source.text), _lines_with_ends(formatted)
    starts = [0]
    for line in old:
        starts.append(starts[-1] + len(line))
    edits = []
    matcher = difflib.SequenceMatcher(a=old, b=new, autojunk=False)
    for tag, i1, i2, j1, j2 in matcher.get_opcodes():
        if tag == "equal":
            continue
        edits.append(
            types.TextEdit(
                range=lsp_range(source, Span(starts[i1], starts[i2]), encoding),
                new_text="".join(new[j1:j2]),
            )
        )
    return edits


def _lines_with_ends(text: str) -> list[str]:
    # split where SourceFile splits: at "\n" only
    return re.findall(r"[^\n]*\n|[^\n]+$", text)


# ---------------------------------------------------------------------------- the server


@dataclass(frozen=True)
class _Checked:
    check: CheckResult
    diagnostics: list[types.Diagnostic]


def _check_and_convert(
    name: str, text: str, uri: str, encoding: str, through: Literal["check", "verify"]
) -> _Checked:
    """A check's work: check the text and convert the diagnostics for the client."""
    source = SourceFile(name, text)
    result = check_text(source, through)
    return _Checked(result, [lsp_diagnostic(source, d, uri, encoding) for d in result.diagnostics])


DeepCheck = Callable[[str, str, str, str], list[Any]]
"""The deep worker's job: (file name, text, uri, encoding) to the LSP diagnostics of every
stage, as plain data (`lsprotocol`'s JSON form), so that it crosses the process boundary."""


def deep_diagnostics(name: str, text: str, uri: str, encoding: str) -> list[Any]:
    """Every stage's diagnostics of the text, in the JSON form of LSP diagnostics."""
    checked = _check_and_convert(name, text, uri, encoding, "verify")
    return [_CONVERTER.unstructure(d) for d in checked.diagnostics]


_CONVERTER = get_converter()
_WARM_UP = "robots R1 R2\nrow R1,R2 0 1.2\nmove 2 0\n"  # compiles and verifies


def _exit_with_server(alive: Connection) -> None:
    """End this process as soon as the server ends, even in the middle of a job: `alive` is the
    reading end of a pipe that nobody writes to, so it turns readable when the server's writing
    end closes. (`multiprocessing.parent_process().sentinel` would not do: under "forkserver"
    it is readable from the start.)"""

    def watch() -> None:
        multiprocessing.connection.wait([alive])
        os._exit(0)

    threading.Thread(target=watch, name="choreo-deep-watch", daemon=True).start()


def _deep_worker_main(conn: Connection, alive: Connection, check: DeepCheck) -> None:
    """The deep worker process: warm up, then answer jobs from `conn` one at a time, each with
    ("ok", diagnostics) or ("error", traceback), until the server closes the connection.

    The warm-up runs choreo's own deep stages, not `check`: `check` runs the jobs and nothing
    else, so a test's `check` that holds its job at a gate (`tests/lsp_support`) is entered
    only once the server has handed a deep check to the worker."""
    _exit_with_server(alive)
    os.dup2(2, 1)  # standard output is the server's channel to the client: keep it clean
    sys.stdout = sys.stderr
    try:
        deep_diagnostics("<warm-up>", _WARM_UP, "untitled:warm-up", UTF16)  # imports the stages
    except Exception:
        logger.exception("the deep checker's warm-up failed")
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            return  # the server closed the connection: it is done
        try:
            reply: tuple[str, Any] = ("ok", check(*job))
        except Exception:
            reply = ("error", traceback.format_exc())
        try:
            conn.send(reply)
        except OSError:
            return  # the server is gone


def _exchange(conn: Connection, job: tuple[str, str, str, str]) -> Any:
    """Send a job and wait for its reply (on a thread: a long text fills the pipe until the
    worker reads it, and the reply takes as long as the deep check)."""
    conn.send(job)
    return conn.recv()


_PRELOAD = ["choreolang.lsp", "choreolang.compiler", "choreolang.verify"]


def _worker_context() -> (
    multiprocessing.context.ForkServerContext | multiprocessing.context.SpawnContext
):
    """The "forkserver" context, its server preloading the deep stages; else "spawn"."""
    if "forkserver" in multiprocessing.get_all_start_methods():
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload(_PRELOAD)
        return context
    return multiprocessing.get_context("spawn")


class _DeepWorker:
    """The worker process that runs the deep stages, one job at a time.

    A process, not a thread: a deep check that is no longer wanted is stopped at once by killing
    the process (`cancel`), which frees its core, and compile and verify never hold the GIL of
    the server, whose reading of stdin would wait for it. After it is killed, or dies, a new one
    is started at once, so that the next deep check finds it warm. Where there is "forkserver"
    (Linux, macOS) workers are forked from a server process that has imported choreo's stages
    once, so a new worker is ready in milliseconds; elsewhere (Windows) they are spawned, and
    each imports them (about a second). Forking the language server itself, which has threads,
    would be unsafe.
    """

    def __init__(self, check: DeepCheck) -> None:
        self._check = check
        self._context = _worker_context()
        self._process: BaseProcess | None = None
        self._conn: Connection | None = None
        # the server holds the writing end for as long as it lives; every worker watches the
        # reading end (`_exit_with_server`)
        self._alive, self._alive_writer = self._context.Pipe(duplex=False)
        self._waiter = ThreadPoolExecutor(max_workers=1, thread_name_prefix="choreo-deep-wait")
        self._cancelled = False
        self._closed = False
        self.lock = asyncio.Lock()  # held by the deep check that uses the worker
        self.busy_with: str | None = None  # the document being checked now

    @property
    def pid(self) -> int | None:
        """The worker process's id (None before the first start, and after `close`)."""
        return self._process.pid if self._process is not None else None

    def start(self) -> None:
        """Start the worker process if it is not running."""
        if self._closed or (self._process is not None and self._process.is_alive()):
            return
        self._reap()
        ours, theirs = self._context.Pipe()
        process = self._context.Process(
            target=_deep_worker_main,
            args=(theirs, self._alive, self._check),
            name="choreo-deep",
            daemon=True,
        )
        process.start()
        theirs.close()  # only the child holds its end: its death ends our recv
        self._process, self._conn = process, ours

    async def run(self, job: tuple[str, str, str, str], uri: str) -> tuple[str, Any]:
        """Run one job; the reply ("ok", diagnostics), ("error", traceback), ("cancelled", None)
        when `cancel` stopped it, or ("died", exit code) when the process ended by itself."""
        self.start()
        process, conn = self._process, self._conn
        if process is None or conn is None:
            return "cancelled", None  # closed
        self._cancelled = False
        self.busy_with = uri
        try:
            reply: tuple[str, Any] = await asyncio.get_running_loop().run_in_executor(
                self._waiter, _exchange, conn, job
            )
            return reply
        except (EOFError, OSError):
            if self._closed:
                return "cancelled", None
            process.join(5)
            return ("cancelled", None) if self._cancelled else ("died", process.exitcode)
        finally:
            self.busy_with = None
            if not self._closed and not process.is_alive():
                self.start()  # warm again before the next deep check wants it

    def cancel(self) -> int | None:
        """Stop the job that is running by killing the process; its pid (None if none)."""
        process = self._process
        if self.busy_with is None or process is None or not process.is_alive():
            return None
        self._cancelled = True
        process.kill()
        return process.pid

    def close(self) -> None:
        """Stop the worker for good (the server shuts down): no process is left behind."""
        self._closed = True
        process = self._process
        if process is not None and process.is_alive():
            process.kill()
        self._reap()
        self._alive.close()
        self._alive_writer.close()
        self._waiter.shutdown(wait=False)

    def _reap(self) -> None:
        if self._process is not None:
            self._process.join(5)
            if self._process.exitcode is not None:
                self._process.close()
        if self._conn is not None:
            self._conn.close()
        self._process, self._conn = None, None


@dataclass(frozen=True)
class _Analysis:
    """What is known about one version of a document."""

    version: int | None
    source: SourceFile
    program: Program | None  # tolerant: parsed with broken lines blanked


class ChoreoLanguageServer(LanguageServer):
    """The pygls server with choreo's per-document state and the debounced checker."""

    def __init__(
        self, debounce_s: float = DEBOUNCE_S, deep_check: DeepCheck = deep_diagnostics
    ) -> None:
        super().__init__(
            "choreo", __version__, text_document_sync_kind=types.TextDocumentSyncKind.Incremental
        )
        self.debounce_s = debounce_s
        # one checker thread: checks queue up instead of competing for the two cores
        self._checker = ThreadPoolExecutor(max_workers=1, thread_name_prefix="choreo-check")
        # build the parser while the client initialises, not when the first document opens
        self._checker.submit(parse, SourceFile("<warm-up>", "robots R1\n"))
        # the compile and verify stages, in a process of their own: the fast checks of later
        # edits (and of other documents) do not wait for them, and an edit stops them
        self._deep_worker = _DeepWorker(deep_check)
        try:
            self._deep_worker.start()  # it warms up while the client initialises
        except Exception:  # it is tried again when a deep check wants it; the server stays
            logger.exception("could not start the deep checker")
        # per open document, which text the server saw last: a stamp that every open and every
        # change takes anew (the client's versions repeat when a document is closed and opened
        # again); a check's result is for the text it read, and stale when the stamp moved on
        self._stamps = itertools.count()
        self._seen: dict[str, int] = {}
        self._deep_wanted: dict[str, int] = {}  # the stamp of the text to deep-check, per document
        self._deep_in_flight: set[str] = set()  # documents being deep-checked now
        self._timers: dict[str, asyncio.TimerHandle] = {}  # trailing checks, waiting
        self._last_check_at: dict[str, float] = {}  # loop time a check last started
        self._running: set[asyncio.Task[None]] = set()
        self._in_flight: set[str] = set()  # documents being checked now
        self._dirty: set[str] = set()  # changed while being checked
        self._open: set[str] = set()
        self._analyses: dict[str, _Analysis] = {}
        self._last_good: dict[str, Program] = {}

    @property
    def encoding(self) -> str:
        """The position encoding negotiated with the client (UTF-16 unless it chose another)."""
        return str(self.workspace.position_encoding or UTF16)

    def source_of(self, uri: str) -> tuple[SourceFile, int | None]:
        """The document's current text and version."""
        document = self.workspace.get_text_document(uri)
        name = uris.to_fs_path(uri) or uri
        return SourceFile(name, document.source), document.version

    def opened(self, uri: str) -> None:
        """A document was opened: check it at once."""
        self._open.add(uri)
        self.schedule_check(uri, 0.0)

    def schedule_check(self, uri: str, delay_s: float | None = None) -> None:
        """Check the document after `delay_s`; for a change (None), debounce.

        The debounce has a leading and a trailing edge: a change after a quiet spell (no check
        started within `debounce_s`, none waiting) is checked at once; a change during a burst
        of typing (re)starts a timer, so the burst ends with one check `debounce_s` after its
        last keystroke. A burst costs at most two checks, and a single edit none of the delay.
        A document is checked by one check at a time; a change during it is checked after it.
        """
        loop = asyncio.get_running_loop()
        self._seen[uri] = next(self._stamps)
        self._drop_deep_check(uri, "a newer text arrived")  # the text changes: it is stale
        waiting = self._timers.pop(uri, None)
        if waiting is not None:
            waiting.cancel()
        if delay_s is None:
            since_last_s = loop.time() - self._last_check_at.get(uri, -math.inf)
            busy = waiting is not None or since_last_s < self.debounce_s
            delay_s = self.debounce_s if busy else 0.0
        if delay_s <= 0:
            self._start_check(uri)
        else:
            self._timers[uri] = loop.call_later(delay_s, self._start_check, uri)

    def _start_check(self, uri: str) -> None:
        self._timers.pop(uri, None)
        if uri in self._in_flight:
            # one check per document at a time: checks of texts that are already stale must
            # not queue up behind each other while someone types; check again when it is done
            self._dirty.add(uri)
            return
        self._in_flight.add(uri)
        loop = asyncio.get_running_loop()
        self._last_check_at[uri] = loop.time()
        task = loop.create_task(self._check(uri))
        self._running.add(task)  # keep a reference until it is done
        task.add_done_callback(self._running.discard)

    def _check_done(self, uri: str) -> None:
        self._in_flight.discard(uri)
        if uri in self._dirty:
            self._dirty.discard(uri)
            if uri in self._open and uri not in self._timers:
                self._start_check(uri)

    async def _check(self, uri: str) -> None:
        try:
            stamp = self._seen.get(uri)
            if stamp is None:
                return  # closed before its check began
            document = self.workspace.get_text_document(uri)
            version, name = document.version, uris.to_fs_path(uri) or uri
            loop = asyncio.get_running_loop()
            result = await loop.run_in_executor(
                self._checker,
                _check_and_convert,
                name,
                document.source,
                uri,
                self.encoding,
                "check",
            )
            if not self._is_current(uri, stamp):
                return  # closed, or changed meanwhile (and that change has its own check)
            self._remember(uri, version, result.check)
            self._publish(uri, version, result.diagnostics)
            if not result.check.has_errors:
                self._start_deep_check(uri, stamp)
        except Exception as error:  # check_text catches choreo's own; this is the rest
            self._log_failure(uri, error)
        finally:
            self._check_done(uri)

    def _start_deep_check(self, uri: str, stamp: int) -> None:
        """Compile and verify this text (`stamp`) of the document, after its running deep check
        if any."""
        self._deep_wanted[uri] = stamp
        if uri in self._deep_in_flight:
            return  # one deep check per document at a time: `_deep_check_done` starts this one
        self._deep_in_flight.add(uri)
        task = asyncio.get_running_loop().create_task(self._deep_check(uri, stamp))
        self._running.add(task)
        task.add_done_callback(self._running.discard)

    async def _deep_check(self, uri: str, stamp: int) -> None:
        try:
            async with self._deep_worker.lock:  # one deep check at a time, of any document
                if not self._deep_is_wanted(uri, stamp):
                    return  # superseded while it waited
                document = self.workspace.get_text_document(uri)  # the text of `stamp`
                version, name = document.version, uris.to_fs_path(uri) or uri
                self._deep_worker.start()
                pid = self._deep_worker.pid
                self._log(f"deep check of {uri} version {version} started (worker pid {pid})")
                job = (name, document.source, uri, self.encoding)
                status, value = await self._deep_worker.run(job, uri)
            if status == "died":
                self._log_worker_death(uri, version, value)
                return
            if status == "error":
                raise RuntimeError(f"the deep checker failed:\n{value}")
            if status != "ok" or not self._deep_is_wanted(uri, stamp):
                return  # superseded by a newer edit, or closed
            diagnostics = _CONVERTER.structure(value, list[types.Diagnostic])
            self._publish(uri, version, diagnostics)
        except Exception as error:
            self._log_failure(uri, error)
        finally:
            self._deep_check_done(uri, stamp)

    def _deep_is_wanted(self, uri: str, stamp: int) -> bool:
        return self._deep_wanted.get(uri) == stamp and self._is_current(uri, stamp)

    def _drop_deep_check(self, uri: str, why: str) -> None:
        """The document's text changed or it was closed: its deep check is not wanted any more;
        if it is running, it is stopped at once (the worker process is killed and restarted)."""
        self._deep_wanted.pop(uri, None)
        if self._deep_worker.busy_with == uri:
            pid = self._deep_worker.cancel()
            if pid is not None:
                self._log(f"deep check of {uri} abandoned ({why}): worker pid {pid} stopped")

    def _deep_check_done(self, uri: str, stamp: int) -> None:
        self._deep_in_flight.discard(uri)
        if uri not in self._deep_wanted:
            return
        if self._deep_wanted[uri] == stamp:
            del self._deep_wanted[uri]  # done
        elif uri in self._open:
            self._start_deep_check(uri, self._deep_wanted[uri])  # wanted while this one ran

    def _is_current(self, uri: str, stamp: int) -> bool:
        """True while the document is open with the text that took `stamp`."""
        return uri in self._open and self._seen.get(uri) == stamp

    def _publish(self, uri: str, version: int | None, diagnostics: list[types.Diagnostic]) -> None:
        self.text_document_publish_diagnostics(
            types.PublishDiagnosticsParams(uri=uri, version=version, diagnostics=diagnostics)
        )

    def _log(self, message: str, kind: types.MessageType = types.MessageType.Log) -> None:
        """A line in the client's log (VS Code: the choreo output channel)."""
        self.window_log_message(types.LogMessageParams(type=kind, message=f"choreo: {message}"))

    def _log_worker_death(self, uri: str, version: int | None, exitcode: int | None) -> None:
        logger.error("the deep checker died (exit code %s) while checking %s", exitcode, uri)
        self._log(
            f"the deep checker died (exit code {exitcode}) while checking {uri} version "
            f"{version}; it was restarted (worker pid {self._deep_worker.pid}), and the "
            "diagnostics shown are those of the fast stages only",
            types.MessageType.Error,
        )

    def shutdown_deep_checks(self) -> None:
        """No deep check runs after the client asked the server to shut down."""
        self._deep_wanted.clear()
        self._deep_worker.close()

    def shutdown(self) -> None:
        """Stop the deep worker process too (pygls calls this when the server stops, after an
        `exit` notification or when the client closed the connection)."""
        self.shutdown_deep_checks()
        super().shutdown()  # type: ignore[no-untyped-call]

    def _log_failure(self, uri: str, error: Exception) -> None:
        """Log a failed check (check_text catches choreo's own errors; this is the rest)."""
        logger.exception("checking %s failed", uri)
        self.window_log_message(
            types.LogMessageParams(
                type=types.MessageType.Error,
                message=f"choreo: checking {uri} failed: {type(error).__name__}: {error}",
            )
        )

    def _remember(self, uri: str, version: int | None, result: CheckResult) -> None:
        if result.program is not None:
            self._last_good[uri] = result.program
            self._analyses[uri] = _Analysis(version, result.source, result.program)

    def analysis(self, uri: str) -> _Analysis:
        """The current text with its (tolerant) program, parsed now if not known yet."""
        source, version = self.source_of(uri)
        known = self._analyses.get(uri)
        if known is not None and known.version == version and known.source.text == source.text:
            return known
        analysis = _Analysis(version, source, tolerant_program(source))
        self._analyses[uri] = analysis
        if analysis.program is not None and analysis.program.robots.robots:
            self._last_good[uri] = analysis.program
        return analysis

    def names_program(self, uri: str, analysis: _Analysis) -> Program | None:
        """A program to take role and group names from: the current one, else the last good."""
        program = analysis.program
        if program is not None and program.robots.robots:
            return program
        return self._last_good.get(uri, program)

    def forget(self, uri: str) -> None:
        """Drop a closed document's state and any check still waiting for it."""
        self._open.discard(uri)
        self._seen.pop(uri, None)
        waiting = self._timers.pop(uri, None)
        if waiting is not None:
            waiting.cancel()
        self._last_check_at.pop(uri, None)
        self._dirty.discard(uri)
        self._drop_deep_check(uri, "the document was closed")
        self._analyses.pop(uri, None)
        self._last_good.pop(uri, None)


_R = TypeVar("_R")


def _guarded(default: Any) -> Callable[[Callable[..., _R]], Callable[..., _R]]:
    """Run the handler; if it raises, log the error to the client and answer `default`."""

    def decorate(handler: Callable[..., _R]) -> Callable[..., _R]:
        @functools.wraps(handler)
        def run(ls: ChoreoLanguageServer, params: Any) -> _R:
            try:
                return handler(ls, params)
            except Exception as error:
                logger.exception("%s failed", handler.__name__)
                ls.window_log_message(
                    types.LogMessageParams(
                        type=types.MessageType.Error,
                        message=f"choreo: {handler.__name__} failed: {type(error).__name__}: "
                        f"{error}",
                    )
                )
                return default  # type: ignore[no-any-return]

        return run

    return decorate


def create_server(
    debounce_s: float = DEBOUNCE_S, deep_check: DeepCheck = deep_diagnostics
) -> ChoreoLanguageServer:
    """A language server with every choreo feature registered; `deep_check` is what its deep
    worker process runs for each deep check (tests hold it at a gate; the worker's warm-up
    does not call it)."""
    server = ChoreoLanguageServer(debounce_s, deep_check)

    @server.feature(types.TEXT_DOCUMENT_DID_OPEN)
    @_guarded(None)
    def did_open(ls: ChoreoLanguageServer, params: types.DidOpenTextDocumentParams) -> None:
        ls.opened(params.text_document.uri)

    @server.feature(types.TEXT_DOCUMENT_DID_CHANGE)
    @_guarded(None)
    def did_change(ls: ChoreoLanguageServer, params: types.DidChangeTextDocumentParams) -> None:
        ls.schedule_check(params.text_document.uri)

    @server.feature(types.SHUTDOWN)
    @_guarded(None)
    def shutdown(ls: ChoreoLanguageServer, params: None) -> None:
        ls.shutdown_deep_checks()

    @server.feature(types.TEXT_DOCUMENT_DID_CLOSE)
    @_guarded(None)
    def did_close(ls: ChoreoLanguageServer, params: types.DidCloseTextDocumentParams) -> None:
        uri = params.text_document.uri
        ls.forget(uri)
        ls.text_document_publish_diagnostics(
            types.PublishDiagnosticsParams(uri=uri, diagnostics=[])
        )

    @server.feature(types.TEXT_DOCUMENT_HOVER)
    @_guarded(None)
    def hover(ls: ChoreoLanguageServer, params: types.HoverParams) -> types.Hover | None:
        uri = params.text_document.uri
        analysis = ls.analysis(uri)
        offset = source_offset(analysis.source, params.position, ls.encoding)
        text = hover_markdown(analysis.source, offset, ls.names_program(uri, analysis))
        if text is None:
            return None
        return types.Hover(contents=types.MarkupContent(kind=types.MarkupKind.Markdown, value=text))

    @server.feature(
        types.TEXT_DOCUMENT_COMPLETION,
        types.CompletionOptions(trigger_characters=[" ", ",", ";", ":"]),
    )
    @_guarded(None)
    def completion(
        ls: ChoreoLanguageServer, params: types.CompletionParams
    ) -> types.CompletionList | None:
        uri = params.text_document.uri
        analysis = ls.analysis(uri)
        source = analysis.source
        line = params.position.line
        lines = list(source.lines)
        if line >= len(lines):  # the empty line after the last line break
            lines += [""] * (line + 1 - len(lines))
            column = 0
        else:
            offset = source_offset(source, params.position, ls.encoding)
            column = offset - source.line_span(line + 1).start
        items = completion_items(lines, line, column, ls.names_program(uri, analysis))
        return types.CompletionList(is_incomplete=False, items=items)

    @server.feature(types.TEXT_DOCUMENT_DEFINITION)
    @_guarded(None)
    def definition(
        ls: ChoreoLanguageServer, params: types.DefinitionParams
    ) -> types.Location | None:
        uri = params.text_document.uri
        analysis = ls.analysis(uri)
        if analysis.program is None:
            return None
        offset = source_offset(analysis.source, params.position, ls.encoding)
        span = definition_span(analysis.source, offset, analysis.program)
        if span is None:
            return None
        return types.Location(uri=uri, range=lsp_range(analysis.source, span, ls.encoding))

    @server.feature(types.TEXT_DOCUMENT_DOCUMENT_SYMBOL)
    @_guarded([])
    def symbols(
        ls: ChoreoLanguageServer, params: types.DocumentSymbolParams
    ) -> list[types.DocumentSymbol]:
        analysis = ls.analysis(params.text_document.uri)
        if analysis.program is None:
            return []
        return document_symbols(analysis.source, analysis.program, ls.encoding)

    @server.feature(types.TEXT_DOCUMENT_FORMATTING)
    @_guarded(None)
    def formatting(
        ls: ChoreoLanguageServer, params: types.DocumentFormattingParams
    ) -> list[types.TextEdit] | None:
        source, _ = ls.source_of(params.text_document.uri)
        return formatting_edits(source, ls.encoding)

    return server


def serve_stdio() -> None:
    """Run the server on standard input and output until the client says exit."""
    logging.basicConfig(level=logging.WARNING, format="choreo lsp: %(levelname)s: %(message)s")
    # The fast checker thread holds the GIL for a whole check (the deep stages run in a process
    # of their own); with the default 5 ms switch interval the thread reading stdin waits for it
    # at every hand-over, so keystrokes arriving during a check were seen tens of milliseconds
    # late. 1 ms keeps the server responsive.
    sys.setswitchinterval(0.001)
    create_server().start_io()
