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
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(ROOT / "runtime"), str(ROOT / "benchmarks")]

import bench_sim  # noqa: E402
from _machine import machine  # noqa: E402
from bench_sim import Timers  # noqa: E402
from choreo_runtime.robot import RobotRuntime  # noqa: E402

from choreolang.sim import SimConfig, Simulation, engine, workers  # noqa: E402


def run(plan, world, n_workers: int, from_step: int) -> tuple[dict[str, float], int]:
    """µs per step in each part over the steps from `from_step` on, and those steps."""
    timers = Timers(active=False)
    if n_workers == 1:
        for name in ("on_pose", "on_cloud", "on_teammate_state", "on_sync_message", "step"):
            timers.wrap(RobotRuntime, name, lambda args: f"robot {args[0].role}")
    else:
        timers.wrap(workers.WorkerPool, "send_step", "prepare and send the request")
        timers.wrap(workers.WorkerPool, "_receive_bytes", "wait for the worker's reply")
        timers.wrap(engine, "step_robots", "the main process's own robots")
    timers.wrap(engine.Simulation, "_scan", "ray casting (and layered scans)")
    original_step = engine.Simulation.step

    def step(sim: Simulation) -> None:
        timers.active = sim.step_index >= from_step
        original_step(sim)

    timers.patch(engine.Simulation, "step", step)
    timers.wrap(engine.Simulation, "step", "the whole step")
    timers.patch(workers, "HAND_OVER_AT_STEP", from_step)
    try:
        Simulation(plan, world, seed=1, config=SimConfig(workers=n_workers)).run()
    finally:
        timers.restore()
    steps = timers.calls["the whole step"]
    if not steps:
        sys.exit(f"bench_workers: the run ended before step {from_step} (--from-step)")
    return {label: seconds / steps * 1e6 for label, seconds in timers.spent.items()}, steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--from-step", type=int, default=300)
    args = parser.parse_args()
    if args.from_step < 0:
        parser.error(f"--from-step must be ≥ 0, got {args.from_step}")
    print(machine())
    plan, _ = bench_sim.listing_6_3_wide()
    world = bench_sim.load_world(bench_sim.HALL_6_3)
    for n in (1, 2):
        spent, steps = run(plan, world, n, args.from_step)
        where = "one process" if n == 1 else "main + 1 worker process"
        print(
            f"Listing 6.3 wide, {where}, µs per step over {steps} steps from step {args.from_step}:"
        )
        for label, us in sorted(spent.items()):
            print(f"  {label:<40} {us:8.0f}")


if __name__ == "__main__":
    main()
