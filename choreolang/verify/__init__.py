"""The verifier: collisions, infeasibility and leaving the arena, predicted before anything moves.

`verify_plan(plan)` checks a sealed plan (design §2: the stage after the compiler):

* robot–robot clearance between footprints (each model's rectangle posed at its slot), at least
  `margin_m` apart, continuous in time (`clearance`, `continuous`, `broadphase`);
* with a world (`choreolang.world`), every footprint inside the room and clear of every
  obstacle while it is present (`arena`);
* with a world, every stop the robots' own safety would make for a wall or an obstacle in
  its stop lane (`lanes`: a stop holds the formation, and a wall never clears);
* every robot's peak speed, turn rate and accelerations against its limits (`feasibility`).

Findings become diagnostics pointing at the instructions behind them (`diagnose`), and the
same data goes into the report (`report`: PNG plots and JSON, `choreo check --report DIR`).
Distances are guaranteed to `TOLERANCE_M`: a show reported clean keeps every pair at least
margin − 1 mm apart at every instant.
"""

from __future__ import annotations

import math
import time
from collections import defaultdict
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from choreo_runtime import Plan

from choreolang.ast import Program
from choreolang.diagnostics import Diagnostic, sort_key
from choreolang.source import SourceFile
from choreolang.verify.arena import ROOM, check_arena
from choreolang.verify.broadphase import window_boxes
from choreolang.verify.clearance import SAMPLES_PER_WINDOW, check_pairs
from choreolang.verify.continuous import MERGE_GAP_S
from choreolang.verify.diagnose import (
    MAX_REPORTED,
    Instructions,
    arena_diagnostic,
    conflict_diagnostic,
    lane_stop_diagnostic,
    limit_diagnostic,
    more_note,
    world_robot_diagnostic,
)
from choreolang.verify.feasibility import QUANTITIES, Peak, RobotFeasibility, feasibility
from choreolang.verify.footprint import Array
from choreolang.verify.lanes import LaneStop, predict_lane_stops
from choreolang.verify.samples import sample_fleet, time_grid

if TYPE_CHECKING:
    from choreolang.compiler import CompileResult
    from choreolang.world import World

__all__ = [
    "DEFAULT_MARGIN_M",
    "TOLERANCE_M",
    "ArenaViolation",
    "ClearanceSeries",
    "Conflict",
    "LaneStop",
    "Peak",
    "RobotFeasibility",
    "VerifyError",
    "VerifyResult",
    "VerifyStats",
    "verify_plan",
    "verify_stage",
]

DEFAULT_MARGIN_M = 0.10
"""Free distance required between footprints (and to walls and obstacles): tracking error room."""
SAMPLE_STEP_S = 0.1
"""The time grid (10 Hz, like the plan's leaders); what happens between samples is bounded."""
TOLERANCE_M = 1e-3
"""How far below the margin a distance can be and still pass: the resolution of the guarantee."""
SERIES_REACH_M = 0.5
"""The closest-pair series is exact wherever the closest pair is nearer than margin + this."""


class VerifyError(ValueError):
    """Options the verifier cannot work with (a negative margin, say)."""


@dataclass(frozen=True)
class Conflict:
    """Two robots closer than the margin: when, how close, and where (world frame)."""

    robot_a: str
    robot_b: str
    t_start_s: float
    t_end_s: float
    t_closest_s: float
    closest_m: float  # negative: the footprints overlap by that much
    pose_a: tuple[float, float, float]
    pose_b: tuple[float, float, float]
    cause: str  # "formation", "morph", "spin" or "paths"
    line_a: int | None
    line_b: int | None


@dataclass(frozen=True)
class ArenaViolation:
    """A robot too close to a wall (`obstacle` None) or to a named obstacle."""

    robot: str
    obstacle: str | None
    t_start_s: float
    t_end_s: float
    t_closest_s: float
    closest_m: float  # room: negative once wholly outside; obstacles: 0 touching or inside
    pose: tuple[float, float, float]
    line: int | None


@dataclass(frozen=True, eq=False)
class ClearanceSeries:
    """The closest-pair distance over the show: at every 0.1 s sample for small shows, every
    1 s for large ones (`t_s` says which).

    Exact wherever it is at most `exact_up_to_m`; above that it is an upper bound (the true
    closest pair is at least `exact_up_to_m` apart). `inf` where no pair came near at all.
    The conflicts themselves are found continuously in time, whatever the series' step.
    """

    t_s: Array
    closest_m: Array
    pairs: tuple[tuple[str, str] | None, ...]
    exact_up_to_m: float


@dataclass(frozen=True)
class VerifyStats:
    """What the verification cost: sizes and wall times, for benchmarks and curiosity."""

    robots: int
    samples: int
    candidate_windows: int
    refinements: int
    sample_s: float
    pairs_s: float
    arena_s: float
    total_s: float


@dataclass(frozen=True, eq=False)
class VerifyResult:
    """Everything the verifier found about one plan."""

    diagnostics: tuple[Diagnostic, ...]
    conflicts: tuple[Conflict, ...]
    clearance_series: ClearanceSeries
    feasibility: tuple[RobotFeasibility, ...]
    arena: tuple[ArenaViolation, ...]
    margin_m: float
    world: World | None
    stats: VerifyStats
    plan: Plan
    lane_stops: tuple[LaneStop, ...] = ()
    """Stops the robots' safety would make for walls and obstacles (those during an arena
    violation of the same robot and shape are left out: that is reported already)."""

    @property
    def has_errors(self) -> bool:
        """True when any diagnostic is an error."""
        return any(d.is_error for d in self.diagnostics)


def verify_plan(
    plan: Plan,
    *,
    margin_m: float = DEFAULT_MARGIN_M,
    world: World | None = None,
    source: SourceFile | None = None,
    program: Program | None = None,
    sample_step_s: float = SAMPLE_STEP_S,
) -> VerifyResult:
    """Verify a plan: clearance between robots, the arena (with `world`), feasibility.

    `source` and `program` (the scenario the plan was compiled from) let diagnostics point at
    instructions; without them they carry empty spans and name the lines in their notes.
    """
    if not (math.isfinite(margin_m) and margin_m >= 0.0):
        raise VerifyError(f"the margin must be a distance ≥ 0 m, got {margin_m!r}")
    if not (math.isfinite(sample_step_s) and 0.0 < sample_step_s <= SAMPLE_STEP_S):
        raise VerifyError(
            f"the sample step must be in (0, {SAMPLE_STEP_S}] s, got {sample_step_s!r}"
        )
    started = time.perf_counter()
    extra: tuple[float, ...] = ()
    if world is not None:
        extra = tuple(e.t_s for e in world.events)
    times = time_grid(plan, sample_step_s, extra)
    fleet = sample_fleet(plan, world, times)
    sampled = time.perf_counter()

    pairs = check_pairs(fleet, margin_m, TOLERANCE_M, margin_m + SERIES_REACH_M, MERGE_GAP_S)
    paired = time.perf_counter()
    instructions = Instructions(plan, source, program)
    roles = fleet.roles

    conflicts: list[Conflict] = []
    w = pairs.windows
    for k in range(len(w)):
        ia, ib = int(pairs.pair_a[w.item[k]]), int(pairs.pair_b[w.item[k]])
        a, b = roles[ia], roles[ib]
        t0, t1, tc, dc = (
            float(w.t_start[k]),
            float(w.t_end[k]),
            float(w.t_closest[k]),
            float(w.closest[k]),
        )
        xs, ys, _, _, th, _, _ = fleet.states_at(np.array([ia, ib]), np.array([tc, tc]))
        cause = instructions.cause(a, b, t0)
        run_a, run_b = instructions.executing(a, t0), instructions.executing(b, t0)
        conflicts.append(
            Conflict(
                a,
                b,
                t0,
                t1,
                tc,
                dc,
                (float(xs[0]), float(ys[0]), float(th[0])),
                (float(xs[1]), float(ys[1]), float(th[1])),
                cause.kind,
                run_a.line if run_a else None,
                run_b.line if run_b else None,
            )
        )
    conflicts.sort(key=lambda c: (c.t_start_s, c.robot_a, c.robot_b))

    violations: list[ArenaViolation] = []
    lane_stops: list[LaneStop] = []
    all_stops: list[LaneStop] = []
    if world is not None and (world.room is not None or world.obstacles):
        boxes = window_boxes(fleet, SAMPLES_PER_WINDOW)
        found = check_arena(fleet, world, boxes, margin_m, TOLERANCE_M, MERGE_GAP_S)
        w = found.windows
        for k in range(len(w)):
            robot = int(found.item_robot[w.item[k]])
            shape = found.shapes[int(found.item_shape[w.item[k]])]
            tc = float(w.t_closest[k])
            xs, ys, _, _, th, _, _ = fleet.states_at(np.array([robot]), np.array([tc]))
            run = instructions.executing(roles[robot], float(w.t_start[k]))
            violations.append(
                ArenaViolation(
                    roles[robot],
                    None if shape.kind == ROOM else shape.name,
                    float(w.t_start[k]),
                    float(w.t_end[k]),
                    tc,
                    float(w.closest[k]),
                    (float(xs[0]), float(ys[0]), float(th[0])),
                    run.line if run else None,
                )
            )
        violations.sort(key=lambda v: (v.t_start_s, v.robot, v.obstacle or ""))
        all_stops = predict_lane_stops(fleet, world, boxes)
        lane_stops = _not_violating(all_stops, violations)
    arena_done = time.perf_counter()

    peaks = feasibility(fleet)
    diagnostics = _diagnostics(
        instructions, conflicts, violations, lane_stops, all_stops, peaks, margin_m
    )
    if world is not None:
        from choreolang.world import WorldError  # loaded with the world

        try:
            world.check_robots(plan.roles)
        except WorldError as error:  # what `choreo simulate` refuses the world for
            diagnostics.append(world_robot_diagnostic(program, error))
    series = ClearanceSeries(
        t_s=pairs.series_t,
        closest_m=pairs.closest_m,
        pairs=tuple(
            (roles[int(pairs.pair_a[p])], roles[int(pairs.pair_b[p])]) if p >= 0 else None
            for p in pairs.closest_pair
        ),
        exact_up_to_m=pairs.reach_m,
    )
    stats = VerifyStats(
        robots=fleet.n_robots,
        samples=len(fleet.t),
        candidate_windows=pairs.candidate_windows,
        refinements=pairs.refinements,
        sample_s=sampled - started,
        pairs_s=paired - sampled,
        arena_s=arena_done - paired,
        total_s=time.perf_counter() - started,
    )
    return VerifyResult(
        diagnostics=tuple(sorted(diagnostics, key=sort_key)),
        conflicts=tuple(conflicts),
        clearance_series=series,
        feasibility=peaks,
        arena=tuple(violations),
        margin_m=margin_m,
        world=world,
        stats=stats,
        plan=plan,
        lane_stops=tuple(lane_stops),
    )


def verify_stage(
    source: SourceFile,
    program: Program,
    compiled: CompileResult,
    *,
    world: World | None = None,
    margin_m: float = DEFAULT_MARGIN_M,
) -> VerifyResult | None:
    """The verifier as a stage of `choreo check`: verify the plan the compiler made of this
    program; None when there is no plan."""
    from choreo_runtime import load_plan

    if compiled.plan is None or compiled.has_errors:
        return None
    plan = compiled.loaded if compiled.loaded is not None else load_plan(compiled.plan)
    return verify_plan(plan, margin_m=margin_m, world=world, source=source, program=program)


def _meets(stop: LaneStop, v: ArenaViolation) -> bool:
    """Whether `stop` is of the robot and shape of arena violation `v` and runs into it (its
    stretch of time reaches the violation's, give or take `MERGE_GAP_S`)."""
    return (
        v.robot == stop.robot
        and v.obstacle == stop.shape
        and v.t_start_s - MERGE_GAP_S <= stop.t_end_s
        and stop.t_start_s <= v.t_end_s + MERGE_GAP_S
    )


def _not_violating(stops: list[LaneStop], violations: list[ArenaViolation]) -> list[LaneStop]:
    """`stops` but those that run into an arena violation of the same robot and shape: one
    problem, reported once (V201/V202 says when the robot would already stop, `_stop_note`)."""
    return [stop for stop in stops if not any(_meets(stop, v) for v in violations)]


def _stop_note(v: ArenaViolation, stops: list[LaneStop]) -> str | None:
    """For a V201/V202: when its robot would already stop for the same wall or obstacle."""
    first = min((s for s in stops if _meets(s, v)), key=lambda s: s.t_start_s, default=None)
    if first is None or first.t_start_s >= v.t_start_s:
        return None
    what = "the wall" if v.obstacle is None else f"'{v.obstacle}'"
    return (
        f"{v.robot}'s stop lane already reaches {what} at t = {first.t_start_s:.1f} s: it would "
        "stop there and hold the formation (V203), so keep its path well clear"
    )


def _diagnostics(
    instructions: Instructions,
    conflicts: list[Conflict],
    violations: list[ArenaViolation],
    lane_stops: list[LaneStop],
    all_stops: list[LaneStop],
    peaks: tuple[RobotFeasibility, ...],
    margin_m: float,
) -> list[Diagnostic]:
    out: list[Diagnostic] = []
    shown = conflicts[:MAX_REPORTED]
    for k, c in enumerate(shown):
        d = conflict_diagnostic(
            instructions,
            c.robot_a,
            c.robot_b,
            c.t_start_s,
            c.t_end_s,
            c.t_closest_s,
            c.closest_m,
            margin_m,
            instructions.cause(c.robot_a, c.robot_b, c.t_start_s),
            ((c.pose_a[0], c.pose_a[1]), (c.pose_b[0], c.pose_b[1])),
        )
        if k == len(shown) - 1 and len(conflicts) > len(shown):
            extra = len(conflicts) - len(shown)
            d = _with_note(d, more_note(extra, "conflicts between robots"))
        out.append(d)
    shown_v = violations[:MAX_REPORTED]
    for k, v in enumerate(shown_v):
        d = arena_diagnostic(
            instructions,
            v.robot,
            v.obstacle,
            v.t_start_s,
            v.t_end_s,
            v.t_closest_s,
            v.closest_m,
            margin_m,
            (v.pose[0], v.pose[1]),
        )
        note = _stop_note(v, all_stops)
        if note is not None:
            d = _with_note(d, note)
        if k == len(shown_v) - 1 and len(violations) > len(shown_v):
            d = _with_note(d, more_note(len(violations) - len(shown_v), "robots in the arena"))
        out.append(d)

    shown_s = lane_stops[:MAX_REPORTED]
    for k, stop in enumerate(shown_s):
        d = lane_stop_diagnostic(instructions, stop)
        if k == len(shown_s) - 1 and len(lane_stops) > len(shown_s):
            d = _with_note(d, more_note(len(lane_stops) - len(shown_s), "predicted stops"))
        out.append(d)

    # One info per limit and instruction, naming every robot that exceeds it there.
    grouped: dict[tuple[str, int | None], list[tuple[str, float, float, float]]] = defaultdict(list)
    events = {}
    for robot in peaks:
        for quantity in robot.exceeded:
            peak = robot.peak(quantity)
            event = instructions.executing(robot.role, peak.t_s)
            key = (quantity, event.line if event else None)
            events[key] = event
            grouped[key].append((robot.role, peak.value, peak.limit, peak.t_s))
    for key in sorted(grouped, key=lambda k: (QUANTITIES.index(k[0]), k[1] or 0)):
        out.append(limit_diagnostic(instructions, key[0], events[key], grouped[key]))
    return out


def _with_note(d: Diagnostic, note: str) -> Diagnostic:
    from dataclasses import replace

    return replace(d, notes=(*d.notes, note))
