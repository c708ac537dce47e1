"""Simulator benchmark: speed against real time, LIDAR throughput, and IR-SIM side by side.

    .venv/bin/python benchmarks/bench_sim.py [--irsim-python PATH] [--repeats N] [--until S]
        [--speed-only] [--fleet-repeats N]

Prints, on the machine printed first:

0. Formation keeping on Listings 7.1 and 7.2 in the thesis's room, control at 10 Hz: the
   largest pair error (formation.max_pair_error_m) of the `tracking` and the `thesis`
   controller on the same plan and world, on the ideal unicycle and with 0.3 s actuator lag
   and noise, and their ratio (targets: tracking ≤ 0.03 m ideal, ≤ 0.06 m with lag).
1. Listing 6.3 with its row gap widened to 2.0 m (4 robots, 256-ray LIDARs at 10 Hz, control at
   10 Hz) in examples/worlds/sim-thesis-6.3-wide.toml: simulated seconds per wall second of the
   stepping loop alone (best of N; target ≥ 200×) with the robots' runtimes in this process
   (`SimConfig.workers` = 1) and shared with one worker process (= 2), run side by side, with
   the ratio of their wall times (median and spread over the N pairs) and the worker's
   start-up; and where a step's time goes (workers = 1) — in the
   robots' own runtime (`choreo_runtime`, what every robot runs) and in the simulator (the
   instrumentation's own cost, measured on an empty function, on a row of its own).
2. 50 robots with LIDARs (a 5 × 10 `grid`, rows 2.6 m apart, 1.6 m spacing, driving a gentle
   S) in a 60 × 40 m hall (target ≥ 5×), with workers = 1 and 2 side by side as in 1.
3. Ray casting: rays per second, and scans per second (cast + the layered scans the
   runtimes get, `Scan.layered`; and, for comparison, cast + the full 10 cm layered clouds
   a real 3D LIDAR would give, `Scan.clouds`), for 4 and for 50 robots.
4. IR-SIM (PyPI `ir-sim`) on the equivalent world — the same hall, 4 differential-drive robots
   of the same footprint, 256-beam LIDARs, 10 Hz — replaying the commands of run 1, and the
   ratio of the two speeds. IR-SIM runs in its own venv (default /tmp/irsim-venv/bin/python;
   make one with `python3 -m venv /tmp/irsim-venv && /tmp/irsim-venv/bin/pip install
   ir-sim`); without it this part says so and is skipped.

The scenarios are compiled with choreolang.compiler.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "runtime"))

from _machine import machine  # noqa: E402
from choreo_runtime import load_plan  # noqa: E402
from choreo_runtime.robot import RobotRuntime  # noqa: E402

from choreolang.sim import SimConfig, Simulation  # noqa: E402
from choreolang.sim.lidar import (  # noqa: E402
    LidarConfig,
    Segments,
    cast,
    footprint_segments,
    polyline_segments,
)
from choreolang.sim.workers import cores  # noqa: E402
from choreolang.world import load_world, parse_world  # noqa: E402

HALL_6_3 = ROOT / "examples" / "worlds" / "sim-thesis-6.3-wide.toml"
FLEET_HALL = """
version = 1
name = "bench-fleet-hall"
[room]
outline = [[0, 0], [60, 0], [60, 40], [0, 40]]
[start]
x_m = 15.0
y_m = 20.0
"""


def row(label: str, figure: str, note: str = "") -> None:
    print(f"  {label:<52} {figure:>12}  {note}".rstrip())


def compile_text(text: str, name: str):
    """The plan of scenario `text` from the compiler. Verifier findings (V codes: the robots'
    slots come too close) are printed, not fatal: the benchmark measures speed, and the
    simulator reports what happens."""
    from choreolang import timeline
    from choreolang.compiler import compile_program
    from choreolang.pipeline import check_bytes

    checked = check_bytes(name, text.encode())
    fatal = [d for d in checked.diagnostics if d.is_error and not d.code.startswith("V")]
    if fatal or checked.program is None:
        raise SystemExit(f"{name} does not check: {fatal}")
    found = sorted({d.code for d in checked.diagnostics if d.is_error})
    if found:
        print(f"  ({name}: choreo check reports {', '.join(found)}; simulated all the same)")
    show, _ = timeline.build(checked.program)
    result = compile_program(checked.source, checked.program, show)
    if result.plan is None:
        raise SystemExit(f"{name} does not compile: {result.diagnostics}")
    return load_plan(result.plan)


def listing_6_3_wide():
    text = (ROOT / "examples" / "thesis-6.3.choreo").read_text()
    text = text.replace("square R1,R2;R3,R4 1.2 1;1", "square R1,R2;R3,R4 2.0 1;1")
    text = text.replace("R1;R3 1.2 0", "R1;R3 2.0 0").replace("R2;R4 1.2 0", "R2;R4 2.0 0")
    return compile_text(text, "thesis-6.3 (row gap 2.0 m)"), "compiled"


def fleet_50():
    rows = [",".join(f"R{r * 10 + c + 1}" for c in range(10)) for r in range(5)]
    text = (
        "robots " + " ".join(f"R{i}" for i in range(1, 51)) + "\n"
        "grid " + ";".join(rows) + " 2.6 1.6\n"
        "move 6 0\nmove 8 15\nmove 8 -15\nmove 6 0\n"
    )
    return compile_text(text, "grid of 50"), "compiled"


def bench_formation() -> None:
    from choreolang.sim import ActuatorConfig, simulate

    print("0. Formation keeping, formation.max_pair_error_m (thesis room, 10 Hz control):")
    room = load_world("thesis-room")
    lagging = SimConfig(actuators=ActuatorConfig(lag_s=0.3, noise=True))
    for example in ("thesis-7.1", "thesis-7.2"):
        plan = compile_text((ROOT / "examples" / f"{example}.choreo").read_text(), example)
        how = "compiled"
        for label, config in (("ideal unicycle", None), ("0.3 s lag + noise", lagging)):
            errors = {}
            notes = []
            for controller in ("tracking", "thesis"):
                m = simulate(plan, room, controller=controller, seed=1, config=config).metrics
                errors[controller] = m["formation"]["max_pair_error_m"]
                if m["collisions"]:
                    notes.append(f"{controller}: {len(m['collisions'])} contact(s)")
            ratio = errors["thesis"] / errors["tracking"]
            row(
                f"{example} ({how}), {label}",
                f"{errors['tracking']:.4f} m",
                f"thesis {errors['thesis']:.3f} m — thesis/tracking {ratio:.0f}× "
                + "; ".join(notes),
            )


def with_and_without_workers(
    plan, world, repeats: int, until_s: float | None = None, target: str = ""
):
    """Runs with workers = 1 and = 2 side by side (alternating, `repeats` pairs), printed: the
    best speed of each, the time to start the worker, hand it its runtimes and get them back
    (and how many steps this process took alone before the worker was up), and the ratio
    of the stepping loops' wall times per pair (median, min–max: the machine's noise). The
    best workers = 1 speed and its last simulation."""
    speeds: dict[int, list[float]] = {1: [], 2: []}
    setup, handed, ratios, sim1 = [], [], [], None
    for _ in range(repeats):
        walls = {}
        for workers in (1, 2):
            sim = Simulation(plan, world, seed=1, config=SimConfig(workers=workers))
            sim.run(until_s=until_s)
            speeds[workers].append(sim.t_s / sim.wall_time_s)
            walls[workers] = sim.wall_time_s
            if workers == 1:
                sim1 = sim
            else:
                setup.append(sim.workers_wall_time_s)
                handed.append(
                    sim.step_index if sim.workers_from_step is None else sim.workers_from_step
                )
        ratios.append(walls[2] / walls[1])
    for workers in (1, 2):
        note = "the robots in this process" if workers == 1 else "main + 1 worker process"
        row(
            f"simulated / wall time of the stepping loop, workers={workers}",
            f"{max(speeds[workers]):.1f}×",
            f"(best of {repeats}{target if workers == 1 else ''}) {note}, "
            f"{sim1.t_s:.1f} s simulated",
        )
    row(
        "  workers=2: spawning, handing over, runtimes back",
        f"{np.median(setup):.3f} s",
        f"(median of {repeats}; not in the loop's time; steps here until the worker is up:"
        f" {np.median(handed):.0f})",
    )
    row(
        "  wall time workers=2 / workers=1 (loop)",
        f"{np.median(ratios):.2f}",
        f"(median; {min(ratios):.2f}–{max(ratios):.2f} over {repeats} side-by-side pairs)",
    )
    return max(speeds[1]), sim1


class Timers:
    """Wall time spent in functions wrapped by `wrap` (patched into their owners until
    `restore`), by label, and their calls; counted only while `active`."""

    def __init__(self, active: bool = True) -> None:
        self.spent: collections.Counter[str] = collections.Counter()
        self.calls: collections.Counter[str] = collections.Counter()
        self.active = active
        self._patched: list[tuple] = []

    def patch(self, owner, name: str, value) -> None:
        """Put `value` in place of `owner.name` until `restore`."""
        self._patched.append((owner, name, getattr(owner, name)))
        setattr(owner, name, value)

    def wrap(self, owner, name: str, label) -> None:
        """Time `owner.name` as `label` (or `label(args)`, from the call's arguments)."""
        original = getattr(owner, name)
        label_of = label if callable(label) else (lambda args: label)

        def timed(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return original(*args, **kwargs)
            finally:
                if self.active:
                    key = label_of(args)
                    self.spent[key] += time.perf_counter() - t0
                    self.calls[key] += 1

        self.patch(owner, name, timed)

    def restore(self) -> None:
        for owner, name, original in reversed(self._patched):
            setattr(owner, name, original)
        self._patched.clear()


def breakdown(plan, world, until_s: float | None = None) -> dict[str, float]:
    """µs per control step spent in each part, from one instrumented run. Each wrapped call
    costs a little outside its own timer too (calling the wrapper, the timers themselves):
    that is measured on an empty function and given as "instrumentation", so that it does not
    count as the simulator's (with 50 robots the runtimes are called 5,000 times a step)."""
    import choreolang.sim.contacts as contacts
    import choreolang.sim.engine as engine
    import choreolang.sim.lidar as lidar

    timers = Timers()
    spent, calls = timers.spent, timers.calls

    class Empty:
        def call(self, *args):
            pass

    timers.wrap(Empty, "call", "empty")
    empty, n_empty = Empty(), 20_000
    t0 = time.perf_counter()
    for _ in range(n_empty):
        empty.call(1, 2)
    outside = (time.perf_counter() - t0 - spent.pop("empty")) / n_empty
    calls.pop("empty")
    timers.restore()

    for method in ("on_pose", "on_cloud", "step", "on_teammate_state", "on_sync_message"):
        timers.wrap(RobotRuntime, method, "runtime")
    timers.wrap(engine, "cast", "lidar: ray casting")
    timers.wrap(lidar.Scan, "layered", "lidar: layered scans")
    timers.wrap(contacts.ContactMonitor, "update", "contacts")
    timers.wrap(engine.Kinematics, "advance", "kinematics")
    timers.wrap(engine.Simulation, "step", "whole step")
    try:
        sim = Simulation(plan, world, seed=1)
        sim.run(until_s=until_s)
        # Contacts are worked out many periods at a time: the last ones when first read.
        t0 = time.perf_counter()
        _ = sim.contacts.contacts
        spent["contacts"] += time.perf_counter() - t0
    finally:
        timers.restore()
    steps = sim.step_index
    inner = sum(n for label, n in calls.items() if label != "whole step")
    spent["instrumentation (the timers themselves)"] = max(outside, 0.0) * inner
    return {label: seconds / steps * 1e6 for label, seconds in spent.items()}


def bench_speed(repeats: int, until_s: float | None = None) -> tuple:
    plan, how = listing_6_3_wide()
    world = load_world(HALL_6_3)
    part = "" if until_s is None else f", the first {until_s:g} s"
    print(
        f"1. Listing 6.3, row gap 2.0 m ({how}), {len(plan.roles)} robots, 256 rays, 10 Hz{part}:"
    )
    best, sim = with_and_without_workers(plan, world, repeats, until_s, "; target ≥ 200×")
    row("contacts", f"{len(sim.contact_list)}", "(workers=1)")
    parts = breakdown(plan, world, until_s)
    whole = parts.pop("whole step")
    runtime = parts.pop("runtime")
    row("one control step, all robots", f"{whole:.0f} µs", "(instrumented run)")
    row(
        "  in the robots' runtimes (choreo_runtime)",
        f"{runtime:.0f} µs",
        f"{100 * runtime / whole:.0f} % — the robots' own code",
    )
    for label, us in sorted(parts.items(), key=lambda kv: -kv[1]):
        row(f"  {label}", f"{us:.0f} µs", f"{100 * us / whole:.0f} %")
    rest = whole - runtime - sum(parts.values())
    row(
        "  the rest (messages, world, bookkeeping)", f"{rest:.0f} µs", f"{100 * rest / whole:.0f} %"
    )
    print_ceilings(whole, runtime, parts)
    return plan, world, sim, best


def print_ceilings(whole: float, runtime: float, parts: dict[str, float]) -> None:
    """The speeds a step of `whole` µs (instrumented; `runtime` µs of it in the robots'
    runtimes, `parts` the rest as `breakdown` gives it) cannot beat on this machine: with a
    simulator that cost nothing; with every core busy and nothing lost between processes; and
    with only what can run side by side within a step shared — the runtimes (each robot on
    its own) and the ray casting (its clouds arrive 0.3 s later), while kinematics, contacts
    and the rest come between one step's commands and the next step's inputs."""
    row(
        "ceiling if the simulator cost nothing",
        f"{1e5 / runtime:.0f}×",
        "(0.1 s per step / runtime time)",
    )
    n = cores()
    step = whole - parts["instrumentation (the timers themselves)"]
    row(
        f"ceiling with {n} cores busy, nothing lost between them",
        f"{n * 1e5 / step:.0f}×",
        f"({n} × 0.1 s / one step's work, {step:.0f} µs without the timers)",
    )
    shared = runtime + parts["lidar: ray casting"] + parts["lidar: layered scans"]
    row(
        f"  … with only runtimes and ray casting shared by {n}",
        f"{1e5 / (step - shared + shared / n):.0f}×",
        f"(0.1 s / ({step - shared:.0f} µs one after the other + {shared:.0f} µs / {n}))",
    )


def bench_fleet(repeats: int) -> None:
    plan, how = fleet_50()
    world = parse_world(FLEET_HALL)
    print(f"2. {len(plan.roles)} robots with LIDARs ({how}), 256 rays each, 10 Hz:")
    with_and_without_workers(plan, world, repeats, target="; target ≥ 5×")


def per_call(make, reps: int) -> float:
    """Seconds per call of `make()`, over `reps` calls."""
    t0 = time.perf_counter()
    for _ in range(reps):
        make()
    return (time.perf_counter() - t0) / reps


def bench_rays() -> None:
    print("3. Ray casting (cast, then 10 cm layers up to the 2 m walls):")
    config = LidarConfig()
    room = polyline_segments(np.array([[0, 0], [60, 0], [60, 40], [0, 40]], float), 2.0, True)
    for n in (4, 50):
        rng = np.random.default_rng(n)
        poses = np.column_stack(
            [rng.uniform(10, 50, n), rng.uniform(10, 30, n), rng.uniform(-3, 3, n)]
        )
        if n == 4:
            poses[:, 0] = [10, 11.5, 10, 11.5]
            poses[:, 1] = [20, 20, 18, 18]
        bodies = footprint_segments(poses, np.full(n, 1.2), np.full(n, 0.6), np.full(n, 1.0))
        segments = Segments.concat([room, bodies])
        reps = 300 if n == 4 else 30
        cast(poses, segments, config).clouds()
        t0 = time.perf_counter()
        for _ in range(reps):
            scan = cast(poses, segments, config)
        t_cast = (time.perf_counter() - t0) / reps

        t_layered = per_call(scan.layered, reps)
        t_clouds = per_call(scan.clouds, reps)
        rays = n * config.rays
        row(
            f"{n} robots × {config.rays} rays, {len(segments)} segments: rays / s",
            f"{rays / t_cast / 1e6:.2f} M",
            f"({t_cast * 1e3:.2f} ms per scan of all robots)",
        )
        row(
            f"{n} robots: scans / s, layered (what runtimes get)",
            f"{1 / (t_cast + t_layered):.0f}",
            f"(layered scans {t_layered * 1e3:.2f} ms)",
        )
        row(
            f"{n} robots: scans / s, full layered clouds",
            f"{1 / (t_cast + t_clouds):.0f}",
            f"(clouds {t_clouds * 1e3:.2f} ms, {scan.clouds()[0].shape[0]} points each)",
        )


IRSIM_WORLD = """world:
  height: {height}
  width: {width}
  step_time: 0.1
  sample_time: 0.1
  offset: [0, 0]
  collision_mode: 'unobstructed'
  control_mode: 'auto'
robot:
  - number: {n}
    distribution: {{name: 'manual'}}
    kinematics: {{name: 'diff'}}
    shape: {{name: 'rectangle', length: {length}, width: {width_r}}}
    state: {states}
    sensors:
      - name: 'lidar2d'
        range_min: 0
        range_max: 30
        angle_range: 6.283185307
        number: 256
        noise: False
obstacle:
  - shape: {{name: 'linestring', vertices: {outline}}}
    state: [0, 0, 0]
"""


def bench_irsim(python: str, plan, world, sim, ours: float) -> None:
    print("4. IR-SIM on the equivalent world (same hall, 4 differential-drive robots, 256 beams):")
    if not Path(python).exists():
        row(
            "IR-SIM",
            "skipped",
            f"(no {python}: python3 -m venv /tmp/irsim-venv && "
            "/tmp/irsim-venv/bin/pip install ir-sim)",
        )
        return
    data = sim.trace.arrays()
    commands = data["commands"]
    start = data["poses"][0]
    outline = [list(p) for p in world.room.outline] + [list(world.room.outline[0])]
    xs = [p[0] for p in outline]
    ys = [p[1] for p in outline]
    spec = plan.robots[plan.roles[0]]
    text = IRSIM_WORLD.format(
        height=max(ys),
        width=max(xs),
        n=len(plan.roles),
        length=spec.length_m,
        width_r=spec.width_m,
        states=json.dumps([[float(v) for v in s] for s in start]),
        outline=json.dumps(outline),
    )
    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "world.yaml").write_text(text)
        np.save(Path(tmp) / "commands.npy", commands)
        steps = len(commands)
        env = dict(os.environ, MPLBACKEND="Agg")
        done = subprocess.run(
            [
                python,
                str(ROOT / "benchmarks" / "irsim_replay.py"),
                str(Path(tmp) / "world.yaml"),
                str(Path(tmp) / "commands.npy"),
                str(steps),
            ],
            capture_output=True,
            text=True,
            env=env,
            check=False,
        )
    if done.returncode != 0:
        row("IR-SIM", "failed", done.stderr.strip().splitlines()[-1] if done.stderr else "")
        return
    result = json.loads(done.stdout.strip().splitlines()[-1])
    theirs = result["sim_s"] / result["wall_s"]
    version = (
        subprocess.run(
            [python, "-c", "import irsim; print(irsim.__version__)"],
            capture_output=True,
            text=True,
            env=env,
            check=False,
        )
        .stdout.strip()
        .splitlines()[-1:]
    )  # IR-SIM prints backend warnings on import
    row(
        f"IR-SIM {' '.join(version)}: simulated / wall time (commands replayed)",
        f"{theirs:.0f}×",
        f"({result['steps']} steps, {result['beams']} beams per step; no controllers)",
    )
    row(
        "choreo (4 full robot runtimes) / IR-SIM",
        f"{ours / theirs:.2f}×",
        "(same run, same machine)",
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--irsim-python", default="/tmp/irsim-venv/bin/python")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument(
        "--until",
        type=float,
        default=None,
        metavar="S",
        help="run 1 (and the IR-SIM replay) only to simulated time S (the robots driving)",
    )
    parser.add_argument("--speed-only", action="store_true", help="run 1 alone")
    parser.add_argument(
        "--fleet-repeats",
        type=int,
        default=2,
        metavar="N",
        help="side-by-side pairs (workers = 1 and 2) of run 2 (default 2)",
    )
    args = parser.parse_args()
    print(f"machine: {machine()}")
    if args.speed_only:
        bench_speed(args.repeats, args.until)
        return
    bench_formation()
    plan, world, sim, ours = bench_speed(args.repeats, args.until)
    bench_fleet(args.fleet_repeats)
    bench_rays()
    bench_irsim(args.irsim_python, plan, world, sim, ours)


if __name__ == "__main__":
    main()
