"""Plans for the ROS tests: Listing 7.1, compiled by `choreo compile` where the compiler
exists, else its geometry built by hand; `listing_7_1` says which it used.

The hand-built plan: Listing 7.1 (`examples/thesis-7.1.choreo`) has two sim2d robots in a row
1.2 m apart — offsets (0.5, ±0.6) from the leader — and the leader drives 2 m, turns right 90°,
2 m, turns left 90°, 4 m. Built with `tests/runtime/plan_fixtures`: the corners are rounded
(radius 1 m with 0.4 m clothoid ramps), so the waypoints are not met exactly — the listing's
shape, not the compiler's output for it. The leader cruises at 0.6 m/s so that the outer robot
of each corner (slot speed 1.6 × the leader's) stays within sim2d's 1 m/s.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

from choreo_runtime.plan import canonical_bytes, seal_plan

from tests.runtime.plan_fixtures import (
    ExactPath,
    single_leader_content,
    trapezoid_speed,
)

ROOT = Path(__file__).resolve().parents[2]
LISTING_7_1 = ROOT / "examples" / "thesis-7.1.choreo"
OFFSETS = {"R1": (0.5, 0.6), "R2": (0.5, -0.6)}
RADIUS_M = 1.0
RAMP_M = 0.4
CRUISE_M_S = 0.6
ACCEL_M_S2 = 0.5
REST_S = 0.5


def _corner(kappa: float) -> list[tuple[float, float, float]]:
    """A 90° corner of curvature `kappa` (negative: right) with clothoid ramps."""
    arc_angle = math.pi / 2 - abs(kappa) * RAMP_M  # each ramp turns kappa·ramp/2
    return [
        (RAMP_M, 0.0, kappa),
        (arc_angle / abs(kappa), kappa, kappa),
        (RAMP_M, kappa, 0.0),
    ]


def listing_7_1_path() -> ExactPath:
    """Straight, right corner, short straight, left corner, straight."""
    k = 1.0 / RADIUS_M
    return ExactPath([(1.0, 0.0, 0.0), *_corner(-k), (0.2, 0.0, 0.0), *_corner(k), (3.0, 0.0, 0.0)])


def listing_7_1_content(offsets: dict[str, tuple[float, float]] | None = None) -> dict:
    """Unsealed plan content for Listing 7.1's geometry."""
    path = listing_7_1_path()
    length = path.knots[-2]  # the pieces, without the fixtures' straight tail
    cruise_s = (length - CRUISE_M_S**2 / ACCEL_M_S2) / CRUISE_M_S
    duration = math.ceil((REST_S + 2 * CRUISE_M_S / ACCEL_M_S2 + cruise_s + 1.0) * 10) / 10
    content = single_leader_content(
        path,
        trapezoid_speed(length, CRUISE_M_S, ACCEL_M_S2, REST_S),
        duration,
        offsets or OFFSETS,
    )
    content["meta"] = {"source": "tests/ros/plans.py: Listing 7.1 geometry, hand-built"}
    return content


def write_plan(path: Path, content: dict) -> Path:
    """Seal `content` and write it as the compiler would."""
    path.write_bytes(canonical_bytes(seal_plan(content)))
    return path


def compiler_available() -> bool:
    """Whether this checkout's `choreo` has a `compile` command."""
    done = subprocess.run(
        [sys.executable, "-m", "choreolang", "compile", "--help"],
        capture_output=True,
        timeout=60,
        cwd=ROOT,
    )
    return done.returncode == 0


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


def listing_7_1(directory: Path, row_spacing_m: float = 1.2) -> tuple[Path, str]:
    """(plan path, "compiled" or "hand-built") of Listing 7.1; another `row_spacing_m` makes
    another version of the same show (a different plan digest)."""
    if compiler_available():
        text = LISTING_7_1.read_text(encoding="utf-8")
        if row_spacing_m != 1.2:
            text = text.replace("row R1,R2 0 1.2", f"row R1,R2 0 {row_spacing_m}")
            assert f"0 {row_spacing_m}" in text
        source = directory / f"thesis-7.1-{row_spacing_m}.choreo"
        source.write_text(text, encoding="utf-8")
        return compile_plan(source, directory / f"plan-7.1-{row_spacing_m}.json"), "compiled"
    half = 0.5 * row_spacing_m
    content = listing_7_1_content({"R1": (0.5, half), "R2": (0.5, -half)})
    return write_plan(directory / f"plan-7.1-{row_spacing_m}.json", content), "hand-built"
