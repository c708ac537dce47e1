"""The abstract syntax tree of a scenario: frozen dataclasses, each node with its source span.

Spans take no part in equality (`compare=False`), so two trees are equal when they mean the
same thing wherever they were written; number nodes compare by value, not by spelling.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TypeAlias

from choreolang.source import Span


def _span() -> Span:
    return field(compare=False)  # type: ignore[no-any-return]


@dataclass(frozen=True, slots=True)
class Name:
    """An identifier as written: a role, group or model name."""

    text: str
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Number:
    """A decimal number; `text` keeps its spelling for the linter and formatter."""

    value: float
    text: str = field(compare=False)
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Comment:
    """A `#` comment, whole-line or trailing; `text` includes the `#`."""

    text: str
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class RobotDecl:
    """One robot of the `robots` line: its role and optional model (`R1:husky`)."""

    role: Name
    model: Name | None
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class RobotsLine:
    """`robots R1 R2:husky ...`."""

    robots: tuple[RobotDecl, ...]
    keyword: Span = _span()
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class GroupDef:
    """`group1 R1 R3` inside the groups block."""

    name: Name
    members: tuple[Name, ...]
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class GroupsBlock:
    """`groups` ... `start`; `close` is None when the block was never closed."""

    groups: tuple[GroupDef, ...]
    open: Span = _span()
    close: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Formation:
    """`SHAPE ARRANGEMENT ROW_GAPS SPACINGS`.

    `rows` front to back, each left to right; `row_gaps` as written (one value or one per
    gap); `spacings` one entry per row as written (one entry alone applies to every row).
    """

    shape: str
    rows: tuple[tuple[Name, ...], ...]
    row_gaps: tuple[Number, ...]
    spacings: tuple[tuple[Number, ...], ...]
    keyword: Span = _span()
    span: Span = _span()

    @property
    def roles(self) -> tuple[str, ...]:
        """Every role of the formation, front row first, left to right."""
        return tuple(name.text for row in self.rows for name in row)


@dataclass(frozen=True, slots=True)
class Move:
    """`move X THETA [GROUP]`: turn `angle_deg`, then drive `distance_m`."""

    distance_m: Number
    angle_deg: Number
    group: Name | None
    keyword: Span = _span()
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Circle:
    """`circle R THETA OMEGA [GROUP]`: an arc of signed radius R (centre at (0, R))."""

    radius_m: Number
    angle_deg: Number
    omega_rad_s: Number
    group: Name | None
    keyword: Span = _span()
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class NewVL:
    """`newVL`: fresh virtual leaders for the formations just described."""

    keyword: Span = _span()
    span: Span = _span()

    @property
    def group(self) -> None:
        """newVL never names a group."""
        return None


@dataclass(frozen=True, slots=True)
class Wait:
    """`wait SECONDS [GROUP]`."""

    seconds: Number
    group: Name | None
    keyword: Span = _span()
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Spin:
    """`spin DEGREES [GROUP]`: every member turns on the spot."""

    angle_deg: Number
    group: Name | None
    keyword: Span = _span()
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Say:
    """`say "TEXT" [GROUP|ROLE]`; `text` is without the quotes."""

    text: str
    target: Name | None
    text_span: Span = _span()
    keyword: Span = _span()
    span: Span = _span()

    @property
    def group(self) -> Name | None:
        """The target, which names a group or a single role."""
        return self.target


@dataclass(frozen=True, slots=True)
class Speed:
    """`speed V [GROUP]`: cruise speed in m/s for the following movements."""

    speed_m_s: Number
    group: Name | None
    keyword: Span = _span()
    span: Span = _span()


Instruction: TypeAlias = Formation | Move | Circle | NewVL | Wait | Spin | Say | Speed


@dataclass(frozen=True, slots=True)
class Program:
    """A whole scenario."""

    robots: RobotsLine
    groups: GroupsBlock | None
    body: tuple[Instruction, ...]
    comments: tuple[Comment, ...] = field(default=(), compare=False)

    @property
    def roles(self) -> tuple[str, ...]:
        """The roles in the order of the `robots` line."""
        return tuple(decl.role.text for decl in self.robots.robots)


def group_of(instruction: Instruction) -> str | None:
    """The group an instruction names, or None when it applies to the current formation."""
    if isinstance(instruction, Formation):
        return None
    group = instruction.group
    return group.text if group is not None else None


def by_group(body: tuple[Instruction, ...]) -> dict[str | None, tuple[Instruction, ...]]:
    """The body's instructions per named group (None: no group), each in source order.

    Groups run on their own timelines, so interleaving instructions of different groups
    (thesis Listing 6.1) and writing them in blocks (Listing 6.2) mean the same: both give
    the same result here.
    """
    sequences: dict[str | None, list[Instruction]] = {}
    for instruction in body:
        sequences.setdefault(group_of(instruction), []).append(instruction)
    return {group: tuple(seq) for group, seq in sequences.items()}
