"""Stops the robots' own safety would make: walls and obstacles in their stop lanes.

The runtime (`choreo_runtime.safety`) stops a robot whose stop lane — as wide as the robot plus
`side_margin_m` on each side, as long as the stop distance at its speed, bent along the path it
is about to drive — holds a LIDAR point, and a stopped robot holds the whole formation until
the way is clear (docs/runtime.md, "Formation hold"). A wall never clears: a plan that drives a
robot's stop lane into a wall or a standing obstacle freezes the show there, although every
footprint keeps the verifier's margin (a straight past a wall 0.12 m away, a corner that ends
0.8 m in front of one). This stage predicts those stops from the plan, with the runtime's own
code: `SafetyMonitor`'s stop distances, `lane_distances` and `lane_curvatures`.

The robot is taken to be on its slot, at the verifier's samples (10 Hz, the runtime's rate).
The walls and obstacles present at the time are sampled every `POINT_SPACING_M` along their
segments (what a LIDAR sees of them: 256 rays put points about 5 cm apart at 2 m), cropped to
the runtime's crop square and tested in the lanes while the slot moves (`|v| ≥ 1 mm/s`: the
runtime only holds back motion); a stop ahead counts for forward motion, one behind for
reversing. A stop is predicted when something is nearer than the stop distance plus `SLACK_M`
(the robot is not exactly on its slot). Only the windows whose footprint box comes within the
lanes' reach of a shape are examined (the arena's broad phase, `arena.touching`), so robots
far from every wall cost nothing. The prediction uses the runtime's default `SafetyConfig`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from choreo_runtime.robot import LANE_STEP_S, lane_curvatures, lane_reach_m
from choreo_runtime.safety import SafetyConfig, SafetyMonitor, lane_distances

from choreolang.verify.arena import ROOM, Shape, touching, world_shapes
from choreolang.verify.broadphase import WindowBoxes, window_starts
from choreolang.verify.footprint import Array, points_in_polygon
from choreolang.verify.samples import Fleet
from choreolang.world import World

POINT_SPACING_M = 0.025
"""Spacing of the points sampled along walls and obstacles."""
SLACK_M = 0.06
"""How much nearer than its slot's stop distance something may be before a stop is predicted:
the robot follows its slot to within the tracking error (up to 6 cm with 0.3 s actuator lag and
noise, docs/benchmarks.md), a little ahead of it or a little faster. In the simulator a robot
stopped for a box its slot kept 0.018 m beyond the stop distance, and drove past one kept
0.119 m beyond (tests/test_verify_lanes.py)."""
MERGE_GAP_S = 1.0
"""Stops of one robot for one shape less than this apart are reported as one."""


@dataclass(frozen=True)
class LaneStop:
    """A stretch of plan time during which `robot`'s stop lane holds part of a wall (`shape`
    None) or of the named obstacle while it moves: the robot would stop at `t_start_s`."""

    robot: str
    shape: str | None
    t_start_s: float
    t_end_s: float
    ahead_m: float
    """At `t_start_s`: how far the shape is from the bumper along the lane."""
    limit_m: float
    """... and the stop distance at the slot's speed then."""
    speed_m_s: float
    """The slot's speed at `t_start_s` (signed)."""
    forward: bool
    """Ahead of a robot driving forward (else behind one reversing)."""
    pose: tuple[float, float, float]
    """The slot's world pose at `t_start_s`."""


def _points(shape: Shape) -> Array:
    parts = []
    for x0, y0, x1, y1 in shape.segments:
        n = max(1, math.ceil(math.hypot(x1 - x0, y1 - y0) / POINT_SPACING_M))
        f = np.linspace(0.0, 1.0, n + 1)
        parts.append(np.column_stack((x0 + f * (x1 - x0), y0 + f * (y1 - y0))))
    return np.concatenate(parts) if parts else np.empty((0, 2))


def predict_lane_stops(
    fleet: Fleet, world: World, boxes: WindowBoxes, config: SafetyConfig | None = None
) -> list[LaneStop]:
    """Every predicted stop of a robot of `fleet` for a wall or an obstacle of `world`, by
    time; `boxes` are the fleet's window boxes (only the windows whose box comes within the
    lanes' reach of a shape are examined)."""
    cfg = config or SafetyConfig()
    shapes = world_shapes(world)
    plan, t = fleet.plan, fleet.t
    m = len(t)
    starts = window_starts(m, boxes.samples_per_window)
    ends = np.minimum(starts + boxes.samples_per_window, m - 1)
    h = cfg.crop_half_size_m
    # The signed speed and the heading of every slot at every sample.
    speed = fleet.vx * fleet.cos + fleet.vy * fleet.sin
    heading = np.arctan2(fleet.sin, fleet.cos)
    found: list[LaneStop] = []
    monitors: dict[int, tuple[SafetyMonitor, Array]] = {}
    reach_m = _reach_beyond_m(fleet, cfg)
    for shape in shapes:
        points = _points(shape)
        centre_out = None
        if shape.kind == ROOM:
            assert shape.polygon is not None
            centre_out = ~points_in_polygon(fleet.x[:, starts], fleet.y[:, starts], shape.polygon)
        mask = touching(boxes, reach_m, shape, centre_out)
        for robot, window in zip(*np.nonzero(mask), strict=True):
            i = int(robot)
            if i not in monitors:
                monitors[i] = _monitor(fleet, i, cfg)
            monitor, kappas = monitors[i]
            spec = plan.robots[fleet.roles[i]]
            for k in range(int(starts[window]), int(ends[window]) + 1):
                v = float(speed[i, k])
                if abs(v) < 1e-3 or not shape.present(t[k : k + 1])[0]:
                    continue
                c, sn = float(fleet.cos[i, k]), float(fleet.sin[i, k])
                dx, dy = points[:, 0] - fleet.x[i, k], points[:, 1] - fleet.y[i, k]
                px, py = c * dx + sn * dy, c * dy - sn * dx
                crop = (np.abs(px) <= h) & (np.abs(py) <= h)
                if not crop.any():
                    continue
                kappa = float(kappas[min(round(float(t[k]) / LANE_STEP_S), len(kappas) - 1)])
                front, rear = lane_distances(
                    np.column_stack((px[crop], py[crop])),
                    spec.length_m,
                    spec.width_m,
                    cfg.side_margin_m,
                    kappa,
                )
                if v > 0.0 and front < monitor.limit_front(v) + SLACK_M:
                    _add(found, fleet, i, shape, k, front, monitor.limit_front(v), v, heading)
                elif v < 0.0 and rear < monitor.limit_rear(-v) + SLACK_M:
                    _add(found, fleet, i, shape, k, rear, monitor.limit_rear(-v), v, heading)
    found.sort(key=lambda f: (f.t_start_s, f.robot, f.shape or ""))
    return found


def _reach_beyond_m(fleet: Fleet, cfg: SafetyConfig) -> float:
    """How far beyond its footprint any robot's stop lanes can reach: ahead and behind the
    release distance at its top speed (a raised flag's lanes are no longer), sideways the
    side margin plus the outer corners' sweep (at most the half length); plus the slack."""
    reach = 0.0
    models = {
        (s.length_m, s.width_m, s.a_max_m_s2, s.v_max_m_s) for s in fleet.plan.robots.values()
    }
    for length, width, a_max, v_max in models:
        monitor = SafetyMonitor(length, width, a_max, cfg, v_max)
        ahead = max(monitor.limit_front(v_max), monitor.limit_rear(v_max)) + cfg.release_margin_m
        reach = max(reach, ahead, cfg.side_margin_m + 0.5 * length)
    return reach + SLACK_M


def _monitor(fleet: Fleet, robot: int, cfg: SafetyConfig) -> tuple[SafetyMonitor, Array]:
    """The runtime's safety monitor of `robot` and its table of lane curvatures."""
    role = fleet.roles[robot]
    spec = fleet.plan.robots[role]
    monitor = SafetyMonitor(spec.length_m, spec.width_m, spec.a_max_m_s2, cfg, spec.v_max_m_s)
    return monitor, lane_curvatures(fleet.plan, role, lane_reach_m(spec, monitor))


def _add(
    found: list[LaneStop],
    fleet: Fleet,
    robot: int,
    shape: Shape,
    k: int,
    ahead_m: float,
    limit_m: float,
    speed_m_s: float,
    heading: Array,
) -> None:
    """Record a stop at sample k, joining it to the last stop of the robot and shape when that
    ended less than `MERGE_GAP_S` before."""
    role = fleet.roles[robot]
    name = None if shape.kind == ROOM else shape.name
    t = float(fleet.t[k])
    for j in range(len(found) - 1, -1, -1):
        last = found[j]
        if last.robot == role and last.shape == name:
            if last.t_start_s <= t <= last.t_end_s:
                return  # windows share their boundary samples
            if 0.0 < t - last.t_end_s <= MERGE_GAP_S:
                found[j] = replace(last, t_end_s=t)
                return
            break
    pose = (float(fleet.x[robot, k]), float(fleet.y[robot, k]), float(heading[robot, k]))
    found.append(LaneStop(role, name, t, t, ahead_m, limit_m, speed_m_s, speed_m_s > 0.0, pose))
