"""`SimConfig.workers`: the robots' runtimes stepped in worker processes give the in-process
results bit for bit (the golden runs), hand back their real runtimes, and fail cleanly —
the same exception as in-process, or a SimulationError — leaving no process behind."""

from __future__ import annotations

import json
import os
import pickle
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from choreo_runtime import Plan, load_plan
from choreo_runtime.geometry import RuntimeInputError
from choreo_runtime.layered import LayeredScan
from choreo_runtime.robot import RobotRuntime, StepOutput

from choreolang.cli import main
from choreolang.pipeline import check_bytes
from choreolang.sim import (
    LidarConfig,
    NetworkConfig,
    SimConfig,
    Simulation,
    SimulationError,
    workers,
)
from choreolang.world import open_floor
from tests.processes import is_running
from tests.test_sim_golden import GOLDEN_RUNS, summary, trace_digest

SCENARIO = b"robots R1 R2 R3 R4\nsquare R1,R2;R3,R4 2 1.6\nmove 4 0\nmove 3 30\n"


@pytest.fixture(autouse=True)
def hand_over_at_once(monkeypatch: pytest.MonkeyPatch) -> None:
    """The workers get their runtimes before the first step (not whenever they have booted):
    what a test sees of them does not hang on the machine's speed."""
    monkeypatch.setattr(workers, "HAND_OVER_AT_STEP", 0)


@pytest.fixture(scope="module")
def plan() -> Plan:
    compiled = check_bytes("s.choreo", SCENARIO).compiled
    assert compiled is not None and compiled.plan is not None
    return load_plan(compiled.plan)


@pytest.fixture(scope="module")
def pinned() -> dict[str, Any]:
    data: dict[str, Any] = json.loads(GOLDEN_RUNS.read_text())
    return data


@pytest.mark.parametrize(
    ("name", "n"),
    [
        ("six-split-merge-open-floor", 2),
        ("six-split-merge-open-floor", 3),  # two workers
        ("7.1-spectator-crossing", 2),
        ("7.2-lossy-network-lag-noise", 2),  # loss, jitter, duplication, clock offsets
        ("7.1-lidar-dropout", 2),  # silent LIDARs, a robot in its error state
        ("6.3-in-the-wide-hall", 2),
    ],
)
def test_workers_reproduce_the_golden_runs(name: str, n: int, pinned: dict[str, Any]) -> None:
    handed: list[int | None] = []
    actual = json.loads(json.dumps(summary(name, workers=n, handed=handed)))
    assert handed == [0]
    assert actual["metrics"] == pinned[name]["metrics"]
    assert actual == pinned[name]


@pytest.mark.parametrize("at_step", [37, None])  # None: whenever the worker has booted
def test_runtimes_handed_over_during_the_run_go_on_as_they_would_have(
    at_step: int | None, pinned: dict[str, Any], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(workers, "HAND_OVER_AT_STEP", at_step)
    name = "six-split-merge-open-floor"
    handed: list[int | None] = []
    assert json.loads(json.dumps(summary(name, workers=2, handed=handed))) == pinned[name]
    if at_step is None:  # some steps here, then the worker's (or, on a slow machine, all here)
        assert handed[0] is None or handed[0] > 0
    else:
        assert handed == [at_step]


def _run(plan: Plan, n: int, **config: Any) -> Simulation:
    sim = Simulation(plan, open_floor(), seed=3, config=SimConfig(workers=n, **config))
    sim.run()
    return sim


def test_a_scan_due_at_once_is_cast_before_the_workers_step(plan: Plan) -> None:
    # latency 0: the clouds arrive in the step they are cast in (no overlap with the casting)
    lidar = LidarConfig(latency_s=0.0)
    alone, shared = _run(plan, 1, lidar=lidar), _run(plan, 2, lidar=lidar)
    assert trace_digest(shared.trace.arrays()) == trace_digest(alone.trace.arrays())
    assert shared.trace.events == alone.trace.events


def test_clock_offsets_and_a_lossy_network_give_the_same_run(plan: Plan) -> None:
    # Every robot's clock off by its own amount (the golden worlds' are all right), messages
    # lost, jittered and duplicated: the workers' robots get the same times as in-process.
    config: dict[str, Any] = {
        "clock_offsets_s": {"R1": 0.013, "R2": -0.021, "R3": 0.034, "R4": -0.008},
        "network": NetworkConfig(delay_s=0.01, jitter_s=0.15, loss=0.2, duplication=0.1),
    }
    alone, shared = _run(plan, 1, **config), _run(plan, 2, **config)
    assert trace_digest(shared.trace.arrays()) == trace_digest(alone.trace.arrays())
    assert shared.trace.start_s == alone.trace.start_s
    assert shared.trace.events == alone.trace.events
    assert shared.step_index == alone.step_index


def test_the_real_runtimes_are_back_after_the_run(plan: Plan) -> None:
    alone, shared = _run(plan, 1), _run(plan, 3)
    assert shared.worker_pids and not any(is_running(pid) for pid in shared.worker_pids)
    assert all(type(rt) is RobotRuntime for rt in shared.runtimes)
    assert all(isinstance(out, StepOutput) for out in shared.last_outputs)
    for a, b in zip(alone.runtimes, shared.runtimes, strict=True):
        assert (b.role, b.mode, b.reason, b.sync.start_s) == (
            a.role,
            a.mode,
            a.reason,
            a.sync.start_s,
        )
        assert b.slot_world(3.0) == a.slot_world(3.0)
        assert b.history.latest == a.history.latest
        # still a runtime that steps, and steps as the in-process one does
        assert b.step(100.0).command == a.step(100.0).command
    assert shared.trace.mode_reasons == alone.trace.mode_reasons


def test_a_run_in_parts_goes_on_in_either_way(plan: Plan) -> None:
    # the runtimes back from the workers go on stepping here, or in new workers
    alone = _run(plan, 1)
    for later in (1, 2):
        sim = Simulation(plan, open_floor(), seed=3, config=SimConfig(workers=2))
        sim.run(until_s=4.0)
        sim.config = SimConfig(workers=later)
        sim.run()
        assert trace_digest(sim.trace.arrays()) == trace_digest(alone.trace.arrays())
        assert sim.trace.events == alone.trace.events


def test_one_process_runs_no_worker(plan: Plan) -> None:
    sim = _run(plan, 1)
    assert sim.worker_pids == [] and sim.workers_wall_time_s == 0.0


def test_a_run_without_workers_after_one_with_them_reports_none(plan: Plan) -> None:
    # `worker_pids` is the latest run's: the ended workers of an earlier part are not it
    sim = Simulation(plan, open_floor(), seed=3, config=SimConfig(workers=2))
    sim.run(until_s=4.0)
    assert sim.worker_pids and sim.workers_from_step is not None
    sim.config = SimConfig(workers=1)
    sim.run()
    assert sim.worker_pids == [] and sim.workers_wall_time_s == 0.0
    assert sim.workers_from_step is None


class Failing(RobotRuntime):
    """A runtime that goes wrong at robot time 2 s: raises, dies or hangs (`how`)."""

    how = "raise"

    def step(self, t: float) -> StepOutput:
        if t >= 2.0:
            if self.how == "raise":
                raise RuntimeInputError(f"{self.role} cannot go on at {t:.1f} s")
            if self.how == "die":
                os._exit(3)
            time.sleep(3600.0)
        return super().step(t)


class Dying(Failing):
    how = "die"


class Hanging(Failing):
    how = "hang"


def _failing(plan: Plan, n: int, kind: type[RobotRuntime], robot: int = 3) -> Simulation:
    sim = Simulation(plan, open_floor(), seed=3, config=SimConfig(workers=n))
    sim.runtimes[robot].__class__ = kind  # the last robot: in a worker
    return sim


def test_a_runtime_that_raises_in_a_worker_raises_as_in_process(plan: Plan) -> None:
    with pytest.raises(RuntimeInputError) as alone:
        _failing(plan, 1, Failing).run()
    sim = _failing(plan, 2, Failing)
    with pytest.raises(RuntimeInputError) as shared:
        sim.run()
    assert str(shared.value) == str(alone.value) == "R4 cannot go on at 2.0 s"
    assert sim.worker_pids and not any(is_running(pid) for pid in sim.worker_pids)
    assert all(type(rt) is not workers.RemoteRuntime for rt in sim.runtimes)


def test_the_first_failure_in_in_process_order_is_the_one_raised(plan: Plan) -> None:
    # R1 (stepped here) and R4 (in the worker) fail in the same step: R1 is stepped first
    sim = _failing(plan, 2, Failing)
    sim.runtimes[0].__class__ = Failing
    assert sim.roles[0] == "R1"
    with pytest.raises(RuntimeInputError, match="R1 cannot go on"):
        sim.run()


def test_a_worker_that_dies_is_a_simulation_error(plan: Plan) -> None:
    sim = _failing(plan, 2, Dying)
    with pytest.raises(SimulationError, match=r"worker 1 \(robots .*R4\) died \(exit code 3\)"):
        sim.run()
    assert sim.worker_pids and not any(is_running(pid) for pid in sim.worker_pids)


class SlotRefusing(RobotRuntime):
    """A runtime that raises when asked for its slot at plan time 1.25 s (and only then)."""

    def slot_world(self, plan_time_s: float, role: str | None = None) -> Any:
        if plan_time_s == 1.25:
            raise RuntimeInputError(f"{self.role} has no slot at {plan_time_s} s")
        return super().slot_world(plan_time_s, role)


def test_a_slot_query_that_raises_in_a_worker_raises_its_exception(plan: Plan) -> None:
    # not "worker died (exit code 1)": the worker hands the exception back and goes on
    sim = _failing(plan, 2, SlotRefusing)

    def ask(s: Simulation) -> None:
        assert type(s.runtimes[3]) is workers.RemoteRuntime
        s.runtimes[3].slot_world(1.0)  # answered by the worker
        if s.step_index == 10:
            s.runtimes[3].slot_world(1.25)

    with pytest.raises(RuntimeInputError, match=r"R4 has no slot at 1\.25 s"):
        sim.run(on_step=ask)
    assert sim.worker_pids and not any(is_running(pid) for pid in sim.worker_pids)
    assert all(type(rt) is not workers.RemoteRuntime for rt in sim.runtimes)


class Unpicklable(RobotRuntime):
    """A runtime that cannot be pickled once it has stepped at robot time 2 s: a worker
    cannot hand it back at the end of the run."""

    def step(self, t: float) -> StepOutput:
        if t >= 2.0:
            self.lock = threading.Lock()
        return super().step(t)


def test_a_runtime_that_cannot_be_pickled_back_raises_its_exception(plan: Plan) -> None:
    _failing(plan, 1, Unpicklable).run()  # in-process: fine
    sim = _failing(plan, 2, Unpicklable)
    with pytest.raises(TypeError, match=r"cannot pickle '_thread\.lock' object"):
        sim.run()
    assert sim.worker_pids and not any(is_running(pid) for pid in sim.worker_pids)
    assert all(type(rt) is not workers.RemoteRuntime for rt in sim.runtimes)


def test_a_worker_that_hangs_is_given_up_on_and_ended(
    plan: Plan, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(workers, "REPLY_TIMEOUT_S", 1.0)
    sim = _failing(plan, 2, Hanging)
    with pytest.raises(SimulationError, match="did not answer within 1 s"):
        sim.run()
    assert sim.worker_pids and not any(is_running(pid) for pid in sim.worker_pids)


def test_an_interrupted_run_ends_its_workers(plan: Plan) -> None:
    sim = Simulation(plan, open_floor(), seed=3, config=SimConfig(workers=2))

    def interrupt(s: Simulation) -> None:
        if s.step_index == 20:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        sim.run(on_step=interrupt)
    assert sim.worker_pids and not any(is_running(pid) for pid in sim.worker_pids)
    assert all(type(rt) is RobotRuntime for rt in sim.runtimes)


WATCHED = """
import sys
from choreo_runtime import load_plan
from choreolang.sim import SimConfig, Simulation
from choreolang.world import open_floor

sim = Simulation(load_plan(sys.argv[1]), open_floor(), seed=3, config=SimConfig(workers=2))

def report(s):
    if s.step_index == 5:
        print(*s.worker_pids, flush=True)
        sys.stdin.readline()  # killed here

sim.run(on_step=report)
"""


def test_workers_end_when_the_main_process_is_killed(plan: Plan, tmp_path: Path) -> None:
    plan_file = tmp_path / "plan.json"
    plan_file.write_bytes(plan.to_bytes())
    parent = subprocess.Popen(
        [sys.executable, "-c", WATCHED, str(plan_file)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)},
    )
    assert parent.stdout is not None
    pids = [int(p) for p in parent.stdout.readline().split()]
    assert pids and all(is_running(pid) for pid in pids)
    parent.kill()
    parent.wait()
    # A worker waiting for its next request reads the end of its socket and returns.
    for _ in range(500):
        if not any(is_running(pid) for pid in pids):
            break
        time.sleep(0.02)
    assert not any(is_running(pid) for pid in pids)


def test_the_main_process_keeps_fewer_robots_than_a_worker() -> None:
    assert workers.worker_groups(4, 1) == []
    assert workers.worker_groups(1, 2) == []
    assert workers.worker_groups(4, 2) == [[1, 2, 3]]
    groups = workers.worker_groups(50, 2)
    assert len(groups) == 1 and 25 < len(groups[0]) < 50
    assert groups[0] == list(range(50 - len(groups[0]), 50))
    three = workers.worker_groups(50, 3)
    assert sorted(i for g in three for i in g) == list(range(50 - sum(map(len, three)), 50))
    assert abs(len(three[0]) - len(three[1])) <= 1
    # never more processes than robots; two robots are worth less than the simulator's work
    assert workers.worker_groups(2, 8) == [[0, 1]]


def test_auto_uses_idle_cores_for_long_runs_only(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(workers, "cores", lambda: 2)
    monkeypatch.setattr(os, "getloadavg", lambda: (0.2, 0.2, 0.2))
    assert workers.auto_workers(4, 800) == 1  # Listing 6.3: a second of work
    assert workers.auto_workers(50, 1000) == 2
    assert workers.auto_workers(1, 10**6) == 1
    monkeypatch.setattr(os, "getloadavg", lambda: (1.0, 1.0, 1.0))  # another program runs
    assert workers.auto_workers(50, 1000) == 1
    monkeypatch.setattr(workers, "cores", lambda: 8)
    assert workers.auto_workers(50, 1000) == 7
    monkeypatch.setattr(workers, "cores", lambda: 1)
    monkeypatch.setattr(os, "getloadavg", lambda: (0.0, 0.0, 0.0))
    assert workers.auto_workers(50, 1000) == 1


@pytest.mark.parametrize("bad", [0, -1, 1.5, True, "2", "many"])
def test_bad_worker_counts_are_refused(bad: Any) -> None:
    with pytest.raises(SimulationError, match="workers must be a whole number ≥ 1 or 'auto'"):
        SimConfig(workers=bad)


@pytest.mark.parametrize("bad", ["0", "-2", "two", "1.5", ""])
def test_choreo_simulate_refuses_bad_workers(
    bad: str, plan: Plan, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    plan_file = tmp_path / "plan.json"
    plan_file.write_bytes(plan.to_bytes())
    code = main(["simulate", str(plan_file), "--out", str(tmp_path), "--workers", bad])
    assert code == 2
    err = capsys.readouterr().err
    assert f"--workers must be a whole number ≥ 1 or 'auto', got {bad!r}" in err
    assert "Traceback" not in err


def test_choreo_simulate_with_workers_writes_the_same_metrics(
    plan: Plan, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    plan_file = tmp_path / "plan.json"
    plan_file.write_bytes(plan.to_bytes())
    got = []
    for n in ("1", "2", "auto"):
        out = tmp_path / n
        args = ["simulate", str(plan_file), "--out", str(out), "--animation", "none"]
        assert main([*args, "--workers", n, "--seed", "3"]) == 0
        said = capsys.readouterr().out.splitlines()[0]
        # auto: a 4-robot run of 20 s is too short to pay for a worker
        assert ("to start and end 1 worker process" in said) == (n == "2")
        metrics = json.loads((out / "metrics.json").read_text())
        for key in ("wall_time_s", "speedup"):
            metrics.pop(key)
        got.append(metrics)
    assert got[0] == got[1] == got[2]
    assert np.isfinite(got[0]["formation"]["max_pair_error_m"])


def test_the_scans_of_one_cast_travel_as_one_array() -> None:
    rng = np.random.default_rng(1)
    points = rng.normal(size=(3, 8, 2, 2)).astype(np.float32)
    z, classes = np.array([0.1, 0.2, 0.3], np.float32), np.array([0, 1, 1])
    scans = LayeredScan.fleet(points, z, classes)
    clouds = [(7 + r, r, 1.0 + r, 0.5, scan) for r, scan in enumerate(scans)]
    packed = workers.pack_clouds(clouds)
    assert not isinstance(packed, list)  # one array
    back = workers.unpack_clouds(pickle.loads(pickle.dumps(packed)))
    for (*head, scan), (*head_back, scan_back) in zip(clouds, back, strict=True):
        assert head == head_back
        assert scan_back.points_xy.tobytes() == scan.points_xy.tobytes()
        assert scan_back.layer_z.tobytes() == scan.layer_z.tobytes()
        assert list(scan_back.layer_class) == list(scan.layer_class)
        assert scan_back.crop(1.0, 0.0, 1.0)[0].tobytes() == scan.crop(1.0, 0.0, 1.0)[0].tobytes()
    # scans of different casts (or clouds of another kind) travel one by one
    other = LayeredScan(points[0], z, classes)
    mixed = [clouds[0], (9, 1, 2.0, 0.5, other)]
    assert workers.pack_clouds(mixed) is mixed
    assert workers.unpack_clouds(mixed) is mixed


def test_a_worker_that_cannot_be_started_is_a_simulation_error(
    plan: Plan, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    # e.g. more workers than the open-file limit allows sockets: the ones started end too
    started: list[subprocess.Popen[bytes]] = []
    popen = subprocess.Popen

    def limited(*args: Any, **kwargs: Any) -> subprocess.Popen[bytes]:
        if started:
            raise OSError(24, "Too many open files")
        started.append(popen(*args, **kwargs))
        return started[-1]

    monkeypatch.setattr(workers.subprocess, "Popen", limited)
    sim = Simulation(plan, open_floor(), seed=3, config=SimConfig(workers=3))
    with pytest.raises(SimulationError, match="cannot start simulation worker 2: Too many open"):
        sim.run()
    assert started and started[0].poll() is not None
    started.clear()
    plan_file = tmp_path / "plan.json"
    plan_file.write_bytes(plan.to_bytes())
    args = ["simulate", str(plan_file), "--out", str(tmp_path / "out"), "--workers", "3"]
    # exit 1, a run that could not go on (2 is for usage and input errors)
    assert main([*args, "--animation", "none"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("choreo: error: the simulation failed: cannot start simulation worker 2")
    assert "Traceback" not in err


def test_where_workers_cannot_run_auto_uses_none_and_a_count_is_refused(
    plan: Plan, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    # not POSIX (Windows: no pass_fds, no select.poll): `auto`, the CLI's default, runs here
    monkeypatch.setattr(workers, "cores", lambda: 8)
    monkeypatch.setattr(os, "getloadavg", lambda: (0.0, 0.0, 0.0))
    assert workers.auto_workers(50, 1000) == 8
    monkeypatch.setattr(workers, "POSIX", False)
    assert workers.auto_workers(50, 1000) == 1
    # a count is refused with the setup (`choreo simulate --workers 2`: a usage error, exit 2)
    with pytest.raises(SimulationError, match="worker processes need a POSIX system"):
        SimConfig(workers=2)
    plan_file = tmp_path / "plan.json"
    plan_file.write_bytes(plan.to_bytes())
    assert main(["simulate", str(plan_file), "--out", str(tmp_path), "--workers", "2"]) == 2
    err = capsys.readouterr().err
    assert "workers=2: worker processes need a POSIX system" in err and "Traceback" not in err
