"""Parse scenario text into a `Program` and parse diagnostics.

The fast path parses the whole text with one LALR pass of grammar/choreo.lark, building AST
nodes directly (no parse tree). When that fails, every line is parsed on its own so that one
run reports every broken line, each with a message written for people (`_line_error`, the one
place where Lark's exceptions become diagnostics). The lines are then assembled into the
block structure (robots line, optional groups block, body) by `_assemble`.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import re
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any, TypeVar

from lark import Lark, Token, Transformer
from lark.exceptions import UnexpectedInput, UnexpectedToken

from choreolang import codes
from choreolang import language as lang
from choreolang.ast import (
    Circle,
    Comment,
    Formation,
    GroupDef,
    GroupsBlock,
    Instruction,
    Move,
    Name,
    NewVL,
    Number,
    Program,
    RobotDecl,
    RobotsLine,
    Say,
    Speed,
    Spin,
    Wait,
)
from choreolang.diagnostics import Diagnostic, Label, sort_key
from choreolang.source import SourceFile, Span

GRAMMAR_FILE = "choreo.lark"


@dataclass(frozen=True)
class ParseResult:
    """A parsed scenario: the program (None when the text has parse errors) and diagnostics."""

    program: Program | None
    diagnostics: tuple[Diagnostic, ...]


def grammar_text() -> str:
    """The text of grammar/choreo.lark (shipped inside the package as choreolang/grammar)."""
    # found, not imported through importlib.resources: that import costs every check a few ms
    spec = importlib.util.find_spec("choreolang.grammar")
    if spec is not None and spec.origin is not None:
        directory = Path(spec.origin).parent
    else:  # running from a source tree that is not installed
        directory = Path(__file__).resolve().parent.parent / "grammar"
    return (directory / GRAMMAR_FILE).read_text("utf-8")


def parse(source: SourceFile) -> ParseResult:
    """Parse a whole scenario; never raises for bad input."""
    text = source.text if source.text.endswith("\n") else source.text + "\n"
    try:
        lines: list[_Line] = _parser().parse(text, start="file")  # type: ignore[assignment]
        diagnostics: list[Diagnostic] = []
    except UnexpectedInput:
        lines, diagnostics = _parse_lines(source)
    # a broken line may have been the robots line: don't also say the robots line is missing
    first_broken = min((d.span.start for d in diagnostics), default=None)
    program, structural = _assemble(source, lines, first_broken)
    diagnostics.extend(structural)
    diagnostics.sort(key=sort_key)
    return ParseResult(None if diagnostics else program, tuple(diagnostics))


@lru_cache(maxsize=1)
def _parser() -> Lark:
    return Lark(
        grammar_text(),
        parser="lalr",
        lexer="contextual",
        start=["file", "line"],
        transformer=_ToAst(),
        maybe_placeholders=False,
        cache=True,
    )


def bare_parser() -> Lark:
    """The same grammar building a plain parse tree with positions (the benchmark's ceiling)."""
    return Lark(
        grammar_text(), parser="lalr", start=["file", "line"], propagate_positions=True, cache=True
    )


# ---------------------------------------------------------------------------- tokens to AST


# Markers for the lines that make up the header; they never reach the Program.
@dataclass(frozen=True)
class _GroupsOpen:
    span: Span


@dataclass(frozen=True)
class _GroupsClose:
    span: Span


_Statement = RobotsLine | GroupDef | _GroupsOpen | _GroupsClose | Instruction
_Line = tuple[_Statement | None, Comment | None]


def _tspan(token: Token) -> Span:
    return Span(token.start_pos or 0, token.end_pos or 0)


def _name(token: Token) -> Name:
    return Name(str(token), _tspan(token))


def _number(token: Token) -> Number:
    return Number(float(token), str(token), _tspan(token))


def _opt_name(children: list[Any], index: int) -> Name | None:
    return _name(children[index]) if len(children) > index else None


def _end(node: Any) -> int:
    """End offset of a token, a node or the last element of a tuple of them."""
    while isinstance(node, tuple):
        node = node[-1]
    if isinstance(node, Token):
        return node.end_pos or 0
    end: int = node.span.end
    return end


class _ToAst(Transformer[Token, Any]):
    """Builds AST nodes during the LALR parse; methods are named after grammar rules."""

    def file(self, lines: list[_Line]) -> list[_Line]:
        return lines

    def line(self, children: list[Any]) -> _Line:
        statement: _Statement | None = None
        comment: Comment | None = None
        for child in children:
            if isinstance(child, Token) and child.type == "COMMENT":
                comment = Comment(str(child), _tspan(child))
            else:
                statement = child
        return statement, comment

    def robots_line(self, c: list[Any]) -> RobotsLine:
        keyword = _tspan(c[0])
        return RobotsLine(tuple(c[1:]), keyword, Span(keyword.start, _end(c[-1])))

    def robot_decl(self, c: list[Token]) -> RobotDecl:
        role = _name(c[0])
        model = _opt_name(c, 1)
        return RobotDecl(role, model, role.span if model is None else role.span.cover(model.span))

    def groups_open(self, c: list[Token]) -> _GroupsOpen:
        return _GroupsOpen(_tspan(c[0]))

    def groups_close(self, c: list[Token]) -> _GroupsClose:
        return _GroupsClose(_tspan(c[0]))

    def group_def(self, c: list[Token]) -> GroupDef:
        name = _name(c[0])
        return GroupDef(name, tuple(_name(t) for t in c[1:]), Span(name.span.start, _end(c[-1])))

    def formation(self, c: list[Any]) -> Formation:
        keyword = _tspan(c[0])
        return Formation(str(c[0]), c[1], c[2], c[3], keyword, Span(keyword.start, _end(c[3])))

    def shape(self, c: list[Token]) -> Token:
        return c[0]

    def arrangement(self, rows: list[tuple[Name, ...]]) -> tuple[tuple[Name, ...], ...]:
        return tuple(rows)

    def arrangement_row(self, c: list[Token]) -> tuple[Name, ...]:
        return tuple(_name(t) for t in c)

    def spacings(self, c: list[tuple[Number, ...]]) -> tuple[tuple[Number, ...], ...]:
        return tuple(c)

    def number_list(self, c: list[Token]) -> tuple[Number, ...]:
        return tuple(_number(t) for t in c)

    def move(self, c: list[Token]) -> Move:
        kw = _tspan(c[0])
        return Move(_number(c[1]), _number(c[2]), _opt_name(c, 3), kw, Span(kw.start, _end(c[-1])))

    def circle(self, c: list[Token]) -> Circle:
        kw = _tspan(c[0])
        span = Span(kw.start, _end(c[-1]))
        return Circle(_number(c[1]), _number(c[2]), _number(c[3]), _opt_name(c, 4), kw, span)

    def new_vl(self, c: list[Token]) -> NewVL:
        kw = _tspan(c[0])
        return NewVL(kw, kw)

    def wait(self, c: list[Token]) -> Wait:
        kw = _tspan(c[0])
        return Wait(_number(c[1]), _opt_name(c, 2), kw, Span(kw.start, _end(c[-1])))

    def spin(self, c: list[Token]) -> Spin:
        kw = _tspan(c[0])
        return Spin(_number(c[1]), _opt_name(c, 2), kw, Span(kw.start, _end(c[-1])))

    def say(self, c: list[Token]) -> Say:
        kw = _tspan(c[0])
        text = _tspan(c[1])
        span = Span(kw.start, _end(c[-1]))
        return Say(str(c[1])[1:-1], _opt_name(c, 2), text, kw, span)

    def speed(self, c: list[Token]) -> Speed:
        kw = _tspan(c[0])
        return Speed(_number(c[1]), _opt_name(c, 2), kw, Span(kw.start, _end(c[-1])))


# ---------------------------------------------------------------------------- line by line


def _parse_lines(source: SourceFile) -> tuple[list[_Line], list[Diagnostic]]:
    """Parse each line on its own: every good line's statement, and one error per bad line."""
    lines: list[_Line] = []
    diagnostics: list[Diagnostic] = []
    parser = _parser()
    for number in range(1, source.line_count + 1):
        span = source.line_span(number)
        text = source.text[span.start : span.end]
        try:
            parsed: _Line = parser.parse(text + "\n", start="line")  # type: ignore[assignment]
        except UnexpectedInput as error:
            diagnostics.append(_line_error(error, text, span.start))
            continue
        lines.append(_shifted(parsed, span.start))
    return lines, diagnostics


_T = TypeVar("_T")


def _shifted(node: _T, delta: int) -> _T:
    """The node with every span in it moved `delta` characters on."""
    if delta == 0 or node is None:
        return node
    if isinstance(node, Span):
        return node.shifted(delta)  # type: ignore[return-value]
    if isinstance(node, tuple):
        return tuple(_shifted(item, delta) for item in node)  # type: ignore[return-value]
    if dataclasses.is_dataclass(node) and not isinstance(node, type):
        changes = {f.name: _shifted(getattr(node, f.name), delta) for f in dataclasses.fields(node)}
        return dataclasses.replace(node, **changes)
    return node


# A line's words: a string (possibly unterminated), a comment, or a run of other characters.
_WORDS = re.compile(r'"[^"\n]*"?|#.*|[^\s"#]+')
_NUMBERISH = re.compile(r"[+-]*(?:\d|\.\d|nan\b|inf)", re.IGNORECASE)
_NAME_START = re.compile(r"[A-Za-z_]")
_NAME_CHAR = re.compile(r"[A-Za-z0-9_-]")
_LINE_END = frozenset({"_NEWLINE", "COMMENT", "$END"})


@dataclass(frozen=True)
class _Word:
    text: str
    span: Span


def _words(text: str, offset: int) -> list[_Word]:
    words = []
    for m in _WORDS.finditer(text):
        if m.group().startswith("#"):
            break
        words.append(_Word(m.group(), Span(offset + m.start(), offset + m.end())))
    return words


def _line_error(error: UnexpectedInput, text: str, offset: int) -> Diagnostic:
    """The diagnostic for a line that does not parse (the only place that reads Lark errors)."""
    pos = offset + _error_pos(error)
    words = _words(text, offset)
    if not words:  # only whitespace and a bad character, e.g. a stray NUL
        return _bad_character(text, offset, pos)
    head, args = words[0], words[1:]
    keyword = lang.BY_WORD.get(head.text)
    if keyword is None:
        return _bad_head(head, error, text, offset, pos)
    index = next((i for i, w in enumerate(args) if w.span.start <= pos < w.span.end), None)
    at_end = isinstance(error, UnexpectedToken) and error.token.type in _LINE_END
    if at_end or (index is None and pos >= (args[-1].span.end if args else head.span.end)):
        if args and args[-1].text[-1] in ",;:":  # `1;1;`, `R3:`: the last word is unfinished
            last = args[-1]
            if keyword.kind is lang.KeywordKind.SHAPE:
                where = "the arrangement" if len(args) == 1 else keyword.params[len(args) - 1].name
                return _separator_error(last, where, "an item")
            return _name_error(last, "role")
        return _missing(keyword, head, args)
    if index is None:  # between words: a character Lark saw in the gap
        return _bad_character(text, offset, pos)
    if keyword.word == "robots":  # any number of roles
        return _name_error(_bad_part(args[index], pos), "role")
    if index >= len(keyword.params):
        return _extra(keyword, args, index)
    return _bad_argument(keyword, args, index, error, pos)


def _error_pos(error: UnexpectedInput) -> int:
    if isinstance(error, UnexpectedToken):
        token = error.token
        return token.start_pos if token.start_pos is not None else 0
    return error.pos_in_stream or 0


def _signature(keyword: lang.Keyword) -> str:
    return f"`{keyword.signature}`"


def unknown_word_diagnostic(word: str, span: Span, *, at_start: bool) -> Diagnostic:
    """P101 for a word that stands where a keyword belongs; hints at the closest keyword."""
    guess = lang.closest_keyword(word)
    if at_start and guess is None:
        guess = lang.closest_keyword(word, frozenset({"robots"}))
    hint = None
    if guess is not None:
        signature = lang.BY_WORD[guess].signature
        hint = f"did you mean `{guess}`?" + (f" (`{signature}`)" if signature != guess else "")
    return codes.UNKNOWN_WORD.at(
        span,
        f"unknown instruction `{word}`",
        label="not a keyword",
        hint=hint or "a body line starts with a shape or an instruction; see `choreo demo`",
    )


def _bad_head(head: _Word, error: UnexpectedInput, text: str, offset: int, pos: int) -> Diagnostic:
    """The first word of the line is no keyword: a misspelling, or a broken group line."""
    if lang.closest_keyword(head.text) is not None or not _NAME_START.match(head.text):
        if _NUMBERISH.match(head.text):
            return codes.SYNTAX_ERROR.at(
                head.span,
                f"a line cannot start with the number `{head.text}`",
                label="expected a keyword",
                hint="lines start with a shape or an instruction, e.g. `move X THETA`",
            )
        if not _NAME_START.match(head.text):
            return _bad_character(text, offset, head.span.start)
        return unknown_word_diagnostic(head.text, head.span, at_start=False)
    # `NAME ROLE...` is a group definition; something in it is not a name
    return _name_error(_word_at(_words(text, offset), pos) or head, "name")


def _word_at(words: list[_Word], pos: int) -> _Word | None:
    return next((w for w in words if w.span.start <= pos < w.span.end), None)


def _missing(keyword: lang.Keyword, head: _Word, args: list[_Word]) -> Diagnostic:
    end = (args[-1] if args else head).span.end
    where = Span(end, end)
    required = keyword.required
    if keyword.word == "robots":
        return codes.MISSING_ARGUMENT.at(
            where,
            "`robots` needs at least one role",
            label="expected a role here",
            hint="list the robots' roles: `robots R1 R2`",
        )
    missing = required[len(args)] if len(args) < len(required) else required[-1]
    return codes.MISSING_ARGUMENT.at(
        where,
        f"`{keyword.word}` is missing {missing.name}",
        label=f"expected {missing.name} here",
        hint=f"{missing.name} is {missing.meaning}; write {_signature(keyword)}",
    )


def _extra(keyword: lang.Keyword, args: list[_Word], index: int) -> Diagnostic:
    extra = args[index:]
    span = extra[0].span.cover(extra[-1].span)
    shown = " ".join(w.text for w in extra)
    count = len(keyword.params)
    noun = "argument" if count == 1 else "arguments"
    takes = "takes no arguments" if count == 0 else f"takes at most {count} {noun}"
    return codes.EXTRA_ARGUMENT.at(
        span,
        f"`{keyword.word}` {takes}: {_signature(keyword)}",
        label="unexpected",
        hint=f"remove `{shown}`",
    )


def _bad_argument(
    keyword: lang.Keyword, args: list[_Word], index: int, error: UnexpectedInput, pos: int
) -> Diagnostic:
    word = args[index]
    param = keyword.params[index]
    if keyword.kind is lang.KeywordKind.SHAPE:
        return _formation_error(keyword, args, index, pos)
    wants_number = param.name not in {"GROUP", "GROUP|ROLE", '"TEXT"'}
    if param.name == '"TEXT"':
        if word.text.startswith('"'):
            return _unterminated(word)
        return codes.WRONG_ARGUMENT.at(
            word.span,
            f"the text to say must stand in double quotes, found `{word.text}`",
            label="expected a string",
            hint=f'write `say "{word.text}"`',
        )
    if wants_number:
        return _number_error(keyword, param, word)
    if param.optional and _NUMBERISH.match(word.text):
        numbers = sum(1 for p in keyword.required)
        return codes.EXTRA_ARGUMENT.at(
            word.span,
            f"`{keyword.word}` takes {numbers} number{'s' if numbers != 1 else ''} "
            f"and an optional {param.name}: {_signature(keyword)}",
            label="one number too many",
            hint=f"remove `{word.text}`",
        )
    noun = "group" if param.name == "GROUP" else "group or role"
    return _name_error(word, noun)


def _number_error(keyword: lang.Keyword, param: lang.Param, word: _Word) -> Diagnostic:
    text = word.text
    if _NUMBERISH.match(text) or re.fullmatch(r"[+-]?\d[\w.,+-]*", text):
        return _malformed_number(word)
    return codes.WRONG_ARGUMENT.at(
        word.span,
        f"{param.name} of `{keyword.word}` must be a number, found `{text}`",
        label="expected a number",
        hint=f"{param.name} is {param.meaning}; write {_signature(keyword)}",
    )


def _malformed_number(word: _Word) -> Diagnostic:
    text = word.text
    lowered = text.lower().lstrip("+-")
    if lowered.startswith(("nan", "inf")):
        reason, hint = (
            "only finite decimal numbers are allowed",
            "write a decimal number such as `2.5`",
        )
    elif re.fullmatch(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)[eE][+-]?[0-9]+", text):
        reason = "numbers have no exponent"
        hint = "write the number out in decimal"
        try:
            value = float(text)
            if abs(value) < 1e9:
                hint = f"write `{value:.10g}`" if "e" not in f"{value:.10g}" else hint
        except ValueError:
            pass
    elif re.fullmatch(r"[+-]?\d+,\d+", text):
        reason, hint = "the decimal separator is a point", f"write `{text.replace(',', '.')}`"
    elif re.fullmatch(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)[A-Za-z]+", text):
        reason, hint = "numbers carry no unit", "write the bare number (metres, degrees, seconds)"
    elif re.fullmatch(r"[+-]?\d{10,}(\.\d*)?|[+-]?\d*\.\d{17,}", text):
        reason = "it has too many digits"
        hint = "at most 9 digits before the decimal point and 16 after it"
    else:
        reason, hint = "it is not a plain decimal", "write e.g. `2`, `-1.5` or `0.25`"
    return codes.MALFORMED_NUMBER.at(
        word.span, f"malformed number `{text}`: {reason}", label="not a number", hint=hint
    )


def _name_error(word: _Word, noun: str) -> Diagnostic:
    text = word.text
    if text.startswith('"'):
        if not text.endswith('"') or len(text) == 1:
            return _unterminated(word)
        return codes.WRONG_ARGUMENT.at(
            word.span,
            f"expected a {noun} name, found the string {text}",
            label=f"expected a {noun} name",
            hint="names are written without quotes",
        )
    if not re.match(r"[A-Za-z0-9_]", text):
        return _bad_character(text, word.span.start, word.span.start)
    if not _NAME_START.match(text):
        return codes.BAD_NAME.at(
            word.span,
            f"{noun} `{text}` must start with a letter or `_`",
            label=f"not a {noun} name",
            hint=f"rename it, e.g. `R{text}`" if text[:1].isdigit() else None,
        )
    if text.endswith(":"):
        return codes.BAD_NAME.at(
            word.span,
            f"`{text}` names no model after `:`",
            label="expected a model name",
            hint=f"write `{text}husky` (or tradr, sim2d), or leave out the `:`",
        )
    bad = next((ch for ch in text if not _NAME_CHAR.match(ch) and ch not in ",;:"), None)
    if bad is None:
        return codes.SYNTAX_ERROR.at(
            word.span, f"unexpected `{text}`", label="unexpected", hint=None
        )
    return codes.BAD_NAME.at(
        word.span,
        f"{noun} `{text}` contains `{bad}`",
        label=f"`{bad}` is not allowed in a name",
        hint="names may contain letters, digits, `_` and `-`; spaces, `,`, `;` and `:` separate",
    )


def _unterminated(word: _Word) -> Diagnostic:
    return codes.UNTERMINATED_STRING.at(
        Span(word.span.start, word.span.start + 1),
        "unterminated string",
        label='this string has no closing `"`',
        hint='close it on the same line: `say "Hello"`',
    )


def _bad_character(text: str, offset: int, pos: int) -> Diagnostic:
    ch = text[pos - offset] if 0 <= pos - offset < len(text) else ""
    if ch == '"':
        return _unterminated(_Word(ch, Span(pos, pos + 1)))
    shown = repr(ch) if not ch.isprintable() or ch == "" else f"`{ch}`"
    return codes.UNEXPECTED_CHARACTER.at(
        Span(pos, pos + 1),
        f"unexpected character {shown}",
        label="not part of the language",
        hint="remove it",
    )


def _formation_error(keyword: lang.Keyword, args: list[_Word], index: int, pos: int) -> Diagnostic:
    """Errors inside `SHAPE ARRANGEMENT ROW_GAPS SPACINGS`."""
    word = args[index]
    param = keyword.params[index]
    rel = pos - word.span.start
    ch = word.text[rel] if 0 <= rel < len(word.text) else ""
    shape = keyword.word
    if index > 0 and re.search(r"[,;]$", args[index - 1].text):
        where = "the arrangement" if index == 1 else keyword.params[index - 1].name
        return _separator_error(args[index - 1], where, "an item")
    if index == 0:  # the arrangement: names separated by , and ;
        if ch in ",;" or _doubled_separator(word.text):
            return _separator_error(word, "the arrangement", "a role")
        if _NUMBERISH.match(word.text):
            return codes.WRONG_ARGUMENT.at(
                word.span,
                f"`{shape}` needs the arrangement of roles first, found `{word.text}`",
                label="expected roles",
                hint=f"write {_signature(keyword)}, e.g. `{shape} R1,R2 0 1.2`",
            )
        bad = _bad_part(word, pos)
        return _name_error(bad, "role")
    # row gaps and spacings: numbers separated by , (and ; between spacing rows)
    if ch == ";" and index == 1:
        return codes.SEPARATOR_MIXUP.at(
            Span(pos, pos + 1),
            "row gaps are separated by `,`, not `;`",
            label="`;` in ROW_GAPS",
            hint="`;` separates rows in the arrangement and in SPACINGS; ROW_GAPS is one value "
            "or one value per gap, e.g. `1.2,1.0`",
        )
    if ch in ",;" or _doubled_separator(word.text):
        return _separator_error(word, param.name, "a number")
    if _NAME_START.match(word.text) and not _NUMBERISH.match(word.text):
        return codes.WRONG_ARGUMENT.at(
            word.span,
            f"{param.name} of `{shape}` must be numbers, found `{word.text}`",
            label="expected numbers",
            hint=f"{param.name} is {param.meaning}",
        )
    return _malformed_number(_bad_part(word, pos))


def _doubled_separator(text: str) -> bool:
    return bool(re.search(r"[,;]{2}|^[,;]|[,;]$", text))


def _bad_part(word: _Word, pos: int) -> _Word:
    """The part of a `,`/`;`-separated word that contains `pos`."""
    start = word.span.start
    for m in re.finditer(r"[^,;]+", word.text):
        if start + m.start() <= pos < start + m.end():
            return _Word(m.group(), Span(start + m.start(), start + m.end()))
    return word


def _separator_error(word: _Word, where: str, item: str) -> Diagnostic:
    m = re.search(r"[,;]{2}|^[,;]|[,;]$", word.text)
    if m is None:
        return codes.SEPARATOR_MIXUP.at(
            word.span, f"misplaced separator in {where}", label="here", hint=None
        )
    span = Span(word.span.start + m.start(), word.span.start + m.end())
    kind = "doubled" if len(m.group()) == 2 else "dangling"
    return codes.SEPARATOR_MIXUP.at(
        span,
        f"{kind} `{m.group()}` in {where}",
        label=f"expected {item} {'between' if kind == 'doubled' else 'next to'} these",
        hint="`;` separates rows, `,` separates the items of one row; none may be empty",
    )


# ---------------------------------------------------------------------------- block structure


def _assemble(
    source: SourceFile, lines: list[_Line], first_broken: int | None
) -> tuple[Program, list[Diagnostic]]:
    """Assemble lines into robots line, groups block and body, reporting misplaced lines.

    `first_broken` is the offset of the first line that did not parse, if any.
    """
    diagnostics: list[Diagnostic] = []
    comments = tuple(c for _, c in lines if c is not None)
    statements = [s for s, _ in lines if s is not None]
    robots: RobotsLine | None = None
    groups_open: _GroupsOpen | None = None
    groups: list[GroupDef] = []
    block: GroupsBlock | None = None
    body: list[Instruction] = []
    in_groups = False
    robots_seen = False

    for statement in statements:
        if isinstance(statement, RobotsLine):
            if not robots_seen and not body and block is None and groups_open is None:
                robots, robots_seen = statement, True
            else:
                diagnostics.append(_duplicate_robots(statement, robots if robots_seen else None))
            continue
        if robots is None and not diagnostics:
            robots = RobotsLine((), Span(0, 0), Span(0, 0))  # report it once
            if first_broken is None or first_broken > statement.span.start:
                diagnostics.append(_missing_robots(statement))
                if diagnostics[-1].code == codes.UNKNOWN_WORD.code:
                    continue  # `robot R1 R2`: a misspelled robots line, said once
        if isinstance(statement, _GroupsOpen):
            if groups_open is None and not body:
                groups_open, in_groups = statement, True
            else:
                diagnostics.append(
                    codes.MISPLACED_BLOCK.at(
                        statement.span,
                        "a second `groups` block"
                        if groups_open
                        else "`groups` after the first instruction",
                        label="misplaced",
                        hint="define every group in one block right after the `robots` line",
                    )
                )
        elif isinstance(statement, _GroupsClose):
            if in_groups and groups_open is not None:
                block = GroupsBlock(tuple(groups), groups_open.span, statement.span)
                in_groups = False
            else:
                diagnostics.append(
                    codes.MISPLACED_BLOCK.at(
                        statement.span,
                        "`start` without a `groups` block",
                        label="nothing to close",
                        hint="`start` closes a `groups` block; remove it",
                    )
                )
        elif isinstance(statement, GroupDef):
            if in_groups:
                groups.append(statement)
            else:
                diagnostics.append(_stray_group_line(statement))
        else:
            if in_groups and groups_open is not None:
                diagnostics.append(_unclosed(groups_open, statement.span))
                block = GroupsBlock(tuple(groups), groups_open.span, None)
                in_groups = False
            body.append(statement)

    if in_groups and groups_open is not None:
        diagnostics.append(_unclosed(groups_open, None))
        block = GroupsBlock(tuple(groups), groups_open.span, None)
    if robots is None:
        if first_broken is None:
            diagnostics.append(_empty(source))
        robots = RobotsLine((), Span(0, 0), Span(0, 0))
    diagnostics.extend(_reserved_names(robots, block))
    return Program(robots, block, tuple(body), comments), diagnostics


def _reserved_names(robots: RobotsLine, block: GroupsBlock | None) -> list[Diagnostic]:
    """Keywords are reserved: a robot, group or model named `move` is refused where declared."""
    declared = [(d.role, "robot") for d in robots.robots]
    declared += [(d.model, "model") for d in robots.robots if d.model is not None]
    if block is not None:
        declared += [(g.name, "group") for g in block.groups]
    return [
        codes.RESERVED_NAME.at(
            name.span,
            f"`{name.text}` is a keyword and cannot name a {what}",
            label="reserved",
            hint=f"choose another name, e.g. `{name.text}1`" if what != "model" else None,
        )
        for name, what in declared
        if name.text in lang.BY_WORD
    ]


def _empty(source: SourceFile) -> Diagnostic:
    return codes.EMPTY_SCENARIO.at(
        Span(0, 0),
        "empty scenario" if source.text.strip() == "" else "the scenario has only comments",
        label="expected `robots ROLE...`",
        hint="a scenario starts with `robots R1 R2`; `choreo demo` prints a commented example",
    )


def _missing_robots(statement: _Statement) -> Diagnostic:
    if isinstance(statement, GroupDef):
        guess = lang.closest_keyword(statement.name.text, frozenset({"robots"}))
        if guess is not None:
            return unknown_word_diagnostic(statement.name.text, statement.name.span, at_start=True)
    return codes.MISSING_ROBOTS.at(
        statement.span,
        "a scenario must begin with a `robots` line",
        label="first statement",
        hint="add `robots ROLE...` naming every robot as the first line",
    )


def _duplicate_robots(statement: RobotsLine, first: RobotsLine | None) -> Diagnostic:
    labels = [Label(first.span, "the first `robots` line")] if first is not None else []
    return codes.DUPLICATE_ROBOTS.at(
        statement.keyword,
        "a second `robots` line" if first else "the `robots` line must come first",
        label="misplaced",
        hint="list every robot on one `robots` line, the first statement of the scenario",
        labels=labels,
    )


def _stray_group_line(statement: GroupDef) -> Diagnostic:
    word = statement.name.text
    if lang.closest_keyword(word) is not None or not statement.members:
        return unknown_word_diagnostic(word, statement.name.span, at_start=False)
    return codes.GROUP_OUTSIDE_BLOCK.at(
        statement.name.span,
        f"`{word}` is not an instruction",
        label="not a keyword",
        hint="a group definition belongs between `groups` and `start`",
    )


def _unclosed(groups_open: _GroupsOpen, first_instruction: Span | None) -> Diagnostic:
    labels = []
    if first_instruction is not None:
        labels.append(Label(first_instruction, "the first instruction; `start` belongs before it"))
    return codes.UNCLOSED_GROUPS.at(
        groups_open.span,
        "the `groups` block is not closed by `start`",
        label="opened here",
        hint="add a line `start` after the last group definition",
        labels=labels,
    )
