"""The world as it changes during a run: obstacles appearing and removed, spectators walking,
LIDARs going silent — all read from the one world description (`choreolang.world`).

World events and spectators' start times are in plan time (the world file's convention); the
engine passes the plan time of the formation (true time minus the agreed start). Before the
start every obstacle is as it is at plan time 0 and the spectators stand at their first
waypoint.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from choreolang.sim.lidar import Segments, polyline_segments
from choreolang.world import World

FloatArray = NDArray[np.float64]

SPECTATOR_SIDES = 8
"""A spectator is a circle for contacts and clearances and, to the LIDAR, the regular polygon
with this many sides drawn around that circle (it is never seen thinner than it is)."""


_NO_SPECTATORS = np.empty((0, 2))
_NO_SPECTATORS.flags.writeable = False  # shared by every step of a world without spectators


@dataclass(frozen=True)
class ObstacleShape:
    """One obstacle's geometry as arrays: edges (E, 2) from `start` to `end`; `polygon` (P, 2)
    for a closed obstacle (None for a polyline)."""

    name: str
    start: FloatArray
    end: FloatArray
    polygon: FloatArray | None
    segments: Segments


class WorldState:
    """What of the world exists at a given plan time."""

    def __init__(self, world: World, roles: Sequence[str]) -> None:
        world.check_robots(roles)
        self.world = world
        self.roles = tuple(roles)
        room = world.room
        self.walls: Segments = (
            polyline_segments(np.array(room.outline), room.wall_height_m, closed=True)
            if room is not None
            else Segments.empty()
        )
        self.room_polygon: FloatArray | None = (
            np.array(room.outline, dtype=float) if room is not None else None
        )
        self.obstacles: tuple[ObstacleShape, ...] = tuple(
            _shape(o.name, np.array(o.points, dtype=float), o.closed, o.height_m)
            for o in world.obstacles
        )
        self._presence = {o.name: world.presence_s(o.name) for o in world.obstacles}
        self._dropouts: dict[str, list[tuple[float, float]]] = {}
        for event in world.events:
            if event.kind == "lidar_dropout" and event.robot is not None:
                end = math.inf if event.duration_s is None else event.t_s + event.duration_s
                self._dropouts.setdefault(event.robot, []).append((event.t_s, end))
        self.spectator_names = tuple(s.name for s in world.spectators)
        self.spectator_radii = np.array([s.radius_m for s in world.spectators], dtype=float)
        self.spectator_heights = np.array([s.height_m for s in world.spectators], dtype=float)
        self._static_cache: dict[tuple[bool, ...], Segments] = {}
        angles = (np.arange(SPECTATOR_SIDES) + 0.5) * (2.0 * math.pi / SPECTATOR_SIDES)
        # Circumscribed: the polygon's edges touch the circle.
        grow = 1.0 / math.cos(math.pi / SPECTATOR_SIDES)
        self._unit_polygon = np.stack([np.cos(angles), np.sin(angles)], axis=1) * grow

    def present(self, plan_time_s: float) -> tuple[bool, ...]:
        """Which obstacles (in world order) are there at `plan_time_s`."""
        t = max(plan_time_s, 0.0)
        return tuple(
            any(lo <= t <= hi for lo, hi in self._presence[o.name]) for o in self.obstacles
        )

    def static_segments(self, present: tuple[bool, ...]) -> Segments:
        """Walls and the present obstacles' edges, as the LIDAR sees them."""
        cached = self._static_cache.get(present)
        if cached is None:
            parts = [self.walls] + [
                o.segments for o, p in zip(self.obstacles, present, strict=True) if p
            ]
            cached = Segments.concat(parts)
            self._static_cache[present] = cached
        return cached

    def spectator_positions(self, plan_time_s: float) -> FloatArray:
        """(P, 2) positions of the spectators at `plan_time_s`."""
        if not self.world.spectators:
            return _NO_SPECTATORS
        t = plan_time_s if math.isfinite(plan_time_s) else -1.0
        return np.array([s.positions_at(t)[0] for s in self.world.spectators])

    def spectator_segments(self, positions: FloatArray) -> Segments:
        """The spectators at `positions` as the LIDAR sees them."""
        if len(positions) == 0:
            return Segments.empty()
        parts = [
            polyline_segments(p + r * self._unit_polygon, h, closed=True, solid=True)
            for p, r, h in zip(positions, self.spectator_radii, self.spectator_heights, strict=True)
        ]
        return Segments.concat(parts)

    def lidar_silent(self, role: str, plan_time_s: float) -> bool:
        """Whether `role`'s LIDAR delivers nothing at `plan_time_s` (a dropout event)."""
        spans = self._dropouts.get(role)
        return spans is not None and any(lo <= plan_time_s < hi for lo, hi in spans)


def _shape(name: str, points: FloatArray, closed: bool, height_m: float) -> ObstacleShape:
    segments = polyline_segments(points, height_m, closed, solid=True)
    return ObstacleShape(name, segments.start, segments.end, points if closed else None, segments)
