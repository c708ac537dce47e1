"""Layout style (L101–L104): tabs, trailing whitespace, comment style, spaces inside lists.

`choreo fmt` fixes all of them. Text inside `say` strings is the choreographer's and is never
reported.
"""

from __future__ import annotations

import re
from collections.abc import Iterator

from choreolang import codes
from choreolang.ast import Formation, Number, Say
from choreolang.diagnostics import Diagnostic
from choreolang.rules.base import Stage, rule
from choreolang.rules.context import Context, cover
from choreolang.source import Span

_TRAILING = re.compile(r"[ \t\f\r]+$")
_TABS = re.compile(r"\t+")
_SPACE = re.compile(r"\s")


def _strings(context: Context) -> list[Span]:
    return [i.text_span for i in context.program.body if isinstance(i, Say)]


def _trailing_whitespace(context: Context) -> Iterator[Span]:
    source = context.source
    for line in range(1, source.line_count + 1):
        span = source.line_span(line)
        m = _TRAILING.search(source.text, span.start, span.end)
        if m is not None:
            yield Span(m.start(), m.end())


@rule(Stage.STYLE, codes.TRAILING_WHITESPACE)
def trailing_whitespace(context: Context) -> Iterator[Diagnostic]:
    """No whitespace at the end of a line."""
    for span in _trailing_whitespace(context):
        yield codes.TRAILING_WHITESPACE.at(
            span, "trailing whitespace", label="here", hint="remove it (`choreo fmt` does)"
        )


@rule(Stage.STYLE, codes.TAB)
def tabs(context: Context) -> Iterator[Diagnostic]:
    """No tabs outside strings (trailing ones are trailing whitespace)."""
    excluded = _strings(context) + list(_trailing_whitespace(context))
    for m in _TABS.finditer(context.source.text):
        if any(s.start <= m.start() < s.end for s in excluded):
            continue
        yield codes.TAB.at(
            Span(m.start(), m.end()),
            "a tab character",
            label="tab",
            hint="separate words with a single space (`choreo fmt` does)",
        )


@rule(Stage.STYLE, codes.COMMENT_SPACE)
def comment_space(context: Context) -> Iterator[Diagnostic]:
    """A comment's text starts after `# `."""
    for comment in context.program.comments:
        text = comment.text.rstrip()
        body = text.lstrip("#")
        if body and not body[0].isspace():
            hashes = text[: len(text) - len(body)]
            yield codes.COMMENT_SPACE.at(
                comment.span,
                "a comment without a space after `#`",
                label="write `# ` before the text",
                hint=f"write `{hashes} {body[:20]}{'…' if len(body) > 20 else ''}` "
                "(`choreo fmt` does)",
            )


def _lists(context: Context) -> Iterator[tuple[str, list[Span], str]]:
    """(what, the spans of its items, canonical text) for every list-like part of a line."""
    for decl in context.program.robots.robots:
        if decl.model is not None:
            yield (
                "`ROLE:MODEL`",
                [decl.role.span, decl.model.span],
                (f"{decl.role.text}:{decl.model.text}"),
            )
    for f in (i for i in context.program.body if isinstance(i, Formation)):
        names = [n for row in f.rows for n in row]
        yield (
            "the arrangement",
            [n.span for n in names],
            ";".join(",".join(n.text for n in row) for row in f.rows),
        )
        yield "ROW_GAPS", [n.span for n in f.row_gaps], _numbers(f.row_gaps)
        spacings = [n for entry in f.spacings for n in entry]
        yield "SPACINGS", [n.span for n in spacings], ";".join(_numbers(e) for e in f.spacings)


def _numbers(numbers: tuple[Number, ...]) -> str:
    return ",".join(n.text for n in numbers)


@rule(Stage.STYLE, codes.SPACE_IN_LIST)
def spaces_in_lists(context: Context) -> Iterator[Diagnostic]:
    """Arrangements, number lists and `ROLE:MODEL` have no spaces inside."""
    text = context.source.text
    for what, spans, canonical in _lists(context):
        whole = cover(spans)
        if _SPACE.search(text, whole.start, whole.end) is None:
            continue
        yield codes.SPACE_IN_LIST.at(
            whole,
            f"spaces inside {what}",
            label="one word without spaces",
            hint=f"write `{canonical}` (`choreo fmt` does)",
        )
