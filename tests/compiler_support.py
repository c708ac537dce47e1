"""Helpers for the compiler's tests: compile a scenario, and measure a plan the way a robot's
tracker would see it (slot poses sampled at 100 Hz and differenced)."""

from __future__ import annotations

import random
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from choreo_runtime import Plan, load_plan

from choreolang import timeline
from choreolang.compiler import CompileResult, LeaderMode, compile_program
from choreolang.parser import parse
from choreolang.source import SourceFile

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
GOLDEN = Path(__file__).resolve().parent / "golden"
COMPILABLE = sorted(p for p in EXAMPLES.glob("*.choreo") if not p.stem.endswith("-typo"))


def compile_scenario(
    text: str, leader: LeaderMode = "smooth", name: str = "t.choreo"
) -> CompileResult:
    """Compile without any cache (each call does the whole work)."""
    source = SourceFile(name, text)
    parsed = parse(source)
    assert parsed.program is not None, parsed.diagnostics
    show, structure = timeline.build(parsed.program)
    assert not [d for d in structure if d.is_error], structure
    return compile_program(source, parsed.program, show, leader=leader)


def plan_of(text: str, leader: LeaderMode = "smooth") -> Plan:
    """The loaded plan of a scenario that compiles without errors."""
    result = compile_scenario(text, leader)
    assert result.plan is not None, [d.message for d in result.diagnostics]
    return load_plan(result.plan)


@dataclass(frozen=True)
class Peaks:
    """A role's largest speed, turn rate and accelerations, each as a fraction of its limit,
    and its most backward step (metres against its heading in one 10 ms step)."""

    v: float
    w: float
    a: float
    alpha: float
    backwards_m: float


def measured_peaks(plan: Plan, role: str, rate_hz: float = 100.0) -> Peaks:
    """Sample `slot_pose` at `rate_hz` and difference: speed, turn rate, their rates."""
    dt = 1.0 / rate_hz
    ts = np.arange(0.0, plan.duration + 1.0, dt)
    poses = plan.slot_poses(role, ts)
    step = np.diff(poses[:, :2], axis=0)
    speed = np.hypot(step[:, 0], step[:, 1]) / dt
    heading = poses[:-1, 2]
    forward = step[:, 0] * np.cos(heading) + step[:, 1] * np.sin(heading)
    turn = np.diff(poses[:, 2]) / dt
    spec = plan.robots[role]
    return Peaks(
        v=float(speed.max() / spec.v_max_m_s),
        w=float(np.abs(turn).max() / spec.w_max_rad_s),
        a=float(np.abs(np.diff(speed) / dt).max() / spec.a_max_m_s2),
        alpha=float(np.abs(np.diff(turn) / dt).max() / spec.alpha_max_rad_s2),
        backwards_m=float(-min(forward.min(), 0.0)),
    )


def zigzag(turns: int, leg_m: float = 3.0, angle_deg: float = 45.0) -> str:
    """A row of two driving `turns` alternating turns of ±angle on legs of leg_m."""
    lines = ["robots R1 R2", "row R1,R2 0 1.2", f"move {leg_m} 0"]
    for k in range(turns):
        lines.append(f"move {leg_m} {angle_deg if k % 2 == 0 else -angle_deg}")
    return "\n".join(lines) + "\n"


def grid_show(per_side: int, minutes: float, spacing_m: float = 1.5) -> str:
    """A per_side × per_side grid driving square loops for about `minutes` (benchmarks)."""
    names = [f"R{k + 1}" for k in range(per_side * per_side)]
    rows = ";".join(",".join(names[r * per_side : (r + 1) * per_side]) for r in range(per_side))
    width = (per_side - 1) * spacing_m
    leg = max(10.0, 2.5 * width)
    lines = [f"robots {' '.join(names)}", f"grid {rows} {spacing_m} {spacing_m}"]
    # roughly 0.5 m/s on average: legs and corners until the show is long enough
    distance = 0.0
    turn = 0
    while distance < minutes * 60.0 * 0.5:
        lines.append(f"move {leg:g} {90 if turn else 0}")
        distance += leg
        turn = 1
    return "\n".join(lines) + "\n"


def random_scenario(rng: random.Random) -> str:
    """A random but well-formed scenario: 1-4 robots of mixed models, formation changes,
    corners (from standstill too), arcs, waits, spins, speeds and says."""
    n = rng.randint(1, 4)
    roles = [f"R{i + 1}" for i in range(n)]
    models = [rng.choice(["", ":husky", ":tradr"]) for _ in roles]
    lines = ["robots " + " ".join(r + m for r, m in zip(roles, models, strict=True))]

    def formation() -> str:
        order = roles[:]
        rng.shuffle(order)
        if n == 1 or rng.random() < 0.4:
            return f"row {','.join(order)} 0 {rng.choice([1.6, 2.0, 2.4])}"
        if rng.random() < 0.5:
            return f"column {';'.join(order)} {rng.choice([2.0, 2.5])} 0"
        k = n // 2
        return f"grid {','.join(order[:k])};{','.join(order[k:])} 2.5 2.0"

    lines.append(formation())
    for _ in range(rng.randint(1, 7)):
        c = rng.random()
        if c < 0.45:
            lines.append(f"move {rng.choice([1, 2, 3, 5])} {rng.choice([0, 0, 15, -30, 45, -90])}")
        elif c < 0.6:
            lines.append(f"circle {rng.choice([-5, -3.5, 3.5, 6])} {rng.choice([45, 90, 180])} 0.2")
        elif c < 0.68:
            lines.append(f"wait {rng.choice([0.5, 2])}")
        elif c < 0.75:
            lines.append(f"spin {rng.choice([90, -180, 360])}")
        elif c < 0.82:
            lines.append(f"speed {rng.choice([0.2, 0.3])}")
        elif c < 0.88:
            lines.append('say "hello"')
        else:
            lines.append(formation())
            lines.append(f"move {rng.choice([8, 10])} 0")
    return "\n".join(lines) + "\n"
