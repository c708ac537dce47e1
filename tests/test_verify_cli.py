"""The verifier as a stage of `choreo check`, on compiled examples, and its CLI options."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from choreo_runtime import load_plan

from choreolang.cli import main
from choreolang.compiler import compile_text
from choreolang.parser import parse
from choreolang.pipeline import check_bytes
from choreolang.source import SourceFile
from choreolang.verify import verify_plan
from choreolang.world import load_world

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _check(name: str, text: str | None = None, **options: object):
    data = (text if text is not None else (EXAMPLES / name).read_text()).encode()
    return check_bytes(name, data, **options)  # type: ignore[arg-type]


def _codes(result) -> list[tuple[int, str]]:
    return [(result.source.position(d.span.start).line, d.code) for d in result.diagnostics]


def _verifier(result) -> list[tuple[int, str]]:
    return [
        (result.source.position(d.span.start).line, d.code)
        for d in result.diagnostics
        if d.code.startswith("V")
    ]


@pytest.mark.parametrize("name", ["thesis-7.1.choreo", "thesis-7.2.choreo"])
def test_compiled_thesis_listings_7_1_and_7_2_are_clean(name: str) -> None:
    result = _check(name, world=load_world("thesis-room"))
    assert result.verification is not None
    assert _verifier(result) == []
    assert result.verification.clearance_series.closest_m.min() > 0.1


def test_compiled_listing_6_3_with_sim2d_is_reported_on_its_formation_line() -> None:
    # `check` stops at the checker's C234 (footprints touching at rest) before compiling; the
    # verifier, given the compiled plan, reports the same formation line for the whole show.
    text = (EXAMPLES / "thesis-6.3.choreo").read_text()
    assert {(ln, c) for ln, c in _codes(_check("thesis-6.3.choreo"))} >= {(8, "C234")}
    compiled = compile_text("thesis-6.3.choreo", text)
    assert compiled.plan is not None, f"the compiler refuses Listing 6.3: {compiled.diagnostics}"
    source = SourceFile("thesis-6.3.choreo", text)
    result = verify_plan(load_plan(compiled.plan), source=source, program=parse(source).program)
    lines = [source.position(d.span.start).line for d in result.diagnostics if d.code == "V101"]
    assert lines.count(8) >= 2
    assert {("R1", "R3"), ("R2", "R4")} <= {(c.robot_a, c.robot_b) for c in result.conflicts}
    first = [c for c in result.conflicts if c.t_start_s == 0.0]
    assert {(c.robot_a, c.robot_b) for c in first} == {("R1", "R3"), ("R2", "R4")}


def test_compiled_listing_7_4_predicts_the_thesis_crash() -> None:
    """Thesis §7.2.2, Scenario 7.4: "the turning robot bumped into the other robot"."""
    result = _check("thesis-7.4.choreo")
    (d,) = [d for d in result.diagnostics if d.code == "V101"]
    assert d.message.startswith("R1 and R2 collide from t = ")
    assert result.source.position(d.span.start).line == 15  # move 1.5 -30 group1
    assert [result.source.position(label.span.start).line for label in d.labels] == [16]


def test_no_verification_when_the_scenario_has_errors() -> None:
    result = _check("thesis-7.4-typo.choreo")
    assert result.verification is None and _verifier(result) == []


def test_margin_is_passed_through() -> None:
    # Listing 7.1: the robots are 0.6 m apart all along.
    assert _verifier(_check("thesis-7.1.choreo", margin_m=0.55)) == []
    assert _verifier(_check("thesis-7.1.choreo", margin_m=0.65)) == [(2, "V101")]


def test_cli_check_with_world_margin_and_report(tmp_path: Path, capsys) -> None:
    out = tmp_path / "report"
    code = main(
        [
            "check",
            str(EXAMPLES / "thesis-7.1.choreo"),
            "--world",
            "thesis-room",
            "--margin",
            "0.2",
            "--report",
            str(out),
            "--format",
            "json",
        ]
    )
    assert code == 0
    assert json.loads(capsys.readouterr().out) == []
    data = json.loads((out / "verify.json").read_text())
    assert data["world"] == "thesis-room" and data["margin_m"] == 0.2
    assert (out / "clearance.png").exists() and (out / "paths.png").exists()


def test_cli_report_per_file_when_several(tmp_path: Path, capsys) -> None:
    files = [str(EXAMPLES / "thesis-7.1.choreo"), str(EXAMPLES / "thesis-7.4.choreo")]
    assert main(["check", *files, "--report", str(tmp_path), "--format", "short"]) == 1
    assert "V101" in capsys.readouterr().out
    assert (tmp_path / "thesis-7.1" / "verify.json").exists()
    data = json.loads((tmp_path / "thesis-7.4" / "verify.json").read_text())
    assert [c["line_a"] for c in data["conflicts"]] == [15]


def test_cli_world_errors_are_usage_errors(tmp_path: Path, capsys) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("version = 1\n[start]\nx = 1\n")
    assert main(["check", str(EXAMPLES / "thesis-7.1.choreo"), "--world", str(bad)]) == 2
    assert "start.x: unknown key" in capsys.readouterr().err
    assert main(["check", str(EXAMPLES / "thesis-7.1.choreo"), "--world", "atlantis"]) == 2
    assert "unknown world 'atlantis'" in capsys.readouterr().err


def test_cli_rejects_a_negative_margin(capsys) -> None:
    assert main(["check", str(EXAMPLES / "thesis-7.1.choreo"), "--margin", "-0.1"]) == 2
    assert "the margin must be ≥ 0 m" in capsys.readouterr().err


def test_cli_report_notes_a_file_that_did_not_compile(tmp_path: Path, capsys) -> None:
    code = main(["check", str(EXAMPLES / "thesis-7.4-typo.choreo"), "--report", str(tmp_path)])
    assert code == 1
    assert "no report for" in capsys.readouterr().err
    assert not (tmp_path / "verify.json").exists()


# ---------------------------------------------------------------------------- the codes' examples


def _example_codes(code: str, text: str) -> set[str]:
    """What the verifier reports on a code's example, in the setting its explanation names
    (docs_gen's, which docs/diagnostics.md shows: V301 with the thesis's leader, V201-V203 in
    their worlds)."""
    from choreolang import codes, docs_gen

    _, diagnostics = docs_gen.example_diagnostics(codes.REGISTRY[code], text)
    return {d.code for d in diagnostics}


@pytest.mark.parametrize("code", ["V101", "V201", "V202", "V203", "V204", "V301"])
def test_each_verifier_code_example_fails_and_its_fix_passes(code: str) -> None:
    from choreolang import codes

    entry = codes.REGISTRY[code]
    assert _example_codes(code, entry.bad_example) == {code}
    if code == "V301":
        assert _verifier(_check("example.choreo", entry.good_example)) == []
    else:
        assert code not in _example_codes(code, entry.good_example)
