"""From findings to diagnostics: plan time → the instruction behind it → its span in the source.

The plan's events carry the source line of every instruction and the time it runs; the parsed
program gives each line's statement span. A conflict is reported where it is to be fixed:

* two robots of one formation holding their offsets: on the formation line that set them
  (the robots' current instructions as secondary spans);
* during a formation change: on the formation line that starts it;
* during a `spin`: on the spin;
* robots of different (sub)formations: on the first robot's instruction then, with the other
  robot's instruction as the secondary span (for a split, the two groups' instructions).
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from choreo_runtime import Event, Plan

from choreolang import codes
from choreolang.ast import Program
from choreolang.diagnostics import Diagnostic, Label
from choreolang.source import SourceFile, Span
from choreolang.verify.lanes import POSITION_SLACK_M, SPEED_SLACK_M_S, LaneStop

if TYPE_CHECKING:  # a check without --world imports no world reader
    from choreolang.world import WorldError

MAX_REPORTED = 20  # per kind; the rest are counted in a note (the report lists them all)

_MOTION_KINDS = ("move", "circle", "spin", "wait")
_TWO_PI = 2.0 * math.pi
_NOTICEABLE_MORPH_M = 0.05


@dataclass(frozen=True)
class Cause:
    """Why two robots meet, and which instructions to point at."""

    kind: str  # "formation", "morph", "spin" or "paths"
    primary: Event | None
    secondary: tuple[Event, ...]


class Instructions:
    """Which instruction each robot runs at a plan time, and where it is written."""

    def __init__(self, plan: Plan, source: SourceFile | None, program: Program | None) -> None:
        self.plan = plan
        self.source = source
        self._by_role: dict[str, list[Event]] = defaultdict(list)
        for event in plan.events:
            for role in event.roles:
                self._by_role[role].append(event)
        self._spans: dict[int, Span] = {}
        if source is not None and program is not None:
            for instruction in program.body:
                line = source.position(instruction.span.start).line
                self._spans.setdefault(line, instruction.span)

    def executing(self, role: str, t: float) -> Event | None:
        """The instruction `role` runs at t: a movement, wait or spin covering t, else the latest
        instruction begun by then, else its first one."""
        events = self._by_role.get(role, [])
        covering = [e for e in events if e.kind in _MOTION_KINDS and e.t_s <= t <= e.t_end_s]
        if covering:
            return max(covering, key=lambda e: (e.t_s, e.line))
        begun = [e for e in events if e.t_s <= t and e.kind not in ("say", "speed")]
        if begun:
            return max(begun, key=lambda e: (e.t_s, e.line))
        return events[0] if events else None

    def formation(self, role: str, t: float) -> Event | None:
        """The formation line in force for `role` at t (the latest one begun by then)."""
        lines = [e for e in self._by_role.get(role, []) if e.kind == "formation" and e.t_s <= t]
        return max(lines, key=lambda e: (e.t_s, e.line)) if lines else None

    def formations_between(self, roles: Sequence[str], t0: float, t1: float) -> list[Event]:
        """Formation lines concerning all `roles` that begin inside (t0, t1]."""
        found = []
        for e in self._by_role.get(roles[0], []):
            if e.kind == "formation" and t0 < e.t_s <= t1 and all(r in e.roles for r in roles):
                found.append(e)
        return found

    def span(self, event: Event | None) -> Span:
        """The statement span of the event's instruction (an empty span without a source)."""
        if event is None or self.source is None:
            return Span(0, 0)
        if event.line in self._spans:
            return self._spans[event.line]
        if not 1 <= event.line <= self.source.line_count:
            return Span(0, 0)
        line = self.source.line_span(event.line)
        text = self.source.text[line.start : line.end]
        body = _without_comment(text)
        lead = len(body) - len(body.lstrip())
        return Span(line.start + lead, line.start + len(body.rstrip()))

    def line_text(self, event: Event | None) -> str:
        """`line N` for messages and notes."""
        return f"line {event.line}" if event is not None else "the plan"

    # -- why two robots meet -------------------------------------------------------------

    def spinning(self, role: str, t: float) -> bool:
        """Whether `role` is turning on the spot, or turned away by a spin, at t."""
        turns = self.plan.spins.get(role, ())
        for k, turn in enumerate(turns):
            if turn.t0_s <= t <= turn.t1_s:
                return True
            residue = turn.angle_rad - _TWO_PI * round(turn.angle_rad / _TWO_PI)
            until = turns[k + 1].t0_s if k + 1 < len(turns) else math.inf
            if abs(residue) > 1e-6 and turn.t1_s <= t <= until:
                return True
        return False

    def morphing(self, role: str, t: float) -> bool:
        """Whether `role`'s offset changes noticeably (a formation change) at t.

        Merges re-place robots by millimetres where subformations come back not quite where
        the new formation puts them; that is not the formation change to blame.
        """
        for seg in self.plan.assignments[role]:
            if seg.t0_s <= t <= seg.t1_s and seg.morphs:
                change = max(
                    abs(f - g) for f, g in zip(seg.offset_from, seg.offset_to, strict=True)
                )
                if change > _NOTICEABLE_MORPH_M:
                    return True
        return False

    def cause(self, a: str, b: str, t: float) -> Cause:
        """Why `a` and `b` meet at t, and which instructions to point at."""
        run_a, run_b = self.executing(a, t), self.executing(b, t)
        if self.spinning(a, t):
            return Cause("spin", run_a, _others(run_a, run_b))
        if self.spinning(b, t):
            return Cause("spin", run_b, _others(run_b, run_a))
        same_leader = self.plan.assignment_at(a, t)[0] == self.plan.assignment_at(b, t)[0]
        if same_leader:
            formation = self.formation(a, t) or self.formation(b, t)
            kind = "morph" if self.morphing(a, t) or self.morphing(b, t) else "formation"
            if formation is not None:
                return Cause(kind, formation, _others(formation, run_a, run_b))
            return Cause(kind, run_a, _others(run_a, run_b))
        return Cause("paths", run_a, _others(run_a, run_b))


def _others(primary: Event | None, *events: Event | None) -> tuple[Event, ...]:
    """The events, without the primary one and without repeating a line."""
    seen = {primary.line} if primary is not None else set()
    out = []
    for e in events:
        if e is not None and e.line not in seen:
            seen.add(e.line)
            out.append(e)
    return tuple(out)


def _without_comment(text: str) -> str:
    quoted = False
    for i, ch in enumerate(text):
        if ch == '"':
            quoted = not quoted
        elif ch == "#" and not quoted:
            return text[:i]
    return text


# ---------------------------------------------------------------------------- wording


def _t(t: float) -> str:
    return f"t = {t:.1f} s"


def _during(t0: float, t1: float) -> str:
    if t1 - t0 < 0.05:
        return f"at {_t(t0)}"
    return f"from {_t(t0)} to {t1:.1f} s"


def _pair_closeness(distance_m: float) -> tuple[str, str]:
    """(verb, how close) for two footprints."""
    if distance_m < -5e-4:
        return "collide", f"their footprints overlap by {-distance_m:.2f} m"
    if distance_m < 5e-4:
        return "touch", "their footprints touch"
    return "come too close", f"{distance_m:.2f} m apart"


_PAIR_LABEL = {
    "formation": "this formation places {a} and {b} too close",
    "morph": "this formation change drives {a} and {b} into each other",
    "spin": "{a} and {b} spin too close together here",
    "paths": "{a} runs this",
}

_PAIR_HINT = {
    "formation": "give the robots more room: widen the row gap or the spacing here (footprints "
    "need {margin:.2f} m between them), or choose smaller robot models",
    "morph": "robots that change places pass through each other: change the formation in steps "
    "(one row out of the way first), or choose an arrangement that keeps the robots' order",
    "spin": "a spinning {model} sweeps a circle of radius {radius:.2f} m: keep spinning robots' "
    "centres at least {need:.2f} m apart, or spin fewer of them",
    "paths": "their paths meet at the same time: let one of them `wait` first, or change the "
    "paths so that they do not cross",
}


def conflict_diagnostic(
    instructions: Instructions,
    a: str,
    b: str,
    t_start: float,
    t_end: float,
    t_closest: float,
    closest_m: float,
    margin_m: float,
    cause: Cause,
    poses: tuple[tuple[float, float], tuple[float, float]],
) -> Diagnostic:
    """V101 for one conflict."""
    verb, how = _pair_closeness(closest_m)
    message = f"{a} and {b} {verb} {_during(t_start, t_end)}: {how} at {_t(t_closest)}"
    if closest_m >= 5e-4:  # apart, but not by the margin: say which margin
        message += f", under the {margin_m:.2f} m margin"
    label = _PAIR_LABEL[cause.kind].format(a=a, b=b)
    labels = []
    for event in cause.secondary:
        who = " and ".join(r for r in (a, b) if r in event.roles) or f"{a} and {b}"
        if cause.kind == "paths" and event.group:
            who += f" (group {event.group})"
        verb = "runs" if len(event.roles) == 1 or who.count(" and ") == 0 else "run"
        labels.append(Label(instructions.span(event), f"{who} {verb} this"))
    if cause.kind == "formation":
        for event in instructions.formations_between((a, b), t_start, t_end):
            if cause.primary is None or event.line != cause.primary.line:
                labels.append(
                    Label(instructions.span(event), f"{a} and {b} are too close here too")
                )
    if cause.kind == "paths" and cause.primary is not None and cause.primary.group:
        label = f"{a} (group {cause.primary.group}) runs this"
    spec = instructions.plan.robots[a]
    radius = math.hypot(spec.length_m, spec.width_m) / 2
    hint = _PAIR_HINT[cause.kind].format(
        margin=margin_m, model=spec.model, radius=radius, need=2 * radius + margin_m
    )
    (xa, ya), (xb, yb) = poses
    notes = [
        f"closest at {_t(t_closest)}: {a} at ({xa:.2f}, {ya:.2f}), {b} at ({xb:.2f}, {yb:.2f})"
    ]
    return codes.ROBOTS_COLLIDE.at(
        instructions.span(cause.primary),
        message,
        label=label,
        hint=hint,
        labels=labels,
        notes=notes,
    )


def arena_diagnostic(
    instructions: Instructions,
    robot: str,
    obstacle: str | None,
    t_start: float,
    t_end: float,
    t_closest: float,
    closest_m: float,
    margin_m: float,
    position: tuple[float, float],
) -> Diagnostic:
    """V201 (the room, `obstacle` None) or V202 (a named obstacle) for one violation."""
    event = instructions.executing(robot, t_start)
    when = _during(t_start, t_end)
    if obstacle is None:
        if closest_m < -5e-4:
            message = (
                f"{robot} leaves the room {when}, {-closest_m:.2f} m outside the walls at "
                f"{_t(t_closest)}"
            )
        elif closest_m < 5e-4:
            message = f"{robot} hits the wall {when}: its footprint reaches it at {_t(t_closest)}"
        else:
            message = (
                f"{robot} comes within {closest_m:.2f} m of the wall {when}, under the "
                f"{margin_m:.2f} m margin (closest at {_t(t_closest)})"
            )
        code, label = codes.LEAVES_ROOM, f"{robot} reaches the wall during this"
        hint = "shorten or turn the path, or move the formation's start ([start] in the world file)"
    else:
        if closest_m < 5e-4:
            message = f"{robot} hits obstacle '{obstacle}' {when}"
        else:
            message = (
                f"{robot} comes within {closest_m:.2f} m of obstacle '{obstacle}' {when}, under "
                f"the {margin_m:.2f} m margin (closest at {_t(t_closest)})"
            )
        code, label = codes.HITS_OBSTACLE, f"{robot} meets '{obstacle}' during this"
        hint = (
            f"drive around '{obstacle}' with at least {margin_m:.2f} m to spare, or move it in "
            "the world file"
        )
    x, y = position
    notes = [f"at {_t(t_closest)} {robot} is at ({x:.2f}, {y:.2f}) in the world"]
    return code.at(instructions.span(event), message, label=label, hint=hint, notes=notes)


def world_robot_diagnostic(program: Program | None, error: WorldError) -> Diagnostic:
    """V204: the world names a robot the show does not have (`World.check_robots`'s error),
    at the `robots` line."""
    span = program.robots.span if program is not None else Span(0, 0)
    return codes.WORLD_UNKNOWN_ROBOT.at(
        span,
        f"the world names a robot this show does not have: {error}",
        label="the show's robots",
        hint="name one of these robots in the world file, or add the robot here "
        "(`choreo simulate` refuses the world for this show)",
    )


def lane_stop_diagnostic(instructions: Instructions, stop: LaneStop) -> Diagnostic:
    """V203 for one predicted stop of a robot for a wall or an obstacle."""
    robot = stop.robot
    event = instructions.executing(robot, stop.t_start_s)
    what = "the wall" if stop.shape is None else f"obstacle '{stop.shape}'"
    move_it = "the formation's start ([start] in the world file)" if stop.shape is None else "it"
    x, y, _ = stop.pose
    notes = [f"at {_t(stop.t_start_s)} {robot} is at ({x:.2f}, {y:.2f}) in the world"]
    if stop.beside_m is not None:
        side = stop.side_margin_m
        message = (
            f"{robot} would stop for {what} at {_t(stop.t_start_s)}: {what} is "
            f"{stop.beside_m:.2f} m beside {robot}, inside its stop lane ({side:.2f} m beyond "
            "each side)"
        )
        hint = (
            f"keep at least {side + POSITION_SLACK_M:.2f} m between {robot}'s sides and {what} "
            f"({side:.2f} m and {POSITION_SLACK_M:.2f} m for the robot's tracking error), or move "
            + move_it
        )
    else:
        bumper = "front bumper" if stop.forward else "rear bumper"
        where = "ahead of" if stop.forward else "behind"
        speed = abs(stop.speed_m_s)
        message = (
            f"{robot} would stop for {what} at {_t(stop.t_start_s)}: it comes {stop.ahead_m:.2f} "
            f"m {where} {robot}'s {bumper}, within the {stop.threshold_m:.2f} m {robot} needs to "
            f"stop at {speed:.2f} m/s"
        )
        hint = (
            f"keep {robot}'s path at least {stop.short_m + 0.005:.2f} m "
            f"farther from {what}, slow down there (`speed`: the stop distance grows with "
            f"speed), or move {move_it}"
        )
        notes.append(
            f"{stop.threshold_m:.2f} m: the stop distance at {speed:.2f} m/s is "
            f"{stop.limit_m:.2f} m, and a robot catching up with its slot may drive "
            f"{SPEED_SLACK_M_S:.2f} m/s faster and be {POSITION_SLACK_M:.2f} m ahead of it"
        )
    notes.append(
        "a robot that stops holds the whole formation until its way is clear, and a wall or an "
        "obstacle that stays never clears (docs/runtime.md, stop lanes and the formation hold)"
    )
    return codes.STOPS_FOR_OBSTACLE.at(
        instructions.span(event),
        message,
        label=f"{robot} stops during this",
        hint=hint,
        notes=notes,
    )


_QUANTITY_WORDS = {
    "speed": ("speed", "v_max", "m/s", "lower the cruise speed (`speed`) or widen the turn"),
    "turn_rate": ("turn rate", "w_max", "rad/s", "widen the turn or turn more slowly"),
    "acceleration": (
        "acceleration",
        "a_max",
        "m/s²",
        "use the smooth leader (the default), or change speed more gently",
    ),
    "angular_acceleration": (
        "angular acceleration",
        "alpha_max",
        "rad/s²",
        "use the smooth leader (the default), or enter turns more gently",
    ),
}


def limit_diagnostic(
    instructions: Instructions,
    quantity: str,
    event: Event | None,
    robots: Sequence[tuple[str, float, float, float]],
) -> Diagnostic:
    """V301 for robots exceeding one limit under one instruction: (role, value, limit, t)."""
    words, name, unit, hint = _QUANTITY_WORDS[quantity]
    worst = max(robots, key=lambda r: r[1] / r[2])
    roles = [r[0] for r in robots]
    who = roles[0] if len(roles) == 1 else ", ".join(roles[:-1]) + f" and {roles[-1]}"
    verb = "exceeds its" if len(roles) == 1 else "exceed their"
    message = (
        f"{who} {verb} {words} limit: {worst[1]:.2f} {unit} for {worst[0]} at {_t(worst[3])} "
        f"({name} {worst[2]:.2f} {unit})"
    )
    return codes.EXCEEDS_LIMITS.at(
        instructions.span(event), message, label=f"{words} above {name} here", hint=hint
    )


def more_note(count: int, what: str) -> str:
    """The note on the last reported finding when there are more."""
    return f"and {count} more {what}; `choreo check --report DIR` lists them all"
