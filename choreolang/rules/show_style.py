"""Style of the show itself (L301–L306): lines that do less than they seem to."""

from __future__ import annotations

from collections.abc import Iterator

from choreolang import codes
from choreolang.ast import Formation, Move, Say
from choreolang.diagnostics import Diagnostic, Label
from choreolang.formation import row_gaps_m, row_spacings_m
from choreolang.rules.base import Stage, rule
from choreolang.rules.context import Context

LARGEST_TURN_DEG = 180.0


@rule(Stage.STYLE, codes.ZERO_LENGTH_MOVE, codes.LARGE_TURN)
def moves(context: Context) -> Iterator[Diagnostic]:
    """A `move` drives somewhere, and turns the short way round."""
    for move in (i for i in context.program.body if isinstance(i, Move)):
        x, theta = move.distance_m, move.angle_deg
        if x.value == 0:
            if theta.value == 0:
                message, hint = "`move 0 0` does nothing", "remove the line"
            else:
                message = f"`move 0 {theta.text}` turns without driving"
                hint = (
                    "the formation cannot turn on the spot: give the turn a distance, "
                    "or use `spin` to turn the robots where they stand"
                )
            yield codes.ZERO_LENGTH_MOVE.at(x.span, message, label="zero metres", hint=hint)
        if abs(theta.value) > LARGEST_TURN_DEG:
            short = -((180 - theta.value) % 360 - 180)  # in (−180, 180], as the compiler
            turned = round(short, 6)
            if turned == 0:
                message = (
                    f"`move {x.text} {theta.text}` does not turn: {theta.text}° is a whole "
                    "number of turns"
                )
                hint = f"write `move {x.text} 0`; for a loop, use `circle`"
            else:
                side = "left" if turned > 0 else "right"
                message = (
                    f"`move {x.text} {theta.text}` turns {abs(turned):g}° to the {side}: the "
                    "leader turns the short way round"
                )
                hint = f"write `{turned:g}`, the turn the robots make; for a loop, use `circle`"
            yield codes.LARGE_TURN.at(theta.span, message, label="more than half a turn", hint=hint)


@rule(Stage.STYLE, codes.REPLACED_FORMATION)
def replaced_formations(context: Context) -> Iterator[Diagnostic]:
    """A formation line is driven before another one replaces it."""
    if context.structure_failed:
        return  # instructions the structure refused are missing from the timelines
    for change in context.trace.changes:
        if change.opening or change.realised or change.replaced_by is None:
            continue
        later = change.replaced_by
        line = context.source.position(later.span.start).line
        yield codes.REPLACED_FORMATION.at(
            change.line.span,
            f"this formation line is replaced by the one on line {line} before any movement",
            label="never taken",
            labels=[Label(later.keyword, "replaces it")],
            hint="remove it, or add the movement during which the robots should take it",
        )


@rule(Stage.STYLE, codes.REPLACED_SPEED)
def replaced_speeds(context: Context) -> Iterator[Diagnostic]:
    """A `speed` applies to some movement before the next `speed`."""
    if context.structure_failed:
        return
    for speed in context.trace.replaced_speeds:
        yield codes.REPLACED_SPEED.at(
            speed.span,
            "this `speed` is replaced by another before any movement",
            label="never used",
            hint="remove it",
        )


@rule(Stage.STYLE, codes.EMPTY_SAY)
def empty_says(context: Context) -> Iterator[Diagnostic]:
    """`say` has something to say."""
    for say in (i for i in context.program.body if isinstance(i, Say)):
        if not say.text.strip():
            yield codes.EMPTY_SAY.at(
                say.text_span,
                "`say` with an empty text",
                label="nothing to speak",
                hint='write the sentence, e.g. `say "Hello"`, or remove the line',
            )


@rule(Stage.STYLE, codes.UNUSED_DISTANCE)
def unused_distances(context: Context) -> Iterator[Diagnostic]:
    """Row gaps and spacings that separate nothing are written `0`."""
    for f in (i for i in context.program.body if isinstance(i, Formation)):
        if row_gaps_m(f) is None or row_spacings_m(f) is None:
            continue  # wrong counts are reported by the checker
        unused = []
        if len(f.rows) == 1:
            unused += [("ROW_GAPS", n) for n in f.row_gaps]
        if len(f.spacings) == 1:
            if all(len(row) == 1 for row in f.rows):
                unused += [("SPACINGS", n) for n in f.spacings[0]]
        else:
            for row, entry in zip(f.rows, f.spacings, strict=True):
                if len(row) == 1:
                    unused += [("SPACINGS", n) for n in entry]
        for what, number in unused:
            if number.value == 0:
                continue
            reason = (
                "a single row has no row gap"
                if what == "ROW_GAPS"
                else ("a row of one robot has no spacing")
            )
            yield codes.UNUSED_DISTANCE.at(
                number.span,
                f"{reason}: `{number.text}` is ignored",
                label="separates nothing",
                hint="write `0`",
            )
