"""Formation lines (C230–C236): shapes, counts, signs, and room for the robots' footprints.

Offsets come from `choreolang.formation.slot_offsets` and footprints from the model
catalogue. At rest on a straight every robot heads along the path, so footprints are
rectangles aligned with the leader frame: length along the path, width across it.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Iterator
from dataclasses import dataclass

from choreolang import codes
from choreolang.ast import Formation, Number
from choreolang.diagnostics import Diagnostic, Label
from choreolang.formation import Offset, row_gaps_m, row_spacings_m
from choreolang.models import STOP_DISTANCE_M, RobotModel
from choreolang.rules.base import Stage, rule
from choreolang.rules.context import Context, cover, distances, metres
from choreolang.source import Span

TOUCH_M = 1e-9  # a free gap this small is no gap: the footprints touch
MAX_PAIRS = 50  # per formation line: enough to say what is wrong, bounded for huge fleets


def fitting_shape(rows: list[int]) -> str:
    """The thesis shape an arrangement with these row sizes fits, else `grid`."""
    if len(rows) == 1:
        return "row"
    if all(n == 1 for n in rows):
        return "column"
    if rows == [2, 2]:
        return "square"
    if len(rows) == 2 and rows[0] == 1 and rows[1] >= 2:
        return "triangle"
    return "grid"


_PROMISE = {
    "row": "one row",
    "column": "one robot per row",
    "triangle": "two rows, one robot in front of two or more",
    "square": "two rows of two robots",
}


def _fits(shape: str, rows: list[int]) -> bool:
    if shape == "grid":
        return True
    if shape == "column":
        return all(n == 1 for n in rows)
    return fitting_shape(rows) == shape


def _describe(rows: list[int]) -> str:
    n = len(rows)
    sizes = "+".join(str(r) for r in rows)
    return f"{n} row{'s' if n != 1 else ''} ({sizes} robots)" if n > 1 else f"one row of {sizes}"


@rule(Stage.CHECK, codes.SHAPE_MISMATCH)
def shapes(context: Context) -> Iterator[Diagnostic]:
    """The arrangement fits the shape's constraint."""
    for f in context.formations:
        sizes = [len(row) for row in f.rows]
        if _fits(f.shape, sizes):
            continue
        fits = fitting_shape(sizes)
        yield codes.SHAPE_MISMATCH.at(
            f.keyword,
            f"`{f.shape}` means {_PROMISE[f.shape]}, but this arrangement has {_describe(sizes)}",
            label=f"expects {_PROMISE[f.shape]}",
            labels=[Label(cover([n.span for row in f.rows for n in row]), "the arrangement")],
            hint=f"write `{fits}` for this arrangement, or rearrange the robots",
        )


@rule(Stage.CHECK, codes.ROW_GAPS_COUNT, codes.SPACINGS_COUNT)
def counts(context: Context) -> Iterator[Diagnostic]:
    """ROW_GAPS and SPACINGS have as many values as the arrangement needs."""
    for f in context.formations:
        if row_gaps_m(f) is None:
            gaps = len(f.rows) - 1
            if gaps == 0:
                message = f"ROW_GAPS has {len(f.row_gaps)} values, but a single row has no gap"
                hint = "write `0`"
            else:
                message = (
                    f"ROW_GAPS has {len(f.row_gaps)} values for {len(f.rows)} rows "
                    f"({gaps} gap{'s' if gaps != 1 else ''})"
                )
                hint = f"write one value, or {gaps} (one per gap, front to back)"
            yield codes.ROW_GAPS_COUNT.at(
                cover([n.span for n in f.row_gaps]), message, label="wrong count", hint=hint
            )
        if row_spacings_m(f) is None:
            yield _spacings_error(f)


def _spacings_error(f: Formation) -> Diagnostic:
    entries = f.spacings
    rows = f.rows
    if len(entries) not in (1, len(rows)):
        return codes.SPACINGS_COUNT.at(
            cover([n.span for entry in entries for n in entry]),
            f"SPACINGS has {len(entries)} entries for {len(rows)} rows",
            label="wrong count",
            hint=f"write one entry for all rows, or {len(rows)} separated by `;`, front to back",
        )
    for index, row in enumerate(rows):
        entry = entries[0] if len(entries) == 1 else entries[index]
        gaps = len(row) - 1
        if len(entry) in (1, gaps):
            continue
        names = ",".join(n.text for n in row)
        needed = f"one value, or {gaps} (one per gap)" if gaps > 1 else "one value"
        return codes.SPACINGS_COUNT.at(
            cover([n.span for n in entry]),
            f"this spacing entry has {len(entry)} values, but row {index + 1} ({names}) has "
            f"{gaps} gap{'s' if gaps != 1 else ''}",
            label="wrong count",
            hint=f"write {needed} for this row" + ("" if gaps else ": `0`"),
        )
    raise AssertionError("row_spacings_m refused spacings that fit")  # pragma: no cover


@rule(Stage.CHECK, codes.NEGATIVE_DISTANCE)
def negative_distances(context: Context) -> Iterator[Diagnostic]:
    """Row gaps and spacings are not negative."""
    for f in context.formations:
        for number in distances(f):
            if number.value < 0:
                what = "row gap" if any(number is g for g in f.row_gaps) else "spacing"
                yield codes.NEGATIVE_DISTANCE.at(
                    number.span,
                    f"negative {what} `{number.text}`",
                    label="distances are never negative",
                    hint="write the distance without its sign; to swap robots, swap them in "
                    "the arrangement",
                )


MAX_FORMATION_M = 200.0
"""The widest and deepest a formation line may be (C236)."""


@rule(Stage.CHECK, codes.FORMATION_TOO_LARGE)
def sizes(context: Context) -> Iterator[Diagnostic]:
    """A formation line fits a hall: at most `MAX_FORMATION_M` wide and deep."""
    for f in context.formations:
        offsets = context.offsets(f)
        if not offsets:
            continue
        behind = [o.behind_m for o in offsets.values()]
        left = [o.left_m for o in offsets.values()]
        depth, width = max(behind) - min(behind), max(left) - min(left)
        if max(depth, width) <= MAX_FORMATION_M:
            continue
        largest = max(distances(f), key=lambda n: n.value)
        what = "wide" if width >= depth else "deep"
        yield codes.FORMATION_TOO_LARGE.at(
            largest.span,
            f"this formation is {max(depth, width):,.1f} m {what}, more than "
            f"{MAX_FORMATION_M:.0f} m",
            label="the largest distance",
            hint="row gaps and spacings are metres between neighbouring robots: a few metres "
            "at most",
        )


# ---------------------------------------------------------------------------- footprints


@dataclass(frozen=True)
class _Slot:
    index: int
    role: str
    row: int
    column: int
    offset: Offset
    model: RobotModel


@dataclass(frozen=True)
class _Pair:
    front: _Slot
    rear: _Slot
    free_along_m: float  # free gap along the path (negative: they overlap lengthwise)
    free_across_m: float  # free gap across the path

    @property
    def overlapping(self) -> bool:
        """The footprints overlap or touch."""
        return self.free_along_m <= TOUCH_M and self.free_across_m <= TOUCH_M

    @property
    def side_by_side(self) -> bool:
        """Both stand in the same row."""
        return self.front.row == self.rear.row


def _slots(context: Context, f: Formation) -> list[_Slot] | None:
    offsets = context.offsets(f)
    if offsets is None:
        return None
    slots: list[_Slot] = []
    for r, row in enumerate(f.rows):
        for c, name in enumerate(row):
            model = context.role_models.get(name.text)
            if model is not None:  # an unknown model is reported on its own
                slots.append(_Slot(len(slots), name.text, r, c, offsets[name.text], model))
    return slots


def _close_pairs(slots: list[_Slot]) -> Iterator[_Pair]:
    """Pairs that overlap, touch, or stand in line within the stop distance of each other.

    Robots are bucketed on a grid whose cells are as large as any distance at which two
    robots can interact, so only neighbouring cells are compared; the search stops after
    MAX_PAIRS pairs (every robot on one spot would otherwise be quadratic).
    """
    if not slots:
        return
    along = max(s.model.length_m for s in slots) + STOP_DISTANCE_M
    across = max(s.model.width_m for s in slots)

    def cell(s: _Slot) -> tuple[int, int]:
        return math.floor(s.offset.behind_m / along), math.floor(s.offset.left_m / across)

    cells: dict[tuple[int, int], list[_Slot]] = defaultdict(list)
    for s in slots:
        cells[cell(s)].append(s)
    found = 0
    for a in slots:
        ca, cb = cell(a)
        for neighbour in ((ca + i, cb + j) for i in (-1, 0, 1) for j in (-1, 0, 1)):
            for b in cells.get(neighbour, ()):
                if b.index <= a.index:
                    continue
                pair = _pair(a, b)
                if pair is not None:
                    yield pair
                    found += 1
                    if found >= MAX_PAIRS:
                        return


def _pair(a: _Slot, b: _Slot) -> _Pair | None:
    key_a = (a.offset.behind_m, a.row, a.column)
    key_b = (b.offset.behind_m, b.row, b.column)
    front, rear = (a, b) if key_a <= key_b else (b, a)
    along = abs(rear.offset.behind_m - front.offset.behind_m)
    across = abs(rear.offset.left_m - front.offset.left_m)
    pair = _Pair(
        front,
        rear,
        along - (front.model.length_m + rear.model.length_m) / 2,
        across - (front.model.width_m + rear.model.width_m) / 2,
    )
    in_line = pair.free_across_m < -TOUCH_M
    too_close = TOUCH_M < pair.free_along_m < STOP_DISTANCE_M - TOUCH_M
    return pair if pair.overlapping or (in_line and too_close and not pair.side_by_side) else None


def _responsible(f: Formation, pair: _Pair) -> tuple[Span, Number | None, int]:
    """The number(s) that set the pair's distance: their span, the number when it is one
    value, and how many gaps of it lie between the two."""
    a, b = sorted((pair.front, pair.rear), key=lambda s: (s.row, s.column))
    if a.row == b.row:
        values = f.spacings[0] if len(f.spacings) == 1 else f.spacings[a.row]
        first, last = a.column, b.column
    else:
        values = f.row_gaps
        first, last = a.row, b.row
    if len(values) == 1:
        return values[0].span, values[0], last - first
    return cover([n.span for n in values[first:last]]), None, last - first


@rule(Stage.CHECK, codes.FOOTPRINTS_OVERLAP, codes.GAP_UNDER_STOP_DISTANCE)
def footprints(context: Context) -> Iterator[Diagnostic]:
    """Footprints neither overlap nor touch, and robots in line keep the stop distance."""
    for f in context.formations:
        slots = _slots(context, f)
        if slots is None:
            continue
        by_token: dict[tuple[Span, bool], list[_Pair]] = defaultdict(list)
        for pair in _close_pairs(slots):
            by_token[(_responsible(f, pair)[0], pair.overlapping)].append(pair)
        for (_, overlapping), pairs in by_token.items():
            yield _overlap(f, pairs) if overlapping else _too_close(f, pairs)


def _also(pairs: list[_Pair]) -> str:
    rest = pairs[1:]
    if not rest:
        return ""
    shown = ", ".join(f"`{p.front.role}` and `{p.rear.role}`" for p in rest[:2])
    more = f" and {len(rest) - 2} more pairs" if len(rest) > 2 else ""
    return f" (also {shown}{more})"


def _needed(f: Formation, pair: _Pair, total_m: float, at_least: bool) -> str:
    """`make the row gap more than 1.2 m`, or for several values what they must add up to."""
    _, single, gaps = _responsible(f, pair)
    what = "spacing" if pair.side_by_side else "row gap"
    relation = "at least" if at_least else "more than"
    if single is not None:
        return f"make the {what} {relation} {metres(total_m / gaps)} m"
    return f"make the {what}s between them add up to {relation} {metres(total_m)} m"


def _overlap(f: Formation, pairs: list[_Pair]) -> Diagnostic:
    p = pairs[0]
    span, single, _ = _responsible(f, p)
    touching = max(p.free_along_m, p.free_across_m) >= -TOUCH_M
    if p.side_by_side:
        need = (p.front.model.width_m + p.rear.model.width_m) / 2
        hint = _needed(f, p, need, at_least=False) + ": half of each robot's width, together"
    else:
        need = (p.front.model.length_m + p.rear.model.length_m) / 2
        hint = (
            _needed(f, p, need + STOP_DISTANCE_M, at_least=True)
            + f": half of each robot's length, plus the {metres(STOP_DISTANCE_M)} m stop "
            "distance"
        )
    verb = "touch" if touching else "overlap"
    return codes.FOOTPRINTS_OVERLAP.at(
        span,
        f"the footprints of `{p.front.role}` and `{p.rear.role}` {verb} standing still"
        + _also(pairs),
        label=f"{single.text} m centre to centre" if single is not None else "too close",
        hint=hint,
    )


def _too_close(f: Formation, pairs: list[_Pair]) -> Diagnostic:
    p = pairs[0]
    span, _, _ = _responsible(f, p)
    need = (p.front.model.length_m + p.rear.model.length_m) / 2 + STOP_DISTANCE_M
    return codes.GAP_UNDER_STOP_DISTANCE.at(
        span,
        f"`{p.rear.role}` would stop for `{p.front.role}` ahead of it: their free gap of "
        f"{metres(p.free_along_m)} m is under the {metres(STOP_DISTANCE_M)} m stop distance"
        + _also(pairs),
        label=f"free gap {metres(p.free_along_m)} m",
        hint=_needed(f, p, need, at_least=True),
    )
