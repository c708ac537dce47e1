"""The simulator's behaviour: the issue's must-shows, on the compiled plans of the thesis's
listings, in the example worlds."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
from choreo_runtime.robot import Mode, RobotRuntime
from choreo_runtime.safety import STOP_SENTENCE

from choreolang.cli import main
from choreolang.sim import ActuatorConfig, SimConfig, Simulation, SimulationError, simulate
from choreolang.sim.metrics import METRIC_KEYS
from choreolang.world import load_world
from tests.sim_plans import EXAMPLES, compiled, plan_of

WORLDS = Path(__file__).resolve().parent.parent / "examples" / "worlds"


@pytest.fixture(scope="module")
def plan_7_1():
    return compiled("thesis-7.1")


@pytest.fixture(scope="module")
def plan_7_2():
    return compiled("thesis-7.2")


@pytest.fixture(scope="module")
def room():
    return load_world("thesis-room")


# --- formation keeping: Listings 7.1 and 7.2 --------------------------------------------------


@pytest.mark.parametrize("listing", ["plan_7_1", "plan_7_2"])
def test_tracking_keeps_the_formation_within_3_cm_and_the_thesis_follower_runs_beside_it(
    listing, request, room
):
    plan = request.getfixturevalue(listing)
    ours = simulate(plan, room, controller="tracking", seed=1).metrics
    thesis = simulate(plan, room, controller="thesis", seed=1).metrics
    assert ours["formation"]["max_pair_error_m"] <= 0.03
    assert ours["collisions"] == [] and ours["stops"] == [] and ours["holds"] == []
    # The baseline on the same plan and world: it keeps the shape far less well.
    assert thesis["run"]["controller"] == "thesis"
    assert thesis["formation"]["max_pair_error_m"] > 3 * ours["formation"]["max_pair_error_m"]


@pytest.mark.parametrize("listing", ["plan_7_1", "plan_7_2"])
def test_with_03_s_actuator_lag_and_noise_tracking_stays_within_6_cm(listing, request, room):
    # The runtimes are told the world's actuator lag and predict their poses over it.
    plan = request.getfixturevalue(listing)
    lagging = SimConfig(actuators=ActuatorConfig(lag_s=0.3, noise=True))
    metrics = simulate(plan, room, seed=1, config=lagging).metrics
    assert metrics["formation"]["max_pair_error_m"] <= 0.06
    assert metrics["collisions"] == []


def test_lag_and_noise_make_the_formation_worse_but_not_broken(plan_7_1, room):
    ideal = simulate(plan_7_1, room, seed=1).metrics["formation"]
    lagging = SimConfig(actuators=ActuatorConfig(lag_s=0.3, noise=True))
    real = simulate(plan_7_1, room, seed=1, config=lagging).metrics
    assert real["formation"]["max_pair_error_m"] > 5 * ideal["max_pair_error_m"]
    assert real["formation"]["max_pair_error_m"] < 0.3
    assert real["collisions"] == []


def test_the_same_seed_gives_the_same_run(plan_7_1, room):
    noisy = SimConfig(actuators=ActuatorConfig(lag_s=0.1, noise=True))
    a = simulate(plan_7_1, room, seed=7, config=noisy).metrics
    b = simulate(plan_7_1, room, seed=7, config=noisy).metrics
    c = simulate(plan_7_1, room, seed=8, config=noisy).metrics
    for m in (a, b, c):
        for key in ("wall_time_s", "speedup"):
            m.pop(key)
    assert a == b
    assert a["formation"] != c["formation"]


def test_a_run_stopped_at_until_s_and_run_on_is_the_uninterrupted_run(plan_7_1, room):
    whole = Simulation(plan_7_1, room, seed=3)
    whole.run()
    parted = Simulation(plan_7_1, room, seed=3)
    parted.run(until_s=12.0)
    assert parted.t_s == 12.0 and parted.done_reason is None
    parted.run()
    assert parted.step_index == whole.step_index and parted.done_reason == whole.done_reason
    assert np.array_equal(np.array(parted.trace.poses), np.array(whole.trace.poses))


# --- safety: a box, a spectator, a LIDAR dropout ----------------------------------------------


def test_a_box_on_r1s_path_stops_it_040_m_away_it_speaks_beeps_and_goes_on_once_removed(
    plan_7_1,
):
    world = load_world(WORLDS / "sim-box-on-path.toml")
    result = simulate(plan_7_1, world, seed=1)
    m = result.metrics
    assert m["collisions"] == []
    assert m["min_clearance_m"]["obstacles"] >= 0.40
    (stop,) = m["stops"]
    assert stop["robot"] == "R1" and stop["reason"] == "obstacle" and stop["ended"]
    said = [a for a in m["announcements"] if a["robot"] == "R1"]
    assert said[0]["kind"] == "say" and said[0]["text"] == STOP_SENTENCE
    beeps = [a["t"] for a in said if a["kind"] == "beep"]
    assert len(beeps) >= 3
    assert np.diff([said[0]["t"], *beeps]) == pytest.approx(3.0)
    cleared = [a["t"] for a in said if a["kind"] == "clear"]
    # The box goes at the world's 22 s (world events keep the show's clock, which runs on
    # while the formation holds).
    assert cleared and 22.0 <= cleared[0] <= 22.5
    # Meanwhile the whole formation held its plan clock, R2 beside R1, at one plan instant.
    holds = m["holds"]
    assert {h["robot"] for h in holds} == {"R1", "R2"} and all(h["ended"] for h in holds)
    assert len({h["plan_time_s"] for h in holds}) == 1
    # ... and R1 drove on to its last slot, where the box had been.
    sim = result.simulation
    last_slot = sim.world.to_world(*plan_7_1.slot_pose("R1", plan_7_1.duration))
    assert math.dist(sim.body.poses[0, :2], last_slot[:2]) < 0.05
    assert result.ok


def test_a_spectator_crossing_ahead_of_the_formation_at_12_m_s_touches_no_robot(plan_7_1):
    world = load_world(WORLDS / "sim-spectator-crossing.toml")
    assert world.spectators[0].speed_m_s == 1.2
    m = simulate(plan_7_1, world, seed=1).metrics
    assert m["collisions"] == []
    assert m["min_clearance_m"]["spectators"] > 0.0
    assert m["stops"] and all(s["ended"] for s in m["stops"])  # she was waited for


def crossing(start_s: float, **changes) -> object:
    """The spectator-crossing world with its walker starting at `start_s` (and `changes`)."""
    world = load_world(WORLDS / "sim-spectator-crossing.toml")
    walker = dataclasses.replace(world.spectators[0], start_s=start_s, **changes)
    return dataclasses.replace(world, spectators=(walker,))


def moving_contacts(metrics) -> list:
    return [c for c in metrics["collisions"] if c["speeds"].get(c["a"], 0.0) > 0.01]


@pytest.mark.parametrize("crosses_at_s", [6.5, 7.0, 7.5])
def test_a_spectator_crossing_just_ahead_of_the_robots_touches_none_while_it_moves(
    crosses_at_s,
):
    # She walks into the side of a passing robot unless its lanes reach as far sideways as
    # she walks until it stands (with lanes of fixed width, 0.15 m, each of these touches a
    # moving robot).
    plan_7_1 = compiled("thesis-7.1")
    m = simulate(plan_7_1, crossing(crosses_at_s), seed=1).metrics
    assert m["stops"]  # someone waited for her
    assert moving_contacts(m) == []


def test_two_robots_held_back_by_a_spectator_resume_without_blocking_each_other(plan_7_1):
    # She crosses just ahead of the pair: both stop side by side (0.6 m apart, inside the
    # lane a walking person gets), the formation holds — and both go on once she passed: a
    # teammate is placed where its broadcasts say and is no walking person.
    result = simulate(plan_7_1, crossing(5.0), seed=1)
    m = result.metrics
    assert {s["robot"] for s in m["stops"]} == {"R1", "R2"}
    assert all(s["ended"] for s in m["stops"]) and m["collisions"] == []
    assert all(r["mode"] == Mode.RUNNING for r in m["robots"].values())
    sim = result.simulation
    for i, role in enumerate(sim.roles):
        last_slot = sim.world.to_world(*plan_7_1.slot_pose(role, plan_7_1.duration))
        assert math.dist(sim.body.poses[i, :2], last_slot[:2]) < 0.05, role
    assert result.ok


@pytest.mark.parametrize(
    ("listing", "start_s", "path", "shape_m"),
    [
        # She crosses Listing 7.2's path and walks on to the wall, out of the way (where
        # the world has her stand, 0.36 m beside R2's path, R2's straight lane would hold
        # the show until she leaves).
        ("plan_7_2", 3.0, ((6.3, 9.5), (6.3, 0.35)), 0.03),
        # She stands on R2's path at first, where it turns right, then walks along the
        # formation's. The lanes follow the turn: R2 stops for her at plan time 1.4 s, at
        # 0.72 m/s, 0.92 m before her along the lane (straight lanes saw her only in the
        # turn, at 3.2 s, and passed her at 0.22 m instead of 0.68 m), and R1 drives on for
        # the hold's 0.3 s latency: the pair drifts apart by 0.075 m before the formation
        # stands (0.024 m at 3.2 s).
        ("plan_7_1", 8.0, ((3.6, 5.1), (9.5, 5.1)), 0.08),
    ],
)
def test_a_robot_held_back_by_a_spectator_holds_the_formation_and_none_catches_up_into_another(
    listing, start_s, path, shape_m, request
):
    # Without the formation hold the robot she held back falls behind its slot and catches up
    # at up to 1 m/s ignoring its on-plan teammate: in Listing 7.1 R2 runs into R1 (pair
    # error 1.68 m), in Listing 7.2 the pair error reaches 0.065 m.
    plan = request.getfixturevalue(listing)
    result = simulate(plan, crossing(start_s, path=path), seed=1)
    m = result.metrics
    assert m["stops"] and m["collisions"] == []
    holds = m["holds"]
    assert {h["robot"] for h in holds} == {"R1", "R2"}
    for k in range(0, len(holds), 2):  # both robots froze at the same plan instant
        assert holds[k]["plan_time_s"] == holds[k + 1]["plan_time_s"]
    assert m["formation"]["max_pair_error_m"] <= shape_m  # the shape is kept through the hold
    sim = result.simulation
    for i, role in enumerate(sim.roles):
        last_slot = sim.world.to_world(*plan.slot_pose(role, plan.duration))
        assert math.dist(sim.body.poses[i, :2], last_slot[:2]) < 0.05, role
    assert result.ok


def test_a_spectator_standing_beside_the_path_is_passed_without_a_stop(plan_7_1):
    # R1's last straight runs along y = 5.1 m, its left side at 5.4 m; she stands (she would
    # start walking long after the show) with her edge 0.5 m from it: outside the fixed lanes,
    # inside those of a walking person.
    world = crossing(1000.0, path=((6.3, 6.15), (6.3, 9.0)))
    m = simulate(plan_7_1, world, seed=1).metrics
    assert m["min_clearance_m"]["spectators"] == pytest.approx(0.5, abs=0.03)
    assert m["stops"] == [] and m["collisions"] == []


def test_on_a_curve_beside_a_wall_the_lanes_follow_the_curve_and_nobody_stops(monkeypatch):
    # The speed benchmark: Listing 6.3 with a 2.0 m row gap in its hall, where the plan
    # verifies. R1's closing circle passes the wall x = 0 at 0.2 m, heading towards it for a
    # while before it curves away: a straight front lane reaches the wall there, the lane along
    # the planned curve does not.
    plan = plan_of((EXAMPLES / "thesis-6.3.choreo").read_text().replace(" 1.2 ", " 2.0 "))
    world = load_world(WORLDS / "sim-thesis-6.3-wide.toml")
    result = simulate(plan, world, seed=1)
    m = result.metrics
    assert m["stops"] == [] and m["holds"] == [] and m["collisions"] == []
    assert m["min_clearance_m"]["walls"] < 0.3
    sim = result.simulation
    for i, role in enumerate(sim.roles):
        last_slot = sim.world.to_world(*plan.slot_pose(role, plan.duration))
        assert math.dist(sim.body.poses[i, :2], last_slot[:2]) < 0.05, role
    assert result.ok
    # With straight lanes R1 stopped for the wall for good, and the formation held with it.
    monkeypatch.setattr(RobotRuntime, "_path_curvature", lambda self, plan_time: 0.0)
    straight = simulate(plan, world, seed=1).metrics
    assert [(s["robot"], s["ended"]) for s in straight["stops"]] == [("R1", False)]
    assert straight["holds"] and not any(h["ended"] for h in straight["holds"])


def test_a_lidar_dropout_stops_the_robot_within_one_control_period_in_its_error_state(
    plan_7_1,
):
    world = load_world(WORLDS / "sim-lidar-dropout.toml")
    result = simulate(plan_7_1, world, seed=1)
    m, sim = result.metrics, result.simulation
    (error,) = m["errors"]
    assert error["robot"] == "R2" and "no LIDAR cloud" in error["reason"]
    # The last cloud arrives before plan time 6 s; the limit is 0.3 s after it.
    dropout_at, period = 6.0, sim.config.control_period_s
    assert dropout_at + 0.3 <= error["t"] <= dropout_at + 0.3 + period + 1e-6
    data = sim.trace.arrays()
    after = data["t_s"] - sim.formation_start_s >= error["t"] - 1e-9
    assert np.all(data["commands"][after, 1] == 0.0)  # R2 commands nothing any more
    assert sim.runtimes[1].mode == Mode.ERROR and m["robots"]["R2"]["error"]
    assert m["robots"]["R1"]["mode"] == Mode.RUNNING
    assert not result.ok and "R2 entered its error state" in result.failures[0]


# --- the sync protocol over the simulated network --------------------------------------------


def test_the_start_sync_over_a_lossy_jittery_network_starts_everyone_together(plan_7_2):
    world = load_world(WORLDS / "sim-lossy-network.toml")  # 20 % loss, 200 ms jitter
    assert (world.network.loss, world.network.jitter_s) == (0.2, 0.2)
    result = simulate(plan_7_2, world, seed=3)
    m = result.metrics
    assert m["run"]["network"]["lost"] > 0.15 * m["run"]["network"]["sent"]
    assert m["run"]["network"]["duplicated"] > 0
    assert all(r["started"] for r in m["robots"].values())
    assert m["start_skew_s"] <= 0.01
    assert result.ok


@pytest.mark.parametrize("seed", [0, 2])
def test_lost_and_late_broadcasts_do_not_make_a_teammate_an_obstacle(plan_7_2, seed):
    """On 20 % loss and 200 ms jitter the newest broadcast is often 0.2–0.4 s old when a
    0.3 s old cloud arrives: counted from the arrival, the teammate was 'silent' and its
    points stopped the robot next to it (two stops and holds a run, every seed)."""
    result = simulate(plan_7_2, load_world(WORLDS / "sim-lossy-network.toml"), seed=seed)
    m = result.metrics
    assert m["run"]["network"]["lost"] > 0.15 * m["run"]["network"]["sent"]
    assert m["stops"] == [] and m["holds"] == []
    assert m["collisions"] == []


def test_a_clock_offset_within_the_tolerance_is_a_start_skew_of_that_offset(plan_7_1, room):
    offset = SimConfig(clock_offsets_s={"R2": 0.015})
    m = simulate(plan_7_1, room, seed=1, config=offset).metrics
    assert m["start_skew_s"] == pytest.approx(0.015, abs=1e-6)


def test_a_clock_offset_beyond_the_tolerance_keeps_every_robot_from_starting(plan_7_1, room):
    offset = SimConfig(clock_offsets_s={"R2": 0.08})
    result = simulate(plan_7_1, room, seed=1, config=offset)
    m = result.metrics
    assert m["start_skew_s"] is None and m["sim_time_s"] < 10.0
    assert {r["mode"] for r in m["robots"].values()} == {Mode.REFUSED}
    assert any("clock check failed" in e["reason"] for e in m["errors"])
    assert not result.ok


def test_clock_offsets_for_unknown_robots_and_unknown_controllers_are_refused(plan_7_1, room):
    with pytest.raises(SimulationError, match="clock offsets name robots not in the plan: R9"):
        simulate(plan_7_1, room, config=SimConfig(clock_offsets_s={"R9": 0.0}))
    with pytest.raises(SimulationError, match="unknown controller 'pid'"):
        simulate(plan_7_1, room, controller="pid")
    for seed in (-1, 1.5, True, np.int64(-1)):  # numpy would raise its own ValueError for -1
        with pytest.raises(SimulationError, match="the seed must be a whole number ≥ 0, got"):
            simulate(plan_7_1, room, seed=seed)


# --- the command line -----------------------------------------------------------------------


@pytest.fixture(scope="module")
def plan_file(tmp_path_factory, plan_7_1):
    path = tmp_path_factory.mktemp("plans") / "thesis-7.1.json"
    path.write_bytes(plan_7_1.to_bytes())
    return path


def test_choreo_simulate_writes_metrics_plots_and_an_animation(plan_file, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["simulate", str(plan_file), "--world", "thesis-room", "--out", str(out)]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert tuple(metrics) == METRIC_KEYS
    assert set(metrics["formation"]) == {
        "max_pair_error_m",
        "max_slot_error_m",
        "rms_slot_error_m",
    }
    assert set(metrics["min_clearance_m"]) >= {"robots", "obstacles", "spectators"}
    assert metrics["speedup"] > 1.0
    for name in ("paths.png", "speeds.png", "animation.gif"):
        assert (out / name).stat().st_size > 10_000
    said = capsys.readouterr().out
    assert "× real time" in said
    assert f"wrote {out}/: metrics.json, paths.png, speeds.png, animation.gif" in said


def test_choreo_simulate_exits_1_when_a_robot_fails(plan_file, tmp_path, capsys):
    world = WORLDS / "sim-lidar-dropout.toml"
    code = main(
        [
            "simulate",
            str(plan_file),
            "--world",
            str(world),
            "--out",
            str(tmp_path),
            "--animation",
            "none",
        ]
    )
    assert code == 1
    assert "FAILED: R2 entered its error state" in capsys.readouterr().out
    assert not (tmp_path / "animation.gif").exists()


def test_choreo_simulate_usage_errors_exit_2(plan_file, tmp_path, capsys, monkeypatch):
    assert main(["simulate", str(plan_file), "--world", "no-such", "--out", str(tmp_path)]) == 2
    assert "unknown world 'no-such'" in capsys.readouterr().err
    broken = tmp_path / "broken.json"
    broken.write_text(plan_file.read_text().replace('"duration":', '"duration": 1,"x":'))
    assert main(["simulate", str(broken), "--out", str(tmp_path)]) == 2
    assert "cannot use plan" in capsys.readouterr().err
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["simulate", str(plan_file), "--out", str(tmp_path), "--realtime"]) == 2
    assert "--realtime needs a display" in capsys.readouterr().err
    # a display that matplotlib cannot use (no server there, no Tk): it ran on at real time
    # with no window and two UserWarnings
    from choreolang.sim import plots as sim_plots

    monkeypatch.setenv("DISPLAY", ":99")
    drawing_only = sim_plots._pyplot
    monkeypatch.setattr(sim_plots, "_pyplot", lambda backend="Agg": drawing_only("Agg"))
    assert main(["simulate", str(plan_file), "--out", str(tmp_path), "--realtime"]) == 2
    err = capsys.readouterr().err
    assert "--realtime: matplotlib can open no window here (its backend is agg)" in err.lower()
    assert main(["simulate", str(plan_file), "--out", str(tmp_path), "--seed", "-5"]) == 2
    err = capsys.readouterr().err
    assert "the seed must be a whole number ≥ 0, got -5" in err and "Traceback" not in err
    # without ffmpeg an MP4 is refused, not a GIF written and called animation.mp4
    from choreolang.sim import plots

    monkeypatch.setattr(plots, "has_ffmpeg", lambda: False)
    assert main(["simulate", str(plan_file), "--out", str(tmp_path), "--animation", "mp4"]) == 2
    assert "--animation mp4 needs ffmpeg" in capsys.readouterr().err
    assert not (tmp_path / "metrics.json").exists()


def test_choreo_simulate_says_when_it_cannot_write_its_files(plan_file, tmp_path, capsys):
    out = tmp_path / "run"
    (out / "speeds.png").mkdir(parents=True)  # a directory where a plot goes
    args = ["simulate", str(plan_file), "--out", str(out), "--animation", "none"]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert f"choreo: error: cannot write into '{out}': Is a directory" in err
    assert "Traceback" not in err


def test_choreo_simulate_compiles_a_scenario_or_says_it_cannot(tmp_path, capsys):
    import importlib.util

    scenario = Path(__file__).resolve().parent.parent / "examples" / "thesis-7.1.choreo"
    code = main(
        [
            "simulate",
            str(scenario),
            "--world",
            "thesis-room",
            "--out",
            str(tmp_path),
            "--animation",
            "none",
        ]
    )
    if importlib.util.find_spec("choreolang.compiler") is not None:
        assert code == 0 and (tmp_path / "metrics.json").exists()
    else:
        assert code == 2
        assert "no compiler yet" in capsys.readouterr().err


def test_choreo_simulate_reports_a_scenario_it_cannot_compile_as_check_does(
    tmp_path, capsys, monkeypatch
):
    # errors: exit 1 with the diagnostics; a bug inside choreo: its E001 and exit 2, as for
    # `choreo compile` (it was a traceback: simulate compiled a second time, unguarded)
    scenario = tmp_path / "s.choreo"
    scenario.write_text("robots R1 R2\nrow R1,R2 0 1.2\nmove 2 0 nowhere\n")
    args = ["simulate", str(scenario), "--out", str(tmp_path / "run"), "--animation", "none"]
    assert main(args) == 1
    assert "error[C" in capsys.readouterr().err
    import choreolang.compiler

    def explode(*args, **kwargs):
        raise RuntimeError("boom")

    monkeypatch.setattr(choreolang.compiler, "compile_cached", explode)
    scenario.write_text("robots R1 R2\nrow R1,R2 0 1.2\nmove 2 0\n")
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "error[E001]: internal error: RuntimeError: boom" in err and "Traceback" not in err
    assert not (tmp_path / "run").exists()


def test_a_collision_before_the_start_says_so(plan_7_1):
    # robots placed in a box: they touch it while the start is being agreed (negative show time)
    from choreolang.world import parse_world

    boxed = parse_world(
        "version = 1\n[[obstacles]]\nname = 'box'\n"
        "polygon = [[-1.5, -1.5], [1.5, -1.5], [1.5, 1.5], [-1.5, 1.5]]\n"
    )
    result = simulate(plan_7_1, boxed, seed=1)
    first = result.metrics["collisions"][0]
    assert first["t"] < 0
    assert result.failures[0].startswith(
        f"collision at t = {first['t']} s (show time: before the agreed start): "
    )
