"""Contacts and clearances between robot footprints and everything else, continuous in time.

The footprints' distances to the other robots, the walls, the obstacles' edges and the
spectators' circles are bounded cheaply from below (centre distances minus the footprints'
half-diagonals). A distance is computed exactly (`choreolang.verify.footprint`, the verifier's
geometry) only where the bound is below the smallest distance seen so far — so the reported
minimum is exact at every control step — or where a contact is possible within the period: a
distance can shrink by at most the sum of how far the two bodies moved, so if the distances at
the period's start and end add up to more than that, the bodies cannot have touched in between.
Only those pairs are checked at every kinematic sub-step.

Nothing in the run depends on contacts (bodies do not push each other), so the periods are
gathered and worked out many at once (`BATCH_PERIODS`), as arrays over periods × pairs; what
is found is the same as period by period, and `contacts` and `clearance` are up to date
whenever they are read.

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


BATCH_PERIODS = 64
"""Control periods gathered before their contacts and clearances are worked out together."""

Touch = tuple[float, int, str, float, dict[str, float]]
"""A contact found within a period: (time, robot, other body, relative speed, speeds)."""


@dataclass(frozen=True)
class _Period:
    """One control period waiting to be accounted for."""

    t0_s: float
    motion: Motion
    spectators_start: FloatArray
    spectators_end: FloatArray
    others: _Others
    """The other bodies at the period's end."""
    appeared: list[Touch]
    """Robots inside a body that appeared at the period's start (or outside the room)."""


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
        self._pair_half_diagonals = (
            self.half_diagonal[self.pair_a] + self.half_diagonal[self.pair_b]
        )
        self._clearance: dict[str, float] = {}
        self._contacts: list[Contact] = []
        self._static: dict[tuple[bool, ...], _Others] = {}
        self._present: tuple[bool, ...] | None = None
        self._pending: list[_Period] = []
        self._accounted = False
        self._touching: set[tuple[str, str]] = set()

    @property
    def clearance(self) -> dict[str, float]:
        """Smallest distance seen per kind of neighbour: robots, walls, obstacles, spectators
        (absent: there is none)."""
        self._account()
        return self._clearance

    @property
    def contacts(self) -> list[Contact]:
        """Every contact so far, as found (period by period)."""
        self._account()
        return self._contacts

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

    # --- exact distances --------------------------------------------------------------------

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
        if value < self._clearance.get(kind, math.inf):
            self._clearance[kind] = value

    def _note_kinds(self, others: _Others, segs: IntArray, values: FloatArray) -> None:
        """Note `values` (rows: the entries `segs` of `others`) under their kinds."""
        if others.single_kind is not None:
            self._note(others.single_kind, values)
            return
        for code, kind in enumerate(KINDS):
            self._note(kind, values[others.kind[segs] == code])

    # --- the periods -----------------------------------------------------------------------

    def update(
        self,
        t0_s: float,
        motion: Motion,
        present: tuple[bool, ...],
        spectators_start: FloatArray,
        spectators_end: FloatArray,
    ) -> None:
        """Account for one control period from `t0_s`: clearances at its end, contacts within
        (worked out for many periods together; `contacts` and `clearance` are up to date
        whenever read). `motion`'s arrays must not change afterwards."""
        appeared: list[Touch] = []
        if present != self._present:
            self._account()  # the periods with the bodies that were there
            appeared = self._appeared(t0_s, motion.start, present)
            self._present = present
        others = self._others(present, spectators_end)
        self._pending.append(
            _Period(t0_s, motion, spectators_start, spectators_end, others, appeared)
        )
        if len(self._pending) >= BATCH_PERIODS or not self._accounted:
            # The first period alone: until a smallest distance is known, every one is exact.
            self._accounted = True
            self._account()

    def _account(self) -> None:
        """Work out the pending periods: T periods, with the poses at their T + 1 ends."""
        periods = self._pending
        if not periods:
            return
        self._pending = []
        poses = np.stack([periods[0].motion.start] + [p.motion.end for p in periods])
        reach = np.stack([p.motion.reach_m for p in periods])  # (T, R)
        found: list[list[Touch]] = [list(p.appeared) for p in periods]
        if len(self.pair_a):
            self._pairs(periods, poses, reach, found)
        if len(periods[0].others.start):
            self._bodies(periods, poses, reach, found)
        for touches in found:
            touching: set[tuple[str, str]] = set()
            for t, i, other, relative, speeds in touches:
                key = (self.roles[i], other)
                if key in touching:
                    continue
                touching.add(key)
                if key not in self._touching:  # else the same contact as in the last period
                    self._contacts.append(Contact(t, self.roles[i], other, relative, speeds))
            self._touching = touching

    def _pairs(
        self,
        periods: list[_Period],
        poses: FloatArray,
        reach: FloatArray,
        found: list[list[Touch]],
    ) -> None:
        """Robot–robot distances and contacts of `periods`."""
        a, b = self.pair_a, self.pair_b
        # Lower bounds: centre distance minus half-diagonals, (T + 1, P).
        d = poses[:, a, :2] - poses[:, b, :2]
        bound = np.hypot(d[..., 0], d[..., 1]) - self._pair_half_diagonals
        moved = reach[:, a] + reach[:, b] + 1e-9  # (T, P)
        # A distance can shrink by at most how far the two bodies moved: where the bounds at
        # a period's start and end add up to more than that, the bodies did not touch.
        near = bound[:-1] + bound[1:] <= moved
        need = np.zeros(bound.shape, bool)
        need[1:] = near | (bound[1:] < self._clearance.get("robots", math.inf))
        need[:-1] |= near
        t, p = np.nonzero(need)
        at = self._pair_exact(poses[t, a[p]], poses[t, b[p]], a[p], b[p])
        self._note("robots", at[t > 0])  # the period ends (the first start is none)
        exact = np.zeros(bound.shape)
        exact[t, p] = at
        possible = near & (exact[:-1] + exact[1:] <= moved)
        for n in np.flatnonzero(possible.any(axis=1)).tolist():
            self._check_pairs(periods[n], np.flatnonzero(possible[n]), found[n])

    def _check_pairs(self, period: _Period, suspects: IntArray, found: list[Touch]) -> None:
        """Contacts of the pairs `suspects` within `period`, at every sub-step."""
        motion = period.motion
        h = motion.period_s / motion.substeps
        ia, ib = self.pair_a[suspects], self.pair_b[suspects]
        sub_a, sub_b = motion.sub_poses(ia), motion.sub_poses(ib)
        d = self._pair_exact(sub_a, sub_b, ia, ib)  # (n, K + 1)
        self._note("robots", d)
        vel_a, vel_b = motion.sub_velocities(ia), motion.sub_velocities(ib)
        for p in range(len(suspects)):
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
            found.append(
                (period.t0_s + k * h, i, self.roles[j], float(np.hypot(*(va - vb))), speeds)
            )

    def _bodies(
        self,
        periods: list[_Period],
        poses: FloatArray,
        reach: FloatArray,
        found: list[list[Touch]],
    ) -> None:
        """Distances and contacts of the robots and the other bodies in `periods` (the same
        bodies throughout; spectators walk)."""
        others = periods[0].others
        n_static = len(others.start) - others.moving
        e = others.edge  # the same at every end: spectators are points
        if others.moving:
            first = self._others(self._present or (), periods[0].spectators_start)
            start = np.stack([first.start] + [p.others.start for p in periods])  # (T + 1, S, 2)
            end = start.copy()
            end[:, :n_static] = others.end[:n_static]
            ax, ay = start[:, None, :, 0], start[:, None, :, 1]
        else:
            start = end = np.empty(0)
            ax, ay = others.start[:, 0], others.start[:, 1]
        # Lower bounds: centre to segment minus half-diagonal and radius, (T + 1, R, S).
        centre = _point_segment_distance(
            poses[..., 0:1], poses[..., 1:2], ax, ay, e[:, 0], e[:, 1], others.safe_length_sq
        )
        bound = centre - self.half_diagonal[:, None] - others.radius
        moved = reach[:, :, None] + 1e-9  # (T, R, 1)
        if others.moving:
            walked = np.zeros((len(periods), len(others.start)))
            walked[:, n_static:] = np.hypot(*(start[1:, n_static:] - start[:-1, n_static:]).T).T
            moved = moved + walked[:, None, :]
        near = bound[:-1] + bound[1:] <= moved
        best = np.array([self._clearance.get(k, math.inf) for k in KINDS])[others.kind]
        need = np.zeros(bound.shape, bool)
        need[1:] = near | (bound[1:] < best)
        need[:-1] |= near
        t, r, s = np.nonzero(need)
        if others.moving:
            at = self._other_exact(poses[t, r], r, start[t, s], end[t, s], others.radius[s])
        else:
            at = self._other_exact(poses[t, r], r, others.start[s], others.end[s], others.radius[s])
        later = t > 0
        self._note_kinds(others, s[later], at[later])
        exact = np.zeros(bound.shape)
        exact[t, r, s] = at
        possible = near & (exact[:-1] + exact[1:] <= moved)
        for n in np.flatnonzero(possible.any(axis=(1, 2))).tolist():
            robots, segs = np.nonzero(possible[n])
            self._check_others(periods[n], robots, segs, found[n])

    def _check_others(
        self, period: _Period, robots: IntArray, segs: IntArray, found: list[Touch]
    ) -> None:
        """Contacts of robots `robots` with bodies `segs` within `period`, at every sub-step."""
        motion, others = period.motion, period.others
        spectators_start, spectators_end = period.spectators_start, period.spectators_end
        h = motion.period_s / motion.substeps
        n_static = len(others.start) - others.moving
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
            found.append((period.t0_s + k * h, i, name, relative, speeds))

    def _appeared(self, t0: float, poses: FloatArray, present: tuple[bool, ...]) -> list[Touch]:
        """Robots inside an obstacle that is there now, or outside the room."""
        ws = self.world
        x, y = poses[:, 0], poses[:, 1]
        touches: list[Touch] = []
        for obstacle, here in zip(ws.obstacles, present, strict=True):
            if here and obstacle.polygon is not None:
                for i in np.nonzero(points_in_polygon(x, y, obstacle.polygon))[0]:
                    touches.append((t0, int(i), obstacle.name, 0.0, {}))
        if ws.room_polygon is not None and self._present is None:
            for i in np.nonzero(~points_in_polygon(x, y, ws.room_polygon))[0]:
                touches.append((t0, int(i), "wall", 0.0, {}))
        return touches


def _velocity(pose: FloatArray, twist: FloatArray) -> FloatArray:
    """World velocity (2,) of a robot at `pose` driving at `twist` (v, ω)."""
    return float(twist[0]) * np.array([math.cos(pose[2]), math.sin(pose[2])])
