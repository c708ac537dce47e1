"""Plans for the simulator's and the verifier's tests: the compiled plans of the examples
(`compiled`), and leader routes for hand-built plans (tests/verify_plans.py).

A leader's route is a list of legs — straights, and corners made of a clothoid ramp, an arc and
a ramp (continuous curvature, as the smooth leader's) — driven at a speed profile that keeps
every member's slot within the sim2d limits (the formation slows in a curve, as the compiler
does). Plans built from them are *equivalent* plans (same formation offsets, nominal legs and
turns as a scenario, corners rounded at a radius of our choosing), not what the compiler emits.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from choreo_runtime.plan import Plan

from tests.compiler_support import EXAMPLES, plan_of
from tests.runtime.plan_fixtures import ExactPath, sample_leader

# A leg: ("line", length_m) | ("corner", angle_deg, radius_m, ramp_m); a `circle` is a corner
# of its radius and angle (with short ramps in and out, as a continuous-curvature path needs).
Leg = tuple


def pieces(legs: Sequence[Leg]) -> list[tuple[float, float, float]]:
    """ExactPath pieces (length, kappa0, kappa1) of the legs."""
    out: list[tuple[float, float, float]] = []
    for leg in legs:
        if leg[0] == "line":
            if leg[1] > 0:
                out.append((leg[1], 0.0, 0.0))
        elif leg[0] == "corner":
            angle = math.radians(leg[1])
            radius, ramp = leg[2], leg[3]
            kappa = math.copysign(1.0 / radius, angle)
            arc = abs(angle) - ramp / radius  # each ramp turns kappa·ramp/2
            assert arc > 0, "ramps longer than the corner"
            out += [(ramp, 0.0, kappa), (arc * radius, kappa, kappa), (ramp, kappa, 0.0)]
        else:
            raise ValueError(leg)
    return out


def corner_tangent_m(angle_deg: float, radius_m: float, ramp_m: float) -> float:
    """How far before (and after) the nominal corner point a symmetric corner begins."""
    path = ExactPath(pieces([("corner", angle_deg, radius_m, ramp_m)]), tail_m=0.0, step_m=1e-4)
    total = path.knots[-1]
    x, y = path.point(np.array([total]))
    # End point = T·(1, 0) + T·(cos a, sin a): solve for T along the incoming direction.
    a = math.radians(angle_deg)
    return float(y[0] / math.sin(a)) if abs(math.sin(a)) > 1e-9 else float(x[0] / 2)


def speed_profile(
    path: ExactPath,
    length_m: float,
    lateral_m: float,
    behind_m: float,
    cruise_m_s: float,
    a_m_s2: float = 0.25,
    v_max_m_s: float = 1.0,
    w_max_rad_s: float = 1.2,
    t_start_s: float = 0.0,
    v_fixed: Sequence[tuple[float, float, float]] = (),
):
    """From rest to rest over `length_m`, as fast as `cruise_m_s`, `a_m_s2` and every slot
    allow: a slot `lateral_m` to the side drives (1 + κ·lateral) times the leader's speed and
    turns at v·κ; slots lie up to `behind_m` behind on the path. `v_fixed` (s0, s1, v) caps
    the speed on stretches (a `circle`'s requested ω · r)."""
    ds = 0.005
    s = np.arange(0.0, length_m + ds / 2, ds)
    kappa = np.abs(path.kappa(s))
    # A slot behind the leader sees the curvature the leader saw up to behind_m earlier.
    window = math.ceil((behind_m + 0.2) / ds)
    k_near = np.array([kappa[max(0, i - window) : i + 41].max() for i in range(len(s))])
    lim = np.minimum(cruise_m_s, 0.9 * v_max_m_s / (1.0 + k_near * lateral_m))
    with np.errstate(divide="ignore"):
        lim = np.minimum(lim, np.where(k_near > 0, 0.9 * w_max_rad_s / k_near, np.inf))
    for s0, s1, v in v_fixed:
        lim = np.where((s >= s0 - 0.7) & (s <= s1 + 0.2), np.minimum(lim, v), lim)
    v = lim.copy()
    v[0] = 0.0
    for i in range(1, len(s)):  # accelerate
        v[i] = min(v[i], math.sqrt(v[i - 1] ** 2 + 2 * a_m_s2 * ds))
    v[-1] = 0.0
    for i in range(len(s) - 2, -1, -1):  # brake
        v[i] = min(v[i], math.sqrt(v[i + 1] ** 2 + 2 * a_m_s2 * ds))
    mid = np.maximum(0.5 * (v[1:] + v[:-1]), 1e-6)
    t = np.concatenate([[0.0], np.cumsum(ds / mid)])
    total_s = float(t[-1])

    def profile(times: np.ndarray):
        tau = np.clip(np.asarray(times, dtype=float) - t_start_s, 0.0, total_s)
        return np.interp(tau, t, s), np.interp(tau, t, v)

    return profile, total_s


def leader_samples(
    legs: Sequence[Leg],
    start_pose: tuple[float, float, float],
    duration_s: float,
    t_from_s: float,
    lateral_m: float,
    behind_m: float,
    cruise_m_s: float,
    v_fixed_legs: dict[int, float] | None = None,
):
    """Samples of a leader driving `legs` from `start_pose`, starting at `t_from_s`; with the
    time it stops."""
    ps = pieces(legs)
    path = ExactPath(ps, pose=start_pose, tail_m=5.0)
    length = sum(p[0] for p in ps)
    fixed = []
    if v_fixed_legs:
        s0 = 0.0
        for i, leg in enumerate(legs):
            n = sum(p[0] for p in pieces([leg]))
            if i in v_fixed_legs:
                fixed.append((s0, s0 + n, v_fixed_legs[i]))
            s0 += n
    profile, drive_s = speed_profile(
        path, length, lateral_m, behind_m, cruise_m_s, t_start_s=t_from_s, v_fixed=fixed
    )
    end = t_from_s + drive_s
    return (lambda d: sample_leader(path, profile, d, 10.0, t_from_s)), end, path


def corners_for(legs_nominal: Sequence[tuple[float, float]], radius_m: float, ramp_m: float):
    """Legs from thesis `move X THETA` pairs: each turn is rounded (radius, ramps) and the
    straights on either side are shortened by its tangent length, so the route keeps to the
    nominal legs and ends at the nominal final pose."""
    legs: list[Leg] = []
    for dist, theta in legs_nominal:
        tangent = 0.0
        if theta != 0.0:
            tangent = corner_tangent_m(theta, radius_m, ramp_m)
            assert legs and legs[-1][0] == "line", "a turn needs a straight before it"
            legs[-1] = ("line", legs[-1][1] - tangent)
            legs.append(("corner", theta, radius_m, ramp_m))
        legs.append(("line", dist - tangent))
    assert all(leg[1] >= 0.0 for leg in legs if leg[0] == "line"), "corners overlap"
    return legs


def compiled(example: str) -> Plan:
    """The compiled plan of `examples/<example>.choreo`."""
    return plan_of((EXAMPLES / f"{example}.choreo").read_text(encoding="utf-8"))
