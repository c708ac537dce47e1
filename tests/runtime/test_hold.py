"""The formation hold: a robot that stops for an obstacle freezes every robot's plan clock at
one plan instant, and they all run again together once its way is clear."""

from __future__ import annotations

import math

import numpy as np
import pytest
from choreo_runtime.robot import OperatorCommand, RobotRuntime, RobotState

from tests.runtime.fakes import HUSKY, Box, World, straight_plan

ROLES = {"R1": (0.5, 0.0), "R2": (0.5, 1.5), "R3": (0.5, -1.5)}


def abreast_run(message_loss: float = 0.0, seed: int = 0, box_until_s: float = 10.0):
    """Three huskies abreast at 0.7 m/s along +x; a box 5 m ahead of R1 alone, taken away
    `box_until_s` after the start; the robots' states each lost with `message_loss`."""
    plan = straight_plan(distance_m=10.0, offsets=ROLES, robot=HUSKY)
    world = World(message_loss=message_loss, seed=seed)
    runtimes = {role: RobotRuntime(plan, role) for role in plan.roles}
    heard = {role: 0 for role in plan.roles}
    for role, rt in runtimes.items():
        world.add(rt, plan.robots[role].start_pose)
        original = rt.on_teammate_state

        def counting(msg: RobotState, role=role, original=original) -> None:
            heard[role] += 1
            original(msg)

        rt.on_teammate_state = counting  # type: ignore[method-assign]
    box = Box((5.0, 0.0, 0.0), 0.5, 0.5)
    world.boxes.append(box)
    world.run_until_started()
    start = runtimes["R1"].sync.start_s
    world.run_until(start + box_until_s)
    world.boxes.clear()
    world.run_until(start + box_until_s + plan.duration)
    return plan, world, runtimes, heard


def held_spans(rt: RobotRuntime):
    """(plan time, first step time, last step time) of each run of held steps."""
    spans = []
    for rec in rt.run_record:
        if rec.held:
            if spans and spans[-1][2] is not None and not spans[-1][3]:
                spans[-1][2] = rec.t_s
            else:
                spans.append([rec.plan_time_s, rec.t_s, rec.t_s, False])
        elif spans:
            spans[-1][3] = True
    return [tuple(s[:3]) for s in spans]


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_a_hold_freezes_every_robot_at_the_same_plan_instant_despite_20_percent_loss(seed):
    plan, world, runtimes, heard = abreast_run(message_loss=0.2, seed=seed)
    steps = len(runtimes["R1"].run_record)
    assert all(n < 2 * 0.9 * steps for n in heard.values())  # messages were lost
    r1 = runtimes["R1"]
    assert r1._hold is not None and r1._hold[1] is not None  # it held, and it ended
    hold_from = r1._hold[0]
    for role, rt in runtimes.items():
        spans = held_spans(rt)
        assert len(spans) == 1, (role, spans)
        plan_time, first, last = spans[0]
        assert plan_time == pytest.approx(hold_from, abs=1e-9), role
        assert last - first > 3.0, role  # held while the box stood there
    # ... and they ran again at the same instant: the same plan time at the end of the run.
    ends = {role: rt.run_record[-1].plan_time_s for role, rt in runtimes.items()}
    assert max(ends.values()) - min(ends.values()) < 1e-9
    for role, robot in world.robots.items():
        last_slot = runtimes[role].slot_world(plan.duration)
        assert math.dist(robot.body.pose[:2], last_slot[:2]) < 0.05, role


def test_while_the_formation_holds_everyone_stays_on_plan_and_nobody_reverses():
    _, world, runtimes, _ = abreast_run()
    r1 = world.robots["R1"]
    box_gone_s = runtimes["R1"].sync.start_s + 10.0
    gaps = [5.0 - 0.25 - (p[0] + HUSKY["length"] / 2) for t, p in r1.poses if t < box_gone_s]
    assert min(gaps) >= 0.40
    for role, rt in runtimes.items():
        held = [k for k, rec in enumerate(rt.run_record) if rec.held]
        assert held, role
        for k in held:
            rec = rt.run_record[k]
            assert rec.command.v_m_s > -0.05, role  # no backing up to a frozen slot
            # The robot that stopped lags its frozen slot by the announce latency × its
            # speed (0.21 m); the others come to rest beyond theirs by their braking distance
            # (0.7² / 2 = 0.245 m at most): all stay on plan (0.3 m).
            err = math.dist(rec.pose[:2], rec.slot[:2])
            assert err < 0.25, (role, rec.t_s, err)
    xs = [robot.body.pose[0] for robot in world.robots.values()]
    assert max(xs) - min(xs) < 0.05  # abreast at the end


def test_a_robot_hearing_of_a_hold_late_freezes_at_once_and_resumes_at_the_instant():
    plan = straight_plan(distance_m=10.0, offsets=ROLES, robot=HUSKY)
    world = World()
    rts = {role: RobotRuntime(plan, role) for role in plan.roles}
    for role, rt in rts.items():
        world.add(rt, plan.robots[role].start_pose)
    world.run_until_started()
    world.run_until(rts["R1"].sync.start_s + 3.0)
    r2 = rts["R2"]
    pose = world.robots["R2"].body.pose
    now = world.t

    def step(t):  # R2 alone, standing, with its LIDAR alive
        r2.on_pose(t, *pose)
        r2.on_cloud(t, t - 0.3, np.zeros((0, 3)))
        return r2.step(t)

    pt = r2.plan_time(now + 0.05)
    # R1 asks for a hold from plan time 2.0, long passed: R2 freezes at once, ahead of it.
    late = RobotState("R1", now, None, 2.0, True, "stop_front", "running", hold_from_s=2.0)
    r2.on_teammate_state(late)
    assert step(now + 0.05).record.held
    assert r2.plan_time(now + 1.0) == pytest.approx(pt, abs=1e-9)
    resume = RobotState(
        "R1", now + 0.1, None, 2.0, True, "clear", "running", hold_from_s=2.0, resume_at_s=now + 0.2
    )
    r2.on_teammate_state(resume)
    assert step(now + 0.15).record.held
    assert not step(now + 0.25).record.held
    assert r2.plan_time(now + 0.25) == pytest.approx(pt + 0.05, abs=1e-9)  # ran from now + 0.2
    # An older message (reordered) does not bring the hold back.
    r2.on_teammate_state(late)
    assert not step(now + 0.3).record.held


def test_an_operator_pause_during_a_hold_leaves_the_formation_in_step():
    plan = straight_plan(distance_m=10.0, offsets=ROLES, robot=HUSKY)
    world = World()
    rts = {role: RobotRuntime(plan, role) for role in plan.roles}
    for role, rt in rts.items():
        world.add(rt, plan.robots[role].start_pose)
    world.boxes.append(Box((5.0, 0.0, 0.0), 0.5, 0.5))
    world.run_until_started()
    start = rts["R1"].sync.start_s
    world.run_until(start + 9.0)
    assert all(rt.run_record[-1].held for rt in rts.values())
    for rt in rts.values():  # a fleet-wide pause, issued at one instant
        rt.on_operator(world.t, OperatorCommand("pause", world.t))
    world.run_until(start + 11.0)
    world.boxes.clear()  # R1's way clears while paused: its hold ends then
    world.run_until(start + 13.0)
    for rt in rts.values():
        rt.on_operator(world.t, OperatorCommand("resume", world.t))
    world.run_until(start + 13.0 + plan.duration)
    ends = {role: rt.run_record[-1].plan_time_s for role, rt in rts.items()}
    assert max(ends.values()) - min(ends.values()) < 1e-9
    for role, robot in world.robots.items():
        last_slot = rts[role].slot_world(plan.duration)
        assert math.dist(robot.body.pose[:2], last_slot[:2]) < 0.05, role
