"""Plans for the ROS tests: Listing 7.1 (`examples/thesis-7.1.choreo`), compiled by
`choreo compile`."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
LISTING_7_1 = ROOT / "examples" / "thesis-7.1.choreo"


def compile_plan(source: Path, out: Path) -> Path:
    """`choreo compile source -o out`; AssertionError with its diagnostics if it refuses."""
    done = subprocess.run(
        [sys.executable, "-m", "choreolang", "compile", str(source), "-o", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
    )
    assert done.returncode == 0 and out.exists(), done.stdout + done.stderr
    return out


def listing_7_1(directory: Path, row_spacing_m: float = 1.2) -> Path:
    """The compiled plan of Listing 7.1, written in `directory`; another `row_spacing_m` makes
    another version of the same show (a different plan digest)."""
    text = LISTING_7_1.read_text(encoding="utf-8")
    if row_spacing_m != 1.2:
        text = text.replace("row R1,R2 0 1.2", f"row R1,R2 0 {row_spacing_m}")
        assert f"0 {row_spacing_m}" in text
    source = directory / f"thesis-7.1-{row_spacing_m}.choreo"
    source.write_text(text, encoding="utf-8")
    return compile_plan(source, directory / f"plan-7.1-{row_spacing_m}.json")
