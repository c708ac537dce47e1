"""The on-robot package keeps to its rules: Python 3.8 and numpy only (design §2)."""

from __future__ import annotations

import ast
import subprocess
import sys
import sysconfig
from pathlib import Path

from tests.conftest import ROOT

PACKAGE = ROOT / "runtime" / "choreo_runtime"
ALLOWED_THIRD_PARTY = {"numpy"}


def vermin_3_8(*targets: str) -> subprocess.CompletedProcess[str]:
    """vermin's verdict on whether `targets` need more than Python 3.8."""
    vermin = Path(sys.executable).parent / "vermin"
    return subprocess.run(
        [str(vermin), "-t=3.8-", "--no-tips", "--violations", "--eval-annotations", *targets],
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_runtime_needs_at_most_python_3_8() -> None:
    done = vermin_3_8(str(PACKAGE))
    assert done.returncode == 0, done.stdout + done.stderr


def imported_top_levels(path: Path) -> set[str]:
    """The top-level modules a Python file imports (relative imports aside)."""
    tree = ast.parse(path.read_text("utf-8"))
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names


def test_runtime_imports_only_the_standard_library_and_numpy() -> None:
    stdlib = set(sys.stdlib_module_names)
    assert sysconfig.get_paths()  # the interpreter knows its standard library
    offenders = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        foreign = imported_top_levels(path) - stdlib - ALLOWED_THIRD_PARTY - {"choreo_runtime"}
        if foreign:
            offenders[path.name] = sorted(foreign)
    assert offenders == {}
