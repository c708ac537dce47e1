"""Obstacle detection, the stop rule, the lag correction, the announcements and the watchdog."""

from __future__ import annotations

import math

import numpy as np
import pytest
from choreo_runtime.control import VelocityCommand
from choreo_runtime.geometry import RuntimeInputError
from choreo_runtime.layered import LayeredScan
from choreo_runtime.safety import (
    STOP_SENTENCE,
    Announcer,
    SafetyConfig,
    SafetyMonitor,
    TeammateFootprint,
    Watchdog,
    crop_cloud,
    gate,
    lane_distances,
    mask_teammates,
    stop_distance,
    unseen_points,
    virtual_force,
    walking_lane_distances,
)

LENGTH, WIDTH = 1.2, 0.6  # sim2d
HALF = LENGTH / 2


def monitor(**config) -> SafetyMonitor:
    return SafetyMonitor(LENGTH, WIDTH, brake_decel_m_s2=1.0, config=SafetyConfig(**config))


def cloud(*points_xyz) -> np.ndarray:
    return np.array(points_xyz, dtype=np.float32).reshape(-1, 3)


# --- crop, band, flattening -----------------------------------------------------------------


def test_crop_keeps_the_4_by_4_m_square_and_the_height_band_only():
    pts = cloud(
        (1.0, 0.5, 0.5),  # kept
        (-1.9, 1.9, 1.4),  # kept: inside the square, under 1.5 m
        (2.1, 0.0, 0.5),  # outside the square
        (0.0, -2.5, 0.5),  # outside the square
        (1.0, 0.0, 0.05),  # floor
        (1.0, 0.0, 1.6),  # ceiling
        (np.nan, np.nan, np.nan),  # no return
    )
    out = crop_cloud(pts, SafetyConfig())
    assert out.dtype == np.float32
    assert out.shape == (2, 2)
    np.testing.assert_allclose(out, [[1.0, 0.5], [-1.9, 1.9]], atol=1e-6)


def test_report_offers_the_flattened_cloud_with_z_zero():
    report = monitor().process_cloud(0.0, 0.0, cloud((1.0, 0.5, 0.7)), None, None)
    xyz = report.obstacles_xyz()
    assert xyz.dtype == np.float32
    np.testing.assert_allclose(xyz, [[1.0, 0.5, 0.0]], atol=1e-6)


@pytest.mark.parametrize(
    "bad,needle",
    [
        (np.zeros((4, 2)), "shape (N, 3)"),
        (np.zeros(3), "shape (N, 3)"),
        (np.array([["a", "b", "c"]]), "numbers"),
    ],
)
def test_a_malformed_cloud_is_refused_with_a_clear_message(bad, needle):
    with pytest.raises(RuntimeInputError, match=r"points_xyz must .*" + needle.split()[0]):
        monitor().process_cloud(0.0, 0.0, bad, None, None)


# --- the stop rule --------------------------------------------------------------------------


def test_a_point_half_a_metre_ahead_stops_forward_motion_but_allows_reversing():
    m = monitor()
    m.process_cloud(0.0, 0.0, cloud((HALF + 0.50, 0.1, 0.5)), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    state = m.assess((0.0, 0.0, 0.0), 0.0)
    assert state.stop_front and not state.stop_rear
    assert state.nearest_front_m == pytest.approx(0.50, abs=1e-6)
    forward, blocked = gate(VelocityCommand(0.7, 0.3), state)
    assert forward == VelocityCommand(0.0, 0.0) and blocked
    reverse, blocked = gate(VelocityCommand(-0.3, 0.2), state)
    assert reverse == VelocityCommand(-0.3, 0.2) and not blocked


def test_a_point_behind_stops_reversing_but_allows_driving_on():
    m = monitor()
    m.process_cloud(0.0, 0.0, cloud((-HALF - 0.3, 0.0, 0.5)), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    state = m.assess((0.0, 0.0, 0.0), 0.0)
    assert state.stop_rear and not state.stop_front
    assert gate(VelocityCommand(-0.2, 0.0), state) == (VelocityCommand(0.0, 0.0), True)
    assert gate(VelocityCommand(0.5, 0.1), state) == (VelocityCommand(0.5, 0.1), False)


def test_points_beside_the_lane_or_beyond_the_stop_distance_do_not_stop():
    m = monitor(person_speed_m_s=0.0)  # lanes of fixed width
    pts = cloud(
        (HALF + 0.60, 0.0, 0.5), (0.0, WIDTH / 2 + 0.2, 0.5), (HALF + 0.3, -WIDTH / 2 - 0.2, 0.5)
    )
    m.process_cloud(0.0, 0.0, pts, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    state = m.assess((0.0, 0.0, 0.0), 0.0)
    assert not state.stop_front and not state.stop_rear


def after_an_empty_view(m: SafetyMonitor, stamp_s: float) -> SafetyMonitor:
    """`m` after a cloud without points at `stamp_s`: whatever appears 0.3 s later walked in."""
    m.process_cloud(stamp_s, stamp_s, cloud(), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    return m


def test_the_lanes_widen_by_a_persons_walk_until_the_robot_stands():
    # A point where the cloud 0.3 s older saw nothing, 0.5 m beyond the side and 0.2 m ahead
    # of the bumper. The lane reaches 0.15 m + 1.2 m/s × (cloud age + 0.2 s reaction +
    # speed / 1 m/s² braking): 0.39 m for a fresh cloud at rest, 0.75 m for one 0.3 s old,
    # 1.23 m for a fresh one at 0.7 m/s.
    beside = cloud((HALF + 0.2, WIDTH / 2 + 0.5, 0.5))
    origin = (0.0, 0.0, 0.0)
    m = after_an_empty_view(monitor(), -0.3)
    assert m.config.person_speed_m_s == 1.2  # the default
    m.process_cloud(0.0, 0.0, beside, origin, origin)
    fresh = m.assess(origin, 0.0, t_s=0.0)
    assert not fresh.stop_front and fresh.side_margin_m == pytest.approx(0.39)
    old = m.assess(origin, 0.0, t_s=0.3)
    assert old.stop_front and old.side_margin_m == pytest.approx(0.75)
    moving = after_an_empty_view(monitor(), -0.3)
    moving.process_cloud(0.0, 0.0, beside, origin, origin)
    fast = moving.assess(origin, 0.7, t_s=0.0)
    assert fast.stop_front and fast.side_margin_m == pytest.approx(1.23)
    late = after_an_empty_view(monitor(), -0.2)
    assert late.process_cloud(0.4, 0.1, beside, origin, origin).stop_front  # age 0.3
    fixed = monitor(person_speed_m_s=0.0)
    fixed.process_cloud(0.3, 0.0, beside, origin, origin)
    assert not fixed.assess(origin, 0.7, t_s=0.3).stop_front
    assert fixed.state.side_margin_m == pytest.approx(0.15)


def test_what_stood_still_gets_the_fixed_lanes_and_what_walked_in_the_wide_ones():
    # A post 0.5 m beyond the side, in every cloud: it stands, and the robot passes it at
    # speed (the first clouds, with no older one to compare with, show no motion either).
    # A person who was not there 0.3 s ago, at the same place on the other side, stops it.
    origin = (0.0, 0.0, 0.0)
    post = (HALF + 0.2, WIDTH / 2 + 0.5, 0.5)
    m = monitor()
    for k in range(4):
        m.process_cloud(0.1 * k, 0.1 * k, cloud(post), origin, origin)
        assert m.cloud is not None and not m.cloud.walking.any()
        assert not m.assess(origin, 0.7, t_s=0.1 * k).stop_front
    m.process_cloud(0.4, 0.4, cloud(post), origin, origin)
    assert m.cloud is not None and not m.cloud.walking.any()
    assert not m.assess(origin, 0.7, t_s=0.4).stop_front
    walker = (HALF + 0.2, -(WIDTH / 2 + 0.5), 0.5)  # the same, on the other side
    m.process_cloud(0.5, 0.5, cloud(post, walker), origin, origin)
    assert m.cloud.walking.tolist() == [False, True]
    assert m.assess(origin, 0.7, t_s=0.5).stop_front


def test_where_the_earlier_cloud_could_not_look_nothing_counts_as_walking():
    # The robot turned 90° left in 0.3 s: a wall point 1.9 m to its new front was outside
    # the earlier crop square (2.0 m ahead of it and 1.9 m to its right). It is not known
    # to walk; a point that was inside the earlier square and not seen there is.
    m = monitor()
    m.process_cloud(0.0, 0.0, cloud((1.0, 1.0, 0.5)), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    turned = (0.0, 0.0, math.pi / 2)
    m.process_cloud(0.3, 0.3, cloud((1.9, -1.9, 0.5), (0.5, 0.5, 0.5)), turned, turned)
    assert m.cloud is not None and m.cloud.walking.tolist() == [False, True]


def test_unseen_points_match_earlier_points_within_the_tolerance_only():
    earlier = np.array([[1.0, 1.0], [-3.0, 2.0]])
    points = np.array(
        [
            [1.07, 1.07],  # 0.099 m away: seen
            [1.0, 0.91],  # 0.09 m: seen
            [1.0, 1.25],  # 0.25 m: beyond 2.12 × 0.10 m, unseen
            [-3.0, 2.3],  # 0.3 m: unseen
        ]
    )
    assert unseen_points(points, earlier, 0.10).tolist() == [False, False, True, True]
    assert unseen_points(points, earlier[:0], 0.10).all()
    assert unseen_points(points[:0], earlier, 0.10).shape == (0,)


def test_the_stop_distance_grows_with_speed():
    # 0.55 m + 0.7 m/s · 0.2 s + 0.7² / (2 · 1 m/s²) = 0.935 m
    assert stop_distance(0.55, 0.7, 0.2, 1.0) == pytest.approx(0.935)
    m = monitor()
    m.process_cloud(0.0, 0.0, cloud((HALF + 0.8, 0.0, 0.5)), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert not m.assess((0.0, 0.0, 0.0), 0.0).stop_front  # at rest 0.8 m is far enough
    assert m.assess((0.0, 0.0, 0.0), 0.7).stop_front  # at cruise speed it is not


def test_a_raised_flag_is_lowered_only_when_the_way_is_clear_at_top_speed():
    m = monitor()  # v_max 1 m/s: the release distance is 0.55 + 0.2 + 0.5 + 0.05 = 1.30 m
    origin = (0.0, 0.0, 0.0)
    m.process_cloud(0.0, 0.0, cloud((HALF + 0.5, 0.0, 0.5)), origin, origin)
    assert m.assess(origin, 0.0).stop_front
    # The obstacle backs off to 1.2 m: far beyond the standstill distance, but a robot that
    # would now speed up to catch its slot could not stop in time -> still stopped.
    m.process_cloud(0.1, 0.1, cloud((HALF + 1.2, 0.0, 0.5)), origin, origin)
    assert m.assess(origin, 0.0).stop_front
    m.process_cloud(0.2, 0.2, cloud((HALF + 1.31, 0.0, 0.5)), origin, origin)
    assert not m.assess(origin, 0.0).stop_front
    # Unlatched, 1.2 m at standstill does not raise the flag.
    m.process_cloud(0.3, 0.3, cloud((HALF + 1.2, 0.0, 0.5)), origin, origin)
    assert not m.assess(origin, 0.0).stop_front


def test_the_cloud_is_shifted_by_the_robots_motion_since_the_stamp():
    # A monitor alone: pose at the stamp and now are given; RobotRuntime gets them from its
    # pose history (tested in test_robot).
    m = monitor()
    then, now = (1.0, 2.0, math.pi / 2), (1.0, 2.21, math.pi / 2)
    report = m.process_cloud(10.0, 9.7, cloud((2.0, 0.0, 0.5)), then, now)
    np.testing.assert_allclose(report.points_xy, [[1.79, 0.0]], atol=1e-6)


# --- curved lanes ---------------------------------------------------------------------------

R_TURN = 1.5  # a left turn of radius 1.5 m: the turning centre at (0, 1.5)


def wall(x0: float, x1: float) -> np.ndarray:
    """A wall ahead on the right, on the line y = 0.8 x − 1.2, as a cloud every 2 cm."""
    x = np.arange(x0, x1, 0.02)
    return cloud(*[(xi, 0.8 * xi - 1.2, 0.5) for xi in x])


def test_a_wall_across_the_straight_lane_but_outside_the_curve_stops_nobody_on_the_curve():
    # The line crosses the straight lane (|y| ≤ 0.45) from x = 0.94 m, 0.34 m beyond the
    # bumper; it passes the turning centre at 2.11 m, outside the curved lane's outer edge
    # (1.5 + 0.45 + 0.10 swept by the outer corners).
    m = monitor()
    m.process_cloud(0.0, 0.0, wall(0.0, 2.0), None, None)
    origin = (0.0, 0.0, 0.0)
    straight = m.assess(origin, 0.35)
    assert straight.stop_front and straight.nearest_front_m == pytest.approx(0.34, abs=0.02)
    # The same robot about to drive the curve: the raised flag is released at once (the lane
    # is clear at any distance), and a fresh monitor does not stop either.
    curved = m.assess(origin, 0.35, curvature_1_m=1.0 / R_TURN)
    assert not curved.stop_front and curved.nearest_front_m == math.inf
    fresh = monitor()
    fresh.assess(origin, 0.35, curvature_1_m=1.0 / R_TURN)
    report = fresh.process_cloud(0.0, 0.0, wall(0.0, 2.0), None, None)
    assert not report.stop_front  # process_cloud re-uses the curvature assess was given
    # Turning the other way, towards the wall, it stops.
    other = monitor()
    other.process_cloud(0.0, 0.0, wall(0.0, 2.0), None, None)
    assert other.assess(origin, 0.35, curvature_1_m=-1.0 / R_TURN).stop_front


@pytest.mark.parametrize("phi", [0.85, 1.2])
def test_a_box_on_the_curve_stops_the_robot_by_its_arc_length_though_off_the_straight_lane(phi):
    box = (R_TURN * math.sin(phi), R_TURN * (1.0 - math.cos(phi)), 0.5)
    assert abs(box[1]) > 0.5 * WIDTH + 0.15  # beside the straight lane
    m = monitor()
    m.process_cloud(0.0, 0.0, cloud(box), None, None)
    origin = (0.0, 0.0, 0.0)
    assert m.assess(origin, 0.7).nearest_front_m == math.inf
    state = m.assess(origin, 0.7, curvature_1_m=1.0 / R_TURN)
    arc_m = R_TURN * phi - HALF
    assert state.nearest_front_m == pytest.approx(arc_m, abs=1e-5)
    assert state.stop_front == (arc_m < state.front_limit_m)
    # Reversing along the same circle, the mirror image of the box is as far behind.
    m.process_cloud(0.0, 0.0, cloud((-box[0], box[1], 0.5)), None, None)
    back = m.assess(origin, -0.7, curvature_1_m=1.0 / R_TURN)
    assert (
        back.nearest_rear_m == pytest.approx(arc_m, abs=1e-5) and back.nearest_front_m == math.inf
    )


def test_curved_lanes_are_the_straight_ones_at_zero_curvature_and_sane_at_any():
    rng = np.random.default_rng(3)
    pts = rng.uniform(-2.0, 2.0, size=(400, 2)).astype(np.float32)
    side = np.where(rng.uniform(size=400) < 0.3, 1.2, 0.15)
    for margin in (0.15, side):
        exact = lane_distances(pts, LENGTH, WIDTH, margin)
        for k in (0.0, 1e-12, -1e-10, math.nan):
            assert lane_distances(pts, LENGTH, WIDTH, margin, k) == exact
        for k in (0.05, -0.3, 1.0, -2.2, 50.0, -math.inf):
            front, rear = lane_distances(pts, LENGTH, WIDTH, margin, k)
            assert 0.0 <= front < math.inf and 0.0 <= rear < math.inf
    # Curvature is bounded to keep the turning centre at the lane's edge: a point just short
    # of the centre of the tightest turn is beside the robot, at distance 0; one on the far
    # side of that circle is half a circle away, in the rear part.
    reach = 0.5 * WIDTH + 0.15
    near = np.array([[0.0, reach - 0.01]])
    assert lane_distances(near, LENGTH, WIDTH, 0.15, 1e6) == (0.0, math.inf)
    far = lane_distances(np.array([[-1e-3, 2.0 * reach]]), LENGTH, WIDTH, 0.15, 1e6)
    assert far[0] == math.inf and far[1] == pytest.approx(math.pi * reach - HALF, abs=1e-2)


# --- teammates ------------------------------------------------------------------------------


def test_points_inside_a_teammates_grown_footprint_are_masked():
    mate = TeammateFootprint("R2", (0.0, 1.0, 0.0), LENGTH, WIDTH)
    pts = np.array(
        [
            [0.5, 1.0],  # inside the footprint
            [0.0, 0.65],  # 0.05 m outside its side: inside the 0.10 m margin
            [0.0, 0.55],  # 0.15 m outside: an obstacle
            [HALF + 0.3, 0.0],  # nowhere near
        ],
        dtype=np.float32,
    )
    kept = mask_teammates(pts, (0.0, 0.0, 0.0), [mate], margin_m=0.10, crop_half_size_m=2.0)
    np.testing.assert_allclose(kept, [[0.0, 0.55], [HALF + 0.3, 0.0]], atol=1e-6)


def test_an_off_plan_teammate_is_an_obstacle_in_the_fixed_lanes_an_on_plan_one_is_ignored():
    # A teammate beside the robot, 0.30 m from its side: inside the lane a walking person
    # gets (0.39 m at rest), outside the fixed one (0.15 m). Off plan, its points are
    # obstacles, but its motion is known: the fixed lane. 0.10 m from the side it stops us.
    origin = (0.0, 0.0, 0.0)

    def state(gap_m, on_plan):
        y = WIDTH + gap_m
        body = cloud(*[(x, y - WIDTH / 2, 0.5) for x in np.linspace(-HALF, HALF, 13)])
        mate = TeammateFootprint("R2", (0.0, y, 0.0), LENGTH, WIDTH, on_plan=on_plan)
        m = monitor()
        report = m.process_cloud(0.0, 0.0, body, origin, origin, [mate])
        return report, m.assess(origin, 0.0, t_s=0.0)

    report, far = state(0.30, on_plan=False)
    assert not far.stop_front and report.n_teammate_masked == 0
    assert len(report.points_xy) == 13  # still published as obstacles
    assert state(0.10, on_plan=False)[1].stop_front
    report, near_on_plan = state(0.10, on_plan=True)
    assert not near_on_plan.stop_front and report.n_teammate_masked == 13


def test_a_teammates_footprint_grows_by_its_staleness():
    mate = TeammateFootprint("R2", (0.0, 1.0, 0.0), LENGTH, WIDTH, grow_m=0.2)
    pts = np.array([[0.0, 0.55], [0.0, 0.35]], dtype=np.float32)  # 0.25 and 0.45 m outside
    kept = mask_teammates(pts, (0.0, 0.0, 0.0), [mate], margin_m=0.10, crop_half_size_m=2.0)
    np.testing.assert_allclose(kept, [[0.0, 0.35]], atol=1e-6)


def test_teammate_footprint_is_placed_in_the_frame_of_the_scan():
    # The robot was at (5, 5) facing +y when the scan was taken; the teammate stood 1 m to its
    # right in the world, i.e. at (6, 5): in base_link that is (0, -1).
    mate = TeammateFootprint("R2", (6.0, 5.0, math.pi / 2), LENGTH, WIDTH)
    pts = np.array([[0.0, -1.0], [0.0, 1.0]], dtype=np.float32)
    kept = mask_teammates(pts, (5.0, 5.0, math.pi / 2), [mate], 0.1, 2.0)
    np.testing.assert_allclose(kept, [[0.0, 1.0]], atol=1e-6)


# --- virtual force --------------------------------------------------------------------------


def test_virtual_force_pushes_away_from_near_obstacles_only():
    ahead_left = np.array([[HALF + 0.3, 0.4]], dtype=np.float32)
    fx, fy = virtual_force(ahead_left, LENGTH, WIDTH, radius_m=1.5)
    assert fx < 0 and fy < 0
    # Strength: 1 - distance / radius with the distance from the footprint (0.3, 0.1).
    assert math.hypot(fx, fy) == pytest.approx(1 - math.hypot(0.3, 0.1) / 1.5, abs=1e-6)
    far = np.array([[HALF + 2.0, 0.0]], dtype=np.float32)
    assert virtual_force(far, LENGTH, WIDTH, 1.5) == (0.0, 0.0)
    assert virtual_force(np.empty((0, 2), np.float32), LENGTH, WIDTH, 1.5) == (0.0, 0.0)


# --- announcements --------------------------------------------------------------------------


def test_say_once_then_beep_every_three_seconds_until_clear():
    a = Announcer()
    heard = []
    for k in range(0, 101):  # 10 Hz for 10 s, blocked from 1.0 s to 8.0 s
        t = round(0.1 * k, 9)
        blocked = 1.0 <= t < 8.0
        heard += [(e.t_s, e.kind, e.text) for e in a.update(t, blocked)]
    assert heard[0] == (1.0, "say", STOP_SENTENCE)
    assert [(t, k) for t, k, _ in heard[1:3]] == [
        (pytest.approx(4.0), "beep"),
        (pytest.approx(7.0), "beep"),
    ]
    assert heard[3][1] == "clear" and heard[3][0] == pytest.approx(8.0)
    assert len(heard) == 4
    # The next stop speaks again.
    assert [e.kind for e in a.update(9.0, True)] == ["say"]


# --- watchdog -------------------------------------------------------------------------------


def test_lidar_silence_longer_than_0_3_s_is_a_fault():
    w = Watchdog()
    assert w.check(5.0) is None  # not armed before the first cloud
    w.cloud_arrived(10.0)
    assert w.check(10.3) is None
    fault = w.check(10.31)
    assert fault is not None and "no LIDAR cloud for 0.31 s" in fault


def test_a_pose_that_stops_updating_is_a_fault():
    w = Watchdog()
    assert w.check(10.5, newest_pose_s=10.0) is None
    fault = w.check(10.6, newest_pose_s=10.0)
    assert fault is not None and "no new pose for 0.60 s" in fault


def test_three_consecutive_pose_failures_are_a_fault():
    w = Watchdog()
    assert w.pose_failed("extrapolation") is None
    assert w.pose_failed("extrapolation") is None
    w.pose_ok()
    assert w.pose_failed("x") is None
    assert w.pose_failed("x") is None
    fault = w.pose_failed("lookup would require extrapolation")
    assert fault is not None and "3 times in a row" in fault and "extrapolation" in fault


@pytest.mark.parametrize("n_wall", [60, 700])  # 700: more than WalkingTest.SMALL, by cells
def test_the_lazy_walking_test_decides_as_testing_every_point_would(n_wall):
    # A robot driving past a wall with people walking in: the lanes ask `WalkingTest.of`
    # about a few points only, and decide exactly as the per-point margins of every point's
    # walking flag (`lane_distances` with an array) do, at any curvature, speed and age.
    rng = np.random.default_rng(11)
    wall = [(x, 0.9, 0.5) for x in np.linspace(-1.9, 1.9, n_wall)]
    for trial in range(20):
        clouds = []
        for k in range(4):
            people = rng.uniform(-1.6, 1.6, size=(rng.integers(0, 30), 2))
            pts = wall + [(x, y, 0.5) for x, y in people]
            clouds.append((0.1 * k, (0.07 * k, 0.0, 0.01 * k), cloud(*pts)))
        lazy, eager = monitor(), monitor()
        for t, pose, pts in clouds:
            lazy.process_cloud(t, t, pts, pose, pose)
            eager.process_cloud(t, t, pts, pose, pose)
        assert lazy.cloud is not None and eager.cloud is not None
        motion = lazy.cloud.motion
        walking = eager.cloud.walking
        assert motion is not None and walking is not None
        points = lazy.cloud.points_xy
        assert motion.of(np.arange(len(points))).tolist() == walking.tolist()
        for k in (0.0, 0.4, -1.3, 3.0, math.nan):
            for wide in (0.4, 1.59, 0.05):  # 0.05: narrower for walking points
                margins = np.where(walking, wide, 0.15)
                fresh = monitor()
                for t, pose, pts in clouds:
                    fresh.process_cloud(t, t, pts, pose, pose)
                assert fresh.cloud is not None and fresh.cloud.motion is not None
                got = walking_lane_distances(
                    points, LENGTH, WIDTH, 0.15, wide, fresh.cloud.motion, k
                )
                assert got == lane_distances(points, LENGTH, WIDTH, margins, k), (trial, k)


def test_a_layered_scan_handed_over_again_is_tested_for_walking_again():
    # The same LayeredScan object twice (a simulator whose robots stand still hands it over
    # again): its cropped points are the very same array, but the second time the earlier
    # cloud saw the person there, so she no longer counts as walking in.
    origin = (0.0, 0.0, 0.0)
    person = np.array([[[HALF + 0.2, -(WIDTH / 2 + 0.5)]]], dtype=np.float32)
    scan = LayeredScan(person, np.array([0.5], np.float32), [0])
    nothing = LayeredScan(np.full((1, 1, 2), np.nan, np.float32), np.array([0.5], np.float32), [0])
    m = monitor()
    m.process_cloud(0.0, 0.0, nothing, origin, origin)
    m.assess(origin, 0.7, t_s=0.0)  # at cruise speed: the wide lanes reach her
    assert m.process_cloud(0.3, 0.3, scan, origin, origin).stop_front  # walked in
    assert not m.process_cloud(0.6, 0.6, scan, origin, origin).stop_front  # stood there
