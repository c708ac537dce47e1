"""Replay recorded velocity commands in IR-SIM (PyPI `ir-sim`), headless, and time its loop.

Run by benchmarks/bench_sim.py with the Python of a venv that has ir-sim installed:

    IRSIM_PYTHON benchmarks/irsim_replay.py WORLD.yaml COMMANDS.npy STEPS

COMMANDS.npy is (T, R, 2) of (v, ω) per control step; the world file defines R differential-
drive robots with their LIDARs. Prints one JSON line: steps, simulated seconds, wall seconds
of the stepping loop, and the beams cast per scan.
"""

from __future__ import annotations

import json
import sys
import time

import irsim
import numpy as np


def main() -> None:
    world, commands_path, steps = sys.argv[1], sys.argv[2], int(sys.argv[3])
    commands = np.load(commands_path)
    env = irsim.make(world, display=False, headless=True, log_level="ERROR")
    robots = list(range(commands.shape[1]))
    step_time = float(env.step_time)
    n = min(steps, len(commands))
    env.step([c.reshape(2, 1) for c in commands[0]], action_id=robots)  # warm up
    began = time.perf_counter()
    for k in range(1, n):
        env.step([c.reshape(2, 1) for c in commands[k]], action_id=robots)
    wall = time.perf_counter() - began
    beams = sum(
        sensor.number for robot in env.robot_list for sensor in getattr(robot, "sensors", [])
    )
    print(
        json.dumps({"steps": n - 1, "sim_s": (n - 1) * step_time, "wall_s": wall, "beams": beams})
    )
    env.end(0)


if __name__ == "__main__":
    main()
