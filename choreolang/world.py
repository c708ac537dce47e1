"""The world file (docs/world-format.md): the floor a show runs on, for verifier and simulator.

A world is a TOML file: the room's outline, where the plan frame sits in the room (the formation's
start), static obstacles (polygons or polylines, with names), spectators walking scripted paths,
timed world events (an obstacle appears or is removed, a robot's LIDAR goes silent), the
sensor and actuator parameters of the simulated robots, and their network and clocks.
Everything is in metres, seconds and degrees in the file, and in metres, seconds and radians
in the objects here.

`load_world` reads a file or a named world (`thesis-room`); `parse_world` reads TOML text. Bad
input raises `WorldError` with a message that starts with the world's name and the key that is
wrong (`obstacles[1].polygon[2]: expected [x, y], got a number`). Without a world file the floor
is open and the plan frame is the world frame (`open_floor()`).
"""

from __future__ import annotations

import difflib
import math
import os
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from choreolang.named_worlds import NAMED_WORLDS as NAMED_WORLDS

WORLD_VERSION = 1
"""The world file version this choreo reads."""

Point = tuple[float, float]
Pose = tuple[float, float, float]

EVENT_KINDS = ("obstacle_appears", "obstacle_removed", "lidar_dropout")
"""The kinds of timed world events."""


class WorldError(ValueError):
    """A world file that cannot be used; `key` is the offending key path, or None."""

    def __init__(self, message: str, key: str | None = None) -> None:
        super().__init__(message)
        self.key = key


# ---------------------------------------------------------------------------- the objects


@dataclass(frozen=True)
class Room:
    """The room's walls: a simple polygon in the world frame, and how high the walls are."""

    outline: tuple[Point, ...]
    wall_height_m: float = 2.0

    @property
    def segments(self) -> tuple[tuple[Point, Point], ...]:
        """The walls as segments, the last one closing the outline."""
        pts = self.outline
        return tuple((pts[i], pts[(i + 1) % len(pts)]) for i in range(len(pts)))


@dataclass(frozen=True)
class Obstacle:
    """A named static obstacle: a closed polygon, or a polyline (a wall, a rope, a barrier)."""

    name: str
    points: tuple[Point, ...]
    closed: bool
    height_m: float = 1.0
    present_at_start: bool = True

    @property
    def segments(self) -> tuple[tuple[Point, Point], ...]:
        """Its edges; a polygon's last edge closes it."""
        pts = self.points
        n = len(pts) if self.closed else len(pts) - 1
        return tuple((pts[i], pts[(i + 1) % len(pts)]) for i in range(n))


@dataclass(frozen=True)
class Spectator:
    """A person walking a scripted path: from `path[0]`, starting at `start_s`, at `speed_m_s`.

    Before `start_s` the spectator stands at the first waypoint; after the last waypoint they
    stand there (or, with `loop`, walk back to the first one and round again).
    """

    name: str
    path: tuple[Point, ...]
    speed_m_s: float = 1.0
    start_s: float = 0.0
    radius_m: float = 0.25
    height_m: float = 1.7
    loop: bool = False

    def positions_at(self, times_s: Any) -> NDArray[np.float64]:
        """(N, 2) positions at the N times `times_s` (one implementation for every tool)."""
        times = np.atleast_1d(np.asarray(times_s, dtype=float))
        pts = np.array(self.path, dtype=float)
        if self.loop and len(pts) > 1:
            pts = np.vstack([pts, pts[:1]])
        legs = np.hypot(*np.diff(pts, axis=0).T) if len(pts) > 1 else np.zeros(0)
        knots = np.concatenate([[0.0], np.cumsum(legs)])
        total = knots[-1]
        walked = np.maximum(times - self.start_s, 0.0) * self.speed_m_s
        if total <= 0.0:
            return np.repeat(pts[:1], len(times), axis=0)
        walked = np.mod(walked, total) if self.loop else np.minimum(walked, total)
        x = np.interp(walked, knots, pts[:, 0])
        y = np.interp(walked, knots, pts[:, 1])
        return np.stack([x, y], axis=1)


@dataclass(frozen=True)
class WorldEvent:
    """Something that happens at `t_s` (plan time): see EVENT_KINDS."""

    t_s: float
    kind: str
    obstacle: str | None = None
    robot: str | None = None
    duration_s: float | None = None  # lidar_dropout: how long; None: until the end


@dataclass(frozen=True)
class Lidar:
    """The simulated 2D LIDAR of every robot (thesis §7.1)."""

    rays: int = 256
    rate_hz: float = 10.0
    latency_s: float = 0.3
    range_m: float = 30.0
    layer_m: float = 0.10  # the 2D scan is extruded into layers this far apart, as the thesis did


@dataclass(frozen=True)
class Actuators:
    """How the simulated robots execute commands: first-order lag and Gaussian noise."""

    lag_s: float = 0.0  # time constant of the first-order lag on v and omega; 0: none
    noise: bool = False
    sigma_v_m_s: float = 0.02
    sigma_omega_rad_s: float = 0.02


@dataclass(frozen=True)
class Network:
    """The simulated Wi-Fi between the robots, and their clocks (the sync protocol's world):
    one-way delay plus a uniform jitter in [0, jitter_s], loss and duplication probabilities
    per copy, and per-robot clock offsets (robot clock = true time + offset)."""

    delay_s: float = 0.005
    jitter_s: float = 0.0
    loss: float = 0.0
    duplication: float = 0.0
    clock_offsets_s: tuple[tuple[str, float], ...] = ()  # (role, offset_s); absent roles: 0


@dataclass(frozen=True)
class World:
    """A whole world. `start` is the plan frame's pose in the world (x_m, y_m, heading_rad)."""

    name: str
    room: Room | None = None
    start: Pose = (0.0, 0.0, 0.0)
    obstacles: tuple[Obstacle, ...] = ()
    spectators: tuple[Spectator, ...] = ()
    events: tuple[WorldEvent, ...] = ()
    lidar: Lidar = field(default_factory=Lidar)
    actuators: Actuators = field(default_factory=Actuators)
    network: Network = field(default_factory=Network)

    def obstacle(self, name: str) -> Obstacle:
        """The obstacle called `name`; WorldError naming the known ones otherwise."""
        for obstacle in self.obstacles:
            if obstacle.name == name:
                return obstacle
        known = _known(o.name for o in self.obstacles)
        raise WorldError(f"{self.name}: unknown obstacle {name!r} (known: {known})")

    def presence_s(self, name: str) -> tuple[tuple[float, float], ...]:
        """The closed time intervals [from, to] during which obstacle `name` is present.

        `to` is infinite when the obstacle stays. An obstacle is present at the instant it
        appears and at the instant it is removed (the conservative reading for the verifier).
        """
        obstacle = self.obstacle(name)
        intervals: list[tuple[float, float]] = []
        since: float | None = 0.0 if obstacle.present_at_start else None
        for event in self.events:
            if event.obstacle != name:
                continue
            if event.kind == "obstacle_appears":
                since = event.t_s
            elif event.kind == "obstacle_removed" and since is not None:
                intervals.append((since, event.t_s))
                since = None
        if since is not None:
            intervals.append((since, math.inf))
        return tuple(intervals)

    def to_world(self, x: Any, y: Any, theta: Any) -> tuple[Any, Any, Any]:
        """Plan-frame poses (scalars or arrays) in the world frame."""
        x0, y0, th0 = self.start
        c, s = math.cos(th0), math.sin(th0)
        return x0 + c * x - s * y, y0 + s * x + c * y, theta + th0

    def check_robots(self, roles: Sequence[str]) -> None:
        """Raise WorldError if an event names a robot that is not among `roles`."""
        for i, event in enumerate(self.events):
            if event.robot is not None and event.robot not in roles:
                raise WorldError(
                    f"{self.name}: events[{i}].robot: no robot {event.robot!r} in this show "
                    f"(robots: {_known(roles)})",
                    f"events[{i}].robot",
                )
        for role, _ in self.network.clock_offsets_s:
            if role not in roles:
                raise WorldError(
                    f"{self.name}: network.clock_offsets_s.{role}: no robot {role!r} in this "
                    f"show (robots: {_known(roles)})",
                    f"network.clock_offsets_s.{role}",
                )


def open_floor() -> World:
    """The world without a world file: no walls, no obstacles, the plan frame is the world."""
    return World(name="open floor")


# ---------------------------------------------------------------------------- named worlds

# NAMED_WORLDS (choreolang.named_worlds): the worlds known by name, as their TOML text.


def load_world(spec: str | os.PathLike[str]) -> World:
    """A world from a named world (`thesis-room`) or a path to a TOML file.

    A str without a path separator and without `.toml` is a name; anything else is a path.
    """
    text_spec = os.fspath(spec)
    is_name = os.sep not in text_spec and "/" not in text_spec and not text_spec.endswith(".toml")
    if is_name:
        if text_spec not in NAMED_WORLDS:
            raise WorldError(
                f"unknown world {text_spec!r}: named worlds are {_known(NAMED_WORLDS)}; "
                "or give the path of a .toml world file"
            )
        return parse_world(NAMED_WORLDS[text_spec], text_spec)
    try:
        with open(text_spec, "rb") as f:
            data = f.read()
    except OSError as error:
        raise WorldError(
            f"cannot read world file '{text_spec}': {error.strerror or error}"
        ) from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as error:
        raise WorldError(f"{text_spec}: a world file is UTF-8 text ({error})") from None
    return parse_world(text, text_spec)


def parse_world(text: str, name: str = "<world>") -> World:
    """A world from TOML text; `name` is what messages call it (a path or a world name)."""
    # imported here: `choreo check` without a world file does not need a TOML parser
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover - Python 3.10
        import tomli as tomllib
    try:
        document = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise WorldError(f"{name}: invalid TOML: {error}") from None
    return _Reader(name).world(document)


# ---------------------------------------------------------------------------- validation

_TOP_KEYS = (
    "version",
    "name",
    "room",
    "start",
    "obstacles",
    "spectators",
    "events",
    "lidar",
    "actuators",
    "network",
)
_MAX_SPEED_M_S = 20.0  # a spectator faster than this is a typo, not a person
MAX_HEIGHT_M = 100.0
"""The tallest wall, obstacle or spectator: the LIDAR's cloud has a layer every `layer_m` up
to the tallest surface, so a typo of a height (or of `layer_m`) would be millions of layers."""
MIN_LAYER_M = 0.01
"""The thinnest LIDAR layers (at most 10,000 up to `MAX_HEIGHT_M`)."""
MAX_RAYS = 100_000
"""The most LIDAR rays per scan (the real LIDAR had 1024; every ray is cast every scan)."""
MAX_COORDINATE_M = 10_000.0
"""The furthest a point of the world (or the plan origin) may be from the world's origin: at
1e300 m the robots' 0.6 m apart are the same float (a collision that is not there)."""
MAX_RANGE_M = 1000.0
"""The furthest a LIDAR sees (a formation is at most 200 m wide)."""


def _known(names: Any) -> str:
    listed = sorted(names)
    return ", ".join(listed) if listed else "none"


def _type_name(value: Any) -> str:
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, int | float):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, list):
        return "an array"
    if isinstance(value, dict):
        return "a table"
    return type(value).__name__


class _Reader:
    """Reads one world document, naming the key path in every complaint."""

    def __init__(self, name: str) -> None:
        self.name = name

    def fail(self, key: str, message: str) -> WorldError:
        return WorldError(f"{self.name}: {key}: {message}", key)

    # -- primitives ---------------------------------------------------------------------

    def table(self, value: Any, key: str, allowed: Sequence[str]) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise self.fail(key, f"expected a table, got {_type_name(value)}")
        for k in value:
            if k not in allowed:
                close = difflib.get_close_matches(k, allowed, n=1)
                hint = f"; did you mean {close[0]!r}?" if close else ""
                raise self.fail(
                    f"{key}.{k}" if key else k,
                    f"unknown key (known: {', '.join(allowed)}){hint}",
                )
        return value

    def number(
        self,
        table: Mapping[str, Any],
        k: str,
        key: str,
        default: float | None = None,
        *,
        minimum: float | None = None,
        positive: bool = False,
        maximum: float | None = None,
    ) -> float:
        path = f"{key}.{k}" if key else k
        if k not in table:
            if default is None:
                raise self.fail(path, "missing (a number is required)")
            return default
        value = table[k]
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(path, f"expected a number, got {_type_name(value)}")
        number = float(value)
        if not math.isfinite(number):
            raise self.fail(path, f"must be finite, got {value!r}")
        if positive and not number > 0.0:
            raise self.fail(path, f"must be positive, got {value!r}")
        if minimum is not None and number < minimum:
            raise self.fail(path, f"must be at least {minimum:g}, got {value!r}")
        if maximum is not None and number > maximum:
            raise self.fail(path, f"must be at most {maximum:g}, got {value!r}")
        return number

    def boolean(self, table: Mapping[str, Any], k: str, key: str, default: bool) -> bool:
        value = table.get(k, default)
        if not isinstance(value, bool):
            raise self.fail(f"{key}.{k}", f"expected true or false, got {_type_name(value)}")
        return value

    def string(self, table: Mapping[str, Any], k: str, key: str) -> str:
        path = f"{key}.{k}" if key else k
        if k not in table:
            raise self.fail(path, "missing (a name is required)")
        value = table[k]
        if not isinstance(value, str) or not value.strip():
            raise self.fail(path, f"expected a non-empty string, got {_type_name(value)}")
        return value

    def points(self, value: Any, key: str, minimum: int) -> tuple[Point, ...]:
        if not isinstance(value, list):
            raise self.fail(key, f"expected an array of [x, y] points, got {_type_name(value)}")
        points: list[Point] = []
        for i, item in enumerate(value):
            ok = isinstance(item, list) and len(item) == 2
            ok = ok and all(not isinstance(c, bool) and isinstance(c, int | float) for c in item)
            if not ok:
                raise self.fail(f"{key}[{i}]", f"expected [x, y] in metres, got {item!r}")
            x, y = float(item[0]), float(item[1])
            if not (math.isfinite(x) and math.isfinite(y)):
                raise self.fail(f"{key}[{i}]", f"coordinates must be finite, got {item!r}")
            if max(abs(x), abs(y)) > MAX_COORDINATE_M:
                raise self.fail(
                    f"{key}[{i}]",
                    f"coordinates must be within ±{MAX_COORDINATE_M:g} m, got {item!r}",
                )
            points.append((x, y))
        if len(points) < minimum:
            raise self.fail(key, f"needs at least {minimum} points, got {len(points)}")
        return tuple(points)

    def polygon(self, value: Any, key: str) -> tuple[Point, ...]:
        from shapely.geometry import Polygon
        from shapely.validation import explain_validity

        points = self.points(value, key, 3)
        if len(points) > 3 and points[0] == points[-1]:
            points = points[:-1]  # a closing point repeating the first one is fine
        spread = np.array(points) - np.array(points[0])
        if np.linalg.matrix_rank(spread, tol=1e-9) < 2:
            raise self.fail(key, "the polygon has no area (its points lie on one line)")
        shape = Polygon(points)
        if not shape.is_valid:
            raise self.fail(
                key,
                f"not a simple polygon ({explain_validity(shape)}); list the corners in order "
                "around its boundary",
            )
        return points

    # -- the document -------------------------------------------------------------------

    def world(self, document: dict[str, Any]) -> World:
        self.table(document, "", _TOP_KEYS)
        if "version" not in document:
            raise self.fail("version", f"missing; write `version = {WORLD_VERSION}` first")
        version = document["version"]
        if version != WORLD_VERSION or isinstance(version, bool):
            raise self.fail(
                "version",
                f"world version {version!r} is not supported by this choreo "
                f"(reads {WORLD_VERSION})",
            )
        name = self.name
        if "name" in document:
            name = self.string(document, "name", "")
        room = self.room(document["room"]) if "room" in document else None
        start = self.start(document.get("start", {}))
        if room is not None:
            from shapely.geometry import Point as ShapelyPoint
            from shapely.geometry import Polygon

            if not Polygon(room.outline).contains(ShapelyPoint(start[0], start[1])):
                raise self.fail(
                    "start",
                    f"the plan origin ({start[0]:g}, {start[1]:g}) is outside the room outline",
                )
        obstacles = tuple(
            self.obstacle(item, f"obstacles[{i}]")
            for i, item in enumerate(self.array(document, "obstacles"))
        )
        seen: set[str] = set()
        for i, obstacle in enumerate(obstacles):
            if obstacle.name in seen:
                raise self.fail(f"obstacles[{i}].name", f"{obstacle.name!r} is used twice")
            seen.add(obstacle.name)
        spectators = tuple(
            self.spectator(item, f"spectators[{i}]")
            for i, item in enumerate(self.array(document, "spectators"))
        )
        events = self.events(self.array(document, "events"), obstacles)
        lidar = self.lidar(document.get("lidar", {}))
        actuators = self.actuators(document.get("actuators", {}))
        network = self.network(document.get("network", {}))
        return World(name, room, start, obstacles, spectators, events, lidar, actuators, network)

    def array(self, document: Mapping[str, Any], k: str) -> list[Any]:
        value = document.get(k, [])
        if not isinstance(value, list):
            raise self.fail(
                k, f"expected an array of tables ([[{k}]] sections), got {_type_name(value)}"
            )
        return value

    def room(self, value: Any) -> Room:
        table = self.table(value, "room", ("outline", "wall_height_m"))
        if "outline" not in table:
            raise self.fail("room.outline", "missing (the room's corners, [[x, y], ...])")
        outline = self.polygon(table["outline"], "room.outline")
        height = self.number(
            table, "wall_height_m", "room", 2.0, positive=True, maximum=MAX_HEIGHT_M
        )
        return Room(outline, height)

    def start(self, value: Any) -> Pose:
        table = self.table(value, "start", ("x_m", "y_m", "heading_deg"))
        x, y = (
            self.number(table, k, "start", 0.0, minimum=-MAX_COORDINATE_M, maximum=MAX_COORDINATE_M)
            for k in ("x_m", "y_m")
        )
        heading = self.number(table, "heading_deg", "start", 0.0)
        return (x, y, math.radians(heading))

    def obstacle(self, value: Any, key: str) -> Obstacle:
        table = self.table(value, key, ("name", "polygon", "polyline", "height_m", "present"))
        name = self.string(table, "name", key)
        shapes = [k for k in ("polygon", "polyline") if k in table]
        if len(shapes) != 1:
            raise self.fail(
                key,
                f"obstacle {name!r} needs exactly one of `polygon` (a closed outline) or "
                "`polyline` (an open line of segments)",
            )
        if shapes[0] == "polygon":
            points, closed = self.polygon(table["polygon"], f"{key}.polygon"), True
        else:
            points, closed = self.points(table["polyline"], f"{key}.polyline", 2), False
        height = self.number(table, "height_m", key, 1.0, positive=True, maximum=MAX_HEIGHT_M)
        present = self.boolean(table, "present", key, True)
        return Obstacle(name, points, closed, height, present)

    def spectator(self, value: Any, key: str) -> Spectator:
        allowed = ("name", "path", "speed_m_s", "start_s", "radius_m", "height_m", "loop")
        table = self.table(value, key, allowed)
        name = self.string(table, "name", key)
        if "path" not in table:
            raise self.fail(f"{key}.path", "missing (the waypoints, [[x, y], ...])")
        path = self.points(table["path"], f"{key}.path", 1)
        speed = self.number(table, "speed_m_s", key, 1.0, positive=True)
        if speed > _MAX_SPEED_M_S:
            raise self.fail(f"{key}.speed_m_s", f"{speed:g} m/s is faster than anyone walks")
        start = self.number(table, "start_s", key, 0.0, minimum=0.0)
        radius = self.number(table, "radius_m", key, 0.25, positive=True)
        height = self.number(table, "height_m", key, 1.7, positive=True, maximum=MAX_HEIGHT_M)
        loop = self.boolean(table, "loop", key, False)
        return Spectator(name, path, speed, start, radius, height, loop)

    def events(self, items: list[Any], obstacles: Sequence[Obstacle]) -> tuple[WorldEvent, ...]:
        present = {o.name: o.present_at_start for o in obstacles}
        parsed: list[tuple[float, int, WorldEvent]] = []
        for i, item in enumerate(items):
            key = f"events[{i}]"
            table = self.table(item, key, ("t_s", "kind", "obstacle", "robot", "duration_s"))
            t = self.number(table, "t_s", key, minimum=0.0)
            kind = table.get("kind")
            if kind not in EVENT_KINDS:
                raise self.fail(
                    f"{key}.kind", f"expected one of {', '.join(EVENT_KINDS)}, got {kind!r}"
                )
            if kind == "lidar_dropout":
                self.table(table, key, ("t_s", "kind", "robot", "duration_s"))
                robot = self.string(table, "robot", key)
                duration = (
                    self.number(table, "duration_s", key, positive=True)
                    if "duration_s" in table
                    else None
                )
                event = WorldEvent(t, kind, robot=robot, duration_s=duration)
            else:
                self.table(table, key, ("t_s", "kind", "obstacle"))
                obstacle = self.string(table, "obstacle", key)
                if obstacle not in present:
                    raise self.fail(
                        f"{key}.obstacle",
                        f"no obstacle {obstacle!r} in this world (known: {_known(present)})",
                    )
                event = WorldEvent(t, kind, obstacle=obstacle)
            parsed.append((t, i, event))
        parsed.sort(key=lambda entry: (entry[0], entry[1]))
        for _, i, event in parsed:
            if event.obstacle is None:
                continue
            appears = event.kind == "obstacle_appears"
            if present[event.obstacle] == appears:
                state = "already there" if appears else "not there"
                raise self.fail(
                    f"events[{i}]",
                    f"obstacle {event.obstacle!r} is {state} at t = {event.t_s:g} s "
                    "(set `present = false` on an obstacle that appears later)",
                )
            present[event.obstacle] = appears
        return tuple(event for _, _, event in parsed)

    def lidar(self, value: Any) -> Lidar:
        table = self.table(value, "lidar", ("rays", "rate_hz", "latency_s", "range_m", "layer_m"))
        rays = table.get("rays", 256)
        if isinstance(rays, bool) or not isinstance(rays, int) or not 1 <= rays <= MAX_RAYS:
            raise self.fail(
                "lidar.rays", f"expected a whole number from 1 to {MAX_RAYS:,}, got {rays!r}"
            )
        return Lidar(
            rays=rays,
            rate_hz=self.number(table, "rate_hz", "lidar", 10.0, positive=True),
            latency_s=self.number(table, "latency_s", "lidar", 0.3, minimum=0.0),
            range_m=self.number(
                table, "range_m", "lidar", 30.0, positive=True, maximum=MAX_RANGE_M
            ),
            layer_m=self.number(table, "layer_m", "lidar", 0.10, minimum=MIN_LAYER_M),
        )

    def actuators(self, value: Any) -> Actuators:
        allowed = ("lag_s", "noise", "sigma_v_m_s", "sigma_omega_rad_s")
        table = self.table(value, "actuators", allowed)
        return Actuators(
            lag_s=self.number(table, "lag_s", "actuators", 0.0, minimum=0.0),
            noise=self.boolean(table, "noise", "actuators", False),
            sigma_v_m_s=self.number(table, "sigma_v_m_s", "actuators", 0.02, minimum=0.0),
            sigma_omega_rad_s=self.number(
                table, "sigma_omega_rad_s", "actuators", 0.02, minimum=0.0
            ),
        )

    def network(self, value: Any) -> Network:
        allowed = ("delay_s", "jitter_s", "loss", "duplication", "clock_offsets_s")
        table = self.table(value, "network", allowed)
        probabilities = {}
        for k in ("loss", "duplication"):
            p = self.number(table, k, "network", 0.0, minimum=0.0)
            if p >= 1.0:
                raise self.fail(f"network.{k}", f"a probability below 1, got {p:g}")
            probabilities[k] = p
        offsets = table.get("clock_offsets_s", {})
        if not isinstance(offsets, dict):
            raise self.fail(
                "network.clock_offsets_s",
                f"expected a table of robot = seconds, got {_type_name(offsets)}",
            )
        clocks = tuple(
            (role, self.number(offsets, role, "network.clock_offsets_s")) for role in offsets
        )
        return Network(
            delay_s=self.number(table, "delay_s", "network", 0.005, minimum=0.0),
            jitter_s=self.number(table, "jitter_s", "network", 0.0, minimum=0.0),
            loss=probabilities["loss"],
            duplication=probabilities["duplication"],
            clock_offsets_s=clocks,
        )
