"""The arena: footprints against the room's walls and the world's obstacles, continuous in time.

A robot must keep its whole footprint inside the room and at least the margin away from every
wall and every obstacle while that obstacle is present (world events make obstacles appear and
disappear). Distances are signed for the room: positive inside, 0 touching or crossing a wall,
negative once the footprint is wholly outside. For obstacles, 0 means touching or overlapping.

The same machinery as robot–robot clearance: per-window boxes against the shapes' extents as a
broad phase, exact box–segment distances on the samples, the interval bound and bisection in
between (obstacles stand still, so only the robot's own speed bound counts).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from choreolang.verify.broadphase import WindowBoxes, window_starts
from choreolang.verify.continuous import (
    Pending,
    Points,
    Windows,
    conflict_windows,
    refine,
    scan_rows,
)
from choreolang.verify.footprint import Array, box_corners, box_segment_distance, points_in_polygon
from choreolang.verify.samples import Fleet

if TYPE_CHECKING:
    from choreolang.world import World

ROOM = "room"
_PRESENCE_TOL_S = 1e-6  # the time grid merges samples closer than this


@dataclass(frozen=True, eq=False)
class Shape:
    """A room outline or an obstacle, ready for the vectorised distance functions."""

    name: str
    kind: str  # "room", "polygon" or "polyline"
    segments: Array  # (E, 4): x0, y0, x1, y1
    polygon: Array | None  # (K, 2) for the room and polygon obstacles
    presence: tuple[tuple[float, float], ...]
    height_m: float = math.inf  # the walls' or the obstacle's height

    def present(self, t: Array) -> Array:
        """Whether the shape is there at times `t`."""
        out = np.zeros(np.shape(t), dtype=bool)
        for lo, hi in self.presence:
            out |= (t >= lo - _PRESENCE_TOL_S) & (t <= hi + _PRESENCE_TOL_S)
        return out

    def distance(self, x: Array, y: Array, c: Array, s: Array, hl: Array, hw: Array) -> Array:
        """Signed distance of footprints to this shape (see the module docstring)."""
        d = np.full(np.broadcast(x, hl).shape, np.inf)
        for x0, y0, x1, y1 in self.segments:
            d = np.minimum(d, box_segment_distance(x, y, c, s, hl, hw, x0, y0, x1, y1))
        if self.kind == "polygon":
            assert self.polygon is not None
            corners = box_corners(x, y, c, s, hl, hw)
            inside = points_in_polygon(corners[..., 0], corners[..., 1], self.polygon).any(axis=-1)
            vx, vy = self.polygon[0]
            px = c * (vx - x) + s * (vy - y)
            py = c * (vy - y) - s * (vx - x)
            inside |= (np.abs(px) <= hl) & (np.abs(py) <= hw)
            d = np.where(inside, 0.0, d)
        elif self.kind == ROOM:
            assert self.polygon is not None
            outside = ~points_in_polygon(x, y, self.polygon)
            d = np.where(outside, -d, d)
        return d


def world_shapes(world: World) -> list[Shape]:
    """The room (first, when there is one) and every obstacle of `world`."""
    shapes: list[Shape] = []
    if world.room is not None:
        outline = np.array(world.room.outline, dtype=float)
        shapes.append(
            Shape(
                ROOM,
                ROOM,
                _segments(world.room.segments),
                outline,
                ((0.0, math.inf),),
                world.room.wall_height_m,
            )
        )
    for obstacle in world.obstacles:
        shapes.append(
            Shape(
                obstacle.name,
                "polygon" if obstacle.closed else "polyline",
                _segments(obstacle.segments),
                np.array(obstacle.points, dtype=float) if obstacle.closed else None,
                world.presence_s(obstacle.name),
                obstacle.height_m,
            )
        )
    return shapes


def _segments(segments: tuple[tuple[tuple[float, float], tuple[float, float]], ...]) -> Array:
    return np.array([[p[0], p[1], q[0], q[1]] for p, q in segments], dtype=float).reshape(-1, 4)


@dataclass(frozen=True, eq=False)
class ArenaFindings:
    """Violations: windows whose items index (robot, shape) pairs."""

    shapes: tuple[Shape, ...]
    item_robot: Array
    item_shape: Array
    windows: Windows


class ArenaOracle:
    """Distances of (robot, shape) items at arbitrary times, and the robots' rate bounds."""

    def __init__(
        self, fleet: Fleet, shapes: list[Shape], item_robot: Array, item_shape: Array
    ) -> None:
        self.fleet, self.shapes = fleet, shapes
        self.item_robot, self.item_shape = item_robot, item_shape
        self.accel_table = fleet.lin_accel + fleet.rot_accel

    def __call__(self, items: Array, times: Array) -> tuple[Array, Array]:
        """(distance, bound on its rate of change) of each item at its time."""
        fleet = self.fleet
        robot, shape = self.item_robot[items], self.item_shape[items]
        x, y, c, s, _, v, w = fleet.states_at(robot, times)
        d = np.full(len(items), np.inf)
        for k in np.unique(shape):
            rows = shape == k
            hl, hw = fleet.half_length[robot[rows]], fleet.half_width[robot[rows]]
            dk = self.shapes[k].distance(x[rows], y[rows], c[rows], s[rows], hl, hw)
            d[rows] = np.where(self.shapes[k].present(times[rows]), dk, np.inf)
        return d, fleet.point_speeds(robot, v, w)

    def accel(self, items: Array, t_a: Array, t_b: Array) -> Array:
        """Bound on how fast the robot's point speed changes over [t_a, t_b]."""
        return self.fleet.interval_max(self.accel_table, self.item_robot[items], t_a, t_b)


def window_ranges(n_samples: int, boxes: WindowBoxes) -> tuple[Array, Array]:
    """(first, last) sample index of every window of `boxes`."""
    starts = window_starts(n_samples, boxes.samples_per_window)
    return starts, np.minimum(starts + boxes.samples_per_window, n_samples - 1)


def centres_outside(fleet: Fleet, starts: Array, shape: Shape) -> Array | None:
    """For the room: (robots, windows) whether the robot's centre is outside it at the window's
    first sample (for `touching`); None for an obstacle."""
    if shape.kind != ROOM:
        return None
    assert shape.polygon is not None
    out: Array = ~points_in_polygon(fleet.x[:, starts], fleet.y[:, starts], shape.polygon)
    return out


def touching(
    boxes: WindowBoxes, margin_m: float, shape: Shape, room_centre_out: Array | None
) -> Array:
    """(robots, windows) mask of boxes that come within the margin of the shape."""
    x0, y0 = boxes.x_min - margin_m, boxes.y_min - margin_m
    x1, y1 = boxes.x_max + margin_m, boxes.y_max + margin_m
    hit = np.zeros(x0.shape, dtype=bool)
    if shape.kind != ROOM:
        sx = np.r_[shape.segments[:, 0], shape.segments[:, 2]]
        sy = np.r_[shape.segments[:, 1], shape.segments[:, 3]]
        near: Array = (x0 <= sx.max()) & (x1 >= sx.min()) & (y0 <= sy.max()) & (y1 >= sy.min())
        return near
    # A wall matters where it crosses the box: its extent overlaps and its line passes through.
    cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    hx, hy = 0.5 * (x1 - x0), 0.5 * (y1 - y0)
    for ax, ay, bx, by in shape.segments:
        near = (x0 <= max(ax, bx)) & (x1 >= min(ax, bx)) & (y0 <= max(ay, by)) & (y1 >= min(ay, by))
        nx, ny = ay - by, bx - ax
        near &= np.abs(nx * (cx - ax) + ny * (cy - ay)) <= hx * abs(nx) + hy * abs(ny)
        hit |= near
    if room_centre_out is not None:
        hit |= room_centre_out  # wholly outside the room: no wall nearby, and still wrong
    return hit


def check_arena(
    fleet: Fleet,
    world: World,
    boxes: WindowBoxes,
    margin_m: float,
    tol_m: float,
    merge_gap_s: float,
) -> ArenaFindings:
    """Every robot against the room and the obstacles of `world` over the whole show."""
    shapes = world_shapes(world)
    m = len(fleet.t)
    starts, ends = window_ranges(m, boxes)
    columns = np.arange(boxes.samples_per_window + 1)
    robots_all: list[Array] = []
    shapes_all: list[Array] = []
    points, pending = Points(), Pending()
    item_base = 0
    point_speed, point_accel = fleet.point_rates()
    for k, shape in enumerate(shapes):
        mask = touching(boxes, margin_m, shape, centres_outside(fleet, starts, shape))
        in_time = np.zeros(len(starts), dtype=bool)
        for lo, hi in shape.presence:
            in_time |= (fleet.t[ends] >= lo - _PRESENCE_TOL_S) & (
                fleet.t[starts] <= hi + _PRESENCE_TOL_S
            )
        mask &= in_time[None, :]
        robot, window = np.nonzero(mask)
        if not len(robot):
            continue
        used = np.unique(robot)
        item_of_robot = np.full(fleet.n_robots, -1, dtype=np.int64)
        item_of_robot[used] = item_base + np.arange(len(used))
        robots_all.append(used)
        shapes_all.append(np.full(len(used), k, dtype=np.int64))
        item_base += len(used)

        sample = np.minimum(starts[window][:, None] + columns[None, :], m - 1)
        ri = robot[:, None]
        hl, hw = fleet.half_length[ri], fleet.half_width[ri]
        t = fleet.t[sample]
        d = shape.distance(
            fleet.x[ri, sample],
            fleet.y[ri, sample],
            fleet.cos[ri, sample],
            fleet.sin[ri, sample],
            hl,
            hw,
        )
        present = shape.present(t)
        d = np.where(present, d, np.inf)
        f = point_speed[ri, sample]
        if m > 1:
            interval = np.minimum(sample[:, :-1], m - 2)
            accel = point_accel[ri, interval]
            interval_present = shape.present(0.5 * (t[:, :-1] + t[:, 1:]))
        else:
            accel = np.zeros((len(robot), 0))
            interval_present = None
        exact = np.ones_like(present)
        scan_rows(
            item_of_robot[robot],
            t,
            d,
            exact,
            f,
            accel,
            margin_m,
            tol_m,
            points,
            pending,
            interval_present,
        )

    item_robot = np.concatenate(robots_all) if robots_all else np.zeros(0, np.int64)
    item_shape = np.concatenate(shapes_all) if shapes_all else np.zeros(0, np.int64)
    oracle = ArenaOracle(fleet, shapes, item_robot, item_shape)
    refine(pending, oracle, margin_m, tol_m, points)
    windows = conflict_windows(points, oracle, margin_m, tol_m, merge_gap_s)
    return ArenaFindings(tuple(shapes), item_robot, item_shape, windows)
