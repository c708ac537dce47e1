"""Hand-built stand-ins for compiled plans of the thesis's listings, for the simulator's tests
and benchmark while the compiler (choreolang/compiler) has not landed.

A leader's route is a list of legs — straights, and corners made of a clothoid ramp, an arc and
a ramp (continuous curvature, as the smooth leader's) — driven at a speed profile that keeps
every member's slot within the sim2d limits (the formation slows in a curve, like the compiler
must). They are *equivalent* plans: same formation offsets, same nominal legs and turns as the
listings, corners rounded at a radius of our choosing; not byte-identical to what the compiler
will emit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from choreo_runtime.geometry import compose
from choreo_runtime.plan import Plan, load_plan, seal_plan

from tests.runtime.plan_fixtures import SIM2D, ExactPath, sample_leader, segment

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


def _finish(content: dict) -> Plan:
    return load_plan(seal_plan(content))


def _content(leaders, assignments, duration, events=()):
    # Version 1: the speed profiles here are sized for slots at σ = λ − Δs (the Frenet rule);
    # under version 2's own-track slots they would not keep every slot within its limits.
    return {
        "version": 1,
        "duration": duration,
        "robots": {role: dict(SIM2D) for role in assignments},
        "leaders": [{"id": k, "samples": v} for k, v in leaders.items()],
        "assignments": assignments,
        "events": list(events),
    }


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


def listing_7_1(cruise_m_s: float = 0.5) -> Plan:
    """Listing 7.1: `row R1,R2 0 1.2`, `move 2 0`, `move 2 -90`, `move 4 90`."""
    legs = corners_for([(2.0, 0.0), (2.0, -90.0), (4.0, 90.0)], radius_m=0.75, ramp_m=0.4)
    offsets = {"R1": (0.5, 0.6), "R2": (0.5, -0.6)}
    make, end, _ = leader_samples(legs, (0.0, 0.0, 0.0), 0.0, 0.0, 0.6, 0.5, cruise_m_s)
    duration = math.ceil((end + 1.0) * 10) / 10
    assignments = {r: [segment(0.0, duration, off)] for r, off in offsets.items()}
    return _finish(_content({"L0": make(duration)}, assignments, duration))


def listing_7_2(cruise_m_s: float = 0.5) -> Plan:
    """Listing 7.2: a row of two through a corner and a 270° circle (ω 0.1 rad/s), then a
    split into two one-robot formations, each with its own leader (newVL), turning away from
    each other and back."""
    first = corners_for([(2.0, 0.0), (2.0, -90.0)], radius_m=0.75, ramp_m=0.4)
    legs0 = [*first, ("corner", 270.0, 2.0, 0.5), ("line", 1.0)]
    offsets = {"R1": (0.5, 0.6), "R2": (0.5, -0.6)}
    # circle 2 270 0.1: v = ω·r = 0.2 m/s on the arc.
    make0, end0, _ = leader_samples(
        legs0, (0.0, 0.0, 0.0), 0.0, 0.0, 0.6, 0.5, cruise_m_s, {len(legs0) - 2: 0.2}
    )
    split_s = math.ceil((end0 + 0.5) * 10) / 10
    # newVL: each robot's new leader 0.5 m ahead of its slot when the split happens.
    draft = _finish(
        _content(
            {"L0": make0(split_s)},
            {r: [segment(0.0, split_s, off)] for r, off in offsets.items()},
            split_s,
        )
    )
    turns = {"R1": 1.0, "R2": -1.0}
    leaders = {"L0": make0(split_s)}
    assignments: dict[str, list] = {}
    ends = []
    makers = {}
    for k, role in enumerate(("R1", "R2"), start=1):
        slot = draft.slot_pose(role, split_s)
        start = compose(slot, (0.5, 0.0, 0.0))
        sign = turns[role]
        # move 1 ±30 from standstill, move 1 ±90, move 2.5 ±90 (rounded like the others).
        legs = [
            ("corner", sign * 30.0, 1.0, 0.2),
            ("line", 0.6),
            ("corner", sign * 90.0, 0.75, 0.3),
            ("line", 0.1),
            ("corner", sign * 90.0, 0.75, 0.3),
            ("line", 1.6),
        ]
        make, end, _ = leader_samples(legs, start, 0.0, split_s, 0.0, 0.5, cruise_m_s)
        makers[f"L{k}"] = make
        ends.append(end)
        assignments[role] = [
            segment(0.0, split_s, offsets[role]),
            segment(split_s, 0.0, (0.5, 0.0), leader=f"L{k}"),
        ]
    duration = math.ceil((max(ends) + 1.0) * 10) / 10
    for role in assignments:
        assignments[role][1]["t1"] = duration
    leaders = {"L0": make0(duration)}
    for leader_id, make in makers.items():
        leaders[leader_id] = make(duration)
    return _finish(_content(leaders, assignments, duration))


def square_plan(row_gap_m: float = 2.0, cruise_m_s: float = 0.7) -> Plan:
    """A stand-in for Listing 6.3 with its row gap widened: `square R1,R2;R3,R4 GAP 1;1`
    driving its route as one formation (2 m, a right turn, 4 m, the columns' zig-zag legs as
    one, and `circle -3 270 0.1`)."""
    legs = corners_for(
        [(2.0, 0.0), (4.0, -90.0), (2.0, 45.0), (3.0, -45.0), (2.0, 0.0)],
        radius_m=1.5,
        ramp_m=0.5,
    )
    legs += [("corner", -270.0, 3.0, 0.5)]
    behind = 0.5 + row_gap_m
    offsets = {
        "R1": (0.5, 0.5),
        "R2": (0.5, -0.5),
        "R3": (behind, 0.5),
        "R4": (behind, -0.5),
    }
    make, end, _ = leader_samples(
        legs, (0.0, 0.0, 0.0), 0.0, 0.0, 0.5, behind, cruise_m_s, {len(legs) - 1: 0.3}
    )
    duration = math.ceil((end + 1.0) * 10) / 10
    assignments = {r: [segment(0.0, duration, off)] for r, off in offsets.items()}
    return _finish(_content({"L0": make(duration)}, assignments, duration))


def grid_plan(rows: int, columns: int, gap_m: float = 2.2, spacing_m: float = 1.4) -> Plan:
    """A `grid` of rows × columns robots driving a long gentle S (for the fleet benchmark)."""
    legs = corners_for([(4.0, 0.0), (6.0, 30.0), (6.0, -30.0), (4.0, 0.0)], 8.0, 1.0)
    offsets = {}
    half = 0.5 * spacing_m * (columns - 1)
    n = 0
    for r in range(rows):
        for c in range(columns):
            n += 1
            offsets[f"R{n}"] = (0.5 + r * gap_m, half - c * spacing_m)
    make, end, _ = leader_samples(
        legs, (0.0, 0.0, 0.0), 0.0, 0.0, half, 0.5 + (rows - 1) * gap_m, 0.7
    )
    duration = math.ceil((end + 1.0) * 10) / 10
    assignments = {r: [segment(0.0, duration, off)] for r, off in offsets.items()}
    return _finish(_content({"L0": make(duration)}, assignments, duration))


def compiled(example: str) -> Plan | None:
    """The plan of `examples/<example>.choreo` from the compiler, or None while there is no
    compiler (then the tests fall back on the stand-ins above)."""
    import importlib.util
    from pathlib import Path

    if importlib.util.find_spec("choreolang.compiler") is None:
        return None
    from choreolang import timeline
    from choreolang.compiler import compile_program
    from choreolang.pipeline import check_bytes

    path = Path(__file__).resolve().parent.parent / "examples" / f"{example}.choreo"
    checked = check_bytes(str(path), path.read_bytes())
    assert checked.program is not None and not checked.has_errors, checked.diagnostics
    show, _ = timeline.build(checked.program)
    result = compile_program(checked.source, checked.program, show)
    assert result.plan is not None, result.diagnostics
    return load_plan(result.plan)
