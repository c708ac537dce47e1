"""What every rule sees: the program, its show, the robot models, and facts derived once.

The derived facts are the things several rules need and must agree on: which formation lines
are sound enough to place robots (`offsets`), each robot's model, and the *trace* — a walk
along every unit's timeline that says where the robots stand, which formation changes a
movement realises and which ones never happen.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from functools import cached_property

from choreolang.ast import (
    Circle,
    Formation,
    Instruction,
    Move,
    Name,
    NewVL,
    Number,
    Program,
    Say,
    Speed,
    Spin,
    Wait,
)
from choreolang.diagnostics import Diagnostic
from choreolang.formation import Offset, offsets_from_new_leader, slot_offsets
from choreolang.models import CATALOGUE, DEFAULT_MODEL, RobotModel
from choreolang.source import SourceFile, Span
from choreolang.timeline import Show, Unit

SAME_PLACE_M = 1e-6  # offsets closer than this are the same slot


@dataclass(frozen=True)
class Change:
    """A formation line on its unit's timeline, and what became of it.

    `moved` names the robots whose slots the line moves from where they stand (None when that
    is unknown: after a merge the robots stand where their leaders' paths took them).
    `realised` is True when a movement of the unit follows before the next formation line;
    otherwise `replaced_by` is the formation line that took its place before any movement
    (None when nothing did: the unit's timeline ended).
    """

    line: Formation
    unit: Unit
    opening: bool
    moved: tuple[str, ...] | None
    realised: bool
    replaced_by: Formation | None


@dataclass(frozen=True)
class Trace:
    """What happens on every unit's timeline, as far as the checker can tell without compiling."""

    changes: tuple[Change, ...]
    unit_of: Mapping[int, Unit]  # instruction span start -> the unit whose timeline runs it
    offsets_during: Mapping[int, tuple[dict[str, Offset], ...]]  # movement -> offsets in force
    replaced_speeds: tuple[Speed, ...]  # `speed` lines replaced by another before any movement
    idle_tail: tuple[Instruction, ...]  # speed/wait after the last action of a final unit


@dataclass(frozen=True)
class Context:
    """The input of every rule."""

    source: SourceFile
    program: Program
    show: Show
    structure: tuple[Diagnostic, ...] = ()
    models: Mapping[str, RobotModel] = field(default_factory=lambda: dict(CATALOGUE))

    # ------------------------------------------------------------------ declarations

    @cached_property
    def roles(self) -> frozenset[str]:
        """Every declared role."""
        return frozenset(self.program.roles)

    @cached_property
    def role_models(self) -> dict[str, RobotModel | None]:
        """Each role's model (first declaration wins); None where the model name is unknown."""
        found: dict[str, RobotModel | None] = {}
        for decl in self.program.robots.robots:
            name = decl.model.text if decl.model is not None else DEFAULT_MODEL
            found.setdefault(decl.role.text, self.models.get(name))
        return found

    @cached_property
    def groups(self) -> dict[str, frozenset[str]]:
        """Each group's robots (first definition of a name wins), as the show uses them."""
        return dict(self.show.group_roles)

    @cached_property
    def structure_failed(self) -> bool:
        """True when the show's structure has errors, so that its units are incomplete."""
        return any(d.is_error for d in self.structure)

    # ------------------------------------------------------------------ formation lines

    @cached_property
    def formations(self) -> tuple[Formation, ...]:
        """Every formation line of the body, in source order."""
        return tuple(f for f in self.program.body if isinstance(f, Formation))

    def role_errors(self, formation: Formation) -> bool:
        """True when the line names an undeclared role or a role twice."""
        return formation.span.start in self._lines_with_role_errors

    @cached_property
    def _lines_with_role_errors(self) -> frozenset[int]:
        bad = set()
        for f in self.formations:
            roles = f.roles
            if len(set(roles)) != len(roles) or not set(roles) <= self.roles:
                bad.add(f.span.start)
        return frozenset(bad)

    def offsets(self, formation: Formation) -> dict[str, Offset] | None:
        """The slots of a sound formation line; None when its roles, counts or signs are wrong."""
        key = formation.span.start
        if key not in self._offsets:
            sound = not self.role_errors(formation) and not any(
                n.value < 0 for n in distances(formation)
            )
            self._offsets[key] = slot_offsets(formation) if sound else None
        return self._offsets[key]

    @cached_property
    def _offsets(self) -> dict[int, dict[str, Offset] | None]:
        return {}

    # ------------------------------------------------------------------ the timelines

    @cached_property
    def trace(self) -> Trace:
        """The walk along every unit's timeline (see `Trace`)."""
        return _Walk(self).run()


def distances(formation: Formation) -> Iterator[Number]:
    """Every row gap and spacing of a formation line."""
    yield from formation.row_gaps
    for entry in formation.spacings:
        yield from entry


def numbers(instruction: Instruction) -> Iterator[Number]:
    """Every number of an instruction, in source order."""
    if isinstance(instruction, Formation):
        yield from distances(instruction)
    elif isinstance(instruction, Move):
        yield from (instruction.distance_m, instruction.angle_deg)
    elif isinstance(instruction, Circle):
        yield from (instruction.radius_m, instruction.angle_deg, instruction.omega_rad_s)
    elif isinstance(instruction, Wait):
        yield instruction.seconds
    elif isinstance(instruction, Spin):
        yield instruction.angle_deg
    elif isinstance(instruction, Speed):
        yield instruction.speed_m_s


def is_movement(instruction: Instruction) -> bool:
    """True for an instruction that drives the leader: a `move` or `circle` of non-zero length."""
    if isinstance(instruction, Move):
        return instruction.distance_m.value != 0
    if isinstance(instruction, Circle):
        return instruction.angle_deg.value != 0
    return False


def group_name(instruction: Instruction) -> Name | None:
    """The group (or, for `say`, group or role) an instruction names."""
    if isinstance(instruction, Formation | NewVL):
        return None
    return instruction.group


def metres(value: float) -> str:
    """A computed length (or speed) for a message: at most three decimals, no trailing zeros."""
    return f"{round(value, 3):g}"


def role_list(roles: tuple[str, ...] | list[str]) -> str:
    """`R1`, `` `R1` and `R2` ``, `` `R1`, `R2` and `R3` ``, or the first three and a count."""
    shown = [f"`{r}`" for r in roles[:3]]
    if len(roles) > 3:
        return ", ".join(shown) + f" and {len(roles) - 3} more"
    return " and ".join([", ".join(shown[:-1]), shown[-1]]) if len(shown) > 1 else shown[0]


def cover(spans: list[Span]) -> Span:
    """The smallest span holding all of `spans`."""
    result = spans[0]
    for span in spans[1:]:
        result = result.cover(span)
    return result


def moved_roles(
    standing: Mapping[str, Offset] | None, target: Mapping[str, Offset] | None
) -> tuple[str, ...] | None:
    """The robots whose slot differs between the two (in `target`'s order); None if unknown."""
    if standing is None or target is None or standing.keys() != target.keys():
        return None
    return tuple(
        r
        for r in target
        if abs(standing[r].behind_m - target[r].behind_m) > SAME_PLACE_M
        or abs(standing[r].left_m - target[r].left_m) > SAME_PLACE_M
    )


_Pending = tuple[Formation, bool, tuple[str, ...] | None]  # a change not yet realised


class _Walk:
    """Walks each unit's steps, parents before children, tracking where the robots stand."""

    def __init__(self, context: Context) -> None:
        self.context = context
        self.changes: list[Change] = []
        self.unit_of: dict[int, Unit] = {}
        self.offsets_during: dict[int, tuple[dict[str, Offset], ...]] = {}
        self.replaced_speeds: list[Speed] = []
        self.idle_tail: list[Instruction] = []
        self.standing_at_end: dict[int, dict[str, Offset] | None] = {}

    def run(self) -> Trace:
        for unit in self.context.show.units:
            self._unit(unit)
        return Trace(
            tuple(self.changes),
            self.unit_of,
            self.offsets_during,
            tuple(self.replaced_speeds),
            tuple(self.idle_tail),
        )

    def _standing_before(self, unit: Unit) -> dict[str, Offset] | None:
        """Where the unit's robots stand, relative to its leader, when its timeline starts."""
        opening = unit.opening
        target = self.context.offsets(opening)
        if not unit.parents:
            return target  # the robots start on the slots of the first formation line
        if len(unit.parents) > 1:
            return None  # a merge: where they stand depends on the compiled paths
        parent = self.standing_at_end.get(unit.parents[0])
        if parent is None or not unit.roles <= parent.keys():
            return None
        standing = {role: parent[role] for role in unit.roles}
        if unit.new_leader:
            return offsets_from_new_leader(standing, [n.text for n in opening.rows[0]])
        return standing

    def _unit(self, unit: Unit) -> None:
        steps = unit.steps
        standing = self._standing_before(unit)
        target = self.context.offsets(unit.opening)
        pending: _Pending | None = None
        if unit.parents:
            pending = (unit.opening, True, moved_roles(standing, target))
        last_speed: Speed | None = None
        last_movement = last_action = 0
        first = 2 if unit.new_leader else 1
        for index in range(first, len(steps)):
            step = steps[index]
            self.unit_of[step.span.start] = unit
            if isinstance(step, Formation):
                if pending is not None:
                    self._record(unit, pending, realised=False, replaced_by=step)
                new_leader = index + 1 < len(steps) and isinstance(steps[index + 1], NewVL)
                new_target = self.context.offsets(step)
                if standing is not None and new_leader:
                    standing = offsets_from_new_leader(standing, [n.text for n in step.rows[0]])
                target = new_target
                pending = (step, False, moved_roles(standing, target))
            elif is_movement(step):
                self.offsets_during[step.span.start] = tuple(
                    o for o in (standing, target) if o is not None
                )
                if pending is not None:
                    self._record(unit, pending, realised=True, replaced_by=None)
                    pending = None
                standing = target
                last_speed = None
                last_movement = last_action = index
            elif isinstance(step, Speed):
                if last_speed is not None:
                    self.replaced_speeds.append(last_speed)
                last_speed = step
            elif isinstance(step, Spin | Say):
                last_action = index
        children = list(self.context.show.children(unit.id))
        if pending is not None:
            replaced_by = children[0].opening if children else None
            self._record(unit, pending, realised=False, replaced_by=replaced_by)
        if not children:
            self._idle_tail(steps, last_movement, last_action)
        self.standing_at_end[unit.id] = standing

    def _idle_tail(self, steps: tuple[Instruction, ...], movement: int, action: int) -> None:
        """`speed` after the last movement, `wait` after the last action: they change nothing."""
        if movement == 0:
            return  # no movement at all: the unit exists for its spins and says
        for index in range(movement + 1, len(steps)):
            step = steps[index]
            if isinstance(step, Speed) or (isinstance(step, Wait) and index > action):
                self.idle_tail.append(step)

    def _record(
        self,
        unit: Unit,
        pending: _Pending,
        *,
        realised: bool,
        replaced_by: Formation | None,
    ) -> None:
        line, opening, moved = pending
        self.changes.append(Change(line, unit, opening, moved, realised, replaced_by))
