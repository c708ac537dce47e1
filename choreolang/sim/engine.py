"""The simulation loop: every robot's `RobotRuntime` stepped at simulated time.

Each control period (10 Hz by default), at true simulated time t:

1. every runtime gets its pose (`on_pose`, exact, stamped t on its own clock);
2. when a scan is due, every robot's LIDAR is cast at once against the walls, the present
   obstacles, the spectators and the other robots' footprints; each cloud arrives
   `latency_s` later, stamped with the scan's time — unless that robot's LIDAR is silent then
   (a `lidar_dropout` world event);
3. the clouds and network messages (sync messages, state broadcasts) that have arrived by t
   are handed to their runtimes, in order of arrival, with their arrival times;
4. every runtime steps; its sync message and state go out over the simulated network;
5. the commands drive the bodies over the period (kinematics, in sub-steps), and every
   sub-step is checked for contacts between robots, walls, obstacles and spectators.

Robots run on their own clocks (true time + offset). The plan is placed in the room at the
world's `start` (every runtime gets it as `plan_origin`, the room being the shared map frame),
and every robot starts on its start slot. Bodies do not push each other: a contact is recorded
(once, when it begins) and the run goes on.

With `SimConfig.workers` > 1, steps 1, 3 and 4 of the robots' runtimes run partly in
worker processes (`choreolang.sim.workers`): within a step the robots are independent (a
message sent in step k arrives in step k + 1 at the earliest), so each worker gets its robots'
share of the step in one message, steps them while this process steps its own robots (and
casts the rays whose clouds arrive later), and replies once; everything that couples the
robots — the network's random draws and deliveries, the ray casting, the kinematics and its
noise, the contacts — stays here, in the order above. The results are those of one process,
bit for bit.

Nothing here implements control or safety: that is all in `choreo_runtime`, the code the
robots run.
"""

from __future__ import annotations

import dataclasses
import math
import time
import typing
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from choreo_runtime.layered import LayeredScan
from choreo_runtime.plan import Plan
from choreo_runtime.robot import Mode, RobotRuntime, RobotState, RuntimeConfig, StepOutput
from choreo_runtime.safety import RuntimeEvent
from choreo_runtime.sync import SyncMessage
from numpy.typing import NDArray

from choreolang.sim import workers
from choreolang.sim.contacts import Contact, ContactMonitor
from choreolang.sim.kinematics import ActuatorConfig, Kinematics
from choreolang.sim.lidar import (
    Footprints,
    FootprintsAfter,
    LidarConfig,
    Scan,
    Segments,
    cast,
    height_classes,
)
from choreolang.sim.network import Network, NetworkConfig
from choreolang.sim.shared_plan import SharedPlan
from choreolang.sim.workers import (
    Route,
    WorkerPool,
    auto_workers,
    step_robots,
    worker_groups,
)
from choreolang.sim.world_state import WorldState
from choreolang.world import World

FloatArray = NDArray[np.float64]

MODES = (Mode.WAITING, Mode.RUNNING, Mode.PAUSED, Mode.STOPPED, Mode.ERROR, Mode.REFUSED)
"""Robot modes in the order of their codes in `Trace.modes`."""
MODE_CODE = {mode: i for i, mode in enumerate(MODES)}


class SimulationError(ValueError):
    """A simulation that cannot be set up (bad parameters, a world that does not fit the plan)."""


@dataclass(frozen=True)
class SimConfig:
    """How the simulation runs. LIDAR, actuators, network and clocks come from the world
    unless given here."""

    control_period_s: float = 0.1
    """Control period of every robot (10 Hz)."""
    substeps: int = 10
    """Kinematic sub-steps per control period, each checked for contacts."""
    robot_height_m: float = 1.0
    """How tall the robots are to the LIDARs (thesis: 1 m)."""
    lidar: LidarConfig | None = None
    actuators: ActuatorConfig | None = None
    network: NetworkConfig | None = None
    clock_offsets_s: Mapping[str, float] | None = None
    """Role → how far its clock is ahead of true time (s); absent roles: 0. None: the
    world's."""
    start_timeout_s: float = 30.0
    """Give up if the robots have not all started this long after the simulation began."""
    settle_s: float = 3.0
    """Keep simulating this long after the plan's end (robots reach their last slots)."""
    max_overtime_s: float = 60.0
    """... and at most this much longer while a robot still moves or is off its last slot."""
    settled_m: float = 0.05
    """A robot this close to its last slot, and standing, has settled."""
    runtime: RuntimeConfig | None = None
    """The runtime configuration of every robot (its control period is set from here)."""
    workers: int | Literal["auto"] = 1
    """Processes that step the robots' runtimes: 1 steps them all in this process; n > 1
    hands some to n − 1 worker processes (never more than one per robot), with the same
    results bit for bit (see `choreolang.sim.workers`); "auto": one per core when the run is
    long enough to pay for starting them (`workers.auto_workers`), else 1."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.control_period_s) and 0.0 < self.control_period_s <= 0.1):
            raise SimulationError(
                "control period must be in (0, 0.1] s (the robots run at 10 Hz or faster), "
                f"got {self.control_period_s!r}"
            )
        if not (isinstance(self.substeps, int) and self.substeps >= 1):
            raise SimulationError(f"substeps must be a whole number ≥ 1, got {self.substeps!r}")
        if self.workers != "auto" and not (
            isinstance(self.workers, int)
            and not isinstance(self.workers, bool)
            and self.workers >= 1
        ):
            raise SimulationError(
                f"workers must be a whole number ≥ 1 or 'auto', got {self.workers!r}"
            )
        if isinstance(self.workers, int) and self.workers > 1 and not workers.POSIX:
            raise SimulationError(
                f"workers={self.workers}: worker processes need a POSIX system; use workers=1 here"
            )
        for name in ("robot_height_m", "start_timeout_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise SimulationError(f"{name} must be positive, got {value!r}")
        for name in ("settle_s", "max_overtime_s", "settled_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise SimulationError(f"{name} must be ≥ 0, got {value!r}")
        for role, offset in (self.clock_offsets_s or {}).items():
            if not math.isfinite(offset):
                raise SimulationError(f"clock offset of {role} must be finite, got {offset!r}")


def lidar_config(world: World) -> LidarConfig:
    """The LIDAR of the world file."""
    w = world.lidar
    return LidarConfig(
        rays=w.rays,
        rate_hz=w.rate_hz,
        latency_s=w.latency_s,
        range_max_m=w.range_m,
        layer_step_m=w.layer_m,
    )


def network_config(world: World) -> NetworkConfig:
    """The network of the world file."""
    n = world.network
    return NetworkConfig(n.delay_s, n.jitter_s, n.loss, n.duplication)


def actuator_config(world: World) -> ActuatorConfig:
    """The actuators of the world file."""
    a = world.actuators
    return ActuatorConfig(a.lag_s, a.noise, a.sigma_v_m_s, a.sigma_omega_rad_s)


@dataclass
class Trace:
    """What happened, one row per control step (true times `t_s`)."""

    roles: tuple[str, ...]
    t_s: list[float] = field(default_factory=list)
    poses: list[FloatArray] = field(default_factory=list)
    slots: list[list[tuple[float, float, float]]] = field(default_factory=list)
    """Per step, every robot's slot (x, y, θ; NaN before and after the plan)."""
    plan_times: list[list[float]] = field(default_factory=list)
    """Per step, every robot's plan time (NaN when it has none)."""
    commands: list[FloatArray] = field(default_factory=list)
    modes: list[list[int]] = field(default_factory=list)
    blocked: list[list[bool]] = field(default_factory=list)
    held: list[list[bool]] = field(default_factory=list)
    spectators: list[FloatArray] = field(default_factory=list)
    present: list[tuple[bool, ...]] = field(default_factory=list)
    events: list[tuple[float, str, RuntimeEvent]] = field(default_factory=list)
    """(true time, role, event) of everything the runtimes announced."""
    start_s: dict[str, float] = field(default_factory=dict)
    """Role → true time of its agreed start instant."""
    mode_reasons: dict[str, str | None] = field(default_factory=dict)

    def arrays(self) -> dict[str, Any]:
        """The per-step rows as numpy arrays (T, R, ...)."""
        n = len(self.roles)
        return {
            "t_s": np.array(self.t_s),
            "poses": np.array(self.poses).reshape(-1, n, 3),
            "slots": np.array(self.slots).reshape(-1, n, 3),
            "plan_times": np.array(self.plan_times).reshape(-1, n),
            "commands": np.array(self.commands).reshape(-1, n, 2),
            "modes": np.array(self.modes, dtype=np.int8).reshape(-1, n),
            "blocked": np.array(self.blocked, dtype=bool).reshape(-1, n),
            "held": np.array(self.held, dtype=bool).reshape(-1, n),
        }


ProgressCallback = Callable[[float, float], None]
"""Called now and then with (simulated seconds done, expected total)."""
StepCallback = Callable[["Simulation"], None]
"""Called after every control step (the live view)."""


class Simulation:
    """One run of a plan in a world (see the module docstring)."""

    def __init__(
        self,
        plan: Plan,
        world: World,
        *,
        controller: str = "tracking",
        seed: int = 0,
        config: SimConfig | None = None,
    ) -> None:
        if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
            raise SimulationError(f"the seed must be a whole number ≥ 0, got {seed!r}")
        self.plan = plan
        self.world = world
        self.config = cfg = config or SimConfig()
        self.roles = plan.roles
        try:
            self.world_state = WorldState(world, self.roles)
        except ValueError as error:
            raise SimulationError(str(error)) from None
        clocks = (
            dict(world.network.clock_offsets_s)
            if cfg.clock_offsets_s is None
            else dict(cfg.clock_offsets_s)
        )
        unknown = sorted(set(clocks) - set(self.roles))
        if unknown:
            raise SimulationError(
                f"clock offsets name robots not in the plan: {', '.join(unknown)} "
                f"(robots: {', '.join(self.roles)})"
            )
        self.lidar = cfg.lidar or lidar_config(world)
        self.actuators = cfg.actuators or actuator_config(world)
        self.network_config = cfg.network or network_config(world)
        # The trace keeps what the simulation needs: the runtimes need not keep records too.
        # Each robot knows its drive's lag, as a real robot's configuration would say it.
        runtime_config = dataclasses.replace(
            cfg.runtime or RuntimeConfig(),
            control_period_s=cfg.control_period_s,
            actuator_lag_s=self.actuators.lag_s,
            keep_record=False,
        )
        origin = world.start
        # One plan for all: a teammate's slot at a scan's stamp is evaluated once, not by
        # every robot (see shared_plan).
        shared = typing.cast(Plan, SharedPlan(plan))
        self._shared_plan = shared
        try:
            self.runtimes = [
                RobotRuntime(shared, role, controller, plan_origin=origin, config=runtime_config)
                for role in self.roles
            ]
        except ValueError as error:  # an unknown controller, say
            raise SimulationError(str(error)) from None
        self.controller = controller
        self.seed = seed
        rng = np.random.default_rng(seed)
        starts = []
        for role in self.roles:
            x, y, th = plan.robots[role].start_pose
            starts.append(world.to_world(x, y, th))
        specs = [plan.robots[r] for r in self.roles]
        self.lengths = np.array([s.length_m for s in specs])
        self.widths = np.array([s.width_m for s in specs])
        self.heights = np.full(len(specs), cfg.robot_height_m)
        self.body = Kinematics(
            starts,
            self.actuators,
            np.random.default_rng(rng.integers(2**63)),
            0.5 * np.hypot(self.lengths, self.widths),
        )
        self.network: Network[SyncMessage | RobotState] = Network(
            self.network_config, int(rng.integers(2**63))
        )
        self._footprints = Footprints(self.lengths, self.widths, self.heights)
        self._fixed_and_footprints: dict[tuple[bool, ...], FootprintsAfter] = {}
        self._last_seen: tuple[tuple[bool, ...], bytes, list[LayeredScan]] | None = None
        """(obstacles present, poses, the runtimes' scans) of the last scan without
        spectators."""
        self.contacts = ContactMonitor(self.roles, self.lengths, self.widths, self.world_state)
        ws = self.world_state
        self._height_classes = height_classes(
            np.concatenate(
                [
                    ws.walls.height_m,
                    [o.segments.height_m[0] for o in ws.obstacles if len(o.segments)],
                    ws.spectator_heights,
                    self.heights,
                ]
            )
        )
        self.offsets = np.array([float(clocks.get(r, 0.0)) for r in self.roles])
        self._offsets = self.offsets.tolist()
        """The offsets as floats (what the loop adds to true times)."""
        self.trace = Trace(self.roles)
        self.t_s = 0.0
        self.step_index = 0
        self.formation_start_s: float | None = None
        """True time of the earliest agreed start: plan time 0 of the world."""
        self.wall_time_s = 0.0
        self.workers_wall_time_s = 0.0
        self.worker_pids: list[int] = []
        """The process ids of the latest run's workers (ended when `run` returns)."""
        self.workers_from_step: int | None = None
        """The step from which the latest run's workers stepped their robots (None: it had
        none, or they never got their robots)."""
        self._clouds: list[tuple[float, int, float, LayeredScan]] = []
        self._next_scan_s = 0.0
        self.last_outputs: list[StepOutput] = []
        self.last_scan: Scan | None = None
        """The newest LIDAR scan of every robot (for a live view)."""
        self._role_index = {role: i for i, role in enumerate(self.roles)}
        self._teammates_of = [[r for r in self.roles if r != role] for role in self.roles]
        """Who a robot's broadcasts go to (never changed: the network keeps the lists)."""
        self._bind_receivers()
        self.done_reason: str | None = None
        self._pool: WorkerPool | None = None
        """The worker processes while `run` steps with them (`SimConfig.workers` > 1)."""
        self._teammate_routes: dict[int, Route] = {}

    def _bind_receivers(self) -> None:
        """The message handlers of `runtimes` (again when they were replaced)."""
        self._receivers = [
            (rt.on_sync_message, rt.on_teammate_state, off)
            for rt, off in zip(self.runtimes, self._offsets, strict=True)
        ]
        """Per robot: its runtime's message handlers and its clock offset."""
        self._to_teammates = {
            id(mates): [self._receivers[self._role_index[r]] for r in mates]
            for mates in self._teammates_of
        }
        """A list of `_teammates_of` (by identity: it lives as long as the simulation) → those
        robots' `_receivers`, in its order. A perfect network delivers every copy of a
        broadcast at once, to that very list."""

    # --- clocks -----------------------------------------------------------------------------

    def world_time(self, t_s: float) -> float:
        """Plan time of the world (events, spectators) at true time t; −inf before any start
        is agreed."""
        if self.formation_start_s is None:
            return -math.inf
        return t_s - self.formation_start_s

    # --- one control step -------------------------------------------------------------------

    def step(self) -> None:
        """Advance the simulation by one control period."""
        cfg = self.config
        t = self.t_s
        offsets = self._offsets
        wt = self.world_time(t)
        ws = self.world_state
        present = ws.present(wt)
        spectators = ws.spectator_positions(wt)
        poses = self.body.poses
        if self._pool is not None:
            outputs = self._step_with_workers(self._pool, t, poses, present, spectators)
        else:
            for i, (x, y, th) in enumerate(poses.tolist()):
                self.runtimes[i].on_pose(t + offsets[i], x, y, th)
            if t + 1e-9 >= self._next_scan_s:
                self._scan(t, poses, present, spectators)
                self._next_scan_s += self.lidar.period_s
            for i, arrival, stamp, cloud in self._due_clouds(t):
                self.runtimes[i].on_cloud(arrival, stamp, cloud)
            self._deliver_messages(t)
            outputs = [rt.step(t + offsets[i]) for i, rt in enumerate(self.runtimes)]
        roles = self.roles
        events = self.trace.events
        for i, out in enumerate(outputs):
            if out.sync_message is not None:
                self.network.broadcast(t, roles[i], self._teammates_of[i], out.sync_message)
            if out.state is not None:
                self.network.broadcast(t, roles[i], self._teammates_of[i], out.state)
            for event in out.events:
                events.append((t, roles[i], event))
        self.last_outputs = outputs
        self._note_starts()
        commands = np.array([(o.command.v_m_s, o.command.omega_rad_s) for o in outputs])
        self._record(t, outputs, commands, spectators, present)
        motion = self.body.advance(commands, cfg.control_period_s, cfg.substeps)
        t_next = t + cfg.control_period_s
        after = ws.spectator_positions(self.world_time(t_next))
        self.contacts.update(t, motion, present, spectators, after)
        self.step_index += 1
        self.t_s = round((self.step_index) * cfg.control_period_s, 9)

    def _step_with_workers(
        self,
        pool: WorkerPool,
        t: float,
        poses: FloatArray,
        present: tuple[bool, ...],
        spectators: FloatArray,
    ) -> list[StepOutput]:
        """The robots' part of `step` with workers (see `choreolang.sim.workers`): the same
        calls per robot as in-process; the outputs of all, in robot order."""
        pose_list = poses.tolist()
        scan = t + 1e-9 >= self._next_scan_s
        # A scan whose clouds arrive only later is cast while the workers step.
        later = scan and t + self.lidar.latency_s > t + 1e-9
        if scan and not later:
            self._scan(t, poses, present, spectators)
            self._next_scan_s += self.lidar.period_s
        clouds = self._due_clouds(t)
        index = self._role_index
        known = self._teammate_routes
        messages = []
        for arrival, _, msg, recipients in self.network.due_together(t):
            route = known.get(id(recipients))
            if route is None:  # some copies lost or late
                route = pool.route(index[r] for r in recipients)
            messages.append((arrival, msg, route))
        # The last slots only for the steps after which `_finished` asks whether the robots
        # have settled (a slot evaluation per robot and step otherwise; a slot asked for at
        # another time is a request of its own: `RemoteRuntime.slot_world`).
        settle_from = self._settle_from_s()
        t_next = round((self.step_index + 1) * self.config.control_period_s, 9)
        final_s = None if settle_from is None or t_next < settle_from else self.plan.duration
        own_poses, own_clouds, own_messages = pool.send_step(
            t,
            pose_list,
            [(seq, *cloud) for seq, cloud in enumerate(clouds)],
            [(seq, *message) for seq, message in enumerate(messages)],
            final_s,
        )
        if later:
            self._scan(t, poses, present, spectators)
            self._next_scan_s += self.lidar.period_s
        # This process's robots, meanwhile.
        own = pool.own
        mine, failure = step_robots(
            t,
            pool.own_runtimes,
            pool.own_offsets,
            own,
            own_poses,
            own_clouds,
            own_messages,
        )
        outputs: list[StepOutput | None] = [None] * len(self.runtimes)
        for i, out in zip(own, mine, strict=False):
            outputs[i] = out
        theirs = pool.collect(outputs)
        if failure is not None or theirs is not None:
            first = min((f for f in (failure, theirs) if f is not None), key=lambda f: f.key)
            raise first.error
        return typing.cast(list[StepOutput], outputs)

    def _scan(
        self, t: float, poses: FloatArray, present: tuple[bool, ...], spectators: FloatArray
    ) -> None:
        ws = self.world_state
        arrival = t + self.lidar.latency_s
        seen = self._last_seen
        if (
            seen is not None
            and not len(spectators)
            and seen[0] == present
            and seen[1] == poses.tobytes()  # bit for bit
        ):
            # Nothing moved since the last scan (every robot stands, the same obstacles are
            # there, nobody walks): the same scan, exactly.
            for i, cloud in enumerate(seen[2]):
                self._clouds.append((arrival, i, t, cloud))
            return
        tables = None
        if len(spectators):
            segments = Segments.concat(
                [
                    ws.static_segments(present),
                    ws.spectator_segments(spectators),
                    self._footprints.segments(poses),
                ]
            )
        else:
            fixed = self._fixed_and_footprints.get(present)
            if fixed is None:
                fixed = self._footprints.behind(ws.static_segments(present))
                self._fixed_and_footprints[present] = fixed
            segments = fixed.at(poses)
            tables = fixed.tables(self._height_classes)
        scan = cast(poses, segments, self.lidar, self._height_classes, tables)
        self.last_scan = scan
        layered = scan.layered()
        self._last_seen = None if len(spectators) else (present, poses.tobytes(), layered)
        for i, cloud in enumerate(layered):
            self._clouds.append((arrival, i, t, cloud))

    def _due_clouds(self, t: float) -> list[tuple[int, float, float, LayeredScan]]:
        """The clouds arriving by t that a LIDAR was not silent for, taken off the queue, in
        order of arrival: (robot, arrival, stamp — on the robot's clock —, scan)."""
        if not self._clouds or self._clouds[0][0] > t + 1e-9:
            return []
        due = [c for c in self._clouds if c[0] <= t + 1e-9]
        self._clouds = [c for c in self._clouds if c[0] > t + 1e-9]
        out = []
        for arrival, i, stamp, cloud in due:
            role = self.roles[i]
            if self.world_state.lidar_silent(role, self.world_time(arrival)):
                continue
            off = self._offsets[i]
            out.append((i, arrival + off, stamp + off, cloud))
        return out

    def _deliver_messages(self, t: float) -> None:
        index = self._role_index
        receivers = self._receivers
        teammates = self._to_teammates
        for arrival, _, msg, recipients in self.network.due_together(t):
            known = teammates.get(id(recipients))
            if known is None:  # some copies lost or late: one by one
                known = [receivers[index[r]] for r in recipients]
            if isinstance(msg, SyncMessage):
                for on_sync, _, off in known:
                    on_sync(arrival + off, msg)
            else:
                for _, on_state, _ in known:
                    on_state(msg)

    def _note_starts(self) -> None:
        for i, rt in enumerate(self.runtimes):
            role = rt.role
            start = rt.sync.start_s
            if start is not None and role not in self.trace.start_s:
                true_start = start - self._offsets[i]
                self.trace.start_s[role] = true_start
                if self.formation_start_s is None or true_start < self.formation_start_s:
                    self.formation_start_s = true_start

    def _record(
        self,
        t: float,
        outputs: list[StepOutput],
        commands: FloatArray,
        spectators: FloatArray,
        present: tuple[bool, ...],
    ) -> None:
        tr = self.trace
        nan3 = (math.nan, math.nan, math.nan)
        tr.t_s.append(t)
        tr.poses.append(self.body.poses.copy())
        records = [o.record for o in outputs]
        tr.slots.append([r.slot or nan3 for r in records])
        tr.plan_times.append(
            [math.nan if r.plan_time_s is None else r.plan_time_s for r in records]
        )
        tr.commands.append(commands)
        tr.modes.append([MODE_CODE[r.mode] for r in records])
        tr.blocked.append([r.blocked for r in records])
        tr.held.append([r.held for r in records])
        tr.spectators.append(spectators)
        tr.present.append(present)

    # --- the run ----------------------------------------------------------------------------

    @property
    def all_started(self) -> bool:
        """Whether every robot's start instant is known."""
        return len(self.trace.start_s) == len(self.roles)

    def _finished(self) -> bool:
        cfg = self.config
        t = self.t_s
        if not self.all_started:
            if any(rt.mode == Mode.REFUSED for rt in self.runtimes) and t > 1.0:
                waiting = [rt for rt in self.runtimes if rt.mode == Mode.WAITING]
                if not waiting:
                    self.done_reason = "refused"
                    return True
            if t >= cfg.start_timeout_s:
                self.done_reason = "did not start"
                return True
            return False
        settle_from = self._settle_from_s()
        assert settle_from is not None  # every start is known
        if t < settle_from:
            return False
        if t >= settle_from + cfg.max_overtime_s:
            self.done_reason = "overtime"
            return True
        return self._settled()

    def _settle_from_s(self) -> float | None:
        """True time from which the run ends once the robots have settled: the plan's end after
        the latest start, and `settle_s` (None until every start is known)."""
        if not self.all_started:
            return None
        end: float = max(self.trace.start_s.values()) + self.plan.duration
        return end + self.config.settle_s

    def _settled(self) -> bool:
        cfg = self.config
        for i, rt in enumerate(self.runtimes):
            if rt.mode != Mode.RUNNING:
                continue
            if abs(self.body.velocities[i, 0]) > 0.01 or abs(self.body.velocities[i, 1]) > 0.01:
                return False
            slot = rt.slot_world(self.plan.duration)
            if slot is None:
                continue
            x, y, _ = self.body.poses[i]
            if math.hypot(slot[0] - x, slot[1] - y) > cfg.settled_m:
                return False
        self.done_reason = "settled"
        return True

    def expected_duration_s(self) -> float:
        """A guess of the whole run's simulated length (for a progress bar)."""
        start = max(self.trace.start_s.values()) if self.all_started else 6.0
        return float(start + self.plan.duration + self.config.settle_s)

    def run(
        self,
        progress: ProgressCallback | None = None,
        on_step: StepCallback | None = None,
        until_s: float | None = None,
    ) -> Trace:
        """Step until the plan is done and the robots have settled (or gave up); the trace.
        `until_s`: stop earlier, at that simulated time (a benchmark of the first part of a
        run).

        With workers (`SimConfig.workers`), this process steps every robot until they have
        started, then hands them their runtimes (see `choreolang.sim.workers`).

        `wall_time_s` is the time of this loop alone; `workers_wall_time_s` that of starting
        the worker processes, of handing them their runtimes and of getting them back at the
        end (0 without).
        """
        clock = time.perf_counter
        local = self.runtimes
        began = clock()
        pool = self._start_workers()
        self.workers_wall_time_s = 0.0 if pool is None else clock() - began
        began = clock()
        excluded = 0.0
        waiting = pool  # the workers still to get their runtimes
        at_step = workers.HAND_OVER_AT_STEP
        try:
            while not self._finished() and (until_s is None or self.t_s < until_s):
                if waiting is not None and (
                    waiting.boot() if at_step is None else self.step_index >= at_step
                ):
                    pause = clock()
                    waiting.boot(wait=True)
                    self._hand_over(waiting)
                    waiting = None
                    handed = clock() - pause
                    excluded += handed
                    self.workers_wall_time_s += handed
                self.step()
                if on_step is not None or (progress is not None and self.step_index % 50 == 0):
                    pause = clock()
                    if on_step is not None:
                        on_step(self)
                    if progress is not None and self.step_index % 50 == 0:
                        progress(self.t_s, self.expected_duration_s())
                    excluded += clock() - pause
            self.wall_time_s = clock() - began - excluded
            if pool is not None:
                began = clock()
                self.runtimes = pool.finish() or self.runtimes
                self._bind_receivers()
                self.workers_wall_time_s += clock() - began
        except BaseException:
            if pool is not None:
                pool.close()
                # The runtimes this process holds: its own as they were when the run failed,
                # the workers' robots as they were handed over (if they were).
                self.runtimes = local
            raise
        finally:
            self._pool = None
        for rt in self.runtimes:
            self.trace.mode_reasons[rt.role] = rt.reason
        return self.trace

    def _start_workers(self) -> WorkerPool | None:
        """The worker processes of `SimConfig.workers`, starting (None: one process does
        all)."""
        cfg = self.config
        n = cfg.workers
        if n == "auto":
            n = auto_workers(len(self.roles), self.expected_duration_s() / cfg.control_period_s)
        groups = worker_groups(len(self.roles), n)
        self.worker_pids = []  # the latest run's (none, unless it starts some)
        self.workers_from_step = None
        if not groups:
            return None
        pool = WorkerPool(self.plan, self._shared_plan, self.roles, groups)
        self.worker_pids = pool.pids
        return pool

    def _hand_over(self, pool: WorkerPool) -> None:
        """Hand the workers their robots' runtimes: from this step on they step them, and
        `runtimes` holds a `RemoteRuntime` for each."""
        pool.hand_over(self.runtimes, self._offsets)
        self._pool = pool
        self.workers_from_step = self.step_index
        self._teammate_routes = {
            id(mates): pool.route(self._role_index[r] for r in mates)
            for mates in self._teammates_of
        }
        """`_to_teammates` for the workers: a list of `_teammates_of` (by identity) → its
        `WorkerPool.route`."""
        self.runtimes = [
            rt if remote is None else typing.cast(RobotRuntime, remote)
            for rt, remote in zip(self.runtimes, pool.remote, strict=True)
        ]

    @property
    def contact_list(self) -> list[Contact]:
        """Every contact, in time order."""
        return sorted(self.contacts.contacts, key=lambda c: c.t_s)
