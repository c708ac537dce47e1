"""An installed choreo finds its grammar and demo: the wheel carries them inside the package."""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile
from pathlib import Path

from tests.conftest import ROOT


def test_wheel_ships_grammar_and_demo_and_works_outside_the_source_tree(tmp_path: Path) -> None:
    build = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
         "-w", str(tmp_path / "dist"), str(ROOT)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert build.returncode == 0, build.stderr
    (wheel,) = (tmp_path / "dist").glob("choreo-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    assert "choreolang/grammar/choreo.lark" in names
    assert "choreolang/demo.choreo" in names
    assert "choreo_runtime/plan.schema.json" in names
    sources = {
        str(path.relative_to(ROOT))
        for path in (ROOT / "choreolang").rglob("*.py")
        if "__pycache__" not in path.parts
    }
    assert sources - set(names) == set(), "packages missing from [tool.setuptools] packages"
    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)
    env = {**os.environ, "PYTHONPATH": str(site)}
    script = (
        "import choreolang, sys; assert choreolang.__file__.startswith(sys.argv[1]);"
        "from choreolang.cli import main; raise SystemExit(main(['check', '-']))"
    )
    demo = subprocess.run(
        [sys.executable, "-c", "from choreolang.demo import demo_text; print(demo_text(), end='')"],
        capture_output=True, text=True, cwd=tmp_path, env=env, timeout=60,
    )  # fmt: skip
    assert demo.returncode == 0, demo.stderr
    check = subprocess.run(
        [sys.executable, "-c", script, str(site)],
        input=demo.stdout, capture_output=True, text=True, cwd=tmp_path, env=env, timeout=60,
    )  # fmt: skip
    assert check.returncode == 0, check.stdout + check.stderr
    assert "no problems found" in check.stdout
