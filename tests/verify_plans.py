"""Hand-built plans for the verifier's tests, with the scenario text they stand for.

Until the compiler lands these are the verifier's inputs: plans built from leader routes
(`tests.sim_plans`: clothoid-rounded corners, limit-aware speed profiles) and sealed with
`seal_plan`, with events carrying the line numbers of the scenario text beside them, so that
diagnostics can be checked for the lines they point at. They are *equivalent* plans (same
formations, legs and turns as the scenarios), not what the compiler will emit byte for byte.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from choreo_runtime import Plan, load_plan, seal_plan, turn_duration_s
from choreo_runtime.geometry import compose, relative

from choreolang.ast import Program
from choreolang.models import CATALOGUE
from choreolang.parser import parse
from choreolang.source import SourceFile
from tests.runtime.plan_fixtures import segment
from tests.sim_plans import corners_for, leader_samples

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def robot(model: str) -> dict:
    """The plan's robot entry for a catalogue model."""
    return CATALOGUE[model].plan_entry()


@dataclass(frozen=True)
class Show:
    """A plan with the scenario it stands for."""

    plan: Plan
    source: SourceFile
    program: Program


def _show(text: str, content: dict, name: str = "show.choreo") -> Show:
    source = SourceFile(name, text)
    parsed = parse(source)
    assert parsed.program is not None, parsed.diagnostics
    return Show(load_plan(seal_plan(content)), source, parsed.program)


def _times_at(samples: list[list[float]], s_m: Sequence[float]) -> list[float]:
    """When a leader (its samples) reaches the arc lengths `s_m`."""
    table = np.array(samples)
    t, s = table[:, 0], table[:, 6]
    moving = np.r_[True, np.diff(s) > 0]  # np.interp needs increasing arc lengths
    return [float(np.interp(v, s[moving], t[moving])) for v in s_m]


def _move_events(
    samples: list[list[float]],
    lengths_m: Sequence[float],
    lines: Sequence[int],
    roles: Sequence[str],
    group: str | None = None,
    kind: str = "move",
) -> list[dict]:
    """One event per consecutive stretch of the leader's route (nominal lengths)."""
    bounds = np.concatenate([[0.0], np.cumsum(lengths_m)])
    total = float(np.array(samples)[-1, 6])
    bounds = np.minimum(bounds * total / bounds[-1], total)
    times = _times_at(samples, bounds)
    return [
        {
            "t": times[k],
            "t_end": times[k + 1],
            "kind": kind,
            "line": line,
            "roles": list(roles),
            "group": group,
        }
        for k, line in enumerate(lines)
    ]


def _formation_event(t: float, line: int, roles: Sequence[str], group: str | None = None) -> dict:
    return {"t": t, "kind": "formation", "line": line, "roles": list(roles), "group": group}


def _content(robots: dict, leaders: dict, assignments: dict, duration: float, events, spins=None):
    # Version 1 (slots at σ = λ − Δs), as the routes and speed profiles of tests.sim_plans are
    # sized for; `version` 2 is what the compiler writes (tests that need it say so).
    content = {
        "version": 1,
        "duration": duration,
        "robots": robots,
        "leaders": [{"id": k, "samples": v} for k, v in leaders.items()],
        "assignments": assignments,
        "events": sorted(events, key=lambda e: (e["t"], e["line"])),
    }
    if spins:
        content["spins"] = spins
    return content


def _leader_at(slot_front: Sequence[tuple[float, float, float]]) -> tuple[float, float, float]:
    """newVL: 0.5 m ahead of the foremost front-row robot, midway between its outermost ones."""
    heading = slot_front[0][2]
    c, s = math.cos(heading), math.sin(heading)
    mx = sum(p[0] for p in slot_front) / len(slot_front)
    my = sum(p[1] for p in slot_front) / len(slot_front)
    ahead = max((p[0] - mx) * c + (p[1] - my) * s for p in slot_front)
    return (mx + (ahead + 0.5) * c, my + (ahead + 0.5) * s, heading)


def _offset_in(leader_start: tuple[float, float, float], slot) -> tuple[float, float]:
    """A slot's offset (ds, d) from a new leader at its first sample (its path runs straight
    back behind it)."""
    along, across, _ = relative(leader_start, slot)
    return (-along, across)


def _draft(robots: dict, leaders: dict, assignments: dict, duration: float) -> Plan:
    return load_plan(seal_plan(_content(robots, leaders, assignments, duration, [])))


# ---------------------------------------------------------------------------- Listing 6.3


def listing_6_3(models: Sequence[str] = ("sim2d",) * 4, corner_radius_m: float = 1.5) -> Show:
    """examples/thesis-6.3.choreo: a square, a split into two columns that move apart and back,
    the merge into the square (newVL) and `circle -3 270 0.1`; robots of `models` (R1..R4).

    `corner_radius_m` rounds the formation's right turn (`move 4 -90`).
    """
    text = (EXAMPLES / "thesis-6.3.choreo").read_text()
    roles = ("R1", "R2", "R3", "R4")
    if models != ("sim2d",) * 4:
        header = "robots " + " ".join(f"{r}:{m}" for r, m in zip(roles, models, strict=True))
        text = text.replace("robots R1 R2 R3 R4", header)
    robots = {r: robot(m) for r, m in zip(roles, models, strict=True)}
    v_slowest = min(CATALOGUE[m].v_max_m_s for m in models)
    cruise = 0.7 * v_slowest
    square = {"R1": (0.5, 0.5), "R2": (0.5, -0.5), "R3": (1.7, 0.5), "R4": (1.7, -0.5)}

    legs0 = corners_for([(2.0, 0.0), (4.0, -90.0)], radius_m=corner_radius_m, ramp_m=0.5)
    make0, end0, _ = leader_samples(legs0, (0.0, 0.0, 0.0), 0.0, 0.0, 0.5, 1.7, cruise)
    t_split = math.ceil((end0 + 0.5) * 10) / 10
    draft = _draft(
        robots,
        {"L0": make0(t_split)},
        {r: [segment(0, t_split, o)] for r, o in square.items()},
        t_split,
    )
    events = [_formation_event(0.0, 8, roles)]
    events += _move_events(make0(t_split), [2.0, 4.0], [9, 10], roles)

    # The columns: each with a leader 0.5 m ahead of its front robot; zig-zag apart and back.
    columns = {
        "L1": ("R1", "R3", 1.0, "group1", (18, 20, 22, 24), 13),
        "L2": ("R2", "R4", -1.0, "group2", (19, 21, 23, 25), 14),
    }
    makers, ends, starts, offsets = {}, {}, {}, {}
    for leader, (front, back, sign, group, lines, formation_line) in columns.items():
        start = compose(draft.slot_pose(front, t_split), (0.5, 0.0, 0.0))
        starts[leader] = start
        offsets[front] = (0.5, 0.0)
        offsets[back] = _offset_in(start, draft.slot_pose(back, t_split))
        legs = [
            ("corner", sign * 45.0, 1.5, 0.3),
            ("line", 0.3),
            ("corner", -sign * 45.0, 1.5, 0.3),
            ("line", 1.8),
            ("corner", -sign * 45.0, 1.5, 0.3),
            ("line", 0.3),
            ("corner", sign * 45.0, 1.5, 0.3),
            ("line", 1.4),
        ]
        make, end, _ = leader_samples(legs, start, 0.0, t_split, 0.0, 1.7, cruise)
        makers[leader], ends[leader] = make, end
        events.append(_formation_event(t_split, formation_line, (front, back), group))
        events += _move_events(make(end), [1.0, 3.0, 1.0, 2.0], lines, (front, back), group)
    events.append({"t": t_split, "kind": "newVL", "line": 15, "roles": list(roles)})
    t_merge = math.ceil((max(ends.values()) + 0.5) * 10) / 10

    def assignments(until: float, merged: dict | None = None) -> dict:
        out = {}
        for leader, (front, back, *_rest) in columns.items():
            for role in (front, back):
                out[role] = [
                    segment(0.0, t_split, square[role]),
                    segment(
                        t_split, until if merged is None else t_merge, offsets[role], leader=leader
                    ),
                ]
                if merged is not None:
                    out[role].append(merged[role])
        return out

    leaders = {"L0": make0(t_merge), "L1": makers["L1"](t_merge), "L2": makers["L2"](t_merge)}
    draft = _draft(robots, leaders, assignments(t_merge), t_merge)
    start3 = _leader_at([draft.slot_pose("R1", t_merge), draft.slot_pose("R2", t_merge)])
    make3, end3, _ = leader_samples(
        [("corner", -270.0, 3.0, 0.5)], start3, 0.0, t_merge, 0.5, 1.7, cruise, {0: 0.3}
    )
    duration = math.ceil((end3 + 1.0) * 10) / 10
    merged = {
        r: segment(
            t_merge,
            duration,
            _offset_in(start3, draft.slot_pose(r, t_merge)),
            square[r],
            leader="L3",
        )
        for r in roles
    }
    leaders = {
        "L0": make0(duration),
        "L1": makers["L1"](duration),
        "L2": makers["L2"](duration),
        "L3": make3(duration),
    }
    events.append(_formation_event(t_merge, 28, roles))
    events.append({"t": t_merge, "kind": "newVL", "line": 29, "roles": list(roles)})
    events += _move_events(make3(duration), [1.0], [31], roles, kind="circle")
    content = _content(robots, leaders, assignments(duration, merged), duration, events)
    return _show(text, content, "thesis-6.3.choreo")


# ---------------------------------------------------------------------------- small shows


def _row_pair(spacing_m: float, distance_m: float, models=("sim2d", "sim2d")):
    """Two robots side by side driving `distance_m` straight: (robots, offsets, make, end)."""
    robots = {"R1": robot(models[0]), "R2": robot(models[1])}
    offsets = {"R1": (0.5, spacing_m / 2), "R2": (0.5, -spacing_m / 2)}
    make, end, _ = leader_samples(
        [("line", distance_m)], (0.0, 0.0, 0.0), 0.0, 0.0, spacing_m / 2, 0.5, 0.7
    )
    return robots, offsets, make, end


SPLIT_CROSSING = """\
robots R1 R2
groups
left R1
right R2
start
row R1,R2 0 2.0
move 2 0
row R1 0 0
row R2 0 0
newVL
move 3 -40 left
move 3 40 right
"""


def split_crossing(turn_deg: float = 40.0) -> Show:
    """Two one-robot groups that split from a row 2 m wide and drive into each other's path
    at the same time (`turn_deg` towards each other); 0 keeps them on parallel paths."""
    robots, offsets, make0, end0 = _row_pair(2.0, 2.0)
    t_split = math.ceil((end0 + 0.3) * 10) / 10
    draft = _draft(
        robots,
        {"L0": make0(t_split)},
        {r: [segment(0, t_split, o)] for r, o in offsets.items()},
        t_split,
    )
    events = [_formation_event(0.0, 6, ("R1", "R2"))]
    events += _move_events(make0(t_split), [2.0], [7], ("R1", "R2"))
    makers, ends = {}, []
    for k, (role, sign, group, line) in enumerate(
        (("R1", -1.0, "left", 11), ("R2", 1.0, "right", 12)), start=1
    ):
        start = compose(draft.slot_pose(role, t_split), (0.5, 0.0, 0.0))
        legs = (
            [("corner", sign * turn_deg, 1.0, 0.2), ("line", 2.5)] if turn_deg else [("line", 3.0)]
        )
        make, end, _ = leader_samples(legs, start, 0.0, t_split, 0.0, 0.5, 0.7)
        makers[f"L{k}"] = make
        ends.append(end)
        events.append(_formation_event(t_split, 7 + k, (role,), group))
        events += _move_events(make(end), [3.0], [line], (role,), group)
    duration = math.ceil((max(ends) + 0.5) * 10) / 10
    leaders = {"L0": make0(duration)} | {k: m(duration) for k, m in makers.items()}
    assignments = {
        role: [
            segment(0, t_split, offsets[role]),
            segment(t_split, duration, (0.5, 0.0), leader=f"L{k}"),
        ]
        for k, role in enumerate(("R1", "R2"), start=1)
    }
    return _show(SPLIT_CROSSING, _content(robots, leaders, assignments, duration, events))


SPIN = """\
robots R1 R2
row R1,R2 0 {spacing}
move 2 0
spin 90
"""


def spin_pair(spacing_m: float) -> Show:
    """Two robots side by side drive 2 m, then both spin 90° on the spot (and stay turned)."""
    robots, offsets, make, end = _row_pair(spacing_m, 2.0)
    t_spin = math.ceil((end + 0.5) * 10) / 10
    turn_s = turn_duration_s(math.pi / 2, math.pi, 2.0) * 1.2
    duration = math.ceil((t_spin + turn_s + 1.0) * 10) / 10
    spins = {r: [{"t0": t_spin, "t1": t_spin + turn_s, "angle": math.pi / 2}] for r in offsets}
    events = [_formation_event(0.0, 2, ("R1", "R2"))]
    events += _move_events(make(end), [2.0], [3], ("R1", "R2"))
    events.append(
        {"t": t_spin, "t_end": t_spin + turn_s, "kind": "spin", "line": 4, "roles": ["R1", "R2"]}
    )
    assignments = {r: [segment(0, duration, o)] for r, o in offsets.items()}
    content = _content(robots, {"L0": make(duration)}, assignments, duration, events, spins)
    return _show(SPIN.format(spacing=spacing_m), content)


MORPH = """\
robots R1 R2
row R1,R2 0 1.2
move 2 0
row {arrangement} 0 {spacing}
move 4 0
"""


def formation_change(swap: bool, spacing_to_m: float = 1.2) -> Show:
    """A row of two drives 2 m, then changes formation while driving 4 m: the robots swap
    sides (`swap`) or the row widens to `spacing_to_m`."""
    robots = {"R1": robot("sim2d"), "R2": robot("sim2d")}
    start = {"R1": (0.5, 0.6), "R2": (0.5, -0.6)}
    half = spacing_to_m / 2
    to = (
        {"R1": (0.5, -half), "R2": (0.5, half)} if swap else {"R1": (0.5, half), "R2": (0.5, -half)}
    )
    legs = [("line", 6.0)]
    make, end, _ = leader_samples(legs, (0.0, 0.0, 0.0), 0.0, 0.0, max(half, 0.6), 0.5, 0.7)
    duration = math.ceil((end + 0.5) * 10) / 10
    samples = make(duration)
    t_change, t_end = _times_at(samples, [2.0, 6.0])
    assignments = {
        r: [segment(0, t_change, start[r]), segment(t_change, duration, start[r], to[r])]
        for r in start
    }
    events = [_formation_event(0.0, 2, ("R1", "R2"))]
    events += _move_events(samples, [2.0, 4.0], [3, 5], ("R1", "R2"))
    events.append(_formation_event(t_change, 4, ("R1", "R2")))
    text = MORPH.format(arrangement="R2,R1" if swap else "R1,R2", spacing=spacing_to_m)
    del t_end
    return _show(text, _content(robots, {"L0": samples}, assignments, duration, events))


STRAIGHT = """\
robots R1 R2
row R1,R2 0 1.2
move {distance} 0
"""


def straight_row(distance_m: float, models=("sim2d", "sim2d")) -> Show:
    """A row of two (1.2 m apart) drives `distance_m` straight ahead."""
    robots, offsets, make, end = _row_pair(1.2, distance_m, models)
    duration = math.ceil((end + 0.5) * 10) / 10
    samples = make(duration)
    events = [_formation_event(0.0, 2, ("R1", "R2"))]
    events += _move_events(samples, [distance_m], [3], ("R1", "R2"))
    assignments = {r: [segment(0, duration, o)] for r, o in offsets.items()}
    content = _content(robots, {"L0": samples}, assignments, duration, events)
    return _show(STRAIGHT.format(distance=distance_m), content)
