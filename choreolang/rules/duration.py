"""How long the show lasts (C248), reckoned before compiling.

The compiler samples every leader's path and the verifier every robot's slot on a time grid,
so their work grows with the show's length: a show of hours would take minutes and gigabytes
to compile and verify, a show of years never finishes. The checker therefore bounds the show's
length first, from the timeline alone: `nominal_durations` is a lower bound on when each unit
can end, which is cheap (one pass over the steps) and never more than the compiled show lasts.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

from choreolang import codes
from choreolang.ast import Circle, Instruction, Move, Speed, Spin, Wait
from choreolang.diagnostics import Diagnostic
from choreolang.models import MIN_SPEED_M_S, RobotModel, cruise_speed_m_s, halved_omega
from choreolang.rules.base import Stage, rule
from choreolang.rules.context import Context
from choreolang.timeline import Unit, nominal_length_m

MAX_SHOW_S = 3600.0  # a show in front of an audience lasts at most an hour
MAX_PATH_M = 10_000.0  # an hour at 2.8 m/s; the compiler samples paths every few centimetres


@dataclass(frozen=True)
class Crossing:
    """The instruction during which the show's nominal length passes a limit: `MAX_SHOW_S`
    (`in_time`) or `MAX_PATH_M` of driving."""

    instruction: Instruction
    unit: Unit
    in_time: bool
    end: float  # the lower bound on when (s) or after how far (m) that instruction ends


@dataclass(frozen=True)
class Length:
    """Lower bounds on the whole show's length: how long it lasts, how far a leader drives."""

    duration_s: float
    path_m: float


def step_duration_s(step: Instruction, cruise_m_s: float, models: list[RobotModel]) -> float:
    """A lower bound on how long one step takes: driving at the cruise speed (which no leader
    exceeds), an arc at its halved ω (the compiler's rule), spinning at the fastest member's
    ω_max, waiting as written; everything else 0."""
    if isinstance(step, Move):
        return nominal_length_m(step) / cruise_m_s
    if isinstance(step, Circle):
        sweep = math.radians(max(step.angle_deg.value, 0.0))
        omega = halved_omega(step.omega_rad_s.value, step.radius_m.value, cruise_m_s)
        return sweep / omega if omega > 0 else 0.0
    if isinstance(step, Spin):
        return math.radians(abs(step.angle_deg.value)) / max(m.w_max_rad_s for m in models)
    if isinstance(step, Wait):
        return max(step.seconds.value, 0.0)
    return 0.0


def show_crossings(
    context: Context, limit_s: float = MAX_SHOW_S, limit_m: float = MAX_PATH_M
) -> tuple[list[Crossing], Length]:
    """Where each unit's timeline passes `limit_s` or `limit_m` of driving, counting from the
    show's start, and the lower bounds on the whole show's length.

    Units run in parallel and a unit starts when its parents have ended, so a unit's nominal
    start is the latest end of its parents (and its leader has driven the longest of their
    paths). A unit that starts past a limit only continues a crossing already reported in a
    parent, and is not reported again.
    """
    end: dict[int, tuple[float, float, float]] = {}  # unit -> (time, path, cruise) at its end
    found = []
    for unit in context.show.units:
        models = [m for r in sorted(unit.roles) if (m := context.role_models.get(r)) is not None]
        if not models:
            return [], Length(0.0, 0.0)  # unknown models are reported (C204): no limits known
        if unit.parents:
            t = max(end[p][0] for p in unit.parents)
            path = max(end[p][1] for p in unit.parents)
            cruise = min(end[p][2] for p in unit.parents)
        else:
            t, path, cruise = 0.0, 0.0, cruise_speed_m_s(models)
        crossed_s, crossed_m = t > limit_s, path > limit_m
        for step in unit.steps:
            if isinstance(step, Speed) and step.speed_m_s.value >= MIN_SPEED_M_S:
                cruise = step.speed_m_s.value
            t += step_duration_s(step, cruise, models)
            if isinstance(step, Move | Circle):
                path += nominal_length_m(step)
            if t > limit_s and not crossed_s:
                found.append(Crossing(step, unit, True, t))
                crossed_s = True
            elif path > limit_m and not crossed_m:
                found.append(Crossing(step, unit, False, path))
                crossed_m = True
        end[unit.id] = (t, path, cruise)
    ends = end.values()
    return found, Length(
        max((e[0] for e in ends), default=0.0), max((e[1] for e in ends), default=0.0)
    )


def _duration(seconds: float) -> str:
    if seconds < 2 * 3600:
        return f"{seconds / 60:.1f} min"
    hours = seconds / 3600
    return f"{hours:,.0f} h" if hours < 1e9 else f"{hours:.1e} h"


def _distance(metres: float) -> str:
    return f"{metres / 1000:,.0f} km" if metres < 1e12 else f"{metres / 1000:.1e} km"


@rule(Stage.CHECK, codes.SHOW_TOO_LONG)
def show_length(context: Context) -> Iterator[Diagnostic]:
    """The show lasts at most an hour."""
    if context.structure_failed:
        return
    crossings, length = show_crossings(context)
    for crossing in crossings:
        group = crossing.unit.group
        who = f"the subformation `{group}`" if group else "the formation"
        if crossing.in_time:
            message = (
                f"the show would last at least {_duration(length.duration_s)}, more than an "
                f"hour: {who} passes the hour during this instruction"
            )
            label = f"ends at {_duration(crossing.end)} at the earliest"
        else:
            message = (
                f"the show would drive {_distance(length.path_m)}, more than "
                f"{_distance(MAX_PATH_M)}: {who} passes {_distance(MAX_PATH_M)} during this "
                "instruction"
            )
            label = f"{_distance(crossing.end)} driven by its end"
        yield codes.SHOW_TOO_LONG.at(
            crossing.instruction.span,
            message,
            label=label,
            hint="a show lasts at most an hour and drives at most 10 km; check the numbers of "
            "this line (metres, degrees, seconds), or split the show into several scenarios",
        )
