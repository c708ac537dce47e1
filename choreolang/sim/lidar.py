"""A 2D LIDAR by vectorised ray casting, extruded into layered clouds as the thesis did (§7.1).

Everything a LIDAR can see is a line segment with a height: the room's walls, the edges of the
obstacles, the spectators (polygons around their circles) and the other robots' footprints.
A robot never sees its own body (thesis: "no parts of the robot body are visible to the LIDAR
of the same robot").

One call casts the rays of every robot at once. Rather than testing every ray against every
segment, each segment is tested only against the rays inside the angle it subtends as seen
from the robot — a wall takes a quarter of the rays, a teammate ten metres away two or three —
so the work grows with what the rays actually cross, not with rays × segments. The nearest hit
per ray is kept per *height class*, and the cloud is extruded in layers 10 cm apart: a layer at
height z sees the nearest surface at least z tall. With the thesis's heights (robots and
obstacles 1 m, walls 2 m) this is the thesis's rule — the lower half of a wall appears only
where nothing stands in front of it, the upper half always.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from choreo_runtime.layered import LayeredScan
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

NO_OWNER = -1
"""`Segments.owner` of a segment that is no robot's body."""


@dataclass(frozen=True)
class LidarConfig:
    """The simulated LIDAR (defaults: the thesis's 2D simulator, design issue 7)."""

    rays: int = 256
    """Rays per revolution (the real LIDAR has 1024; the thesis's simulator used 256)."""
    rate_hz: float = 10.0
    """Scans per second."""
    latency_s: float = 0.3
    """How old a cloud is when it arrives (thesis §2: the LIDAR lags behind reality)."""
    range_max_m: float = 20.0
    """Hits farther than this are no hits."""
    range_min_m: float = 0.0
    """Hits nearer than this are no hits."""
    layer_step_m: float = 0.1
    """Vertical spacing of the extruded layers (thesis: 10 cm), from z = 0 up."""

    def __post_init__(self) -> None:
        if not (isinstance(self.rays, int) and self.rays >= 1):
            raise ValueError(f"lidar rays must be a positive integer, got {self.rays!r}")
        for name in ("rate_hz", "range_max_m", "layer_step_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"lidar {name} must be a positive number, got {value!r}")
        for name in ("latency_s", "range_min_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"lidar {name} must be a number ≥ 0, got {value!r}")

    @property
    def period_s(self) -> float:
        """Time between scans."""
        return 1.0 / self.rate_hz


@dataclass(frozen=True)
class Segments:
    """Line segments a LIDAR sees: (S, 2) start and end points, heights, and owners."""

    start: FloatArray
    end: FloatArray
    height_m: FloatArray
    owner: IntArray
    """Index of the robot whose body the segment is, or NO_OWNER."""
    facing: IntArray
    """+1: seen only from the left of start → end, −1: only from the right, 0: from both.
    The edges of a solid body face outwards; a ray from outside always meets a front face
    first, so back faces need no testing."""

    def __len__(self) -> int:
        return len(self.start)

    @staticmethod
    def empty() -> Segments:
        """No segments."""
        none = np.empty(0, np.int64)
        return Segments(np.empty((0, 2)), np.empty((0, 2)), np.empty(0), none, none)

    @staticmethod
    def concat(parts: Sequence[Segments]) -> Segments:
        """All segments of `parts`."""
        parts = [p for p in parts if len(p)]
        if not parts:
            return Segments.empty()
        return Segments(
            np.concatenate([p.start for p in parts]),
            np.concatenate([p.end for p in parts]),
            np.concatenate([p.height_m for p in parts]),
            np.concatenate([p.owner for p in parts]),
            np.concatenate([p.facing for p in parts]),
        )


def polyline_segments(
    points_xy: FloatArray,
    height_m: float,
    closed: bool,
    owner: int = NO_OWNER,
    solid: bool = False,
) -> Segments:
    """The segments of a polyline (closed: a polygon's edges) of (P, 2) points; `solid`: a
    closed polygon that is only ever seen from outside (an obstacle, a person, a robot)."""
    pts: FloatArray = np.asarray(points_xy, dtype=float).reshape(-1, 2)
    starts: FloatArray = pts if closed else pts[:-1]
    ends: FloatArray = np.roll(pts, -1, axis=0) if closed else pts[1:]
    n = len(starts)
    facing = 0
    if solid and closed:
        # Signed area (shoelace): counter-clockwise outlines have their outside on the right.
        area = float(np.sum(starts[:, 0] * ends[:, 1] - ends[:, 0] * starts[:, 1]))
        facing = -1 if area > 0 else 1
    return Segments(
        starts.copy(),
        ends.copy(),
        np.full(n, float(height_m)),
        np.full(n, owner, np.int64),
        np.full(n, facing, np.int64),
    )


def box_corners(poses: FloatArray, length_m: FloatArray, width_m: FloatArray) -> FloatArray:
    """(R, 4, 2) corners of oriented rectangles centred at `poses` (R, 3), counter-clockwise."""
    n = len(poses)
    hl = np.broadcast_to(0.5 * np.asarray(length_m, dtype=float), (n,))
    hw = np.broadcast_to(0.5 * np.asarray(width_m, dtype=float), (n,))
    sx = np.array([1.0, -1.0, -1.0, 1.0])
    sy = np.array([1.0, 1.0, -1.0, -1.0])
    local = np.stack([hl[:, None] * sx, hw[:, None] * sy], axis=-1)  # (R, 4, 2)
    c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
    x = poses[:, 0:1] + c * local[..., 0] - s * local[..., 1]
    y = poses[:, 1:2] + s * local[..., 0] + c * local[..., 1]
    corners: FloatArray = np.stack([x, y], axis=-1)
    return corners


def footprint_segments(
    poses: FloatArray, length_m: FloatArray, width_m: FloatArray, height_m: FloatArray
) -> Segments:
    """The four edges of every robot's footprint, owned by that robot (its index)."""
    corners = box_corners(poses, length_m, width_m)
    n = len(poses)
    return Segments(
        corners.reshape(-1, 2),
        np.roll(corners, -1, axis=1).reshape(-1, 2),
        np.repeat(np.broadcast_to(np.asarray(height_m, dtype=float), (n,)), 4),
        np.repeat(np.arange(n, dtype=np.int64), 4),
        np.full(4 * n, -1, np.int64),  # counter-clockwise corners: the outside is on the right
    )


_NEXT_CORNER = np.array([1, 2, 3, 0])
_ACROSS = np.array([-1.0, 1.0])


class Footprints:
    """The footprints of a fleet as LIDAR segments, rebuilt cheaply for every scan."""

    def __init__(self, length_m: FloatArray, width_m: FloatArray, height_m: FloatArray) -> None:
        n = len(length_m)
        self._local = box_corners(np.zeros((n, 3)), length_m, width_m)  # (R, 4, 2)
        self._height = np.repeat(np.asarray(height_m, dtype=float), 4)
        self._owner = np.repeat(np.arange(n, dtype=np.int64), 4)
        self._facing = np.full(4 * n, -1, np.int64)

    def _corners(self, poses: FloatArray, out: FloatArray | None = None) -> FloatArray:
        """(R, 4, 2) corners at `poses`: x + c·lx − s·ly, y + s·lx + c·ly (into `out`)."""
        turn = np.empty((len(poses), 1, 2))
        np.cos(poses[:, 2], out=turn[:, 0, 0])
        np.sin(poses[:, 2], out=turn[:, 0, 1])
        corners = np.add(poses[:, None, :2], self._local[..., 0:1] * turn, out=out)
        corners += self._local[..., 1:2] * (turn[..., ::-1] * _ACROSS)  # −s·ly, c·ly
        return corners

    def segments(self, poses: FloatArray) -> Segments:
        """The four edges of every footprint at `poses` (R, 3), owned by its robot."""
        corners = self._corners(poses)
        return Segments(
            corners.reshape(-1, 2),
            corners[:, _NEXT_CORNER].reshape(-1, 2),  # each edge ends at the next corner
            self._height,
            self._owner,
            self._facing,
        )

    def behind(self, static: Segments) -> FootprintsAfter:
        """`static`'s segments followed by the footprints' (`Segments.concat` of the two),
        with storage that `FootprintsAfter.at` refills for every scan."""
        n = len(static)
        start = np.empty((n + len(self._height), 2))
        end = np.empty_like(start)
        start[:n] = static.start
        end[:n] = static.end
        segments = Segments(
            start,
            end,
            np.concatenate([static.height_m, self._height]),
            np.concatenate([static.owner, self._owner]),
            np.concatenate([static.facing, self._facing]),
        )
        return FootprintsAfter(self, n, segments)


class FootprintsAfter:
    """Fixed segments followed by a fleet's footprints, in storage reused for every scan (so
    that what depends only on the segments' heights and owners is worked out once)."""

    def __init__(self, footprints: Footprints, n_fixed: int, segments: Segments) -> None:
        self._footprints = footprints
        self._n_fixed = n_fixed
        self._segments = segments
        self._tables: dict[bytes, SegmentTables] = {}

    def tables(self, classes_m: FloatArray) -> SegmentTables:
        """The segments' `SegmentTables` for the fleet and height classes `classes_m`."""
        key = classes_m.tobytes()
        known = self._tables.get(key)
        if known is None:
            known = SegmentTables.of(self._segments, len(self._footprints._local), classes_m)
            self._tables[key] = known
        return known

    def at(self, poses: FloatArray) -> Segments:
        """The segments with the footprints at `poses` (valid until the next call)."""
        n = self._n_fixed
        corners = self._footprints._corners(poses, self._segments.start[n:].reshape(-1, 4, 2))
        self._segments.end[n:] = corners[:, _NEXT_CORNER].reshape(-1, 2)
        return self._segments


@dataclass(frozen=True)
class Scan:
    """The rays of one scan of every robot: `ranges` (R, N, H) is the nearest hit of each ray
    among the segments of each height class (`heights_m`, descending); inf where none."""

    poses: FloatArray
    ranges: FloatArray
    heights_m: FloatArray
    config: LidarConfig

    @property
    def ray_angles_rad(self) -> FloatArray:
        """Body-frame angle of each ray (the first points forward)."""
        return np.arange(self.config.rays, dtype=np.float64) * (2.0 * math.pi / self.config.rays)

    def planar_ranges(self) -> FloatArray:
        """(R, N) nearest hit of each ray whatever its height (inf where none)."""
        if self.ranges.shape[2] == 0:
            return np.full(self.ranges.shape[:2], np.inf)
        nearest: FloatArray = self.ranges.min(axis=2)
        return nearest

    def layer_heights_m(self) -> FloatArray:
        """Heights of the extruded layers: 0, step, 2·step, … up to the tallest surface."""
        return _layer_heights(self.heights_m, self.config.layer_step_m)

    def layered(self) -> list[LayeredScan]:
        """Every robot's scan extruded in layers, in the compact form the runtime takes
        (`choreo_runtime.layered`): per ray and height class the nearest hit among the
        surfaces at least that tall (x, y float32 in its base_link at the scan's pose; NaN
        without a return), and per layer the class it shows — a layer at height z shows the
        nearest surface at least z tall."""
        n_robots, n_rays, n_classes = self.ranges.shape
        if n_classes == 0:
            none = np.empty((n_rays, 0, 2), np.float32)
            return [LayeredScan(none, np.empty(0, np.float32), []) for _ in range(n_robots)]
        # Nearest surface at least as tall as each class: cumulative minimum from the tallest
        # (class by class: `np.minimum.accumulate` along so short an axis is slow).
        # Rounded to float32 first: rounding keeps the order, so the minimum of the rounded
        # ranges is the rounded minimum.
        nearest = self.ranges.astype(np.float32)
        for h in range(1, n_classes):
            np.minimum(nearest[..., h - 1], nearest[..., h], out=nearest[..., h])
        np.putmask(nearest, np.isinf(nearest), np.nan)  # (far cheaper than nearest[mask] = …)
        z32, taller = _layers(tuple(self.heights_m.tolist()), self.config.layer_step_m)
        cos_t, sin_t = _ray_directions(n_rays)
        points = np.empty((n_robots, n_rays, n_classes, 2), np.float32)
        np.multiply(nearest, cos_t[None, :, None], out=points[..., 0])
        np.multiply(nearest, sin_t[None, :, None], out=points[..., 1])
        scans: list[LayeredScan] = LayeredScan.fleet(points, z32, taller)
        return scans

    def clouds(self) -> list[NDArray[np.float32]]:
        """Every robot's cloud: (N · J, 3) float32 x, y, z in its base_link at the scan's pose,
        organised by ray and layer like a real LIDAR's (`layered` built out); a layer of a ray
        without a return is NaN (the runtime's crop drops those, as it does on the robots).
        Each cloud is a view of column-major storage, so that its columns are contiguous."""
        return [scan.cloud() for scan in self.layered()]


def _layer_heights(heights_m: FloatArray, step_m: float) -> FloatArray:
    if len(heights_m) == 0:
        return np.empty(0)
    count = math.floor(float(heights_m[0]) / step_m + 1e-9) + 1
    return np.arange(count, dtype=np.float64) * step_m


@functools.lru_cache(maxsize=8)
def _layers(heights_m: tuple[float, ...], step_m: float) -> tuple[NDArray[np.float32], IntArray]:
    """(heights (J,) float32, class shown (J,)) of the layers over classes `heights_m`
    (tallest first): a layer at height z shows the nearest surface at least z tall, the
    lowest class that tall."""
    heights = np.array(heights_m, dtype=np.float64)
    z = _layer_heights(heights, step_m)
    taller: IntArray = (heights[None, :] >= z[:, None] - 1e-9).sum(axis=1) - 1
    z32 = z.astype(np.float32)
    z32.flags.writeable = False  # shared by every scan
    taller.flags.writeable = False
    return z32, taller


@functools.lru_cache(maxsize=8)
def _ray_offsets(n_rays: int) -> FloatArray:
    """Angle of each ray from the robot's heading, k · 2π/N (as `cast` adds them)."""
    offsets: FloatArray = np.arange(n_rays, dtype=np.float64) * (2.0 * math.pi / n_rays)
    offsets.flags.writeable = False
    return offsets


@functools.lru_cache(maxsize=8)
def _ray_directions(n_rays: int) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    angles = np.arange(n_rays) * (2.0 * math.pi / n_rays)
    return np.cos(angles).astype(np.float32), np.sin(angles).astype(np.float32)


def height_classes(heights_m: FloatArray) -> FloatArray:
    """The distinct heights of `heights_m`, tallest first (the classes of `cast`)."""
    classes: FloatArray = np.unique(np.asarray(heights_m, dtype=float))[::-1].copy()
    return classes


@dataclass(frozen=True)
class SegmentTables:
    """What `cast` needs of segments' owners, sides and heights (not of where they are), for
    R robots: worked out once for segments whose storage is reused (`FootprintsAfter`)."""

    not_own: NDArray[np.bool_]
    """(R, S): segment s is not robot r's own body."""
    two_sided: NDArray[np.bool_]
    """(1, S): seen from both sides."""
    height_class: IntArray
    """(S,) index of each segment's height among the classes."""

    @staticmethod
    def of(segments: Segments, n_robots: int, classes_m: FloatArray) -> SegmentTables:
        """The tables of `segments` for `n_robots` robots and height classes `classes_m`."""
        return SegmentTables(
            segments.owner[None, :] != np.arange(n_robots)[:, None],
            (segments.facing == 0)[None, :],
            np.searchsorted(-classes_m, -segments.height_m),
        )


def cast(
    poses: FloatArray,
    segments: Segments,
    config: LidarConfig,
    classes_m: FloatArray | None = None,
    tables: SegmentTables | None = None,
) -> Scan:
    """Cast the rays of robots at `poses` (R, 3) against `segments` (see the module docstring).

    Segments owned by robot r are invisible to robot r. `classes_m` (tallest first) must hold
    every height of the segments; by default it is worked out from them. `tables`: the
    segments' `SegmentTables` for these robots and classes, if known.
    """
    poses = np.asarray(poses, dtype=float).reshape(-1, 3)
    n_robots = len(poses)
    n_rays = config.rays
    heights = height_classes(segments.height_m) if classes_m is None else classes_m
    n_classes = len(heights)
    if n_robots == 0 or len(segments) == 0:
        return Scan(poses, np.full((n_robots, n_rays, n_classes), np.inf), heights, config)
    delta = 2.0 * math.pi / n_rays
    edge = segments.end - segments.start  # (S, 2)
    edge_sq = edge[:, 0] * edge[:, 0] + edge[:, 1] * edge[:, 1]
    edge_sq[edge_sq == 0.0] = np.inf  # a point-like segment hides nothing
    qx = segments.start[None, :, 0] - poses[:, 0:1]  # (R, S)
    qy = segments.start[None, :, 1] - poses[:, 1:2]
    # Cull the robot's own body and segments out of range (nearest point farther).
    along = np.minimum(np.maximum(-(qx * edge[:, 0] + qy * edge[:, 1]) / edge_sq, 0.0), 1.0)
    cx = qx + along * edge[:, 0]
    cy = qy + along * edge[:, 1]
    keep = cx * cx + cy * cy <= config.range_max_m**2
    if tables is None:
        tables = SegmentTables.of(segments, n_robots, heights)
    keep &= tables.not_own
    # Back faces: the robot on the inner side of a solid body's edge (cross(e, robot − a)).
    side = qx * edge[:, 1] - qy * edge[:, 0]
    keep &= tables.two_sided | (segments.facing[None, :] * side > 0.0)
    keep &= np.isfinite(edge_sq)[None, :]
    r_idx, s_idx = keep.nonzero()  # (array methods: numpy's functions cost a call more)
    if len(r_idx) == 0:
        return Scan(poses, np.full((n_robots, n_rays, n_classes), np.inf), heights, config)
    ax, ay = qx[r_idx, s_idx], qy[r_idx, s_idx]
    ex, ey = edge[s_idx, 0], edge[s_idx, 1]
    angle_a = np.arctan2(ay, ax)
    angle_b = np.arctan2(ay + ey, ax + ex)
    span = (angle_b - angle_a + math.pi) % (2.0 * math.pi) - math.pi
    heading = poses[r_idx, 2]
    # The rays inside the angle the segment subtends: [first, first + count).
    rel = (np.where(span >= 0.0, angle_a, angle_b) - heading) % (2.0 * math.pi)
    width = np.abs(span)
    first = np.ceil(rel / delta - 1e-9).astype(np.int64)
    count = np.floor((rel + width) / delta + 1e-9).astype(np.int64) - first + 1
    np.minimum(np.maximum(count, 0, out=count), n_rays, out=count)
    # A segment through the robot's own position subtends half the sky either way: all rays.
    through = width > math.pi - 1e-9
    first[through] = 0
    count[through] = n_rays
    # Every robot's ray directions once (R · N), not once per ray and segment.
    phi = poses[:, 2:3] + _ray_offsets(n_rays)
    dir_x, dir_y = np.cos(phi).reshape(-1), np.sin(phi).reshape(-1)
    # One entry per (pair, ray): the ray (its index among all robots' R · N), and the pair's
    # segment — edge, start relative to the robot, and the cross product that gives t.
    # (first + count − 1 < 2N: the modulo is subtracting N once.)
    stops = count.cumsum()
    ray = np.arange(int(stops[-1]))
    ray -= (stops - count - first).repeat(count)
    np.subtract(ray, n_rays, out=ray, where=ray >= n_rays)
    flat = ray
    flat += (r_idx * n_rays).repeat(count)
    cross = (ax * ey - ay * ex).repeat(count)
    ex, ey = ex.repeat(count), ey.repeat(count)
    ax, ay = ax.repeat(count), ay.repeat(count)
    dx, dy = dir_x.take(flat), dir_y.take(flat)
    denom = dx * ey - dy * ex
    denom[np.abs(denom) < 1e-12] = np.nan  # parallel: t and u NaN, never valid
    t = cross / denom
    u = (ax * dy - ay * dx) / denom
    valid = u >= -1e-9
    valid &= u <= 1.0 + 1e-9
    valid &= t > config.range_min_m
    valid &= t <= config.range_max_m
    key = flat * n_classes
    if n_classes > 1:
        key += tables.height_class[s_idx].repeat(count)
    ranges = np.empty((n_robots, n_rays, n_classes))
    ranges.fill(np.inf)
    np.minimum.at(ranges.reshape(-1), key.compress(valid), t.compress(valid))
    return Scan(poses, ranges, heights, config)
