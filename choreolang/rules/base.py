"""The rule registry: every check rule and style rule, with the codes it may report.

A rule is a function of the `Context` (the parsed program, its show and the robot models)
returning diagnostics. Each family module registers its rules with `@rule(stage, *codes)`; the
checker runs the CHECK rules, the linter the CHECK and the STYLE rules. The codes a rule
declares are the ones it may report (a test holds every rule to them), so the registry can
say which rule stands behind each code.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from enum import Enum
from typing import TYPE_CHECKING

from choreolang.diagnostics import Code, Diagnostic

if TYPE_CHECKING:
    from choreolang.rules.context import Context


class Stage(Enum):
    """Which command runs a rule: `check` (and lint), or only `lint`."""

    CHECK = "check"
    STYLE = "style"


RuleFunction = Callable[["Context"], Iterable[Diagnostic]]


@dataclass(frozen=True)
class Rule:
    """One rule: its function, its stage and the codes it may report."""

    name: str
    stage: Stage
    codes: tuple[Code, ...]
    function: RuleFunction

    @property
    def description(self) -> str:
        """The first line of the rule's docstring."""
        doc = self.function.__doc__ or ""
        return doc.strip().splitlines()[0] if doc.strip() else self.name

    def run(self, context: Context) -> list[Diagnostic]:
        """The rule's diagnostics for `context`."""
        return list(self.function(context))


RULES: list[Rule] = []


def rule(stage: Stage, *codes: Code) -> Callable[[RuleFunction], RuleFunction]:
    """Register the decorated function as a rule of `stage` reporting `codes`."""

    def register(function: RuleFunction) -> RuleFunction:
        name = f"{function.__module__.rsplit('.', 1)[-1]}.{function.__name__}"
        RULES.append(Rule(name, stage, codes, function))
        return function

    return register
