"""The simulator's parts on their own: kinematics, LIDAR, network, world state, contacts."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from choreolang.sim.contacts import ContactMonitor
from choreolang.sim.kinematics import ActuatorConfig, Kinematics
from choreolang.sim.lidar import (
    NO_OWNER,
    LidarConfig,
    Segments,
    cast,
    footprint_segments,
    polyline_segments,
)
from choreolang.sim.network import Network, NetworkConfig
from choreolang.sim.world_state import WorldState
from choreolang.world import parse_world

ROOM = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 8.0], [0.0, 8.0]])


# --- kinematics -------------------------------------------------------------------------------


def test_the_ideal_unicycle_drives_an_exact_circle():
    body = Kinematics([(0.0, 0.0, 0.0)])
    v, w = 0.5, 0.25  # radius 2 m around (0, 2)
    for k in range(1, 101):
        motion = body.advance([(v, w)], 0.1, 10)
        angle = w * 0.1 * k
        exact = [2.0 * math.sin(angle), 2.0 * (1.0 - math.cos(angle))]
        assert motion.end[0, :2] == pytest.approx(exact, abs=1e-9)


def test_sub_step_poses_lie_on_the_arc_and_end_where_the_period_ends():
    body = Kinematics([(1.0, 2.0, 0.3), (0.0, 0.0, -1.0)], half_diagonals_m=0.67)
    motion = body.advance([(0.8, 1.0), (0.3, 0.0)], 0.1, 10)
    sub = motion.sub_poses([0, 1])
    assert sub.shape == (2, 11, 3)
    assert sub[:, 0] == pytest.approx(motion.start)
    assert sub[:, -1, :2] == pytest.approx(motion.end[:, :2])
    centre = np.array([1.0, 2.0]) + 0.8 * np.array([-math.sin(0.3), math.cos(0.3)])
    assert np.hypot(*(sub[0, :, :2] - centre).T) == pytest.approx(np.full(11, 0.8))
    # Nothing of a footprint moved farther than its reach bound.
    assert motion.reach_m[0] == pytest.approx((0.8 + 0.67 * 1.0) * 0.1)


def test_a_first_order_lag_reaches_63_percent_after_one_time_constant():
    body = Kinematics([(0.0, 0.0, 0.0)], ActuatorConfig(lag_s=0.3))
    for _ in range(3):
        body.advance([(1.0, 0.0)], 0.1, 10)
    assert body.velocities[0, 0] == pytest.approx(1 - math.exp(-1), abs=1e-9)
    # The distance driven is the integral of the lagged speed: t − τ(1 − e^(−t/τ)).
    assert body.poses[0, 0] == pytest.approx(0.3 - 0.3 * (1 - math.exp(-1)), abs=1e-4)


def test_noise_is_gaussian_with_the_configured_sigma_and_reproducible():
    def drive(seed):
        body = Kinematics(
            np.zeros((200, 3)), ActuatorConfig(noise=True), np.random.default_rng(seed)
        )
        return body.advance(np.tile([0.5, 0.0], (200, 1)), 0.1, 1)

    a, b = drive(3), drive(3)
    assert np.array_equal(a.end, b.end)
    executed_v = a.sub_velocities(np.arange(200))[:, 0, 0]
    assert np.std(executed_v - 0.5) == pytest.approx(0.02, rel=0.25)
    assert not np.array_equal(drive(4).end, a.end)


def test_actuator_parameters_are_checked():
    with pytest.raises(ValueError, match="lag_s must be a finite number"):
        ActuatorConfig(lag_s=-0.1)


# --- LIDAR -------------------------------------------------------------------------------


def brute_force_ranges(pose, segments, n_rays, self_index):
    """Ray by ray, segment by segment: the reference the vectorised cast must match."""
    out = np.full(n_rays, np.inf)
    for k in range(n_rays):
        phi = pose[2] + 2 * math.pi * k / n_rays
        d = np.array([math.cos(phi), math.sin(phi)])
        for a, b, owner in zip(segments.start, segments.end, segments.owner, strict=True):
            if owner == self_index:
                continue
            e, q = b - a, a - pose[:2]
            den = d[0] * e[1] - d[1] * e[0]
            if abs(den) < 1e-12:
                continue
            t = (q[0] * e[1] - q[1] * e[0]) / den
            u = (q[0] * d[1] - q[1] * d[0]) / den
            if 0 <= u <= 1 and t > 0:
                out[k] = min(out[k], t)
    return out


def test_vectorised_ray_casting_matches_a_ray_by_ray_reference():
    rng = np.random.default_rng(7)
    poses = np.column_stack([rng.uniform(1, 9, 5), rng.uniform(1, 7, 5), rng.uniform(-3, 3, 5)])
    segments = Segments.concat(
        [
            polyline_segments(ROOM, 2.0, closed=True),
            footprint_segments(poses, np.full(5, 1.2), np.full(5, 0.6), np.full(5, 1.0)),
            polyline_segments(np.array([[4.0, 4.0], [5.0, 4.5], [4.5, 5.5]]), 1.0, closed=False),
            # Solid bodies, counter-clockwise and clockwise: only their front faces are tested.
            polyline_segments(
                np.array([[0.2, 0.2], [0.8, 0.2], [0.8, 0.8]]), 1.0, True, solid=True
            ),
            polyline_segments(
                np.array([[9.2, 7.2], [9.8, 7.8], [9.8, 7.2]]), 1.0, True, solid=True
            ),
        ]
    )
    scan = cast(poses, segments, LidarConfig(rays=90))
    for i in range(5):
        reference = brute_force_ranges(poses[i], segments, 90, i)
        assert scan.planar_ranges()[i] == pytest.approx(reference, abs=1e-9)


def test_a_robot_does_not_see_its_own_body_but_sees_the_others():
    poses = np.array([[2.0, 4.0, 0.0], [5.0, 4.0, 0.0]])
    bodies = footprint_segments(poses, np.full(2, 1.2), np.full(2, 0.6), np.full(2, 1.0))
    ranges = cast(poses, bodies, LidarConfig(rays=4)).planar_ranges()
    # Ray 0 of robot 0 (straight ahead) hits the rear of robot 1: 3 m − 0.6 m.
    assert ranges[0, 0] == pytest.approx(2.4)
    assert ranges[1, 2] == pytest.approx(2.4)  # and robot 1 sees robot 0 behind it
    assert np.isinf(ranges[0, 1]) and np.isinf(ranges[0, 2])  # nothing else, not itself


def test_the_cloud_is_extruded_in_10_cm_layers_and_a_wall_shows_above_an_obstacle():
    # Thesis §7.1: robots and obstacles 1 m high, walls 2 m; the lower half of a wall is only
    # seen where nothing stands in front of it, the upper half always.
    pose = np.array([[5.0, 4.0, 0.0]])
    segments = Segments.concat(
        [
            polyline_segments(ROOM, 2.0, closed=True),
            polyline_segments(np.array([[7.0, 3.0], [7.0, 5.0]]), 1.0, closed=False),
        ]
    )
    scan = cast(pose, segments, LidarConfig(rays=4))
    cloud = scan.clouds()[0]
    assert cloud.dtype == np.float32 and cloud.shape == (4 * 21, 3)
    ahead = cloud[np.isclose(cloud[:, 1], 0.0, atol=1e-6) & (cloud[:, 0] > 0)]
    heights = np.round(ahead[:, 2], 2)
    assert sorted(heights) == pytest.approx(np.round(np.arange(21) * 0.1, 2))
    assert np.all(ahead[heights <= 1.0, 0] == pytest.approx(2.0))  # the obstacle, 0–1 m
    assert np.all(ahead[heights > 1.0, 0] == pytest.approx(5.0))  # the wall above it


def test_rays_without_a_return_are_nan_points():
    pose = np.array([[0.0, 0.0, 0.0]])
    wall = polyline_segments(np.array([[3.0, -1.0], [3.0, 1.0]]), 1.0, closed=False)
    cloud = cast(pose, wall, LidarConfig(rays=8)).clouds()[0]
    returns = np.isfinite(cloud[:, 0])
    assert returns.sum() == 11  # one ray × layers 0.0 … 1.0
    assert np.isnan(cloud[~returns, :2]).all()


def test_hits_beyond_the_range_are_no_hits():
    pose = np.array([[0.0, 0.0, 0.0]])
    wall = polyline_segments(np.array([[3.0, -1.0], [3.0, 1.0]]), 1.0, closed=False)
    assert np.isinf(cast(pose, wall, LidarConfig(rays=8, range_max_m=2.5)).ranges).all()


def test_lidar_parameters_are_checked():
    with pytest.raises(ValueError, match="rays must be a positive integer"):
        LidarConfig(rays=0)
    assert NO_OWNER == -1


# --- network -------------------------------------------------------------------------------


def test_the_network_loses_delays_and_duplicates_as_configured_and_deterministically():
    config = NetworkConfig(delay_s=0.01, jitter_s=0.2, loss=0.2, duplication=0.1)

    def run(seed):
        net: Network[int] = Network(config, seed)
        for k in range(2000):
            net.broadcast(0.1 * k, "R1", ["R2", "R3"], k)
        return net, net.due(1e9)

    net, got = run(5)
    assert net.lost / net.sent == pytest.approx(0.2, abs=0.02)
    assert net.duplicated / (net.sent - net.lost) == pytest.approx(0.1, abs=0.02)
    assert len(got) == net.sent - net.lost + net.duplicated
    delays = np.array([d.t_s - 0.1 * d.payload for d in got])
    assert delays.min() >= 0.01 and delays.max() <= 0.21
    assert [d.t_s for d in got] == sorted(d.t_s for d in got)  # in order of arrival
    assert [(d.t_s, d.recipient, d.payload) for d in run(5)[1]] == [
        (d.t_s, d.recipient, d.payload) for d in got
    ]


def test_a_message_is_not_due_before_it_arrives():
    net: Network[str] = Network(NetworkConfig(delay_s=0.05), 0)
    net.broadcast(1.0, "R1", ["R2"], "hello")
    assert net.due(1.04) == []
    (delivery,) = net.due(1.05)
    assert (delivery.recipient, delivery.sender, delivery.payload) == ("R2", "R1", "hello")


def test_network_parameters_are_checked():
    with pytest.raises(ValueError, match="loss must be a probability"):
        NetworkConfig(loss=1.0)


# --- world state -----------------------------------------------------------------------------

WORLD = """
version = 1
name = "parts"
[room]
outline = [[0, 0], [10, 0], [10, 8], [0, 8]]
[start]
x_m = 1.0
y_m = 4.0
[[obstacles]]
name = "box"
polygon = [[6, 3], [7, 3], [7, 4], [6, 4]]
[[obstacles]]
name = "crate"
polygon = [[2, 6], [3, 6], [3, 7], [2, 7]]
present = false
[[spectators]]
name = "Bob"
path = [[1, 1], [5, 1]]
speed_m_s = 2.0
start_s = 1.0
[[events]]
t_s = 5.0
kind = "obstacle_removed"
obstacle = "box"
[[events]]
t_s = 4.0
kind = "obstacle_appears"
obstacle = "crate"
[[events]]
t_s = 3.0
kind = "lidar_dropout"
robot = "R2"
duration_s = 1.5
"""


def test_the_world_changes_with_its_events():
    ws = WorldState(parse_world(WORLD), ["R1", "R2"])
    assert ws.present(-math.inf) == (True, False)  # before the start: as at plan time 0
    assert ws.present(4.5) == (True, True)
    assert ws.present(5.5) == (False, True)
    assert len(ws.static_segments(ws.present(5.5))) == 4 + 4
    assert ws.spectator_positions(0.0)[0] == pytest.approx([1.0, 1.0])
    assert ws.spectator_positions(2.0)[0] == pytest.approx([3.0, 1.0])
    assert not ws.lidar_silent("R2", 2.9)
    assert ws.lidar_silent("R2", 3.0) and ws.lidar_silent("R2", 4.4)
    assert not ws.lidar_silent("R2", 4.5) and not ws.lidar_silent("R1", 3.5)


def test_a_world_event_naming_a_robot_the_plan_lacks_is_refused():
    with pytest.raises(ValueError, match="no robot 'R2' in this show"):
        WorldState(parse_world(WORLD), ["R1"])


# --- contacts --------------------------------------------------------------------------------


def head_on(speed_m_s: float, gap_m: float, periods: int):
    """Two 1.2 × 0.6 m robots driving head-on at `speed_m_s` each, `gap_m` apart."""
    ws = WorldState(parse_world('version = 1\nname = "empty"'), ["A", "B"])
    half = 0.6 + gap_m / 2
    body = Kinematics([(-half, 0.0, 0.0), (half, 0.0, math.pi)], half_diagonals_m=0.67)
    monitor = ContactMonitor(["A", "B"], np.full(2, 1.2), np.full(2, 0.6), ws)
    none = np.empty((0, 2))
    for k in range(periods):
        motion = body.advance([(speed_m_s, 0.0), (speed_m_s, 0.0)], 0.1, 10)
        monitor.update(0.1 * k, motion, (), none, none)
    return monitor


def test_two_robots_driving_into_each_other_make_one_contact_at_the_right_time():
    monitor = head_on(0.5, 1.0, 20)  # they touch after 1.0 s and drive on through
    (contact,) = monitor.contacts
    assert (contact.a, contact.b) == ("A", "B")
    assert contact.t_s == pytest.approx(1.0, abs=0.011)
    assert contact.speed_m_s == pytest.approx(1.0)
    assert monitor.clearance["robots"] < 0


def test_a_contact_between_two_control_steps_is_found():
    # 2 m/s each: they close 0.4 m per period, and touch only inside the ninth period.
    monitor = head_on(2.0, 3.3, 9)
    assert [c.t_s for c in monitor.contacts] == pytest.approx([3.3 / 4.0], abs=0.011)


def test_clearance_is_the_smallest_gap_seen_and_nothing_touches_when_apart():
    monitor = head_on(0.5, 1.0, 9)  # 0.9 s: 0.1 m apart
    assert monitor.contacts == []
    assert monitor.clearance["robots"] == pytest.approx(0.1, abs=1e-9)


def wall_and_pair_run(read_every_period: bool):
    """Three robots in a 10 × 8 m room for 150 periods (more than one batch): A and B overlap
    standing, C drives into the wall x = 10 and on; what the monitor found (contacts read after
    every period, or only at the end)."""
    room = "[room]\noutline = [[0, 0], [10, 0], [10, 8], [0, 8]]\n[start]\nx_m = 5.0\ny_m = 4.0"
    ws = WorldState(parse_world(f'version = 1\nname = "room"\n{room}'), ["A", "B", "C"])
    body = Kinematics([(3.0, 4.0, 0.0), (3.5, 4.2, 0.3), (7.0, 2.0, 0.0)], half_diagonals_m=0.67)
    monitor = ContactMonitor(["A", "B", "C"], np.full(3, 1.2), np.full(3, 0.6), ws)
    none = np.empty((0, 2))
    seen = []
    for k in range(150):
        motion = body.advance([(0.0, 0.0), (0.0, 0.0), (0.3, 0.0)], 0.1, 10)
        monitor.update(0.1 * k, motion, (), none, none)
        if read_every_period:
            seen.append((list(monitor.contacts), dict(monitor.clearance)))
    return monitor, seen


def test_contacts_and_clearances_are_the_same_however_often_they_are_read():
    batched, _ = wall_and_pair_run(False)
    stepwise, seen = wall_and_pair_run(True)
    assert batched.contacts == stepwise.contacts
    assert batched.clearance == stepwise.clearance
    # A touches B from the first period on, and C the wall once it reaches it: each one
    # contact however long it lasts (across batches too).
    assert [(c.a, c.b) for c in batched.contacts] == [("A", "B"), ("C", "wall")]
    (ab, cw) = batched.contacts
    assert ab.t_s == 0.0
    assert cw.t_s == pytest.approx((10.0 - 0.6 - 7.0) / 0.3, abs=0.011)
    assert batched.clearance["robots"] < 0 and batched.clearance["walls"] == 0.0  # crossing
    # Read period by period, the contacts appear in time and clearances only ever shrink.
    assert [len(contacts) for contacts, _ in seen][:2] == [1, 1]
    walls = [c.get("walls", math.inf) for _, c in seen]
    assert all(a >= b for a, b in itertools.pairwise(walls))


def test_fleet_footprints_are_the_same_segments_as_one_off_footprints():
    from choreolang.sim.lidar import Footprints

    poses = np.array([[1.0, 2.0, 0.4], [-3.0, 0.5, -2.0]])
    lengths, widths, heights = np.array([1.2, 0.99]), np.array([0.6, 0.67]), np.ones(2)
    fleet = Footprints(lengths, widths, heights).segments(poses)
    once = footprint_segments(poses, lengths, widths, heights)
    for field in ("start", "end", "height_m", "owner", "facing"):
        assert getattr(fleet, field) == pytest.approx(getattr(once, field))


NETWORKED = """
version = 1
name = "wifi"
[network]
jitter_s = 0.1
loss = 0.25
[network.clock_offsets_s]
R2 = 0.012
"""


def test_the_world_file_carries_the_network_and_the_clocks():
    from choreolang.sim import Simulation
    from tests.runtime.fakes import straight_plan

    world = parse_world(NETWORKED)
    plan = straight_plan(offsets={"R1": (0.5, 0.6), "R2": (0.5, -0.6)})
    sim = Simulation(plan, world)
    assert (sim.network_config.loss, sim.network_config.jitter_s) == (0.25, 0.1)
    assert sim.network_config.delay_s == 0.005  # the default
    assert list(sim.offsets) == [0.0, 0.012]


def test_network_mistakes_in_a_world_file_name_the_key():
    from choreolang.world import WorldError

    with pytest.raises(WorldError, match=r"network\.loss: a probability below 1"):
        parse_world("version = 1\n[network]\nloss = 1.0")
    with pytest.raises(WorldError, match=r"network\.clock_offsets_s\.R9: no robot 'R9'"):
        WorldState(parse_world(NETWORKED.replace("R2 =", "R9 =")), ["R1", "R2"])
