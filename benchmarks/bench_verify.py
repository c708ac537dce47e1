"""Verifier throughput: a `grid` of robots on a 10-minute show, 16 → 64 → 256 → 1,024 robots.

The show: the grid (rows 2.2 m apart, robots 1.4 m apart, sim2d footprints) widens to 1.8 m
spacing while it drives 40 m (a formation change), drives a long S of gentle turns, stops, every
robot spins 360° on the spot, and drives on to the end of the 10 minutes; in a 200 m hall with
two pillars beside the route, so that the arena check has walls and obstacles to look at. The
show is clean: every conflict-free verdict has to be earned sample by sample.

The plan is built with `seal_plan` directly (the compiler's output format, not the compiler).
For each size it prints the wall time of the whole verification (`verify_plan`: sampling,
broad and narrow phase, refinement, arena, feasibility, diagnostics) and its peak traced memory
(numpy's allocations included), and the process's peak RSS at the end. Targets for 1,024
robots: ≤ 10 s and ≤ 2 GiB.

    .venv/bin/python benchmarks/bench_verify.py [--sides 4 8 16 32] [--minutes 10]
"""

from __future__ import annotations

import argparse
import math
import resource
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "runtime"), str(ROOT / "tests" / "runtime")]

from _machine import machine  # noqa: E402
from choreo_runtime import load_plan, seal_plan, turn_duration_s  # noqa: E402
from plan_fixtures import (  # noqa: E402
    SIM2D,
    ExactPath,
    chained,
    sample_leader,
    segment,
    trapezoid_speed,
)

from choreolang.verify import verify_plan  # noqa: E402
from choreolang.world import parse_world  # noqa: E402

ROW_GAP_M = 2.2
SPACING_FROM_M = 1.4
SPACING_TO_M = 1.8
CRUISE_M_S = 0.7
ACCEL_M_S2 = 0.5
MORPH_M = 40.0
TURN_RADIUS_M = 90.0

HALL = """
version = 1
name = "hall"
[room]
outline = [[-100.0, -120.0], [560.0, -120.0], [560.0, 120.0], [-100.0, 120.0]]
[[obstacles]]
name = "pillar west"
polygon = [[100.0, 45.0], [101.0, 45.0], [101.0, 46.0], [100.0, 46.0]]
[[obstacles]]
name = "rope"
polyline = [[200.0, -60.0], [260.0, -60.0]]
"""


def route(total_m: float) -> list[tuple[float, float, float]]:
    """Straight, then S-curves of ±20° at TURN_RADIUS_M with clothoid ramps, straight to the end."""
    kappa = 1.0 / TURN_RADIUS_M
    ramp = 8.0
    arc = math.radians(20.0) / kappa - ramp
    pieces = [(MORPH_M + 20.0, 0.0, 0.0)]
    sign = 1.0
    while sum(p[0] for p in pieces) < total_m:
        k = sign * kappa
        pieces += [(ramp, 0.0, k), (arc, k, k), (ramp, k, 0.0), (30.0, 0.0, 0.0)]
        pieces += [(ramp, 0.0, -k), (arc, -k, -k), (ramp, -k, 0.0), (30.0, 0.0, 0.0)]
        sign = -sign
    return pieces


def grid_content(per_side: int, minutes: float) -> dict:
    """The show (see the module docstring) for a per_side × per_side grid."""
    duration_s = minutes * 60.0
    spin_s = math.ceil(turn_duration_s(2 * math.pi, math.pi, 2.0) * 1.1 * 10) / 10
    # Drive A for about 45 % of the show, rest and spin, drive B to the end.
    drive_s = 0.45 * duration_s
    d_a = CRUISE_M_S * (drive_s - CRUISE_M_S / ACCEL_M_S2)
    t_b = drive_s + 2.0 + spin_s + 2.0
    d_b = CRUISE_M_S * (duration_s - 1.0 - t_b - CRUISE_M_S / ACCEL_M_S2)
    path = ExactPath(route(d_a + d_b + 1.0), tail_m=10.0, step_m=5e-4)
    speed = chained(
        trapezoid_speed(d_a, CRUISE_M_S, ACCEL_M_S2),
        trapezoid_speed(d_b, CRUISE_M_S, ACCEL_M_S2, t_b),
    )
    samples = sample_leader(path, speed, duration_s)
    t_s = np.array(samples)[:, 0]
    s = np.array(samples)[:, 6]
    t_morph_end = float(np.interp(MORPH_M, s, t_s))
    t_spin = drive_s + 2.0
    assignments = {}
    spins = {}
    for row in range(per_side):
        for col in range(per_side):
            role = f"R{row * per_side + col + 1}"
            behind = 0.5 + row * ROW_GAP_M
            lateral = (per_side - 1) / 2 - col
            start, end = (behind, lateral * SPACING_FROM_M), (behind, lateral * SPACING_TO_M)
            assignments[role] = [
                segment(0.0, t_morph_end, start, end),
                segment(t_morph_end, duration_s, end),
            ]
            spins[role] = [{"t0": t_spin, "t1": t_spin + spin_s, "angle": 2 * math.pi}]
    return {
        "duration": duration_s,
        "robots": {role: dict(SIM2D) for role in assignments},
        "leaders": [{"id": "L0", "samples": samples}],
        "assignments": assignments,
        "spins": spins,
        "events": [],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--sides", type=int, nargs="+", default=[4, 8, 16, 32])
    parser.add_argument("--minutes", type=float, default=10.0)
    args = parser.parse_args()
    print(f"machine: {machine()}")
    world = parse_world(HALL, "hall")
    print(
        f"show: {args.minutes:g} min, grid rows {ROW_GAP_M} m apart, spacing {SPACING_FROM_M} → "
        f"{SPACING_TO_M} m, S-curves at r = {TURN_RADIUS_M:g} m, a 360° spin; world '{world.name}'"
    )
    print(
        f"{'robots':>7} {'samples':>8} {'pairs×windows':>14} {'refined':>8} {'sample s':>9} "
        f"{'pairs s':>8} {'arena s':>8} {'verify s':>9} {'peak MiB':>9} {'conflicts':>9} "
        f"{'min gap m':>9}"
    )
    for side in args.sides:
        plan = load_plan(seal_plan(grid_content(side, args.minutes)))
        started = time.perf_counter()
        result = verify_plan(plan, world=world)
        wall = time.perf_counter() - started
        tracemalloc.start()
        verify_plan(plan, world=world)
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        st = result.stats
        gap = float(np.min(result.clearance_series.closest_m))
        print(
            f"{st.robots:>7} {st.samples:>8} {st.candidate_windows:>14,} {st.refinements:>8,} "
            f"{st.sample_s:>9.2f} {st.pairs_s:>8.2f} {st.arena_s:>8.2f} {wall:>9.2f} "
            f"{peak / 2**20:>9.0f} {len(result.conflicts) + len(result.arena):>9} {gap:>9.3f}"
        )
        del plan, result
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"process peak RSS (plans, samples and all): {rss:.0f} MiB")


if __name__ == "__main__":
    main()
