"""The world file format (choreolang.world, docs/world-format.md)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from choreolang.world import (
    NAMED_WORLDS,
    WorldError,
    load_world,
    open_floor,
    parse_world,
)

WORLDS = Path(__file__).resolve().parents[1] / "examples" / "worlds"

FULL = """
version = 1
name = "gym"

[room]
outline = [[0, 0], [12, 0], [12, 8], [0, 8]]
wall_height_m = 3.0

[start]
x_m = 2.0
y_m = 4.0
heading_deg = 90

[[obstacles]]
name = "crate"
polygon = [[5, 5], [6, 5], [6, 6], [5, 6], [5, 5]]
height_m = 0.8

[[obstacles]]
name = "rope"
polyline = [[8, 1], [8, 3], [9, 3]]
present = false

[[spectators]]
name = "Alice"
path = [[1, 1], [4, 1], [4, 5]]
speed_m_s = 1.0
start_s = 2.0

[[events]]
t_s = 10.0
kind = "obstacle_appears"
obstacle = "rope"

[[events]]
t_s = 4.0
kind = "obstacle_removed"
obstacle = "crate"

[[events]]
t_s = 20.0
kind = "obstacle_removed"
obstacle = "rope"

[[events]]
t_s = 6.0
kind = "lidar_dropout"
robot = "R2"
duration_s = 1.5

[lidar]
rays = 512
latency_s = 0.2

[actuators]
lag_s = 0.3
noise = true
"""


def test_full_world_reads_every_section() -> None:
    world = parse_world(FULL, "gym.toml")
    assert world.name == "gym"
    assert world.room is not None and world.room.wall_height_m == 3.0
    assert len(world.room.segments) == 4
    assert world.start == (2.0, 4.0, pytest.approx(math.pi / 2))
    crate, rope = world.obstacles
    assert crate.closed and len(crate.points) == 4  # the repeated closing point is dropped
    assert len(crate.segments) == 4
    assert not rope.closed and len(rope.segments) == 2 and not rope.present_at_start
    # Events come in time order, whatever order the file lists them in.
    assert [e.t_s for e in world.events] == [4.0, 6.0, 10.0, 20.0]
    assert world.lidar.rays == 512 and world.lidar.latency_s == 0.2
    assert world.lidar.rate_hz == 10.0  # default kept
    assert world.actuators.lag_s == 0.3 and world.actuators.noise
    assert world.actuators.sigma_v_m_s == 0.02


def test_defaults_without_optional_sections() -> None:
    world = parse_world("version = 1\n", "empty.toml")
    assert world.name == "empty.toml"
    assert world.room is None and world.obstacles == () and world.start == (0.0, 0.0, 0.0)
    assert world.lidar.rays == 256 and world.lidar.latency_s == 0.3
    assert world.lidar.layer_m == 0.10
    assert open_floor().room is None


def test_presence_follows_the_events() -> None:
    world = parse_world(FULL)
    assert world.presence_s("crate") == ((0.0, 4.0),)
    assert world.presence_s("rope") == ((10.0, 20.0),)
    with pytest.raises(WorldError, match="unknown obstacle 'box'"):
        world.presence_s("box")


def test_to_world_rotates_and_translates_plan_poses() -> None:
    world = parse_world(FULL)
    x, y, theta = world.to_world(np.array([1.0]), np.array([0.0]), np.array([0.0]))
    assert (x[0], y[0], theta[0]) == (pytest.approx(2.0), pytest.approx(5.0), math.pi / 2)


def test_spectator_walks_its_path_at_its_speed() -> None:
    alice = parse_world(FULL).spectators[0]
    pos = alice.positions_at([0.0, 2.0, 3.5, 5.0, 7.0, 100.0])
    expected = [[1, 1], [1, 1], [2.5, 1], [4, 1], [4, 3], [4, 5]]
    assert np.allclose(pos, expected)


def test_looping_spectator_comes_round_again() -> None:
    world = parse_world(
        'version = 1\n[[spectators]]\nname = "Bob"\npath = [[0, 0], [3, 0], [3, 4]]\n'
        "speed_m_s = 2.0\nloop = true\n"
    )
    bob = world.spectators[0]
    # The loop is 3 + 4 + 5 = 12 m: after 6 s (12 m) Bob is back at the start.
    assert np.allclose(bob.positions_at([6.0, 7.0]), [[0, 0], [2, 0]])


def test_thesis_room_is_a_named_world_and_an_example_file() -> None:
    named = load_world("thesis-room")
    assert named.room is not None
    xs = [p[0] for p in named.room.outline]
    assert max(xs) - min(xs) == pytest.approx(10.673)
    assert load_world(WORLDS / "thesis-room.toml") == named


@pytest.mark.parametrize("path", sorted(WORLDS.glob("*.toml")), ids=lambda p: p.name)
def test_every_example_world_loads(path: Path) -> None:
    world = load_world(path)
    assert world.name


def test_unknown_named_world_lists_the_known_ones() -> None:
    with pytest.raises(WorldError, match=r"unknown world 'thesis-rom'.*thesis-room"):
        load_world("thesis-rom")
    assert "thesis-room" in NAMED_WORLDS


def test_missing_file_is_a_world_error(tmp_path: Path) -> None:
    with pytest.raises(WorldError, match="cannot read world file"):
        load_world(tmp_path / "nothing.toml")


@pytest.mark.parametrize(
    ("text", "key", "message"),
    [
        ("", "version", "missing"),
        ("version = 2", "version", "not supported"),
        ("version = 1\nroom = 3", "room", "expected a table"),
        ("version = 1\n[room]\nwall_height_m = 2", "room.outline", "missing"),
        ("version = 1\n[room]\noutline = [[0, 0], [1, 0]]", "room.outline", "at least 3 points"),
        ("version = 1\n[room]\noutline = [[0, 0], [1, 0], [2, 0]]", "room.outline", "no area"),
        (
            "version = 1\n[room]\noutline = [[0, 0], [2, 2], [2, 0], [0, 2]]",
            "room.outline",
            "not a simple polygon",
        ),
        ("version = 1\n[room]\noutline = [[0, 0], 5, [1, 1]]", "room.outline[1]", "[x, y]"),
        (
            "version = 1\n[room]\noutline = [[0, 0], [4, 0], [4, 4]]\n[start]\nx_m = 9",
            "start",
            "outside the room",
        ),
        ("version = 1\n[start]\nx_m = 'one'", "start.x_m", "expected a number"),
        ("version = 1\n[start]\nheadng_deg = 1", "start.headng_deg", "did you mean 'heading_deg'"),
        ("version = 1\n[[obstacles]]\npolygon = [[0, 0], [1, 0], [1, 1]]", "obstacles[0].name", ""),
        (
            "version = 1\n[[obstacles]]\nname = 'a'\npolyline = [[0, 0], [1, 0]]\n"
            "polygon = [[0, 0], [1, 0], [1, 1]]",
            "obstacles[0]",
            "exactly one of",
        ),
        (
            "version = 1\n[[obstacles]]\nname = 'a'\npolyline = [[0, 0], [1, 0]]\n"
            "[[obstacles]]\nname = 'a'\npolyline = [[0, 1], [1, 1]]",
            "obstacles[1].name",
            "used twice",
        ),
        ("version = 1\n[[spectators]]\nname = 'x'", "spectators[0].path", "missing"),
        (
            "version = 1\n[[spectators]]\nname = 'x'\npath = [[0, 0]]\nspeed_m_s = -1",
            "spectators[0].speed_m_s",
            "positive",
        ),
        (
            "version = 1\n[[events]]\nt_s = 1\nkind = 'explode'",
            "events[0].kind",
            "obstacle_appears",
        ),
        (
            "version = 1\n[[events]]\nt_s = 1\nkind = 'obstacle_removed'\nobstacle = 'box'",
            "events[0].obstacle",
            "no obstacle 'box'",
        ),
        (
            "version = 1\n[[obstacles]]\nname = 'box'\npolyline = [[0, 0], [1, 0]]\n"
            "[[events]]\nt_s = 1\nkind = 'obstacle_appears'\nobstacle = 'box'",
            "events[0]",
            "already there",
        ),
        (
            "version = 1\n[[events]]\nt_s = 1\nkind = 'lidar_dropout'\nrobot = 'R1'\n"
            "obstacle = 'x'",
            "events[0].obstacle",
            "unknown key",
        ),
        ("version = 1\n[lidar]\nrays = 0", "lidar.rays", "whole number"),
        # a typo of a size the simulator would spend minutes or gigabytes on, or overflow in
        ("version = 1\n[lidar]\nrays = 100000001", "lidar.rays", "from 1 to 100,000"),
        # at 1e300 m the robots' slots 0.6 m apart are one float: a collision that is not there
        ("version = 1\n[start]\nx_m = 1e300", "start.x_m", "at most 10000"),
        ("version = 1\n[start]\ny_m = -20000", "start.y_m", "at least -10000"),
        (
            "version = 1\n[[obstacles]]\nname = 'a'\npolyline = [[0, 0], [1e300, 0]]",
            "obstacles[0].polyline[1]",
            "within ±10000 m",
        ),
        ("version = 1\n[lidar]\nrange_m = 1e300", "lidar.range_m", "at most 1000"),
        ("version = 1\n[lidar]\nlayer_m = 1e-6", "lidar.layer_m", "at least 0.01"),
        (
            "version = 1\n[room]\noutline = [[0, 0], [4, 0], [4, 4]]\nwall_height_m = 1e6",
            "room.wall_height_m",
            "at most 100",
        ),
        (
            "version = 1\n[[obstacles]]\nname = 'a'\npolyline = [[0, 0], [1, 0]]\nheight_m = 101",
            "obstacles[0].height_m",
            "at most 100",
        ),
        (
            "version = 1\n[[spectators]]\nname = 'x'\npath = [[0, 0]]\nheight_m = 1e9",
            "spectators[0].height_m",
            "at most 100",
        ),
        ("version = 1\n[actuators]\nnoise = 'yes'", "actuators.noise", "true or false"),
        ("version = 1\nobstacles = 3", "obstacles", "[[obstacles]]"),
    ],
)
def test_bad_worlds_name_the_key(text: str, key: str, message: str) -> None:
    with pytest.raises(WorldError) as error:
        parse_world(text, "bad.toml")
    assert error.value.key == key
    assert str(error.value).startswith("bad.toml: ")
    assert message in str(error.value)


def test_invalid_toml_says_where() -> None:
    with pytest.raises(WorldError, match=r"bad.toml: invalid TOML: .*line 2"):
        parse_world("version = 1\n[room\n", "bad.toml")


def test_check_robots_names_an_unknown_robot() -> None:
    world = parse_world(FULL)
    world.check_robots(["R1", "R2"])
    with pytest.raises(WorldError, match=r"events\[1\].robot: no robot 'R2'"):
        world.check_robots(["R1"])
