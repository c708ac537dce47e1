"""Where leaders start: `newVL` placement, offsets in a new leader's frame, alignment turns.

`newVL` (design §3) places a fresh leader from where its robots' slots are at that moment:
0.5 m ahead, along the current heading, of the foremost robot of the new formation's front row,
laterally in the middle between that row's outermost robots, with the current heading. The
current heading is the heading of the formation(s) being re-placed — their leaders'; the
formations brought together must share it within 5°.

A robot of a formation that stopped in a curve stands along the curve, not along the leader's
heading (a row behind is still turning). Before the re-placed formation moves, such a robot
turns on the spot to the new heading. The plan contains that turn as a short *alignment
leader*: it drives an arc of radius 1 m around the robot, and the robot's slot, 1 m to the
arc's inside (at its centre), stays put and only turns.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from choreolang.compiler.paths import Array, Path, Piece, Pose
from choreolang.formation import LEADER_AHEAD_M

HEADING_TOLERANCE_RAD = math.radians(5.0)
"""Formations brought together under one new leader must head the same way within this."""
ALIGN_TOLERANCE_RAD = 1e-6
"""A robot whose heading differs less than this from its new leader's needs no turn."""
ALIGN_RADIUS_M = 1.0
"""Radius of an alignment leader's arc (its curvature is then exactly ±1)."""


@dataclass(frozen=True)
class Standing:
    """A robot at rest: its slot's position and heading (spins excluded), plan frame."""

    x_m: float
    y_m: float
    theta_rad: float


def wrap(angle: float) -> float:
    """`angle` wrapped to (−π, π]."""
    wrapped = math.remainder(angle, 2.0 * math.pi)
    return math.pi if wrapped == -math.pi else wrapped


def common_heading(headings: Sequence[float]) -> tuple[float, float]:
    """The circular mean of `headings` and the largest deviation of one of them from it."""
    mean = math.atan2(sum(math.sin(h) for h in headings), sum(math.cos(h) for h in headings))
    # keep the mean near the first heading's winding, so that headings stay continuous
    mean = headings[0] + wrap(mean - headings[0])
    return mean, max(abs(wrap(h - mean)) for h in headings)


def place_leader(
    standing: Mapping[str, Standing], front_row: Sequence[str], heading_rad: float
) -> Pose:
    """The new leader's pose: ahead of the front row's foremost robot, in the row's middle."""
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    along = [c * standing[r].x_m + s * standing[r].y_m for r in front_row]
    across = [-s * standing[r].x_m + c * standing[r].y_m for r in front_row]
    ahead = max(along) + LEADER_AHEAD_M
    middle = (max(across) + min(across)) / 2.0
    return (c * ahead - s * middle, s * ahead + c * middle, heading_rad)


def offsets_in_frame(
    leader: Pose, standing: Mapping[str, Standing]
) -> dict[str, tuple[float, float]]:
    """Each robot's (ds, d) behind a leader that has not moved yet: its path runs straight
    back from its start, so ds is how far behind and d how far left of it the robot stands."""
    x0, y0, th = leader
    c, s = math.cos(th), math.sin(th)
    out = {}
    for role, st in standing.items():
        dx, dy = st.x_m - x0, st.y_m - y0
        out[role] = (-(c * dx + s * dy), -s * dx + c * dy)
    return out


@dataclass(frozen=True)
class AlignmentTurn:
    """A robot's on-the-spot turn to its new leader's heading, as a leader of its own.

    `samples` are plan leader samples (t from the turn's start), `offset` the robot's (ds, d)
    from that leader (its slot is the arc's centre), `duration_s` how long the turn takes.
    """

    samples: Array
    offset: tuple[float, float]
    duration_s: float


def alignment_turn(
    standing: Standing,
    heading_rad: float,
    w_max_rad_s: float,
    alpha_max_rad_s2: float,
    dt_max_s: float = 0.05,
) -> AlignmentTurn | None:
    """The turn of a robot standing at `standing` to `heading_rad`, or None if it heads so.

    The turn rate rises and falls at alpha_max (trapezoidal, capped at w_max): constant
    accelerations, which the plan's interpolation reproduces exactly.
    """
    turn = wrap(heading_rad - standing.theta_rad)
    if abs(turn) <= ALIGN_TOLERANCE_RAD:
        return None
    side = math.copysign(1.0, turn)
    rho = ALIGN_RADIUS_M
    d = side * rho
    th = standing.theta_rad
    start = (standing.x_m + d * math.sin(th), standing.y_m - d * math.cos(th), th)
    length = rho * abs(turn)
    path = Path(start, [Piece(length, side / rho, side / rho)])
    v_top, accel = w_max_rad_s * rho, alpha_max_rad_s2 * rho
    if length <= v_top * v_top / accel:
        t_ramp = math.sqrt(length / accel)
        t_cruise = 0.0
        v_peak = accel * t_ramp
    else:
        t_ramp = v_top / accel
        t_cruise = (length - v_top * t_ramp) / v_top
        v_peak = v_top
    total = 2.0 * t_ramp + t_cruise
    times = [np.linspace(0.0, t_ramp, max(2, math.ceil(t_ramp / dt_max_s) + 1))]
    if t_cruise > 0.0:
        times.append(
            t_ramp + np.linspace(0.0, t_cruise, max(2, math.ceil(t_cruise / dt_max_s) + 1))
        )
    times.append(
        t_ramp + t_cruise + np.linspace(0.0, t_ramp, max(2, math.ceil(t_ramp / dt_max_s) + 1))
    )
    t = np.unique(np.concatenate(times))
    up = np.minimum(t, t_ramp)
    cruise = np.clip(t - t_ramp, 0.0, t_cruise)
    down = np.clip(t - t_ramp - t_cruise, 0.0, t_ramp)
    s = 0.5 * accel * up**2 + v_peak * cruise + v_peak * down - 0.5 * accel * down**2
    v = np.where(
        t < t_ramp, accel * t, np.where(t <= t_ramp + t_cruise, v_peak, v_peak - accel * down)
    )
    v[0] = v[-1] = 0.0
    s[-1] = length
    x, y, theta, kappa, _ = path.evaluate(s)
    samples = np.stack([t, x, y, theta, v, v * kappa, s, kappa], axis=1)
    return AlignmentTurn(samples, (0.0, d), total)
