"""`choreo lint`: the style rules on data-driven cases, code selection, configuration, fleets.

Scenarios under tests/lint_cases/ carry their expected diagnostics inline, as those under
tests/cases/ do (`# W: L301@6`), but are run through `lint` rather than `check`.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from choreolang import codes
from choreolang.config import ConfigError, load_config
from choreolang.lint import CodeSelectionError, Selection, code_prefixes, lint_bytes
from choreolang.rules import Stage, rules_of
from choreolang.source import Span
from tests.conftest import EXAMPLES
from tests.conftest import run_cli as run
from tests.test_cases import expectations

LINT_CASES = Path(__file__).resolve().parent / "lint_cases"
CHECK_CASES = Path(__file__).resolve().parent / "cases"
TYPO = EXAMPLES / "thesis-7.4-typo.choreo"


def produced(path: Path) -> list[tuple[int, str, str, int]]:
    result = lint_bytes(path.name, path.read_bytes())
    return [
        (p.line, d.severity.value, d.code, p.column)
        for d in result.diagnostics
        for p in [result.source.position(d.span.start)]
    ]


@pytest.mark.parametrize("path", sorted(LINT_CASES.glob("*.choreo")), ids=lambda p: p.name)
def test_lint_case(path: Path) -> None:
    expected = expectations(path.read_text("utf-8"))
    columns = {(line, code): col for line, _, code, col in expected}
    actual = produced(path)
    shown = sorted(
        (line, sev, code, col if columns.get((line, code)) is not None else None)
        for line, sev, code, col in actual
    )
    assert shown == sorted(expected), f"produced: {actual}"


def test_every_style_code_has_a_failing_case() -> None:
    found = {code for path in LINT_CASES.glob("*.choreo") for _, _, code, _ in produced(path)}
    style = {c.code for rule in rules_of(Stage.STYLE) for c in rule.codes}
    assert style - found == set()


def test_style_rules_report_only_their_declared_codes() -> None:
    from choreolang import timeline
    from choreolang.checker import make_context
    from choreolang.parser import parse
    from choreolang.source import SourceFile

    paths = [
        *LINT_CASES.glob("*.choreo"),
        *CHECK_CASES.rglob("*.choreo"),
        *EXAMPLES.glob("*.choreo"),
    ]
    for path in paths:
        source = SourceFile(path.name, path.read_text("utf-8"))
        program = parse(source).program
        if program is None:
            continue
        show, structure = timeline.build(program)
        context = make_context(source, program, show, structure)
        for rule in rules_of(Stage.STYLE) + rules_of(Stage.CHECK):
            declared = {c.code for c in rule.codes}
            for d in rule.run(context):
                assert d.code in declared, (rule.name, path.name, d.code)
                assert d.hint and "\n" not in d.message, (rule.name, d.message)


# ---------------------------------------------------------------------------- the examples


def test_shipped_examples_get_no_style_warnings(capsys: pytest.CaptureFixture[str]) -> None:
    paths = sorted(str(p) for p in EXAMPLES.glob("*.choreo"))
    code, out, _ = run(["lint", "--format", "json", *paths], capsys)
    found = json.loads(out)
    assert [d for d in found if d["code"].startswith("L")] == []
    # what the parser and the checker say is not style: the thesis's own typo, and Listing
    # 6.3's robots standing bumper to bumper
    assert {(Path(d["file"]).name, d["code"]) for d in found if mine(d["code"])} == {
        ("thesis-6.3.choreo", "C234"),
        ("thesis-7.4-typo.choreo", "P101"),
    }
    assert code == 1


def test_the_demo_lints_clean(capsys: pytest.CaptureFixture[str]) -> None:
    _, demo, _ = run(["demo"], capsys)
    code, out, _ = run(["lint", "--format", "json", "-"], capsys, stdin=demo.encode())
    assert (code, json.loads(out)) == (0, [])


# ---------------------------------------------------------------------------- the command

MESSY = b"robots R1 R2\nrow R1,R2 0 1.2\nmove 2. 0 #go\nmove 0 0\n"


def mine(code: str) -> bool:
    """Codes of the parser, the show structure, the checker and the linter (not of the
    compiler and the verifier, whose findings on these scenarios are theirs to test)."""
    return code[:1] in ("P", "L") or code[:2] in ("C1", "C2")


def lint_codes(argv: list[str], capsys: pytest.CaptureFixture[str], data: bytes) -> list[str]:
    code, out, err = run(["lint", "--format", "json", *argv, "-"], capsys, stdin=data)
    assert code == 0, err
    return [d["code"] for d in json.loads(out) if mine(d["code"])]


def test_warnings_exit_0_and_errors_exit_1(capsys: pytest.CaptureFixture[str]) -> None:
    assert lint_codes([], capsys, MESSY) == ["L201", "L103", "L301"]
    code, out, _ = run(["lint", "--format", "short", "-"], capsys, stdin=MESSY + b"move -1 0\n")
    assert code == 1 and "error[C240]" in out and "warning[L301]" in out


def test_select_and_ignore_by_prefix(capsys: pytest.CaptureFixture[str]) -> None:
    assert lint_codes(["--select", "L2"], capsys, MESSY) == ["L201"]
    assert lint_codes(["--select", "L1,L3"], capsys, MESSY) == ["L103", "L301"]
    assert lint_codes(["--select", "L1", "--select", "L2"], capsys, MESSY) == ["L201", "L103"]
    assert lint_codes(["--ignore", "L103,L3"], capsys, MESSY) == ["L201"]
    assert lint_codes(["--select", "L", "--ignore", "L201"], capsys, MESSY) == ["L103", "L301"]


def test_errors_cannot_be_ignored(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(
        ["lint", "--format", "json", "--ignore", "C,L", "-"], capsys, stdin=MESSY + b"wait 0\n"
    )
    assert code == 1 and [d["code"] for d in json.loads(out)] == ["C246"]


@pytest.mark.parametrize("bad", ["X1", "L9", "L1011", "move", "C2a"])
def test_unknown_codes_are_usage_errors(capsys: pytest.CaptureFixture[str], bad: str) -> None:
    code, out, err = run(["lint", "--select", bad, str(TYPO)], capsys)
    assert (code, out) == (2, "") and f"`{bad}` is not a diagnostic code" in err
    with pytest.raises(CodeSelectionError):
        code_prefixes([bad])


def test_code_prefixes_normalise() -> None:
    assert code_prefixes(["l1, c235", "", "L301"]) == ("L1", "C235", "L301")


def test_selection_allows() -> None:
    warning = codes.TAB.at(Span(0, 1), "a tab")
    error = codes.MOVE_BACKWARDS.at(Span(0, 1), "back")
    assert Selection().allows(warning)
    assert not Selection(select=("C",)).allows(warning)
    assert not Selection(ignore=("L10",)).allows(warning)
    assert Selection(select=("C",), ignore=("C",)).allows(error)


def test_unreadable_file_exits_2(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, _, err = run(["lint", str(tmp_path / "missing.choreo")], capsys)
    assert code == 2 and "cannot read" in err


def test_internal_error_is_one_diagnostic_and_exit_2(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import choreolang.lint

    def explode(*args: object) -> None:
        raise RuntimeError("boom")

    monkeypatch.setattr(choreolang.lint, "style_diagnostics", explode)
    code, out, _ = run(["lint", "--format", "short", str(EXAMPLES / "thesis-7.1.choreo")], capsys)
    assert code == 2 and out.endswith("error[E001]: internal error: RuntimeError: boom\n")


# ---------------------------------------------------------------------------- configuration


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, "utf-8")
    return path


def test_config_in_pyproject_applies_below_it(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    write(tmp_path / "pyproject.toml", '[tool.choreo.lint]\nignore = ["L103"]\n')
    scenario = write(tmp_path / "shows" / "a" / "show.choreo", MESSY.decode())
    code, out, _ = run(["lint", "--format", "json", str(scenario)], capsys)
    assert (code, [d["code"] for d in json.loads(out)]) == (0, ["L201", "L301"])
    # the command line's --ignore adds to the file's, its --select replaces the file's
    code, out, _ = run(["lint", "--format", "json", "--ignore", "L3", str(scenario)], capsys)
    assert [d["code"] for d in json.loads(out)] == ["L201"]


def test_choreo_toml_wins_over_pyproject_and_nearest_wins(tmp_path: Path) -> None:
    write(tmp_path / "pyproject.toml", '[tool.choreo.lint]\nselect = ["L1"]\n')
    assert load_config(tmp_path).select == ("L1",)
    write(tmp_path / "choreo.toml", '[lint]\nselect = ["L2"]\n')
    assert load_config(tmp_path).select == ("L2",)
    inner = tmp_path / "inner"
    write(inner / "pyproject.toml", "[project]\nname = 'x'\n")  # no lint table: passed over
    assert load_config(inner).select == ("L2",)
    write(inner / "choreo.toml", "")  # a choreo.toml counts even when empty
    config = load_config(inner)
    assert (config.select, config.path) == ((), inner / "choreo.toml")
    assert config.selection(["L3"], ["L301"]) == Selection(("L3",), ("L301",))


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[lint]\nselct = ['L1']\n", "unknown lint setting `selct`"),
        ("[lint]\nselect = 'L1'\n", "must be a list of code strings"),
        ("[lint]\nignore = ['Q1']\n", "`Q1` is not a diagnostic code"),
        ("[lint\n", "choreo.toml"),
        ("lint = 3\n", "must be a table"),
    ],
)
def test_bad_config_is_a_usage_error(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, text: str, message: str
) -> None:
    write(tmp_path / "choreo.toml", text)
    with pytest.raises(ConfigError, match=message.replace("[", r"\[")):
        load_config(tmp_path)
    scenario = write(tmp_path / "s.choreo", MESSY.decode())
    code, out, err = run(["lint", str(scenario)], capsys)
    assert (code, out) == (2, "") and message in err


# ---------------------------------------------------------------------------- fleet files

JACKALS = b"robots J1:jackal J2:jackal\nrow J1,J2 0 1.0\nspeed 1.5\nmove 2 0\n"


def test_fleet_adds_a_model(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, out, _ = run(["lint", "--format", "short", "-"], capsys, stdin=JACKALS)
    assert code == 1 and "error[C204]: unknown robot model `jackal`" in out
    fleet = write(
        tmp_path / "fleet.toml",
        "[models.jackal]\nlength_m = 0.51\nwidth_m = 0.43\nv_max_m_s = 2.0\n",
    )
    code, out, _ = run(["lint", "--format", "json", "--fleet", str(fleet), "-"], capsys, JACKALS)
    assert code == 0 and [d for d in json.loads(out) if mine(d["code"])] == []


def test_fleet_mistakes_are_diagnostics_on_the_fleet_file(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    fleet = write(tmp_path / "fleet.toml", "[models.jackal]\nlength_m = 0.51\nwidth_m = -1\n")
    code, out, _ = run(["lint", "--format", "json", "--fleet", str(fleet), "-"], capsys, JACKALS)
    found = [(Path(d["file"]).name, d["code"], d["line"]) for d in json.loads(out)]
    assert code == 1
    assert found == [
        ("fleet.toml", "C252", 3),  # width_m = -1
        ("fleet.toml", "C253", 1),  # jackal: no v_max_m_s
        ("<stdin>", "C204", 1),  # so the scenario's jackals are unknown
        ("<stdin>", "C204", 1),
    ]


def test_unreadable_fleet_exits_2(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, _, err = run(["lint", "--fleet", str(tmp_path / "none.toml"), str(TYPO)], capsys)
    assert code == 2 and "cannot read" in err


def test_lint_help_mentions_the_configuration(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(["lint", "--help"], capsys)
    assert code == 0 and "[tool.choreo.lint]" in out and "--fleet" in out


@pytest.mark.parametrize(
    "theta, says",
    [
        ("270", "`move 2 270` turns 90° to the right: the leader turns the short way round"),
        ("-200", "`move 2 -200` turns 160° to the left: the leader turns the short way round"),
        ("-540", "`move 2 -540` turns 180° to the left: the leader turns the short way round"),
        ("720", "`move 2 720` does not turn: 720° is a whole number of turns"),
    ],
)
def test_a_large_turn_says_the_turn_the_robots_make(theta: str, says: str) -> None:
    # The compiler takes THETA in (−180°, 180°]: the message names that turn, not the written one.
    text = f"robots R1 R2\nrow R1,R2 0 1.2\nmove 2 0\nmove 2 {theta}\n".encode()
    [d] = [d for d in lint_bytes("t.choreo", text).diagnostics if d.code == "L303"]
    assert d.message == says
    # ... and the compiled leader turns that way (its heading at the end of the short leg
    # is not yet the nominal one after a turn of 160° or more: the sign is what counts)
    import numpy as np

    from tests.compiler_support import plan_of

    plan = plan_of(text.decode())
    heading = np.unwrap(plan.slot_states("R1", np.linspace(0.0, plan.duration, 4000))[:, 2])
    turned = float(np.degrees(heading[-1] - heading[0]))
    if "does not turn" in says:
        assert abs(turned) < 1.0
    else:
        assert (turned > 45.0) if "left" in says else (turned < -45.0)
