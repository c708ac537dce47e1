"""Contacts and clearances between robot footprints and everything else, continuous in time.

Every control period the footprints' distances to the other robots, the walls, the obstacles'
edges and the spectators' circles are bounded cheaply from below (centre distances minus the
footprints' half-diagonals). A distance is computed exactly (`choreolang.verify.footprint`, the
verifier's geometry) only where the bound is below the smallest distance seen so far — so the
reported minimum is exact at every control step — or where a contact is possible within the
period: a distance can shrink by at most the sum of how far the two bodies moved, so if the
distances at the period's start and end add up to more than that, the bodies cannot have
touched in between. Only those pairs are checked at every kinematic sub-step.

An obstacle that appears on top of a robot, or a robot that starts inside one or outside the
room, is a contact at that instant.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from choreolang.sim.kinematics import Motion
from choreolang.sim.world_state import WorldState
from choreolang.verify.footprint import box_distance, box_segment_distance, points_in_polygon

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

KINDS = ("walls", "obstacles", "spectators")
"""Kinds of things that are not robots, in the order of their codes."""


@dataclass(frozen=True)
class Contact:
    """Two bodies touching, from `t_s` (true time): robots by role, obstacles and spectators
    by name, walls as "wall". `speed_m_s` is their relative speed then; `speeds_m_s` each
    moving body's own speed (obstacles and walls stand still)."""

    t_s: float
    a: str
    b: str
    speed_m_s: float
    speeds_m_s: dict[str, float]


@dataclass(frozen=True)
class _Others:
    """The non-robot bodies of one period as segments: start (S, 2), end (S, 2), radius (S,),
    kind code (S,), name (S,); spectators are zero-length segments with their radius."""

    start: FloatArray
    end: FloatArray
    radius: FloatArray
    kind: IntArray
    names: tuple[str, ...]
    moving: int
    """How many of the last entries move (the spectators)."""
    edge: FloatArray = field(init=False, repr=False)
    """end − start (S, 2)."""
    single_kind: str | None = field(init=False, repr=False)
    """The kind of every entry when they are all of one kind (None: mixed, or none)."""

    safe_length_sq: FloatArray = field(init=False, repr=False)
    """Squared length of each segment, 1 for a point (`_point_segment_distance`)."""

    def __post_init__(self) -> None:
        edge = self.end - self.start
        object.__setattr__(self, "edge", edge)
        length_sq = edge[:, 0] * edge[:, 0] + edge[:, 1] * edge[:, 1]
        object.__setattr__(self, "safe_length_sq", np.where(length_sq > 0.0, length_sq, 1.0))
        kinds = set(self.kind.tolist())
        object.__setattr__(self, "single_kind", KINDS[kinds.pop()] if len(kinds) == 1 else None)


def _point_segment_distance(
    px: FloatArray,
    py: FloatArray,
    ax: FloatArray,
    ay: FloatArray,
    ex: FloatArray,
    ey: FloatArray,
    safe: FloatArray | None = None,
) -> FloatArray:
    """Distance of points (R, 1) to segments a + u·e (S,), as (R, S); `safe`: the segments'
    squared lengths with 1 for a point (computed when not given)."""
    if safe is None:
        length_sq = ex * ex + ey * ey
        safe = np.where(length_sq > 0.0, length_sq, 1.0)
    # min(max(·)) is np.clip but for the sign of a zero, which no distance shows.
    u = np.minimum(np.maximum(((px - ax) * ex + (py - ay) * ey) / safe, 0.0), 1.0)
    distance: FloatArray = np.hypot(px - (ax + u * ex), py - (ay + u * ey))
    return distance


class ContactMonitor:
    """Tracks the clearances of R robots and records contacts (see the module docstring)."""

    def __init__(
        self,
        roles: Sequence[str],
        lengths_m: FloatArray,
        widths_m: FloatArray,
        world: WorldState,
    ) -> None:
        self.roles = tuple(roles)
        self.world = world
        self.hl = 0.5 * np.asarray(lengths_m, dtype=float)
        self.hw = 0.5 * np.asarray(widths_m, dtype=float)
        self.half_diagonal = np.hypot(self.hl, self.hw)
        n = len(self.roles)
        pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
        self.pair_a = np.array([p[0] for p in pairs], dtype=np.int64)
        self.pair_b = np.array([p[1] for p in pairs], dtype=np.int64)
        self._half_diagonal_a = self.half_diagonal[self.pair_a]
        self._half_diagonal_b = self.half_diagonal[self.pair_b]
        self.clearance: dict[str, float] = {}
        """Smallest distance seen per kind of neighbour: robots, walls, obstacles, spectators
        (absent: there is none)."""
        self.contacts: list[Contact] = []
        self._static: dict[tuple[bool, ...], _Others] = {}
        self._present: tuple[bool, ...] | None = None
        self._prev_pairs: FloatArray | None = None
        self._prev_others: FloatArray | None = None
        # Which entries of _prev_pairs and _prev_others are exact distances (None: none).
        self._prev_pairs_exact: NDArray[np.bool_] | None = None
        self._prev_others_exact: NDArray[np.bool_] | None = None
        self._touching: set[tuple[str, str]] = set()

    # --- the bodies -------------------------------------------------------------------------

    def _static_others(self, present: tuple[bool, ...]) -> _Others:
        cached = self._static.get(present)
        if cached is not None:
            return cached
        ws = self.world
        starts, ends, kinds, names = [ws.walls.start], [ws.walls.end], [], []
        kinds.append(np.full(len(ws.walls), KINDS.index("walls")))
        names += ["wall"] * len(ws.walls)
        for obstacle, here in zip(ws.obstacles, present, strict=True):
            if here:
                starts.append(obstacle.start)
                ends.append(obstacle.end)
                kinds.append(np.full(len(obstacle.start), KINDS.index("obstacles")))
                names += [obstacle.name] * len(obstacle.start)
        start = np.concatenate(starts).reshape(-1, 2)
        others = _Others(
            start,
            np.concatenate(ends).reshape(-1, 2),
            np.zeros(len(start)),
            np.concatenate(kinds).astype(np.int64),
            tuple(names),
            0,
        )
        self._static[present] = others
        return others

    def _others(self, present: tuple[bool, ...], spectators: FloatArray) -> _Others:
        static = self._static_others(present)
        if len(spectators) == 0:
            return static
        ws = self.world
        n = len(spectators)
        return _Others(
            np.concatenate([static.start, spectators]),
            np.concatenate([static.end, spectators]),
            np.concatenate([static.radius, ws.spectator_radii]),
            np.concatenate([static.kind, np.full(n, KINDS.index("spectators"), np.int64)]),
            static.names + ws.spectator_names,
            n,
        )

    # --- bounds and exact distances ---------------------------------------------------------

    def _pair_bounds(self, poses: FloatArray) -> FloatArray:
        a, b = self.pair_a, self.pair_b
        centre = np.hypot(poses[a, 0] - poses[b, 0], poses[a, 1] - poses[b, 1])
        bound: FloatArray = centre - self._half_diagonal_a - self._half_diagonal_b
        return bound

    def _other_bounds(self, poses: FloatArray, others: _Others) -> FloatArray:
        e = others.edge
        d = _point_segment_distance(
            poses[:, 0:1],
            poses[:, 1:2],
            others.start[:, 0],
            others.start[:, 1],
            e[:, 0],
            e[:, 1],
            others.safe_length_sq,
        )
        bound: FloatArray = d - self.half_diagonal[:, None] - others.radius[None, :]
        return bound

    def _pair_exact(self, pa: FloatArray, pb: FloatArray, a: IntArray, b: IntArray) -> FloatArray:
        """Exact distances between the footprints of robots `a` at poses `pa` (n, ..., 3) and
        robots `b` at `pb`."""
        extra = (slice(None),) + (None,) * (pa.ndim - 2)
        distance: FloatArray = box_distance(
            pa[..., 0],
            pa[..., 1],
            np.cos(pa[..., 2]),
            np.sin(pa[..., 2]),
            self.hl[a][extra],
            self.hw[a][extra],
            pb[..., 0],
            pb[..., 1],
            np.cos(pb[..., 2]),
            np.sin(pb[..., 2]),
            self.hl[b][extra],
            self.hw[b][extra],
        )
        return distance

    def _other_exact(
        self,
        poses: FloatArray,
        robots: IntArray,
        start: FloatArray,
        end: FloatArray,
        radius: FloatArray,
    ) -> FloatArray:
        """Exact distances of footprints `poses` (n, ..., 3) of `robots` to segments (n, ..., 2)
        grown by `radius` (n,)."""
        extra = (slice(None),) + (None,) * (poses.ndim - 2)
        d: FloatArray = box_segment_distance(
            poses[..., 0],
            poses[..., 1],
            np.cos(poses[..., 2]),
            np.sin(poses[..., 2]),
            self.hl[robots][extra],
            self.hw[robots][extra],
            start[..., 0],
            start[..., 1],
            end[..., 0],
            end[..., 1],
        )
        grown: FloatArray = d - radius[extra]
        return grown

    def _note(self, kind: str, values: FloatArray) -> None:
        if values.size == 0:
            return
        value = float(values.min())
        if value < self.clearance.get(kind, math.inf):
            self.clearance[kind] = value

    def _note_kinds(self, others: _Others, segs: IntArray, values: FloatArray) -> None:
        """Note `values` (rows: the entries `segs` of `others`) under their kinds."""
        if others.single_kind is not None:
            self._note(others.single_kind, values)
            return
        for code, kind in enumerate(KINDS):
            self._note(kind, values[others.kind[segs] == code])

    # --- one period ------------------------------------------------------------------------

    def update(
        self,
        t0_s: float,
        motion: Motion,
        present: tuple[bool, ...],
        spectators_start: FloatArray,
        spectators_end: FloatArray,
    ) -> None:
        """Account for one control period from `t0_s`: clearances at its end, contacts within."""
        h = motion.period_s / motion.substeps
        touching: set[tuple[str, str]] = set()
        others = self._others(present, spectators_end)
        if present != self._present:
            self._appeared(t0_s, motion.start, present, touching)
            self._present = present
            self._prev_others = None
        # Robots that did not move at all (bit for bit): their exact distances to what did
        # not move either are last period's, which are re-used rather than worked out again.
        still = motion.stood_still()
        if len(self.pair_a):
            self._robot_pairs(t0_s, h, motion, touching, still)
        if len(others.start):
            self._robot_others(
                t0_s, h, motion, others, spectators_start, spectators_end, touching, still
            )
        self._touching = touching

    def _robot_pairs(
        self,
        t0: float,
        h: float,
        motion: Motion,
        touching: set[tuple[str, str]],
        still: NDArray[np.bool_],
    ) -> None:
        a, b = self.pair_a, self.pair_b
        if self._prev_pairs is None:
            self._prev_pairs = self._pair_bounds(motion.start)
        prev = self._prev_pairs
        bound = self._pair_bounds(motion.end)
        reach = motion.reach_m[a] + motion.reach_m[b] + 1e-9
        # Exact distances where the bound could set a new minimum or allow a contact.
        need = (bound < self.clearance.get("robots", math.inf)) | (
            self._prev_pairs + bound <= reach
        )
        known = self._prev_pairs_exact
        self._prev_pairs_exact = need
        both_still = still[a] & still[b]
        if known is not None:
            same = need & known & both_still
            if same.any():
                bound[same] = prev[same]  # noted already
                need = need & ~same
        exact = np.nonzero(need)[0]
        if len(exact):
            ea, eb = a[exact], b[exact]
            at_end = self._pair_exact(motion.end[ea], motion.end[eb], ea, eb)
            self._note("robots", at_end)
            bound[exact] = at_end
        possible = self._prev_pairs + bound <= reach
        self._prev_pairs = bound
        suspects = np.nonzero(possible)[0]
        if not len(suspects):
            return
        ia, ib = a[suspects], b[suspects]
        sub_a, sub_b = motion.sub_poses(ia), motion.sub_poses(ib)
        n = len(suspects)
        d = self._pair_exact(sub_a, sub_b, ia, ib)  # (n, K + 1)
        self._note("robots", d)
        vel_a, vel_b = motion.sub_velocities(ia), motion.sub_velocities(ib)
        for p in range(n):
            hits = np.nonzero(d[p] <= 0.0)[0]
            if not len(hits):
                continue
            k = int(hits[0])
            i, j = int(ia[p]), int(ib[p])
            va = _velocity(sub_a[p, k], vel_a[p, k])
            vb = _velocity(sub_b[p, k], vel_b[p, k])
            speeds = {
                self.roles[i]: abs(float(vel_a[p, k, 0])),
                self.roles[j]: abs(float(vel_b[p, k, 0])),
            }
            self._touch(touching, t0 + k * h, i, self.roles[j], float(np.hypot(*(va - vb))), speeds)

    def _robot_others(
        self,
        t0: float,
        h: float,
        motion: Motion,
        others: _Others,
        spectators_start: FloatArray,
        spectators_end: FloatArray,
        touching: set[tuple[str, str]],
        still: NDArray[np.bool_],
    ) -> None:
        n_static = len(others.start) - others.moving
        if self._prev_others is None or self._prev_others.shape[1] != len(others.start):
            start_others = self._others(self._present or (), spectators_start)
            self._prev_others = self._other_bounds(motion.start, start_others)
            self._prev_others_exact = None
        bound = self._other_bounds(motion.end, others)
        walked = np.zeros(len(others.start))
        if others.moving:
            walked[n_static:] = np.hypot(*(spectators_end - spectators_start).T)
        reach = motion.reach_m[:, None] + walked[None, :] + 1e-9
        best = np.array([self.clearance.get(k, math.inf) for k in KINDS])[others.kind]
        need = (bound < best[None, :]) | (self._prev_others + bound <= reach)
        known = self._prev_others_exact
        # Re-use only among bodies that stand still (the same walls and obstacles as then).
        self._prev_others_exact = None if others.moving else need
        if known is not None and not others.moving:
            same = need & known & still[:, None]
            if same.any():
                bound[same] = self._prev_others[same]  # noted already
                need = need & ~same
        robots, segs = np.nonzero(need)
        if len(robots):
            at_end = self._other_exact(
                motion.end[robots],
                robots,
                others.start[segs],
                others.end[segs],
                others.radius[segs],
            )
            self._note_kinds(others, segs, at_end)
            bound[robots, segs] = at_end
        possible = self._prev_others + bound <= reach
        self._prev_others = bound
        robots, segs = np.nonzero(possible)
        if not len(robots):
            return
        poses = motion.sub_poses(robots)  # (n, K + 1, 3)
        frac = np.arange(motion.substeps + 1) / motion.substeps
        start = np.repeat(others.start[segs][:, None, :], motion.substeps + 1, axis=1)
        end = np.repeat(others.end[segs][:, None, :], motion.substeps + 1, axis=1)
        moving = segs >= n_static
        if moving.any():
            q = segs[moving] - n_static
            path = (
                spectators_start[q][:, None, :]
                + frac[None, :, None] * (spectators_end[q] - spectators_start[q])[:, None, :]
            )
            start[moving] = path
            end[moving] = path
        d = self._other_exact(poses, robots, start, end, others.radius[segs])
        self._note_kinds(others, segs, d)
        vel = motion.sub_velocities(robots)
        for p in np.nonzero((d <= 0.0).any(axis=1))[0]:
            k = int(np.nonzero(d[p] <= 0.0)[0][0])
            i, s = int(robots[p]), int(segs[p])
            v_robot = _velocity(poses[p, k], vel[p, k])
            name = others.names[s]
            speeds = {self.roles[i]: abs(float(vel[p, k, 0]))}
            v_other = np.zeros(2)
            if s >= n_static:
                walker = s - n_static
                v_other = (spectators_end[walker] - spectators_start[walker]) / motion.period_s
                speeds[name] = float(np.hypot(*v_other))
            relative = float(np.hypot(*(v_robot - v_other)))
            self._touch(touching, t0 + k * h, i, name, relative, speeds)

    def _appeared(
        self,
        t0: float,
        poses: FloatArray,
        present: tuple[bool, ...],
        touching: set[tuple[str, str]],
    ) -> None:
        """Robots inside an obstacle that is there now, or outside the room."""
        ws = self.world
        x, y = poses[:, 0], poses[:, 1]
        for obstacle, here in zip(ws.obstacles, present, strict=True):
            if here and obstacle.polygon is not None:
                for i in np.nonzero(points_in_polygon(x, y, obstacle.polygon))[0]:
                    self._touch(touching, t0, int(i), obstacle.name, 0.0, {})
        if ws.room_polygon is not None and self._present is None:
            for i in np.nonzero(~points_in_polygon(x, y, ws.room_polygon))[0]:
                self._touch(touching, t0, int(i), "wall", 0.0, {})

    def _touch(
        self,
        touching: set[tuple[str, str]],
        t: float,
        i: int,
        other: str,
        relative_speed: float,
        speeds: dict[str, float],
    ) -> None:
        key = (self.roles[i], other)
        if key in touching:
            return
        touching.add(key)
        if key in self._touching:
            return  # the same contact as in the last period
        self.contacts.append(Contact(t, self.roles[i], other, relative_speed, speeds))


def _velocity(pose: FloatArray, twist: FloatArray) -> FloatArray:
    """World velocity (2,) of a robot at `pose` driving at `twist` (v, ω)."""
    return float(twist[0]) * np.array([math.cos(pose[2]), math.sin(pose[2])])
