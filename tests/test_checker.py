"""The semantic checker: the shipped examples, cascades, order, fleets, and the code registry.

The rules' failing and passing cases are data: tests/cases/check/rules-*.choreo (run by
tests/test_cases.py) and each code's examples in the registry (run here).
"""

from __future__ import annotations

import random
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from choreolang import cli, codes, docs_gen
from choreolang.diagnostics import Code, Diagnostic
from choreolang.fleet import load_fleet
from choreolang.formation import Offset, offsets_from_new_leader
from choreolang.lint import lint_source
from choreolang.models import CATALOGUE, RobotModel
from choreolang.pipeline import check_bytes, check_source
from choreolang.rules import RULES, Stage
from choreolang.source import SourceFile
from tests.conftest import EXAMPLES
from tests.test_cases import expectations

CASES = Path(__file__).resolve().parent / "cases" / "check"
THESIS_63 = EXAMPLES / "thesis-6.3.choreo"


def check(text: str) -> list[Diagnostic]:
    return list(check_source(SourceFile("t.choreo", text)).diagnostics)


def found(text: str) -> list[tuple[int, str]]:
    """(line, code) of every diagnostic of `check`."""
    source = SourceFile("t.choreo", text)
    result = check_source(source)
    return [(source.position(d.span.start).line, d.code) for d in result.diagnostics]


# ---------------------------------------------------------------------------- the examples


@pytest.mark.parametrize("path", sorted(EXAMPLES.glob("*.choreo")), ids=lambda p: p.stem)
def test_examples(path: Path) -> None:
    result = check_bytes(path.name, path.read_bytes())
    shown = [
        (result.source.position(d.span.start).line, d.code)
        for d in result.diagnostics
        if d.code[:1] == "P" or d.code[:2] in ("C1", "C2")  # the compiler's and verifier's aside
    ]
    expected = {
        # sim2d robots (1.2 m long) in rows 1.2 m apart stand bumper to bumper: intended
        "thesis-6.3": [(8, "C234"), (13, "C234"), (14, "C234"), (28, "C234")],
        "thesis-7.4-typo": [(13, "P101")],
    }
    assert shown == expected.get(path.stem, [])


def test_listing_63_with_huskies_and_tradrs_has_room_but_not_the_stop_distance() -> None:
    text = THESIS_63.read_text("utf-8").replace(
        "robots R1 R2 R3 R4", "robots R1:husky R2:husky R3:tradr R4:tradr"
    )
    # the checker's findings (the compiler adds a C401 corner warning and the verifier V101s)
    diagnostics = [d for d in check(text) if d.code.startswith("C2")]
    assert [d.code for d in diagnostics] == ["C235"] * 4
    first = diagnostics[0]
    assert first.message.startswith(
        "`R3` would stop for `R1` ahead of it: their free gap of 0.34 m"
    )
    assert "`R2` and `R4`" in first.message and first.hint == "make the row gap at least 1.41 m"


def test_footprint_error_names_both_robots_on_the_row_gap() -> None:
    source = SourceFile("t", THESIS_63.read_text("utf-8"))
    first = check_source(source).diagnostics[0]
    assert source.text[first.span.start : first.span.end] == "1.2"
    assert source.position(first.span.start).column == 20
    assert first.message == (
        "the footprints of `R1` and `R3` touch standing still (also `R2` and `R4`)"
    )


# ---------------------------------------------------------------------------- order, cascades


def test_several_independent_mistakes_in_source_order(capsys: pytest.CaptureFixture[str]) -> None:
    path = CASES / "rules-many-mistakes.choreo"
    code = cli.main(["check", "--format", "short", str(path)])
    lines = capsys.readouterr().out.splitlines()
    assert code == 1
    positions = [tuple(int(n) for n in line.split(":")[1:3]) for line in lines]
    assert positions == sorted(positions)
    wanted = [(line, c) for line, _, c, _ in expectations(path.read_text("utf-8"))]
    got = [
        (line, c.split("[")[1].split("]")[0]) for (line, _), c in zip(positions, lines, strict=True)
    ]
    assert got == wanted and len({c for _, c in got}) == 8


def test_unknown_robot_in_a_formation_is_one_mistake() -> None:
    # not also "the first line does not hold every robot" (C101) or "not a subformation"
    assert found("robots R1 R2\nrow R1,R3 0 1.2\nmove 1 0\nrow R2,R9 0 1.2\nmove 1 0\n") == [
        (2, "C202"),
        (4, "C202"),
    ]


def test_unknown_say_target_is_reported_as_such_not_as_an_unknown_group() -> None:
    (d,) = check('robots R1 R2\nrow R1,R2 0 1.2\nsay "hi" R3\nmove 1 0\n')
    assert d.code == "C202" and "neither a robot nor a group" in d.message
    assert d.hint == "the robots and groups are `R1`, `R2`"
    (d,) = check('robots left right\nrow left,right 0 1.2\nsay "hi" rihgt\nmove 1 0\n')
    assert d.hint == "did you mean `right`?"


def test_broken_group_definition_does_not_cascade_into_the_split() -> None:
    text = (
        "robots R1 R2\ngroups\nleft R1\nright R3\nstart\nrow R1,R2 0 1.6\nmove 1 0\n"
        "row R1 0 0\nrow R2 0 0\nnewVL\nmove 1 0 left\nmove 1 0 right\n"
    )
    assert found(text) == [(4, "C210")]


def test_structure_errors_still_come_through() -> None:
    text = "robots R1 R2\nrow R1,R2 0 1.2\nmove 1 0\nnewVL\nmove 1 0 g\n"
    assert found(text) == [(4, "C106"), (5, "C102")]


# ---------------------------------------------------------------------------- single rules


def test_formation_change_names_the_robots_that_would_move_sideways() -> None:
    (d,) = check("robots A B C\nrow A,B,C 0 1.6\nmove 1 0\nrow A,B,C 0 2.4\n")
    assert d.code == "C220"
    assert d.message == "this formation change moves `A` and `C`, but no movement follows it"


def test_new_leader_placement_in_offsets() -> None:
    standing = {"R1": Offset(0.5, 0.5), "R3": Offset(1.7, 0.5), "R2": Offset(0.5, -0.5)}
    placed = offsets_from_new_leader(standing, ["R1"])
    assert placed == {"R1": Offset(0.5, 0.0), "R3": Offset(1.7, 0.0), "R2": Offset(0.5, -1.0)}
    assert offsets_from_new_leader(standing, ["R1", "R2"]) == standing
    assert offsets_from_new_leader(standing, ["R9"]) is None


def test_speed_limit_names_the_slowest_robot() -> None:
    (d,) = check("robots R1:husky R2:tradr\nrow R1,R2 0 1.2\nspeed 0.8\nmove 1 0\n")
    assert d.code == "C244" and "`R2` (tradr)" in d.message and "0.5 m/s" in d.message
    assert d.hint == "at most 0.5 m/s; 0.35 m/s leaves headroom to catch up"


def test_circle_radius_counts_old_and_new_offsets_during_a_change() -> None:
    text = "robots A B\nrow A,B 0 3\nmove 1 0\nrow A,B 0 1\ncircle 1.2 90 0.2\ncircle 1.2 90 0.2\n"
    assert found(text) == [(5, "C243")]


def test_unknown_model_hint_names_the_closest_model() -> None:
    (d,) = check("robots R1:Husky\nrow R1 0 0\nmove 1 0\n")
    assert d.code == "C204" and d.hint is not None and d.hint.startswith("did you mean `husky`?")


# ---------------------------------------------------------------------------- fleet files


def fleet(text: str) -> tuple[dict[str, RobotModel], list[tuple[str, str]]]:
    loaded = load_fleet(SourceFile("fleet.toml", text))
    spans = [(d.code, text[d.span.start : d.span.end]) for d in loaded.diagnostics]
    return dict(loaded.models), spans


def test_fleet_overrides_and_adds_models() -> None:
    models, problems = fleet(
        "[models.husky]\nv_max_m_s = 0.8\n\n[models.jackal]\nlength_m = 0.51\n"
        "width_m = 0.43\nv_max_m_s = 2\nw_max_rad_s = 4.0\n"
    )
    assert problems == []
    husky, jackal = models["husky"], models["jackal"]
    assert husky == RobotModel("husky", 0.99, 0.67, 0.8)
    assert (jackal.length_m, jackal.width_m, jackal.v_max_m_s) == (0.51, 0.43, 2.0)
    assert jackal.w_max_rad_s == 4.0 and jackal.a_max_m_s2 == 1.0
    assert models["tradr"] == CATALOGUE["tradr"]


@pytest.mark.parametrize(
    ("text", "problems"),
    [
        ("[models.husky]\nv_max_m_s =\n", [("C250", "\n")]),
        ("[models.husky]\nvmax = 0.8\n", [("C251", "vmax")]),
        ("[robots.husky]\nv_max_m_s = 1\n", [("C251", "robots")]),
        ('[models."2fast"]\nv_max_m_s = 1\n', [("C251", "2fast")]),
        ("[models.husky]\nv_max_m_s = -0.8  # slower\n", [("C252", "-0.8")]),
        ("[models.husky]\nwidth_m = nan\n", [("C252", "nan")]),
        ("[models.husky]\nwidth_m = true\n", [("C252", "true")]),
        ("[models.husky]\nwidth_m = '1'\n", [("C252", "'1'")]),
        ("models = 3\n", [("C252", "models")]),
        ("[models.jackal]\nlength_m = 0.5\n", [("C253", "jackal")]),
    ],
)
def test_fleet_mistakes(text: str, problems: list[tuple[str, str]]) -> None:
    models, found_problems = fleet(text)
    assert found_problems == problems
    assert models["husky"] == CATALOGUE["husky"]  # a refused figure changes nothing


def test_fleet_models_reach_the_checker() -> None:
    text = "robots R1:husky R2:husky\nrow R1,R2 0 1.2\nspeed 0.9\nmove 1 0\n"
    assert check(text) == []
    models, _ = fleet("[models.husky]\nv_max_m_s = 0.8\n")
    result = check_source(SourceFile("t", text), models)
    assert [d.code for d in result.diagnostics] == ["C244"]


# ---------------------------------------------------------------------------- the registry


def own_codes() -> list[Code]:
    return [c for c in codes.REGISTRY.values() if c.code[:2] in ("C2", "L1", "L2", "L3")]


def test_every_checker_and_lint_code_belongs_to_a_rule() -> None:
    declared = {c.code for rule in RULES for c in rule.codes} | docs_gen.FLEET_CODES
    assert {c.code for c in own_codes()} - declared == set()
    for rule in RULES:
        assert rule.description and not rule.description.startswith(rule.name)
        for code in rule.codes:
            letter = "C" if rule.stage is Stage.CHECK else "L"
            assert code.code.startswith(letter), (rule.name, code.code)


def test_every_code_is_documented_and_the_page_is_up_to_date() -> None:
    text = docs_gen.render()
    for code in codes.REGISTRY.values():
        assert f"### {code.code} {code.name}" in text
    assert docs_gen.DOC.read_text("utf-8") == text, "run: python -m choreolang.docs_gen"


def _stage_here(code: Code) -> bool:
    """Codes of the stages `check` and `lint` run today; the compiler's (C4xx) and the
    verifier's (V) examples are theirs to hold to the same test once they run in `check`."""
    return not code.code.startswith(("V", "C4"))


@pytest.mark.parametrize(
    "code",
    [c for c in codes.REGISTRY.values() if c.bad_example and _stage_here(c)],
    ids=lambda c: c.code,
)
def test_each_code_example_fails_and_its_fix_passes(code: Code) -> None:
    _, bad = docs_gen.example_diagnostics(code, code.bad_example)
    _, good = docs_gen.example_diagnostics(code, code.good_example)
    assert code.code in [d.code for d in bad]
    assert code.code not in [d.code for d in good]


@pytest.mark.parametrize("code", own_codes(), ids=lambda c: c.code)
def test_own_examples_fail_only_for_their_code_and_their_fix_is_clean(code: Code) -> None:
    _, bad = docs_gen.example_diagnostics(code, code.bad_example)
    _, good = docs_gen.example_diagnostics(code, code.good_example)
    assert {d.code for d in bad} == {code.code}
    if code.code.startswith("L") or code.code in docs_gen.FLEET_CODES:
        assert list(good) == []
    else:
        assert lint_source(SourceFile("t", code.good_example)).diagnostics == ()


@pytest.mark.parametrize(
    "code", [c for c in codes.REGISTRY.values() if c.bad_example], ids=lambda c: c.code
)
def test_the_docs_show_each_failing_example_reported(code: Code) -> None:
    # docs/diagnostics.md runs the examples as docs_gen does: V201-V203 in the world and V301
    # with the leader their explanations name (it showed "(nothing reported)" for them)
    assert f"[{code.code}]: " in "\n".join(docs_gen._reported(code, code.bad_example))


def test_docs_gen_check_mode(capsys: pytest.CaptureFixture[str]) -> None:
    assert docs_gen.main(["--check"]) == 0


# ---------------------------------------------------------------------------- robustness

_TEXTS = [p.read_text("utf-8") for p in sorted([*EXAMPLES.glob("*.choreo"), *CASES.glob("*")])]


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, len(_TEXTS) - 1), st.randoms(use_true_random=False))
def test_lint_never_raises_on_shuffled_lines(index: int, rng: random.Random) -> None:
    lines = _TEXTS[index].splitlines()
    for _ in range(rng.randint(1, 4)):
        i, j = rng.randrange(len(lines)), rng.randrange(len(lines))
        line = lines.pop(i) if rng.random() < 0.5 else lines[i]
        lines.insert(j, line)
    result = lint_source(SourceFile("t", "\n".join(lines) + "\n"))
    for d in result.diagnostics:
        assert d.hint and "\n" not in d.message and d.code in codes.REGISTRY


def test_a_large_formation_is_checked_quickly() -> None:
    roles = [f"R{i}" for i in range(600)]
    text = f"robots {' '.join(roles)}\nrow {','.join(roles)} 0 0\nmove 1 0\n"
    result = check(text)  # every robot on its neighbour: the pair search stops early
    assert [d.code for d in result] == ["C234"] and "more pairs" in result[0].message


def test_every_checker_code_has_a_failing_case_file() -> None:
    expected = {
        code
        for path in CASES.glob("rules-*.choreo")
        for _, _, code, _ in expectations(path.read_text("utf-8"))
    }
    checker = {c.code for rule in RULES if rule.stage is Stage.CHECK for c in rule.codes}
    assert checker - expected == set()
