"""Follower controllers: how a robot drives towards its slot.

Two controllers share one interface, ``command(t_s, pose, reference, previous, force_xy)``:

* `TrackingController` (the default, ``"tracking"``) — feed-forward of the slot's own forward
  speed and turn rate plus feedback on the pose error, the classic Kanayama unicycle tracking
  law with a heading term that does not vanish at standstill (so on-the-spot `spin` slots are
  tracked too), saturated by the model's v_max and w_max and rate-limited by its acceleration
  limits. The gains keep every closed-loop pole well inside the unit circle at 10 Hz.
* `ThesisFollower` (``"thesis"``) — the thesis's equations 4.4a/4.4b with its queue of
  leader positions, kept as the faithful baseline. `thesis_command` is the equations alone.

What the thesis follower follows: in the thesis every robot chases a virtual leader that drives
ahead of it at the desired distance d_req and remembers the leader's positions in a queue. Our
plans give each robot its slot, not a leader to chase, so the "virtual leader" of a robot is its
slot's reference carried `lead_distance_m` (d_req, default 0.5 m — the thesis's distance from
the front row to its leader) ahead along the slot's heading: the point the robot would chase if
it were a one-robot formation whose leader sits 0.5 m in front of it. The queue holds that
point's positions (filled at 10 Hz): on a straight they lie on the slot's path and a robot on
its slot is exactly d_req behind its leader — the thesis's ideal condition; in a bend they lie
slightly outside the slot's arc (about d_req² / 2R: 8 cm at R = 1.5 m), one of the ways this
baseline leaves its slot that the tracking controller does not share.
Equation 4.4a's "0.7 · v_max" is the speed of the thesis's virtual leader, which always drove
at 0.7 · v_max; our slots change speed (ramps, `speed`, `wait`, the end of the plan), so the
term is the slot's planned speed |v| — equivalently v_max = |v| / 0.7 — and a robot whose slot
stands still stands still.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Deque, Optional, Protocol, Tuple

from .geometry import Pose, arc, compose, relative, to_frame
from .plan_types import RobotSpec
from .records import record

CONTROLLERS = ("tracking", "thesis")
"""Names accepted by `make_controller`; the first is the default."""


@dataclass(frozen=True)
class VelocityCommand:
    """A body-frame velocity command: forward speed (m/s, negative = reverse) and turn rate
    (rad/s, positive = counter-clockwise). What goes to `/nav/cmd_vel` as linear.x/angular.z."""

    v_m_s: float = 0.0
    omega_rad_s: float = 0.0


STOP = VelocityCommand(0.0, 0.0)


@dataclass(frozen=True)
class Limits:
    """A robot model's motion limits, from the plan's `RobotSpec`."""

    v_max_m_s: float
    w_max_rad_s: float
    a_max_m_s2: float
    alpha_max_rad_s2: float

    @classmethod
    def of(cls, spec: RobotSpec) -> Limits:
        """The limits of a plan `RobotSpec`."""
        return cls(
            float(spec.v_max_m_s),
            float(spec.w_max_rad_s),
            float(spec.a_max_m_s2),
            float(spec.alpha_max_rad_s2),
        )


@record
class Reference:
    """What the slot does: its pose in the robot's world frame at the instant of the robot's
    pose measurement, and its forward speed and turn rate for feed-forward (taken half a
    control period ahead, the middle of the interval over which the command will be held).
    With a known actuator lag `RobotRuntime` passes the slot one lag ahead and the
    feed-forward one lag plus half a period ahead, together with the pose predicted one lag
    ahead (`LagPredictor`)."""

    pose: Pose
    v_m_s: float
    omega_rad_s: float


def clamp(value: float, low: float, high: float) -> float:
    """`value` limited to [low, high]."""
    return low if value < low else high if value > high else value


def saturate(command: VelocityCommand, limits: Limits) -> VelocityCommand:
    """`command` with |v| ≤ v_max and |ω| ≤ w_max (each component clipped on its own)."""
    return VelocityCommand(*_saturated(command.v_m_s, command.omega_rad_s, limits))


def _saturated(v_m_s: float, omega_rad_s: float, limits: Limits) -> Tuple[float, float]:
    return (
        clamp(v_m_s, -limits.v_max_m_s, limits.v_max_m_s),
        clamp(omega_rad_s, -limits.w_max_rad_s, limits.w_max_rad_s),
    )


def rate_limit(
    command: VelocityCommand, previous: VelocityCommand, limits: Limits, dt_s: float
) -> VelocityCommand:
    """`command` moved no further from `previous` than the acceleration limits allow in dt_s."""
    return VelocityCommand(
        *_rate_limited(command.v_m_s, command.omega_rad_s, previous, limits, dt_s)
    )


def _rate_limited(
    v_m_s: float, omega_rad_s: float, previous: VelocityCommand, limits: Limits, dt_s: float
) -> Tuple[float, float]:
    dv = limits.a_max_m_s2 * dt_s
    dw = limits.alpha_max_rad_s2 * dt_s
    return (
        clamp(v_m_s, previous.v_m_s - dv, previous.v_m_s + dv),
        clamp(omega_rad_s, previous.omega_rad_s - dw, previous.omega_rad_s + dw),
    )


def _sgn(value: float) -> float:
    return 1.0 if value > 0.0 else -1.0 if value < 0.0 else 0.0


# --- thesis ---------------------------------------------------------------------------------


def thesis_command(
    g_x_m: float,
    g_y_m: float,
    d_act_m: float,
    d_req_m: float,
    v_max_m_s: float,
    force_xy: Tuple[float, float] = (0.0, 0.0),
) -> VelocityCommand:
    """Equations 4.4a and 4.4b of the thesis, to the letter, unsaturated.

    linear  = sgn(G_x) · 0.7 · v_max · |1 + 3 · (d_act − d_req)|
    angular = 3 · sgn(G_x · G_y) · α − 2 · sgn(F_x) · α₂ · |F|

    G = (g_x_m, g_y_m) is the target in the robot's base_link; α is the smallest angle between
    the x axis and the line to G (in [0, π/2]: the target may be behind, then the robot
    reverses); F = force_xy is the virtual repulsive force in base_link and α₂ = atan2(F_y, F_x)
    its angle (the thesis names it "the angle of the virtual repulsive force").
    """
    alpha = math.atan2(abs(g_y_m), abs(g_x_m))
    linear = _sgn(g_x_m) * 0.7 * v_max_m_s * abs(1.0 + 3.0 * (d_act_m - d_req_m))
    f_x, f_y = force_xy
    strength = math.hypot(f_x, f_y)
    alpha_2 = math.atan2(f_y, f_x) if strength > 0.0 else 0.0
    angular = 3.0 * _sgn(g_x_m * g_y_m) * alpha - 2.0 * _sgn(f_x) * alpha_2 * strength
    return VelocityCommand(linear, angular)


@dataclass(frozen=True)
class ThesisConfig:
    """Parameters of the thesis follower (defaults are the thesis's values)."""

    lead_distance_m: float = 0.5
    """d_req: how far ahead of the slot the robot's own virtual leader drives."""
    pop_distance_m: float = 0.3
    """A queue point closer than this is popped (thesis: 30 cm)."""
    clear_factor: float = 2.0
    """The queue is cleared when the leader is this many times d_req away."""
    fill_period_s: float = 0.1
    """The queue is filled at 10 Hz."""


class ThesisFollower:
    """The thesis follower: a queue of virtual-leader positions, equations 4.4 on its head.

    Each call: (1) at 10 Hz the leader's position is appended to the queue; (2) if the leader
    is at least twice d_req away the queue is cleared, so the robot takes the shortest path to
    the leader; (3) while the robot is closer than 0.3 m to the queue head, the head is popped
    — until the head is 0.3 m away or the queue is empty (the thesis's leader never stood
    still, so its queue never held the same point twice; ours rests at the start and in
    waits, and popping one of ten identical points per step would lead the robot past its
    target and make it reverse); (4) the target G is the queue head, or the leader itself
    when the queue is empty; (5) equations 4.4 give the command, which is then
    saturated by the model's v_max and w_max (the robot's driver would do the same; the thesis
    applies no acceleration limits of its own). While the slot stands still the robot does.
    """

    name = "thesis"

    def __init__(self, limits: Limits, config: Optional[ThesisConfig] = None) -> None:
        self.limits = limits
        self.config = config or ThesisConfig()
        self.queue: Deque[Tuple[float, float]] = deque()
        self._last_fill_s: Optional[float] = None
        self.last_target: Optional[Tuple[float, float]] = None

    def reset(self) -> None:
        """Forget the queue (after a pause, an error, a reset)."""
        self.queue.clear()
        self._last_fill_s = None
        self.last_target = None

    def leader_pose(self, reference: Reference) -> Pose:
        """The robot's own virtual leader: its slot carried d_req ahead along the slot heading."""
        return compose(reference.pose, (self.config.lead_distance_m, 0.0, 0.0))

    def command(
        self,
        t_s: float,
        pose: Pose,
        reference: Reference,
        previous: VelocityCommand,
        force_xy: Tuple[float, float] = (0.0, 0.0),
    ) -> VelocityCommand:
        """The thesis command at t_s for a robot at `pose` whose slot does `reference`."""
        cfg = self.config
        leader = self.leader_pose(reference)
        # 0.9: a 10 Hz caller with a little jitter still fills on every step.
        if self._last_fill_s is None or t_s - self._last_fill_s >= 0.9 * cfg.fill_period_s:
            self.queue.append((leader[0], leader[1]))
            self._last_fill_s = t_s
        d_req = cfg.lead_distance_m
        d_act = math.hypot(leader[0] - pose[0], leader[1] - pose[1])
        if d_act >= cfg.clear_factor * d_req:
            self.queue.clear()
        while self.queue:
            hx, hy = self.queue[0]
            if math.hypot(hx - pose[0], hy - pose[1]) >= cfg.pop_distance_m:
                break
            self.queue.popleft()
        target = self.queue[0] if self.queue else (leader[0], leader[1])
        self.last_target = target
        if reference.v_m_s == 0.0:
            # Eq. 4.4a gives 0 here; 4.4b would still turn the robot on the spot towards its
            # target and away from every obstacle. The thesis's leader never stood still, so
            # it never had to decide: a robot whose slot rests stands still.
            return STOP
        g_x, g_y = to_frame(pose, target[0], target[1])
        v_max = abs(reference.v_m_s) / 0.7
        return saturate(thesis_command(g_x, g_y, d_act, d_req, v_max, force_xy), self.limits)


# --- tracking -------------------------------------------------------------------------------


@dataclass(frozen=True)
class TrackingGains:
    """Gains of the tracking law.

    v = v_r · cos e_θ + k_x · e_x
    ω = ω_r + k_y · v_r · e_y + k_θ · sin e_θ

    (e_x, e_y, e_θ) is the slot seen from the robot. Linearised about the slot on a straight,
    the lateral error obeys ë_y + k_θ ė_y + k_y v_r² e_y = 0: at v_r = 0.7 m/s the defaults give
    ω_n ≈ 1.0 rad/s and damping ≈ 1, and k_x = 1.2 /s closes the along-track error in about a
    second; k · 0.1 s ≪ 1 for all of them, so 10 Hz sampling leaves the loop well-behaved.
    """

    k_x_per_s: float = 1.2
    k_y_per_m2: float = 2.0
    k_theta_per_s: float = 2.0


class TrackingController:
    """Feed-forward of the slot's v, ω plus Kanayama feedback, saturated and rate-limited."""

    name = "tracking"

    def __init__(self, limits: Limits, gains: Optional[TrackingGains] = None) -> None:
        self.limits = limits
        self.gains = gains or TrackingGains()
        self._last_t_s: Optional[float] = None

    def reset(self) -> None:
        """Forget the time of the last command (the next one is not rate-limited by it)."""
        self._last_t_s = None

    def command(
        self,
        t_s: float,
        pose: Pose,
        reference: Reference,
        previous: VelocityCommand,
        force_xy: Tuple[float, float] = (0.0, 0.0),
    ) -> VelocityCommand:
        """The tracking command at t_s; `previous` is the command actually sent last time
        (after any safety stop), from which the acceleration limits are applied.
        `force_xy` is accepted for interface parity and not used: this controller keeps to
        the verified plan and leaves obstacles to the stop logic."""
        g = self.gains
        e_x, e_y, e_th = relative(pose, reference.pose)
        v_r, w_r = reference.v_m_s, reference.omega_rad_s
        v, w = _saturated(
            v_r * math.cos(e_th) + g.k_x_per_s * e_x,
            w_r + g.k_y_per_m2 * v_r * e_y + g.k_theta_per_s * math.sin(e_th),
            self.limits,
        )
        # The first command after a (re)start is limited against one nominal 10 Hz period.
        last = self._last_t_s
        dt = 0.1 if last is None else clamp(t_s - last, 0.0, 0.5)
        self._last_t_s = t_s
        return VelocityCommand(*_rate_limited(v, w, previous, self.limits, dt))


class LagPredictor:
    """Where the robot will be once the commands already sent have taken effect: a model of a
    first-order actuator lag of time constant `lag_s` (the executed velocity x follows the
    command u as ẋ = (u − x) / lag_s), fed with every command sent, and a prediction of the
    pose `lag_s` ahead under that model.

    Why: with a lag the robot does now what was commanded about `lag_s` ago, so a controller
    comparing the measured pose with the slot now reacts to an error that its own recent
    commands are already correcting, and overshoots. Comparing the pose predicted `lag_s`
    ahead (the commands in flight played out, the last one held) with the slot at that instant
    is a Smith predictor for the lag: at steady state the predicted and the measured pose
    coincide with their slots, so looking ahead does not make the robot lead its slot.
    With `lag_s` = 0 nothing is modelled and `predict` returns the pose unchanged.
    """

    SUBSTEPS = 5
    """Arc sub-steps over the prediction horizon (the velocity changes along it)."""

    def __init__(self, lag_s: float) -> None:
        if not (math.isfinite(lag_s) and lag_s >= 0.0):
            raise ValueError("actuator lag must be a finite number ≥ 0 s, got {!r}".format(lag_s))
        self.lag_s = float(lag_s)
        self.executed = STOP
        """The modelled executed velocity at the time of the last `advance`."""
        self._command = STOP
        self._t_s: Optional[float] = None

    def reset(self) -> None:
        """Forget the modelled state (after a pause, an error, a reset: the robot stood)."""
        self.executed = STOP
        self._command = STOP
        self._t_s = None

    def advance(self, t_s: float) -> VelocityCommand:
        """Play the command in force until `t_s`; the modelled executed velocity then."""
        if self._t_s is not None and self.lag_s > 0.0 and t_s > self._t_s:
            keep = math.exp(-(t_s - self._t_s) / self.lag_s)
            u, x = self._command, self.executed
            self.executed = VelocityCommand(
                u.v_m_s + (x.v_m_s - u.v_m_s) * keep,
                u.omega_rad_s + (x.omega_rad_s - u.omega_rad_s) * keep,
            )
        elif self.lag_s <= 0.0:
            self.executed = self._command
        if self._t_s is None or t_s > self._t_s:
            self._t_s = t_s
        return self.executed

    def sent(self, t_s: float, command: VelocityCommand) -> None:
        """`command` was sent at `t_s` (after the stop flags: what the actuators really got)."""
        if self.lag_s > 0.0:
            self.advance(t_s)
        else:
            self.executed = command  # no lag: executed at once (and nothing to integrate)
        self._command = command

    def predict(self, pose: Pose) -> Pose:
        """`pose` carried `lag_s` ahead by the modelled executed velocity relaxing towards the
        last command sent."""
        tau = self.lag_s
        if tau <= 0.0:
            return pose
        u, x0 = self._command, self.executed
        h = tau / self.SUBSTEPS
        out = pose
        for k in range(self.SUBSTEPS):
            # The mean velocity over the sub-step, exactly: u + (x0 − u)·mean of e^(−s/τ).
            mean = tau * (math.exp(-k * h / tau) - math.exp(-(k + 1) * h / tau)) / h
            v = u.v_m_s + (x0.v_m_s - u.v_m_s) * mean
            w = u.omega_rad_s + (x0.omega_rad_s - u.omega_rad_s) * mean
            out = compose(out, arc(v * h, w * h))
        return out


class Follower(Protocol):
    """What `RobotRuntime` needs of a controller."""

    name: str

    def reset(self) -> None:
        """Forget internal state (after a pause, an error, a reset)."""

    def command(
        self,
        t_s: float,
        pose: Pose,
        reference: Reference,
        previous: VelocityCommand,
        force_xy: Tuple[float, float] = (0.0, 0.0),
    ) -> VelocityCommand:
        """The command at t_s."""


def make_controller(
    name: str,
    limits: Limits,
    tracking: Optional[TrackingGains] = None,
    thesis: Optional[ThesisConfig] = None,
) -> Follower:
    """The follower called `name` ("tracking" or "thesis") for a robot with `limits`."""
    if name == "tracking":
        return TrackingController(limits, tracking)
    if name == "thesis":
        return ThesisFollower(limits, thesis)
    raise ValueError(
        "unknown controller {!r}: expected one of {}".format(name, ", ".join(CONTROLLERS))
    )
