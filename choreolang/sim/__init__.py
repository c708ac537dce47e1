"""The 2D simulator: a plan run by one `RobotRuntime` per robot — the code the robots run —
in a world with walls, obstacles, spectators, LIDARs, actuators and a network, at simulated
time, much faster than real time.

    result = simulate(load_plan("show.json"), load_world("thesis-room"), seed=1)
    result.metrics["formation"]["max_pair_error_m"]
    result.write("out/")            # metrics.json and the plots

Modules: `kinematics` (unicycle, lag, noise), `lidar` (ray casting, layered clouds),
`network` (delay, jitter, loss, duplication), `world_state` (the world as it changes),
`engine` (the loop), `metrics` (what `metrics.json` holds), `plots` (PNGs and the animation).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from choreo_runtime.plan import Plan

from choreolang.sim.engine import (
    ProgressCallback,
    SimConfig,
    Simulation,
    SimulationError,
    StepCallback,
)
from choreolang.sim.kinematics import ActuatorConfig
from choreolang.sim.lidar import LidarConfig
from choreolang.sim.network import NetworkConfig
from choreolang.world import World, open_floor

__all__ = [
    "ActuatorConfig",
    "LidarConfig",
    "NetworkConfig",
    "SimConfig",
    "SimResult",
    "Simulation",
    "SimulationError",
    "simulate",
]


@dataclass(frozen=True)
class SimResult:
    """A finished run: its metrics (the `metrics.json` content) and the simulation itself
    (its trace, world and runtimes) for plots and closer looks."""

    metrics: dict[str, Any]
    simulation: Simulation

    @property
    def collided(self) -> bool:
        """Whether any two bodies touched."""
        return bool(self.metrics["collisions"])

    @property
    def failures(self) -> list[str]:
        """Why the run failed, one line per reason (empty: it did not)."""
        out = []
        for c in self.metrics["collisions"]:
            early = " (show time: before the agreed start)" if c["t"] < 0 else ""
            out.append(
                f"collision at t = {c['t']} s{early}: {c['a']} and {c['b']} at {c['speed']} m/s"
            )
        for role, robot in self.metrics["robots"].items():
            if robot["error"]:
                out.append(f"{role} entered its error state: {robot['reason']}")
            elif not robot["started"]:
                out.append(f"{role} never started: {robot['reason'] or 'no start agreed'}")
            elif robot["mode"] != "running":
                out.append(f"{role} ended {robot['mode']}: {robot['reason']}")
        return out

    @property
    def ok(self) -> bool:
        """The run went through: no contact, every robot started and none failed."""
        return not self.failures

    def write(self, out_dir: str | os.PathLike[str], *, animation: bool = True) -> list[Path]:
        """Write metrics.json, the plots and (optionally) the animation into `out_dir`; the
        files written."""
        from choreolang.sim.plots import write_animation, write_plots

        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        metrics_path = out / "metrics.json"
        metrics_path.write_text(json.dumps(self.metrics, indent=2, ensure_ascii=False) + "\n")
        written = [metrics_path]
        written += write_plots(self.simulation, out)
        if animation:
            written.append(write_animation(self.simulation, out))
        return written


def simulate(
    plan: Plan,
    world: World | None = None,
    *,
    controller: str = "tracking",
    seed: int = 0,
    config: SimConfig | None = None,
    progress: ProgressCallback | None = None,
    on_step: StepCallback | None = None,
) -> SimResult:
    """Run `plan` in `world` (default: the open floor) with every robot's `controller`.

    Deterministic: the same plan, world, controller, seed and config give the same metrics
    (but for the wall time). Raises SimulationError for a setup that cannot run.
    """
    from choreolang.sim import metrics

    sim = Simulation(plan, world or open_floor(), controller=controller, seed=seed, config=config)
    sim.run(progress=progress, on_step=on_step)
    return SimResult(metrics.compute(sim), sim)
