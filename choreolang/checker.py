"""The semantic checker: the rules a scenario that parses must still obey (codes C2xx).

It runs after `timeline.build` on the program and its show, reports the check rules of
`choreolang.rules` and passes the show structure's diagnostics (C101–C109) through — except
those that only repeat a mistake the checker reports on its own token (a formation line with
an unknown robot is one mistake, not also "not a subformation"), so that every mistake is
reported once.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping

from choreolang import codes
from choreolang.ast import Program, Say
from choreolang.diagnostics import Diagnostic
from choreolang.models import CATALOGUE, RobotModel
from choreolang.rules import Context, Stage, rules_of
from choreolang.rules.groups import broken_groups
from choreolang.source import SourceFile, Span
from choreolang.timeline import Show

# structure codes set off by a formation line with an unknown or repeated robot (on that line)
_LINE_CASCADES = frozenset(
    c.code
    for c in (
        codes.FIRST_NOT_FORMATION,
        codes.NOT_A_SUBFORMATION,
        codes.MERGE_WITHOUT_NEWVL,
        codes.BAD_SPLIT,
        codes.UNNAMED_MERGE,
    )
)
# structure codes about splits and groups, which say little while a formation line has an
# unknown robot or a group definition is broken: the split it was meant for fails, and then
# every instruction of its groups would be reported too
_SPLIT_CASCADES = frozenset(
    c.code
    for c in (
        codes.GROUP_NOT_ACTIVE,
        codes.NOT_A_SUBFORMATION,
        codes.BAD_SPLIT,
        codes.UNNAMED_MERGE,
    )
)


def check(
    source: SourceFile,
    program: Program,
    show: Show,
    structure: Iterable[Diagnostic],
    models: Mapping[str, RobotModel] | None = None,
) -> list[Diagnostic]:
    """The structure's diagnostics without cascades, and the check rules' diagnostics.

    `models` is the robot model catalogue to check against (default: the built-in one; a
    fleet file's models otherwise).
    """
    context = make_context(source, program, show, structure, models)
    found = list(context.structure)
    for rule in rules_of(Stage.CHECK):
        found.extend(rule.run(context))
    return found


def make_context(
    source: SourceFile,
    program: Program,
    show: Show,
    structure: Iterable[Diagnostic],
    models: Mapping[str, RobotModel] | None = None,
) -> Context:
    """The rules' context for one program; its `structure` holds no cascades."""
    raw = Context(source, program, show, tuple(structure), dict(models or CATALOGUE))
    kept = tuple(d for d in raw.structure if not _cascade(raw, d))
    return dataclasses.replace(raw, structure=kept)


def _cascade(context: Context, d: Diagnostic) -> bool:
    """True when `d` repeats a mistake that a check rule reports on its own token."""
    if d.code in _SPLIT_CASCADES and _groups_untrusted(context):
        return True
    if d.code in _LINE_CASCADES:
        spans = [d.span, *(label.span for label in d.labels)]
        return any(_bad_line(context, span) for span in spans)
    if d.code == codes.UNKNOWN_GROUP.code:  # `say` naming neither robot nor group: C202
        return any(
            isinstance(i, Say) and i.target is not None and i.target.span == d.span
            for i in context.program.body
        )
    return False


def _groups_untrusted(context: Context) -> bool:
    """True when a formation line names unknown or repeated robots or a group is broken."""
    return bool(broken_groups(context)) or any(context.role_errors(f) for f in context.formations)


def _bad_line(context: Context, span: Span) -> bool:
    return any(f.span == span and context.role_errors(f) for f in context.formations)
