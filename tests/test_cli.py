"""`choreo check` and `choreo demo` as a user runs them: exit codes, formats, stdin, bad files,
`--leader` and `--timeline`."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from choreolang.cli import _BLAS_THREADS
from tests.conftest import EXAMPLES, ROOT
from tests.conftest import run_cli as run

JSON_KEYS = {
    "file",
    "line",
    "column",
    "end_line",
    "end_column",
    "code",
    "severity",
    "message",
    "hint",
}
TYPO = EXAMPLES / "thesis-7.4-typo.choreo"
GOOD = EXAMPLES / "thesis-7.1.choreo"


def test_clean_file_exits_0_with_summary(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(["check", str(GOOD)], capsys)
    assert (code, err) == (0, "")
    assert out.strip() == "checked 1 file: no problems found"


def test_error_exits_1(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(["check", str(GOOD), str(TYPO)], capsys)
    assert code == 1
    assert "error[P101]: unknown instruction `newV1`" in out
    assert out.strip().endswith("checked 2 files: 1 error and 0 warnings")


def test_json_is_one_array_with_exactly_the_design_keys(
    capsys: pytest.CaptureFixture[str],
) -> None:
    code, out, _ = run(["check", "--format", "json", str(TYPO), str(GOOD), str(TYPO)], capsys)
    assert code == 1
    data = json.loads(out)
    assert isinstance(data, list) and len(data) == 2
    for item in data:
        assert set(item) == JSON_KEYS
    assert data[0] == {
        "file": str(TYPO),
        "line": 13,
        "column": 1,
        "end_line": 13,
        "end_column": 6,
        "code": "P101",
        "severity": "error",
        "message": "unknown instruction `newV1`",
        "hint": "did you mean `newVL`?",
    }


def test_json_of_a_clean_file_is_an_empty_array(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(["check", "--format", "json", str(GOOD)], capsys)
    assert (code, json.loads(out)) == (0, [])


def test_short_and_github_formats(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(["check", "--format", "short", str(TYPO)], capsys)
    assert (code, out) == (1, f"{TYPO}:13:1: error[P101]: unknown instruction `newV1`\n")
    code, out, _ = run(["check", "--format", "github", str(TYPO)], capsys)
    assert code == 1
    assert out.startswith(f"::error file={TYPO},line=13,col=1,endLine=13,endColumn=6,title=P101::")


def test_stdin(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(["check", "--format", "short", "-"], capsys, stdin=b"robots R1\nmove\n")
    assert code == 1
    assert out.startswith("<stdin>:2:5: error[P102]:")


def test_missing_file_exits_2_with_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(["check", "no/such/file.choreo"], capsys)
    assert code == 2
    assert out == ""
    assert err.splitlines() == [
        "choreo: error: cannot read 'no/such/file.choreo': No such file or directory"
    ]


def test_directory_exits_2(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, _, err = run(["check", str(tmp_path)], capsys)
    assert code == 2 and len(err.splitlines()) == 1 and "cannot read" in err


def test_missing_file_beside_a_good_one_still_checks_the_good_one(
    capsys: pytest.CaptureFixture[str],
) -> None:
    code, out, err = run(["check", "--format", "json", "nope.choreo", str(TYPO)], capsys)
    assert code == 2
    assert len(json.loads(out)) == 1 and "nope.choreo" in err


def test_non_utf8_names_the_byte_offset(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    path = tmp_path / "latin1.choreo"
    path.write_bytes("robots R1\n# caf\xe9\n".encode("latin-1"))
    code, out, _ = run(["check", "--format", "json", str(path)], capsys)
    assert code == 1
    (item,) = json.loads(out)
    assert item["code"] == "P001"
    assert "byte offset 15" in item["message"] and "0xe9" in item["message"]
    assert (item["line"], item["column"]) == (2, 6)


def test_usage_errors_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert run(["check"], capsys)[0] == 2
    assert run(["check", "--format", "xml", str(GOOD)], capsys)[0] == 2
    assert run(["frobnicate"], capsys)[0] == 2
    assert run([], capsys)[0] == 2


def test_internal_error_is_one_diagnostic_and_exit_2(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import choreolang.parser

    def explode(source: object) -> None:
        raise RuntimeError("boom")

    monkeypatch.setattr(choreolang.parser, "parse", explode)
    code, out, _ = run(["check", "--format", "short", str(GOOD)], capsys)
    assert code == 2
    assert out == f"{GOOD}:1:1: error[E001]: internal error: RuntimeError: boom\n"


def test_ctrl_c_is_one_line_and_exit_130(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import choreolang.parser

    def interrupted(source: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(choreolang.parser, "parse", interrupted)
    assert run(["check", str(GOOD)], capsys) == (130, "", "choreo: interrupted\n")


def test_leader_thesis_verifies_the_thesis_leaders_plan_and_shows_its_limits(
    capsys: pytest.CaptureFixture[str],
) -> None:
    # Listing 7.1's sim2d robots: the smooth leader keeps them within their limits, the
    # thesis's leader steps its turn rate at the corners (V301, information: exit 0).
    for argv in (["check", str(GOOD)], ["check", "--leader", "smooth", str(GOOD)]):
        code, out, _ = run([*argv, "--format", "json"], capsys)
        assert (code, json.loads(out)) == (0, [])
    code, out, _ = run(["check", "--leader", "thesis", "--format", "json", str(GOOD)], capsys)
    assert code == 0
    found = json.loads(out)
    assert found and {d["code"] for d in found} == {"V301"}
    assert {d["severity"] for d in found} == {"info"}
    lines = GOOD.read_text("utf-8").splitlines()
    assert {lines[d["line"] - 1] for d in found} <= {"move 2 -90", "move 4 90"}
    # the people's summary says that something was noted
    code, out, _ = run(["check", "--leader", "thesis", str(GOOD)], capsys)
    summary = f"checked 1 file: no problems found ({len(found)} notes above)"
    assert code == 0 and out.strip().splitlines()[-1] == summary
    # errors still decide the exit code
    code, out, _ = run(["check", "--leader", "thesis", "--format", "short", str(TYPO)], capsys)
    assert code == 1 and "error[P101]" in out and "V301" not in out
    assert run(["check", "--leader", "fastest", str(GOOD)], capsys)[0] == 2


def test_timeline_after_the_diagnostics_for_each_scenario_that_compiled(
    capsys: pytest.CaptureFixture[str],
) -> None:
    argv = ["check", "--timeline", "--color", "never", str(GOOD), str(TYPO)]
    code, out, _ = run(argv, capsys)
    assert code == 1
    summary = out.index("checked 2 files: 1 error and 0 warnings")  # the last line
    assert out.endswith("checked 2 files: 1 error and 0 warnings\n")
    title = out.index(f"{GOOD}: ")
    assert out.index("error[") < title < summary and f"{TYPO}: " not in out
    rows = [line for line in out[title:summary].splitlines() if "move " in line]
    assert [r.split("│")[2].strip() for r in rows] == ["move 2 0", "move 2 -90", "move 4 90"]
    assert all(r.rstrip().endswith(" s") for r in rows)

    def duration(leader: str) -> str:
        code, out, _ = run(["check", "--timeline", "--leader", leader, str(GOOD)], capsys)
        assert code == 0
        return next(ln for ln in out.splitlines() if ln.startswith(f"{GOOD}: "))

    assert duration("thesis") != duration("smooth")  # the timeline is the chosen leader's


def test_demo_prints_a_scenario_that_passes_check(capsys: pytest.CaptureFixture[str]) -> None:
    code, demo, _ = run(["demo"], capsys)
    assert code == 0 and demo.startswith("# choreo demo")
    code, out, _ = run(["check", "--format", "json", "-"], capsys, stdin=demo.encode())
    assert (code, json.loads(out)) == (0, [])


def test_demo_uses_every_keyword(capsys: pytest.CaptureFixture[str]) -> None:
    from choreolang.language import BY_WORD

    _, demo, _ = run(["demo"], capsys)
    words = {line.split()[0] for line in demo.splitlines() if line and not line.startswith("#")}
    missing = set(BY_WORD) - words - {"row", "triangle", "grid"}  # shapes are explained in text
    assert missing == set()
    for shape in ("row", "column", "triangle", "square", "grid"):
        assert shape in demo


def test_python_dash_m_and_the_console_script() -> None:
    script = str(Path(sys.executable).parent / "choreo")
    for command in ([sys.executable, "-m", "choreolang"], [script]):
        done = subprocess.run(
            [*command, "check", "--format", "short", str(TYPO)],
            capture_output=True,
            text=True,
            cwd=ROOT,
            timeout=60,
        )
        assert done.returncode == 1, done.stderr
        assert "error[P101]" in done.stdout and "Traceback" not in done.stderr


def test_color_always_emits_ansi(capsys: pytest.CaptureFixture[str]) -> None:
    _, out, _ = run(["check", "--color", "always", str(TYPO)], capsys)
    assert "\x1b[" in out
    _, out, _ = run(["check", "--color", "never", str(TYPO)], capsys)
    assert "\x1b[" not in out


def test_empty_input_is_one_p002_at_the_start(capsys: pytest.CaptureFixture[str]) -> None:
    for data in (b"", b"\n\n   \n"):
        code, out, _ = run(["check", "--format", "short", "-"], capsys, stdin=data)
        assert (code, out) == (1, "<stdin>:1:1: error[P002]: empty scenario\n")


def test_choreo_asks_for_one_blas_thread_unless_told() -> None:
    """numpy's OpenBLAS would start a thread per core when it loads (a fifth of a check's time
    on two cores): the command asks for one before numpy is imported, unless the environment
    already says how many."""
    probe = (
        "import os, sys; from choreolang import cli; cli._one_blas_thread(); "
        "print(os.environ.get('OPENBLAS_NUM_THREADS'), 'numpy' in sys.modules)"
    )

    def threads(**extra: str) -> str:
        env = {k: v for k, v in os.environ.items() if k not in _BLAS_THREADS}
        done = subprocess.run(
            [sys.executable, "-c", probe],
            env={**env, **extra},
            capture_output=True,
            text=True,
            check=True,
            cwd=ROOT,
        )
        return done.stdout.strip()

    assert threads() == "1 False"
    assert threads(OMP_NUM_THREADS="3") == "None False"
    assert threads(OPENBLAS_NUM_THREADS="2") == "2 False"


def test_checking_a_small_file_without_a_world_imports_only_what_it_needs() -> None:
    """What `choreo check` of a clean file without `--world` or `--report` leaves out (each was
    a few ms of every check: docs/benchmarks.md)."""
    probe = (
        "import sys; from choreolang.cli import main; code = main(['check', sys.argv[1]]); "
        "print(code, sorted(m for m in sys.argv[2:] if m in sys.modules))"
    )
    unneeded = [
        "choreolang.world",
        "tomllib",
        "choreolang.verify.report",
        "choreo_runtime.robot",
        "choreo_runtime.safety",
        "choreo_runtime.control",
        "choreo_runtime.sync",
        "numpy.ma",
        "importlib.resources",
        "rich._emoji_codes",
    ]
    done = subprocess.run(
        [sys.executable, "-c", probe, str(GOOD), *unneeded],
        capture_output=True,
        text=True,
        check=True,
        cwd=ROOT,
    )
    assert done.stdout.splitlines()[-1] == "0 []"
