"""Movement and the extensions' numbers (C240–C247, C249): what the robots can actually drive.

Corners and turns from standstill that take the leader more than 0.3 m off the nominal path,
and movements for which no path within the robots' limits exists, need the compiled path:
they are the compiler's checks (C4xx).
"""

from __future__ import annotations

from collections.abc import Iterator

from choreolang import codes
from choreolang.ast import Circle, Move, Speed, Spin, Wait
from choreolang.diagnostics import Diagnostic
from choreolang.models import CRUISE_FRACTION, MIN_SPEED_M_S
from choreolang.rules.base import Stage, rule
from choreolang.rules.context import Context, metres

RADIUS_MARGIN_M = 1e-9  # |R| equal to an offset is already too tight


@rule(Stage.CHECK, codes.MOVE_BACKWARDS)
def moves(context: Context) -> Iterator[Diagnostic]:
    """`move` never reverses: X ≥ 0."""
    for move in (i for i in context.program.body if isinstance(i, Move)):
        x = move.distance_m
        if x.value < 0:
            yield codes.MOVE_BACKWARDS.at(
                x.span,
                f"`move {x.text}`: the leader never drives backwards",
                label="negative distance",
                hint=f"drive forward: `move {x.text.lstrip('-')} THETA`, with THETA turning "
                "towards where the formation should go",
            )


@rule(Stage.CHECK, codes.CIRCLE_ANGLE_NOT_POSITIVE, codes.CIRCLE_OMEGA_NOT_POSITIVE)
def circle_numbers(context: Context) -> Iterator[Diagnostic]:
    """`circle` has THETA > 0 and OMEGA > 0."""
    for circle in (i for i in context.program.body if isinstance(i, Circle)):
        theta, omega, radius = circle.angle_deg, circle.omega_rad_s, circle.radius_m
        if theta.value <= 0:
            flipped = radius.text[1:] if radius.text.startswith("-") else "-" + radius.text
            hint = "THETA is how far round the arc goes; write it positive"
            if theta.value < 0:
                hint += f", and turn the other way with the sign of R: `circle {flipped} "
                hint += f"{theta.text.lstrip('-')} {omega.text}`"
            yield codes.CIRCLE_ANGLE_NOT_POSITIVE.at(
                theta.span,
                f"the central angle of `circle` must be positive, found `{theta.text}`",
                label="not positive",
                hint=hint,
            )
        if omega.value <= 0:
            yield codes.CIRCLE_OMEGA_NOT_POSITIVE.at(
                omega.span,
                f"the angular speed of `circle` must be positive, found `{omega.text}`",
                label="not positive",
                hint="OMEGA is the desired angular speed in rad/s, e.g. `0.2`",
            )


@rule(Stage.CHECK, codes.CIRCLE_TOO_TIGHT)
def circle_radius(context: Context) -> Iterator[Diagnostic]:
    """|R| of `circle` exceeds every member's lateral offset |d|."""
    for circle in (i for i in context.program.body if isinstance(i, Circle)):
        widest: tuple[float, str] | None = None
        for offsets in context.trace.offsets_during.get(circle.span.start, ()):
            for role, o in offsets.items():  # the first robot of the widest offset counts
                if widest is None or abs(o.left_m) > widest[0]:
                    widest = (abs(o.left_m), role)
        if widest is None:
            continue
        d, role = widest
        r = circle.radius_m
        if abs(r.value) > d + RADIUS_MARGIN_M:
            continue
        message = (
            "a circle of radius 0 would turn the formation on the spot"
            if r.value == 0
            else f"circle radius {metres(abs(r.value))} m is not larger than `{role}`'s lateral "
            f"offset of {metres(d)} m: the inner robot would have to reverse"
        )
        yield codes.CIRCLE_TOO_TIGHT.at(
            r.span,
            message,
            label="too tight",
            hint=f"make |R| larger than {metres(d)} m, or narrow the formation before the circle",
        )


@rule(Stage.CHECK, codes.SPEED_ABOVE_V_MAX, codes.SPEED_NOT_POSITIVE, codes.SPEED_TOO_SLOW)
def speeds(context: Context) -> Iterator[Diagnostic]:
    """`speed` is positive, at least 0.01 m/s and within the slowest member's v_max."""
    for speed in (i for i in context.program.body if isinstance(i, Speed)):
        v = speed.speed_m_s
        if v.value <= 0:
            yield codes.SPEED_NOT_POSITIVE.at(
                v.span,
                f"the cruise speed must be positive, found `{v.text}`",
                label="not positive",
                hint="write a speed in m/s such as `0.5`; to stand still, use `wait SECONDS`",
            )
            continue
        if v.value < MIN_SPEED_M_S:
            yield codes.SPEED_TOO_SLOW.at(
                v.span,
                f"`speed {v.text}` is under the slowest cruise speed, {metres(MIN_SPEED_M_S)} m/s",
                label="too slow",
                hint=f"write a speed of at least {metres(MIN_SPEED_M_S)} m/s such as `0.5`; to "
                "stand still, use `wait SECONDS`",
            )
            continue
        unit = context.trace.unit_of.get(speed.span.start)
        if unit is None:
            continue
        members = [
            (model.v_max_m_s, role, model.name)
            for role in sorted(unit.roles)
            if (model := context.role_models.get(role)) is not None
        ]
        if not members:
            continue
        v_max, role, model_name = min(members)
        if v.value <= v_max + 1e-9:
            continue
        yield codes.SPEED_ABOVE_V_MAX.at(
            v.span,
            f"`speed {v.text}` is faster than `{role}` ({model_name}) can drive: its v_max is "
            f"{metres(v_max)} m/s",
            label="too fast",
            hint=f"at most {metres(v_max)} m/s; {metres(CRUISE_FRACTION * v_max)} m/s leaves "
            "headroom to catch up",
        )


@rule(Stage.CHECK, codes.WAIT_NOT_POSITIVE, codes.ZERO_SPIN)
def waits_and_spins(context: Context) -> Iterator[Diagnostic]:
    """`wait` lasts a positive time; `spin` turns."""
    for instruction in context.program.body:
        if isinstance(instruction, Wait) and instruction.seconds.value <= 0:
            seconds = instruction.seconds
            yield codes.WAIT_NOT_POSITIVE.at(
                seconds.span,
                f"`wait` must last a positive number of seconds, found `{seconds.text}`",
                label="not positive",
                hint="write the pause in seconds, e.g. `wait 2`, or remove the line",
            )
        elif isinstance(instruction, Spin) and instruction.angle_deg.value == 0:
            yield codes.ZERO_SPIN.at(
                instruction.angle_deg.span,
                "`spin 0` does not turn",
                label="zero degrees",
                hint="write how far to turn, e.g. `spin 360` (left) or `spin -180` (right), "
                "or remove the line",
            )
