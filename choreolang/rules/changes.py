"""Formation changes on the timelines (C220, C221): slots move only while the formation drives.

A formation line gives its robots new offsets, reached over the next movement (design §3
"Formation changes"). Whether a line moves slots, and whether a movement follows, comes from
the walk along the units' timelines (`Context.trace`). Whether robots brought together by
`newVL` share a heading needs the compiled paths: that is the compiler's check.
"""

from __future__ import annotations

from collections.abc import Iterator

from choreolang import codes
from choreolang.ast import Speed, Wait
from choreolang.diagnostics import Diagnostic
from choreolang.rules.base import Stage, rule
from choreolang.rules.context import Context, role_list


@rule(Stage.CHECK, codes.CHANGE_WITHOUT_MOVEMENT, codes.NO_EFFECT_AT_END)
def changes_at_the_end(context: Context) -> Iterator[Diagnostic]:
    """A formation change needs a movement after it; one that moves nothing does nothing."""
    if context.structure_failed:
        return  # instructions the structure refused are missing from the timelines
    for change in context.trace.changes:
        if change.realised or change.replaced_by is not None or change.moved is None:
            continue
        line = change.line
        if change.moved:
            yield codes.CHANGE_WITHOUT_MOVEMENT.at(
                line.span,
                f"this formation change moves {role_list(change.moved)}, but no movement "
                "follows it",
                label="slots would move sideways on the spot",
                hint="add a `move` or `circle` after it, during which the slots move, or "
                "remove the line",
            )
        elif not change.opening:
            yield codes.NO_EFFECT_AT_END.at(
                line.span,
                "this formation line changes nothing: no slot moves and no movement follows",
                label="no effect",
                hint="remove the line",
            )


@rule(Stage.CHECK, codes.NO_EFFECT_AT_END)
def idle_instructions_at_the_end(context: Context) -> Iterator[Diagnostic]:
    """`speed` after the last movement and `wait` after the last action change nothing."""
    if context.structure_failed:
        return
    for instruction in context.trace.idle_tail:
        if isinstance(instruction, Speed):
            yield codes.NO_EFFECT_AT_END.at(
                instruction.span,
                "`speed` after the last movement has no effect",
                label="no movement follows",
                hint="move it before the movements it is meant for, or remove it",
            )
        elif isinstance(instruction, Wait):
            yield codes.NO_EFFECT_AT_END.at(
                instruction.span,
                "`wait` after the last action has no effect: nothing follows to wait for",
                label="nothing follows",
                hint="remove it; the robots stand still at the end anyway",
            )
