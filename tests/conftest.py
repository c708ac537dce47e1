"""Shared test helpers: paths, the golden-file comparison and its `--update-golden` flag."""

from __future__ import annotations

import io
import sys
from pathlib import Path

import pytest

from choreolang import cli, docs_gen

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
DATA = Path(__file__).resolve().parent / "data"

# A world with a box 0.6 m wide, 4.0 to 4.4 m ahead of the formation's start, on its path (the
# examples of V202 and V203 assume it).
BOX_AHEAD = docs_gen.BOX_AHEAD


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption(
        "--update-golden",
        action="store_true",
        default=False,
        help="rewrite golden and snapshot files from the current output instead of comparing",
    )


class Golden:
    """Compares text with a file under tests/; `--update-golden` rewrites the file instead."""

    def __init__(self, update: bool) -> None:
        self.update = update

    def check(self, path: Path, actual: str) -> None:
        if self.update:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(actual, encoding="utf-8")
            return
        assert path.exists(), f"{path} is missing: run pytest --update-golden"
        expected = path.read_text(encoding="utf-8")
        assert actual == expected, f"{path.name} differs: run pytest --update-golden and review"


@pytest.fixture
def golden(request: pytest.FixtureRequest) -> Golden:
    return Golden(bool(request.config.getoption("--update-golden")))


def run_cli(
    argv: list[str], capsys: pytest.CaptureFixture[str], stdin: bytes | None = None
) -> tuple[int, str, str]:
    """Run the `choreo` entry point in-process: (exit code, stdout, stderr)."""
    if stdin is not None:
        sys.stdin = io.TextIOWrapper(io.BytesIO(stdin))
    try:
        code = cli.main(argv)
    finally:
        sys.stdin = sys.__stdin__
    out, err = capsys.readouterr()
    return code, out, err
