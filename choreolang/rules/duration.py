"""How long the show lasts (C248) and how slow a cruise speed may be (C249), before compiling.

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
from choreolang.models import RobotModel, cruise_speed_m_s, halved_omega
from choreolang.rules.base import Stage, rule
from choreolang.rules.context import Context, metres
from choreolang.timeline import Unit

MAX_SHOW_S = 3600.0  # a show in front of an audience lasts at most an hour
MIN_SPEED_M_S = 0.01  # 1 cm/s: slower is standing still to the eye, and below what drives hold


@dataclass(frozen=True)
class Crossing:
    """The instruction during which the show's nominal length passes `MAX_SHOW_S`."""

    instruction: Instruction
    unit: Unit
    end_s: float  # the lower bound on when that instruction ends


def too_slow(speed: Speed) -> bool:
    """True for a positive `speed` under `MIN_SPEED_M_S` (zero and less are C245)."""
    return 0 < speed.speed_m_s.value < MIN_SPEED_M_S


def step_duration_s(step: Instruction, cruise_m_s: float, models: list[RobotModel]) -> float:
    """A lower bound on how long one step takes: driving at the cruise speed (which no leader
    exceeds), an arc at its halved ω (the compiler's rule), spinning at the fastest member's
    ω_max, waiting as written; everything else 0."""
    if isinstance(step, Move):
        return max(step.distance_m.value, 0.0) / cruise_m_s
    if isinstance(step, Circle):
        sweep = math.radians(max(step.angle_deg.value, 0.0))
        omega = halved_omega(step.omega_rad_s.value, step.radius_m.value, cruise_m_s)
        return sweep / omega if omega > 0 else 0.0
    if isinstance(step, Spin):
        return math.radians(abs(step.angle_deg.value)) / max(m.w_max_rad_s for m in models)
    if isinstance(step, Wait):
        return max(step.seconds.value, 0.0)
    return 0.0


def show_crossings(context: Context, limit_s: float = MAX_SHOW_S) -> tuple[list[Crossing], float]:
    """Where each unit's timeline passes `limit_s`, counting from the show's start, and the
    lower bound on the whole show's length.

    Units run in parallel and a unit starts when its parents have ended, so a unit's nominal
    start is the latest end of its parents. A unit that starts after the limit only continues a
    crossing already reported in a parent, and is not reported again.
    """
    end: dict[int, float] = {}
    cruise_at_end: dict[int, float] = {}
    found = []
    for unit in context.show.units:
        models = [m for r in sorted(unit.roles) if (m := context.role_models.get(r)) is not None]
        if not models:
            return [], 0.0  # unknown models are reported (C204); their limits are unknown
        if unit.parents:
            t = max(end.get(p, 0.0) for p in unit.parents)
            cruise = min(cruise_at_end.get(p, math.inf) for p in unit.parents)
        else:
            t, cruise = 0.0, cruise_speed_m_s(models)
        crossed = t > limit_s
        for step in unit.steps:
            if isinstance(step, Speed) and step.speed_m_s.value >= MIN_SPEED_M_S:
                cruise = step.speed_m_s.value
            t += step_duration_s(step, cruise, models)
            if t > limit_s and not crossed:
                found.append(Crossing(step, unit, t))
                crossed = True
        end[unit.id] = t
        cruise_at_end[unit.id] = cruise
    return found, max(end.values(), default=0.0)


def _duration(seconds: float) -> str:
    if seconds < 2 * 3600:
        return f"{seconds / 60:.0f} min"
    hours = seconds / 3600
    return f"{hours:,.0f} h" if hours < 1e9 else f"{hours:.1e} h"


@rule(Stage.CHECK, codes.SHOW_TOO_LONG)
def show_length(context: Context) -> Iterator[Diagnostic]:
    """The show lasts at most an hour."""
    if context.structure_failed:
        return
    crossings, total_s = show_crossings(context)
    for crossing in crossings:
        group = crossing.unit.group
        who = f"the subformation `{group}`" if group else "the formation"
        yield codes.SHOW_TOO_LONG.at(
            crossing.instruction.span,
            f"the show would last at least {_duration(total_s)}, more than an hour: "
            f"{who} passes the hour during this instruction",
            label=f"ends at {_duration(crossing.end_s)} at the earliest",
            hint="a show lasts at most an hour; check the numbers of this line (metres, "
            "degrees, seconds), or split the show into several scenarios",
        )


@rule(Stage.CHECK, codes.SPEED_TOO_SLOW)
def slow_speeds(context: Context) -> Iterator[Diagnostic]:
    """`speed` is at least 0.01 m/s."""
    for speed in (i for i in context.program.body if isinstance(i, Speed) and too_slow(i)):
        v = speed.speed_m_s
        yield codes.SPEED_TOO_SLOW.at(
            v.span,
            f"`speed {v.text}` is under the slowest cruise speed, {metres(MIN_SPEED_M_S)} m/s",
            label="too slow",
            hint=f"write a speed of at least {metres(MIN_SPEED_M_S)} m/s such as `0.5`; to "
            "stand still, use `wait SECONDS`",
        )
