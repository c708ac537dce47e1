"""Syntax highlighting: the TextMate grammar (tokenised by VS Code's own engine) and the Pygments
lexer agree with the parser, with the keyword catalogue and with each other.

The TextMate tests run tests/editor/tokenize.mjs under node (npm packages vscode-textmate and
vscode-oniguruma, installed by `npm ci` from the committed lock file); they are skipped only when
node or npm is not installed.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
from collections.abc import Iterable, Iterator
from functools import cache
from importlib import metadata
from pathlib import Path
from typing import Any

import pytest
from pygments.token import Comment as CommentToken
from pygments.token import Error, Keyword, Name, Number, String, _TokenType

from choreolang import ast, highlight, language
from choreolang.parser import bare_parser, parse
from choreolang.source import SourceFile, Span
from tests.conftest import EXAMPLES, ROOT, Golden

EDITOR = ROOT / "tests" / "editor"
SNAPSHOTS = EDITOR / "snapshots"
SCENARIOS = [
    *sorted(EXAMPLES.glob("*.choreo")),
    ROOT / "choreolang" / "demo.choreo",
    *sorted((EDITOR / "cases").glob("*.choreo")),
]

# What a character is, as far as highlighting goes.
KEYWORD, SHAPE, ROLE, GROUP, MODEL, NUMBER, STRING, COMMENT = [
    "keyword",
    "shape",
    "role",
    "group",
    "model",
    "number",
    "string",
    "comment",
]
SCOPE_CATEGORY = {
    highlight.SCOPE_KEYWORD: KEYWORD,
    highlight.SCOPE_SHAPE: SHAPE,
    highlight.SCOPE_ROLE: ROLE,
    highlight.SCOPE_GROUP: GROUP,
    highlight.SCOPE_MODEL: MODEL,
    highlight.SCOPE_NUMBER: NUMBER,
    highlight.SCOPE_STRING: STRING,
    highlight.SCOPE_COMMENT: COMMENT,
}
PYGMENTS_CATEGORY: list[tuple[_TokenType, str]] = [
    (Keyword.Type, SHAPE),
    (Keyword, KEYWORD),
    (Name.Variable, ROLE),
    (Name.Tag, GROUP),
    (Name.Class, MODEL),
    (Number, NUMBER),
    (String, STRING),
    (CommentToken, COMMENT),
]


def _rel(path: Path) -> str:
    return path.relative_to(ROOT).as_posix()


# ---------------------------------------------------------------------------- what the parser says


def ast_categories(source: SourceFile) -> list[str | None]:
    """Per character of the text: its category according to the parser's AST (None: plain)."""
    program = parse(source).program
    assert program is not None, f"{source.name} does not parse"
    marks: list[str | None] = [None] * len(source.text)

    def mark(span: Span | None, category: str) -> None:
        if span is not None:
            marks[span.start : span.end] = [category] * (span.end - span.start)

    def numbers(values: Iterable[ast.Number]) -> None:
        for number in values:
            mark(number.span, NUMBER)

    mark(program.robots.keyword, KEYWORD)
    for decl in program.robots.robots:
        mark(decl.role.span, ROLE)
        mark(decl.model.span if decl.model else None, MODEL)
    if program.groups is not None:
        mark(program.groups.open, KEYWORD)
        mark(program.groups.close, KEYWORD)
        for group in program.groups.groups:
            mark(group.name.span, GROUP)
            for member in group.members:
                mark(member.span, ROLE)
    for instruction in program.body:
        if isinstance(instruction, ast.Formation):
            mark(instruction.keyword, SHAPE)
            for name in (n for row in instruction.rows for n in row):
                mark(name.span, ROLE)
            numbers(instruction.row_gaps)
            numbers(n for entry in instruction.spacings for n in entry)
            continue
        mark(instruction.keyword, KEYWORD)
        group = instruction.group
        mark(group.span if group else None, GROUP)
        if isinstance(instruction, ast.Say):
            mark(instruction.text_span, STRING)
        numbers(v for v in vars_of(instruction) if isinstance(v, ast.Number))
    for comment in program.comments:
        mark(comment.span, COMMENT)
    return marks


def vars_of(node: Any) -> Iterator[Any]:
    """The field values of an AST node (its slots)."""
    for name in node.__slots__:
        yield getattr(node, name)


def _differences(
    source: SourceFile, expected: list[str | None], actual: list[str | None]
) -> list[str]:
    out = []
    for offset, (want, got) in enumerate(zip(expected, actual, strict=True)):
        if want != got and not source.text[offset].isspace():
            pos = source.position(offset)
            out.append(f"{pos.line}:{pos.column} {source.text[offset]!r}: {got} != {want}")
    return out


def parsing_scenarios() -> list[Path]:
    return [p for p in SCENARIOS if parse(_source(p)).program is not None]


def _source(path: Path) -> SourceFile:
    return SourceFile(_rel(path), path.read_text(encoding="utf-8"))


def test_most_scenarios_parse() -> None:
    # the cross-checks below are only as good as the files they run on
    assert len(parsing_scenarios()) >= len(SCENARIOS) - 2


# ---------------------------------------------------------------------------- one keyword set


def test_lark_grammar_keywords_are_the_catalogue() -> None:
    literals = {
        t.pattern.value
        for t in bare_parser().terminals
        if t.pattern.type == "str" and t.pattern.value.isalpha()
    }
    assert literals == set(language.BY_WORD)


def test_committed_textmate_grammars_are_generated_from_the_catalogue() -> None:
    expected = highlight.textmate_json()
    for path in highlight.TEXTMATE_PATHS:
        assert path.read_text(encoding="utf-8") == expected, (
            f"{_rel(path)} is out of date: run `python -m choreolang.highlight --write`"
        )


@cache
def _textmate_rules() -> dict[str, re.Pattern[str]]:
    """The line-start rules of the committed TextMate grammar, compiled with Python's `re`."""
    grammar = json.loads(highlight.TEXTMATE_PATHS[0].read_text(encoding="utf-8"))
    rules = grammar["repository"]
    names = [p["include"][1:] for p in grammar["patterns"]]  # top-level rules in priority order
    return {
        name: re.compile(rules[name].get("begin") or rules[name]["match"])
        for name in names
        if name.endswith(("-line", "-block", "-word"))
    }


def _textmate_rule_for(line: str) -> str | None:
    """The rule that colours a line's first word: the first that matches, in grammar order."""
    return next((name for name, rule in _textmate_rules().items() if rule.match(line)), None)


def _pygments_head(line: str) -> _TokenType:
    tokens = [(t, v) for t, v in highlight.ChoreoLexer().get_tokens(line) if v.strip()]
    return tokens[0][0]


@pytest.mark.parametrize("keyword", language.KEYWORDS, ids=lambda k: k.word)
def test_textmate_and_pygments_know_every_keyword(keyword: language.Keyword) -> None:
    expected_rule = {
        language.KeywordKind.SHAPE: "formation-line",
        language.KeywordKind.INSTRUCTION: "instruction-line",
    }.get(keyword.kind)
    if expected_rule is None:  # block words
        expected_rule = {
            "robots": "robots-line",
            "groups": "groups-block",
            "start": "stray-block-word",
        }[keyword.word]
    assert _textmate_rule_for(f"  {keyword.word} 1") == expected_rule
    expected_token = Keyword.Type if keyword.kind is language.KeywordKind.SHAPE else Keyword
    assert _pygments_head(f"{keyword.word} 1\n") is expected_token


@pytest.mark.parametrize("word", ["mover", "move-x", "Move", "rows", "robots_", "newvl", "say2"])
def test_longer_words_and_other_cases_are_no_keywords(word: str) -> None:
    assert _textmate_rule_for(f"{word} 1") is None
    assert _pygments_head(f"{word} 1\n") not in Keyword


def test_the_textmate_alternations_hold_exactly_the_catalogue() -> None:
    # read the words back out of the committed regular expressions, independently of the
    # generator: an edited file with a word added or dropped fails here
    def words(rule: str) -> set[str]:
        found = re.search(r"\(\?:([A-Za-z|]+)\)", _textmate_rules()[rule].pattern)
        assert found is not None, rule
        return set(found.group(1).split("|"))

    assert words("formation-line") == language.SHAPES
    assert words("instruction-line") == language.INSTRUCTIONS
    assert words("stray-block-word") == language.BLOCK_WORDS


# ---------------------------------------------------------------------------- Pygments


def pygments_categories(source: SourceFile) -> tuple[list[str | None], list[str]]:
    """Per character: the category of the Pygments token there; and the text of Error tokens."""
    marks: list[str | None] = []
    errors = []
    for _, token, value in highlight.ChoreoLexer().get_tokens_unprocessed(source.text):
        category = next((c for t, c in PYGMENTS_CATEGORY if token in t), None)
        marks.extend([category] * len(value))
        if token in Error:
            errors.append(value)
    return marks, errors


@pytest.mark.parametrize("path", parsing_scenarios(), ids=_rel)
def test_pygments_agrees_with_the_parser(path: Path) -> None:
    source = _source(path)
    marks, errors = pygments_categories(source)
    assert errors == []
    assert _differences(source, ast_categories(source), marks) == []


@pytest.mark.parametrize("path", SCENARIOS, ids=_rel)
def test_pygments_keeps_every_character(path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    tokens = list(highlight.ChoreoLexer().get_tokens_unprocessed(text))
    assert "".join(value for _, _, value in tokens) == text


def test_pygments_marks_what_does_not_lex() -> None:
    text = 'robots R1\nsay "never closed\nmove R1.5 0\n'
    _, errors = pygments_categories(SourceFile("t", text))
    assert errors == ['"never closed', "R1.5"]


def test_pygments_finds_the_lexer_through_its_entry_point() -> None:
    from pygments.lexers import get_lexer_by_name, get_lexer_for_filename

    points = {p.name: p.value for p in metadata.entry_points(group="pygments.lexers")}
    assert points.get("choreo") == "choreolang.highlight:ChoreoLexer", (
        'register [project.entry-points."pygments.lexers"] choreo = '
        '"choreolang.highlight:ChoreoLexer" in pyproject.toml and reinstall'
    )
    assert isinstance(get_lexer_by_name("choreo"), highlight.ChoreoLexer)
    assert isinstance(get_lexer_for_filename("show.choreo"), highlight.ChoreoLexer)


# ---------------------------------------------------------------------------- TextMate in node


def _npm_ci_needed() -> bool:
    installed = EDITOR / "node_modules" / ".package-lock.json"
    lock = EDITOR / "package-lock.json"
    return not installed.exists() or installed.stat().st_mtime < lock.stat().st_mtime


@pytest.fixture(scope="module")
def tokens() -> dict[str, list[list[tuple[str, list[str]]]]]:
    """Every scenario tokenised by vscode-textmate: path -> lines -> [(text, scopes)]."""
    node, npm = shutil.which("node"), shutil.which("npm")
    if node is None or npm is None:
        if os.environ.get("CI"):  # in CI a skipped tokenisation test would hide a regression
            pytest.fail("node and npm are needed to run VS Code's TextMate engine; not on PATH")
        pytest.skip("node and npm are needed to run VS Code's TextMate engine; not on PATH")
    env = {**os.environ, "npm_config_audit": "false", "npm_config_fund": "false"}
    if _npm_ci_needed():
        done = subprocess.run(
            [npm, "ci"], cwd=EDITOR, env=env, capture_output=True, text=True, timeout=600
        )
        assert done.returncode == 0, f"npm ci failed in tests/editor:\n{done.stderr}"
    done = subprocess.run(
        [node, "tokenize.mjs", str(highlight.TEXTMATE_PATHS[0]), *map(str, SCENARIOS)],
        cwd=EDITOR,
        capture_output=True,
        text=True,
        encoding="utf-8",
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    files = json.loads(done.stdout)["files"]
    return {_rel(Path(f["path"])): f["lines"] for f in files}


def snapshot_text(source: SourceFile, lines: list[list[tuple[str, list[str]]]]) -> str:
    """Each source line, then each of its tokens: column, text and scopes below source.choreo."""
    out = [
        f"# {source.name}: scopes from vscode-textmate with grammar/choreo.tmLanguage.json\n",
        "# regenerate with: pytest tests/test_highlight.py --update-golden\n",
    ]
    for number, tokens in enumerate(lines, start=1):
        out.append(f"{number:>3} | {source.line_text(number)}\n")
        column = 1
        for text, scopes in tokens:
            if text.strip():
                assert scopes[0] == highlight.SCOPE
                out.append(f"    {column:>3} {json.dumps(text, ensure_ascii=False)} ")
                out.append(" ".join(scopes[1:]) + "\n")
            column += len(text)
    return "".join(out)


def textmate_categories(
    source: SourceFile, lines: list[list[tuple[str, list[str]]]]
) -> list[str | None]:
    """Per character: the innermost category scope of the TextMate token there."""
    marks: list[str | None] = []
    for number, tokens in enumerate(lines, start=1):
        for text, scopes in tokens:
            category = next(
                (SCOPE_CATEGORY[s] for s in reversed(scopes) if s in SCOPE_CATEGORY), None
            )
            marks.extend([category] * len(text))
        line_end = source.line_span(number).end
        next_start = (
            source.line_span(number + 1).start if number < source.line_count else len(source.text)
        )
        marks.extend([None] * (next_start - line_end))  # the line break
    marks.extend([None] * (len(source.text) - len(marks)))
    return marks


def test_every_scenario_is_tokenised(tokens: dict[str, Any]) -> None:
    assert sorted(tokens) == sorted(_rel(p) for p in SCENARIOS)
    for path in SCENARIOS:
        lines = tokens[_rel(path)]
        assert len(lines) == _source(path).line_count
        for number, line in enumerate(lines, start=1):
            assert "".join(text for text, _ in line) == _source(path).line_text(number)


@pytest.mark.parametrize("path", SCENARIOS, ids=_rel)
def test_textmate_scopes_match_the_snapshot(
    path: Path, tokens: dict[str, Any], golden: Golden
) -> None:
    source = _source(path)
    golden.check(SNAPSHOTS / f"{path.stem}.scopes.txt", snapshot_text(source, tokens[source.name]))


@pytest.mark.parametrize("path", parsing_scenarios(), ids=_rel)
def test_textmate_agrees_with_the_parser(path: Path, tokens: dict[str, Any]) -> None:
    source = _source(path)
    actual = textmate_categories(source, tokens[source.name])
    assert _differences(source, ast_categories(source), actual) == []


def _scopes_of(tokens: dict[str, Any], path: Path, line: int, word: str) -> list[str]:
    for text, scopes in tokens[_rel(path)][line - 1]:
        if text.strip() == word:
            return list(scopes[1:])
    raise AssertionError(f"no token {word!r} on line {line}")


EDGE = EDITOR / "cases" / "edge-cases.choreo"


@pytest.mark.parametrize(
    ("line", "word", "scope"),
    [
        (2, "r-3", highlight.SCOPE_ROLE),
        (2, "tradr", highlight.SCOPE_MODEL),
        (4, "left", highlight.SCOPE_GROUP),  # after leading spaces
        (7, ".5", highlight.SCOPE_NUMBER),
        (7, "-0.25", highlight.SCOPE_NUMBER),
        (8, '"Grüß Gott, 🤖 Ünïcödé"', highlight.SCOPE_STRING),
        (8, "left", highlight.SCOPE_GROUP),  # after a character outside the BMP
        (9, '"a string that never ends', highlight.SCOPE_UNTERMINATED),
        (12, "wait", highlight.SCOPE_GROUP),
        (16, "row", highlight.SCOPE_SHAPE),  # an unclosed groups block ends at a shape line
        (17, "start", highlight.SCOPE_KEYWORD),  # a stray start
        (18, "newVL", highlight.SCOPE_KEYWORD),
    ],
)
def test_textmate_edge_cases(tokens: dict[str, Any], line: int, word: str, scope: str) -> None:
    assert _scopes_of(tokens, EDGE, line, word)[-1] == scope


@pytest.mark.parametrize(
    ("line", "word"), [(10, "mover"), (11, "move-x"), (13, "R1.5"), (13, "2m"), (13, "1e5")]
)
def test_textmate_leaves_bad_words_plain(tokens: dict[str, Any], line: int, word: str) -> None:
    source = _source(EDGE)
    marks = textmate_categories(source, tokens[source.name])
    start = source.text.index(word, source.line_span(line).start)
    assert marks[start : start + len(word)] == [None] * len(word)


# ---------------------------------------------------------------------------- VS Code extension

VSCODE = ROOT / "editors" / "vscode"
_PLACEHOLDER = re.compile(r"\$\{\d+:([^}]*)\}|\$\d+")


def _manifest() -> dict[str, Any]:
    return dict(json.loads((VSCODE / "package.json").read_text(encoding="utf-8")))


def test_the_extension_contributes_the_language_grammar_and_snippets() -> None:
    contributes = _manifest()["contributes"]
    [language_] = contributes["languages"]
    assert (language_["id"], language_["extensions"]) == ("choreo", [".choreo"])
    [grammar] = contributes["grammars"]
    assert (grammar["language"], grammar["scopeName"]) == ("choreo", highlight.SCOPE)
    assert (VSCODE / grammar["path"]).resolve() == highlight.TEXTMATE_PATHS[1]
    [snippets] = contributes["snippets"]
    assert (VSCODE / snippets["path"]).is_file()
    assert (VSCODE / language_["configuration"]).is_file()
    assert (VSCODE / "src" / "extension.ts").is_file()


def _snippets() -> dict[str, str]:
    """Every snippet's body with its placeholders replaced by their default text."""
    snippets = json.loads((VSCODE / "snippets" / "choreo.json").read_text(encoding="utf-8"))
    out = {}
    for snippet in snippets.values():
        body = snippet["body"]
        text = "\n".join(body) if isinstance(body, list) else body
        out[snippet["prefix"]] = _PLACEHOLDER.sub(lambda m: m.group(1) or "", text)
    return out


def test_there_is_a_snippet_for_every_instruction_and_shape() -> None:
    wanted = language.INSTRUCTIONS | language.SHAPES | {"robots", "groups"}
    assert wanted <= set(_snippets())


@pytest.mark.parametrize("word", sorted(language.INSTRUCTIONS | language.SHAPES))
def test_every_snippet_expands_to_a_line_that_parses(word: str) -> None:
    header = "robots R1 R2 R3 R4 R5 R6\ngroups\ng R1\nstart\n"
    result = parse(SourceFile("snippet", header + _snippets()[word] + "\n"))
    assert result.diagnostics == ()
    assert result.program is not None
    [statement] = result.program.body
    assert statement.span.start == len(header)


def test_the_header_snippets_parse() -> None:
    snippets = _snippets()
    text = snippets["robots"] + "\n" + snippets["groups"] + "row R1,R2 0 1.2\n"
    assert parse(SourceFile("snippet", text)).diagnostics == ()
    assert parse(SourceFile("snippet", snippets["scenario"])).diagnostics == ()


def test_the_language_configuration() -> None:
    config = json.loads((VSCODE / "language-configuration.json").read_text(encoding="utf-8"))
    assert config["comments"] == {"lineComment": "#"}
    assert config["brackets"] == []
    word = re.compile(config["wordPattern"])
    assert [m.group() for m in word.finditer("square R1,r-2;_x 1.5 -0.25 .5 #c")] == [
        "square",
        "R1",
        "r-2",
        "_x",
        "1.5",
        "-0.25",
        ".5",
        "c",
    ]
