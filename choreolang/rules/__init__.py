"""The rules of `choreo check` and `choreo lint`, one module per family.

Check rules (errors and warnings of the semantic checker, C2xx): `roles`, `groups`,
`changes`, `formations`, `movement`, `duration`. Style rules (`choreo lint` only, L1xx–L3xx):
`layout`, `numbers`, `show_style`. Importing this package registers them all in `base.RULES`.
"""

from __future__ import annotations

from choreolang.rules import (  # noqa: F401  (importing registers the rules)
    changes,
    duration,
    formations,
    groups,
    layout,
    movement,
    numbers,
    roles,
    show_style,
)
from choreolang.rules.base import RULES, Rule, Stage
from choreolang.rules.context import Context


def rules_of(stage: Stage) -> tuple[Rule, ...]:
    """The registered rules of one stage, in registration order."""
    return tuple(r for r in RULES if r.stage is stage)


__all__ = ["RULES", "Context", "Rule", "Stage", "rules_of"]
