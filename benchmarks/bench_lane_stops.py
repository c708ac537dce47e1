"""Where the robots freeze in front of a box, and what V203's slack allows for it.

    .venv/bin/python benchmarks/bench_lane_stops.py [--speeds 0.4,0.7,1.0] [--steps 7]

One sim2d robot drives straight at a box 4.0 m ahead (tests/conftest.py's BOX_AHEAD world) at
each cruise speed; bisecting the length of its `move`, the simulator (the robots' own runtime,
ideal unicycle, and again with 0.3 s actuator lag and noise) finds the shortest move after
which the robot stops for good. Printed per speed: that boundary, the margin by which the slot
there kept beyond the stop distance at the slot's speed (what the robot really needed beyond
it), and V203's allowance at that speed — the stop distance at `SPEED_SLACK_M_S` more plus
`POSITION_SLACK_M`, minus the stop distance (choreolang/verify/lanes.py). The allowance must
exceed every needed margin: then every freeze is predicted.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(ROOT / "runtime")]

from _machine import machine  # noqa: E402
from choreo_runtime.safety import SafetyConfig, SafetyMonitor  # noqa: E402

from choreolang.sim import ActuatorConfig, SimConfig, simulate  # noqa: E402
from choreolang.verify.lanes import POSITION_SLACK_M, SPEED_SLACK_M_S  # noqa: E402
from choreolang.world import parse_world  # noqa: E402
from tests.compiler_support import plan_of  # noqa: E402
from tests.conftest import BOX_AHEAD  # noqa: E402

BOX_FRONT_X_M = 4.0


def scenario(length_m: float, speed: str) -> str:
    return f"robots R1\nrow R1 0 0\nspeed {speed}\nmove {length_m:.4f} 0\n"


def slot_margin_m(plan, world) -> float:
    """The least, while the slot moves, of (free distance from its bumper to the box − the
    stop distance at the slot's speed)."""
    spec = plan.robots["R1"]
    monitor = SafetyMonitor.of(spec, SafetyConfig())
    t = np.arange(0.0, plan.duration, 0.01)
    states = plan.slot_states("R1", t)
    x = np.asarray(world.to_world(states[:, 0], states[:, 1], states[:, 2])[0])
    free = BOX_FRONT_X_M - (x + 0.5 * spec.length_m)
    limit = np.array([monitor.limit_front(max(v, 0.0)) for v in states[:, 3]])
    return float(np.min(np.where(states[:, 3] > 1e-3, free - limit, np.inf)))


def frozen(length_m: float, speed: str, world, config: SimConfig | None) -> bool:
    stops = simulate(plan_of(scenario(length_m, speed)), world, seed=1, config=config)
    return any(not s["ended"] for s in stops.metrics["stops"])


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--speeds", default="0.4,0.7,1.0")
    parser.add_argument("--steps", type=int, default=7, help="bisection steps (1.2 m / 2^N)")
    args = parser.parse_args()
    print(f"machine: {machine()}")
    world = parse_world(BOX_AHEAD)
    lagged = SimConfig(actuators=ActuatorConfig(lag_s=0.3, noise=True))
    print(
        f"{'speed m/s':>9} {'actuators':>10} {'freezes from':>13} {'slot margin there':>18} "
        f"{'V203 allowance':>15}"
    )
    for speed in args.speeds.split(","):
        monitor = SafetyMonitor.of(plan_of(scenario(1.0, speed)).robots["R1"], SafetyConfig())
        v = float(speed)
        allowance = monitor.limit_front(v + SPEED_SLACK_M_S) + POSITION_SLACK_M
        allowance -= monitor.limit_front(v)
        for label, config in (("ideal", None), ("lag+noise", lagged)):
            lo, hi = 2.4, 3.6  # lo drives past, hi freezes
            if frozen(lo, speed, world, config):
                print(f"{speed:>9} {label:>10} {'already at ' + str(lo) + ' m':>13}")
                continue
            if not frozen(hi, speed, world, config):
                print(f"{speed:>9} {label:>10} {'not even at ' + str(hi) + ' m':>13}")
                continue
            for _ in range(args.steps):
                mid = 0.5 * (lo + hi)
                if frozen(mid, speed, world, config):
                    hi = mid
                else:
                    lo = mid
            margin = slot_margin_m(plan_of(scenario(hi, speed)), world)
            print(f"{speed:>9} {label:>10} {hi:>11.3f} m {margin:>16.3f} m {allowance:>13.3f} m")


if __name__ == "__main__":
    main()
