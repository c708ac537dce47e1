"""`--fleet FILE` on every command that checks a scenario: check, compile, simulate (and lint).

A scenario whose robots are a fleet file's models must get through the whole toolchain, not
only through `choreo lint`.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.conftest import run_cli as run

JACKALS = b"robots J1:jackal J2:jackal\nrow J1,J2 0 1.0\nspeed 1.5\nmove 2 0\n"
JACKAL = "[models.jackal]\nlength_m = 0.51\nwidth_m = 0.43\nv_max_m_s = 2.0\n"


@pytest.fixture
def files(tmp_path: Path) -> tuple[Path, Path]:
    scenario = tmp_path / "jackals.choreo"
    scenario.write_bytes(JACKALS)
    fleet = tmp_path / "fleet.toml"
    fleet.write_text(JACKAL, "utf-8")
    return scenario, fleet


def test_check_takes_the_fleet(
    capsys: pytest.CaptureFixture[str], files: tuple[Path, Path]
) -> None:
    scenario, fleet = files
    code, out, _ = run(["check", str(scenario)], capsys)
    assert code == 1 and "C204" in out and "--fleet FILE" in out  # the hint names the option
    code, out, _ = run(["check", "--format", "json", "--fleet", str(fleet), str(scenario)], capsys)
    assert code == 0 and [d for d in json.loads(out) if d["severity"] == "error"] == []


def test_check_reports_the_fleet_files_mistakes(
    capsys: pytest.CaptureFixture[str], files: tuple[Path, Path]
) -> None:
    scenario, fleet = files
    fleet.write_text("[models.jackal]\nlength_m = 0.51\nwidth_m = -1\n", "utf-8")
    code, out, _ = run(["check", "--format", "json", "--fleet", str(fleet), str(scenario)], capsys)
    found = sorted((Path(d["file"]).name, d["code"]) for d in json.loads(out))
    assert code == 1
    assert ("fleet.toml", "C252") in found and ("jackals.choreo", "C204") in found


def test_unreadable_fleet_exits_2(
    capsys: pytest.CaptureFixture[str], files: tuple[Path, Path]
) -> None:
    scenario, fleet = files
    for command in (["check"], ["compile", "--timeline"]):
        code, _, err = run([*command, "--fleet", str(fleet) + ".missing", str(scenario)], capsys)
        assert code == 2 and "cannot read" in err, command


def test_compile_takes_the_fleet(
    capsys: pytest.CaptureFixture[str], files: tuple[Path, Path], tmp_path: Path
) -> None:
    scenario, fleet = files
    plan = tmp_path / "plan.json"
    code, _, _ = run(["compile", "-o", str(plan), str(scenario)], capsys)
    assert code == 1 and not plan.exists()
    code, _, _ = run(["compile", "--fleet", str(fleet), "-o", str(plan), str(scenario)], capsys)
    assert code == 0 and "jackal" in json.loads(plan.read_text("utf-8"))["robots"]["J1"]["model"]


def test_simulate_takes_the_fleet(
    capsys: pytest.CaptureFixture[str], files: tuple[Path, Path], tmp_path: Path
) -> None:
    scenario, fleet = files
    out = tmp_path / "run"
    argv = ["simulate", str(scenario), "--out", str(out), "--animation", "none"]
    code, _, err = run(argv, capsys)
    assert code == 1 and "C204" in err
    code, text, _ = run([*argv, "--fleet", str(fleet)], capsys)
    assert code == 0 and "2 robots" in text and (out / "metrics.json").exists()


def test_simulate_refuses_a_fleet_for_a_plan(
    capsys: pytest.CaptureFixture[str], files: tuple[Path, Path], tmp_path: Path
) -> None:
    scenario, fleet = files
    plan = tmp_path / "plan.json"
    assert run(["compile", "--fleet", str(fleet), "-o", str(plan), str(scenario)], capsys)[0] == 0
    code, _, err = run(
        ["simulate", str(plan), "--fleet", str(fleet), "--out", str(tmp_path / "run")], capsys
    )
    assert code == 2 and "--fleet applies to a scenario" in err


def test_fleet_figures_have_upper_bounds() -> None:
    from choreolang.fleet import LIMITS, load_fleet
    from choreolang.source import SourceFile

    text = "[models.fast]\nlength_m = 0.5\nwidth_m = 0.4\nv_max_m_s = 10\nw_max_rad_s = 1000000\n"
    fleet = load_fleet(SourceFile("fleet.toml", text))
    assert [d.code for d in fleet.diagnostics] == ["C252"]
    assert "w_max_rad_s" in fleet.diagnostics[0].message
    assert fleet.models["fast"].v_max_m_s == LIMITS["v_max_m_s"][0]  # at the bound: allowed
    assert fleet.models["fast"].w_max_rad_s < 1000  # the figure out of bounds does not apply


def test_fleet_figures_have_lower_bounds(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    # a plan keeps nine decimals: a 1e-300 m robot was one of length 0, E001 in check and a
    # PlanError traceback in simulate
    from choreolang.fleet import MINIMA, load_fleet
    from choreolang.source import SourceFile

    text = "[models.tiny]\nlength_m = 1e-300\nwidth_m = 0.05\nv_max_m_s = 1\n"
    fleet = load_fleet(SourceFile("fleet.toml", text))
    assert [d.code for d in fleet.diagnostics] == ["C252", "C253"]
    assert (
        "`length_m` of model `tiny` is 1e-300, less than the 0.05 m" in fleet.diagnostics[0].message
    )
    assert MINIMA["width_m"] == 0.05  # at the bound: allowed (C253 names only length_m)
    assert "`length_m`" in fleet.diagnostics[1].message
    assert "width_m" not in fleet.diagnostics[1].message
    fleet_file = tmp_path / "fleet.toml"
    fleet_file.write_text(text)
    scenario = tmp_path / "s.choreo"
    scenario.write_text("robots R1:tiny R2:tiny\nrow R1,R2 0 1.2\nmove 2 0\n")
    for command in (["check"], ["simulate", "--out", str(tmp_path / "run")]):
        code, out, err = run([*command, "--fleet", str(fleet_file), str(scenario)], capsys)
        said = out + err
        assert code == 1 and "C252" in said and "E001" not in said and "Traceback" not in said
