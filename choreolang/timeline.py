"""The show's structure: which formations exist, with which robots, on which timelines.

A scenario body is a sequence of instructions, but a show is a set of *units* — formations that
each have a leader and a timeline of their own: the whole formation, the subformations after a
split, the formation made by a merge. Units run in parallel; a unit starts when every unit it
comes from (its parents) has finished. This module turns the body into units (design §3,
docs/language.md §9) and reports the structural mistakes that make that impossible. It is the
one implementation of these rules: the checker reports its diagnostics and the compiler
compiles its units.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

from choreolang import codes
from choreolang.ast import Circle, Formation, Instruction, Move, NewVL, Program, Say, group_of
from choreolang.diagnostics import Code, Diagnostic, Label
from choreolang.source import Span


@dataclass(frozen=True)
class Unit:
    """A formation with a leader and a timeline of its own.

    `steps` are the unit's instructions in order; the first is the formation line that opened
    it (or a `NewVL` right after it when `new_leader`). Formation lines among the later steps
    reshape the unit; `NewVL` steps re-place its leader. `parents` are the units it waits for.
    """

    id: int
    roles: frozenset[str]
    group: str | None
    parents: tuple[int, ...]
    steps: tuple[Instruction, ...]

    @property
    def opening(self) -> Formation:
        """The formation line that opened the unit."""
        first = self.steps[0]
        assert isinstance(first, Formation)
        return first

    @property
    def new_leader(self) -> bool:
        """True when the unit starts with a freshly placed leader (`newVL` after its opening)."""
        return len(self.steps) > 1 and isinstance(self.steps[1], NewVL)


@dataclass(frozen=True)
class Show:
    """Every unit of a scenario, parents before children."""

    units: tuple[Unit, ...]
    group_roles: dict[str, frozenset[str]] = field(compare=False)

    def children(self, unit_id: int) -> Iterator[Unit]:
        """The units that wait for `unit_id`."""
        return (u for u in self.units if unit_id in u.parents)


def nominal_length_m(step: Move | Circle) -> float:
    """How far a movement drives as written (a pure turn, `move 0 90`, drives nothing)."""
    if isinstance(step, Move):
        return max(step.distance_m.value, 0.0)
    return abs(step.radius_m.value) * math.radians(abs(step.angle_deg.value))


@dataclass
class _Open:
    id: int
    roles: frozenset[str]
    group: str | None
    parents: tuple[int, ...]
    steps: list[Instruction]


def build(program: Program) -> tuple[Show, list[Diagnostic]]:
    """The units of `program` and the diagnostics for structure that makes no sense."""
    return _Builder(program).run()


class _Builder:
    def __init__(self, program: Program) -> None:
        self.program = program
        self.all_roles = frozenset(program.roles)
        self.groups: dict[str, frozenset[str]] = {}
        if program.groups is not None:
            for g in program.groups.groups:
                self.groups.setdefault(g.name.text, frozenset(m.text for m in g.members))
        self.units: list[_Open] = []
        self.active: list[_Open] = []  # a partition of the robots while the show runs
        self.diagnostics: list[Diagnostic] = []

    # ------------------------------------------------------------------ helpers

    def _open(self, roles: frozenset[str], parents: tuple[int, ...], first: Formation) -> _Open:
        unit = _Open(len(self.units), roles, self._group_named(roles), parents, [first])
        self.units.append(unit)
        return unit

    def _group_named(self, roles: frozenset[str]) -> str | None:
        if roles == self.all_roles:
            return None
        return next((name for name, members in self.groups.items() if members == roles), None)

    def _unit_of_group(self, name: str) -> _Open | None:
        return next((u for u in self.active if u.group == name), None)

    def _error(self, code: Code, span: Span, message: str, **kw: Any) -> None:
        self.diagnostics.append(code.at(span, message, **kw))

    # ------------------------------------------------------------------ the walk

    def run(self) -> tuple[Show, list[Diagnostic]]:
        body = self.program.body
        if not body:
            return self._show(), self.diagnostics
        first = body[0]
        if not isinstance(first, Formation) or frozenset(first.roles) != self.all_roles:
            self._error(
                codes.FIRST_NOT_FORMATION,
                first.span,
                "the first instruction must be a formation line holding every robot",
                label="first instruction",
                hint="start the body with e.g. `row " + ",".join(self.program.roles) + " 0 1.2`",
            )
            if not isinstance(first, Formation):
                return self._show(), self.diagnostics
        self.active = [self._open(frozenset(first.roles), (), first)]
        i = 1
        if len(body) > 1 and isinstance(body[1], NewVL):  # a fresh leader for the first formation
            self.active[0].steps.append(body[1])
            i = 2
        while i < len(body):
            instruction = body[i]
            if isinstance(instruction, Formation):
                run_end = i
                while run_end < len(body) and isinstance(body[run_end], Formation):
                    run_end += 1
                lines = [f for f in body[i:run_end] if isinstance(f, Formation)]
                new_vl = body[run_end] if run_end < len(body) else None
                self._formation_run(lines, new_vl if isinstance(new_vl, NewVL) else None)
                i = run_end + (1 if isinstance(new_vl, NewVL) else 0)
                continue
            if isinstance(instruction, NewVL):
                self._error(
                    codes.STRAY_NEWVL,
                    instruction.span,
                    "`newVL` must come directly after formation lines",
                    label="nothing to re-place",
                    hint="put `newVL` right after the formation line(s) whose leader it places",
                )
            else:
                self._instruction(instruction)
            i += 1
        return self._show(), self.diagnostics

    def _instruction(self, instruction: Instruction) -> None:
        name = group_of(instruction)
        if isinstance(instruction, Say) and name is not None and name in self.all_roles:
            unit = next((u for u in self.active if name in u.roles), None)
            if unit is not None:
                unit.steps.append(instruction)
            return
        if name is None:
            if len(self.active) == 1 and self.active[0].group is None:
                self.active[0].steps.append(instruction)
                return
            groups = ", ".join(f"`{u.group}`" for u in self.active if u.group) or "none"
            self._error(
                codes.NO_GROUP_WHILE_SPLIT,
                instruction.span,
                "an instruction without a group while the formation is split",
                label="which subformation?",
                hint=f"name one of the current subformations ({groups}) at the end of the line",
            )
            return
        group = getattr(instruction, "group", None)
        assert group is not None
        span = group.span
        if name not in self.groups:
            known = ", ".join(f"`{g}`" for g in self.groups) or "none are defined"
            self._error(
                codes.UNKNOWN_GROUP,
                span,
                f"unknown group `{name}`",
                label="not defined",
                hint=f"define it in the `groups` block (groups: {known})",
            )
            return
        unit = self._unit_of_group(name)
        if unit is None:
            self._error(
                codes.GROUP_NOT_ACTIVE,
                span,
                f"group `{name}` is not a subformation at this point",
                label="not split off",
                hint="split it off first: a formation line with exactly its robots, then `newVL`",
            )
            return
        unit.steps.append(instruction)

    def _formation_run(self, lines: list[Formation], new_vl: NewVL | None) -> None:
        """Consecutive formation lines: reshapes, a split of one unit, or a merge."""
        pending: list[Formation] = []
        for line in lines:
            roles = frozenset(line.roles)
            unit = next((u for u in self.active if u.roles == roles), None)
            if unit is not None:  # a reshape of a current unit
                unit.steps.append(line)
                if new_vl is not None:
                    unit.steps.append(new_vl)
                continue
            merged = [u for u in self.active if u.roles <= roles]
            covered = frozenset().union(*(u.roles for u in merged)) if merged else frozenset()
            if len(merged) >= 2 and covered == roles:
                self._merge(line, merged, new_vl)
                continue
            pending.append(line)
        if pending:
            self._split(pending, new_vl)

    def _merge(self, line: Formation, parents: list[_Open], new_vl: NewVL | None) -> None:
        for p in parents:
            self.active.remove(p)
        unit = self._open(frozenset(line.roles), tuple(p.id for p in parents), line)
        self.active.append(unit)
        if new_vl is not None:
            unit.steps.append(new_vl)
        else:
            self._error(
                codes.MERGE_WITHOUT_NEWVL,
                line.span,
                "a merge must be followed by `newVL`",
                label="merges " + ", ".join(f"`{p.group}`" for p in parents if p.group),
                hint="add a line `newVL` after this formation line",
            )
        if unit.group is None and unit.roles != self.all_roles:
            self._error(
                codes.UNNAMED_MERGE,
                line.span,
                "this merge forms a subformation that no group names",
                label="robots " + ", ".join(sorted(unit.roles)),
                hint="define a group with exactly these robots so its instructions can name it",
            )

    def _split(self, lines: list[Formation], new_vl: NewVL | None) -> None:
        """Formation lines that each hold one group's robots split the unit holding them."""
        bad = [f for f in lines if self._group_named(frozenset(f.roles)) is None]
        for f in bad:
            self._error(
                codes.NOT_A_SUBFORMATION,
                f.span,
                "this formation line holds neither every robot, nor a group, nor a union of "
                "current subformations",
                label="robots " + ", ".join(f.roles),
                hint="list every robot, or exactly the robots of a group defined in `groups`",
            )
        lines = [f for f in lines if f not in bad]
        if not lines:
            return
        roles = [frozenset(f.roles) for f in lines]
        everything = frozenset().union(*roles)
        parent = next((u for u in self.active if everything <= u.roles), None)
        overlap = sum(len(r) for r in roles) != len(everything)
        if parent is None or overlap or everything != parent.roles:
            first = lines[0]
            if overlap:
                message = "the subformations of a split share robots"
            elif parent is None:
                message = "a split must divide one current formation"
            else:
                left = ", ".join(sorted(parent.roles - everything))
                message = f"this split leaves {left} in no subformation"
            self._error(
                codes.BAD_SPLIT,
                first.span,
                message,
                label="split starts here",
                labels=[Label(f.span, "") for f in lines[1:]],
                hint="a split lists one formation line per group, and the groups together hold "
                "exactly the robots of the formation being split, each robot once",
            )
            return
        self.active.remove(parent)
        for line in lines:
            unit = self._open(frozenset(line.roles), (parent.id,), line)
            if new_vl is not None:
                unit.steps.append(new_vl)
            self.active.append(unit)

    def _show(self) -> Show:
        units = tuple(Unit(u.id, u.roles, u.group, u.parents, tuple(u.steps)) for u in self.units)
        return Show(units, dict(self.groups))
