"""Slot offsets from formation lines (design §3 "Placement").

Rows are listed front to back and robots left to right. Every row is centred on the leader's
path (on the midpoint of its outermost robots); the leader drives 0.5 m ahead of the front row.
A robot's offset is (behind_m, left_m): `left_m` metres to the left of the leader's path and
`behind_m` metres of path behind the leader.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from choreolang.ast import Formation

LEADER_AHEAD_M = 0.5


@dataclass(frozen=True)
class Offset:
    """Where a slot sits relative to its leader, in the leader's path (Frenet) frame."""

    behind_m: float
    left_m: float


def row_gaps_m(formation: Formation) -> list[float] | None:
    """The gap between each pair of consecutive rows, or None when the count does not fit."""
    gaps = [n.value for n in formation.row_gaps]
    needed = len(formation.rows) - 1
    if len(gaps) == 1:
        return gaps * needed
    return gaps if len(gaps) == needed else None


def row_spacings_m(formation: Formation) -> list[list[float]] | None:
    """Per row, the spacing between each pair of neighbours; None when the counts do not fit."""
    entries = [[n.value for n in entry] for entry in formation.spacings]
    if len(entries) == 1:
        entries = entries * len(formation.rows)
    if len(entries) != len(formation.rows):
        return None
    spacings = []
    for row, entry in zip(formation.rows, entries, strict=True):
        needed = len(row) - 1
        if len(entry) == 1:
            spacings.append(entry * needed)
        elif len(entry) == needed:
            spacings.append(entry)
        else:
            return None
    return spacings


def slot_offsets(formation: Formation) -> dict[str, Offset] | None:
    """Every role's offset, or None when ROW_GAPS or SPACINGS do not fit the arrangement."""
    gaps = row_gaps_m(formation)
    spacings = row_spacings_m(formation)
    if gaps is None or spacings is None:
        return None
    offsets: dict[str, Offset] = {}
    behind = LEADER_AHEAD_M
    for index, (row, row_spacing) in enumerate(zip(formation.rows, spacings, strict=True)):
        if index > 0:
            behind += gaps[index - 1]
        from_left = [0.0]
        for spacing in row_spacing:
            from_left.append(from_left[-1] + spacing)
        half_width = from_left[-1] / 2
        for name, x in zip(row, from_left, strict=True):
            offsets[name.text] = Offset(behind, half_width - x)
    return offsets


def offsets_from_new_leader(
    standing: Mapping[str, Offset], front_row: Sequence[str]
) -> dict[str, Offset] | None:
    """Where robots standing at `standing` are relative to the fresh leader `newVL` places.

    The new leader is 0.5 m ahead of the foremost robot of the front row (the first row of the
    formation line before `newVL`), laterally in the middle between that row's outermost
    robots, with the current heading (design §3). Offsets are taken at rest on a straight.
    None when a front-row robot's standing offset is unknown.
    """
    if not front_row or any(role not in standing for role in front_row):
        return None
    ahead = min(standing[role].behind_m for role in front_row) - LEADER_AHEAD_M
    lefts = [standing[role].left_m for role in front_row]
    middle = (max(lefts) + min(lefts)) / 2
    return {role: Offset(o.behind_m - ahead, o.left_m - middle) for role, o in standing.items()}
