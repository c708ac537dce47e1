"""Every robot's slot sampled over the show, in the world frame, with bounds on how it moves.

The verifier never re-implements slot geometry: poses and twists come from
`choreo_runtime.Plan.slot_states`. On top of the samples this module keeps what makes the
checks continuous in time: how fast a distance can change between two samples.

The distance between two rigid footprints changes no faster than the relative velocity of its
two closest points, which is at most |v⃗_b − v⃗_a| + |ω_a|·r_a + |ω_b|·r_b (v⃗ the centres'
velocity vectors, r half the footprint's diagonal). Between samples each of these terms can
exceed its sampled values only by as much as its rate of change allows; that rate is bounded
per robot and interval (`lin_accel`: of the velocity vector, `rot_accel`: of |ω|·r) by twice
the steepest change seen over the interval and its neighbours. The plan's trajectories are
C¹ and piecewise smooth at the sampling rate (10 Hz or finer), so this holds; a velocity that
jumps shows up as a steep change and is covered. The property test in
tests/test_verify_continuous.py checks the whole argument against brute-force sampling.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from choreo_runtime import Plan

from choreolang.verify.footprint import Array

if TYPE_CHECKING:
    from choreolang.world import World


@dataclass(frozen=True, eq=False)
class Fleet:
    """The plan's robots sampled on one time grid (arrays are (robots, samples)).

    Positions are float64; headings and rates float32 (a corner's position is off by well
    under a micrometre, and half the memory is half the time spent filling it).
    """

    plan: Plan
    world: World | None
    roles: tuple[str, ...]
    t: Array  # (M,) sample times, increasing
    x: Array
    y: Array
    cos: Array
    sin: Array
    half_length: Array  # (N,)
    half_width: Array
    radius: Array  # half the footprint's diagonal
    vx: Array  # the centre's velocity vector
    vy: Array
    rot: Array  # |ω|·r: how fast the footprint's corners move around the centre
    lin_accel: Array  # (N, M-1): bound on |dv⃗/dt| per interval
    rot_accel: Array  # (N, M-1): bound on |d(|ω|·r)/dt| per interval
    peaks: Array  # (N, 4, 2): (value, time) of peak |v|, |ω|, |dv/dt|, |dω/dt|

    @property
    def n_robots(self) -> int:
        """How many robots."""
        return len(self.roles)

    @property
    def dt(self) -> Array:
        """(M-1,) interval lengths."""
        return np.diff(self.t)

    def states_at(self, robot: Array, times: Array) -> tuple[Array, ...]:
        """World-frame (x, y, cos, sin, theta, v, omega) of robots `robot[k]` at `times[k]`."""
        robot = np.asarray(robot, dtype=np.int64)
        times = np.asarray(times, dtype=float)
        out = np.empty((len(robot), 5))
        order = np.argsort(robot, kind="stable")
        sorted_robots = robot[order]
        starts = np.flatnonzero(np.r_[True, sorted_robots[1:] != sorted_robots[:-1]])
        ends = np.r_[starts[1:], len(order)]
        for lo, hi in zip(starts, ends, strict=True):
            rows = order[lo:hi]
            out[rows] = self.plan.slot_states(self.roles[sorted_robots[lo]], times[rows])
        x, y, theta = _to_world(self.world, out[:, 0], out[:, 1], out[:, 2])
        return x, y, np.cos(theta), np.sin(theta), theta, out[:, 3], out[:, 4]

    def point_speeds(self, robot: Array, v: Array, omega: Array) -> Array:
        """|v| + |ω|·r: the fastest any point of robot `robot`'s footprint moves."""
        speeds: Array = np.abs(v) + np.abs(omega) * self.radius[robot]
        return speeds

    def interval_max(self, values: Array, robot: Array, t_a: Array, t_b: Array) -> Array:
        """Per k: the largest of `values` (N, M-1, per interval) of robot[k] over the grid
        intervals that [t_a[k], t_b[k]] meets."""
        if values.shape[1] == 0:
            return np.zeros(len(robot))
        last = values.shape[1] - 1
        k_a = np.clip(np.searchsorted(self.t, t_a, side="right") - 1, 0, last)
        k_b = np.maximum(np.clip(np.searchsorted(self.t, t_b, side="left") - 1, 0, last), k_a)
        out: Array = values[robot, k_a].astype(float)
        for step in range(1, int((k_b - k_a).max(initial=0)) + 1):
            out = np.maximum(out, values[robot, np.minimum(k_a + step, k_b)])
        return out

    def point_rates(self) -> tuple[Array, Array]:
        """(N, M) |v| + |ω|·r at the samples and (N, M-1) the bound on its rate of change."""
        return np.hypot(self.vx, self.vy) + self.rot, self.lin_accel + self.rot_accel

    def centre_rate(self) -> Array:
        """(N, M-1) bound on the centre's speed within each interval."""
        speed = np.hypot(self.vx, self.vy)
        return interval_rate(speed[:, :-1], speed[:, 1:], self.lin_accel, self.dt[None, :])


def _to_world(world: World | None, x: Array, y: Array, theta: Array) -> tuple[Array, ...]:
    if world is None:
        return x, y, theta
    wx, wy, wth = world.to_world(x, y, theta)
    return np.asarray(wx), np.asarray(wy), np.asarray(wth)


def time_grid(plan: Plan, step_s: float, extra_times: tuple[float, ...] = ()) -> Array:
    """Uniform samples every `step_s` over [0, duration], plus `extra_times` inside it."""
    duration = plan.duration
    n = max(1, math.ceil(duration / step_s - 1e-9))
    grid = np.linspace(0.0, duration, n + 1) if duration > 0 else np.zeros(1)
    extra = [t for t in extra_times if 0.0 < t < duration]
    if extra:
        grid = np.unique(np.concatenate([grid, extra]))
        # Samples closer than a microsecond add nothing but rounding noise.
        keep = np.r_[True, np.diff(grid) > 1e-6]
        grid = grid[keep]
    return grid


def _steepest(change: Array, dt: Array) -> Array:
    """Twice the steepest |change|/dt over each interval and its neighbours."""
    slope = change / dt
    steepest = slope.copy()
    steepest[1:] = np.maximum(steepest[1:], slope[:-1])
    steepest[:-1] = np.maximum(steepest[:-1], slope[1:])
    return 2.0 * steepest


def interval_rate(rate_a: Array, rate_b: Array, accel: Array, dt: Array) -> Array:
    """Bound on a speed over an interval from its values at both ends and its rate of change."""
    return 0.5 * (rate_a + rate_b) + 0.5 * accel * dt


def _peak(values: Array, times: Array) -> tuple[float, float]:
    if not len(values):
        return 0.0, 0.0
    k = int(np.argmax(values))
    return float(values[k]), float(times[k])


def sample_fleet(plan: Plan, world: World | None, times: Array) -> Fleet:
    """Sample every robot of `plan` at `times` (world frame when `world` is given)."""
    roles = plan.roles
    n, m = len(roles), len(times)
    specs = [plan.robots[role] for role in roles]
    half_length = np.array([s.length_m / 2 for s in specs])
    half_width = np.array([s.width_m / 2 for s in specs])
    radius = np.hypot(half_length, half_width)
    x, y = np.empty((n, m)), np.empty((n, m))
    f32 = {k: np.empty((n, m), dtype=np.float32) for k in ("cos", "sin", "vx", "vy", "rot")}
    lin_accel = np.zeros((n, max(m - 1, 0)), dtype=np.float32)
    rot_accel = np.zeros((n, max(m - 1, 0)), dtype=np.float32)
    peaks = np.zeros((n, 4, 2))
    dt = np.diff(times)
    moving = dt > 0.0
    safe_dt = np.where(moving, dt, np.inf)
    t_mid = 0.5 * (times[1:] + times[:-1])
    # Row by row: every operation stays in the CPU caches.
    for i, role in enumerate(roles):
        states = plan.slot_states(role, times)
        x[i], y[i], theta = _to_world(world, states[:, 0], states[:, 1], states[:, 2])
        v, omega = states[:, 3], states[:, 4]
        c, s = np.cos(theta), np.sin(theta)
        vx, vy = v * c, v * s
        rot = np.abs(omega) * radius[i]
        f32["cos"][i], f32["sin"][i], f32["vx"][i], f32["vy"][i], f32["rot"][i] = c, s, vx, vy, rot
        peaks[i, 0] = _peak(np.abs(v), times)
        peaks[i, 1] = _peak(np.abs(omega), times)
        if m > 1:
            lin_accel[i] = _steepest(np.hypot(np.diff(vx), np.diff(vy)), safe_dt)
            rot_accel[i] = _steepest(np.abs(np.diff(rot)), safe_dt)
            peaks[i, 2] = _peak((np.abs(np.diff(v)) / safe_dt)[moving], t_mid[moving])
            peaks[i, 3] = _peak((np.abs(np.diff(omega)) / safe_dt)[moving], t_mid[moving])
    return Fleet(
        plan=plan,
        world=world,
        roles=roles,
        t=times,
        x=x,
        y=y,
        half_length=half_length,
        half_width=half_width,
        radius=radius,
        lin_accel=lin_accel,
        rot_accel=rot_accel,
        peaks=peaks,
        **f32,
    )
