"""The thesis's virtual leader, integrated at 10 Hz: the baseline that `--leader thesis` emits.

Faithful to thesis §4.2 and chapter 6:

* towards a `move` waypoint G (in the leader frame): linear = min(max(1.5·Gx, 0.1), v_cruise)
  (eq. 4.1a, v_cruise = 0.7·v_max or the scenario's `speed`) and angular = 2·sgn(Gy)·α, α the
  unsigned angle to G, saturated to ±π/2 (eq. 4.1b); the waypoint is reached within 0.3 m;
* on a `circle`: linear = ω·|r| (eq. 4.3a) and angular = sgn(r)·ω·(1 − 5·(|r| − r_real))
  (eq. 4.3b, r_real the distance to the arc's centre; saturated to ±π/2), ω halved until ω·|r|
  is at most the cruise speed (chapter 6); the arc ends when the leader has swept its angle
  around the centre.

Waypoints chain from the nominal previous waypoint (as for the smooth leader), so the two
generators differ only in how they drive between them. Each 10 Hz command is held for 0.1 s:
the leader drives an exact arc per step; the samples are the step boundaries and midpoints.
The thesis's leader jumps in speed and turn rate — that is what the baseline is for.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from choreolang.compiler.paths import Array, Element, Pose
from choreolang.models import halved_omega

STEP_S = 0.1
REACHED_M = 0.3
MIN_SPEED_M_S = 0.1
ANGULAR_LIMIT_RAD_S = math.pi / 2
MAX_RUN_S = 3600.0
"""A waypoint not reached within this is reported rather than driven for ever."""


@dataclass(frozen=True)
class ThesisRun:
    """One run driven by the thesis controllers.

    `samples` are leader samples [t, x, y, theta, v, omega, s, kappa] with t and s from the
    run's start; `boundaries` the (t, s) at which each element starts and the last one ends;
    `failure` the index of an element whose waypoint was never reached.
    """

    samples: Array
    boundaries: tuple[tuple[float, float], ...]
    end: Pose
    failure: int | None = None


def _arc(pose: Pose, v: float, w: float, dt: float) -> Pose:
    x, y, th = pose
    length = v * dt
    turn = w * dt
    chord = length * float(np.sinc(turn / 2.0 / math.pi))
    return x + chord * math.cos(th + turn / 2), y + chord * math.sin(th + turn / 2), th + turn


def drive_run(
    start: Pose,
    elements: Sequence[Element],
    cruise_m_s: Sequence[float],
    omega_rad_s: Sequence[float],
) -> ThesisRun:
    """Drive `elements` from `start` (at rest) and stop when the last one is done.

    `cruise_m_s[i]` is the cruise speed during element i, `omega_rad_s[i]` a circle's desired
    angular speed (ignored for moves).
    """
    pose = start
    t = s = 0.0
    rows = [[0.0, pose[0], pose[1], pose[2], 0.0, 0.0, 0.0, 0.0]]
    boundaries = [(0.0, 0.0)]
    k = 0
    swept = 0.0
    polar = None
    steps = 0
    while k < len(elements):
        e = elements[k]
        if e.kind == "move":
            gx, gy = e.end[0] - pose[0], e.end[1] - pose[1]
            c, sn = math.cos(pose[2]), math.sin(pose[2])
            fx, fy = c * gx + sn * gy, -sn * gx + c * gy
            if math.hypot(fx, fy) < REACHED_M:
                k += 1
                boundaries.append((t, s))
                polar = None
                continue
            v = min(max(1.5 * fx, MIN_SPEED_M_S), cruise_m_s[k])
            w = 2.0 * math.atan2(fy, fx)
        else:
            r = e.radius_m
            cx, cy = e.start[0] - r * math.sin(e.start[2]), e.start[1] + r * math.cos(e.start[2])
            angle = math.atan2(pose[1] - cy, pose[0] - cx)
            if polar is None:
                polar = math.atan2(e.start[1] - cy, e.start[0] - cx)
                swept = math.copysign(1.0, r) * math.remainder(angle - polar, 2 * math.pi)
            else:
                swept += math.copysign(1.0, r) * math.remainder(angle - polar, 2 * math.pi)
            polar = angle
            if swept >= abs(e.turn_rad):
                k += 1
                boundaries.append((t, s))
                polar = None
                continue
            omega = halved_omega(omega_rad_s[k], r, cruise_m_s[k])
            r_real = math.hypot(pose[0] - cx, pose[1] - cy)
            v = omega * abs(r)
            w = math.copysign(1.0, r) * omega * (1.0 - 5.0 * (abs(r) - r_real))
        w = min(max(w, -ANGULAR_LIMIT_RAD_S), ANGULAR_LIMIT_RAD_S)
        steps += 1
        if steps * STEP_S > MAX_RUN_S or v <= 0.0:
            return ThesisRun(np.array(rows), tuple(boundaries), pose, failure=k)
        kappa = w / v
        mid = _arc(pose, v, w, STEP_S / 2)
        rows.append([t + STEP_S / 2, mid[0], mid[1], mid[2], v, w, s + v * STEP_S / 2, kappa])
        pose = _arc(pose, v, w, STEP_S)
        t += STEP_S
        s += v * STEP_S
        rows.append([t, pose[0], pose[1], pose[2], v, w, s, kappa])
    if len(rows) > 1:
        rows[-1][4] = rows[-1][5] = rows[-1][7] = 0.0  # stopped
    return ThesisRun(np.array(rows), tuple(boundaries), pose)
