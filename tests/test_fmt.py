"""`choreo fmt`: one canonical layout, idempotent, never changing what a scenario means.

Properties over every example, the demo and every case file, and over generated scenarios:
`fmt(fmt(x)) == fmt(x)`; `fmt(x)` parses to the same program as `x` (spans aside) with the
same comments; `fmt(x)` has nothing left for the layout and number rules of `lint`; and
however `x`'s whitespace, number signs and comment spacing are varied, `fmt` gives the same.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from choreolang.ast import Program
from choreolang.demo import demo_text
from choreolang.fmt import COMMENT_COLUMN, comment_text, format_text
from choreolang.lint import Selection, lint_source
from choreolang.parser import parse
from choreolang.source import SourceFile
from tests.conftest import EXAMPLES
from tests.conftest import run_cli as run

TESTS = Path(__file__).resolve().parent
FILES = sorted(
    [*EXAMPLES.glob("*.choreo"), *(TESTS / "cases").rglob("*.choreo"), *TESTS.glob("lint_cases/*")]
)
TEXTS = {p.name: p.read_text("utf-8") for p in FILES} | {"demo": demo_text()}
PARSING = {name: text for name, text in TEXTS.items() if parse(SourceFile(name, text)).program}
SETTINGS = settings(
    max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow], database=None
)
LAYOUT_AND_NUMBERS = Selection(select=("L1", "L2"))


def program(text: str) -> Program:
    parsed = parse(SourceFile("t", text)).program
    assert parsed is not None, parse(SourceFile("t", text)).diagnostics
    return parsed


def fmt(text: str) -> str:
    formatted = format_text(text)
    assert formatted is not None
    return formatted


def assert_formatting_properties(text: str) -> str:
    formatted = fmt(text)
    assert fmt(formatted) == formatted, "not idempotent"
    before, after = program(text), program(formatted)
    assert after == before, "the program changed"
    assert [c.text for c in after.comments] == [comment_text(c.text) for c in before.comments]
    style = lint_source(SourceFile("f", formatted), selection=LAYOUT_AND_NUMBERS).diagnostics
    assert [d for d in style if d.code.startswith("L")] == []
    assert formatted.endswith("\n") and not formatted.endswith("\n\n")
    outside_strings = re.sub(r'"[^"\n]*"', '""', formatted)  # tabs in `say` text are text
    assert "\r" not in formatted and "\t" not in outside_strings
    return formatted


@pytest.mark.parametrize("name", sorted(PARSING), ids=str)
def test_properties_on_every_example_and_case(name: str) -> None:
    assert_formatting_properties(PARSING[name])


def test_most_texts_parse_so_the_properties_say_something() -> None:
    assert len(PARSING) >= 30 and "demo" in PARSING and "showcase.choreo" in PARSING


@pytest.mark.parametrize("name", ["showcase.choreo", "six-split-merge.choreo", "demo"])
def test_our_own_scenarios_are_already_formatted(name: str) -> None:
    assert fmt(TEXTS[name]) == TEXTS[name]


def test_text_that_does_not_parse_is_not_formatted() -> None:
    assert format_text("robots R1\nmove 2\n") is None
    assert format_text("") is None


# ---------------------------------------------------------------------------- the layout


def test_words_single_spaced_and_lists_without_spaces() -> None:
    messy = "  robots   R1 :husky\tR2\n\trow R1 , R2  0\t1.2 ;  1.5\nmove  2   0   \n"
    assert fmt(messy) == "robots R1:husky R2\n\nrow R1,R2 0 1.2;1.5\nmove 2 0\n"


def test_numbers_lose_only_the_spellings_lint_reports() -> None:
    text = "robots R1\nrow R1 0 0\nmove +2. -0\nwait .5\ncircle -.5 +90 2.50\nspin -0.\n"
    assert fmt(text).splitlines()[3:] == [
        "move 2.0 0",
        "wait 0.5",
        "circle -0.5 90 2.50",
        "spin 0.0",
    ]


def test_comments_get_a_space_and_trailing_ones_line_up() -> None:
    text = '#top\nrobots R1 #the cast\n##  banner\n#\nrow R1 0 0#\tfront\nsay "gate #3"#x\n'
    lines = fmt(text).splitlines()
    assert lines[0] == "# top"
    assert lines[1] == "robots R1".ljust(COMMENT_COLUMN) + "# the cast"
    assert lines[2:5] == ["", "##  banner", "#"]  # the blank line ends the header
    assert lines[5] == "row R1 0 0".ljust(COMMENT_COLUMN) + "# front"
    assert lines[6] == 'say "gate #3"'.ljust(COMMENT_COLUMN) + "# x"


def test_a_long_statement_keeps_two_spaces_before_its_comment() -> None:
    roles = " ".join(f"Robot{i}" for i in range(8))
    line = fmt(f"robots {roles} # all of them\n").splitlines()[0]
    assert line == f"robots {roles}  # all of them"


def test_blank_lines() -> None:
    text = (
        "\n\n# a show\nrobots R1 R2\ngroups\n\ng1 R1\n\n\ng2 R2\n\nstart\nrow R1,R2 0 1.2\n"
        "\n\n\nmove 1 0\n\n"
    )
    assert fmt(text) == (
        "# a show\nrobots R1 R2\ngroups\ng1 R1\n\ng2 R2\nstart\n\nrow R1,R2 0 1.2\n\nmove 1 0\n"
    )


def test_one_blank_line_between_header_and_body_even_before_a_comment() -> None:
    assert fmt("robots R1\n# go\nrow R1 0 0\n") == "robots R1\n\n# go\nrow R1 0 0\n"
    assert fmt("robots R1\n") == "robots R1\n"


def test_line_ends_and_a_byte_order_mark() -> None:
    assert fmt("robots R1\r\nrow R1 0 0   # x\r\nmove\r1 0") == (
        "robots R1\n\n" + "row R1 0 0".ljust(COMMENT_COLUMN) + "# x\nmove 1 0\n"
    )


# ---------------------------------------------------------------------------- generated

_SEP = st.sampled_from([" ", "  ", "\t", " \t ", "   "])
_NUMBER = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)")


def _spellings(item: str) -> list[str]:
    """Spellings of a canonical number that fmt turns back into it."""
    options = [item]
    if _NUMBER.fullmatch(item):
        if not item.startswith("-"):
            options.append("+" + item)
        if item.endswith(".0"):
            options.append(item[:-1])
        digits = item.lstrip("-")
        if digits.startswith("0.") and len(digits) > 2:
            options.append(item.replace("0.", ".", 1))
        if item == "0":
            options.append("-0")
    return options


@st.composite
def _word(draw: st.DrawFn, word: str) -> str:
    if word.startswith('"'):
        return word
    parts = re.split(r"([,;:])", word)
    out = []
    for part in parts:
        if part in (",", ";", ":"):
            out.append(draw(st.sampled_from(["", " "])) + part + draw(st.sampled_from(["", " "])))
        else:
            out.append(draw(st.sampled_from(_spellings(part))))
    return "".join(out)


def _split_statement(line: str) -> tuple[list[str], str | None]:
    """The words of a canonical line and its comment."""
    comment = None
    code = line
    if line.startswith('say "'):
        end = line.index('"', 5) + 1
        rest = line[end:]
        if "#" in rest:
            comment = rest[rest.index("#") :]
            rest = rest[: rest.index("#")]
        return [line[:3], line[4:end], *rest.split()], comment
    if "#" in line:
        code, comment = line[: line.index("#")], line[line.index("#") :]
    return code.split(), comment


@st.composite
def _messy_line(draw: st.DrawFn, line: str) -> str:
    if not line:
        return draw(st.sampled_from(["", " ", "\t", "\n", " \n\t"]))
    words, comment = _split_statement(line)
    out = draw(st.sampled_from(["", " ", "\t", "  "]))
    for index, word in enumerate(words):
        out += (draw(_SEP) if index else "") + draw(_word(word))
    if comment is not None:
        body = comment.lstrip("#")
        if body.startswith(" ") and body[1:2] not in ("", " ", "#") and draw(st.booleans()):
            comment = comment[: len(comment) - len(body)] + body[1:]
        out += (draw(st.sampled_from(["", " ", "\t"])) if words else "") + comment
    return out + draw(st.sampled_from(["", " ", "\t "]))


@st.composite
def _messy(draw: st.DrawFn, canonical: str) -> str:
    lines = [draw(_messy_line(line)) for line in canonical.split("\n")[:-1]]
    ending = draw(st.sampled_from(["\n", "\r\n"]))
    head = draw(st.sampled_from(["", "\n", " \n\n"]))
    return head + ending.join(lines) + draw(st.sampled_from(["\n", "", "\n\n \n"]))


@SETTINGS
@given(st.data())
def test_whitespace_signs_and_comment_spacing_make_no_difference(data: st.DataObject) -> None:
    name = data.draw(st.sampled_from(sorted(PARSING)))
    canonical = fmt(PARSING[name])
    messy = data.draw(_messy(canonical))
    assert fmt(messy) == canonical
    assert program(messy) == program(canonical)


_ROLE = st.sampled_from(["R1", "R2", "R3", "a", "B_2", "r-x"])
_NUM = st.from_regex(r"[+-]?(?:[0-9]{1,3}(?:\.[0-9]{0,3})?|\.[0-9]{1,3})", fullmatch=True)
_COMMENT = st.sampled_from(["", "#", "# fine", "#tight", "##banner", "#\ttab", "# é 🤖 #"])
_TEXT = st.text(
    st.characters(blacklist_characters='"\n\r', blacklist_categories=["Cs"]), max_size=12
)


@st.composite
def _statement(draw: st.DrawFn) -> str:
    kind = draw(
        st.sampled_from(["formation", "move", "circle", "wait", "spin", "say", "speed", "newVL"])
    )
    group = draw(st.sampled_from(["", " g1", " R2"]))
    if kind == "formation":
        rows = draw(st.lists(st.lists(_ROLE, min_size=1, max_size=3), min_size=1, max_size=3))
        arrangement = ";".join(",".join(r) for r in rows)
        gaps = ",".join(draw(st.lists(_NUM, min_size=1, max_size=2)))
        entries = draw(st.lists(st.lists(_NUM, min_size=1, max_size=2), min_size=1, max_size=2))
        spacings = ";".join(",".join(e) for e in entries)
        shape = draw(st.sampled_from(["row", "column", "triangle", "square", "grid"]))
        return f"{shape} {arrangement} {gaps} {spacings}"
    if kind == "move":
        return f"move {draw(_NUM)} {draw(_NUM)}{group}"
    if kind == "circle":
        return f"circle {draw(_NUM)} {draw(_NUM)} {draw(_NUM)}{group}"
    if kind == "say":
        return f'say "{draw(_TEXT)}"{group}'
    if kind == "newVL":
        return "newVL"
    return f"{kind} {draw(_NUM)}{group}"


@st.composite
def _scenario(draw: st.DrawFn) -> str:
    lines = [draw(_COMMENT), "robots R1 R2:husky R3"]
    if draw(st.booleans()):
        lines += ["groups", "g1 R1 R3", draw(_COMMENT), "g2 R2", "start"]
    for _ in range(draw(st.integers(1, 8))):
        line = draw(st.one_of(_statement(), st.just("")))
        comment = draw(_COMMENT)
        lines.append(f"{line} {comment}".strip() if line or comment else "")
    return draw(_messy_line("")) + "\n".join(draw(_messy_line(line)) for line in lines) + "\n"


@SETTINGS
@given(_scenario())
def test_properties_on_generated_scenarios(text: str) -> None:
    if parse(SourceFile("t", text)).program is not None:
        assert_formatting_properties(text)


# ---------------------------------------------------------------------------- the command

MESSY = "robots  R1 R2\nrow R1,R2 0 1.2\nmove 2. 0   #go\n"
TIDY = "robots R1 R2\n\nrow R1,R2 0 1.2\n" + "move 2.0 0".ljust(COMMENT_COLUMN) + "# go\n"


def test_fmt_rewrites_files_in_place(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    messy, tidy = tmp_path / "messy.choreo", tmp_path / "tidy.choreo"
    messy.write_text(MESSY)
    tidy.write_text(TIDY)
    code, out, err = run(["fmt", str(messy), str(tidy)], capsys)
    assert (code, out) == (0, "")
    assert messy.read_text() == TIDY and tidy.read_text() == TIDY
    assert err == "1 file reformatted, 1 file already formatted\n"


def test_fmt_check_and_diff_write_nothing(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    path = tmp_path / "messy.choreo"
    path.write_text(MESSY)
    code, out, err = run(["fmt", "--check", str(path)], capsys)
    assert (code, out) == (1, "") and f"would reformat {path}" in err
    code, out, _ = run(["fmt", "--diff", str(path)], capsys)
    assert code == 1 and "-move 2. 0   #go" in out and "+move 2.0 0" in out
    assert path.read_text() == MESSY
    path.write_text(TIDY)
    assert run(["fmt", "--check", str(path)], capsys)[0] == 0


def test_fmt_stdin_to_stdout(capsys: pytest.CaptureFixture[str]) -> None:
    assert run(["fmt", "-"], capsys, stdin=MESSY.encode())[:2] == (0, TIDY)
    assert run(["fmt", "-"], capsys, stdin=TIDY.encode())[:2] == (0, TIDY)
    assert run(["fmt", "--check", "-"], capsys, stdin=MESSY.encode())[:2] == (1, "")


def test_fmt_leaves_broken_files_alone_and_exits_2(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    broken, messy = tmp_path / "broken.choreo", tmp_path / "messy.choreo"
    broken.write_text("robots R1\nmove 2\n")
    messy.write_text(MESSY)
    code, out, err = run(["fmt", str(broken), str(messy), str(tmp_path / "none.choreo")], capsys)
    assert (code, out) == (2, "")
    assert f"cannot format '{broken}': it does not parse" in err and "error[P102]" in err
    assert "cannot read" in err
    assert broken.read_text() == "robots R1\nmove 2\n" and messy.read_text() == TIDY
    latin1 = tmp_path / "latin1.choreo"
    latin1.write_bytes(b"robots R1 # caf\xe9\n")
    code, _, err = run(["fmt", "--check", str(latin1)], capsys)
    assert code == 2 and "error[P001]" in err


def test_the_readme_scenario_is_canonical_and_checks_clean() -> None:
    from choreolang.pipeline import check_source
    from tests.conftest import ROOT

    readme = (ROOT / "README.md").read_text("utf-8")
    block = readme.split("A choreographer writes a scenario:", 1)[1].split("```", 2)[1]
    text = block.lstrip("\n")
    assert text.startswith("robots ")
    assert format_text(text) == text
    assert check_source(SourceFile("README.md", text)).diagnostics == ()
