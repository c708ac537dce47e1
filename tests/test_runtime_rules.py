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


def test_runtime_needs_at_most_python_3_8() -> None:
    vermin = Path(sys.executable).parent / "vermin"
    done = subprocess.run(
        [str(vermin), "-t=3.8-", "--no-tips", "--violations", "--eval-annotations", str(PACKAGE)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stdout + done.stderr


def _imported_top_levels(path: Path) -> set[str]:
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
        foreign = _imported_top_levels(path) - stdlib - ALLOWED_THIRD_PARTY - {"choreo_runtime"}
        if foreign:
            offenders[path.name] = sorted(foreign)
    assert offenders == {}
