"""Where a step goes with one worker process, beside one process, on the same steps.

    .venv/bin/python benchmarks/bench_workers.py [--from-step N]

Listing 6.3 with its row gap widened to 2.0 m (bench_sim.py's run 1), run once in one process
and once with `workers=2` (the worker gets its robots at step N, default 300: the robots
driving). Prints, per control step from step N on, µs of wall time: in one process, each
robot's runtime calls (`on_pose`, `on_cloud`, `on_teammate_state`, `step`) and the whole step;
with the worker, the main process's parts — preparing and sending the request, its own
robots, the ray casting, waiting for the worker's reply (its `_receive_bytes`) — and the
whole step. The worker's share of a step is at least the main process's parallel part plus
its wait. The timers themselves cost a little (each part is wrapped).
"""

from __future__ import annotations

import argparse
import collections
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(ROOT / "runtime"), str(ROOT / "benchmarks")]

import bench_sim  # noqa: E402
from _machine import machine  # noqa: E402
from choreo_runtime.robot import RobotRuntime  # noqa: E402

from choreolang.sim import SimConfig, Simulation, engine, workers  # noqa: E402


def timed(owner, name, label, spent, counting):
    original = getattr(owner, name)

    def wrapper(*args, **kwargs):
        began = time.perf_counter()
        result = original(*args, **kwargs)
        if counting[0]:
            spent[label(args)] += time.perf_counter() - began
        return result

    setattr(owner, name, wrapper)
    return original


def run(plan, world, n_workers: int, from_step: int) -> tuple[collections.Counter, int]:
    spent: collections.Counter[str] = collections.Counter()
    counting = [False]
    steps = [0]
    patched = []

    def part(label):
        return lambda args: label

    if n_workers == 1:
        for name in ("on_pose", "on_cloud", "on_teammate_state", "on_sync_message", "step"):
            patched.append(
                (
                    RobotRuntime,
                    name,
                    timed(
                        RobotRuntime, name, lambda args: f"robot {args[0].role}", spent, counting
                    ),
                )
            )
    else:
        patched.append(
            (
                workers.WorkerPool,
                "send_step",
                timed(
                    workers.WorkerPool,
                    "send_step",
                    part("prepare and send the request"),
                    spent,
                    counting,
                ),
            )
        )
        patched.append(
            (
                workers.WorkerPool,
                "_receive_bytes",
                timed(
                    workers.WorkerPool,
                    "_receive_bytes",
                    part("wait for the worker's reply"),
                    spent,
                    counting,
                ),
            )
        )
        patched.append(
            (
                engine,
                "step_robots",
                timed(
                    engine, "step_robots", part("the main process's own robots"), spent, counting
                ),
            )
        )
    patched.append(
        (
            engine.Simulation,
            "_scan",
            timed(
                engine.Simulation, "_scan", part("ray casting (and layered scans)"), spent, counting
            ),
        )
    )
    original_step = engine.Simulation.step

    def step(self):
        counting[0] = self.step_index >= from_step
        began = time.perf_counter()
        original_step(self)
        if counting[0]:
            steps[0] += 1
            spent["the whole step"] += time.perf_counter() - began

    engine.Simulation.step = step
    saved = workers.HAND_OVER_AT_STEP
    workers.HAND_OVER_AT_STEP = from_step
    try:
        Simulation(plan, world, seed=1, config=SimConfig(workers=n_workers)).run()
    finally:
        workers.HAND_OVER_AT_STEP = saved
        engine.Simulation.step = original_step
        for owner, name, original in patched:
            setattr(owner, name, original)
    return spent, steps[0]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--from-step", type=int, default=300)
    args = parser.parse_args()
    print(machine())
    plan, _ = bench_sim.listing_6_3_wide()
    world = bench_sim.load_world(bench_sim.HALL_6_3)
    for n in (1, 2):
        spent, steps = run(plan, world, n, args.from_step)
        where = "one process" if n == 1 else "main + 1 worker process"
        print(
            f"Listing 6.3 wide, {where}, µs per step over {steps} steps from step {args.from_step}:"
        )
        for label, seconds in sorted(spent.items()):
            print(f"  {label:<40} {seconds / steps * 1e6:8.0f}")


if __name__ == "__main__":
    main()
