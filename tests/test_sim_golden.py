"""The simulator's results pinned: fixed-seed runs of the golden plans in the example worlds,
compared with tests/golden/sim/runs.json (`pytest --update-golden` rewrites it; review the
diff). Speed work on the simulator and the runtime must leave every figure as it was.

Pinned per run: the metrics (but for the wall time and speedup) and a digest of the trace —
every control step's poses, commands, slots, plan times, modes and stop flags, rounded to
1e-9 so that the digest does not hang on the last bit of a sine — and the final poses.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from choreo_runtime.plan import Plan, load_plan

from choreolang.pipeline import check_bytes
from choreolang.sim import ActuatorConfig, SimConfig, simulate
from choreolang.world import load_world
from tests.compiler_support import plan_of

TESTS = Path(__file__).resolve().parent
WORLDS = TESTS.parent / "examples" / "worlds"
GOLDEN_RUNS = TESTS / "golden" / "sim" / "runs.json"

LAG_AND_NOISE = SimConfig(actuators=ActuatorConfig(lag_s=0.3, noise=True))

GRID_16 = "grid-of-16"
"""A 4 × 4 grid driving an S, compiled here (`grid_16_plan`): many teammates, most of them
beyond each robot's crop square — what the fleet benchmark stresses."""

# name → (golden plan, world ("": the open floor), controller, seed, config)
RUNS: dict[str, tuple[str, str, str, int, SimConfig | None]] = {
    "6.3-in-the-wide-hall": ("thesis-6.3", "sim-thesis-6.3-wide.toml", "tracking", 1, None),
    "7.1-box-on-path": ("thesis-7.1", "sim-box-on-path.toml", "tracking", 1, None),
    "7.1-spectator-crossing": ("thesis-7.1", "sim-spectator-crossing.toml", "tracking", 2, None),
    "7.1-lidar-dropout": ("thesis-7.1", "sim-lidar-dropout.toml", "tracking", 1, None),
    "7.1-thesis-follower": ("thesis-7.1", "thesis-room.toml", "thesis", 1, None),
    "7.2-lossy-network-lag-noise": (
        "thesis-7.2",
        "sim-lossy-network.toml",
        "tracking",
        3,
        LAG_AND_NOISE,
    ),
    "six-split-merge-open-floor": ("six-split-merge", "", "tracking", 4, None),
    "grid-of-16-open-floor": (GRID_16, "", "tracking", 5, None),
}


def trace_digest(arrays: dict[str, Any]) -> str:
    """sha256 of the trace's per-step arrays, rounded to 1e-9."""
    h = hashlib.sha256()
    for key in sorted(arrays):
        values = np.asarray(arrays[key])
        if values.dtype.kind == "f":
            values = np.round(values, 9) + 0.0  # + 0.0: −0.0 and 0.0 alike
        h.update(key.encode())
        h.update(str(values.shape).encode())
        h.update(np.ascontiguousarray(values).tobytes())
    return h.hexdigest()


def grid_16_plan() -> Plan:
    rows = ";".join(",".join(f"R{4 * r + c + 1}" for c in range(4)) for r in range(4))
    robots = " ".join(f"R{i}" for i in range(1, 17))
    text = f"robots {robots}\ngrid {rows} 2.6 1.6\nmove 4 0\nmove 6 20\nmove 4 -20\n"
    checked = check_bytes("grid-of-16.choreo", text.encode())
    assert not any(d.is_error for d in checked.diagnostics)
    return plan_of(text)


def summary(name: str, workers: int = 1, handed: list[int | None] | None = None) -> dict[str, Any]:
    """What is pinned of run `name`, simulated with `workers` processes (`SimConfig`; the
    step the workers began at is appended to `handed`)."""
    plan_name, world_name, controller, seed, config = RUNS[name]
    if workers != 1:
        config = dataclasses.replace(config or SimConfig(), workers=workers)
    if plan_name == GRID_16:
        plan = grid_16_plan()
    else:
        plan = load_plan(json.loads((TESTS / "golden" / f"{plan_name}.plan.json").read_text()))
    world = load_world(WORLDS / world_name) if world_name else None
    result = simulate(plan, world, controller=controller, seed=seed, config=config)
    metrics = dict(result.metrics)
    for key in ("wall_time_s", "speedup"):
        metrics.pop(key)
    sim = result.simulation
    if handed is not None:
        handed.append(sim.workers_from_step)
    return {
        "steps": sim.step_index,
        "done": sim.done_reason,
        "trace_sha256": trace_digest(sim.trace.arrays()),
        "final_poses": [[round(float(v), 9) for v in pose] for pose in sim.body.poses],
        "events": len(sim.trace.events),
        "metrics": metrics,
    }


@pytest.fixture(scope="module")
def pinned(request: pytest.FixtureRequest) -> dict[str, Any]:
    if request.config.getoption("--update-golden"):
        return {}
    assert GOLDEN_RUNS.exists(), f"{GOLDEN_RUNS} is missing: run pytest --update-golden"
    data: dict[str, Any] = json.loads(GOLDEN_RUNS.read_text())
    return data


@pytest.mark.parametrize("name", sorted(RUNS))
def test_a_fixed_seed_run_gives_the_pinned_results(name: str, pinned: dict[str, Any], request):
    actual = json.loads(json.dumps(summary(name)))  # tuples → lists, as in the file
    if request.config.getoption("--update-golden"):
        data = json.loads(GOLDEN_RUNS.read_text()) if GOLDEN_RUNS.exists() else {}
        data[name] = actual
        GOLDEN_RUNS.parent.mkdir(parents=True, exist_ok=True)
        text = json.dumps(dict(sorted(data.items())), indent=1, ensure_ascii=False)
        GOLDEN_RUNS.write_text(text + "\n", encoding="utf-8")
        return
    assert name in pinned, f"{name} is not in {GOLDEN_RUNS.name}: run pytest --update-golden"
    expected = pinned[name]
    # The metrics first: a difference there says more than a digest.
    assert actual["metrics"] == expected["metrics"]
    assert actual == expected
