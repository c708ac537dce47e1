"""`choreo fmt`: the one canonical layout of a scenario. It never changes what a scenario means.

The layout, line by line (the language is line-based, so formatting is too):

* a statement is its words separated by single spaces, without indentation; arrangements,
  number lists and `ROLE:MODEL` have no spaces inside (`square R1,R2;R3,R4 1.2 1;1`);
* numbers keep their spelling, except the spellings `choreo lint` reports (L201, L202):
  `1.` becomes `1.0`, `.5` becomes `0.5`, `+2` becomes `2` and `-0` becomes `0`;
* comments start `# ` (a space after the `#`s, unless the comment is only `#`s); tabs in them
  become spaces. A trailing comment starts in column 37 — two spaces after the statement
  when the statement is longer than 34 characters — so the comments of a scenario line up;
* blank lines: as written, but never two in a row, none at the start or end of the file,
  none right after `groups` or right before `start`, and exactly one between the header
  (the `robots` line and the `groups` block) and the body;
* no trailing whitespace, `\\n` line ends, one final newline.

Formatting works from the parsed program (so the result parses to the same program) and the
source's line structure (so comments and blank lines stay where they were). Text that does
not parse is not formatted.
"""

from __future__ import annotations

from choreolang.ast import (
    Circle,
    Formation,
    GroupDef,
    Instruction,
    Move,
    Name,
    NewVL,
    Number,
    Program,
    RobotsLine,
    Say,
    Speed,
    Spin,
    Wait,
)
from choreolang.parser import parse
from choreolang.rules.numbers import canonical_number
from choreolang.source import SourceFile, Span

COMMENT_COLUMN = 36  # 0-based: trailing comments start in column 37
COMMENT_GAP = 2  # at least this many spaces between a statement and its trailing comment


def format_source(source: SourceFile) -> str | None:
    """The canonical layout of `source`; None when it does not parse."""
    program = parse(source).program
    if program is None:
        return None
    return format_program(source, program)


def format_text(text: str, name: str = "<text>") -> str | None:
    """`format_source` of a string."""
    return format_source(SourceFile(name, text))


def format_program(source: SourceFile, program: Program) -> str:
    """The canonical layout of `program`, which was parsed from `source`."""
    lines: dict[int, str] = {}  # line number -> the statement on it, formatted

    def put(span: Span, text: str) -> int:
        line = source.position(span.start).line
        lines[line] = text
        return line

    header_end = put(program.robots.span, robots_text(program.robots))
    groups_line = start_line = None
    if program.groups is not None:
        groups_line = put(program.groups.open, "groups")
        for group in program.groups.groups:
            put(group.span, group_text(group))
        if program.groups.close is not None:
            start_line = header_end = put(program.groups.close, "start")
    for instruction in program.body:
        put(instruction.span, instruction_text(instruction))
    comments = {source.position(c.span.start).line: comment_text(c.text) for c in program.comments}

    out: list[str] = []
    previous: int | None = None  # source line of the last line written
    blank_before = False
    for number in range(1, source.line_count + 1):
        statement, comment = lines.get(number), comments.get(number)
        if statement is None and comment is None:
            blank_before = True
            continue
        if previous is not None:
            if previous == header_end:
                blank_before = True  # one blank line between header and body
            elif previous == groups_line or number == start_line:
                blank_before = False  # the groups block reads as one
            if blank_before:
                out.append("")
        out.append(_with_comment(statement, comment))
        previous, blank_before = number, False
    return "\n".join(out) + "\n"


def _with_comment(statement: str | None, comment: str | None) -> str:
    if statement is None:
        return comment or ""
    if comment is None:
        return statement
    width = max(COMMENT_COLUMN, len(statement) + COMMENT_GAP)
    return statement.ljust(width) + comment


# ---------------------------------------------------------------------------- statements


def comment_text(text: str) -> str:
    """A comment in canonical style: `# text`, no tabs, no trailing whitespace."""
    text = text.replace("\t", " ").replace("\r", " ").rstrip()
    body = text.lstrip("#")
    hashes = text[: len(text) - len(body)]
    if body and not body[0].isspace():
        body = " " + body
    return hashes + body


def _number(n: Number) -> str:
    return canonical_number(n)


def _numbers(numbers: tuple[Number, ...]) -> str:
    return ",".join(_number(n) for n in numbers)


def _group(name: Name | None) -> str:
    return f" {name.text}" if name is not None else ""


def robots_text(robots: RobotsLine) -> str:
    """`robots R1 R2:husky`."""
    decls = [
        d.role.text + (f":{d.model.text}" if d.model is not None else "") for d in robots.robots
    ]
    return " ".join(["robots", *decls])


def group_text(group: GroupDef) -> str:
    """`left R1 R3`."""
    return " ".join([group.name.text, *(m.text for m in group.members)])


def instruction_text(instruction: Instruction) -> str:
    """One body statement in canonical layout."""
    if isinstance(instruction, Formation):
        arrangement = ";".join(",".join(n.text for n in row) for row in instruction.rows)
        spacings = ";".join(_numbers(entry) for entry in instruction.spacings)
        return f"{instruction.shape} {arrangement} {_numbers(instruction.row_gaps)} {spacings}"
    if isinstance(instruction, Move):
        x, theta = _number(instruction.distance_m), _number(instruction.angle_deg)
        return f"move {x} {theta}{_group(instruction.group)}"
    if isinstance(instruction, Circle):
        numbers = (instruction.radius_m, instruction.angle_deg, instruction.omega_rad_s)
        return "circle " + " ".join(_number(n) for n in numbers) + _group(instruction.group)
    if isinstance(instruction, NewVL):
        return "newVL"
    if isinstance(instruction, Wait):
        return f"wait {_number(instruction.seconds)}{_group(instruction.group)}"
    if isinstance(instruction, Spin):
        return f"spin {_number(instruction.angle_deg)}{_group(instruction.group)}"
    if isinstance(instruction, Say):
        return f'say "{instruction.text}"{_group(instruction.target)}'
    assert isinstance(instruction, Speed)
    return f"speed {_number(instruction.speed_m_s)}{_group(instruction.group)}"
