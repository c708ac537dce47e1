"""Safety: obstacle detection on the LIDAR cloud, the stop rule, the virtual force, the spoken
warnings and the failure watchdog (thesis chapter 5, with its lag problem fixed).

Obstacle detection (thesis §5.2), per cloud, all numpy over the whole cloud:

1. Crop first — a 4 × 4 m square around base_link — together with the height band 0.10–1.5 m
   (lower points are the floor, higher ones the ceiling), in one boolean mask; only the
   surviving x, y are copied, as float32: the output cloud is flat (z = 0).
2. Teammates: every teammate is placed where its own pose broadcasts put it at the scan's
   stamp (`RobotRuntime` takes the broadcast nearest the stamp and grows the footprint by the
   time between × the teammate's speed), grown by `teammate_margin_m` (the verifier's
   clearance margin), whatever its mode. Its points are dropped while it reports being on
   plan (otherwise a formation would stop for itself in every turn); while it is off plan they
   stay obstacles, but in the lanes of fixed width (4.): a robot's motion is known from its
   broadcasts, it is no person who may step sideways unseen. A silent teammate is an obstacle
   like any other.
3. Lag: a cloud is about 0.3 s old when it arrives (thesis §7.2.2: a robot hit another because of
   it). The points are kept in the frame of base_link at the scan's stamp together with the
   robot's pose then, and shifted by the robot's own motion since the stamp whenever they are
   used (nav2 collision_monitor's `base_shift_correction`).
4. Stop zones: a lane as wide as the robot plus `side_margin_m` on each side, split at the
   robot's centre into a front and a rear part. `stop_front` is raised when a point of the
   front part is nearer to the front bumper than the stop distance, which grows with speed —
   `stop_distance_m + v · reaction_time_s + v² / (2 · brake_decel)` — so a robot at cruise speed
   still stops with the thesis's 0.55 m to spare; likewise `stop_rear`. A raised flag is only
   lowered once the zone is clear at the model's top speed (plus `release_margin_m`): a robot
   that stopped is behind its slot and will speed up to catch up, and with a release at the
   standstill distance it would creep towards the obstacle in stop-and-go steps.
   `stop_front` blocks forward motion only: reversing away stays possible (and vice versa).
   The lanes follow the arc the robot is about to drive (`lane_distances`' curvature; the
   robot takes it from its slot's planned path): distances are arc lengths along it.
5. Walking people: a point whose place the cloud 0.3 s older saw free (its ray went farther)
   and near which that cloud had no point is something that moved in — a person walking
   (`walked_in`). For those points the lanes reach farther sideways: as far as a person walks
   at `person_speed_m_s` (1.2 m/s) until the robot stands — the cloud's age, the reaction time
   and the braking time v / decel (0.15 + 1.2 × (0.3 + 0.2 + 0.7) = 1.59 m at 0.7 m/s).
   Walls, boxes, people standing and the surfaces of them a moving robot only now sees keep
   the fixed lanes, so an empty room and a person standing beside the path stop nobody. A
   raised flag keeps the width its lanes had when it was raised, like the release distance.
   The test runs only where it can change a decision (`WalkingTest`, `walking_lane_distances`):
   on the points between the fixed and the widened lanes that lie nearer along them than the
   nearest point of the fixed lanes — most scans ask about none — and an earlier cloud is
   remembered as its cropped points, its occupied cells made when a later scan first asks.
   The decisions are those of testing every point.

Work per scan is bounded by what is near: teammates far beyond the crop square are not
looked at again for a while (`RobotRuntime._teammate_footprints`), and the last cloud's
shifted points and lane distances are kept for the control step right after it.

When a stop actually holds the robot back, the `Announcer` says "Obstacle is too close, I have
to stop" and then beeps every 3 s until the way is clear. The `Watchdog` turns three
consecutive pose (TF) lookup failures, or more than 0.3 s without a LIDAR cloud *arriving*,
into a fault (thesis §5.1), and so does a newest pose older than 0.5 s (a lookup of "the
latest" transform keeps succeeding after the localisation has died).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, List, NamedTuple, Optional, Sequence, Tuple, Union

import numpy as np

if TYPE_CHECKING:
    from numpy.typing import NDArray

    from .plan_types import RobotSpec

from .control import VelocityCommand
from .geometry import (
    Pose,
    RuntimeInputError,
    footprint_distance,
    relative,
    transform_points,
    wrap_angle,
)
from .layered import LayeredScan
from .records import record

STOP_SENTENCE = "Obstacle is too close, I have to stop"

EVENT_KINDS = ("say", "beep", "clear", "error", "info")
"""Kinds of `RuntimeEvent`: `say` (speak `text`), `beep` (play the warning beep), `clear` (an
obstacle stop ended), `error` (the robot entered its error state), `info` (anything else worth
a log line)."""


@dataclass(frozen=True)
class RuntimeEvent:
    """Something the robot announces: what adapters speak, beep or log. `t_s` is the robot's
    clock; `source` says who raised it ("safety", "plan", "watchdog", "sync", "operator",
    "hold")."""

    t_s: float
    kind: str
    text: str = ""
    source: str = ""
    line: Optional[int] = None
    """Source line of the scenario instruction, for events coming from the plan."""


@dataclass(frozen=True)
class SafetyConfig:
    """Parameters of obstacle detection and the watchdog (nav2-style names where they exist)."""

    crop_half_size_m: float = 2.0
    """Half the side of the square cut out around base_link (thesis: 4 × 4 m)."""
    min_height_m: float = 0.10
    max_height_m: float = 1.5
    stop_distance_front_m: float = 0.55
    """Stop distance at standstill, from the front bumper (thesis: 55 cm)."""
    stop_distance_rear_m: float = 0.55
    side_margin_m: float = 0.15
    """How far beyond the robot's sides the stop lanes reach (for a cloud of age 0)."""
    person_speed_m_s: float = 1.2
    """Walking speed assumed for a person (the must-show's 1.2 m/s). For points that walked in
    (module docstring, 5.) the lanes reach `side_margin_m` + this speed × (cloud age +
    `reaction_time_s` + speed / deceleration) beyond the sides: a person who walks straight
    at the robot's side from outside that reach finds it standing. 0: lanes of fixed width
    for everything (the thesis's), and the walking test is skipped."""
    motion_window_s: float = 0.3
    """A point counts as walking when the cloud this much older saw its place free (see
    `walked_in`)."""
    motion_tolerance_m: float = 0.10
    """... within this distance (up to 2.1 × it, by the cell binning of `unseen_points`)."""
    reaction_time_s: float = 0.2
    """Latency left after the lag correction: one scan interval plus one control period."""
    brake_decel_m_s2: Optional[float] = None
    """Deceleration assumed for the braking distance; None: the model's a_max."""
    release_margin_m: float = 0.05
    teammate_margin_m: float = 0.10
    """Growth of a teammate's footprint (where its broadcasts put it) before its points count
    as the teammate's (the verifier's clearance margin); its staleness adds `grow_m`."""
    teammate_state_timeout_s: float = 0.5
    """A teammate whose last state broadcast is older than this is not masked."""
    force_radius_m: float = 1.5
    """Obstacle points nearer than this to the footprint push the thesis follower away."""
    lidar_timeout_s: float = 0.3
    """Longest allowed gap between LIDAR clouds, by arrival time (thesis: 0.3 s)."""
    max_pose_failures: int = 3
    """Consecutive pose lookup failures that make a fault (thesis: three)."""
    pose_timeout_s: float = 0.5
    """Longest allowed age of the newest pose (by its stamp) at a control step: a TF lookup of
    the latest transform succeeds even when localisation died long ago."""
    beep_period_s: float = 3.0


def stop_distance(
    base_m: float, speed_m_s: float, reaction_time_s: float, decel_m_s2: float
) -> float:
    """Stop distance (m) at `speed_m_s` (≥ 0): base + reaction travel + braking distance."""
    v = max(speed_m_s, 0.0)
    return base_m + v * reaction_time_s + v * v / (2.0 * decel_m_s2)


class TeammateFootprint(NamedTuple):
    """Where a teammate was at a scan's stamp, in the robot's world frame: its footprint at
    `pose` (from its own pose broadcasts), grown by `grow_m` beyond the teammate margin for
    how far it may be from that pose (the broadcast's age at the stamp × its speed).
    `on_plan`: the teammate reports being on plan — its points are ignored altogether;
    otherwise they are tested in the stop lanes without the widening for walking people (see
    `SafetyConfig.person_speed_m_s`). A named tuple: `RobotRuntime` makes one per teammate
    near it and scan."""

    role: str
    pose: Pose
    length_m: float
    width_m: float
    grow_m: float = 0.0
    on_plan: bool = True


@record
class ObstacleCloud:
    """The obstacle points of one scan: flat x, y (float32, shape (M, 2)) in base_link at the
    scan's stamp, with the robot's world pose at that stamp so they can be shifted later."""

    stamp_s: float
    arrival_s: float
    pose_at_stamp: Optional[Pose]
    """None when the robot had no pose yet: the points are then never shifted."""
    points_xy: NDArray[Any] = field(repr=False)
    n_input: int = 0
    n_teammate_masked: int = 0
    motion: Optional[WalkingTest] = field(default=None, repr=False)
    """Which points may belong to a walking person (it was not there `motion_window_s`
    earlier, and is no teammate's), asked lazily; those get the widened lanes. None: none
    may (the widening is off)."""
    counts: Optional[NDArray[Any]] = field(default=None, repr=False)
    """How many times each point occurs in the scan's cloud (from a `LayeredScan`, whose
    repeated points are kept once); None: once each."""

    @property
    def walking(self) -> Optional[NDArray[Any]]:
        """Per point of `points_xy`: whether it may belong to a walking person (every point
        tested: the stop lanes ask `motion` only about the points that matter). None: none
        may (the widening is off)."""
        return None if self.motion is None else self.motion.all()

    def expanded(self, points_xy: NDArray[Any]) -> NDArray[Any]:
        """`points_xy` (this cloud's points, possibly shifted) with every point repeated as
        often as it occurs in the cloud."""
        if self.counts is None:
            return points_xy
        out: NDArray[Any] = points_xy.repeat(self.counts, axis=0)
        return out


class SafetyState(NamedTuple):
    """The stop flags and what they were decided on. Distances are from the bumper (m);
    `inf` when the lane is empty; the limits are the stop distances at the current speed;
    `side_margin_m` is how far beyond the robot's sides the lanes reached (widened for the
    cloud's age). A named tuple: one is made per decision."""

    stop_front: bool = False
    stop_rear: bool = False
    nearest_front_m: float = math.inf
    nearest_rear_m: float = math.inf
    front_limit_m: float = 0.0
    rear_limit_m: float = 0.0
    side_margin_m: float = 0.0

    @property
    def label(self) -> str:
        """ "clear", "stop_front", "stop_rear" or "stop_both" (for the state broadcast)."""
        if self.stop_front and self.stop_rear:
            return "stop_both"
        if self.stop_front:
            return "stop_front"
        if self.stop_rear:
            return "stop_rear"
        return "clear"


@record
class ObstacleReport:
    """Result of processing one cloud: the flags and the flattened obstacle cloud shifted to
    the robot's pose at arrival (what the ROS node publishes on /stop_front, /stop_rear and
    /obstacles)."""

    stamp_s: float
    arrival_s: float
    safety: SafetyState
    points_xy: NDArray[Any] = field(repr=False)
    n_input: int = 0
    n_teammate_masked: int = 0

    @property
    def stop_front(self) -> bool:
        return self.safety.stop_front

    @property
    def stop_rear(self) -> bool:
        return self.safety.stop_rear

    def obstacles_xyz(self) -> NDArray[Any]:
        """The obstacle cloud as (M, 3) float32 with z = 0 (the thesis's /obstacles)."""
        out = np.zeros((len(self.points_xy), 3), dtype=np.float32)
        out[:, :2] = self.points_xy
        return out


def _check_cloud(points_xyz: NDArray[Any]) -> NDArray[Any]:
    points = np.asarray(points_xyz)
    if points.ndim != 2 or points.shape[1] < 3:
        raise RuntimeInputError(
            "points_xyz must have shape (N, 3) (x, y, z in base_link), got {}".format(points.shape)
        )
    if points.dtype.kind != "f":
        if points.dtype.kind not in "iu":
            raise RuntimeInputError(
                "points_xyz must hold numbers, got dtype {}".format(points.dtype)
            )
        points = points.astype(np.float32)
    return points


def crop_cloud(points_xyz: NDArray[Any], config: SafetyConfig) -> NDArray[Any]:
    """The x, y (float32, (M, 2)) of the points inside the crop square and the height band.

    NaN points (no return) fail every comparison and drop out on the way.
    """
    points = _check_cloud(points_xyz)
    h = config.crop_half_size_m
    x = points[:, 0]
    y = points[:, 1]
    z = points[:, 2]
    # The cheapest test first, and in-place ANDs: no float temporaries over the whole cloud.
    keep = x <= h
    keep &= x >= -h
    keep &= y <= h
    keep &= y >= -h
    keep &= z >= config.min_height_m
    keep &= z <= config.max_height_m
    out = np.empty((int(np.count_nonzero(keep)), 2), dtype=np.float32)
    out[:, 0] = x[keep]
    out[:, 1] = y[keep]
    return out


def inside_teammates(
    points_xy: NDArray[Any],
    pose_at_stamp: Pose,
    teammates: Sequence[TeammateFootprint],
    margin_m: float,
    crop_half_size_m: float,
) -> Tuple[List[int], Optional[NDArray[Any]]]:
    """Which of `points_xy` (base_link at the stamp) lie inside which teammate's footprint
    grown by `margin_m` + its `grow_m`: (indices into `teammates` of those within reach of
    the crop square, a (K, M) boolean array with a row per such teammate), or ([], None).

    All teammates at once: one matrix product takes every point into every teammate's frame
    ((2K, M): a row of along-track and one of lateral offsets per teammate), and a point is
    inside a teammate when the larger of |along| − half length and |lateral| − half width is
    ≤ 0. A handful of numpy calls whatever the number of teammates: per teammate, the calls
    would cost more than the arithmetic on a few thousand points.
    """
    if not teammates or len(points_xy) == 0:
        return [], None
    reach = crop_half_size_m * math.sqrt(2.0)
    index: List[int] = []
    rows: List[float] = []  # per teammate two rows of four, flat (quicker for np.array)
    ax, ay, ath = pose_at_stamp
    ca, sa = math.cos(ath), math.sin(ath)
    for k, mate in enumerate(teammates):
        bx, by, bth = mate.pose
        dx, dy = bx - ax, by - ay
        tx, ty = ca * dx + sa * dy, -sa * dx + ca * dy  # `relative`'s, its trigonometry once
        half_l = 0.5 * mate.length_m + margin_m + mate.grow_m
        half_w = 0.5 * mate.width_m + margin_m + mate.grow_m
        if math.hypot(tx, ty) > reach + math.hypot(half_l, half_w):
            continue  # entirely outside the crop square
        tth = wrap_angle(bth - ath)
        c, s = math.cos(tth), math.sin(tth)
        index.append(k)
        # per row: the frame's row, the offset, the half size
        rows.extend((c, s, -(c * tx + s * ty), half_l, -s, c, s * tx - c * ty, half_w))
    if not rows:
        return [], None
    table = np.array(rows, dtype=points_xy.dtype).reshape(-1, 4)
    uv = table[:, :2] @ points_xy.T  # (2K, M)
    uv += table[:, 2:3]
    np.abs(uv, out=uv)
    within = uv <= table[:, 3:4]
    inside: NDArray[Any] = within[0::2]
    inside &= within[1::2]
    return index, inside


def mask_teammates(
    points_xy: NDArray[Any],
    pose_at_stamp: Pose,
    teammates: Sequence[TeammateFootprint],
    margin_m: float,
    crop_half_size_m: float,
) -> NDArray[Any]:
    """`points_xy` (base_link at the stamp) without those inside any teammate's footprint
    grown by `margin_m` (+ its `grow_m`), whether it is on plan or not."""
    _, inside = inside_teammates(points_xy, pose_at_stamp, teammates, margin_m, crop_half_size_m)
    if inside is None:
        return points_xy
    # compress: a third of the time of boolean indexing on rows of a small (M, 2) array.
    kept: NDArray[Any] = points_xy.compress(~inside.any(axis=0), axis=0)
    return kept


class _Lanes:
    """The stop lanes' geometry for one set of points (base_link, (M, 2)) and one curvature
    `k` (already bounded): each point's offset from the lanes' middle, which `inside` compares
    with a half width, and on demand its position along them (`along`). Straight lanes for
    |k| < 1e-9 or NaN: the offset is |y| and the position x, exactly."""

    __slots__ = ("ak", "half", "offset", "q", "sweep", "x")

    def __init__(self, points_xy: NDArray[Any], length_m: float, width_m: float, k: float) -> None:
        x = points_xy[:, 0]
        y = points_xy[:, 1]
        self.x = x
        self.half = half = 0.5 * length_m
        self.ak = abs(k)
        self.sweep: Optional[float] = None
        if not self.ak >= 1e-9:  # NaN too: straight
            self.offset = np.abs(y)
            self.q = y
            return
        # Polar coordinates about the turning centre (0, 1/κ), written in κ so that nothing
        # blows up as κ → 0 and float32 suffices: `offset` is the distance from the arc
        # towards the centre, the arc length is only computed for the points asked for.
        ak = self.ak
        self.q = q = 1.0 - k * y
        kx = k * x
        inward = (2.0 * y - k * (x * x + y * y)) / (1.0 + np.sqrt(kx * kx + q * q))
        if k < 0.0:
            inward = -inward
        self.offset = inward
        b = 0.5 * width_m
        # what the footprint's outer corners sweep beyond the lane's outer side
        self.sweep = half * half * ak / (math.hypot(1.0 + b * ak, half * ak) + 1.0 + b * ak)

    def inside(self, half_w: Any) -> NDArray[Any]:
        """Which points lie in the lanes of half width `half_w` (one, or one per point)."""
        if self.sweep is None:
            straight: NDArray[Any] = self.offset <= half_w
            return straight
        inside: NDArray[Any] = (self.offset <= half_w) & (self.offset >= -(half_w + self.sweep))
        return inside

    def along(self, which: NDArray[Any]) -> NDArray[Any]:
        """The position along the lanes (m, from the robot's centre) of the points `which`
        selects (a boolean mask or indices)."""
        if self.sweep is None:
            straight: NDArray[Any] = self.x[which]
            return straight
        ak = self.ak
        arc: NDArray[Any] = np.arctan2(ak * self.x[which], self.q[which]) / ak
        return arc


def _extremes(
    along: NDArray[Any],
    which: Optional[NDArray[Any]] = None,
    ahead: Optional[NDArray[Any]] = None,
    behind: Optional[NDArray[Any]] = None,
) -> Tuple[float, float]:
    """(smallest position ≥ 0, largest < 0) of `along`, or of those `which` selects (a boolean
    mask; `ahead` and `behind`: `along` ≥ 0 and < 0, when already known); inf and −inf when
    there is none."""
    if which is None:
        front = along[along >= 0.0]
        rear = along[along < 0.0]
    else:
        assert ahead is not None and behind is not None
        front = along[ahead & which]
        rear = along[behind & which]
    lo = float(np.minimum.reduce(front)) if len(front) else math.inf
    hi = float(np.maximum.reduce(rear)) if len(rear) else -math.inf
    return lo, hi


def _bumper_distances(lo: float, hi: float, half_m: float) -> Tuple[float, float]:
    """(front_m, rear_m) from the bumpers of the positions `_extremes` found."""
    return max(lo - half_m, 0.0), max(-hi - half_m, 0.0)


def _bounded_curvature(curvature_1_m: float, half_w_m: float) -> float:
    """`curvature_1_m` bounded by 1 / `half_w_m`: the turning centre stays outside the lane."""
    k_max = 1.0 / half_w_m
    return min(max(curvature_1_m, -k_max), k_max)


def lane_distances(
    points_xy: NDArray[Any],
    length_m: float,
    width_m: float,
    side_margin_m: Any,
    curvature_1_m: float = 0.0,
) -> Tuple[float, float]:
    """(front_m, rear_m): distance from the front (rear) bumper of the nearest point in the
    front (rear) half of the stop lane; 0 for a point inside the footprint, inf if none.
    `side_margin_m`: how far the lane reaches beyond the sides, one for all points or an
    array with one per point.

    `curvature_1_m` (1/m, > 0 turning left): the lanes follow the arc the robot is about to
    drive, about its turning centre (0, 1/κ): a point's distance ahead is its arc length
    along the arc beyond the bumper, its offset from the lane's middle its distance from the
    arc, and the outer side widens by what the footprint's outer corners sweep beyond it.
    |κ| is bounded so that the turning centre stays outside the lane (1 / the lane's half
    width, the widest of the points'); a point beyond half the circle counts in the part
    nearer to it along the arc. κ = 0 (or |κ| < 1e-9, or NaN): the straight lanes, exactly."""
    if len(points_xy) == 0:
        return math.inf, math.inf
    half_w = 0.5 * width_m + side_margin_m
    widest = float(np.max(half_w)) if isinstance(half_w, np.ndarray) else float(half_w)
    k = _bounded_curvature(curvature_1_m, widest)
    lanes = _Lanes(points_xy, length_m, width_m, k)
    lo, hi = _extremes(lanes.along(lanes.inside(half_w)))
    return _bumper_distances(lo, hi, lanes.half)


def walking_lane_distances(
    points_xy: NDArray[Any],
    length_m: float,
    width_m: float,
    side_margin_m: float,
    walking_side_margin_m: float,
    walking: WalkingTest,
    curvature_1_m: float = 0.0,
) -> Tuple[float, float]:
    """`lane_distances` with the lanes reaching `walking_side_margin_m` (≥ `side_margin_m`)
    beyond the sides for the points `walking` finds walking and `side_margin_m` for the
    others — the same result as `lane_distances` with those margins per point, but asking
    `walking` only about the points where the answer can change it: those between the two
    lanes' sides, and of them only those nearer along the lane than the nearest point of the
    narrow lane (in front, and behind). Only when the curvature exceeds what the wide lanes
    allow (1 / their half width) must it know whether any point walks at all (the bound is
    taken from the widest lane in use)."""
    if len(points_xy) == 0:
        return math.inf, math.inf
    if not walking_side_margin_m >= side_margin_m:  # narrower for walking points: all asked
        margins = np.where(walking.all(), walking_side_margin_m, side_margin_m)
        return lane_distances(points_xy, length_m, width_m, margins, curvature_1_m)
    narrow = 0.5 * width_m + side_margin_m
    wide = 0.5 * width_m + walking_side_margin_m
    if abs(curvature_1_m) > 1.0 / wide and not walking.any():
        return lane_distances(points_xy, length_m, width_m, side_margin_m, curvature_1_m)
    k = _bounded_curvature(curvature_1_m, wide)
    lanes = _Lanes(points_xy, length_m, width_m, k)
    # The positions along the lanes of the points in the wide ones only (an arctangent
    # each), and of those which lie in the narrow ones.
    in_wide = lanes.inside(wide).nonzero()[0]  # np.flatnonzero's, without its Python wrapper
    along = lanes.along(in_wide)
    in_narrow = lanes.inside(narrow)[in_wide]  # the narrow lanes lie within the wide ones
    ahead = along >= 0.0
    behind = along < 0.0
    lo, hi = _extremes(along, in_narrow, ahead, behind)
    nearer = along < lo
    nearer &= ahead
    back = along > hi
    back &= behind
    nearer |= back
    nearer &= ~in_narrow
    if np.count_nonzero(nearer):
        walks = np.zeros(len(along), dtype=bool)
        walks[nearer] = walking.of(in_wide[nearer])
        lo2, hi2 = _extremes(along, walks, ahead, behind)
        lo, hi = min(lo, lo2), max(hi, hi2)
    return _bumper_distances(lo, hi, lanes.half)


_CELL_KEY = 1 << 32
_NEAR_CELLS = np.array(
    [dx * _CELL_KEY + dy for dx in range(-2, 3) for dy in range(-2, 3)], dtype=np.int64
)
_NEAR_CELLS.flags.writeable = False


def _cell_indices(
    points_xy: NDArray[Any], half_size_m: float, cell_m: float, n: int
) -> NDArray[Any]:
    """The whole-number column and row (float64, (M, 2)) of each point's cell in the `n` × `n`
    grid of side `cell_m` over ±`half_size_m`, points beyond it in the edge cells."""
    # In float64 (a float32 cloud would otherwise stay float32), in place: a few numpy calls
    # on a few hundred points, where each call costs more than its arithmetic.
    ij: NDArray[Any] = np.add(points_xy, half_size_m, dtype=np.float64)
    ij /= cell_m
    np.floor(ij, out=ij)
    np.maximum(ij, 0.0, out=ij)  # np.clip, without its Python wrapper
    np.minimum(ij, n - 1, out=ij)
    return ij


def _grid_size(half_size_m: float, cell_m: float) -> int:
    return max(math.ceil(2.0 * half_size_m / cell_m), 1)


def cell_centres(points_xy: NDArray[Any], half_size_m: float, cell_m: float) -> NDArray[Any]:
    """The centre (float64, (M, 2)) of each point's cell of the grid of `occupied_cells`."""
    ij = _cell_indices(points_xy, half_size_m, cell_m, _grid_size(half_size_m, cell_m))
    ij += 0.5
    ij *= cell_m
    ij -= half_size_m
    return ij


def occupied_cells(
    points_xy: NDArray[Any], half_size_m: float, cell_m: float
) -> Tuple[NDArray[Any], NDArray[Any]]:
    """(centres (K, 2) of the cells of side `cell_m` of the square grid over ±`half_size_m`
    that hold points, the index into them of each point's cell). No sort: a dense grid (80 ×
    80 cells for the 4 × 4 m crop at 5 cm) is marked and read back. The centres are
    `cell_centres`' of the points, exactly."""
    n = _grid_size(half_size_m, cell_m)
    ij = _cell_indices(points_xy, half_size_m, cell_m, n)
    # Whole numbers below 2**53: the product with (n, 1) is exact.
    flat = (ij @ np.array((float(n), 1.0))).astype(np.int64)
    marked = np.zeros(n * n, dtype=bool)
    marked[flat] = True
    cells = marked.nonzero()[0]
    lookup = np.empty(n * n, dtype=np.int64)  # read only where a point is
    lookup[cells] = np.arange(len(cells))
    index: NDArray[Any] = lookup[flat]
    # A cell's centre from any of its points' whole-number coordinates (all the same).
    lookup[flat] = np.arange(len(flat))
    centres = ij[lookup[cells]]
    centres += 0.5
    centres *= cell_m
    centres -= half_size_m
    return centres, index


def grid_cells(points_xy: NDArray[Any], cell_m: float) -> NDArray[Any]:
    """The key (int64) of the square grid cell of side `cell_m` each point lies in."""
    ij = np.floor(np.asarray(points_xy, dtype=np.float64) / cell_m).astype(np.int64)
    keys: NDArray[Any] = ij[:, 0] * _CELL_KEY + ij[:, 1]
    return keys


BEARING_BINS = 180
"""Bearing sectors (2° each) of the free-space test in `walked_in`: at least one ray of any
LIDAR with 180 rays or more per turn falls into each."""
SECTOR_REACH = 2
"""... and a place counts as seen free only if the sectors this many on either side of its
own were (10° in all): a ray that slipped past the edge of something standing, a moving
robot then sees that edge a little farther out, is no evidence that the place was free."""


def _bearings(points_xy: NDArray[Any]) -> Tuple[NDArray[Any], NDArray[Any]]:
    """(bearing sector (int64), range (float64)) of each point, seen from the origin."""
    xy = points_xy.astype(np.float64, copy=False)
    x = xy[:, 0]
    y = xy[:, 1]
    a = np.arctan2(y, x)
    a += math.pi
    a /= 2.0 * math.pi / BEARING_BINS
    np.floor(a, out=a)
    sector = a.astype(np.int64)
    sector %= BEARING_BINS
    return sector, np.hypot(x, y)


class FreeSpace:
    """What one scan saw, for the walking test: its points `earlier_xy` (base_link of that
    scan, whose LIDAR sat at the origin) and the `tolerance_m` of `walked_in`. The sorted cell
    keys of `unseen_points` and the nearest point per bearing window are made once, on first
    use, and serve every later question."""

    __slots__ = ("_keys", "_nearest", "earlier_xy", "tolerance_m")

    def __init__(self, earlier_xy: NDArray[Any], tolerance_m: float) -> None:
        self.earlier_xy = earlier_xy
        self.tolerance_m = tolerance_m
        self._keys: Optional[NDArray[Any]] = None
        self._nearest: Optional[NDArray[Any]] = None

    def unseen(self, points_xy: NDArray[Any]) -> NDArray[Any]:
        """`unseen_points` of `points_xy` against this scan's points."""
        n_earlier = len(self.earlier_xy)
        if n_earlier == 0:
            return np.ones(len(points_xy), dtype=bool)
        if len(points_xy) == 0:
            return np.zeros(0, dtype=bool)
        cell = 0.5 * self.tolerance_m
        earlier = self._keys
        if earlier is None:
            # Sorted, repeats kept: the leftmost match of a key is a match all the same.
            earlier = self._keys = np.sort(grid_cells(self.earlier_xy, cell))
        near = (grid_cells(points_xy, cell)[:, None] + _NEAR_CELLS).ravel()
        at = np.searchsorted(earlier, near)
        # A key beyond the largest: the largest, which is not it either.
        np.minimum(at, n_earlier - 1, out=at)
        hit = (earlier[at] == near).reshape(len(points_xy), len(_NEAR_CELLS))
        unseen: NDArray[Any] = ~hit.any(axis=1)
        return unseen

    def _window_nearest(self) -> NDArray[Any]:
        """Per bearing sector, the range of the nearest point in it and the `SECTOR_REACH`
        sectors on either side (inf: none)."""
        nearest = self._nearest
        if nearest is None:
            nearest = np.full(BEARING_BINS, np.inf)
            if len(self.earlier_xy):
                sector, distance = _bearings(self.earlier_xy)
                np.minimum.at(nearest, sector, distance)
                # The smallest over each sector's window, circularly: slices of a padded
                # copy (a tenth of the time of stacking np.roll's copies).
                pad = SECTOR_REACH
                ring = np.concatenate((nearest[-pad:], nearest, nearest[:pad]))
                nearest = ring[:BEARING_BINS].copy()
                for j in range(1, 2 * pad + 1):
                    np.minimum(nearest, ring[j : j + BEARING_BINS], out=nearest)
            self._nearest = nearest
        return nearest

    def walked_in(self, points_xy: NDArray[Any], crop_half_size_m: float) -> NDArray[Any]:
        """`walked_in` of `points_xy` against this scan's points."""
        tolerance_m = self.tolerance_m
        inner = crop_half_size_m - 2.2 * tolerance_m
        size = np.abs(points_xy)
        walked: NDArray[Any] = np.maximum(size[:, 0], size[:, 1]) <= inner
        if not np.count_nonzero(walked):
            return walked
        k, r = _bearings(points_xy)
        walked &= self._window_nearest()[k] > r + tolerance_m
        if np.count_nonzero(walked):
            walked[walked] = self.unseen(points_xy[walked])
        return walked


def unseen_points(
    points_xy: NDArray[Any], earlier_xy: NDArray[Any], tolerance_m: float
) -> NDArray[Any]:
    """Which of `points_xy` have no point of `earlier_xy` (same frame) near them: a boolean
    per point. Both are binned into square cells of `tolerance_m` / 2; a point counts as
    seen when an earlier point lies in one of the 5 × 5 cells around its own — so every
    earlier point within `tolerance_m` counts, and none farther than 2.12 × it.
    Sorting the cell keys is the whole cost (numpy only, no k-d tree)."""
    return FreeSpace(earlier_xy, tolerance_m).unseen(points_xy)


def walked_in(
    points_xy: NDArray[Any], earlier_xy: NDArray[Any], tolerance_m: float, crop_half_size_m: float
) -> NDArray[Any]:
    """Which of `points_xy` are something that moved there since the cloud `earlier_xy` (both
    in base_link of the earlier scan, whose LIDAR sat at the origin): a boolean per point.

    A point moved in when (1) its place was inside the earlier crop square (farther than
    2.2 × `tolerance_m` from its edge: otherwise nothing is known), (2) the earlier scan saw
    it free: the nearest earlier point in its 2° bearing sector and the `SECTOR_REACH` on
    either side lies more than `tolerance_m` beyond it (or there is none: those rays left the
    square), and (3) no earlier point lies within `tolerance_m` of it (`unseen_points`).
    Walls, boxes and people standing were there before; so were the surfaces of them that a
    moving robot only now sees — the earlier rays ended on them, or before them — while a
    person who walked in stands where the earlier rays passed through. Each point's answer
    depends on it and the earlier cloud only (`FreeSpace` asks about a few at a time)."""
    return FreeSpace(earlier_xy, tolerance_m).walked_in(points_xy, crop_half_size_m)


class _Seen:
    """A remembered scan for the walking test: its stamp, the robot's pose then and its
    cropped points (teammates' too: they tell where the rays ended); their occupied cells
    (`FreeSpace`) are made only when a later scan asks."""

    __slots__ = ("_free", "points_xy", "pose", "stamp_s")

    def __init__(self, stamp_s: float, pose: Pose, points_xy: NDArray[Any]) -> None:
        self.stamp_s = stamp_s
        self.pose = pose
        self.points_xy = points_xy
        self._free: Optional[FreeSpace] = None

    def free_space(self, config: SafetyConfig) -> FreeSpace:
        free = self._free
        if free is None:
            half, cell = config.crop_half_size_m, 0.5 * config.motion_tolerance_m
            if len(self.points_xy) <= WalkingTest.SMALL:
                # Repeated cells change no answer of `FreeSpace`: it takes minima and looks
                # keys up.
                centres = cell_centres(self.points_xy, half, cell)
            else:
                centres, _ = occupied_cells(self.points_xy, half, cell)
            free = self._free = FreeSpace(centres, config.motion_tolerance_m)
        return free


class WalkingTest:
    """Which points of one `ObstacleCloud` may belong to a walking person (module docstring,
    5.), answered lazily: `of` tests only the points asked about (and remembers the answers),
    `all` every point. A point walked in when its cell of the grid of `occupied_cells` (its
    centre, taken to the earlier scan's frame) `walked_in` against the earlier scan's
    occupied cells; teammates' points (those after the first `n_tested` of the cloud) never
    walk, and with no earlier scan none does (no evidence of motion).

    `cropped` are the scan's cropped points (base_link at its stamp); cloud point i < n_tested
    is `cropped[rows[i]]` (`rows` None: `cropped[i]`; a boolean mask: its i-th True)."""

    __slots__ = ("_all", "_config", "_cropped", "_earlier", "_flags", "_n", "_n_tested", "_rows")
    SMALL = 512
    """Up to this many points are tested one by one, more grouped by their cells (a real
    LIDAR's cloud holds thousands of points in a few hundred cells)."""

    def __init__(
        self,
        config: SafetyConfig,
        n_points: int,
        cropped: Optional[NDArray[Any]] = None,
        rows: Optional[NDArray[Any]] = None,
        n_tested: int = 0,
        earlier: Optional[Tuple[_Seen, Pose]] = None,
    ) -> None:
        self._config = config
        self._n = n_points
        self._cropped = cropped
        self._rows = rows
        self._n_tested = n_tested
        self._earlier = earlier if n_tested else None
        self._flags: Optional[NDArray[Any]] = None  # per point: −1 not asked yet, 0, 1
        self._all: Optional[NDArray[Any]] = None

    def _test(self, points_xy: NDArray[Any]) -> NDArray[Any]:
        assert self._earlier is not None
        seen, shift = self._earlier
        cfg = self._config
        free = seen.free_space(cfg)
        half, cell = cfg.crop_half_size_m, 0.5 * cfg.motion_tolerance_m
        if len(points_xy) <= self.SMALL:
            there = transform_points(shift, cell_centres(points_xy, half, cell))
            return free.walked_in(there, half)
        centres, group = occupied_cells(points_xy, half, cell)
        walked: NDArray[Any] = free.walked_in(transform_points(shift, centres), half)[group]
        return walked

    def _cropped_rows(self, which: Any) -> NDArray[Any]:
        assert self._cropped is not None
        rows = self._rows
        if rows is None:
            every: NDArray[Any] = self._cropped[which]
            return every
        if rows.dtype == bool:
            rows = self._rows = rows.nonzero()[0]
        picked: NDArray[Any] = self._cropped[rows[which]]
        return picked

    @property
    def possible(self) -> bool:
        """Whether any point may walk at all (False without an earlier scan)."""
        return self._earlier is not None

    def of(self, index: NDArray[Any]) -> NDArray[Any]:
        """Whether each of the cloud's points `index` (int array) may be walking."""
        if self._all is not None:
            known: NDArray[Any] = self._all[index]
            return known
        if self._earlier is None:
            return np.zeros(len(index), dtype=bool)
        flags = self._flags
        if flags is None:
            flags = self._flags = np.empty(self._n, dtype=np.int8)
            flags.fill(-1)
            flags[self._n_tested :] = 0
        todo = index[flags[index] < 0]
        if len(todo):
            flags[todo] = self._test(self._cropped_rows(todo))
        answer: NDArray[Any] = flags[index] > 0
        return answer

    def all(self) -> NDArray[Any]:
        """Whether each of the cloud's points may be walking."""
        if self._all is None:
            walking = np.zeros(self._n, dtype=bool)
            if self._earlier is not None:
                walking[: self._n_tested] = self._test(self._cropped_rows(slice(None)))
            walking.flags.writeable = False
            self._all = walking
            self._flags = None
        return self._all

    def any(self) -> bool:
        """Whether any point of the cloud may be walking."""
        return self._earlier is not None and bool(self.all().any())


def virtual_force(
    points_xy: NDArray[Any], length_m: float, width_m: float, radius_m: float
) -> Tuple[float, float]:
    """The virtual repulsive force of the obstacle points (base_link), for equation 4.4b.

    Every point nearer than `radius_m` to the footprint pushes the robot away from it, with
    weight w = 1 − distance / radius_m. The thesis sums the pushes; a plain sum would make the
    force depend on the LIDAR's resolution, so the direction is the w²-weighted sum of the unit
    pushes and the strength |F| is the largest w (1 at contact, 0 beyond the radius).
    """
    if len(points_xy) == 0:
        return 0.0, 0.0
    x = points_xy[:, 0].astype(np.float64)
    y = points_xy[:, 1].astype(np.float64)
    w = 1.0 - footprint_distance(length_m, width_m, x, y) / radius_m
    near = w > 0.0
    if not near.any():
        return 0.0, 0.0
    x, y, w = x[near], y[near], w[near]
    r = np.hypot(x, y)
    r[r < 1e-9] = 1e-9
    w2 = w * w
    sx = -float(np.sum(w2 * x / r))
    sy = -float(np.sum(w2 * y / r))
    norm = math.hypot(sx, sy)
    if norm < 1e-12:
        return 0.0, 0.0
    strength = float(w.max())
    return strength * sx / norm, strength * sy / norm


class SafetyMonitor:
    """Obstacle detection with lag correction, teammate masking and latched stop flags.

    `process_cloud` handles a new cloud (the expensive part, once per scan); `assess` re-uses
    the last cloud at any later pose (cheap: a rigid shift of the few points that survived the
    crop), which `RobotRuntime.step` does every control period.
    """

    def __init__(
        self,
        length_m: float,
        width_m: float,
        brake_decel_m_s2: float,
        config: Optional[SafetyConfig] = None,
        v_max_m_s: float = 1.0,
    ) -> None:
        self.config = config or SafetyConfig()
        self.length_m = length_m
        self.width_m = width_m
        self.v_max_m_s = v_max_m_s
        decel = self.config.brake_decel_m_s2
        self.brake_decel_m_s2 = float(decel if decel is not None else brake_decel_m_s2)
        if self.brake_decel_m_s2 <= 0.0:
            raise ValueError("brake deceleration must be positive")
        self.cloud: Optional[ObstacleCloud] = None
        self.state = SafetyState()
        self._seen: List[_Seen] = []
        """The recent clouds, for the walking test (`_motion`)."""
        # Speed (signed) and path curvature the flags were last decided on; process_cloud
        # re-uses them.
        self._speed_m_s = 0.0
        # ((v_max, deceleration), release distances front and rear) of the last decision
        self._release: Tuple[Tuple[float, float], float, float] = ((math.nan, math.nan), 0.0, 0.0)
        # The last shifted points and lane distances: a step right after a cloud's arrival
        # asks again at the same pose (the simulator's steps do, every time).
        self._shifted: Tuple[Optional[ObstacleCloud], Optional[Pose], Optional[NDArray[Any]]] = (
            None,
            None,
            None,
        )
        self._lanes: Tuple[
            Optional[NDArray[Any]], Optional[WalkingTest], float, float, Tuple[float, float]
        ] = (None, None, 0.0, 0.0, (math.inf, math.inf))
        """(points, their walking test, side margin of walking points, curvature, lane
        distances) of the last decision. The test too: a `LayeredScan` handed over again
        hands out the same points, for a cloud whose points may walk differently."""
        self._curvature_1_m = 0.0

    @classmethod
    def of(cls, spec: "RobotSpec", config: Optional[SafetyConfig] = None) -> "SafetyMonitor":
        """The monitor of a robot of `spec`: its footprint, deceleration (a_max) and top speed."""
        return cls(spec.length_m, spec.width_m, spec.a_max_m_s2, config, spec.v_max_m_s)

    def limit_front(self, speed_m_s: float) -> float:
        """Front stop distance (m) at forward speed `speed_m_s`."""
        c = self.config
        return stop_distance(
            c.stop_distance_front_m, speed_m_s, c.reaction_time_s, self.brake_decel_m_s2
        )

    def limit_rear(self, speed_m_s: float) -> float:
        """Rear stop distance (m) at backward speed `speed_m_s` (≥ 0)."""
        c = self.config
        return stop_distance(
            c.stop_distance_rear_m, speed_m_s, c.reaction_time_s, self.brake_decel_m_s2
        )

    def process_cloud(
        self,
        arrival_s: float,
        stamp_s: float,
        points_xyz: Union[NDArray[Any], LayeredScan],
        pose_at_stamp: Optional[Pose],
        pose_now: Optional[Pose],
        teammates: Sequence[TeammateFootprint] = (),
    ) -> ObstacleReport:
        """Detect obstacles in a new cloud (base_link at `stamp_s`) and update the flags.

        `pose_at_stamp` and `pose_now` are the robot's world poses at the stamp and now; both
        None when it has no pose yet (then nothing is shifted and no teammate is masked).
        A `LayeredScan` gives the same results as its cloud, faster (its repeated points are
        handled once).
        """
        cfg = self.config
        counts: Optional[NDArray[Any]] = None
        if isinstance(points_xyz, LayeredScan):
            cropped, counts = points_xyz.crop(
                cfg.crop_half_size_m, cfg.min_height_m, cfg.max_height_m
            )
            n_input = len(points_xyz)
        else:
            cropped = crop_cloud(points_xyz, cfg)
            n_input = int(np.shape(points_xyz)[0])
        points, point_counts = cropped, counts
        n_others = len(cropped)
        n_masked = 0
        is_other: Optional[NDArray[Any]] = None  # None: every cropped point
        if pose_at_stamp is None:
            pose_now = None
        else:
            index, inside = inside_teammates(
                cropped, pose_at_stamp, teammates, cfg.teammate_margin_m, cfg.crop_half_size_m
            )
            if inside is not None:
                anyone = np.logical_or.reduce(inside, axis=0)  # no Python wrapper
                is_other = ~anyone
                others = cropped.compress(is_other, axis=0)
                n_others = len(others)
                ignored_rows = [r for r, k in enumerate(index) if teammates[k].on_plan]
                everyone_on_plan = len(ignored_rows) == len(index)
                if ignored_rows:
                    ignored = (
                        anyone
                        if everyone_on_plan
                        else np.logical_or.reduce(inside[ignored_rows], axis=0)
                    )
                    if counts is None:
                        n_masked = int(np.count_nonzero(ignored))
                    elif not everyone_on_plan:
                        n_masked = int(np.add.reduce(counts.compress(ignored)))
                if everyone_on_plan:  # every teammate in reach is ignored: the others stay
                    points = others
                    if counts is not None:
                        point_counts = counts.compress(is_other)
                        n_masked = int(np.add.reduce(counts) - np.add.reduce(point_counts))
                else:
                    if ignored_rows:
                        anyone &= ~ignored
                    # Off-plan teammates stay obstacles, after the others (never "walking").
                    points = np.concatenate([others, cropped.compress(anyone, axis=0)])
                    if counts is not None:
                        point_counts = np.concatenate(
                            [counts.compress(is_other), counts.compress(anyone)]
                        )
        motion: Optional[WalkingTest] = None
        if cfg.person_speed_m_s > 0.0:
            motion = self._motion(stamp_s, pose_at_stamp, cropped, is_other, len(points), n_others)
        points.flags.writeable = False  # the cloud's points are shared with what it hands out
        self.cloud = cloud = ObstacleCloud(
            stamp_s,
            arrival_s,
            pose_at_stamp,
            points,
            n_input,
            n_masked,
            motion=motion,
            counts=point_counts,
        )
        points_now = self.points_at(pose_now)
        state = self._decide(
            points_now, motion, self._speed_m_s, arrival_s - stamp_s, self._curvature_1_m
        )
        return ObstacleReport(
            stamp_s, arrival_s, state, cloud.expanded(points_now), n_input, n_masked
        )

    def _motion(
        self,
        stamp_s: float,
        pose_at_stamp: Optional[Pose],
        cropped: NDArray[Any],
        is_other: Optional[NDArray[Any]],
        n_points: int,
        n_others: int,
    ) -> WalkingTest:
        """The walking test of a new cloud — its `n_others` first points are `cropped`'s
        selected by `is_other` (None: all), the rest off-plan teammates' — against the cloud
        `motion_window_s` earlier (see `walked_in`), and the new cloud remembered (all its
        cropped points, teammates' too: they tell where the rays ended). Without a pose or
        an earlier cloud nothing walks: there is no evidence of motion (the robot stands then
        — it waits for its first clouds and poses before the start).

        Nothing is computed here: `WalkingTest` tests a point when a stop lane asks about it,
        and a remembered cloud's occupied cells are made when a later one is tested against
        it. A LIDAR's column of beams hits a wall many times at one x, y: the test runs on
        the occupied cells of a grid over the crop square (`occupied_cells`), once for all
        the points in a cell (the benchmark's 131,072-point Ouster cloud keeps 36,481 points
        in the crop, in 159 cells), and the clouds are remembered as their occupied cells."""
        cfg = self.config
        if pose_at_stamp is None:
            self._seen = []
            return WalkingTest(cfg, n_points)
        earlier = None
        for entry in self._seen:
            if entry.stamp_s <= stamp_s - cfg.motion_window_s + 1e-6:
                earlier = entry
        keep_from = stamp_s - 2.0 * cfg.motion_window_s
        self._seen = [e for e in self._seen if keep_from <= e.stamp_s < stamp_s]
        self._seen.append(_Seen(stamp_s, pose_at_stamp, cropped))
        if earlier is None:
            return WalkingTest(cfg, n_points)
        shift = relative(earlier.pose, pose_at_stamp)
        return WalkingTest(cfg, n_points, cropped, is_other, n_others, (earlier, shift))

    def points_at(self, pose_now: Optional[Pose]) -> NDArray[Any]:
        """The last cloud's obstacle points in base_link at `pose_now` (float32, (M, 2))."""
        cloud = self.cloud
        if cloud is None:
            return np.empty((0, 2), dtype=np.float32)
        if cloud.pose_at_stamp is None or pose_now is None or len(cloud.points_xy) == 0:
            return cloud.points_xy
        known_cloud, known_pose, known_points = self._shifted
        if known_cloud is cloud and known_pose == pose_now and known_points is not None:
            return known_points
        shift = relative(pose_now, cloud.pose_at_stamp)
        if shift == (0.0, 0.0, 0.0):
            return cloud.points_xy
        points = transform_points(shift, cloud.points_xy)
        points.flags.writeable = False  # handed out again: nobody may change it
        self._shifted = (cloud, pose_now, points)
        return points

    def assess(
        self,
        pose_now: Optional[Pose],
        v_now_m_s: float,
        t_s: Optional[float] = None,
        curvature_1_m: float = 0.0,
    ) -> SafetyState:
        """Update and return the stop flags for a robot at `pose_now` moving at `v_now_m_s`
        (signed, m/s: the larger in magnitude of commanded and measured speed) at time `t_s`
        (robot clock; None: the cloud's age at arrival is used to widen the lanes), about to
        drive a path of curvature `curvature_1_m` (the lanes follow it: `lane_distances`)."""
        self._speed_m_s = v_now_m_s
        self._curvature_1_m = curvature_1_m
        cloud = self.cloud
        age_s = 0.0
        if cloud is not None:
            age_s = (t_s if t_s is not None else cloud.arrival_s) - cloud.stamp_s
        motion = None if cloud is None else cloud.motion
        return self._decide(self.points_at(pose_now), motion, v_now_m_s, age_s, curvature_1_m)

    def side_margin(self, age_s: float, speed_m_s: float = 0.0) -> float:
        """How far beyond the robot's sides the lanes reach for a cloud `age_s` old, at
        `speed_m_s`: as far as a person walks until the robot stands — the cloud's age, the
        reaction time and the braking time (see `SafetyConfig.person_speed_m_s`)."""
        cfg = self.config
        if cfg.person_speed_m_s <= 0.0:
            return cfg.side_margin_m
        walk_s = max(age_s, 0.0) + cfg.reaction_time_s + abs(speed_m_s) / self.brake_decel_m_s2
        return cfg.side_margin_m + cfg.person_speed_m_s * walk_s

    def _decide(
        self,
        points_now: NDArray[Any],
        motion: Optional[WalkingTest],
        v_m_s: float,
        age_s: float,
        curvature_1_m: float = 0.0,
    ) -> SafetyState:
        cfg = self.config
        side_m = self.side_margin(age_s, v_m_s)
        if self.state.stop_front or self.state.stop_rear:
            # Like the release distance, the lanes of a raised flag keep the width they had
            # when it was raised: a robot that stopped would speed up again and stop again.
            side_m = max(side_m, self.state.side_margin_m)
        # Walking people get the wide lanes; walls, boxes, people standing and teammates
        # (whose motion their broadcasts tell) the fixed ones. The points_now of a cloud are
        # the same array until the robot moves: a step right after the cloud's arrival asks
        # again at the same pose (the simulator's steps do, every time).
        if motion is not None and not motion.possible:
            motion = None
        wide_m = cfg.side_margin_m if motion is None else side_m
        known_points, known_motion, known_side, known_k, known_lanes = self._lanes
        if (
            known_points is points_now
            and known_motion is motion
            and known_side == wide_m
            and known_k == curvature_1_m
        ):
            front_m, rear_m = known_lanes
        else:
            if motion is None:
                front_m, rear_m = lane_distances(
                    points_now, self.length_m, self.width_m, wide_m, curvature_1_m
                )
            else:
                front_m, rear_m = walking_lane_distances(
                    points_now,
                    self.length_m,
                    self.width_m,
                    cfg.side_margin_m,
                    wide_m,
                    motion,
                    curvature_1_m,
                )
            self._lanes = (points_now, motion, wide_m, curvature_1_m, (front_m, rear_m))
        front_limit = self.limit_front(max(v_m_s, 0.0))
        rear_limit = self.limit_rear(max(-v_m_s, 0.0))
        key = (self.v_max_m_s, self.brake_decel_m_s2)
        known, release_front, release_rear = self._release
        if known != key:  # the first decision, or a new top speed or deceleration
            release_front = self.limit_front(self.v_max_m_s) + cfg.release_margin_m
            release_rear = self.limit_rear(self.v_max_m_s) + cfg.release_margin_m
            self._release = (key, release_front, release_rear)
        stop_front = self._latch(self.state.stop_front, front_m, front_limit, release_front)
        stop_rear = self._latch(self.state.stop_rear, rear_m, rear_limit, release_rear)
        self.state = SafetyState(
            stop_front, stop_rear, front_m, rear_m, front_limit, rear_limit, side_m
        )
        return self.state

    @staticmethod
    def _latch(raised: bool, distance_m: float, raise_below_m: float, release_at_m: float) -> bool:
        if distance_m < raise_below_m:
            return True
        if raised:
            return distance_m < release_at_m
        return False

    def force(self, pose_now: Pose) -> Tuple[float, float]:
        """The virtual force of the last cloud's obstacles at `pose_now` (base_link)."""
        points = self.points_at(pose_now)
        if self.cloud is not None:
            points = self.cloud.expanded(points)  # every occurrence pushes, as in the cloud
        return virtual_force(points, self.length_m, self.width_m, self.config.force_radius_m)

    def clear(self) -> None:
        """Forget the last cloud and the flags (after an operator reset)."""
        self.cloud = None
        self.state = SafetyState()
        self._seen = []


def gate(command: VelocityCommand, state: SafetyState) -> Tuple[VelocityCommand, bool]:
    """(command allowed by the stop flags, whether it was held back).

    `stop_front` stops a forward command (the robot stands, it does not spin in front of a
    person); a reversing command passes. `stop_rear` is the mirror image.
    """
    if state.stop_front and command.v_m_s > 0.0:
        return VelocityCommand(0.0, 0.0), True
    if state.stop_rear and command.v_m_s < 0.0:
        return VelocityCommand(0.0, 0.0), True
    return command, False


class Announcer:
    """Says the stop sentence when an obstacle stop begins, then beeps every `period_s` until
    the way is clear (thesis §5.2)."""

    def __init__(self, period_s: float = 3.0, sentence: str = STOP_SENTENCE) -> None:
        self.period_s = period_s
        self.sentence = sentence
        self.blocked_since_s: Optional[float] = None
        self._next_beep_s = math.inf

    def update(self, t_s: float, blocked: bool) -> List[RuntimeEvent]:
        """The announcements due at t_s, given whether the robot is held back by an obstacle."""
        if not blocked:
            if self.blocked_since_s is None:
                return []
            held = t_s - self.blocked_since_s
            self.blocked_since_s = None
            self._next_beep_s = math.inf
            return [
                RuntimeEvent(t_s, "clear", "way is clear after {:.1f} s".format(held), "safety")
            ]
        if self.blocked_since_s is None:
            self.blocked_since_s = t_s
            self._next_beep_s = t_s + self.period_s
            return [RuntimeEvent(t_s, "say", self.sentence, "safety")]
        if t_s + 1e-9 >= self._next_beep_s:
            # One beep even if steps were missed; the next one stays on the 3 s grid.
            while self._next_beep_s <= t_s + 1e-9:
                self._next_beep_s += self.period_s
            return [RuntimeEvent(t_s, "beep", "", "safety")]
        return []


class Watchdog:
    """Failure detection (thesis §5.1): a fault after `max_pose_failures` consecutive pose
    lookup failures, or when no cloud has arrived for more than `lidar_timeout_s` (armed by
    the first cloud). Faults are reported once; the robot latches them."""

    def __init__(
        self, lidar_timeout_s: float = 0.3, max_pose_failures: int = 3, pose_timeout_s: float = 0.5
    ) -> None:
        self.lidar_timeout_s = lidar_timeout_s
        self.max_pose_failures = max_pose_failures
        self.pose_timeout_s = pose_timeout_s
        self.pose_failures = 0
        self.last_pose_failure = ""
        self.last_cloud_arrival_s: Optional[float] = None

    def pose_ok(self) -> None:
        """A pose lookup succeeded: the failure count starts again."""
        self.pose_failures = 0

    def pose_failed(self, reason: str) -> Optional[str]:
        """Count a failed lookup; the fault text once the count reaches the limit."""
        self.pose_failures += 1
        self.last_pose_failure = reason
        if self.pose_failures >= self.max_pose_failures:
            return "pose lookup failed {} times in a row (last: {})".format(
                self.pose_failures, reason or "no reason given"
            )
        return None

    def cloud_arrived(self, arrival_s: float) -> None:
        """A cloud arrived at `arrival_s` (robot clock)."""
        if self.last_cloud_arrival_s is None or arrival_s > self.last_cloud_arrival_s:
            self.last_cloud_arrival_s = arrival_s

    def check(self, t_s: float, newest_pose_s: Optional[float] = None) -> Optional[str]:
        """The fault text if the last cloud arrived more than the LIDAR timeout before t_s, or
        the newest pose (stamped `newest_pose_s`) is older than the pose timeout."""
        last = self.last_cloud_arrival_s
        # 1e-9: 10.3 - 10.0 is 0.30000000000000071 in floating point, which is not "more".
        if last is not None and t_s - last > self.lidar_timeout_s + 1e-9:
            return "no LIDAR cloud for {:.2f} s (limit {:.2f} s)".format(
                t_s - last, self.lidar_timeout_s
            )
        if newest_pose_s is not None and t_s - newest_pose_s > self.pose_timeout_s + 1e-9:
            return "no new pose for {:.2f} s (limit {:.2f} s)".format(
                t_s - newest_pose_s, self.pose_timeout_s
            )
        return None

    def reset(self, t_s: float) -> None:
        """Start afresh at t_s (operator reset): no failures counted, and if a cloud had ever
        arrived the LIDAR timer restarts now — a LIDAR that is still silent faults again
        0.3 s later instead of being forgotten."""
        self.pose_failures = 0
        if self.last_cloud_arrival_s is not None:
            self.last_cloud_arrival_s = max(self.last_cloud_arrival_s, t_s)
