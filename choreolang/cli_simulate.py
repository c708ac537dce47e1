"""`choreo simulate`: run a scenario or a plan in the 2D simulator, write metrics and plots."""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from typing import Any, Literal

EXIT_OK = 0
EXIT_FAILED = 1  # a collision, a robot that failed (error state, refused, never started), a
# simulation that could not go on (a worker process that died or stopped answering)
EXIT_USAGE = 2

CONTROLLERS = ("tracking", "thesis")
PROGRESS_AFTER_S = 60.0
"""Show a progress bar when the run is expected to last longer than this (simulated s)."""


def add_parser(commands: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register the `simulate` subcommand on the `choreo` subparsers."""
    simulate = commands.add_parser(
        "simulate",
        help="run a scenario or plan in the 2D simulator; exit 1 on a collision or failure",
        description="Run a scenario (.choreo, compiled first) or a plan (.json) on simulated "
        "robots — each one running the robots' own runtime — with LIDAR, obstacles, "
        "spectators and a network, much faster than real time. Writes DIR/metrics.json, "
        "DIR/paths.png, DIR/speeds.png and an animation. Exit 0: it ran and nothing collided; "
        "1: a collision, a robot that failed or a run that could not go on (a worker process "
        "died); 2: usage or input errors.",
    )
    simulate.add_argument("file", metavar="FILE|PLAN", help="a .choreo scenario or a plan .json")
    simulate.add_argument(
        "--world",
        metavar="W",
        help="world file (.toml) or a named world (thesis-room); default: an open floor",
    )
    simulate.add_argument("--out", metavar="DIR", required=True, help="output directory")
    simulate.add_argument(
        "--controller",
        choices=CONTROLLERS,
        default="tracking",
        help="the robots' follower (default: tracking)",
    )
    simulate.add_argument(
        "--seed", type=int, default=0, help="random seed, a whole number ≥ 0 (default: 0)"
    )
    simulate.add_argument(
        "--workers",
        metavar="N|auto",
        default="auto",
        help="processes stepping the robots' runtimes, with the same results as one: 1 steps "
        "them all in this process; auto (the default): for a run of 20,000 robot-steps or "
        "more (50 robots for 40 s) one more process per idle core, else 1",
    )
    simulate.add_argument(
        "--realtime",
        action="store_true",
        help="watch the run live in a window, at real time (needs a display)",
    )
    simulate.add_argument(
        "--animation",
        choices=("gif", "mp4", "none"),
        default="gif",
        help="animation to write (mp4 needs ffmpeg; default: gif)",
    )
    from choreolang.cli_lint import add_fleet_option

    add_fleet_option(simulate)
    simulate.set_defaults(handler=_run_simulate)


def _error(message: str) -> int:
    print(f"choreo: error: {message}", file=sys.stderr)
    return EXIT_USAGE


def parse_workers(text: str) -> int | Literal["auto"] | None:
    """`--workers`: a whole number ≥ 1 or "auto"; None for anything else."""
    if text.strip().lower() == "auto":
        return "auto"
    try:
        n = int(text)
    except ValueError:
        return None
    return n if n >= 1 else None


def has_display() -> bool:
    """Whether a live window can be opened here."""
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _load(path: str, fleet: str | None = None) -> Any:
    """The plan behind FILE (a plan .json, or a scenario compiled here with the models of the
    fleet file `fleet`); an int is an exit."""
    from choreo_runtime.plan import PlanError, load_plan

    if path.endswith(".json"):
        if fleet is not None:
            return _error("--fleet applies to a scenario: a plan carries its robots' models")
        try:
            return load_plan(path)
        except PlanError as error:
            return _error(f"cannot use plan: {error}")
        except OSError as error:
            return _error(f"cannot read '{path}': {error.strerror or error}")
    return _compile(path, fleet)


def _compile(path: str, fleet: str | None = None) -> Any:
    """Check and compile a scenario (the stages `choreo compile` runs); the plan or an exit."""
    from choreo_runtime.plan import PlanError, load_plan

    from choreolang.cli import _check_one, _emit, _read
    from choreolang.cli_lint import load_fleet_option
    from choreolang.render import FileReport

    models, fleet_report, fleet_ok = load_fleet_option(fleet)
    if not fleet_ok:
        return EXIT_USAGE
    if fleet_report is not None and fleet_report.diagnostics:
        _emit([fleet_report], "human", "auto", sys.stderr)
        if any(d.is_error for d in fleet_report.diagnostics):
            return EXIT_FAILED
    data = _read(path)
    if data is None:
        return EXIT_USAGE
    checked = _check_one(path, data, models=models)  # an internal error is an E001
    compiled = checked.compiled
    if checked.has_errors or compiled is None or compiled.plan is None:
        _emit([FileReport(checked.source, checked.diagnostics)], "human", "auto", sys.stderr)
        internal = any(d.code.startswith("E") for d in checked.diagnostics)
        return EXIT_USAGE if internal else EXIT_FAILED  # as `choreo compile`
    try:
        return load_plan(compiled.plan)
    except PlanError as error:
        return _error(f"the compiled plan was refused: {error}")


def _run_simulate(args: argparse.Namespace) -> int:
    from choreolang.world import WorldError, load_world, open_floor

    workers = parse_workers(args.workers)
    if workers is None:
        return _error(f"--workers must be a whole number ≥ 1 or 'auto', got {args.workers!r}")
    if args.realtime and not has_display():
        return _error(
            "--realtime needs a display (neither DISPLAY nor WAYLAND_DISPLAY is set); run "
            "without it and look at the plots and the animation it writes"
        )
    from choreolang.sim import plots

    if args.animation == "mp4" and not plots.has_ffmpeg():
        return _error(
            "--animation mp4 needs ffmpeg, which is not installed here (not on the PATH); "
            "use --animation gif (the default) or none"
        )
    plan = _load(args.file, args.fleet)
    if isinstance(plan, int):
        return plan
    try:
        world = load_world(args.world) if args.world else open_floor()
    except WorldError as error:
        return _error(str(error))
    from choreolang.sim import SimConfig, Simulation, SimulationError
    from choreolang.sim import metrics as sim_metrics

    try:
        config = SimConfig(workers=workers)
        sim = Simulation(plan, world, controller=args.controller, seed=args.seed, config=config)
    except SimulationError as error:
        return _error(str(error))
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        return _error(f"cannot create '{out}': {error.strerror or error}")
    try:
        on_step = _live(sim) if args.realtime else None
    except plots.NoWindow as error:
        return _error(f"--realtime: {error}; run without it and look at the plots it writes")
    try:
        with _progress(sim) as progress:
            sim.run(progress=progress, on_step=on_step)
    except SimulationError as error:  # a worker process failed: the run could not go on
        print(f"choreo: error: the simulation failed: {error}", file=sys.stderr)
        return EXIT_FAILED
    from choreolang.sim import SimResult

    result = SimResult(sim_metrics.compute(sim), sim)
    try:
        result.write(out, animation=False)
        animation = ""
        if args.animation != "none":
            written = plots.write_animation(sim, out, mp4=args.animation == "mp4")
            animation = f", {written.name}"
    except OSError as error:
        return _error(f"cannot write into '{out}': {error.strerror or error}")
    _summary(result, out, animation)
    return EXIT_OK if result.ok else EXIT_FAILED


def _live(sim: Any) -> Any:
    """A step callback that draws the run and keeps it at real time."""
    from choreolang.sim.plots import LiveView

    view = LiveView(sim)
    began = time.monotonic()

    def on_step(s: Any) -> None:
        if view.open:
            view.update(s)
        ahead = s.t_s - (time.monotonic() - began)
        if ahead > 0:
            time.sleep(ahead)

    return on_step


class _progress:
    """A rich progress bar on stderr for long runs (a context manager yielding the callback)."""

    def __init__(self, sim: Any) -> None:
        self.sim = sim
        self.bar: Any = None
        self.task: Any = None

    def __enter__(self) -> Any:
        if not sys.stderr.isatty() or self.sim.expected_duration_s() < PROGRESS_AFTER_S:
            return None
        from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

        self.bar = Progress(
            TextColumn("simulating"),
            BarColumn(),
            TextColumn("{task.completed:.0f}/{task.total:.0f} s"),
            TimeRemainingColumn(),
            transient=True,
        )
        self.bar.start()
        self.task = self.bar.add_task("sim", total=self.sim.expected_duration_s())

        def update(done_s: float, total_s: float) -> None:
            self.bar.update(self.task, completed=done_s, total=max(total_s, done_s))

        return update

    def __exit__(self, *exc: object) -> None:
        if self.bar is not None:
            self.bar.stop()


ENDINGS = {
    "overtime": "the robots had not settled {overtime:g} s after the plan's end",
    "refused": "a robot refused the plan",
    "did not start": "the robots did not all start",
}
"""Why a run ended, when not by settling (the run's `ended` in metrics.json)."""


def _ended(result: Any) -> str:
    """` (ended overtime: ...)` for a run that did not end by settling; else nothing."""
    reason = result.metrics["run"].get("ended")
    if reason == "settled":
        return ""
    why = ENDINGS.get(str(reason), "").format(overtime=result.simulation.config.max_overtime_s)
    return f" (ended {reason}: {why})" if why else f" (ended {reason})"


def _summary(result: Any, out: Path, animation: str) -> None:
    m = result.metrics
    f = m["formation"]
    clearance = ", ".join(
        f"{k} {v:.2f} m" for k, v in m["min_clearance_m"].items() if v is not None
    )
    robots_held = [h["robot"] for h in m["holds"]]
    holds = max((robots_held.count(r) for r in set(robots_held)), default=0)
    sim = result.simulation
    workers = len(sim.worker_pids)
    started = (
        f" (+ {sim.workers_wall_time_s:.2f} s to start and end {workers} worker process"
        f"{'es' if workers > 1 else ''})"
        if workers
        else ""
    )
    lines = [
        f"simulated {m['sim_time_s']:.1f} s{_ended(result)} in {m['wall_time_s']:.2f} s"
        f"{started} ({m['speedup']}× real time), {len(sim.roles)} robots, "
        f"{m['run']['controller']} controller",
        f"formation: max pair error {f['max_pair_error_m']} m, max slot error "
        f"{f['max_slot_error_m']} m, rms {f['rms_slot_error_m']} m",
        f"start skew {m['start_skew_s']} s; min clearance: {clearance or 'nothing near'}",
        f"{len(m['stops'])} stop(s), {holds} formation hold(s), "
        f"{len(m['collisions'])} collision(s)",
    ]
    lines += [f"FAILED: {reason}" for reason in result.failures]
    lines.append(f"wrote {out}/: metrics.json, paths.png, speeds.png" + animation)
    print("\n".join(lines))
