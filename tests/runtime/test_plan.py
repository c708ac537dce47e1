"""The plan format and its one evaluator: slot geometry, morphs, spins, holds, sealing, refusals.

Plans are built by hand from exact paths (tests/runtime/plan_fixtures.py), so every expected
value below comes from geometry, not from the evaluator under test.
"""

from __future__ import annotations

import ast
import copy
import dataclasses
import hashlib
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from choreo_runtime import (
    PLAN_VERSION,
    SUPPORTED_VERSIONS,
    Event,
    Plan,
    PlanError,
    canonical_bytes,
    load_plan,
    plan_digest,
    plan_validate,
    seal_and_load,
    seal_plan,
    turn_duration_s,
)
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from tests.runtime.plan_fixtures import (
    SIM2D,
    ExactPath,
    arc,
    chained,
    constant_speed,
    corner,
    plan_content,
    sample_leader,
    segment,
    single_leader_content,
    small_content,
    straight,
    trapezoid_speed,
)

RUNTIME_DIR = Path(__file__).resolve().parents[2] / "runtime" / "choreo_runtime"


def build(content: dict) -> Plan:
    """Seal hand-made content and load it back, as the compiler and a robot would."""
    return load_plan(json.loads(canonical_bytes(seal_plan(content))))


def frenet(content: dict) -> dict:
    """The content as a version-1 plan: slots by the Frenet rule σ = λ − Δs."""
    content["version"] = 1
    return content


def wrapped(angle: np.ndarray) -> np.ndarray:
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


def finite_differences(plan: Plan, role: str, ts: np.ndarray, h: float = 1e-5):
    """Direction of travel, signed speed and turn rate of the slot by central differences."""
    before = plan.slot_poses(role, ts - h)
    after = plan.slot_poses(role, ts + h)
    here = plan.slot_poses(role, ts)
    dx, dy = after[:, 0] - before[:, 0], after[:, 1] - before[:, 1]
    direction = np.arctan2(dy, dx)
    speed = (dx * np.cos(here[:, 2]) + dy * np.sin(here[:, 2])) / (2 * h)
    turn = (after[:, 2] - before[:, 2]) / (2 * h)
    return direction, speed, turn


# -- slot geometry --------------------------------------------------------------------------


def test_on_a_straight_the_slot_is_the_rigid_offset():
    offsets = {"R1": (0.5, 0.6), "R2": (0.5, -0.6), "R3": (1.7, 0.6)}
    plan = build(single_leader_content(straight(), constant_speed(0.5), 20.0, offsets))
    for t in np.linspace(0.0, 20.0, 41):
        for role, (ds, d) in offsets.items():
            assert plan.slot_pose(role, t) == pytest.approx((0.5 * t - ds, d, 0.0), abs=1e-9)
            assert plan.slot_twist(role, t) == pytest.approx((0.5, 0.0), abs=1e-9)


@pytest.mark.parametrize("radius", [2.0, -2.5])
@pytest.mark.parametrize("d", [0.5, -0.5])
def test_on_an_arc_a_lateral_slot_drives_the_concentric_circle(radius, d):
    # version 1: the slot sits at σ = λ − Δs, so it enters the arc Δs behind the leader
    v, ds = 0.5, 0.5
    plan = build(
        frenet(single_leader_content(arc(radius), constant_speed(v), 20.0, {"R1": (ds, d)}))
    )
    kappa = 1.0 / radius
    for t in np.linspace(ds / v, 20.0, 50):
        x, y, theta = plan.slot_pose("R1", t)
        assert math.hypot(x, y - radius) == pytest.approx(abs(radius - d), abs=1e-6)
        assert theta == pytest.approx(kappa * (v * t - ds), abs=1e-6)
        assert plan.slot_twist("R1", t) == pytest.approx((v * (1 - kappa * d), v * kappa), abs=1e-9)


def test_a_row_behind_reproduces_the_pose_ahead_of_it_later():
    v = 0.5
    offsets = {"F": (0.5, 0.4), "B": (1.7, 0.4), "C": (1.0, 0.0)}
    plan = build(frenet(single_leader_content(corner(), constant_speed(v), 20.0, offsets)))
    lag_s = (1.7 - 0.5) / v
    for t in np.linspace(lag_s, 20.0, 60):
        assert plan.slot_pose("B", t) == pytest.approx(plan.slot_pose("F", t - lag_s), abs=1e-9)
    for t in np.linspace(1.0 / v, 20.0, 60):
        assert plan.slot_pose("C", t) == pytest.approx(
            plan.leader_pose("L0", t - 1.0 / v), abs=1e-9
        )


def test_in_a_clothoid_corner_the_slot_is_the_exact_frenet_point():
    path = corner(radius_m=1.5, ramp_m=1.0)
    ds, d, v = 0.5, -0.6, 0.5
    plan = build(frenet(single_leader_content(path, constant_speed(v), 20.0, {"R1": (ds, d)})))
    ts = np.linspace(ds / v, 20.0, 400)
    s_slot = v * ts - ds
    px, py = path.point(s_slot)
    theta = path.theta(s_slot)
    kappa = path.kappa(s_slot)
    states = plan.slot_states("R1", ts)
    # Between two 10 Hz samples that straddle a kink of the curvature (where a ramp meets the
    # arc) the cubic rounds the kink: micrometres of position, and curvature to a few 1e-3.
    np.testing.assert_allclose(states[:, 0], px - d * np.sin(theta), atol=3e-5)
    np.testing.assert_allclose(states[:, 1], py + d * np.cos(theta), atol=3e-5)
    np.testing.assert_allclose(states[:, 2], theta, atol=3e-5)
    np.testing.assert_allclose(states[:, 3], v * (1 - kappa * d), atol=2e-3)
    np.testing.assert_allclose(states[:, 4], v * kappa, atol=2e-3)
    assert states[:, 2].max() == pytest.approx(math.pi / 2, abs=3e-5)


def test_behind_the_leaders_first_sample_the_slot_waits_on_the_straight_line_back():
    plan = build(
        frenet(single_leader_content(arc(2.0), constant_speed(0.5), 20.0, {"R1": (1.7, 0.5)}))
    )
    assert plan.slot_pose("R1", 0.0) == pytest.approx((-1.7, 0.5, 0.0), abs=1e-12)
    assert plan.slot_pose("R1", 1.0) == pytest.approx((-1.2, 0.5, 0.0), abs=1e-12)
    assert plan.slot_twist("R1", 1.0) == pytest.approx((0.5, 0.0), abs=1e-12)
    assert plan.slot_pose("R1", 3.4) == pytest.approx((0.0, 0.5, 0.0), abs=1e-9)
    x, y, _ = plan.slot_pose("R1", 6.0)
    assert math.hypot(x, y - 2.0) == pytest.approx(1.5, abs=1e-6)
    assert plan.robots["R1"].start_pose == pytest.approx((-1.7, 0.5, 0.0), abs=1e-12)


def exact_station(path, lam: float, gap: float, d: float) -> float:
    """σ with Φ_d(σ) = Φ_d(λ) − gap, Φ_d(s) = s − d·θ(s), by bisection on the exact path
    (straight before its start): an implementation independent of the evaluator's Newton."""

    def phi(s: float) -> float:
        return s - d * float(path.theta(max(s, 0.0)))

    target = phi(lam) - gap
    lo, hi = lam - gap - 20.0, lam - gap + 20.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if phi(mid) < target else (lo, mid)
    return 0.5 * (lo + hi)


@pytest.mark.parametrize("d", [0.5, -0.5])
def test_on_a_steady_arc_a_column_keeps_its_row_gap_along_its_own_track(d):
    # Rows 1.2 m apart in one column at lateral d on a left arc of radius 2 (d > 0: inside).
    radius, v, gap = 2.0, 0.5, 1.2
    offsets = {"F": (0.5, d), "B": (0.5 + gap, d)}
    content = single_leader_content(arc(radius), constant_speed(v), 20.0, offsets)
    own, old = build(content), build(frenet(copy.deepcopy(content)))
    assert own.version == 2 and old.version == 1
    track_r = radius - d
    for t in np.linspace(12.0, 20.0, 9):  # both rows well on the arc
        angles = {}
        for name, plan in (("own", own), ("old", old)):
            (fx, fy, _), (bx, by, _) = plan.slot_pose("F", t), plan.slot_pose("B", t)
            assert math.hypot(fx, fy - radius) == pytest.approx(track_r, abs=1e-6)
            assert math.hypot(bx, by - radius) == pytest.approx(track_r, abs=1e-6)
            angles[name] = float(wrapped(math.atan2(fy - radius, fx) - math.atan2(by - radius, bx)))
        # version 2: the arc between them on their own circle is the written gap
        assert angles["own"] * track_r == pytest.approx(gap, abs=1e-7)
        # version 1: the gap is measured on the leader's path, (1 − κd) of it on theirs
        assert angles["old"] * track_r == pytest.approx(gap * (1 - d / radius), abs=1e-7)
        for role in offsets:
            assert own.slot_twist(role, t) == pytest.approx((v * (1 - d / radius), v / radius))


@pytest.mark.parametrize("d", [0.6, -0.6])
def test_in_a_clothoid_corner_the_own_track_slot_is_at_its_exact_station(d):
    path = corner(radius_m=1.5, ramp_m=1.0)
    ds, v = 0.5, 0.5
    plan = build(single_leader_content(path, constant_speed(v), 20.0, {"R1": (ds, d)}))
    ts = np.linspace(0.0, 20.0, 200)
    sigma = np.array([exact_station(path, v * t, ds, d) for t in ts])
    s_in = np.maximum(sigma, 0.0)
    px, py = path.point(s_in)
    px, py = px + np.minimum(sigma, 0.0), py  # straight back along +x before the start
    theta = path.theta(s_in)
    states = plan.slot_states("R1", ts)
    np.testing.assert_allclose(states[:, 0], px - d * np.sin(theta), atol=3e-5)
    np.testing.assert_allclose(states[:, 1], py + d * np.cos(theta), atol=3e-5)
    np.testing.assert_allclose(states[:, 2], theta, atol=3e-5)
    # its speed follows the curvature at the leader's station, not at its own
    np.testing.assert_allclose(states[:, 3], v * (1 - path.kappa(v * ts) * d), atol=2e-3)
    # and on its own track it stays ds behind the leader's normal: Φ_d(λ) − Φ_d(σ) = ds
    lam = v * ts
    along = lam - d * path.theta(lam) - (sigma - d * theta)
    np.testing.assert_allclose(along, ds, atol=1e-9)


def test_an_own_track_slot_outside_a_curves_centre_is_refused_but_version_1_reverses():
    content = single_leader_content(arc(0.8), constant_speed(0.5), 10.0, {"R1": (0.5, 1.0)})
    with pytest.raises(
        PlanError,
        match=r"^assignments\.R1\[0\]: R1's slot at 1 m beside "
        r"leader 'L0' passes a curve of radius 0\.8 m",
    ):
        seal_plan(content)
    plan = build(frenet(content))
    assert plan.slot_twist("R1", 5.0)[0] < 0.0  # the Frenet slot drives backwards there


def test_kappa_range_bounds_the_interpolated_curvature_exactly():
    from choreo_runtime.plan_eval import SCALAR, LeaderTable

    samples = np.array(sample_leader(corner(radius_m=1.3, ramp_m=0.7), constant_speed(0.4), 20.0))
    table = LeaderTable("L0", samples)
    rng = np.random.default_rng(5)
    for _ in range(200):
        a, b = np.sort(rng.uniform(-1.0, 9.0, 2))
        dense = np.linspace(a, b, 4001)
        kappa = np.array([table.heading_at(SCALAR, float(x))[1] for x in dense])
        lo, hi = table.kappa_range(float(a), float(b))
        assert lo <= kappa.min() + 1e-12 and hi >= kappa.max() - 1e-12
        assert lo == pytest.approx(kappa.min(), abs=2e-3) and hi == pytest.approx(
            kappa.max(), abs=2e-3
        )


def test_the_station_solve_converges_on_s_curves_forwards_and_backwards_in_both_backends():
    from choreo_runtime.plan_eval import ARRAY, SCALAR, TRACK_MAX_STEPS, LeaderTable, track_station

    # a tight S (radius 0.8 right, then left) and offsets up to 0.7 m on either side
    pieces = [(1.0, 0.0, 0.0), (0.4, 0.0, -1.25), (0.8, -1.25, -1.25), (0.4, -1.25, 0.0)]
    pieces += [(0.4, 0.0, 1.25), (0.8, 1.25, 1.25), (0.4, 1.25, 0.0)]
    samples = np.array(sample_leader(ExactPath(pieces), constant_speed(0.5), 20.0))
    table = LeaderTable("L0", samples)
    rng = np.random.default_rng(3)
    lam = rng.uniform(-1.0, 8.0, 3000)
    ds = rng.uniform(-2.5, 2.5, 3000)  # negative: Φ_d inverted, as the compiler uses it
    d = rng.uniform(-0.7, 0.7, 3000)
    steps = []

    def counted(update, state, limit):
        def update_counted(*args):
            steps.append(1)
            return update(*args)

        return type(ARRAY).iterate(update_counted, state, limit)

    array_ops = copy.copy(ARRAY)
    array_ops.iterate = counted
    theta, kappa = table.heading_at(ARRAY, lam)
    sigma = track_station(array_ops, lambda x: table.heading_at(ARRAY, x), lam, theta, ds, d, kappa)
    assert len(steps) < TRACK_MAX_STEPS
    residual = (sigma - d * table.heading_at(ARRAY, sigma)[0]) - (lam - d * theta - ds)
    assert np.abs(residual).max() < 1e-9
    for k in range(0, 3000, 97):
        th, ka = table.heading_at(SCALAR, float(lam[k]))
        one = track_station(
            SCALAR, lambda x: table.heading_at(SCALAR, x), float(lam[k]), th, ds[k], d[k], ka
        )
        assert one == pytest.approx(sigma[k], abs=1e-12)


def test_an_anchored_row_stays_abreast_and_the_row_behind_keeps_its_gap_to_it():
    # leader anchored 0.5 m behind: the row at ds = 0.5 is on the path's normal (the Frenet
    # point), the row at ds = 1.7 is 1.2 m behind it along each robot's own circle
    radius, v = 2.0, 0.5
    offsets = {"F1": (0.5, 0.5), "F2": (0.5, -0.5), "B1": (1.7, 0.5), "B2": (1.7, -0.5)}
    content = single_leader_content(arc(radius), constant_speed(v), 20.0, offsets)
    content["leaders"][0]["anchor"] = 0.5
    plan = build(content)
    for t in np.linspace(12.0, 20.0, 5):
        station = v * t - 0.5
        for role, d in (("F1", 0.5), ("F2", -0.5)):
            x, y, theta = plan.slot_pose(role, t)
            assert theta == pytest.approx(station / radius, abs=1e-6)
            assert (x, y) == pytest.approx(
                (-(radius - d) * math.sin(-theta), radius - (radius - d) * math.cos(theta)),
                abs=1e-6,
            )
            _, _, btheta = plan.slot_pose("B" + role[1], t)
            assert (theta - btheta) * (radius - d) == pytest.approx(1.2, abs=1e-6)
    with pytest.raises(PlanError, match=r"^leaders\[0\]: unknown key 'anchor'"):
        seal_plan(frenet(copy.deepcopy(content)))


def random_plan(rng: np.random.Generator, version: int) -> Plan:
    """A random corner (clothoid ramps, arc, either side), a trapezoid drive, and a slot that
    starts behind the path's start, morphs through the corner and holds a new offset."""
    radius = float(rng.uniform(1.2, 3.0))
    ramp = float(rng.uniform(0.2, min(1.5, 0.9 * radius * math.pi / 2)))
    sign = 1.0 if rng.random() < 0.5 else -1.0
    path = corner(radius_m=radius, ramp_m=ramp, lead_m=float(rng.uniform(0.3, 2.0)))
    if sign < 0:
        mirrored = zip(np.diff(path.knots), path.kappa0, path.kappa1, strict=True)
        path = ExactPath([(p, -k0, -k1) for p, k0, k1 in mirrored][:-1])
    dist = float(path.knots[-2] + 2.0)
    samples = sample_leader(path, trapezoid_speed(dist, 0.6, 0.5), 20.0)
    reach = 0.7 * radius
    a = (float(rng.uniform(0.0, 2.0)), float(rng.uniform(-reach, reach)))
    b = (float(rng.uniform(0.0, 2.0)), float(rng.uniform(-reach, reach)))
    t_a, t_b = float(rng.uniform(0.5, 4.0)), float(rng.uniform(10.0, 14.0))
    content = plan_content(
        {"L0": samples},
        {"R1": [segment(0, t_a, a), segment(t_a, t_b, a, b), segment(t_b, 20.0, b)]},
        20.0,
    )
    content["version"] = version
    return build(content)


@pytest.mark.parametrize("version", [1, 2])
def test_random_corner_morphs_agree_with_finite_differences_in_both_backends(version):
    rng = np.random.default_rng(11 + version)
    checked = 0
    for _ in range(12):
        try:
            plan = random_plan(rng, version)
        except PlanError as exc:  # a morph that would have to drive backwards is fine to skip
            assert "drive" in str(exc) or "radius" in str(exc), exc
            continue
        ts = np.linspace(0.05, 19.95, 800)
        states = plan.slot_states("R1", ts)
        scalar = np.array([plan.slot_state("R1", t) for t in ts])
        np.testing.assert_allclose(states, scalar, rtol=0, atol=1e-12)
        direction, speed, turn = finite_differences(plan, "R1", ts)
        moving = np.abs(states[:, 3]) > 1e-3
        heading = np.where(states[:, 3] < 0, states[:, 2] + math.pi, states[:, 2])
        np.testing.assert_allclose(wrapped(direction - heading)[moving], 0.0, atol=1e-4)
        np.testing.assert_allclose(states[:, 3], speed, atol=1e-4)
        np.testing.assert_allclose(states[:, 4], turn, atol=1e-3)
        checked += 1
    assert checked >= 6


# -- formation changes ----------------------------------------------------------------------


def morph_plan() -> Plan:
    return build(
        plan_content(
            {"L0": sample_leader(straight(), constant_speed(0.5), 20.0)},
            {
                "R1": [
                    segment(0, 4, (1.0, 0.5)),
                    segment(4, 12, (1.0, 0.5), (1.5, -0.5)),
                    segment(12, 20, (1.5, -0.5)),
                ]
            },
            20.0,
        )
    )


def test_a_morph_moves_the_slot_continuously_to_exactly_the_new_offset():
    plan = morph_plan()
    ts = np.arange(0.0, 20.0, 1e-3)
    poses = plan.slot_poses("R1", ts)
    steps = np.hypot(np.diff(poses[:, 0]), np.diff(poses[:, 1]))
    assert steps.max() < 0.6e-3  # never faster than 0.6 m/s: no jump anywhere
    assert plan.slot_pose("R1", 4.0) == pytest.approx((2.0 - 1.0, 0.5, 0.0), abs=1e-12)
    for t in (12.0, 15.0, 20.0):
        assert plan.slot_pose("R1", t) == pytest.approx((0.5 * t - 1.5, -0.5, 0.0), abs=1e-9)
    leader, ds, d = plan.assignment_at("R1", 8.0)
    assert (leader, ds, d) == ("L0", pytest.approx(1.25), pytest.approx(0.0, abs=1e-12))


def test_during_a_morph_the_heading_is_the_direction_of_travel():
    plan = morph_plan()
    ts = np.linspace(4.01, 11.99, 200)
    direction, speed, turn = finite_differences(plan, "R1", ts)
    states = plan.slot_states("R1", ts)
    np.testing.assert_allclose(wrapped(states[:, 2] - direction), 0.0, atol=1e-6)
    np.testing.assert_allclose(states[:, 3], speed, atol=1e-6)
    np.testing.assert_allclose(states[:, 4], turn, atol=1e-5)
    assert plan.slot_pose("R1", 8.0)[2] < -0.2  # it really does steer right mid-morph


def test_a_morph_on_an_arc_also_heads_where_the_slot_goes():
    plan = build(
        plan_content(
            {"L0": sample_leader(arc(3.0), constant_speed(0.6), 16.0)},
            {
                "R1": [
                    segment(0, 2, (0.5, 0.6)),
                    segment(2, 14, (0.5, 0.6), (1.2, -0.6)),
                    segment(14, 16, (1.2, -0.6)),
                ]
            },
            16.0,
        )
    )
    ts = np.linspace(2.01, 13.99, 200)
    direction, speed, turn = finite_differences(plan, "R1", ts)
    states = plan.slot_states("R1", ts)
    np.testing.assert_allclose(wrapped(states[:, 2] - direction), 0.0, atol=1e-6)
    np.testing.assert_allclose(states[:, 3], speed, atol=1e-6)
    np.testing.assert_allclose(states[:, 4], turn, atol=1e-5)
    x, y, _ = plan.slot_pose("R1", 15.0)
    assert math.hypot(x, y - 3.0) == pytest.approx(3.6, abs=1e-6)


def test_a_morph_pauses_while_the_leader_stops_and_keeps_its_heading():
    speed = chained(trapezoid_speed(2.0, 0.5, 0.5), trapezoid_speed(2.0, 0.5, 0.5, 8.0))
    plan = build(
        plan_content(
            {"L0": sample_leader(straight(), speed, 20.0)},
            {"R1": [segment(0, 20, (0.5, 0.5), (0.5, -0.5))]},
            20.0,
        )
    )
    resting = plan.slot_states("R1", np.linspace(5.0, 8.0, 31))
    np.testing.assert_allclose(resting[:, :3], np.broadcast_to(resting[0, :3], (31, 3)), atol=1e-12)
    np.testing.assert_allclose(resting[:, 3:], 0.0, atol=1e-12)
    just_before = plan.slot_pose("R1", 5.0 - 1e-6)
    assert resting[0, 2] == pytest.approx(just_before[2], abs=1e-6)
    assert resting[0, 2] < -0.3  # halfway through the morph, still pointing where it goes
    assert plan.slot_pose("R1", 13.0) == pytest.approx((3.5, -0.5, 0.0), abs=1e-9)


def test_a_morph_without_the_leader_moving_is_refused():
    content = plan_content(
        {"L0": sample_leader(straight(), trapezoid_speed(2.0, 0.5, 0.5), 10.0)},
        {"R1": [segment(0, 6, (0.5, 0.5)), segment(6, 10, (0.5, 0.5), (0.5, -0.5))]},
        10.0,
    )
    with pytest.raises(PlanError, match=r"^assignments\.R1\[1\]: .*does not move.*sideways"):
        seal_plan(content)


# -- spins ----------------------------------------------------------------------------------


def spin_content(turns: list, second_start_s: float = 12.0) -> dict:
    speed = chained(trapezoid_speed(2.0, 0.5, 0.5), trapezoid_speed(2.0, 0.5, 0.5, second_start_s))
    return plan_content(
        {"L0": sample_leader(straight(), speed, 20.0)},
        {"R1": [segment(0, 20, (0.5, 0.5))], "R2": [segment(0, 20, (0.5, -0.5))]},
        20.0,
        spins={"R1": turns},
    )


def test_a_spin_turns_on_the_spot_and_back():
    quarter = math.pi / 2
    plan = build(
        spin_content([{"t0": 6, "t1": 8, "angle": quarter}, {"t0": 9, "t1": 11, "angle": 0.0}])
    )
    during = plan.slot_states("R1", np.linspace(5.0, 12.0, 71))
    np.testing.assert_allclose(during[:, :2], [[1.5, 0.5]] * 71, atol=1e-12)
    # The plan stores π/2 rounded to 1e-9.
    assert plan.slot_pose("R1", 7.0)[2] == pytest.approx(quarter / 2, abs=1e-9)
    assert plan.slot_pose("R1", 8.5)[2] == pytest.approx(quarter, abs=1e-9)
    assert plan.slot_pose("R1", 11.0)[2] == 0.0
    assert plan.slot_twist("R1", 7.0) == pytest.approx((0.0, quarter * 15 / 8 / 2), abs=1e-9)
    ts = np.linspace(6.0, 11.0, 101)
    _, _, turn = finite_differences(plan, "R1", ts)
    np.testing.assert_allclose(plan.slot_twists("R1", ts)[:, 1], turn, atol=1e-6)
    assert plan.slot_pose("R2", 7.0)[2] == 0.0  # only R1 spins
    assert plan.spins["R1"][0].angle_rad == pytest.approx(quarter, abs=1e-9)
    assert plan.spins["R2"] == ()


def test_a_spin_while_the_slot_moves_is_refused():
    with pytest.raises(PlanError, match=r"^spins\.R1\[0\]: R1's slot moves while it is turned"):
        seal_plan(
            spin_content([{"t0": 3, "t1": 4, "angle": 1.0}, {"t0": 4, "t1": 4.5, "angle": 0.0}])
        )


def test_a_spin_that_does_not_turn_back_before_moving_is_refused():
    with pytest.raises(PlanError, match=r"^spins\.R1\[0\]: .*turns back before the next"):
        seal_plan(spin_content([{"t0": 6, "t1": 8, "angle": 1.0}]))


def test_a_whole_turn_needs_no_turn_back_and_the_heading_stays_continuous():
    plan = build(spin_content([{"t0": 6, "t1": 9, "angle": 2 * math.pi}]))
    assert plan.slot_pose("R1", 20.0) == pytest.approx((3.5, 0.5, 2 * math.pi), abs=1e-8)


def test_turn_duration_respects_the_tighter_of_both_limits():
    w_max, alpha_max, angle = math.pi, 2.0, 2.0
    duration = turn_duration_s(angle, w_max, alpha_max)
    plan = build(
        spin_content(
            [
                {"t0": 6, "t1": 6 + duration, "angle": angle},
                {"t0": 9, "t1": 9 + duration, "angle": 0.0},
            ]
        )
    )
    ts = np.arange(5.5, 12.0, 1e-3)
    omega = plan.slot_twists("R1", ts)[:, 1]
    alpha = np.abs(np.diff(omega)) / 1e-3
    assert np.abs(omega).max() <= w_max
    assert alpha.max() <= alpha_max * 1.001
    assert alpha.max() >= alpha_max * 0.99  # acceleration is the binding limit here
    assert turn_duration_s(3.0, 1.0, 100.0) == pytest.approx(3.0 * 15 / 8)


# -- holding --------------------------------------------------------------------------------


def test_the_slot_holds_after_the_last_sample_and_outside_the_plan():
    content = plan_content(
        {"L0": sample_leader(straight(), constant_speed(0.5), 10.0)},
        {"R1": [segment(0, 20, (0.5, 0.5))]},
        20.0,
    )
    plan = build(content)
    end = plan.slot_pose("R1", 10.0)
    assert end == pytest.approx((4.5, 0.5, 0.0), abs=1e-9)
    for t in (10.5, 15.0, 20.0, 100.0):
        assert plan.slot_pose("R1", t) == end
        assert plan.slot_twist("R1", t) == (0.0, 0.0)
    assert plan.leader_pose("L0", 30.0) == pytest.approx((5.0, 0.0, 0.0), abs=1e-9)
    assert plan.slot_pose("R1", -3.0) == plan.robots["R1"].start_pose
    assert plan.slot_twist("R1", -3.0) == (0.0, 0.0)


def two_leader_content(l1_pose=(3.0, 1.0, 2 * math.pi)) -> dict:
    l0 = sample_leader(straight(), trapezoid_speed(2.0, 0.5, 0.5), 20.0)
    l1 = sample_leader(straight(l1_pose), trapezoid_speed(3.0, 0.5, 0.5, 9.0), 20.0, t_from_s=8.0)
    return plan_content(
        {"L0": l0, "L1": l1},
        {
            "R1": [segment(0, 6, (0.5, 0.5)), segment(8, 20, (1.5, -0.5), leader="L1")],
            "R2": [segment(0, 6, (0.5, -0.5)), segment(8, 20, (1.5, -1.5), leader="L1")],
        },
        20.0,
    )


def test_between_segments_the_slot_holds_then_follows_its_new_leader():
    plan = build(two_leader_content())
    for t in (5.0, 6.0, 7.0, 8.0, 8.9):
        assert plan.slot_pose("R1", t) == pytest.approx((1.5, 0.5, 0.0), abs=1e-9)
        assert plan.slot_twist("R1", t) == (0.0, 0.0)
    # L1's heading is written as 2π; the slot's heading stays continuous at 0.
    assert plan.slot_pose("R1", 20.0) == pytest.approx((4.5, 0.5, 0.0), abs=1e-9)
    assert plan.leader_pose("L1", 0.0) == pytest.approx((3.0, 1.0, 2 * math.pi), abs=1e-9)
    assert plan.assignment_at("R1", 7.0) == ("L0", 0.5, 0.5)
    assert plan.assignment_at("R1", 9.0) == ("L1", 1.5, -0.5)
    assert plan.leader_ids == ("L0", "L1")


def test_segments_that_do_not_join_are_refused():
    with pytest.raises(PlanError, match=r"^assignments\.R1\[1\]: R1's slot jumps 0\.5 m"):
        seal_plan(two_leader_content(l1_pose=(3.5, 1.0, 0.0)))


def test_a_leader_that_never_moves_needs_one_sample_and_rests_need_no_samples():
    still = build(plan_content({"L0": [[0.0] * 8]}, {"R1": [segment(0, 30, (0.5, 0.5))]}, 30.0))
    for t in (0.0, 12.0, 30.0):
        assert still.slot_pose("R1", t) == (-0.5, 0.5, 0.0)
        assert still.slot_twist("R1", t) == (0.0, 0.0)
    # Drive 2 m, rest 30 s with no sample in between, drive 2 m more.
    samples = sample_leader(straight(), trapezoid_speed(2.0, 0.5, 0.5), 6.0)
    later = sample_leader(straight(), trapezoid_speed(2.0, 0.5, 0.5, 36.0), 42.0, t_from_s=36.0)
    samples += [[t, x + 2.0, y, th, v, w, s + 2.0, k] for t, x, y, th, v, w, s, k in later]
    plan = build(plan_content({"L0": samples}, {"R1": [segment(0, 42, (0.5, 0.5))]}, 42.0))
    resting = plan.slot_states("R1", np.linspace(6.0, 36.0, 61))
    np.testing.assert_allclose(
        resting, np.broadcast_to([1.5, 0.5, 0.0, 0.0, 0.0], (61, 5)), atol=1e-12
    )
    assert plan.slot_pose("R1", 42.0) == pytest.approx((3.5, 0.5, 0.0), abs=1e-9)


def test_numpy_content_seals_to_the_same_bytes_as_plain_lists():
    content = small_content()
    as_numpy = copy.deepcopy(content)
    as_numpy["leaders"][0]["samples"] = np.array(content["leaders"][0]["samples"])
    as_numpy["duration"] = np.float64(content["duration"])
    as_numpy["events"][0]["line"] = np.int64(3)
    assert canonical_bytes(seal_plan(as_numpy)) == canonical_bytes(seal_plan(content))
    with pytest.raises(PlanError, match=r"^leaders\[0\]\.id: set is not a JSON value"):
        canonical_bytes({"leaders": [{"id": {"L0"}}]})


# -- one evaluator, two backends ------------------------------------------------------------


def rich_plan(version: int = PLAN_VERSION) -> Plan:
    """Corners, a morph, a spin, a hold and a change of leader in one plan."""
    # L0 drives 3 m through a left corner and stops at t = 6.2 s; L1 takes over where it
    # stopped and drives on from t = 9 s.
    l0 = sample_leader(
        corner(radius_m=1.2, ramp_m=0.5, lead_m=0.5), trapezoid_speed(3.0, 0.6, 0.5), 20.0
    )
    x1, y1, th1 = l0[-1][1:4]
    l1 = sample_leader(
        straight((x1, y1, th1)), trapezoid_speed(3.0, 0.5, 0.5, 9.0), 20.0, t_from_s=8.0
    )
    first = {"R1": [segment(0, 6.5, (0.5, 0.5), (1.0, -0.4))], "R2": [segment(0, 6.5, (0.5, -0.5))]}
    draft = build(dict(plan_content({"L0": l0}, first, 20.0), version=version))
    # As newVL does: each slot's offset from the new leader is where the slot stands, in the
    # new leader's frame (behind its first sample the path runs straight back).
    offsets = {}
    for role in first:
        x, y, _ = draft.slot_pose(role, 6.5)
        along = (x - x1) * math.cos(th1) + (y - y1) * math.sin(th1)
        across = -(x - x1) * math.sin(th1) + (y - y1) * math.cos(th1)
        offsets[role] = (-along, across)
    content = plan_content(
        {"L0": l0, "L1": l1},
        {
            "R1": first["R1"] + [segment(8, 20, offsets["R1"], (1.0, -0.4), "L1")],
            "R2": first["R2"] + [segment(8, 20, offsets["R2"], (0.8, 0.3), "L1")],
        },
        20.0,
        spins={"R2": [{"t0": 6.6, "t1": 7.0, "angle": -1.0}, {"t0": 7.5, "t1": 8.5, "angle": 0.0}]},
    )
    content["version"] = version
    return build(content)


@pytest.mark.parametrize("version", SUPPORTED_VERSIONS)
def test_scalar_and_vectorised_evaluation_agree_everywhere(version):
    plan = rich_plan(version)
    rng = np.random.default_rng(4)
    ts = np.concatenate([rng.uniform(-2.0, 25.0, 500), [0.0, 6.5, 6.6, 8.0, 8.5, 20.0]])
    for role in plan.roles:
        vectorised = plan.slot_states(role, ts)
        scalar = np.array([plan.slot_state(role, t) for t in ts])
        np.testing.assert_allclose(vectorised, scalar, rtol=0, atol=1e-12)
        np.testing.assert_allclose(plan.slot_poses(role, ts), scalar[:, :3], rtol=0, atol=1e-12)
        np.testing.assert_allclose(plan.slot_twists(role, ts), scalar[:, 3:], rtol=0, atol=1e-12)
    for leader_id in plan.leader_ids:
        scalar = np.array([plan.leader_pose(leader_id, t) for t in ts])
        np.testing.assert_allclose(plan.leader_poses(leader_id, ts), scalar, atol=1e-12)


@pytest.mark.parametrize("version", SUPPORTED_VERSIONS)
def test_recalled_leader_evaluations_give_exactly_the_floats_of_evaluating_afresh(version):
    from choreo_runtime.plan_eval import RECALLED

    plan = rich_plan(version)
    recalled = [
        f
        for leader in plan._leaders.values()
        for f in (leader.recalled_s, leader.recalled_path, leader.recalled_turning)
    ]
    evaluated = [0]

    def counted(function):
        def evaluate(x):
            evaluated[0] += 1
            return function(x)

        return evaluate

    for f in recalled:
        f.function = counted(f.function)
    ts = [0.0, -0.0, *np.linspace(-1.0, 21.0, 3 * RECALLED).tolist()]
    fresh = {}
    for t in ts:
        for role in plan.roles:
            for f in recalled:
                f.results.clear()
            fresh[role, t] = plan.slot_state(role, t)
    afresh, evaluated[0] = evaluated[0], 0
    for t in ts:  # every role at one time after the other, as a formation asks
        for role in plan.roles:
            assert plan.slot_state(role, t) == fresh[role, t], (role, t)
    assert evaluated[0] < 0.75 * afresh  # the later roles found what the first one left
    assert all(len(f.results) <= RECALLED for f in recalled)
    assert all(0.0 not in f.results for f in recalled)  # 0.0 and -0.0 are never kept


@pytest.mark.parametrize("version", SUPPORTED_VERSIONS)
def test_the_twist_is_the_time_derivative_of_the_pose(version):
    plan = rich_plan(version)
    ts = np.linspace(0.01, 19.99, 2000)
    for role in plan.roles:
        _, speed, turn = finite_differences(plan, role, ts)
        twists = plan.slot_twists(role, ts)
        np.testing.assert_allclose(twists[:, 0], speed, atol=1e-4)
        np.testing.assert_allclose(twists[:, 1], turn, atol=1e-4)
    assert np.abs(plan.slot_twists("R1", ts)[:, 1]).max() > 0.3  # it does turn


def test_the_leader_passes_through_its_samples():
    samples = sample_leader(corner(), trapezoid_speed(4.0, 0.6, 0.5), 12.0)
    plan = build(plan_content({"L0": samples}, {"R1": [segment(0, 12, (0.5, 0.0))]}, 12.0))
    for t, x, y, theta, *_ in samples:
        assert plan.leader_pose("L0", t) == pytest.approx((x, y, theta), abs=1e-9)


@settings(max_examples=30, deadline=None)
@given(
    curvature=st.one_of(st.just(0.0), st.floats(-0.6, -0.12), st.floats(0.12, 0.6)),
    v=st.floats(0.2, 1.0),
    ds=st.floats(0.0, 2.0),
    lateral=st.floats(-0.8, 0.8),
    t=st.floats(0.0, 9.9),
)
def test_slot_speed_equals_the_finite_difference_speed(curvature, v, ds, lateral, t):
    t = max(t, 1e-4)
    # Where the slot crosses its leader's first sample the curvature jumps from the straight
    # line behind to the arc's: a true kink, not something a derivative can match.
    assume(abs(v * t - ds) > 1e-3)
    path = straight() if curvature == 0.0 else arc(1.0 / curvature, length_m=v * 10.0 + 1.0)
    plan = build(single_leader_content(path, constant_speed(v), 10.0, {"R1": (ds, lateral)}))
    _, speed, turn = finite_differences(plan, "R1", np.array([t]))
    v_slot, w_slot = plan.slot_twist("R1", t)
    assert v_slot == pytest.approx(speed[0], abs=1e-6)
    assert w_slot == pytest.approx(turn[0], abs=1e-6)
    if v * t > ds:  # on the path itself (not the straight line behind its start)
        assert v_slot == pytest.approx(v * (1 - curvature * lateral), abs=1e-6)


# -- serialisation and digest ---------------------------------------------------------------


def test_canonical_bytes_are_deterministic_and_documented_in_form():
    content = small_content()
    shuffled = dict(reversed(list(copy.deepcopy(content).items())))
    shuffled["robots"] = dict(reversed(list(shuffled["robots"].items())))
    first = canonical_bytes(seal_plan(content))
    assert canonical_bytes(seal_plan(shuffled)) == first
    assert canonical_bytes(seal_plan(small_content())) == first
    compact = json.dumps(
        json.loads(first), sort_keys=True, separators=(",", ":"), ensure_ascii=False
    )
    assert first == compact.encode("utf-8") + b"\n"
    assert "Dobrý den, světe".encode() in first
    assert canonical_bytes({"b": 0.1 + 0.2, "a": -0.0, "c": 1, "d": 2.0000000000004}) == (
        b'{"a":0.0,"b":0.3,"c":1,"d":2.0}\n'
    )


def test_canonical_bytes_are_identical_across_interpreter_runs():
    paths = [str(RUNTIME_DIR.parent), str(Path(__file__).parent)]
    script = (
        f"import sys, hashlib; sys.path[:0] = {paths!r}\n"
        "from plan_fixtures import small_content\n"
        "from choreo_runtime import canonical_bytes, seal_plan\n"
        "print(hashlib.sha256(canonical_bytes(seal_plan(small_content()))).hexdigest())\n"
    )
    digests = set()
    for seed in ("1", "2"):
        result = subprocess.run(
            [sys.executable, "-c", script],
            capture_output=True,
            text=True,
            env={"PYTHONHASHSEED": seed},
            check=True,
            timeout=60,
        )
        digests.add(result.stdout.strip())
    expected = hashlib.sha256(canonical_bytes(seal_plan(small_content()))).hexdigest()
    assert digests == {expected}


def test_a_sealed_plan_round_trips_through_file_bytes_and_dict(tmp_path):
    sealed = seal_plan(small_content())
    data = canonical_bytes(sealed)
    path = tmp_path / "show.plan.json"
    path.write_bytes(data)
    for source in (path, str(path), data, json.loads(data), sealed):
        plan = load_plan(source)
        assert plan.digest == sealed["digest"] == plan_digest(sealed)
        assert plan.to_bytes() == data
        assert plan.version == PLAN_VERSION
    assert sealed["format"] == "choreo-plan" and sealed["digest"].startswith("sha256:")
    assert plan.events == (
        Event(0.0, 5.0, "move", 3, ("R1", "R2"), source="move 2 0"),
        Event(5.0, 5.0, "say", 4, ("R2",), text="Dobrý den, světe"),
    )
    assert plan.to_dict() == sealed


def test_seal_and_load_gives_the_sealed_dict_and_its_loaded_plan():
    sealed, plan = seal_and_load(small_content())
    assert sealed == seal_plan(small_content())
    again = load_plan(sealed)
    assert plan.to_bytes() == again.to_bytes() == canonical_bytes(sealed)
    ts = np.linspace(-1.0, plan.duration + 1.0, 57)
    for role in plan.roles:
        assert np.array_equal(plan.slot_states(role, ts), again.slot_states(role, ts))
    sealed["leaders"][0]["samples"][7][1] += 1.0  # the Plan holds no reference to the dict
    assert plan.to_bytes() == again.to_bytes()


def test_seal_and_load_refuses_what_seal_plan_refuses():
    content = small_content()
    content["version"] = 99
    with pytest.raises(PlanError, match="version"):
        seal_and_load(content)


def test_the_package_imports_a_module_when_one_of_its_names_is_first_used():
    probe = (
        "import sys, choreo_runtime as r; "
        "mods = lambda: sorted(m for m in sys.modules if m.startswith('choreo_runtime.')); "
        "before = mods(); r.load_plan; plan_only = mods(); "
        "missing = [n for n in r.__all__ if getattr(r, n) is None]; "
        "print(before, 'choreo_runtime.robot' in plan_only, 'choreo_runtime.safety' in plan_only, "
        "missing, 'RobotRuntime' in dir(r))"
    )
    done = subprocess.run(
        [sys.executable, "-c", probe],
        capture_output=True,
        text=True,
        check=True,
        cwd=RUNTIME_DIR.parent,
    )
    assert done.stdout.strip() == "[] False False [] True"
    import choreo_runtime

    with pytest.raises(AttributeError, match="no attribute 'no_such_name'"):
        choreo_runtime.no_such_name  # noqa: B018


def test_one_changed_number_is_refused_naming_the_digest(tmp_path):
    sealed = seal_plan(small_content())
    edited = copy.deepcopy(sealed)
    edited["leaders"][0]["samples"][7][1] += 0.001
    with pytest.raises(
        PlanError,
        match=r"^plan digest mismatch: the plan says sha256:[0-9a-f]{64}"
        r", content is sha256:[0-9a-f]{64} — the plan was edited",
    ):
        load_plan(edited)
    path = tmp_path / "edited.json"
    path.write_bytes(canonical_bytes(sealed).replace(b'"v_max":1.0', b'"v_max":1.1', 1))
    with pytest.raises(
        PlanError, match=r"edited\.json: plan digest mismatch: the file says " + sealed["digest"]
    ):
        load_plan(path)


def test_an_unknown_version_is_refused_with_a_clear_message():
    sealed = seal_plan(small_content())
    sealed["version"] = 7
    sealed["digest"] = plan_digest(sealed)
    with pytest.raises(
        PlanError,
        match=r"^plan version 7 is not supported by this "
        r"choreo_runtime \(supports 1, 2\); compile",
    ):
        load_plan(sealed)
    with pytest.raises(
        PlanError, match=r"seal_plan writes version 2 \(or an older one it reads: 1, 2\)"
    ):
        seal_plan(sealed)


def test_a_plan_keeps_no_reference_to_its_input():
    sealed = seal_plan(small_content())
    plan = load_plan(sealed)
    before = plan.slot_pose("R1", 3.0)
    for sample in sealed["leaders"][0]["samples"]:
        sample[1] += 5.0
    sealed["robots"]["R1"]["v_max"] = 9.0
    sealed["events"].clear()
    assert plan.slot_pose("R1", 3.0) == before
    assert plan.robots["R1"].v_max_m_s == 1.0 and len(plan.events) == 2
    with pytest.raises(TypeError):
        plan.robots["R3"] = plan.robots["R1"]  # type: ignore[index]
    with pytest.raises(dataclasses.FrozenInstanceError):
        plan.robots["R1"].v_max_m_s = 2.0  # type: ignore[misc]
    plan.to_dict()["robots"].clear()
    assert "R1" in plan.to_dict()["robots"]


# -- refusals -------------------------------------------------------------------------------


def _set(path, value):
    """A mutation of plan content: set the value at a path of keys/indices (None: delete)."""

    def mutate(content):
        target = content
        for key in path[:-1]:
            target = target[key]
        if value is None:
            del target[path[-1]]
        else:
            target[path[-1]] = value

    return mutate


def _samples(edit):
    def mutate(content):
        edit(content["leaders"][0]["samples"])

    return mutate


def _add(key, item):
    def mutate(content):
        content[key].append(item)

    return mutate


MALFORMED = [
    (_set(["robots"], None), r"^plan: missing key 'robots'"),
    (_set(["colour"], "red"), r"^plan: unknown key 'colour' \(expected assignments, "),
    (
        _set(["robots", "R1", "v_max"], "fast"),
        r"^robots\.R1\.v_max: expected a number, got a "
        r"string",
    ),
    (_set(["robots", "R1", "width"], 0), r"^robots\.R1\.width: must be positive"),
    (_set(["robots", "R1", "start"], [0.0, 0.0]), r"^robots\.R1\.start: expected 3 numbers"),
    (
        _set(["robots", "R1", "start"], [-0.5, 0.4, 0.0]),
        r"^robots\.R1\.start: \[-0\.5, 0\.4, 0\] is not where the plan puts R1 at t = 0",
    ),
    (_set(["robots", "R 1"], dict(SIM2D)), r"^robots\.R 1: role name 'R 1' must be"),
    (_set(["duration"], True), r"^duration: expected a number, got a boolean"),
    # a typo, not a show: the runtime would prepare stop lanes for 1e300 s (was a ValueError)
    (_set(["duration"], 1e300), r"^duration: must be at most 86400\.0, got 1e\+300"),
    (
        _set(["leaders", 0, "samples", 3, 1], float("nan")),
        r"^leaders\[0\]\.samples\[3\]\[1\]: nan is not allowed in a plan",
    ),
    (
        _set(["leaders", 0, "samples", 2], [0.2, 0, 0, 0, 0, 0]),
        r"^leaders\[0\]\.samples\[2\]: a sample is \[t, x, y, theta, v, omega, s, kappa\]",
    ),
    (_set(["leaders", 0, "samples", 2, 7], None), r"^leaders\[0\]\.samples\[2\]: a sample is"),
    (
        _set(["leaders", 0, "samples", 5, 0], 0.35),
        r"^leaders\[0\]\.samples\[5\]\[0\]: sample times must increase strictly",
    ),
    (_set(["leaders", 0, "id"], ""), r"^leaders\[0\]\.id: must not be empty"),
    (_set(["leaders", 0, "samples"], []), r"^leaders\[0\]\.samples: expected at least 1 item"),
    (
        _samples(lambda rows: [r.__setitem__(1, r[1] + 1.0) for r in rows]),
        r"^leaders\[0\]\.samples\[0\]: the first leader starts at the origin",
    ),
    (
        _samples(lambda rows: rows.__delitem__(slice(10, 60, 2))),
        r"^leaders\[0\]\.samples\[10\]\[0\]: samples 0\.2 s apart while the leader moves",
    ),
    (
        _samples(lambda rows: rows[30].__setitem__(4, -0.1)),
        r"^leaders\[0\]\.samples\[30\]\[4\]: a leader never drives backwards",
    ),
    (
        _samples(lambda rows: rows[30].__setitem__(5, 0.3)),
        r"^leaders\[0\]\.samples\[30\]\[5\]: omega must equal v·kappa",
    ),
    (
        _samples(lambda rows: rows[30].__setitem__(6, rows[29][6] - 0.01)),
        r"^leaders\[0\]\.samples\[30\]\[6\]: arc length must not decrease",
    ),
    (
        _samples(lambda rows: rows[30].__setitem__(1, rows[30][1] + 0.2)),
        r"^leaders\[0\]\.samples\[30\]: the leader moves .* but its arc length s grows by only",
    ),
    (
        _samples(lambda rows: rows[30].__setitem__(3, 0.5)),
        r"^leaders\[0\]\.samples\[30\]\[3\]: the heading turns 0\.5 rad .* never turns on the spot",
    ),
    (
        _set(["assignments", "R1", 0, "leader"], "L9"),
        r"^assignments\.R1\[0\]\.leader: unknown leader 'L9' \(known: L0\)",
    ),
    (
        _set(["assignments", "R1", 0, "offset_to"], [0.5]),
        r"^assignments\.R1\[0\]\.offset_to: expected 2 numbers, got 1 item",
    ),
    (
        _set(["assignments", "R1", 0, "t1"], 7.0),
        r"^assignments\.R1\[0\]\.t1: 7\.0 s is after the "
        r"plan's end",
    ),
    (_set(["assignments", "R2"], None), r"^assignments: missing role 'R2'"),
    (
        _set(["assignments", "R3"], [segment(0, 6, (0.5, 0.0))]),
        r"^assignments\.R3: unknown role 'R3' \(known: R1, R2\)",
    ),
    (
        _add("events", {"t": 5.5, "kind": "say", "line": 5, "roles": ["R1"]}),
        r"^events\[2\]: a say event needs its 'text'",
    ),
    (
        _add("events", {"t": 5.5, "kind": "dance", "line": 5, "roles": ["R1"]}),
        r"^events\[2\]\.kind: unknown event kind 'dance'",
    ),
    (
        _add("events", {"t": 5.5, "kind": "wait", "line": 5, "roles": ["R7"]}),
        r"^events\[2\]\.roles\[0\]: unknown role 'R7'",
    ),
    (
        _add("events", {"t": 1.0, "kind": "wait", "line": 5, "roles": ["R1"]}),
        r"^events\[2\]\.t: events must be in time order",
    ),
    (
        _add("events", {"t": 5.5, "kind": "wait", "line": 0, "roles": ["R1"]}),
        r"^events\[2\]\.line: must be at least 1",
    ),
    (
        _add("events", {"t": 5.5, "kind": "wait", "line": 5.0, "roles": ["R1"]}),
        r"^events\[2\]\.line: expected an integer, got 5\.0",
    ),
    (
        _add("events", {"t": 5.5, "kind": "wait", "line": 5, "roles": ["R1", "R1"]}),
        r"^events\[2\]\.roles\[1\]: role 'R1' is listed twice",
    ),
    (
        _set(["spins"], {"R1": [{"t0": 5.5, "t1": 5.5, "angle": 1.0}]}),
        r"^spins\.R1\[0\]\.t1: must be after t0",
    ),
]


@pytest.mark.parametrize(("mutate", "message"), MALFORMED)
def test_malformed_plans_are_refused_naming_the_json_path(mutate, message):
    content = small_content()
    mutate(content)
    with pytest.raises(PlanError, match=message):
        seal_plan(content)


def test_overlapping_segments_are_refused():
    content = small_content()
    content["assignments"]["R1"] = [segment(0, 4, (0.5, 0.5)), segment(3, 6, (0.5, 0.5))]
    with pytest.raises(
        PlanError,
        match=r"^assignments\.R1\[1\]\.t0: segments must be in time "
        r"order without overlap",
    ):
        seal_plan(content)


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (b'{"format": "choreo-plan", "duration": NaN}', r"NaN is not allowed in a plan"),
        (b'{"format": "choreo-plan", "version": 1,}', r"invalid JSON at line 1, column 40"),
        (b'{"format": "choreo-plan", "format": "x"}', r"duplicate key 'format'"),
        (b'{"format": "mission"}', r"not a choreo plan: format is 'mission'"),
        (b"[1, 2]", r"a plan must be a JSON object, got an array"),
        (b'{"format": "choreo-plan", "version": "1"}', r"^version: expected an integer"),
        (b'{"format": "choreo-plan", "version": 1}', r"no 'digest': it was not sealed"),
        (b'{"format": "choreo-plan", "version": 1, "digest": "md5:00"}', r"^digest: expected "),
        (b"\xff\xfe", r"a plan file is UTF-8 text"),
    ],
)
def test_broken_files_are_refused_with_a_clear_message(data, message):
    with pytest.raises(PlanError, match=message):
        load_plan(data)


def test_wrong_sources_are_refused_with_a_hint(tmp_path):
    # the path once (it was "missing.json: cannot read plan file missing.json: ...")
    with pytest.raises(PlanError, match=r"^\S*missing\.json: cannot read the plan file: No such"):
        load_plan(tmp_path / "missing.json")
    with pytest.raises(PlanError, match=r"looks like JSON text — pass it as bytes"):
        load_plan('{"format": "choreo-plan"}')
    with pytest.raises(PlanError, match=r"takes a file path, JSON bytes or a dict, got int"):
        load_plan(3)  # type: ignore[arg-type]


def test_unknown_names_and_bad_times_are_refused_listing_what_exists():
    plan = load_plan(seal_plan(small_content()))
    with pytest.raises(PlanError, match=r"^unknown role 'R9' \(known: R1, R2\)$"):
        plan.slot_pose("R9", 1.0)
    with pytest.raises(PlanError, match=r"^unknown role 'R9'"):
        plan.slot_poses("R9", np.zeros(3))
    with pytest.raises(PlanError, match=r"^unknown leader 'L1' \(known: L0\)$"):
        plan.leader_pose("L1", 1.0)
    with pytest.raises(PlanError, match=r"plan time must be finite, got nan"):
        plan.slot_pose("R1", float("nan"))
    with pytest.raises(PlanError, match=r"plan time must be a number of seconds, got '1'"):
        plan.slot_pose("R1", "1")  # type: ignore[arg-type]
    with pytest.raises(PlanError, match=r"1-D array"):
        plan.slot_poses("R1", np.zeros((2, 2)))
    with pytest.raises(PlanError, match=r"finite"):
        plan.slot_twists("R1", np.array([0.0, np.inf]))


def test_events_between_is_half_open_and_filters_by_role():
    plan = load_plan(seal_plan(small_content()))
    assert [e.kind for e in plan.events_between(-1.0, 0.0)] == ["move"]
    assert [e.kind for e in plan.events_between(0.0, 5.0)] == ["say"]
    assert plan.events_between(0.0, 5.0, role="R1") == ()
    assert [e.text for e in plan.events_between(4.9, 6.0, role="R2")] == ["Dobrý den, světe"]


def test_roles_are_in_natural_order_and_robots_carry_their_specs():
    content = single_leader_content(
        straight(),
        constant_speed(0.5),
        4.0,
        {"R10": (0.5, -1.0), "R2": (0.5, 1.0), "R1": (0.5, 0.0)},
    )
    plan = build(content)
    assert plan.roles == ("R1", "R2", "R10")
    spec = plan.robots["R10"]
    assert (spec.model, spec.length_m, spec.width_m, spec.w_max_rad_s) == (
        "sim2d",
        1.2,
        0.6,
        pytest.approx(math.pi),
    )
    assert spec.start_pose == pytest.approx((-0.5, -1.0, 0.0))


# -- the contract around the code -----------------------------------------------------------


def test_the_schema_describes_the_same_keys_as_the_validator():
    schema = json.loads((RUNTIME_DIR / "plan.schema.json").read_text(encoding="utf-8"))
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    defs = schema["$defs"]

    def keys(node):
        return set(node["properties"]), set(node.get("required", ()))

    assert keys(schema) == (
        set(plan_validate.TOP_REQUIRED + plan_validate.TOP_OPTIONAL),
        set(plan_validate.TOP_REQUIRED),
    )
    assert keys(defs["robot"]) == (set(plan_validate.ROBOT_KEYS), set(plan_validate.ROBOT_KEYS))
    assert keys(defs["leader"]) == (
        set(plan_validate.LEADER_KEYS + plan_validate.LEADER_OPTIONAL),
        set(plan_validate.LEADER_KEYS),
    )
    assert keys(defs["segment"]) == (
        set(plan_validate.SEGMENT_KEYS),
        set(plan_validate.SEGMENT_KEYS),
    )
    assert keys(defs["turn"]) == (set(plan_validate.TURN_KEYS), set(plan_validate.TURN_KEYS))
    assert keys(defs["event"]) == (
        set(plan_validate.EVENT_REQUIRED + plan_validate.EVENT_OPTIONAL),
        set(plan_validate.EVENT_REQUIRED),
    )
    assert set(defs["event"]["properties"]["kind"]["enum"]) == set(plan_validate.EVENT_KINDS)
    assert defs["sample"]["minItems"] == defs["sample"]["maxItems"] == 8
    assert schema["properties"]["version"]["enum"] == list(SUPPORTED_VERSIONS)
    for name in ("robot", "leader", "segment", "turn", "event"):
        assert defs[name]["additionalProperties"] is False


@pytest.mark.parametrize("path", sorted(RUNTIME_DIR.glob("plan*.py")), ids=lambda p: p.name)
def test_plan_modules_parse_as_python_3_8(path):
    ast.parse(path.read_text(encoding="utf-8"), str(path), feature_version=(3, 8))
