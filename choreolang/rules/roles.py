"""Roles and robot models (C201–C205): who takes part, and what they are."""

from __future__ import annotations

import difflib
from collections.abc import Callable, Iterable, Iterator

from choreolang import codes
from choreolang.ast import Name, Say
from choreolang.diagnostics import Code, Diagnostic, Label
from choreolang.rules.base import Stage, rule
from choreolang.rules.context import Context


def closest(word: str, candidates: list[str]) -> str | None:
    """The candidate `word` is most likely a misspelling of, or None."""
    match = difflib.get_close_matches(word, candidates, n=1, cutoff=0.6)
    return match[0] if match else None


def did_you_mean(word: str, candidates: list[str], noun: str) -> str:
    """A hint naming the closest candidate, or listing them."""
    guess = closest(word, candidates)
    if guess is not None:
        return f"did you mean `{guess}`?"
    shown = ", ".join(f"`{c}`" for c in candidates[:8]) + (", …" if len(candidates) > 8 else "")
    return f"the {noun} are {shown}" if candidates else f"there are no {noun}"


def declared_once(
    context: Context,
    names: Iterable[Name],
    unknown: tuple[Code, Callable[[str], str]],
    again: tuple[Code, Callable[[str], str], Callable[[str], str]],
) -> Iterator[Diagnostic]:
    """Names of declared robots, each listed once: `unknown` is (code, message of the name)
    for a name not on the `robots` line, `again` (code, message, hint) for a repeat."""
    declared = list(context.program.roles)
    seen: dict[str, Name] = {}
    for name in names:
        if name.text not in context.roles:
            code, message = unknown
            yield code.at(
                name.span,
                message(name.text),
                label="not on the `robots` line",
                hint=did_you_mean(name.text, declared, "robots"),
            )
        elif name.text in seen:
            code, message, hint = again
            yield code.at(
                name.span,
                message(name.text),
                label="again",
                labels=[Label(seen[name.text].span, "first here")],
                hint=hint(name.text),
            )
        else:
            seen[name.text] = name


@rule(Stage.CHECK, codes.DUPLICATE_ROLE)
def duplicate_roles(context: Context) -> Iterator[Diagnostic]:
    """Every role on the `robots` line is unique."""
    first: dict[str, Name] = {}
    for decl in context.program.robots.robots:
        role = decl.role
        if role.text in first:
            yield codes.DUPLICATE_ROLE.at(
                role.span,
                f"robot `{role.text}` is listed twice on the `robots` line",
                label="listed again",
                labels=[Label(first[role.text].span, "first listed here")],
                hint="list every robot once; give a second robot a role of its own",
            )
        else:
            first[role.text] = role


@rule(Stage.CHECK, codes.UNKNOWN_ROLE, codes.ROLE_TWICE_IN_FORMATION)
def formation_roles(context: Context) -> Iterator[Diagnostic]:
    """Formation lines name declared robots, each once."""
    for formation in context.formations:
        yield from declared_once(
            context,
            (n for row in formation.rows for n in row),
            (codes.UNKNOWN_ROLE, lambda r: f"unknown robot `{r}` in this formation line"),
            (
                codes.ROLE_TWICE_IN_FORMATION,
                lambda r: f"robot `{r}` appears twice in this formation line",
                lambda _: "a robot has one slot per formation: list it once",
            ),
        )


@rule(Stage.CHECK, codes.UNKNOWN_ROLE)
def say_targets(context: Context) -> Iterator[Diagnostic]:
    """`say` speaks through a declared robot or a defined group."""
    groups = list(context.groups)
    for say in (i for i in context.program.body if isinstance(i, Say)):
        target = say.target
        if target is None or target.text in context.roles or target.text in context.groups:
            continue
        candidates = list(context.program.roles) + groups
        yield codes.UNKNOWN_ROLE.at(
            target.span,
            f"`say` names `{target.text}`, which is neither a robot nor a group",
            label="unknown",
            hint=did_you_mean(target.text, candidates, "robots and groups"),
        )


@rule(Stage.CHECK, codes.UNKNOWN_MODEL)
def robot_models(context: Context) -> Iterator[Diagnostic]:
    """Every robot model is in the catalogue (or the fleet file)."""
    known = sorted(context.models)
    for decl in context.program.robots.robots:
        model = decl.model
        if model is None or model.text in context.models:
            continue
        guess = closest(model.text, known) or closest(model.text.lower(), known)
        listing = ", ".join(f"`{m}`" for m in known)
        hint = f"did you mean `{guess}`? (models: {listing})" if guess else f"models: {listing}"
        yield codes.UNKNOWN_MODEL.at(
            model.span,
            f"unknown robot model `{model.text}`",
            label="not in the catalogue",
            hint=hint + "; a fleet file (`--fleet FILE`) can add models",
        )


@rule(Stage.CHECK, codes.EMPTY_BODY)
def body_present(context: Context) -> Iterator[Diagnostic]:
    """The scenario has a body."""
    program = context.program
    if program.body or not program.robots.robots:
        return
    example = "row " + ",".join(dict.fromkeys(program.roles)) + " 0 1.2"
    yield codes.EMPTY_BODY.at(
        program.robots.keyword,
        "the scenario has no instructions",
        label="nothing places these robots",
        hint=f"add a formation line holding every robot, e.g. `{example}`, then movements",
    )
