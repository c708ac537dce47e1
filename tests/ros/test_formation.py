"""Two robot runtimes and the simulator bridge on a real ROS master, launched with roslaunch.

Each test starts a private rosmaster, launches `two_robots.launch` (the bridge publishing
/clock at 2× real time, and `formation.launch` for R1 and R2), runs `probe.py` to watch and
act, then judges the probe's record, the bridge's true poses and the robots' run logs.
The plan is Listing 7.1 compiled by `choreo compile` (tests/ros/plans.py); the world is the
thesis's room with actuators that lag 0.2 s (thesis-room-sluggish.toml).
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import pytest
from choreo_runtime.geometry import compose, relative
from choreo_runtime.plan import load_plan
from choreo_runtime.safety import STOP_SENTENCE

from tests.ros.conftest import Launch, RosEnv, roslaunch
from tests.ros.plans import listing_7_1

HERE = Path(__file__).resolve().parent
LAUNCH = HERE / "two_robots.launch"
WORLD = HERE / "thesis-room-sluggish.toml"
PLAN_FRAME_IN_WORLD = (2.0, 6.5, 0.0)
"""The world file's `start`: where the bridge puts the plan frame (and each robot's map)."""
SPEED = 2.0
"""Simulated seconds per wall second: fast, with headroom on two shared cores."""
ROBOTS = ("R1", "R2")


def run_scenario(
    ros_master: RosEnv,
    tmp_path: Path,
    scenario: str,
    plan_r1: Path,
    plan_r2: Path | None = None,
    wall_timeout_s: float = 60.0,
    plan_origin: str = "",
    launch_args: dict[str, str] | None = None,
) -> tuple[dict, Launch]:
    """Launch the two robots and the bridge, run the probe's scenario; its record."""
    logs = tmp_path / "runlogs"
    logs.mkdir()
    ros_master.use_sim_time()
    launch = roslaunch(
        ros_master,
        LAUNCH,
        {
            "plan_r1": str(plan_r1),
            "plan_r2": str(plan_r2 or plan_r1),
            "log_dir": str(logs),
            "speed": str(SPEED),
            "world": str(WORLD),
            "plan_origin": plan_origin,
            **(launch_args or {}),
        },
        tmp_path / "roslaunch.log",
    )
    try:
        launch.wait_for_nodes(3)
        out = tmp_path / "probe.json"
        probe = ros_master.start(
            [
                sys.executable,
                str(HERE / "probe.py"),
                scenario,
                "--plan",
                str(plan_r1),
                "--out",
                str(out),
                "--wall-timeout",
                str(wall_timeout_s),
            ],
            tmp_path / "probe.log",
        )
        deadline = time.monotonic() + wall_timeout_s + 15.0
        while probe.poll() is None:
            if launch.proc.poll() is not None:
                pytest.fail(f"roslaunch ended during the run (a node died)\n{launch.tail()}")
            if time.monotonic() > deadline:
                pytest.fail(f"the probe hung\n{launch.tail()}")
            time.sleep(0.2)
        if probe.returncode != 0 or not out.exists():
            probe_log = (tmp_path / "probe.log").read_text(errors="replace")
            pytest.fail(f"the probe failed ({probe.returncode}):\n{probe_log}\n{launch.tail()}")
        record = json.loads(out.read_text())
        if record["timed_out"]:
            pytest.fail(
                f"{scenario}: the run did not finish in {wall_timeout_s} s\n{launch.tail()}"
            )
    finally:
        launch.stop()
    return record, launch


def run_log(tmp_path: Path, role: str):
    from choreo_ros.runlog import read_run_log

    return read_run_log(str(tmp_path / "runlogs" / f"{role}.jsonl"))


@pytest.fixture
def plan_7_1(tmp_path: Path) -> Path:
    return listing_7_1(tmp_path)


def started_at(log) -> float:
    """The control step at which the robot's plan clock started."""
    for step in log.steps:
        for event in step["events"]:
            if event["source"] == "sync" and event["text"].startswith("started"):
                return step["t"]
    raise AssertionError(f"{log.header['role']} never started")


def final_slot_errors(record: dict, plan) -> dict[str, float]:
    """Distance of each robot's true final pose from its final slot, placed where the world
    file puts the plan frame (where the robots stood at the start)."""
    last = record["truth"][-1]["poses"]
    out = {}
    for role in ROBOTS:
        slot = compose(PLAN_FRAME_IN_WORLD, plan.slot_pose(role, plan.duration))
        dx, dy, _ = relative(slot, tuple(last[role]))
        out[role] = math.hypot(dx, dy)
    return out


def test_listing_7_1_runs_to_its_end_in_step_at_10_hz(ros_master, tmp_path, plan_7_1):
    # The runtimes are told the world's 0.2 s drive lag, and a person speed other than the
    # default: both launch arguments reach the runtime's configuration (the log header says
    # what the runtime was configured with).
    tuning = {"actuator_lag": "0.2", "person_speed": "1.0"}
    record, launch = run_scenario(ros_master, tmp_path, "formation", plan_7_1, launch_args=tuning)
    plan = load_plan(str(plan_7_1))
    logs = {role: run_log(tmp_path, role) for role in ROBOTS}
    for log in logs.values():
        assert log.header["actuator_lag_s"] == 0.2 and log.header["person_speed_m_s"] == 1.0

    # Both finish within 0.10 m of their final slots (true poses, from the bridge).
    errors = final_slot_errors(record, plan)
    assert all(e <= 0.10 for e in errors.values()), errors
    # ... and they drove the whole way: about 6.4 m along x, 2.6 m down y.
    first = record["truth"][0]["poses"]
    for role in ROBOTS:
        assert math.dist(first[role][:2], record["truth"][-1]["poses"][role][:2]) > 6.0

    # Start skew: the control steps at which the plan clocks started, at most 50 ms apart.
    starts = {role: started_at(log) for role, log in logs.items()}
    assert abs(starts["R1"] - starts["R2"]) <= 0.050, starts

    # /nav/cmd_vel measured by a subscriber: at least 10 Hz over the run, every robot.
    for role in ROBOTS:
        times = [
            t
            for t, _, _ in record["commands"][role]
            if starts[role] <= t <= starts[role] + plan.duration
        ]
        rate = (len(times) - 1) / (times[-1] - times[0])
        assert rate >= 10.0, (role, rate)
        assert any(abs(v) > 0.3 for _, v, _ in record["commands"][role])

    # The run logs hold the run at 10 Hz: plan time, slot, pose, command, safety, events.
    for role, log in logs.items():
        assert log.header["plan_digest"] == plan.digest and log.header["role"] == role
        running = [s for s in log.steps if s["mode"] == "running"]
        span = running[-1]["t"] - running[0]["t"]
        assert len(running) >= 9.0 * span
        assert all(s["slot"] and s["pose"] and "label" in s["safety"] for s in running)
    # The state broadcast reached the probe from both robots, with plan times.
    for role in ROBOTS:
        assert any(s["role"] == role and s["mode"] == "running" for s in record["states"])
    del launch


def test_an_obstacle_in_front_of_r1_stops_it_until_it_is_removed(ros_master, tmp_path, plan_7_1):
    # Here the robots share the map frame and are told where the plan lies in it.
    origin = " ".join(str(v) for v in PLAN_FRAME_IN_WORLD)
    record, _ = run_scenario(
        ros_master, tmp_path, "obstacle", plan_7_1, wall_timeout_s=75.0, plan_origin=origin
    )
    plan = load_plan(str(plan_7_1))
    actions = {a["what"]: a for a in record["actions"]}
    assert "insert" in actions and "remove" in actions, record["actions"]
    t_in, t_out = actions["insert"]["t"], actions["remove"]["t"]

    flags = record["stop_front"]["R1"]
    assert not any(on for t, on in flags if t < t_in), "stop_front before the obstacle"
    raised = [t for t, on in flags if on and t_in <= t <= t_out]
    assert raised, "R1's stop_front never turned true"
    cleared = [t for t, on in flags if not on and t > t_out]
    assert cleared, "R1's stop_front stayed true after the obstacle was removed"

    # R1 stood still (true velocity) in front of the obstacle, at least 0.40 m from it.
    truth = record["truth"]
    held = [row for row in truth if raised[0] + 1.5 <= row["t"] <= t_out]
    assert held and all(abs(row["velocities"]["R1"][0]) < 0.01 for row in held)
    x, y, th, length, _ = actions["insert"]["box"]
    behind = [
        -relative((x, y, th), tuple(row["poses"]["R1"]))[0] for row in truth if row["t"] <= t_out
    ]
    gap = min(behind) - 0.5 * length - 0.6  # the box's near face to R1's front bumper
    assert gap >= 0.40, gap
    # R2, beside it, was never stopped.
    assert not any(on for _, on in record["stop_front"]["R2"])

    # After the removal R1 drives on and catches up with its slot.
    after = [row for row in truth if row["t"] > t_out]
    assert max(abs(row["velocities"]["R1"][0]) for row in after) > 0.3
    errors = final_slot_errors(record, plan)
    assert errors["R1"] <= 0.10 and errors["R2"] <= 0.10, errors

    events = [(e["kind"], e["text"]) for e in run_log(tmp_path, "R1").events()]
    assert ("say", STOP_SENTENCE) in events
    assert any(kind == "clear" for kind, _ in events)


def test_a_plan_digest_mismatch_moves_nobody(ros_master, tmp_path, plan_7_1):
    plan_r2 = listing_7_1(tmp_path, row_spacing_m=1.4)  # R2 got another version of the show
    record, _ = run_scenario(ros_master, tmp_path, "mismatch", plan_7_1, plan_r2)
    for role in ROBOTS:
        last = [s for s in record["states"] if s["role"] == role][-1]
        assert last["mode"] == "refused", last
        assert "plan digest mismatch" in last["reason"], last["reason"]
        assert all(v == 0.0 and w == 0.0 for _, v, w in record["commands"][role])
        poses = [row["poses"][role] for row in record["truth"]]
        assert max(math.dist(poses[0][:2], p[:2]) for p in poses) < 1e-9
        errors = [e for e in run_log(tmp_path, role).events() if e["kind"] == "error"]
        assert errors and "plan digest mismatch" in errors[0]["text"]


def test_a_fleet_pause_freezes_both_robots_at_one_plan_instant(ros_master, tmp_path, plan_7_1):
    record, _ = run_scenario(ros_master, tmp_path, "pause", plan_7_1)
    actions = {a["what"]: a for a in record["actions"]}
    t_pause, t_resume = actions["pause"]["t"], actions["resume"]["t"]
    frozen = {}
    for role in ROBOTS:
        states = [s for s in record["states"] if s["role"] == role]
        # A robot's states carry its own reading of /clock, which can lag the probe's by a
        # tick: a state stamped just before t_resume may already say "running" (the resume
        # arrived before that node saw the next tick). Hence a margin at both ends.
        paused = [s for s in states if t_pause + 0.5 <= s["t"] <= t_resume - 0.25]
        not_paused = [(s["t"], s["mode"]) for s in paused if s["mode"] != "paused"]
        assert paused and not not_paused, (role, t_pause, t_resume, not_paused)
        frozen[role] = {round(s["plan_time"], 6) for s in paused}
        assert len(frozen[role]) == 1  # the plan clock stood still
        later = [s for s in states if s["t"] > t_resume + 0.5]
        assert later and all(s["mode"] == "running" for s in later)
        assert later[-1]["plan_time"] > next(iter(frozen[role]))
        standing = [row for row in record["truth"] if t_pause + 1.5 <= row["t"] <= t_resume]
        assert standing and all(abs(row["velocities"][role][0]) < 0.01 for row in standing)
    # Both froze at the plan instant the operator's command was stamped with.
    assert frozen["R1"] == frozen["R2"]
