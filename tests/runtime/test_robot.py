"""RobotRuntime driven with synthetic poses, clouds and messages, the way both adapters do."""

from __future__ import annotations

import copy
import dataclasses
import math

import numpy as np
import pytest
from choreo_runtime.control import VelocityCommand
from choreo_runtime.geometry import RuntimeInputError, compose, relative
from choreo_runtime.robot import Mode, OperatorCommand, RobotRuntime, RobotState, RuntimeConfig
from choreo_runtime.safety import STOP_SENTENCE, SafetyConfig

from tests.runtime.fakes import (
    HUSKY,
    Box,
    World,
    corner_plan,
    make_plan,
    slot_error,
    straight_plan,
)
from tests.runtime.plan_fixtures import arc, trapezoid_speed

EMPTY = np.empty((0, 3), dtype=np.float32)


def start_alone(runtime: RobotRuntime, pose=None, t0: float = 0.0, limit_s: float = 10.0) -> float:
    """Feed a one-robot runtime poses and empty clouds at 10 Hz until it starts; the time."""
    pose = pose if pose is not None else tuple(runtime.spec.start_pose)
    t = t0
    while not runtime.started:
        assert t < t0 + limit_s, runtime.sync.status
        runtime.on_pose(t, *pose)
        runtime.on_cloud(t, t - 0.3, EMPTY)
        runtime.step(t)
        t = round(t + 0.1, 9)
    return t


def drive(runtime: RobotRuntime, t: float, t_end: float, pose) -> list:
    """Keep the robot standing at `pose` with LIDAR data; the outputs of each step."""
    outs = []
    while t < t_end - 1e-9:
        runtime.on_pose(t, *pose)
        runtime.on_cloud(t, t - 0.3, EMPTY)
        outs.append(runtime.step(t))
        t = round(t + 0.1, 9)
    return outs


# --- plan clock, anchoring ------------------------------------------------------------------


def test_two_robots_start_together_and_plan_time_counts_from_the_agreed_instant():
    plan = straight_plan(offsets={"R1": (0.5, 0.6), "R2": (0.5, -0.6)})
    world = World()
    somewhere = (2.0, 1.0, math.radians(30.0))  # the robots stand in formation, anywhere
    for role in plan.roles:
        world.add(RobotRuntime(plan, role), compose(somewhere, plan.robots[role].start_pose))
    world.run_until_started()
    r1, r2 = (world.robots[r].runtime for r in ("R1", "R2"))
    assert r1.sync.start_s == r2.sync.start_s
    start = r1.sync.start_s
    assert r1.plan_time(start + 2.5) == pytest.approx(2.5)
    # Each anchored the plan at its own pose when the start was agreed: the same frame here.
    for rt in (r1, r2):
        assert rt.anchor == pytest.approx(somewhere)
    # Broadcast poses are in each robot's world frame, and in the plan frame as plan_pose.
    state = world.robots["R2"].outputs[-1].state
    assert state.pose == pytest.approx(compose(somewhere, plan.robots["R2"].start_pose))
    assert state.plan_pose == pytest.approx(plan.robots["R2"].start_pose)
    world.run_until(start + plan.duration)
    for role in plan.roles:
        robot = world.robots[role]
        err, heading = slot_error(robot.runtime, world.t, robot.body.pose)
        assert err < 0.01 and heading < math.radians(1.0)
        # And it drove: the slot moved the 8 m of the plan.
        assert math.dist(robot.poses[0][1][:2], robot.body.pose[:2]) > 7.9


def test_the_tracking_controller_recovers_from_a_bad_start_through_the_runtime():
    plan = corner_plan({"R1": (0.5, 0.0)})
    world = World()
    start = plan.robots["R1"].start_pose
    # Without a plan_origin the robot anchors where it stands, so displace it after the start.
    runtime = RobotRuntime(plan, "R1")
    robot = world.add(runtime, start)
    world.run_until_started()
    body = robot.body
    body.x, body.y, body.theta = compose(
        (body.x, body.y, body.theta), (-0.3, -0.4, math.radians(20))
    )
    errors = []
    while world.t < runtime.sync.start_s + plan.duration:
        world.tick()
        errors.append(slot_error(runtime, world.t, body.pose))
    assert errors[0][0] == pytest.approx(0.5, abs=0.02)
    assert errors[-1][0] < 0.01 and errors[-1][1] < math.radians(0.5)


def lagging_corner_run(told_lag_s: float) -> list:
    """R1 through the corner plan on a drive with a 0.3 s actuator lag; its slot errors."""
    plan = corner_plan({"R1": (0.5, 0.0)})
    world = World(actuator_lag_s=0.3)
    runtime = RobotRuntime(plan, "R1", config=RuntimeConfig(actuator_lag_s=told_lag_s))
    robot = world.add(runtime, plan.robots["R1"].start_pose)
    world.run_until_started()
    errors = []
    while world.t < runtime.sync.start_s + plan.duration:
        world.tick()
        errors.append(slot_error(runtime, world.t, robot.body.pose)[0])
    return errors


def test_a_runtime_told_its_actuator_lag_keeps_to_its_slot_through_a_corner():
    unaware = lagging_corner_run(0.0)
    aware = lagging_corner_run(0.3)
    assert max(unaware) > 0.12  # the lag alone costs this much (measured 0.16 m)
    assert max(aware) < 0.05  # predicting the pose over the lag: measured 0.035 m
    assert aware[-1] < 0.01


def test_with_a_plan_origin_a_robot_off_its_start_slot_refuses_and_says_how_far():
    plan = straight_plan()
    origin = (10.0, 5.0, math.pi / 2)
    slot = compose(origin, plan.robots["R1"].start_pose)
    runtime = RobotRuntime(plan, "R1", plan_origin=origin)
    off = compose(slot, (0.0, 0.4, 0.0))
    outs = drive(runtime, 0.0, 2.0, off)
    assert runtime.mode == Mode.REFUSED
    assert "R1 is 0.40 m and 0° from its start slot" in runtime.reason
    assert not runtime.started
    assert all(o.command == VelocityCommand() for o in outs)
    assert any(o.events and o.events[0].kind == "error" for o in outs)
    assert outs[-1].sync_message is not None and "0.40 m" in outs[-1].sync_message.refusal


def test_with_a_plan_origin_a_robot_near_its_slot_starts_in_the_shared_frame():
    plan = straight_plan()
    origin = (10.0, 5.0, math.pi / 2)
    slot = compose(origin, plan.robots["R1"].start_pose)
    runtime = RobotRuntime(plan, "R1", plan_origin=origin)
    near = compose(slot, (0.1, -0.15, math.radians(8.0)))
    start_alone(runtime, near)
    assert runtime.anchor == origin
    assert runtime.slot_world(0.0) == pytest.approx(slot)


def test_a_robot_does_not_propose_a_start_without_a_pose_and_a_lidar_cloud():
    runtime = RobotRuntime(straight_plan(), "R1")
    for k in range(30):
        runtime.step(0.1 * k)
    assert runtime.sync.proposal_s is None and "no pose yet" in runtime.sync.status
    runtime.on_pose(3.0, 0.0, 0.0, 0.0)
    runtime.step(3.0)
    assert runtime.sync.proposal_s is None and "no LIDAR cloud yet" in runtime.sync.status


# --- safety through the runtime -------------------------------------------------------------


def test_a_cloud_stamped_0_3_s_ago_is_shifted_by_the_0_21_m_driven_since():
    runtime = RobotRuntime(straight_plan(), "R1")
    for k in range(21):  # driving at 0.7 m/s along +x, poses at 20 Hz
        t = 0.05 * k
        runtime.on_pose(t, 0.7 * t, 0.0, 0.0)
    point = np.array([[2.0, 0.1, 0.5]], dtype=np.float32)  # 2 m ahead when the scan was taken
    report = runtime.on_cloud(1.0, 0.7, point)
    np.testing.assert_allclose(report.points_xy, [[2.0 - 0.21, 0.1]], atol=1e-5)


def box_run(config=None, until_s=18.0):
    """R1 at 0.7 m/s towards a box 5 m ahead; LIDAR 0.3 s late, actuators with 0.3 s lag."""
    plan = straight_plan(distance_m=10.0)
    world = World(lidar_latency_s=0.3, actuator_lag_s=0.3)
    runtime = RobotRuntime(plan, "R1", config=config)
    robot = world.add(runtime, plan.robots["R1"].start_pose)
    box = Box((5.0, 0.0, 0.0), 0.5, 0.5)
    world.boxes.append(box)
    world.run_until_started()
    world.run_until(runtime.sync.start_s + until_s)
    gaps = [box.pose[0] - 0.25 - (p[0] + 0.6) for _, p in robot.poses]
    return world, robot, min(gaps)


def test_a_box_on_the_path_stops_the_robot_04_m_away_despite_lidar_lag_then_it_continues():
    world, robot, gap = box_run()
    assert gap >= 0.40  # the footprint never came nearer than 0.40 m
    runtime = robot.runtime
    removed_at = world.t
    events = [
        (e.t_s, e.kind, e.text)
        for o in robot.outputs
        for e in o.events
        if e.kind in ("say", "beep")
    ]
    assert events[0][1:] == ("say", STOP_SENTENCE)
    beeps = [t for t, kind, _ in events if kind == "beep"]
    assert len(beeps) >= 3
    assert np.diff([events[0][0], *beeps]) == pytest.approx(3.0)
    # Stopped means stopped: while blocked nothing moves.
    for out in robot.outputs:
        if out.record.blocked:
            assert out.command == VelocityCommand(0.0, 0.0)
    world.boxes.clear()
    world.run_until(removed_at + 15.0)
    assert robot.body.x > 8.0  # it went on past where the box was
    assert any(e.kind == "clear" for o in robot.outputs for e in o.events)
    del runtime


ARC_R = 2.0  # the arc plan turns left about (0, 2)


def arc_wall_run(box: Box, straight_lanes: bool = False, monkeypatch=None, radius_m=ARC_R):
    """R1 (sim2d) on a 3 m left arc at 0.7 m/s (starting 0.5 m along it), with `box`."""
    plan = make_plan(
        arc(radius_m, 8.0), trapezoid_speed(3.0, 0.7, 1.0, 1.0), 9.0, {"R1": (0.5, 0.0)}
    )
    if straight_lanes:
        monkeypatch.setattr(RobotRuntime, "_path_curvature", lambda self, plan_time: 0.0)
    world = World(lidar_latency_s=0.3)
    runtime = RobotRuntime(plan, "R1")
    robot = world.add(runtime, plan.robots["R1"].start_pose)
    world.boxes.append(box)
    world.run_until_started()
    world.run_until(runtime.sync.start_s + 9.0)
    return plan, robot


# A straight wall on the outside of the curve, tangent to the circle of radius 2.6 m about the
# turning centre at 0.9 rad: 0.07 m outside the curved lane (2 + 0.45 + 0.077 swept by the
# outer corners); the straight lane's right edge reaches it 0.5 m beyond the bumper.
WALL_AT = 0.9
WALL = Box((2.65 * math.sin(WALL_AT), ARC_R - 2.65 * math.cos(WALL_AT), WALL_AT), 3.0, 0.1)


def test_a_robot_on_a_planned_curve_passes_a_wall_its_straight_lane_would_stop_it_for():
    plan, robot = arc_wall_run(WALL)
    assert not any(o.record.blocked for o in robot.outputs)
    assert not any(e.kind == "say" for o in robot.outputs for e in o.events)
    end = plan.slot_pose("R1", plan.duration)
    assert math.dist(robot.body.pose[:2], end[:2]) < 0.05


def test_with_straight_lanes_the_same_robot_stops_for_that_wall(monkeypatch):
    _, robot = arc_wall_run(WALL, straight_lanes=True, monkeypatch=monkeypatch)
    assert any(o.record.blocked for o in robot.outputs)


def test_a_box_on_the_planned_curve_stops_the_robot_before_its_straight_lane_sees_it(
    monkeypatch,
):
    # A turn of radius 1.2 m, the box on it 1.9 m ahead of the start slot: the robot stops
    # (0.93 m at 0.7 m/s) with the box still 1 m to its left, beside its straight lane.
    r, phi = 1.2, 2.0
    box = Box((r * math.sin(phi), r * (1 - math.cos(phi)), phi), 0.3, 0.3)
    _, robot = arc_wall_run(box, radius_m=r)
    blocked = [o.record for o in robot.outputs if o.record.blocked]
    assert blocked and blocked[0].safety.stop_front
    assert any(e.kind == "say" and e.text == STOP_SENTENCE for o in robot.outputs for e in o.events)
    # With straight lanes it stops only once it turned towards the box, nearer to it.
    _, late = arc_wall_run(box, True, monkeypatch, radius_m=r)
    first = next(o.record for o in late.outputs if o.record.blocked)
    assert first.t_s > blocked[0].t_s + 0.4  # 7.4 s and 8.0 s

    def gap(pose):
        return math.dist(pose[:2], box.pose[:2])

    assert gap(blocked[0].pose) > gap(first.pose) + 0.2  # 1.56 m and 1.22 m


def test_without_the_speed_dependent_stop_distance_the_same_robot_gets_too_close():
    # The thesis's fixed 0.55 m: the cloud is shifted, but braking through the actuator lag
    # eats into the margin, so the 0.40 m the first test checks is not a given.
    fixed = RuntimeConfig(safety=SafetyConfig(reaction_time_s=0.0, brake_decel_m_s2=1e9))
    _, _, gap = box_run(fixed, until_s=10.0)
    assert gap < 0.40


def test_lidar_silence_of_0_31_s_stops_the_robot_with_an_error_at_the_next_step():
    plan = straight_plan()
    runtime = RobotRuntime(plan, "R1")
    t = start_alone(runtime)
    while runtime.plan_time(t) < 3.0:  # let it drive: keep poses on its slot
        slot = runtime.slot_world(runtime.plan_time(t))
        runtime.on_pose(t, *slot)
        runtime.on_cloud(t, t - 0.3, EMPTY)
        out = runtime.step(t)
        t = round(t + 0.1, 9)
    assert out.command.v_m_s > 0.3 and runtime.mode == Mode.RUNNING
    last_cloud = t - 0.1
    slot = runtime.slot_world(runtime.plan_time(t))
    runtime.on_pose(t, *slot)
    ok = runtime.step(last_cloud + 0.2)
    assert ok.command.v_m_s > 0.3
    runtime.on_pose(last_cloud + 0.31, *slot)
    out = runtime.step(last_cloud + 0.31)
    assert out.command == VelocityCommand(0.0, 0.0)
    assert runtime.mode == Mode.ERROR and "no LIDAR cloud for 0.31 s" in runtime.reason
    assert [e.kind for e in out.events] == ["error"]
    assert out.state is not None and out.state.mode == Mode.ERROR and not out.state.on_plan
    # It stays in error with LIDAR back, until an operator resets it; then it waits paused.
    after = drive(runtime, last_cloud + 0.4, last_cloud + 1.5, slot)
    assert runtime.mode == Mode.ERROR and all(o.command == VelocityCommand() for o in after)
    runtime.on_operator(last_cloud + 1.5, "reset")
    assert runtime.mode == Mode.PAUSED
    runtime.on_operator(last_cloud + 1.6, "resume")
    assert runtime.mode == Mode.RUNNING


def test_a_point_half_a_metre_ahead_stops_the_robot_but_lets_it_reverse():
    plan = straight_plan()
    runtime = RobotRuntime(plan, "R1")
    t = start_alone(runtime)
    while runtime.plan_time(t) < 3.0:  # cruising on its slot
        runtime.on_pose(t, *runtime.slot_world(runtime.plan_time(t)))
        runtime.on_cloud(t, t - 0.3, EMPTY)
        out = runtime.step(t)
        t = round(t + 0.1, 9)
    assert out.command.v_m_s > 0.5
    # A point 0.50 m ahead of the front bumper (sim2d: 0.6 m from the centre).
    point = np.array([[0.6 + 0.50, 0.0, 0.8]], dtype=np.float32)
    pose = runtime.slot_world(runtime.plan_time(t))
    runtime.on_pose(t, *pose)
    report = runtime.on_cloud(t, t, point)
    assert report.stop_front and not report.stop_rear
    out = runtime.step(t)
    assert out.command.v_m_s == 0.0 and out.record.blocked
    assert out.record.desired.v_m_s > 0.0
    # Now the robot is 1 m ahead of its slot: tracking wants to reverse, and may.
    t = round(t + 0.1, 9)
    ahead = compose(runtime.slot_world(runtime.plan_time(t)), (1.0, 0.0, 0.0))
    runtime.on_pose(t, *ahead)
    assert runtime.on_cloud(t, t, point).stop_front
    out = runtime.step(t)
    assert out.command.v_m_s < 0.0 and not out.record.blocked


def test_three_failed_pose_lookups_in_a_row_are_an_error():
    runtime = RobotRuntime(straight_plan(), "R1")
    t = start_alone(runtime)
    runtime.on_pose_failure(t, "extrapolation into the future")
    runtime.on_pose_failure(t + 0.1, "extrapolation into the future")
    assert runtime.mode == Mode.RUNNING
    runtime.on_pose_failure(t + 0.2, "extrapolation into the future")
    out = runtime.step(t + 0.2)
    assert runtime.mode == Mode.ERROR and "3 times in a row" in runtime.reason
    assert out.command == VelocityCommand() and out.events[0].kind == "error"


def test_a_non_finite_pose_counts_as_a_failed_lookup():
    runtime = RobotRuntime(straight_plan(), "R1")
    for k in range(3):
        runtime.on_pose(0.1 * k, float("nan"), 0.0, 0.0)
    runtime.step(0.3)
    assert runtime.mode == Mode.ERROR and "non-finite pose" in runtime.reason


# --- operator -------------------------------------------------------------------------------


def test_pause_freezes_the_plan_clock_and_resume_continues_it():
    plan = straight_plan()
    runtime = RobotRuntime(plan, "R1")
    t = start_alone(runtime)
    start = runtime.sync.start_s
    pose = tuple(plan.robots["R1"].start_pose)
    drive(runtime, t, start + 3.0, pose)
    runtime.on_operator(start + 3.0, OperatorCommand("pause", at_s=start + 2.9))
    assert runtime.mode == Mode.PAUSED
    outs = drive(runtime, start + 3.0, start + 6.0, pose)
    assert all(o.command == VelocityCommand() for o in outs)
    assert runtime.plan_time(start + 6.0) == pytest.approx(2.9)
    runtime.on_operator(start + 6.0, "resume")
    assert runtime.plan_time(start + 7.0) == pytest.approx(3.9)


def test_stop_before_the_start_refuses_for_everyone():
    plan = straight_plan(offsets={"R1": (0.5, 0.6), "R2": (0.5, -0.6)})
    world = World()
    for role in plan.roles:
        world.add(RobotRuntime(plan, role), plan.robots[role].start_pose)
    world.robots["R2"].runtime.on_operator(0.0, "stop")
    world.run_until(8.0)
    r1 = world.robots["R1"].runtime
    assert not r1.started and r1.mode == Mode.REFUSED
    assert "R2 refuses to start: stopped by the operator" in r1.reason


def test_unknown_operator_commands_are_refused_clearly():
    runtime = RobotRuntime(straight_plan(), "R1")
    with pytest.raises(RuntimeInputError, match="unknown operator command 'halt'"):
        runtime.on_operator(0.0, "halt")


def test_plans_with_different_digests_never_move():
    world = World()
    plan_a = straight_plan(offsets={"R1": (0.5, 0.6), "R2": (0.5, -0.6)})
    plan_b = straight_plan(offsets={"R1": (0.5, 0.6), "R2": (0.5, -0.7)})
    world.add(RobotRuntime(plan_a, "R1"), plan_a.robots["R1"].start_pose)
    world.add(RobotRuntime(plan_b, "R2"), plan_b.robots["R2"].start_pose)
    world.run_until(15.0)
    for robot in world.robots.values():
        assert robot.runtime.mode == Mode.REFUSED
        assert "plan digest mismatch" in robot.runtime.reason
        assert all(o.command == VelocityCommand() for o in robot.outputs)


# --- broadcasts, records, plan events -------------------------------------------------------


def test_state_is_broadcast_at_10_hz_even_when_stepping_at_20_hz():
    plan = straight_plan()
    runtime = RobotRuntime(plan, "R1")
    t = start_alone(runtime)
    states = []
    for k in range(40):  # 2 s at 20 Hz
        tk = t + 0.05 * k
        runtime.on_pose(tk, *plan.robots["R1"].start_pose)
        runtime.on_cloud(tk, tk - 0.3, EMPTY)
        out = runtime.step(tk)
        if out.state is not None:
            states.append(out.state)
    assert len(states) == 20
    s = states[-1]
    assert s.role == "R1" and s.mode == Mode.RUNNING and s.safety == "clear"
    assert s.plan_time_s == pytest.approx(runtime.plan_time(s.t_s))
    assert s.pose == pytest.approx(plan.robots["R1"].start_pose)
    assert s.plan_pose == pytest.approx(plan.robots["R1"].start_pose)


def test_every_step_is_in_the_run_record():
    plan = straight_plan()
    runtime = RobotRuntime(plan, "R1")
    t = start_alone(runtime)
    n_before = len(runtime.run_record)
    outs = drive(runtime, t, t + 1.0, tuple(plan.robots["R1"].start_pose))
    assert len(runtime.run_record) == n_before + len(outs)
    rec = runtime.run_record[-1]
    assert rec is outs[-1].record
    assert rec.mode == Mode.RUNNING and rec.plan_time_s == pytest.approx(runtime.plan_time(rec.t_s))
    assert rec.slot is not None and rec.pose is not None and rec.safety.label == "clear"


def test_the_plans_say_lines_are_spoken_once_at_their_time():
    events = [
        {"t": 2.0, "kind": "say", "line": 7, "roles": ["R1"], "text": "Hello, audience"},
        {"t": 3.0, "kind": "say", "line": 8, "roles": ["R2"], "text": "Not me"},
    ]
    plan = straight_plan(offsets={"R1": (0.5, 0.6), "R2": (0.5, -0.6)}, events=events)
    world = World()
    for role in plan.roles:
        world.add(RobotRuntime(plan, role), plan.robots[role].start_pose)
    world.run_until_started()
    world.run_until(world.robots["R1"].runtime.sync.start_s + 5.0)
    said = [
        (o.record.plan_time_s, e.text, e.line)
        for o in world.robots["R1"].outputs
        for e in o.events
        if e.kind == "say"
    ]
    assert len(said) == 1
    plan_time, text, line = said[0]
    assert text == "Hello, audience" and line == 7
    assert 2.0 <= plan_time < 2.1


# --- teammates ------------------------------------------------------------------------------


def side_by_side_world(r2_offset=(0.0, 0.0, 0.0), r2_from_s: float = 0.0):
    """Two huskies 0.80 m apart (a 0.13 m gap) through a 90° left corner, their bodies moved
    exactly along their slots (R2 displaced by `r2_offset` from plan time `r2_from_s`)."""
    plan = corner_plan({"R1": (0.5, 0.4), "R2": (0.5, -0.4)}, robot=HUSKY)
    world = World()
    runtimes = {role: RobotRuntime(plan, role) for role in plan.roles}
    for role, rt in runtimes.items():
        world.add(rt, plan.robots[role].start_pose)

    def script(role, offset, from_s):
        rt = runtimes[role]

        def pose(t):
            pt = rt.plan_time(t)
            if pt is None or rt.anchor is None:
                return tuple(plan.robots[role].start_pose)
            slot = rt.slot_world(pt)
            return compose(slot, offset) if pt >= from_s else slot

        return pose

    world.scripts["R1"] = script("R1", (0.0, 0.0, 0.0), 0.0)
    world.scripts["R2"] = script("R2", r2_offset, r2_from_s)
    return plan, world


def r1_stops(world) -> list:
    return [o.record.plan_time_s for o in world.robots["R1"].outputs if o.record.blocked]


def test_teammates_at_their_planned_slots_do_not_stop_each_other_in_a_corner():
    plan, world = side_by_side_world()
    world.run_until_started()
    start = world.robots["R1"].runtime.sync.start_s
    world.run_until(start + plan.duration)
    for role, robot in world.robots.items():
        assert not any(o.record.blocked for o in robot.outputs), role
        assert not any(e.kind == "say" for o in robot.outputs for e in o.events), role
        moving = [
            o
            for o in robot.outputs
            if o.record.plan_time_s is not None and o.record.plan_time_s > 0.5
        ]
        assert all(o.record.safety.label == "clear" for o in moving), role
        # The teammate was seen, and masked: it was in the lane all along.
        assert robot.runtime.last_report.n_teammate_masked > 0


def test_a_teammate_off_its_slot_but_on_plan_is_masked_where_its_broadcasts_put_it():
    # R2 runs 0.25 m ahead of its slot (within the 0.3 m on-plan tolerance), 0.13 m beside
    # R1: its front sticks out of its planned footprint into R1's lane. It is masked where it
    # is, not where its plan says.
    _, world = side_by_side_world(r2_offset=(0.25, 0.0, 0.0), r2_from_s=0.0)
    world.run_until_started()
    r1 = world.robots["R1"].runtime
    world.run_until(r1.sync.start_s + 8.0)
    states = [o.state for o in world.robots["R2"].outputs if o.state and o.state.plan_time_s]
    assert states and all(s.on_plan for s in states if s.plan_time_s > 0.0)
    assert r1_stops(world) == []
    assert r1.last_report.n_teammate_masked > 0


def three_seconds_in():
    """(world, R1's runtime, its last step's time, its pose then) 3 s after the start."""
    _, world = side_by_side_world()
    world.run_until_started()
    r1 = world.robots["R1"].runtime
    world.run_until(r1.sync.start_s + 3.0)
    t = world.robots["R1"].outputs[-1].t_s
    return world, r1, t, r1.history.at(t)


def test_a_teammates_footprint_grows_with_the_age_of_its_broadcast_pose():
    _, r1, t, here = three_seconds_in()
    (fresh,) = r1._teammate_footprints(t, t, here)
    (older,) = r1._teammate_footprints(t - 0.3, t, here)  # between broadcasts: ≤ 0.05 s off
    (stale,) = r1._teammate_footprints(t + 0.3, t + 0.3, here)  # 0.3 s after the newest
    assert fresh.grow_m < 0.05 and older.grow_m < 0.05
    # R2 drives at about 0.7 m/s: 0.3 s later it may be 0.2 m or more from where it was.
    assert 0.2 < stale.grow_m < 0.5
    # Older than the teammate timeout (0.5 s): not placed at all, an obstacle.
    assert r1._teammate_footprints(t + 0.6, t + 0.6, here) == []


def test_a_teammate_is_placed_by_the_stamp_and_off_plan_when_silent_at_the_arrival():
    _, r1, t, here = three_seconds_in()
    (fresh,) = r1._teammate_footprints(t, t, here)
    assert fresh.on_plan  # R2 drives on its slot and says so
    # A cloud stamped 0.3 s after R2's newest broadcast, arriving 0.6 s after it (lost and
    # late broadcasts): R2 is placed — the scan shows it there — but no longer ignored as on
    # plan: it may have left its slot since it last said so.
    (late,) = r1._teammate_footprints(t + 0.3, t + 0.6, here)
    assert not late.on_plan and 0.2 < late.grow_m < 0.5
    (timely,) = r1._teammate_footprints(t + 0.1, t + 0.4, here)
    assert timely.on_plan
    # Its nearest broadcast 0.3 s from the stamp, though it spoke since: off plan too — an
    # ignored footprint grown that much would hide what stands next to it (below).
    (distant,) = r1._teammate_footprints(t + 0.3, t + 0.45, here)
    assert not distant.on_plan


def _ring(cx: float, cy: float, r: float = 0.15, n: int = 24) -> np.ndarray:
    """A person (a ring of LIDAR points, 1 m up) centred at (cx, cy) in base_link."""
    a = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    return np.stack([cx + r * np.cos(a), cy + r * np.sin(a), np.full(n, 1.0)], axis=1)


def test_a_person_standing_in_the_lane_is_not_hidden_by_an_on_plan_teammates_grown_footprint():
    """R2 (on plan, 0.8 m to R1's right) placed from a broadcast 0.4 s before a fresh
    cloud's stamp: its footprint grows by 0.63 m. Ignored as on plan, it hid a person
    standing in R1's lane 0.3 m ahead of its bumper (every point masked: no stop)."""
    _, r1, _, here = three_seconds_in()
    t_last = r1._teammates["R2"].t_s
    stamp, arrival = t_last + 0.4, t_last + 0.5
    person = _ring(0.9, 0.0)
    alone = copy.deepcopy(r1.safety)
    alone._seen = []
    assert alone.process_cloud(arrival, stamp, person, here, here, []).stop_front
    monitor = copy.deepcopy(r1.safety)
    monitor._seen = []
    (r2,) = mates = r1._teammate_footprints(stamp, arrival, here)
    assert not r2.on_plan
    report = monitor.process_cloud(arrival, stamp, person, here, here, mates)
    assert report.stop_front and report.n_teammate_masked == 0


def test_a_person_walking_in_beside_a_silent_teammate_stops_the_robot_on_every_scan():
    """R2 1.3 m to R1's right falls silent at T (lost broadcasts, or dead); a person walks at
    1.2 m/s from beyond R2's side into R1's lane, 0.5 m ahead of its bumper. Each scan from
    T + 0.3 s on — while R2 is placed off plan from a broadcast near the stamp, silent at
    the arrival — stops R1, as when R2 was not placed at all: R2's footprint grows only by
    its own speed then, not by what it could have sped up to, so it does not take the person
    for R2 and keep the walking test from her."""
    _, r1, _, here = three_seconds_in()
    assert here is not None
    here = (here[0], here[1] + 0.5, here[2])  # R2 1.3 m to the right: a 0.5 m gap
    t_last = r1._teammates["R2"].t_s  # R2's newest broadcast
    monitor = copy.deepcopy(r1.safety)
    monitor._seen = []
    ring = np.linspace(0.0, 2.0 * math.pi, 24, endpoint=False)
    for k in range(9):
        stamp = t_last + 0.1 * k
        arrival = stamp + 0.3
        y = -1.5 + 1.2 * 0.1 * k  # the person's centre, walking left at 1.2 m/s
        person = np.stack(
            [1.0 + 0.15 * np.cos(ring), y + 0.15 * np.sin(ring), np.full(24, 1.0)], axis=1
        )
        mates = r1._teammate_footprints(stamp, arrival, here)
        report = monitor.process_cloud(arrival, stamp, person, here, here, mates)
        if k >= 3:
            assert report.stop_front, (k, y, mates)
        if 3 <= k <= 5:
            (r2,) = mates  # placed from the broadcast near the stamp, but off plan
            assert not r2.on_plan


def test_a_far_teammate_is_left_out_until_it_could_have_come_near():
    world, r1, t, here = three_seconds_in()
    assert here is not None and len(r1._teammate_footprints(t, t, here)) == 1
    # Seen from 20 m away R2 is far beyond the crop square: left out, and not looked at
    # again for less than both robots need to close the gap at their top speeds.
    far = (here[0] + 20.0, here[1], here[2])
    assert r1._teammate_footprints(t, t, far) == []
    since, until, _ = r1._mate_asleep["R2"]
    v_max = r1.spec.v_max_m_s + world.robots["R2"].runtime.spec.v_max_m_s
    assert since == t and 1.0 < until - t < (20.0 - 2.0 * math.sqrt(2.0)) / v_max
    assert r1._teammate_footprints(t + 0.05, t + 0.05, here) == []  # asleep: not placed
    assert len(r1._teammate_footprints(t - 0.05, t, here)) == 1  # before the nap: placed
    world.run_until(until + 0.5)  # awake again: placed, and masked
    t = world.robots["R1"].outputs[-1].t_s
    assert len(r1._teammate_footprints(t, t, r1.history.at(t))) == 1
    assert r1.last_report is not None and r1.last_report.n_teammate_masked > 0


def test_the_same_teammate_without_its_state_broadcast_is_an_obstacle():
    _, world = side_by_side_world()
    r1 = world.robots["R1"].runtime
    r1.on_teammate_state = lambda msg: None  # R1 never hears whether R2 is on plan
    world.run_until_started()
    world.run_until(r1.sync.start_s + 5.0)
    assert r1_stops(world)


def test_a_teammate_reporting_off_plan_is_an_obstacle_even_where_its_plan_says_it_is():
    # R2 drives exactly on its slot, but R1 hears it say it is off plan (as it would after,
    # say, a fault): its body is then an obstacle like any other.
    _, world = side_by_side_world()
    r1 = world.robots["R1"].runtime
    original = r1.on_teammate_state

    def off_plan(msg: RobotState) -> None:
        original(
            RobotState(msg.role, msg.t_s, msg.pose, msg.plan_time_s, False, msg.safety, msg.mode)
        )

    r1.on_teammate_state = off_plan
    world.run_until_started()
    world.run_until(r1.sync.start_s + 5.0)
    assert r1_stops(world)
    assert r1.last_report.n_teammate_masked == 0


def test_a_teammate_half_a_metre_off_its_slot_stops_the_other():
    # R2 runs 0.5 m ahead of its slot from plan time 4 s (just before the corner): it reports
    # not being on plan, and R1, whose lane it now occupies, stops for it.
    _, world = side_by_side_world(r2_offset=(0.5, 0.0, 0.0), r2_from_s=4.0)
    world.run_until_started()
    r1 = world.robots["R1"].runtime
    world.run_until(r1.sync.start_s + 8.0)
    off = [
        o.state
        for o in world.robots["R2"].outputs
        if o.state and o.state.plan_time_s is not None and o.state.plan_time_s > 4.2
    ]
    assert off and not any(s.on_plan for s in off)
    stops = r1_stops(world)
    assert stops and min(stops) >= 4.0
    said = [e.text for o in world.robots["R1"].outputs for e in o.events if e.kind == "say"]
    assert said == [STOP_SENTENCE]


def test_a_teammate_claiming_to_be_on_plan_is_only_masked_where_its_plan_says():
    # A teammate 0.5 m ahead of its slot that (wrongly) reports being on plan: what lies
    # outside its planned footprint is still an obstacle.
    _, world = side_by_side_world(r2_offset=(0.5, 0.0, 0.0), r2_from_s=4.0)
    r1 = world.robots["R1"].runtime
    original = r1.on_teammate_state

    def lying(msg: RobotState) -> None:
        original(
            RobotState(msg.role, msg.t_s, msg.pose, msg.plan_time_s, True, msg.safety, msg.mode)
        )

    r1.on_teammate_state = lying
    world.run_until_started()
    world.run_until(r1.sync.start_s + 8.0)
    assert r1_stops(world)


def test_strangers_and_own_broadcasts_are_not_teammates():
    runtime = RobotRuntime(straight_plan(), "R1")
    runtime.on_teammate_state(RobotState("R1", 0.0, (0, 0, 0), 0.0, True, "clear", "running"))
    runtime.on_teammate_state(RobotState("X", 0.0, (0, 0, 0), 0.0, True, "clear", "running"))
    assert runtime._teammates == {}
    with pytest.raises(RuntimeInputError, match="RobotState"):
        runtime.on_teammate_state({"role": "R2"})


@pytest.mark.parametrize(
    "field,value",
    [
        ("t_s", math.inf),
        ("t_s", math.nan),
        ("t_s", "soon"),
        ("hold_from_s", -math.inf),
        ("resume_at_s", math.nan),
        ("pose_t_s", math.inf),
    ],
)
def test_a_teammate_state_with_a_bad_time_is_refused_as_input(field, value):
    runtime = RobotRuntime(straight_plan(offsets={"R1": (0.5, 0.6), "R2": (0.5, -0.6)}), "R1")
    good = RobotState("R2", 1.0, (0, 0, 0), 0.0, True, "clear", "running", None, (0, 0, 0))
    runtime.on_teammate_state(good)
    with pytest.raises(RuntimeInputError, match=field):
        runtime.on_teammate_state(dataclasses.replace(good, **{field: value}))
    assert runtime._teammates["R2"] is good  # nothing of the bad state was kept


def test_one_state_broadcast_is_checked_once_for_all_recipients_and_refused_by_each_if_bad():
    plan = straight_plan(offsets={"R1": (0.5, 0.6), "R2": (0.5, -0.6)})
    first, second = RobotRuntime(plan, "R1"), RobotRuntime(plan, "R1")
    good = RobotState("R2", 1, (0, 0, 0), 0.0, True, "clear", "running", None, (0, 0, 0), 0.5)
    first.on_teammate_state(good)
    assert good._checked == (1.0, 0.5)  # remembered by the first recipient, as floats
    assert good == dataclasses.replace(good)  # not a field: no part of the state's value
    second.on_teammate_state(good)
    assert second._teammates["R2"] is good
    assert second._mate_poses["R2"].latest == (0.5, (0, 0, 0))
    bad = dataclasses.replace(good, t_s=2.0, pose_t_s=math.nan)
    for runtime in (first, second):
        with pytest.raises(RuntimeInputError, match="pose_t_s"):
            runtime.on_teammate_state(bad)
        assert runtime._teammates["R2"] is good  # nothing of it kept by either


def test_step_time_must_not_go_backwards():
    runtime = RobotRuntime(straight_plan(), "R1")
    runtime.step(1.0)
    with pytest.raises(RuntimeInputError, match="went backwards"):
        runtime.step(0.9)


def test_an_unknown_role_is_refused():
    with pytest.raises(ValueError, match="role 'R9' is not in the plan"):
        RobotRuntime(straight_plan(), "R9")


def test_relative_is_the_inverse_of_compose():
    a, b = (1.0, -2.0, 0.7), (0.3, 0.4, -2.0)
    assert relative(a, compose(a, b)) == pytest.approx(b)
