"""Plan evaluation throughput: 1,024 robots (a 32 × 32 grid) on a 10-minute plan at 10 Hz.

Prints how long sealing and loading the plan take, how fast the vectorised evaluator produces
every slot state at 10 Hz for the whole show, and what one scalar `slot_pose` call costs (what
a robot pays per control step).

    .venv/bin/python benchmarks/bench_plan.py [--robots-per-side 32] [--minutes 10]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "runtime"), str(ROOT / "tests" / "runtime")]

from _machine import machine  # noqa: E402
from choreo_runtime import canonical_bytes, load_plan, seal_plan  # noqa: E402
from plan_fixtures import (  # noqa: E402
    ExactPath,
    plan_content,
    sample_leader,
    segment,
    trapezoid_speed,
)


def grid_content(per_side: int, minutes: float, spacing_m: float = 1.0) -> dict:
    """One leader driving loops of clothoid corners, a per_side² grid of robots behind it."""
    half_width = (per_side - 1) / 2 * spacing_m
    radius = half_width + 2.0  # inner robots never reverse
    kappa = 1.0 / radius
    ramp = 4.0
    corner = [(ramp, 0.0, kappa), (math.pi / 2 / kappa - ramp, kappa, kappa), (ramp, kappa, 0.0)]
    duration_s = minutes * 60.0
    v = 0.5
    distance = v * duration_s * 0.98
    pieces = []
    while sum(p[0] for p in pieces) < distance:
        pieces += [(20.0, 0.0, 0.0), *corner]
    path = ExactPath(pieces, tail_m=10.0, step_m=5e-4)
    samples = sample_leader(path, trapezoid_speed(distance, v, 0.5), duration_s)
    assignments = {}
    for row in range(per_side):
        for col in range(per_side):
            offset = (0.5 + row * spacing_m, half_width - col * spacing_m)
            assignments[f"R{row * per_side + col + 1}"] = [segment(0.0, duration_s, offset)]
    return plan_content({"L0": samples}, assignments, duration_s)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots-per-side", type=int, default=32)
    parser.add_argument("--minutes", type=float, default=10.0)
    args = parser.parse_args()

    print(f"machine: {machine()}")
    content = grid_content(args.robots_per_side, args.minutes)
    n_robots = len(content["assignments"])
    n_samples = len(content["leaders"][0]["samples"])
    print(
        f"plan: {n_robots} robots, {content['duration']:.0f} s, one leader with {n_samples} samples"
    )

    t0 = time.perf_counter()
    sealed = seal_plan(content)
    data = canonical_bytes(sealed)
    t_seal = time.perf_counter() - t0
    print(f"seal_plan + canonical_bytes: {t_seal:.3f} s, {len(data) / 1e6:.2f} MB")

    t0 = time.perf_counter()
    plan = load_plan(data)
    t_load = time.perf_counter() - t0
    print(f"load_plan (parse, digest, validate, prepare): {t_load:.3f} s")

    ts = np.arange(0.0, plan.duration, 0.1)
    t0 = time.perf_counter()
    peak_speed = 0.0
    for role in plan.roles:
        states = plan.slot_states(role, ts)
        peak_speed = max(peak_speed, float(np.abs(states[:, 3]).max()))
    t_vec = time.perf_counter() - t0
    evaluations = len(ts) * n_robots
    print(
        f"slot_states, every robot at 10 Hz over the show: {t_vec:.3f} s for "
        f"{evaluations:,} slot states ({evaluations / t_vec / 1e6:.2f} M/s; "
        f"peak slot speed {peak_speed:.3f} m/s)"
    )

    rng = np.random.default_rng(0)
    times = rng.uniform(0.0, plan.duration, 20000).tolist()
    roles = [plan.roles[i] for i in rng.integers(0, n_robots, len(times))]
    t0 = time.perf_counter()
    for role, t in zip(roles, times, strict=True):
        plan.slot_pose(role, t)
    t_scalar = (time.perf_counter() - t0) / len(times)
    t0 = time.perf_counter()
    for role, t in zip(roles, times, strict=True):
        plan.slot_state(role, t)
    t_state = (time.perf_counter() - t0) / len(times)
    print(
        f"scalar slot_pose: {t_scalar * 1e6:.2f} µs per call; "
        f"slot_state (pose + twist): {t_state * 1e6:.2f} µs per call"
    )


if __name__ == "__main__":
    main()
