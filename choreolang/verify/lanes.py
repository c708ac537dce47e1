"""Stops the robots' own safety would make: walls and obstacles in their stop lanes.

The runtime (`choreo_runtime.safety`) stops a robot whose stop lane — as wide as the robot plus
`side_margin_m` on each side, as long as the stop distance at its speed, bent along the path it
is about to drive — holds a LIDAR point, and a stopped robot holds the whole formation until
the way is clear (docs/runtime.md, "Formation hold"). A wall never clears: a plan that drives a
robot's stop lane into a wall or a standing obstacle freezes the show there, although every
footprint keeps the verifier's margin (a straight 0.12 m beside a wall, a move that ends 0.8 m
in front of one). This stage predicts those stops from the plan, with the runtime's own code:
`SafetyMonitor`'s stop distances, `lane_distances` and `lane_curvatures`.

The robot is taken to be near its slot, at the verifier's samples (10 Hz, the runtime's rate):
the walls and obstacles present then are sampled every `POINT_SPACING_M` along their segments
(what a LIDAR sees of them: 256 rays put points about 5 cm apart at 2 m), cropped to the
runtime's crop square and tested in the lanes while the slot moves (`|v| ≥ 1 mm/s`: the
runtime only holds back motion; a stop ahead counts for forward motion, one behind for
reversing). Following is not exact, and the runtime decides on the larger of commanded and
measured speed, which runs above the slot's while the robot catches up with it: a stop is
predicted where something is nearer than the stop distance at the slot's speed plus
`SPEED_SLACK_M_S`, plus `POSITION_SLACK_M`, and the lanes are that much wider too. A raised
flag stays raised until the lane is clear at the release distance, so one such moment is
enough to freeze the show; the model is the raise alone (a flag raised while the slot stands
or turns on the spot is not predicted).

Not reported: stops for an obstacle that a world event removes later (the formation waits for
the removal, as the world's author scripted), shapes lower than the runtime's `min_height_m`
(its LIDAR points are cut as floor). Only the windows whose footprint box comes within the
lanes' reach of a shape are examined (the arena's broad phase, `arena.touching`), and of a
shape only the points within that reach of the window's box, so robots far from every wall
cost nothing. The prediction uses the runtime's default `SafetyConfig`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from choreolang.verify.arena import (
    ROOM,
    Shape,
    centres_outside,
    touching,
    window_ranges,
    world_shapes,
)
from choreolang.verify.broadphase import WindowBoxes
from choreolang.verify.continuous import MERGE_GAP_S
from choreolang.verify.footprint import Array
from choreolang.verify.samples import Fleet

if TYPE_CHECKING:
    from choreo_runtime.safety import SafetyConfig, SafetyMonitor

    from choreolang.world import World

POINT_SPACING_M = 0.025
"""Spacing of the points sampled along walls and obstacles."""
SPEED_SLACK_M_S = 0.12
"""How much faster than its slot a robot may be driving when it decides (module docstring).
`benchmarks/bench_lane_stops.py` drives a robot at a box in the simulator (ideal unicycle,
tracking follower): it froze where its slot kept up to 0.03 m (at 0.4 m/s), 0.10 m (0.7 m/s)
and 0.13 m (1.0 m/s) beyond the stop distance; with this slack and `POSITION_SLACK_M` the
prediction allows 0.10, 0.135 and 0.17 m. With 0.3 s actuator lag the robots lag their slots
and stop later still (tests/test_verify_lanes.py checks cases just inside the line)."""
POSITION_SLACK_M = 0.02
"""How far off its slot (ahead, or sideways) a robot may be when it decides."""


@dataclass(frozen=True)
class LaneStop:
    """A stretch of plan time during which `robot`'s stop lane holds part of a wall (`shape`
    None) or of the named obstacle while it moves: the robot would stop at `t_start_s`."""

    robot: str
    shape: str | None
    t_start_s: float
    t_end_s: float
    ahead_m: float
    """At `t_start_s`: how far the shape is from the bumper along the lane (0: beside it)."""
    beside_m: float | None
    """When beside (`ahead_m` 0): the free gap between the footprint's side and the shape."""
    side_margin_m: float
    """How far beyond the robot's sides its lanes reach (the runtime's `side_margin_m`)."""
    limit_m: float
    """The stop distance at the slot's speed at `t_start_s` ..."""
    threshold_m: float
    """... and what counted: that at `SPEED_SLACK_M_S` more, plus `POSITION_SLACK_M`."""
    speed_m_s: float
    """The slot's speed at `t_start_s` (signed)."""
    short_m: float
    """At worst over the stretch: how much nearer than the threshold the shape came (how much
    farther the path must keep from it; for a shape beside the robot, sideways)."""
    forward: bool
    """Ahead of a robot driving forward (else behind one reversing)."""
    pose: tuple[float, float, float]
    """The slot's world pose at `t_start_s`."""


def predict_lane_stops(
    fleet: Fleet, world: World, boxes: WindowBoxes, config: SafetyConfig | None = None
) -> list[LaneStop]:
    """Every predicted stop of a robot of `fleet` for a wall or an obstacle of `world`, by
    time; `boxes` are the fleet's window boxes (module docstring)."""
    # the robots' safety is imported here: only a world with walls or obstacles needs it
    from choreo_runtime.robot import lane_curvature_at, lane_curvatures, lane_reach_m
    from choreo_runtime.safety import SafetyConfig, SafetyMonitor, lane_distances

    cfg = config or SafetyConfig()
    plan, t = fleet.plan, fleet.t
    starts, ends = window_ranges(len(t), boxes)
    h = cfg.crop_half_size_m
    side_m = cfg.side_margin_m + POSITION_SLACK_M
    robots: dict[int, tuple[SafetyMonitor, list[float]]] = {}
    reach_m = _reach_m(fleet, cfg)
    found: list[LaneStop] = []
    for shape in world_shapes(world):
        if shape.height_m < cfg.min_height_m:
            continue  # below the LIDAR's height band: the runtime never sees it
        points = _points(shape)
        mask = touching(boxes, reach_m, shape, centres_outside(fleet, starts, shape))
        for robot, window in zip(*np.nonzero(mask), strict=True):
            i, w = int(robot), int(window)
            near = points[
                (points[:, 0] >= boxes.x_min[i, w] - reach_m)
                & (points[:, 0] <= boxes.x_max[i, w] + reach_m)
                & (points[:, 1] >= boxes.y_min[i, w] - reach_m)
                & (points[:, 1] <= boxes.y_max[i, w] + reach_m)
            ]
            if not len(near):
                continue
            if i not in robots:
                monitor = SafetyMonitor.of(plan.robots[fleet.roles[i]], cfg)
                table = lane_curvatures(plan, fleet.roles[i], lane_reach_m(monitor)).tolist()
                robots[i] = (monitor, table)
            monitor, kappas = robots[i]
            for k in range(int(starts[w]), int(ends[w]) + 1):
                c, sn = float(fleet.cos[i, k]), float(fleet.sin[i, k])
                v = float(fleet.vx[i, k]) * c + float(fleet.vy[i, k]) * sn  # signed speed
                if abs(v) < 1e-3 or not _stays(shape, float(t[k])):
                    continue
                dx, dy = near[:, 0] - fleet.x[i, k], near[:, 1] - fleet.y[i, k]
                px, py = c * dx + sn * dy, c * dy - sn * dx
                crop = (np.abs(px) <= h) & (np.abs(py) <= h)
                if not crop.any():
                    continue
                lane = np.column_stack((px[crop], py[crop]))
                kappa = lane_curvature_at(kappas, float(t[k]))
                front, rear = lane_distances(lane, monitor.length_m, monitor.width_m, side_m, kappa)
                ahead = front if v > 0.0 else rear
                stop = monitor.limit_front if v > 0.0 else monitor.limit_rear
                threshold = stop(abs(v) + SPEED_SLACK_M_S) + POSITION_SLACK_M
                if ahead < threshold:
                    beside = _beside_m(lane, monitor) if ahead == 0.0 else None
                    short = threshold - ahead if beside is None else side_m - beside
                    pose = (float(fleet.x[i, k]), float(fleet.y[i, k]), math.atan2(sn, c))
                    at = LaneStop(
                        fleet.roles[i],
                        None if shape.kind == ROOM else shape.name,
                        float(t[k]),
                        float(t[k]),
                        ahead,
                        beside,
                        cfg.side_margin_m,
                        stop(abs(v)),
                        threshold,
                        v,
                        short,
                        v > 0.0,
                        pose,
                    )
                    _add(found, at)
    found.sort(key=lambda f: (f.t_start_s, f.robot, f.shape or ""))
    return found


def _points(shape: Shape) -> Array:
    parts = []
    for x0, y0, x1, y1 in shape.segments:
        n = max(1, math.ceil(math.hypot(x1 - x0, y1 - y0) / POINT_SPACING_M))
        f = np.linspace(0.0, 1.0, n + 1)
        parts.append(np.column_stack((x0 + f * (x1 - x0), y0 + f * (y1 - y0))))
    return np.concatenate(parts) if parts else np.empty((0, 2))


def _stays(shape: Shape, t_s: float) -> bool:
    """Whether `shape` is there at `t_s` and stays for good (no world event removes it)."""
    return any(lo - 1e-6 <= t_s <= hi + 1e-6 and hi == math.inf for lo, hi in shape.presence)


def _reach_m(fleet: Fleet, cfg: SafetyConfig) -> float:
    """How far from a robot's centre (which its window box holds) any of its lanes' points
    can be: ahead the release distance at its top speed (a raised flag's lanes are no longer)
    or at its slot's peak speed with the slack, whichever is more, beyond the bumper; sideways
    the widened side margin and the outer corners' sweep (at most the half length). Never
    beyond the crop square."""
    from choreo_runtime.safety import SafetyMonitor

    reach = 0.0
    for i, role in enumerate(fleet.roles):
        monitor = SafetyMonitor.of(fleet.plan.robots[role], cfg)
        fastest = max(monitor.v_max_m_s, float(fleet.peaks[i, 0, 0]) + SPEED_SLACK_M_S)
        ahead = max(monitor.limit_front(fastest), monitor.limit_rear(fastest))
        ahead += cfg.release_margin_m + POSITION_SLACK_M
        hl, hw = 0.5 * monitor.length_m, 0.5 * monitor.width_m
        reach = max(reach, math.hypot(hl + ahead, hw + cfg.side_margin_m + POSITION_SLACK_M + hl))
    return float(min(reach, cfg.crop_half_size_m * math.sqrt(2.0)))


def _beside_m(lane: Array, monitor: SafetyMonitor) -> float:
    """The free gap between the robot's sides and the nearest of `lane`'s points beside it."""
    hl, hw = 0.5 * monitor.length_m, 0.5 * monitor.width_m
    alongside = np.abs(lane[:, 0]) <= hl
    if not alongside.any():
        return 0.0
    return float(max(float(np.min(np.abs(lane[alongside, 1]))) - hw, 0.0))


def _add(found: list[LaneStop], stop: LaneStop) -> None:
    """Record `stop` (one sample), joining it to the last stop of its robot and shape when that
    ended less than `MERGE_GAP_S` before (windows share their boundary samples)."""
    for j in range(len(found) - 1, -1, -1):
        last = found[j]
        if last.robot == stop.robot and last.shape == stop.shape:
            short = max(last.short_m, stop.short_m)
            if last.t_start_s <= stop.t_start_s <= last.t_end_s:
                found[j] = replace(last, short_m=short)
                return
            if 0.0 < stop.t_start_s - last.t_end_s <= MERGE_GAP_S:
                found[j] = replace(last, t_end_s=stop.t_start_s, short_m=short)
                return
            break
    found.append(stop)
