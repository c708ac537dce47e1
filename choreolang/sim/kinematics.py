"""Unicycle kinematics for every simulated robot at once, with optional actuator lag and noise.

A robot executes a body-frame command (v, ω) held over a control period. On the ideal unicycle
the command is executed at once and exactly: the motion is a circular arc, in closed form. With
an actuator lag τ the executed velocity follows the command through a first-order lag,
ẋ = (u − x) / τ, which has a closed form while u is held: x(t) = u + (x₀ − u)·e^(−t/τ); the
pose is integrated over sub-steps along the arc of each sub-step's mean velocity (the exact
mean of the closed form), accurate to O(h³) per sub-step. With noise enabled, a Gaussian error
(σ = 0.02 m/s on v, 0.02 rad/s on ω by default) is added to the executed velocity, drawn once
per robot and control period: wheel slip and motor controllers err per command, not per
microsecond.

Everything is numpy over all robots. A period's `Motion` gives the poses at its end, bounds on
how far any point of each footprint moved, and the poses at every sub-step on request (the
contact check asks only where two bodies come close).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ActuatorConfig:
    """How commands become motion. The defaults are the ideal unicycle."""

    lag_s: float = 0.0
    """Time constant of the first-order actuator lag (0: the command is executed at once)."""
    noise: bool = False
    """Add Gaussian noise to the executed v and ω."""
    noise_v_m_s: float = 0.02
    """σ of the noise on v (when `noise`)."""
    noise_omega_rad_s: float = 0.02
    """σ of the noise on ω (when `noise`)."""

    def __post_init__(self) -> None:
        for name in ("lag_s", "noise_v_m_s", "noise_omega_rad_s"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0.0):
                raise ValueError(f"actuator {name} must be a finite number ≥ 0, got {value!r}")


def _arc_displacement(
    theta: FloatArray, ds: FloatArray, dth: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """World displacement of exact arcs of length ds turning by dth from heading theta."""
    small = np.abs(dth) < 1e-9
    # sin(x)/x and (1 − cos x)/x, continued smoothly to x = 0 (the straight line).
    if np.count_nonzero(small):  # (cheaper than small.any())
        safe = np.where(small, 1.0, dth)
        sinc = np.where(small, 1.0 - dth * dth / 6.0, np.sin(safe) / safe)
        cosc = np.where(small, 0.5 * dth, (1.0 - np.cos(safe)) / safe)
    else:  # every robot turns: the same values without the selections
        sinc = np.sin(dth) / dth
        cosc = (1.0 - np.cos(dth)) / dth
    along, across = ds * sinc, ds * cosc
    c, s = np.cos(theta), np.sin(theta)
    return c * along - s * across, s * along + c * across


@functools.lru_cache(maxsize=8)
def _lag_decay(period_s: float, substeps: int, tau: float) -> tuple[FloatArray, float]:
    """What the first-order lag's closed form needs, the same every period: (1, K, 1) the mean
    of e^(−t/τ) over each of the K sub-steps, and e^(−T/τ) at the period's end."""
    h = period_s / substeps
    decay = np.exp(-np.arange(substeps + 1) * h / tau)  # (K + 1,)
    mean_decay = tau * (decay[:-1] - decay[1:]) / h  # (K,)
    shaped = mean_decay[None, :, None]
    shaped.flags.writeable = False
    return shaped, float(decay[-1])


def _wrap(theta: FloatArray) -> FloatArray:
    wrapped: FloatArray = (theta + math.pi) % (2.0 * math.pi) - math.pi
    return wrapped


class Motion:
    """What the robots did over one control period of `substeps` sub-steps.

    `start` and `end` are (R, 3) poses; `velocity` (R, 2) the executed (v, ω) at the end;
    `reach_m` (R,) bounds how far any point of each footprint moved (its centre's path plus
    the sweep of its corners); `speed_m_s` (R,) is the largest executed |v|.
    """

    def __init__(
        self,
        start: FloatArray,
        end: FloatArray,
        velocity: FloatArray,
        reach_m: FloatArray,
        speed_m_s: FloatArray,
        substeps: int,
        sub_poses: FloatArray | None,
        sub_velocities: FloatArray,
        period_s: float,
    ) -> None:
        self.start = start
        self.end = end
        self.velocity = velocity
        self.reach_m = reach_m
        self.speed_m_s = speed_m_s
        self.substeps = substeps
        self.period_s = period_s
        self._sub_poses = sub_poses
        self._sub_velocities = sub_velocities

    def sub_poses(self, robots: Any) -> FloatArray:
        """(n, K + 1, 3) poses of the robots `robots` at the start and after each sub-step."""
        index = np.asarray(robots, dtype=np.int64)
        if self._sub_poses is not None:
            poses: FloatArray = self._sub_poses[index]
            return poses
        # The ideal unicycle: one exact arc, evaluated at the sub-step instants.
        k = np.arange(self.substeps + 1) / self.substeps * self.period_s
        start = self.start[index]
        v = self._sub_velocities[index, 0, 0][:, None]
        w = self._sub_velocities[index, 0, 1][:, None]
        theta0 = start[:, 2:3]
        dx, dy = _arc_displacement(theta0, v * k, w * k)
        out = np.empty((len(index), self.substeps + 1, 3))
        out[..., 0] = start[:, 0:1] + dx
        out[..., 1] = start[:, 1:2] + dy
        out[..., 2] = theta0 + w * k
        return out

    def sub_velocities(self, robots: Any) -> FloatArray:
        """(n, K + 1, 2) executed (v, ω) at each sub-step pose (the sub-step ending there)."""
        index = np.asarray(robots, dtype=np.int64)
        vel = self._sub_velocities[index]
        if vel.shape[1] == 1:
            out: FloatArray = np.repeat(vel, self.substeps + 1, axis=1)
            return out
        return np.concatenate([vel[:, :1], vel], axis=1)


class Kinematics:
    """The bodies of R robots: poses, executed velocities, lag and noise state."""

    def __init__(
        self,
        poses: Any,
        config: ActuatorConfig | None = None,
        rng: np.random.Generator | None = None,
        half_diagonals_m: Any = 0.0,
    ) -> None:
        start = np.array(poses, dtype=float).reshape(-1, 3)
        if not np.all(np.isfinite(start)):
            raise ValueError("start poses must be finite")
        self.config = config or ActuatorConfig()
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.poses: FloatArray = start
        self.velocities: FloatArray = np.zeros((len(start), 2))
        """Executed (v, ω) at the end of the last period (the lag state)."""
        self.half_diagonals_m = np.broadcast_to(
            np.asarray(half_diagonals_m, dtype=float), (len(start),)
        )

    @property
    def count(self) -> int:
        """Number of robots."""
        return len(self.poses)

    def advance(self, commands: Any, period_s: float, substeps: int) -> Motion:
        """Execute `commands` (R, 2) of (v, ω) over `period_s`, in `substeps` sub-steps."""
        u = np.asarray(commands, dtype=float).reshape(self.count, 2)
        if np.count_nonzero(np.isfinite(u)) < u.size:  # (cheaper than .all())
            raise ValueError("velocity commands must be finite")
        cfg = self.config
        start = self.poses
        noise = None
        if cfg.noise:
            sigma = np.array([cfg.noise_v_m_s, cfg.noise_omega_rad_s])
            noise = self.rng.normal(0.0, 1.0, (self.count, 2)) * sigma
        if cfg.lag_s <= 0.0:
            executed = u if noise is None else u + noise
            v, w = executed[:, 0], executed[:, 1]
            turn = w * period_s
            dx, dy = _arc_displacement(start[:, 2], v * period_s, turn)
            end: FloatArray = np.empty((self.count, 3))
            np.add(start[:, 0], dx, out=end[:, 0])
            np.add(start[:, 1], dy, out=end[:, 1])
            np.add(start[:, 2], turn, out=end[:, 2])
            self.velocities = u.copy()
            speed = np.abs(v)
            reach = (speed + self.half_diagonals_m * np.abs(w)) * period_s
            sub_poses = None
            sub_velocities = executed[:, None, :]
        else:
            h = period_s / substeps
            x0 = self.velocities
            # Mean of u + (x0 − u)·e^(−t/τ) over each sub-step.
            mean_decay, decay_end = _lag_decay(period_s, substeps, cfg.lag_s)
            mean = u[:, None, :] + (x0 - u)[:, None, :] * mean_decay
            self.velocities = u + (x0 - u) * decay_end
            if noise is not None:
                mean = mean + noise[:, None, :]
            v, w = mean[:, :, 0], mean[:, :, 1]
            dth = w * h
            theta = np.empty((self.count, substeps + 1))
            theta[:, 0] = start[:, 2]
            np.cumsum(dth, axis=1, out=theta[:, 1:])
            theta[:, 1:] += start[:, 2:3]
            dx, dy = _arc_displacement(theta[:, :-1], v * h, dth)
            sub_poses = np.empty((self.count, substeps + 1, 3))
            sub_poses[:, 0, :2] = start[:, :2]
            np.cumsum(dx, axis=1, out=sub_poses[:, 1:, 0])
            np.cumsum(dy, axis=1, out=sub_poses[:, 1:, 1])
            sub_poses[:, 1:, 0] += start[:, 0:1]
            sub_poses[:, 1:, 1] += start[:, 1:2]
            sub_poses[:, :, 2] = theta
            end = sub_poses[:, -1].copy()
            speed = np.abs(v).max(axis=1)
            reach = (np.abs(v) + self.half_diagonals_m[:, None] * np.abs(w)).sum(axis=1) * h
            sub_velocities = mean
        end[:, 2] = _wrap(end[:, 2])
        self.poses = end
        return Motion(
            start,
            end,
            self.velocities,
            reach,
            speed,
            substeps,
            sub_poses,
            sub_velocities,
            period_s,
        )
