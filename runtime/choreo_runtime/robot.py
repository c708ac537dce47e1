"""`RobotRuntime`: one robot's whole behaviour — plan clock, follower, safety, sync, operator.

The simulator steps many runtimes in one process at simulated time; the rospy nodes call the
same methods from callbacks with rospy time. Neither the runtime nor anything it uses reads a
clock, sleeps, or talks to a network: every input is a method call carrying its own time, and
every output comes back from a call. A runtime is not thread-safe: an adapter whose callbacks
run on several threads (rospy) must serialise its calls, e.g. with one lock around each.

Call contract (all times in seconds on this robot's clock, e.g. rospy time; poses in the
robot's world frame — `map` on a robot, the room in the simulator — as (x_m, y_m, theta_rad)):

* ``on_pose(t, x, y, theta)`` — the robot's pose at t (a TF lookup map→base_link; t is the
  transform's stamp). Call it at least once per control step; a non-finite pose counts as a
  failed lookup, and a newest pose more than 0.5 s old at a step is a fault.
* ``on_pose_failure(t, reason)`` — a lookup failed; three in a row are a fault.
* ``on_cloud(t_arrival, stamp, points_xyz)`` — a LIDAR cloud, (N, 3) float32/float64 x, y, z
  in base_link at `stamp`, received at `t_arrival`. Returns the `ObstacleReport` (stop flags,
  flattened obstacle cloud) for /stop_front, /stop_rear and /obstacles. More than 0.3 s
  between arrivals is a fault. A simulator may hand a `layered.LayeredScan` instead of the
  array: the compact form of a 2D scan extruded in layers, with the same results.
* ``on_teammate_state(msg)`` — a teammate's `RobotState` broadcast (its `t_s` is its clock,
  which the clock check keeps within 20 ms of ours).
* ``on_sync_message(t, msg)`` — a `SyncMessage` received at t (our own may come back: fine).
* ``on_operator(t, command)`` — "stop", "pause", "resume", "reset", or an `OperatorCommand`
  whose `at_s` (optional) says when the operator issued it, so that a fleet-wide pause or
  resume takes effect at the same plan instant on every robot.
* ``step(t) -> StepOutput`` — one control step, at 10 Hz or faster, with t never decreasing.
  Returns the velocity command for /nav/cmd_vel, the sync message and state broadcast to send
  (when due), and the events to speak, beep or log. Send the command every step.

Modes: ``waiting`` (network test and start sync) → ``running``; ``paused`` (operator pause;
zero velocity, the plan clock stands still); ``stopped`` (operator stop, latched); ``error``
(watchdog fault, latched); ``refused`` (the start was refused — the reason says why, e.g. a
different plan digest or being off the start slot; latched). Only ``reset`` leaves the latched
modes: before the start it begins the synchronisation afresh; after it, the robot comes back
``paused`` and ``resume`` continues the plan. The plan clock stands still whenever the robot
is not running, so a resumed robot continues from where it stopped rather than lunging after
its slot (a whole formation paused and resumed together stays in step; a robot that had a
fault alone is out of step with the others, and its operator should stop the formation).
`pause` acts on a running robot and `resume` on a paused one; otherwise they are ignored with
an `info` event. An obstacle stop is not a mode, and the robot does not fall behind: it asks
the whole formation to hold. Its `RobotState` carries `hold_from_s` = its plan time +
`hold_latency_s`, and every robot (itself too) freezes its plan clock when its plan time
reaches that instant; once the flag that stopped it is lowered it sends `resume_at_s` = now +
`hold_latency_s`, and every plan clock runs again from then (docs/runtime.md, "Formation
hold"). The robot that stopped lags its frozen slot by the latency × its speed, the others come
to rest beyond theirs by their braking distance without backing up; all of them go on together.

Anchoring: without `plan_origin` the plan is anchored at the robot's own pose when the start
is agreed (its start slot is where it stands, the thesis's way). With `plan_origin` (x, y, yaw
of the plan frame in the shared world frame) the slots are placed in that frame, and a robot
more than 0.3 m or 10° from its start slot refuses to start, saying how far off it is.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

if TYPE_CHECKING:
    from numpy.typing import NDArray

from .control import (
    STOP,
    Follower,
    LagPredictor,
    Limits,
    Reference,
    ThesisConfig,
    TrackingGains,
    VelocityCommand,
    make_controller,
)
from .geometry import (
    Pose,
    PoseHistory,
    RuntimeInputError,
    check_pose,
    check_time,
    compose,
    inverse,
    relative,
    wrap_angle,
)
from .layered import LayeredScan
from .plan import Plan
from .records import record
from .safety import (
    Announcer,
    ObstacleReport,
    RuntimeEvent,
    SafetyConfig,
    SafetyMonitor,
    SafetyState,
    TeammateFootprint,
    Watchdog,
    gate,
)
from .sync import StartSync, SyncConfig, SyncMessage, SyncPhase

NO_OBSTACLE = SafetyState()
"""The safety state of a robot without a pose (frozen: one for all)."""


class Mode:
    """The robot's modes (see the module docstring)."""

    WAITING = "waiting"
    RUNNING = "running"
    PAUSED = "paused"
    STOPPED = "stopped"
    ERROR = "error"
    REFUSED = "refused"


OPERATOR_COMMANDS = ("stop", "pause", "resume", "reset")

LANE_HORIZON_S = 3.0
"""How far ahead in plan time the stop lanes look along the planned path (`lane_curvatures`)."""
LANE_STEP_S = 0.05
"""Plan-time step of the table of lane curvatures."""


def lane_curvatures(plan: Plan, role: str, reach_m: float) -> NDArray[Any]:
    """The stop lanes' curvature (1/m) for `role` at plan times 0, `LANE_STEP_S`, ... to the
    plan's end: that of the circle tangent to the slot's heading there through where the slot
    will be once it has driven `reach_m` (the bumper plus the release distance), or
    `LANE_HORIZON_S` later — κ = 2 y / (x² + y²) of that point in the slot's frame. Through
    that point, not the slot's curvature now (ω / v): at the end of a corner the path
    straightens within the reach and at its start it tightens. 0 (straight lanes) where the
    slot turns on the spot or stands (|v| < 1 mm/s): the robot then does not advance along
    any arc. One vectorised evaluation of the plan for the whole table."""
    n = math.floor(plan.duration / LANE_STEP_S) + 1
    ahead = round(LANE_HORIZON_S / LANE_STEP_S)
    states = plan.slot_states(role, np.arange(n + ahead) * LANE_STEP_S)
    x, y, theta, v = states[:, 0], states[:, 1], states[:, 2], states[:, 3]
    run = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
    now = np.arange(n)
    end = np.minimum(np.searchsorted(run, run[:n] + reach_m), now + ahead)
    dx, dy = x[end] - x[:n], y[end] - y[:n]
    c, s = np.cos(theta[:n]), np.sin(theta[:n])
    along, side = c * dx + s * dy, c * dy - s * dx
    d2 = along * along + side * side
    ok = (d2 > 1e-6) & (np.abs(v[:n]) >= 1e-3)
    kappa: NDArray[Any] = np.where(ok, 2.0 * side / np.where(ok, d2, 1.0), 0.0)
    return kappa


def lane_curvature_at(kappas: Sequence[float], plan_time_s: float) -> float:
    """The stop lanes' curvature at plan time `plan_time_s` from a table of `lane_curvatures`
    (a list for speed; the nearest entry, the first or last beyond its ends)."""
    k = round(plan_time_s / LANE_STEP_S)
    return float(kappas[0 if k < 0 else min(k, len(kappas) - 1)])


def lane_reach_m(safety: SafetyMonitor) -> float:
    """How far ahead of its centre a robot's stop lanes matter (for `lane_curvatures`): the
    front bumper plus the release distance at the model's top speed."""
    return (
        0.5 * safety.length_m
        + safety.limit_front(safety.v_max_m_s)
        + safety.config.release_margin_m
    )


@dataclass(frozen=True)
class OperatorCommand:
    """An operator's command; `at_s` is when it was issued (robot clock), default: on arrival."""

    kind: str
    at_s: Optional[float] = None


@dataclass(frozen=True)
class RobotState:
    """The state a robot broadcasts at 10 Hz; teammates use `on_plan` for the masking rule."""

    role: str
    t_s: float
    pose: Optional[Pose]
    plan_time_s: Optional[float]
    """None before the start is agreed; negative while counting down to it."""
    on_plan: bool
    """The robot's footprint is within `on_plan_tolerance_m` of its slot's, and it is running,
    paused or standing on its start slot with the start agreed."""
    safety: str
    """`SafetyState.label`: clear, stop_front, stop_rear or stop_both."""
    mode: str
    reason: Optional[str] = None
    """Why the robot is in error, stopped or refusing; None otherwise."""
    plan_pose: Optional[Pose] = None
    """`pose` expressed in the plan frame (comparable between robots whatever their world
    frames); None before the plan is anchored."""
    pose_t_s: Optional[float] = None
    """When `pose` was measured (sender's clock: its TF stamp); None: at `t_s`."""
    hold_from_s: Optional[float] = None
    """The sender's latest formation hold (see `RobotRuntime`): the plan time at which the
    whole formation freezes its plan clock because the sender stopped for an obstacle; None:
    it never asked for one."""
    resume_at_s: Optional[float] = None
    """When that hold ends (sender's clock): every plan clock runs again from this instant;
    None while the sender still holds."""

    _checked: ClassVar[Optional[Tuple[float, Optional[float]]]] = None
    """(t_s, pose_t_s or t_s — None without `plan_pose`) as `checked_times` found them valid,
    set on the instance by the first recipient that checked them (a class variable: not a
    field). A broadcast reaches every teammate as one immutable object: what was valid for
    one recipient is valid for all, so the others need not check again."""

    def checked_times(self) -> Tuple[float, Optional[float]]:
        """(t_s, the time of `plan_pose` — None without one) as floats, every time of the
        state checked finite (RuntimeInputError naming the first that is not); remembered
        on the state once they are valid."""
        checked = self._checked
        if checked is None:
            t_s = check_time("teammate state t_s", self.t_s)
            if self.hold_from_s is not None:
                check_time("teammate state hold_from_s", self.hold_from_s)
            if self.resume_at_s is not None:
                check_time("teammate state resume_at_s", self.resume_at_s)
            pose_t: Optional[float] = None
            if self.plan_pose is not None:
                pose_t = t_s if self.pose_t_s is None else check_time("pose_t_s", self.pose_t_s)
            checked = (t_s, pose_t)
            object.__setattr__(self, "_checked", checked)
        return checked


@record
class StepRecord:
    """Everything about one control step, for the run log."""

    t_s: float
    plan_time_s: Optional[float]
    mode: str
    slot: Optional[Pose]
    """The slot's pose in the world frame at the pose's time, None before anchoring."""
    pose: Optional[Pose]
    desired: VelocityCommand
    """What the follower asked for, before the stop flags."""
    command: VelocityCommand
    """What was sent."""
    safety: SafetyState
    blocked: bool
    """An obstacle held the robot back this step."""
    events: Tuple[RuntimeEvent, ...]
    held: bool = False
    """The plan clock stood still for a formation hold (the robot's own or a teammate's)."""


@record
class StepOutput:
    """What `step` hands back: publish `command` (every step), `sync_message` and `state` when
    they are not None, and speak/beep/log `events`."""

    t_s: float
    command: VelocityCommand
    sync_message: Optional[SyncMessage]
    state: Optional[RobotState]
    events: Tuple[RuntimeEvent, ...]
    record: StepRecord


@dataclass(frozen=True)
class RuntimeConfig:
    """Everything tunable about a robot's runtime (defaults follow the thesis and design §5)."""

    control_period_s: float = 0.1
    """The nominal step period; feed-forward looks half of it ahead."""
    actuator_lag_s: float = 0.0
    """Time constant (s) of the robot's first-order actuator lag, as far as it is known; 0:
    the drive executes commands at once. With a lag the follower compares the pose predicted
    this far ahead from the commands already sent with the slot this far ahead, and takes the
    feed-forward this far (plus half a period) ahead — see `control.LagPredictor`."""
    state_period_s: float = 0.1
    """State broadcast period (10 Hz)."""
    plan_origin_tolerance_m: float = 0.3
    plan_origin_tolerance_rad: float = math.radians(10.0)
    on_plan_tolerance_m: float = 0.3
    """How far (position error plus half-diagonal × heading error) a robot's footprint may be
    from its slot's and still report being on plan."""
    hold_latency_s: float = 0.3
    """How far ahead a formation hold is announced: a robot that stops for an obstacle at plan
    time P asks every robot to freeze its plan clock at plan time P + this, and when its way
    is clear to run it again this long after (robot time). It must cover the state
    broadcast's period and the network's delay, so that the others hear of it in time; it is
    the announcing robot's own value, carried in its broadcast, so robots need not agree on
    it."""
    keep_record: bool = True
    """Keep every `StepRecord` in `RobotRuntime.run_record` (adapters may log and drop them)."""
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    sync: SyncConfig = field(default_factory=SyncConfig)
    tracking: TrackingGains = field(default_factory=TrackingGains)
    thesis: ThesisConfig = field(default_factory=ThesisConfig)


class PlanClock:
    """Plan time as a function of the robot's clock: starts at the agreed instant, stands still
    while the robot is not running. Kept as breakpoints so that past instants (a scan's stamp)
    get the plan time they had."""

    def __init__(self) -> None:
        self.start_s: Optional[float] = None
        self._breaks: List[Tuple[float, float, bool]] = []  # (robot time, plan time, running)

    def start(self, start_s: float, running: bool = True) -> None:
        """Plan time 0 at `start_s`."""
        self.start_s = start_s
        self._breaks = [(start_s, 0.0, running)]

    @property
    def running(self) -> bool:
        """Whether plan time advances now."""
        return bool(self._breaks) and self._breaks[-1][2]

    def _clamp(self, t_s: float) -> float:
        return max(t_s, self._breaks[-1][0])

    def freeze(self, t_s: float) -> None:
        """Stop the plan clock at `t_s` (not before its last change)."""
        if self.running:
            t_s = self._clamp(t_s)
            self._breaks.append((t_s, self.time_at(t_s), False))

    def run(self, t_s: float) -> None:
        """Let the plan clock run again from `t_s`."""
        if self._breaks and not self.running:
            t_s = self._clamp(t_s)
            self._breaks.append((t_s, self._breaks[-1][1], True))

    def time_at(self, t_s: float) -> float:
        """Plan time at robot time t_s (negative before the start: the countdown)."""
        if not self._breaks:
            raise ValueError("the plan clock has not started")
        if t_s < self._breaks[0][0]:
            return t_s - self._breaks[0][0]
        for bt, bp, running in reversed(self._breaks):
            if t_s >= bt:
                return bp + (t_s - bt) if running else bp
        return 0.0  # unreachable: the first break is the start


def _parse_operator(t_s: float, command: Union[str, OperatorCommand]) -> OperatorCommand:
    if isinstance(command, str):
        command = OperatorCommand(command)
    if not isinstance(command, OperatorCommand):
        raise RuntimeInputError(
            "operator command must be a string or OperatorCommand, got {}".format(
                type(command).__name__
            )
        )
    if command.kind not in OPERATOR_COMMANDS:
        raise RuntimeInputError(
            "unknown operator command {!r}: expected one of {}".format(
                command.kind, ", ".join(OPERATOR_COMMANDS)
            )
        )
    at = t_s if command.at_s is None else min(check_time("operator at_s", command.at_s), t_s)
    return OperatorCommand(command.kind, at)


SLEEP_FACTOR = 1.5
"""How much faster than their top speeds two robots are taken to close the gap between
them when `RobotRuntime._teammate_footprints` decides for how long to leave a far teammate
out."""
IGNORED_WITHIN_S = 0.2
"""An on-plan teammate is ignored (its footprint masks the cloud's points) only when the
broadcast it is placed from lies this near the cloud's stamp (clock uncertainty included):
its footprint grows by speed × that time, and a wider one would hide a person standing next
to it (0.63 m at 0.4 s for a husky at 0.7 m/s). Farther, it is placed as off plan: an
obstacle in the narrow lanes — the safe side, at a price: robots that a plan keeps closer than
the lanes' 0.15 m side margin stop for each other when broadcasts are lost. Broadcasts come
every 0.1 s: with a 0.3 s old cloud those sent after the stamp have arrived, and two lost in
a row stay within it; with fresher clouds the nearest is often the one before the stamp, and
two lost already exceed it."""
SLEEP_SLACK_M = 0.5
"""How much nearer than its distance a far teammate is taken to be when `RobotRuntime.
_teammate_footprints` decides for how long to leave it out (for noise in the poses and the
spacing of its broadcasts)."""


class RobotRuntime:
    """One robot executing its role of a plan (see the module docstring for the contract)."""

    def __init__(
        self,
        plan: Plan,
        role: str,
        controller: str = "tracking",
        plan_origin: Optional[Sequence[float]] = None,
        config: Optional[RuntimeConfig] = None,
    ) -> None:
        if role not in plan.roles:
            raise ValueError(
                "role {!r} is not in the plan (roles: {})".format(role, ", ".join(plan.roles))
            )
        self.plan = plan
        self.role = role
        self.config = config or RuntimeConfig()
        self.spec = plan.robots[role]
        self.limits = Limits.of(self.spec)
        latency = self.config.hold_latency_s
        if not (math.isfinite(latency) and latency >= 0.0):
            raise ValueError("hold_latency_s must be a number ≥ 0, got {!r}".format(latency))
        self.follower: Follower = make_controller(
            controller, self.limits, self.config.tracking, self.config.thesis
        )
        self.plan_origin: Optional[Pose] = (
            None if plan_origin is None else check_pose("plan_origin", *plan_origin)
        )
        cfg = self.config.safety
        self.safety = SafetyMonitor.of(self.spec, cfg)
        self._lane_reach_m = lane_reach_m(self.safety)
        """How far ahead the stop lanes matter: the bumper plus the release distance."""
        self._lane_kappas: Optional[List[float]] = None
        """`lane_curvatures` every `LANE_STEP_S` of plan time, made on first use (a list:
        one element is read per step, which a list gives faster than an array)."""
        self.watchdog = Watchdog(cfg.lidar_timeout_s, cfg.max_pose_failures, cfg.pose_timeout_s)
        self.announcer = Announcer(cfg.beep_period_s)
        self.lag = LagPredictor(self.config.actuator_lag_s)
        self.history = PoseHistory()
        self.clock = PlanClock()
        self.sync = self._new_sync()
        self.mode = Mode.WAITING
        self._reason: Optional[str] = None
        self.anchor: Optional[Pose] = None
        """World pose of the plan frame, once known."""
        self.run_record: List[StepRecord] = []
        self.last_report: Optional[ObstacleReport] = None
        self._teammates: Dict[str, RobotState] = {}
        self._mate_holds: Dict[str, RobotState] = {}
        """The teammates in `_teammates` whose latest state carries a hold (the formation
        hold looks at these every step; a large fleet has many teammates and few holds)."""
        self._mate_poses: Dict[str, PoseHistory] = {}
        """role → its broadcast poses in the plan frame, by their stamps in our clock."""
        self._pending: List[RuntimeEvent] = []
        self._last_command = STOP
        self._last_step_s: Optional[float] = None
        self._last_state_s: Optional[float] = None
        self._events_done_to: Optional[float] = None
        self._hold: Optional[Tuple[float, Optional[float]]] = None
        """Our latest formation hold: (plan time it freezes at, our clock time it ends, None
        while it lasts)."""
        self._hold_front = True
        """Whether our hold waits for `stop_front` (else `stop_rear`) to be lowered."""
        self._event_times = [event.t_s for event in plan.events]  # in time order
        half_l, half_w = 0.5 * self.spec.length_m, 0.5 * self.spec.width_m
        self._half_diagonal_m = math.hypot(half_l, half_w)
        # Teammates reported (in the plan frame) farther than this cannot reach the crop
        # square: their slots need no evaluation (a large fleet has many of them). The 1 m
        # covers the age of the report and the difference between two robots' anchors.
        reach = cfg.crop_half_size_m * math.sqrt(2.0) + 1.0
        self._mate_reach: Dict[str, Tuple[float, float, float]] = {}
        """role → (length_m, width_m, squared reach distance)."""
        self._mate_motion: Dict[str, Tuple[float, float]] = {}
        """role → (top speed, top acceleration) of any point of its footprint."""
        self._mate_asleep: Dict[str, Tuple[float, float, Pose]] = {}
        """role → (stamp from, stamp until, anchor) of a far teammate's scans to leave it
        out of (`_teammate_footprints`)."""
        for mate in plan.roles:
            spec = plan.robots[mate]
            radius = 0.5 * math.hypot(spec.length_m, spec.width_m)
            far = reach + radius
            self._mate_reach[mate] = (spec.length_m, spec.width_m, far * far)
            self._mate_motion[mate] = (
                spec.v_max_m_s + radius * spec.w_max_rad_s,
                spec.a_max_m_s2 + radius * spec.alpha_max_rad_s2,
            )

        self._mate_v_max = {mate: plan.robots[mate].v_max_m_s for mate in plan.roles}

    def _new_sync(self) -> StartSync:
        return StartSync(self.role, self.plan.roles, self.plan.digest, self.config.sync)

    # --- inputs ---------------------------------------------------------------------------

    def on_pose(self, t: float, x: float, y: float, theta: float) -> None:
        """The robot's pose at `t` in the world frame (a successful TF lookup)."""
        t = check_time("pose time", t)
        try:
            numbers = (float(x), float(y), float(theta))
        except (TypeError, ValueError):
            raise RuntimeInputError(
                "pose must be three numbers (x_m, y_m, theta_rad), got {!r}".format((x, y, theta))
            ) from None
        if not (
            math.isfinite(numbers[0]) and math.isfinite(numbers[1]) and math.isfinite(numbers[2])
        ):
            self.on_pose_failure(t, "non-finite pose {!r}".format(numbers))
            return
        self.history.add(t, (numbers[0], numbers[1], wrap_angle(numbers[2])))
        self.watchdog.pose_ok()

    def on_pose_failure(self, t: float, reason: str = "") -> None:
        """A failed pose lookup at `t` (e.g. a tf2 exception's text)."""
        t = check_time("pose failure time", t)
        fault = self.watchdog.pose_failed(reason)
        if fault is not None:
            self._fault(t, fault)

    def on_cloud(
        self, t_arrival: float, stamp: float, points_xyz: Union[NDArray[Any], LayeredScan]
    ) -> ObstacleReport:
        """A LIDAR cloud in base_link at `stamp`, received at `t_arrival` (or a `LayeredScan`
        standing for one); the detection result."""
        t_arrival = check_time("cloud arrival time", t_arrival)
        stamp = check_time("cloud stamp", stamp)
        self.watchdog.cloud_arrived(t_arrival)
        # Without any pose yet the cloud stays robot-relative (nothing to shift it by).
        pose_then = self.history.at(stamp)
        pose_now = self.history.at(t_arrival)
        report = self.safety.process_cloud(
            t_arrival,
            stamp,
            points_xyz,
            pose_then,
            pose_now,
            self._teammate_footprints(stamp, t_arrival, pose_then),
        )
        self.last_report = report
        return report

    def on_teammate_state(self, msg: RobotState) -> None:
        """A teammate's state broadcast (ours, looped back, and strangers' are ignored)."""
        if not isinstance(msg, RobotState):
            raise RuntimeInputError(
                "teammate state must be a RobotState, got {}".format(type(msg).__name__)
            )
        role = msg.role
        if role == self.role or role not in self._mate_reach:  # every plan role
            return
        checked = msg._checked  # every time checked before anything is kept
        t_s, pose_t = msg.checked_times() if checked is None else checked
        known = self._teammates.get(role)
        if known is None or t_s >= known.t_s:
            self._teammates[role] = msg
            if msg.hold_from_s is not None:
                self._mate_holds[role] = msg
            elif known is not None and known.hold_from_s is not None:
                del self._mate_holds[role]
        if pose_t is not None:
            history = self._mate_poses.get(role)
            if history is None:
                radius = 0.5 * math.hypot(*self._mate_reach[role][:2])
                history = self._mate_poses[role] = PoseHistory(1.0, radius)
            history.add(pose_t, msg.plan_pose)

    def on_sync_message(self, t: float, msg: SyncMessage) -> None:
        """A sync message received at `t`."""
        self.sync.on_message(t, msg)

    def on_operator(self, t: float, command: Union[str, OperatorCommand]) -> None:
        """An operator command received at `t`: stop, pause, resume or reset."""
        t = check_time("operator command time", t)
        cmd = _parse_operator(t, command)
        at = cmd.at_s if cmd.at_s is not None else t
        kind = cmd.kind
        if kind == "stop":
            if self.mode in (Mode.ERROR, Mode.STOPPED):
                return
            self.clock.freeze(at)
            if self.mode == Mode.WAITING:
                self.sync.refuse("stopped by the operator")
            self.mode = Mode.STOPPED
            self._reason = "stopped by the operator"
            self._info(t, "operator stop", "operator")
        elif kind == "pause":
            if self.mode != Mode.RUNNING:
                self._info(t, "pause ignored: the robot is {}".format(self.mode), "operator")
                return
            self.clock.freeze(at)
            self.mode = Mode.PAUSED
            self._info(t, "paused", "operator")
        elif kind == "resume":
            if self.mode != Mode.PAUSED:
                self._info(t, "resume ignored: the robot is {}".format(self.mode), "operator")
                return
            self.clock.run(at)
            self.mode = Mode.RUNNING
            self._info(t, "resumed", "operator")
        else:
            self._reset(t)

    def _reset(self, t: float) -> None:
        if self.mode not in (Mode.ERROR, Mode.STOPPED, Mode.REFUSED):
            self._info(t, "reset ignored: the robot is {}".format(self.mode), "operator")
            return
        self.watchdog.reset(t)
        self.safety.clear()
        self.follower.reset()
        self.lag.reset()
        self._reason = None
        if self.clock.start_s is not None:
            self.mode = Mode.PAUSED
            self._info(t, "reset: paused, resume to continue the plan", "operator")
        else:
            self.sync = self._new_sync()
            self.anchor = None
            self.mode = Mode.WAITING
            self._info(t, "reset: synchronising afresh", "operator")

    def _fault(self, t: float, reason: str) -> None:
        if self.mode == Mode.ERROR:
            return
        self.clock.freeze(t)
        if self.mode == Mode.WAITING:
            self.sync.refuse("error: {}".format(reason))
        self.mode = Mode.ERROR
        self._reason = reason
        self._pending.append(RuntimeEvent(t, "error", reason, "watchdog"))

    def _info(self, t: float, text: str, source: str) -> None:
        self._pending.append(RuntimeEvent(t, "info", text, source))

    # --- derived state --------------------------------------------------------------------

    @property
    def reason(self) -> Optional[str]:
        """Why the robot is in error, stopped or refusing (None otherwise)."""
        if self.mode == Mode.REFUSED:
            return self.sync.refusal or self._reason
        return self._reason

    @property
    def started(self) -> bool:
        """Whether the plan clock has started."""
        return self.clock.start_s is not None

    def plan_time(self, t: float) -> Optional[float]:
        """Plan time at robot time t; None before the start is agreed."""
        if self.clock.start_s is not None:
            return self.clock.time_at(t)
        if self.sync.start_s is not None:
            return t - self.sync.start_s
        return None

    def slot_world(self, plan_time_s: float, role: Optional[str] = None) -> Optional[Pose]:
        """The slot of `role` (default: ours) at a plan time, in our world frame (clamped to
        the plan's span); None before the plan is anchored."""
        if self.anchor is None:
            return None
        pt = min(max(plan_time_s, 0.0), self.plan.duration)
        return compose(self.anchor, self.plan.slot_pose(role or self.role, pt))

    def _start_offset(self, pose: Pose) -> Tuple[float, float]:
        """(distance_m, heading_rad) of `pose` from our start slot placed at `plan_origin`."""
        assert self.plan_origin is not None
        start = compose(self.plan_origin, self.spec.start_pose)
        dx, dy, dth = relative(start, pose)
        return math.hypot(dx, dy), abs(dth)

    def _off_start(self, pose: Pose) -> Optional[str]:
        distance, heading = self._start_offset(pose)
        cfg = self.config
        if distance > cfg.plan_origin_tolerance_m or heading > cfg.plan_origin_tolerance_rad:
            return (
                "{} is {:.2f} m and {:.0f}° from its start slot (limits {:.2f} m, {:.0f}°)".format(
                    self.role,
                    distance,
                    math.degrees(heading),
                    cfg.plan_origin_tolerance_m,
                    math.degrees(cfg.plan_origin_tolerance_rad),
                )
            )
        return None

    def _on_plan(self, pose: Optional[Pose], slot: Optional[Pose]) -> bool:
        if pose is None or slot is None:
            return False
        if self.mode not in (Mode.RUNNING, Mode.PAUSED, Mode.WAITING):
            return False
        dx, dy, dth = relative(slot, pose)
        displacement = math.hypot(dx, dy) + self._half_diagonal_m * abs(dth)
        return displacement <= self.config.on_plan_tolerance_m

    def _teammate_footprints(
        self, stamp: float, t_arrival: float, here: Optional[Pose]
    ) -> List[TeammateFootprint]:
        """Where the teammates were at `stamp`, from their pose broadcasts, whatever their
        mode; `here` is our pose at the stamp. Each teammate's broadcast nearest to the stamp
        is taken (in the teammate's clock, by the offset the clock check measured) and its
        footprint grown by how far the teammate can have moved in the time between: that
        time, plus the clock estimate's uncertainty, × the speed of its footprint around the
        broadcast (plus what its acceleration limits add over that time, at most its top
        speed). A teammate none of whose broadcasts lies within `teammate_state_timeout_s`
        of the stamp (the clock estimate's uncertainty included) is not placed: it is an
        obstacle like any other. The test is on the stamp, the time the cloud shows, not
        on the cloud's arrival (`t_arrival`): on a lossy, jittery network the newest
        broadcast is often 0.2–0.4 s old when a 0.3 s old cloud arrives, and a teammate the
        scan saw next to us, its points taken for a person walking, stopped us (Listing 7.2
        stopped twice a run on 20 % loss and 200 ms jitter). But a teammate whose newest
        broadcast is that old at the arrival, or placed from a broadcast more than
        `IGNORED_WITHIN_S` from the stamp, is placed as off plan, whatever it said: an
        obstacle in the narrow lanes, never ignored (it may have left its slot since; and an
        ignored footprint grown that much would hide a person standing next to it) —, and
        grown by its own speed around the broadcast × the time between, not by what its
        acceleration could add: the points it masks from the walking test (an off-plan
        teammate's never walk) stay close to where it drives, and a person walking in
        beside it still gets the wide lanes.

        Only teammates that can reach the crop square are placed, and a far one is not even
        looked at again for a while: its centre found `gap` farther than that reach (less
        `SLEEP_SLACK_M`), it is left out of the scans of the next gap / (`SLEEP_FACTOR` ×
        (its top speed + ours)) seconds, less than both robots need to close the gap. So the
        work per scan grows with the teammates near the robot, not with the fleet (and the
        speed around a broadcast, `PoseHistory.rate`, is only worked out for a teammate
        placed). A robot whose poses jump farther than its top speed allows may thus be left
        out where the full test would have placed it: then its points stay obstacles — the
        safe side."""
        if self.anchor is None or not self._teammates:
            return []
        anchor = self.anchor
        cfg = self.config
        timeout = cfg.safety.teammate_state_timeout_s
        here_plan = None if here is None else relative(anchor, here)
        out = []
        asleep = self._mate_asleep
        mate_poses = self._mate_poses
        mate_reach = self._mate_reach
        clock_estimate = self.sync.clock_estimate
        for role, state in self._teammates.items():
            nap = asleep.get(role)
            if nap is not None and nap[0] <= stamp < nap[1] and nap[2] is anchor:
                continue
            history = mate_poses.get(role)
            if history is None:
                continue
            estimate = clock_estimate(role)
            if estimate is None:
                offset, clock_error = 0.0, cfg.sync.clock_tolerance_s
            else:
                offset, clock_error = estimate.offset_s, estimate.uncertainty_s
            at = stamp + offset
            nearest = history.nearest(at)
            if nearest is None:
                continue
            t_b, plan_pose, sample = nearest
            dt = abs(at - t_b) + clock_error
            if dt > timeout:
                continue
            length_m, width_m, far_sq = mate_reach[role]
            if here_plan is not None:
                px, py = plan_pose[0] - here_plan[0], plan_pose[1] - here_plan[1]
                far = px * px + py * py
                if far > far_sq:
                    gap = math.sqrt(far) - math.sqrt(far_sq) - SLEEP_SLACK_M
                    if gap > 0.0:
                        closing = SLEEP_FACTOR * (self._mate_v_max[role] + self.spec.v_max_m_s)
                        asleep[role] = (stamp, stamp + gap / closing, anchor)
                    continue
            top, accel = self._mate_motion[role]
            rate = history.rate(sample)
            on_plan = (
                state.on_plan
                and dt <= IGNORED_WITHIN_S
                and state.t_s >= t_arrival + offset - timeout
            )
            if rate is None:
                speed = top
            elif on_plan:
                speed = min(top, rate + accel * dt)
            else:
                speed = min(top, rate)
            pose = compose(anchor, plan_pose)
            out.append(TeammateFootprint(role, pose, length_m, width_m, speed * dt, on_plan))
        return out

    # --- the control step -----------------------------------------------------------------

    def step(self, t: float) -> StepOutput:
        """One control step at `t` (see the module docstring)."""
        t = check_time("step time", t)
        if self._last_step_s is not None and t < self._last_step_s:
            raise RuntimeInputError(
                "step time went backwards: {!r} after {!r}".format(t, self._last_step_s)
            )
        self._last_step_s = t
        latest = self.history.latest
        fault = self.watchdog.check(t, None if latest is None else latest[0])
        if fault is not None:
            self._fault(t, fault)
        pose_t, pose = latest if latest is not None else (t, None)

        sync_message = self._synchronise(t, pose)
        held = self._formation_hold(t)

        # The clock changes only above (start, hold): this is plan time for the whole step.
        plan_time = self.plan_time(t)
        slot: Optional[Pose] = None
        if self.anchor is not None:
            pose_plan_time = plan_time if pose_t == t else self.plan_time(pose_t)
            slot = self.slot_world(pose_plan_time or 0.0)
        running = self.mode == Mode.RUNNING
        desired = STOP
        if running and pose is not None and slot is not None:
            assert plan_time is not None  # running: the clock has started
            desired = self._follow(t, pose_t, pose, slot, plan_time)

        safety_state = NO_OBSTACLE
        if pose is not None:
            v_meas = self.history.speed(pose_t) or 0.0
            last_v = self._last_command.v_m_s
            v_now = last_v if abs(last_v) >= abs(v_meas) else v_meas
            safety_state = self.safety.assess(pose, v_now, t, self._path_curvature(plan_time))
        command, blocked = gate(desired, safety_state)
        if not running:
            command, blocked = STOP, False
        self._update_hold(t, desired, blocked, safety_state)
        events = self._pending
        self._pending = []
        events.extend(self.announcer.update(t, blocked))
        if running:
            assert plan_time is not None
            events.extend(self._plan_events(t, plan_time))
        self._last_command = command
        self.lag.sent(t, command)

        state = None
        due = (
            self._last_state_s is None or t - self._last_state_s >= 0.9 * self.config.state_period_s
        )
        if due:
            self._last_state_s = t
            state = RobotState(
                self.role,
                t,
                pose,
                plan_time,
                self._on_plan(pose, slot),
                safety_state.label,
                self.mode,
                self.reason,
                None if pose is None or self.anchor is None else relative(self.anchor, pose),
                None if pose is None else pose_t,
                None if self._hold is None else self._hold[0],
                None if self._hold is None else self._hold[1],
            )
        said = tuple(events)
        record = StepRecord(
            t, plan_time, self.mode, slot, pose, desired, command, safety_state, blocked, said, held
        )
        if self.config.keep_record:
            self.run_record.append(record)
        return StepOutput(t, command, sync_message, state, said, record)

    def _path_curvature(self, plan_time: Optional[float]) -> float:
        """Curvature (1/m) of the path the robot is about to drive, for the stop lanes (see
        `lane_curvatures`), at plan time (frozen in a formation hold: the path it will go on
        along); 0 — straight lanes — unless running."""
        if self.mode != Mode.RUNNING or plan_time is None:
            return 0.0
        kappas = self._lane_kappas
        if kappas is None:
            kappas = lane_curvatures(self.plan, self.role, self._lane_reach_m).tolist()
            self._lane_kappas = kappas
        return lane_curvature_at(kappas, plan_time)

    # --- the formation hold ---------------------------------------------------------------

    def _hold_episodes(self) -> List[Tuple[float, Optional[float]]]:
        """Every known hold, ours and the teammates' latest: (plan time it freezes at, our
        clock time it ends or None while it lasts)."""
        out = [] if self._hold is None else [self._hold]
        for role, state in self._mate_holds.items():
            assert state.hold_from_s is not None
            resume = state.resume_at_s
            if resume is not None:
                estimate = self.sync.clock_estimate(role)
                resume -= 0.0 if estimate is None else estimate.offset_s
            out.append((state.hold_from_s, resume))
        return out

    def _formation_hold(self, t: float) -> bool:
        """Freeze or run the plan clock for the formation holds known at `t`; whether it is
        held now. A hold holds from the instant plan time reaches its plan time until its end
        (robot time); the clock runs only while no hold holds. A hold heard of after its plan
        time passed by more than a control period freezes the clock at once (the robot is then
        that much ahead of the others); a resume is applied at its instant, so a robot that
        heard of it late jumps to where the others are (by the lateness × the slot's speed)."""
        if self.mode != Mode.RUNNING or self.clock.start_s is None:
            return False
        clock = self.clock
        if self._hold is None and not self._mate_holds:
            return not clock.running  # no hold known (`_hold_episodes` would be empty)
        episodes = self._hold_episodes()
        eps = 1e-9
        pt = clock.time_at(t)
        if clock.running:
            due = [h for h, r in episodes if h <= pt + eps and (r is None or r > t + eps)]
            if not due:
                return False
            late = pt - min(due)
            if late > self.config.control_period_s + eps:
                clock.freeze(t)
            else:
                clock.freeze(t - max(late, 0.0))
            self._info(t, "formation hold at plan time {:.2f}".format(clock.time_at(t)), "hold")
            return True
        holding = [(h, r) for h, r in episodes if h <= pt + eps]
        if any(r is None or r > t + eps for _, r in holding):
            return True
        ends = [r for _, r in holding if r is not None]
        clock.run(max(ends) if ends else t)
        self._info(t, "formation hold ended", "hold")
        return False

    def _update_hold(
        self, t: float, desired: VelocityCommand, blocked: bool, safety: SafetyState
    ) -> None:
        """Begin our hold when a stop flag holds us back, end it when that flag is lowered."""
        hold = self._hold
        latency = self.config.hold_latency_s
        lasting = hold is not None and (hold[1] is None or hold[1] > t)
        if blocked and self.mode == Mode.RUNNING:
            self._hold_front = desired.v_m_s > 0.0
            if hold is not None and lasting:
                if hold[1] is not None:
                    self._hold = (hold[0], None)  # blocked again before the resume: go on
            elif self.clock.running:
                self._hold = (self.clock.time_at(t) + latency, None)
            else:
                # Blocked while the formation already holds for someone else: hold from
                # where the clocks stand, so that they do not run between the two holds.
                self._hold = (self.clock.time_at(t), None)
            return
        raised = safety.stop_front if self._hold_front else safety.stop_rear
        if hold is not None and hold[1] is None and not raised:
            self._hold = (hold[0], t + latency)

    def _synchronise(self, t: float, pose: Optional[Pose]) -> Optional[SyncMessage]:
        """Advance the start synchronisation; start the plan clock when the instant comes."""
        sync = self.sync
        if sync.finished and self.mode != Mode.WAITING:
            return None  # every robot has started, we too: nothing left to advance or send
        hold: Optional[str] = None
        if pose is None:
            hold = "no pose yet"
        elif self.watchdog.last_cloud_arrival_s is None:
            hold = "no LIDAR cloud yet"
        elif self.plan_origin is not None and sync.phase == SyncPhase.NETWORK_TEST:
            off = self._off_start(pose)
            if off is not None:
                if sync.waiting_for:
                    hold = off  # the operator may still move it before the others are heard
                else:
                    sync.refuse(off)
        message = sync.poll(t, hold)
        if self.mode == Mode.WAITING:
            if sync.phase in (SyncPhase.AGREED, SyncPhase.STARTED) and self.anchor is None:
                self.anchor = self._anchor_at(pose)
            if sync.phase == SyncPhase.STARTED:
                assert sync.start_s is not None
                self.clock.start(sync.start_s)
                self.mode = Mode.RUNNING
                self._info(t, "started (start instant {:.3f})".format(sync.start_s), "sync")
            elif sync.phase == SyncPhase.REFUSED:
                self.mode = Mode.REFUSED
                self._pending.append(
                    RuntimeEvent(t, "error", sync.refusal or "start refused", "sync")
                )
        return message

    def _anchor_at(self, pose: Optional[Pose]) -> Pose:
        if self.plan_origin is not None:
            return self.plan_origin
        assert pose is not None  # a robot never proposes without a pose
        return compose(pose, inverse(self.spec.start_pose))

    def _follow(
        self, t: float, pose_t: float, pose: Pose, slot: Pose, pt_now: float
    ) -> VelocityCommand:
        """The follower's command towards `slot` (the slot at the pose's time, `pose_t`);
        `pt_now` is plan time at `t`."""
        force = (0.0, 0.0)
        if self.follower.name == "thesis":
            force = self.safety.force(pose)  # the obstacles push where the robot is
        ahead = 0.0
        running = self.clock.running  # nothing here changes the clock
        # The thesis follower stays the thesis's: a baseline without lag compensation.
        lag = self.lag.lag_s if running and self.follower.name == "tracking" else 0.0
        if lag > 0.0:
            # What is commanded now shows about `lag` later: compare where the commands in
            # flight will have taken the robot with where its slot will be then.
            self.lag.advance(t)
            pose = self.lag.predict(pose)
            ahead = lag
            lagged = self.slot_world(self.clock.time_at(pose_t) + lag)
            assert lagged is not None  # the plan is anchored: `slot` exists
            slot = lagged
        if running:
            ahead += 0.5 * self.config.control_period_s
        preview = min(max(pt_now + ahead, 0.0), self.plan.duration)
        v_r, w_r = self.plan.slot_twist(self.role, preview)
        if running:
            return self.follower.command(
                t, pose, Reference(slot, v_r, w_r), self._last_command, force
            )
        # A formation hold: the slot stands. A robot that was driving with it comes to rest
        # within its limits, beyond the slot by its braking distance: it does not back up to
        # it (the others do not either, so the formation keeps its shape), and the slot
        # reaches it again once the plan goes on.
        command = self.follower.command(
            t, pose, Reference(slot, 0.0, 0.0), self._last_command, force
        )
        if v_r * command.v_m_s < 0.0:
            command = VelocityCommand(0.0, command.omega_rad_s)
        return command

    def _plan_events(self, t: float, now: float) -> List[RuntimeEvent]:
        """The plan's `say` events for our role whose time has come by plan time `now` (at
        `t`, running)."""
        since = self._events_done_to
        if since is None:
            since = -1.0  # events at plan time 0 are due at the start
        if now <= since:
            return []
        self._events_done_to = now
        first = bisect.bisect_right(self._event_times, since)
        if first == len(self._event_times) or self._event_times[first] > now:
            return []  # no event of any role in (since, now]
        out = []
        for event in self.plan.events_between(since, now, self.role):
            if event.kind == "say" and event.text:
                out.append(RuntimeEvent(t, "say", event.text, "plan", event.line))
        return out
