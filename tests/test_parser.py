"""The parser on well-formed scenarios: the thesis listings, our examples, spans and trivia."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from choreolang import ast
from choreolang.parser import parse
from choreolang.source import SourceFile
from tests.conftest import DATA, EXAMPLES, ROOT

THESIS = ROOT.parent / "shared" / "reference" / "formation-thesis.txt"
LISTINGS = ["6.3", "7.1", "7.2", "7.3", "7.4"]
ALL_EXAMPLES = sorted(EXAMPLES.glob("*.choreo"))
VALID_EXAMPLES = [p for p in ALL_EXAMPLES if "typo" not in p.stem]


def parse_text(text: str, name: str = "test.choreo") -> tuple[SourceFile, ast.Program | None, list]:
    source = SourceFile(name, text)
    result = parse(source)
    return source, result.program, list(result.diagnostics)


@pytest.mark.parametrize("path", VALID_EXAMPLES, ids=lambda p: p.stem)
def test_examples_parse_without_parse_diagnostics(path: Path) -> None:
    _, program, diagnostics = parse_text(path.read_text("utf-8"), str(path))
    assert [d for d in diagnostics if d.code.startswith("P")] == []
    assert program is not None
    assert program.body, "every example has instructions"


def test_listing_7_4_as_written_has_one_error_at_the_newv1_line() -> None:
    path = EXAMPLES / "thesis-7.4-typo.choreo"
    source, program, diagnostics = parse_text(path.read_text("utf-8"))
    assert program is None
    assert len(diagnostics) == 1
    (d,) = diagnostics
    position = source.position(d.span.start)
    assert (d.code, position.line, position.column) == ("P101", 13, 1)
    assert d.hint is not None and "`newVL`" in d.hint
    assert source.text[d.span.start : d.span.end] == "newV1"


def _thesis_listing(number: str) -> str:
    """The text of listing `number` as printed in the thesis (inside its ``` fence)."""
    text = THESIS.read_text("utf-8")
    heading = text.index(f"Listing {number}:", text.index("Chapter 6\n\n"))
    fence = text.index("```\n", heading) + 4
    return text[fence : text.index("```", fence)]


@pytest.mark.skipif(not THESIS.exists(), reason="no ../shared/reference/ beside this clone")
@pytest.mark.parametrize("number", LISTINGS)
def test_examples_are_the_thesis_listings_verbatim(number: str) -> None:
    stem = "thesis-7.4-typo" if number == "7.4" else f"thesis-{number}"
    assert (EXAMPLES / f"{stem}.choreo").read_text("utf-8") == _thesis_listing(number)


def test_corrected_listing_7_4_differs_only_in_the_typo() -> None:
    typo = (EXAMPLES / "thesis-7.4-typo.choreo").read_text("utf-8")
    fixed = (EXAMPLES / "thesis-7.4.choreo").read_text("utf-8")
    assert fixed == typo.replace("newV1", "newVL") and fixed != typo


def test_listings_6_1_and_6_2_give_the_same_body_per_group() -> None:
    header = "robots R1 R2\ngroups\ngroup1 R1\ngroup2 R2\nstart\n"
    bodies = []
    for name in ("thesis-6.1.fragment", "thesis-6.2.fragment"):
        _, program, diagnostics = parse_text(header + (DATA / name).read_text("utf-8"))
        assert diagnostics == [] and program is not None
        bodies.append(program.body)
    sequential, blocks = bodies
    assert sequential != blocks  # the order in the file differs ...
    assert ast.by_group(sequential) == ast.by_group(blocks)  # ... the group timelines do not
    assert [m.angle_deg.value for m in ast.by_group(blocks)["group1"]] == [45, -45, -45, 45]


def test_listing_6_3_tree() -> None:
    _, program, _ = parse_text((EXAMPLES / "thesis-6.3.choreo").read_text("utf-8"))
    assert program is not None
    assert program.roles == ("R1", "R2", "R3", "R4")
    assert program.groups is not None
    assert [(g.name.text, [m.text for m in g.members]) for g in program.groups.groups] == [
        ("group1", ["R1", "R3"]),
        ("group2", ["R2", "R4"]),
    ]
    kinds = [type(i).__name__ for i in program.body]
    assert kinds == ["Formation", "Move", "Move", "Formation", "Formation", "NewVL"] + [
        "Move"
    ] * 8 + ["Formation", "NewVL", "Circle"]
    square = program.body[0]
    assert isinstance(square, ast.Formation)
    assert square.shape == "square"
    assert [[n.text for n in row] for row in square.rows] == [["R1", "R2"], ["R3", "R4"]]
    assert [n.value for n in square.row_gaps] == [1.2]
    assert [[n.value for n in e] for e in square.spacings] == [[1.0], [1.0]]
    circle = program.body[-1]
    assert isinstance(circle, ast.Circle)
    assert (circle.radius_m.value, circle.angle_deg.value, circle.omega_rad_s.value) == (
        -3,
        270,
        0.1,
    )
    assert [c.text for c in program.comments] == [
        "# split the formation in half longitudinally",
        "# move the two columns apart and then back together",
        "# join the two subformations",
    ]


def _spans(node: object) -> list[tuple[str, ast.Span]]:
    """Every (field name, span) in a tree."""
    found = []
    if isinstance(node, tuple):
        for item in node:
            found.extend(_spans(item))
    elif hasattr(node, "__dataclass_fields__"):
        for name in node.__dataclass_fields__:  # type: ignore[attr-defined]
            value = getattr(node, name)
            if isinstance(value, ast.Span):
                found.append((f"{type(node).__name__}.{name}", value))
            else:
                found.extend(_spans(value))
    return found


@pytest.mark.parametrize("path", VALID_EXAMPLES, ids=lambda p: p.stem)
def test_spans_cover_exactly_their_source_text(path: Path) -> None:
    source, program, _ = parse_text(path.read_text("utf-8"))
    assert program is not None
    for name, span in _spans(program):
        text = source.text[span.start : span.end]
        assert text == text.strip() and text, f"{name} {span} covers {text!r}"
    for instruction in program.body:
        text = source.text[instruction.span.start : instruction.span.end]
        assert "\n" not in text and "#" not in text.replace('"#', "")
        assert source.text[instruction.keyword.start : instruction.keyword.end] == text.split()[0]
    for node in _walk_names(program):
        assert source.text[node.span.start : node.span.end] == node.text


def _walk_names(node: object) -> list[ast.Name]:
    if isinstance(node, ast.Name):
        return [node]
    if isinstance(node, tuple):
        return [n for item in node for n in _walk_names(item)]
    if hasattr(node, "__dataclass_fields__"):
        return [n for f in node.__dataclass_fields__ for n in _walk_names(getattr(node, f))]
    return []


def test_every_extension_parses() -> None:
    text = (
        "robots R1:husky R2:tradr R3\n"
        "grid R1,R2,R3 0 1.5,1.4   # trailing comment\n"
        "speed 0.4\n"
        "wait 2.5\n"
        "spin -90\n"
        'say "Hello, # not a comment" R2\n'
        "move 1. 0\n"
        "move .5 0\n"
    )
    _, program, diagnostics = parse_text(text)
    assert diagnostics == [] and program is not None
    assert [(d.role.text, d.model.text if d.model else None) for d in program.robots.robots] == [
        ("R1", "husky"),
        ("R2", "tradr"),
        ("R3", None),
    ]
    grid, speed, wait, spin, say, move1, move2 = program.body
    assert isinstance(grid, ast.Formation) and grid.shape == "grid"
    assert [[n.value for n in e] for e in grid.spacings] == [[1.5, 1.4]]
    assert isinstance(speed, ast.Speed) and speed.speed_m_s.value == 0.4
    assert isinstance(wait, ast.Wait) and wait.seconds.value == 2.5
    assert isinstance(spin, ast.Spin) and spin.angle_deg.value == -90
    assert isinstance(say, ast.Say) and say.text == "Hello, # not a comment"
    assert say.target is not None and say.target.text == "R2"
    assert isinstance(move1, ast.Move) and move1.distance_m.value == 1.0
    assert move1.distance_m.text == "1."
    assert isinstance(move2, ast.Move) and move2.distance_m.value == 0.5
    assert [c.text for c in program.comments] == ["# trailing comment"]


@pytest.mark.parametrize(
    "text",
    [
        "robots R1 R2\r\nrow R1,R2 0 1.2\r\nmove 2 0\r\n",  # CRLF
        "robots R1 R2\nrow R1,R2 0 1.2\nmove 2 0",  # no final newline
        "\n\n  robots R1 R2  \n\n\trow R1,R2 0 1.2\n   move 2 0   \n\n",  # blank lines, indentation
        "robots R1 R2\nrow R1 , R2 0 1.2\nmove 2 0\n",  # spaces around separators
    ],
)
def test_line_endings_and_whitespace(text: str) -> None:
    _, program, diagnostics = parse_text(text)
    assert diagnostics == [] and program is not None
    assert program.roles == ("R1", "R2")
    assert isinstance(program.body[1], ast.Move)


def test_equality_ignores_spans_and_number_spelling() -> None:
    _, a, _ = parse_text("robots R1 R2\nrow R1,R2 0 1.2\nmove 2 0\n")
    _, b, _ = parse_text("# header\nrobots   R1  R2\n\nrow R1,R2 0.0 1.20\nmove 2.0 -0\n")
    assert a == b
    _, c, _ = parse_text("robots R1 R2\nrow R1,R2 0 1.2\nmove 2 1\n")
    assert a != c


def test_keyword_prefixes_are_names() -> None:
    _, program, diagnostics = parse_text("robots rows mover starter\nrow rows,mover,starter 0 1\n")
    assert diagnostics == [] and program is not None
    assert program.roles == ("rows", "mover", "starter")


def test_negative_zero_and_signs() -> None:
    _, program, diagnostics = parse_text("robots R1\nrow R1 0 0\nmove +2 -0\n")
    assert diagnostics == [] and program is not None
    move = program.body[1]
    assert isinstance(move, ast.Move)
    assert move.distance_m.value == 2.0 and move.angle_deg.value == 0.0


def test_grammar_keywords_match_the_catalogue() -> None:
    from choreolang import language
    from choreolang.parser import grammar_text

    literals = set(re.findall(r'^[A-Z_]+: "([A-Za-z]+)"$', grammar_text(), re.MULTILINE))
    assert literals == set(language.BY_WORD)
