"""Group definitions (C210–C215): their members, their names, and whether they are used.

The rules of groups on the timeline (unknown or inactive groups, instructions while split,
splits and merges) are the show structure's, C102–C109 in choreolang.timeline.
"""

from __future__ import annotations

from collections.abc import Iterator

from choreolang import codes
from choreolang.ast import GroupDef
from choreolang.diagnostics import Diagnostic, Label
from choreolang.rules.base import Stage, rule
from choreolang.rules.context import Context, group_name
from choreolang.rules.roles import declared_once


def definitions(context: Context) -> tuple[GroupDef, ...]:
    """The group lines of the `groups` block."""
    block = context.program.groups
    return block.groups if block is not None else ()


def broken_groups(context: Context) -> frozenset[str]:
    """Groups whose definition has an error, so that using them reports nothing more."""
    broken = set()
    first: dict[str, GroupDef] = {}
    for g in definitions(context):
        members = [m.text for m in g.members]
        if not members or not set(members) <= context.roles:
            broken.add(g.name.text)
        if g.name.text in first:
            continue
        first[g.name.text] = g
        if _alias_of(context, g) is not None:
            broken.add(g.name.text)
    return frozenset(broken)


def _alias_of(context: Context, group: GroupDef) -> GroupDef | None:
    """An earlier group (first definitions only) with exactly the same robots."""
    members = frozenset(m.text for m in group.members)
    seen: set[str] = set()
    for g in definitions(context):
        if g is group:
            return None
        if g.name.text in seen:
            continue
        seen.add(g.name.text)
        if members and frozenset(m.text for m in g.members) == members:
            return g
    return None


@rule(Stage.CHECK, codes.UNKNOWN_GROUP_MEMBER, codes.MEMBER_TWICE_IN_GROUP, codes.EMPTY_GROUP)
def group_members(context: Context) -> Iterator[Diagnostic]:
    """A group holds declared robots, each once, and at least one."""
    declared = list(context.program.roles)
    for g in definitions(context):
        if not g.members:
            yield codes.EMPTY_GROUP.at(
                g.name.span,
                f"group `{g.name.text}` has no robots",
                label="empty",
                hint=f"list its robots after the name: `{g.name.text} {declared[0]} ...`"
                if declared
                else "list its robots after the name",
            )
        yield from _members_declared_once(context, g)


def _members_declared_once(context: Context, group: GroupDef) -> Iterator[Diagnostic]:
    name = group.name.text
    return declared_once(
        context,
        group.members,
        (codes.UNKNOWN_GROUP_MEMBER, lambda r: f"group `{name}` lists `{r}`, which is not a robot"),
        (
            codes.MEMBER_TWICE_IN_GROUP,
            lambda r: f"group `{name}` lists `{r}` twice",
            lambda r: f"remove the second `{r}`",
        ),
    )


@rule(Stage.CHECK, codes.DUPLICATE_GROUP, codes.SAME_ROBOTS_AS_GROUP)
def group_names(context: Context) -> Iterator[Diagnostic]:
    """Group names are unique, and no two groups have the same robots."""
    first: dict[str, GroupDef] = {}
    for g in definitions(context):
        name = g.name
        if name.text in first:
            yield codes.DUPLICATE_GROUP.at(
                name.span,
                f"group `{name.text}` is defined twice",
                label="defined again",
                labels=[Label(first[name.text].name.span, "first defined here")],
                hint="rename one of them; the first definition counts",
            )
            continue
        first[name.text] = g
        alias = _alias_of(context, g)
        if alias is not None:
            yield codes.SAME_ROBOTS_AS_GROUP.at(
                name.span,
                f"group `{name.text}` has exactly the robots of group `{alias.name.text}`",
                label="same robots",
                labels=[Label(alias.name.span, "defined here")],
                hint=f"a formation line with these robots defines `{alias.name.text}`; "
                f"use that name, or change the members",
            )


@rule(Stage.CHECK, codes.UNUSED_GROUP)
def unused_groups(context: Context) -> Iterator[Diagnostic]:
    """A group is split off, merged or named by some instruction."""
    if context.structure_failed or broken_groups(context) or not context.show.units:
        return  # a broken or empty show, or a broken group block: being unused says little
    used = {u.group for u in context.show.units if u.group is not None}
    for instruction in context.program.body:
        named = group_name(instruction)
        if named is not None:
            used.add(named.text)
    reported: set[str] = set()
    for g in definitions(context):
        name = g.name.text
        if name in used or name in reported:
            continue
        reported.add(name)
        yield codes.UNUSED_GROUP.at(
            g.name.span,
            f"group `{name}` is never used",
            label="defined but unused",
            hint="split it off with a formation line holding exactly its robots, or remove "
            "its definition",
        )
