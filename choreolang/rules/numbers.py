"""Number style (L201, L202): numbers spelt the plain way. `choreo fmt` rewrites them.

`canonical_number` is the one definition of the plain spelling, used by the formatter.
"""

from __future__ import annotations

from collections.abc import Iterator

from choreolang import codes
from choreolang.ast import Number
from choreolang.diagnostics import Diagnostic
from choreolang.rules.base import Stage, rule
from choreolang.rules.context import Context, numbers


def _abbreviated(text: str) -> bool:
    """`1.` or `.5` (with or without a sign)."""
    digits = text.lstrip("+-")
    return digits.startswith(".") or digits.endswith(".")


def _redundant_sign(number: Number) -> bool:
    """`+2`, or a `-` before zero."""
    return number.text.startswith("+") or (number.text.startswith("-") and number.value == 0)


def canonical_number(number: Number) -> str:
    """The plain spelling of a number: no `+`, no `-` before zero, `1.0` for `1.`, `0.5` for
    `.5`. Everything else (trailing zeros, leading zeros) stays as written."""
    text = number.text
    if _redundant_sign(number):
        text = text.lstrip("+-")
    sign = text[0] if text[:1] in ("+", "-") else ""
    digits = text[len(sign) :]
    if digits.startswith("."):
        digits = "0" + digits
    if digits.endswith("."):
        digits += "0"
    return sign + digits


@rule(Stage.STYLE, codes.NUMBER_STYLE, codes.REDUNDANT_SIGN)
def number_style(context: Context) -> Iterator[Diagnostic]:
    """Numbers are written `1.0`, `0.5` and `2`, not `1.`, `.5` and `+2`."""
    for instruction in context.program.body:
        for number in numbers(instruction):
            fixed = canonical_number(number)
            if _abbreviated(number.text):
                yield codes.NUMBER_STYLE.at(
                    number.span,
                    f"write `{fixed}` rather than `{number.text}`",
                    label="abbreviated number",
                    hint=f"write `{fixed}` (`choreo fmt` does)",
                )
            if _redundant_sign(number):
                yield codes.REDUNDANT_SIGN.at(
                    number.span,
                    f"the sign of `{number.text}` says nothing",
                    label="redundant sign",
                    hint=f"write `{fixed}` (`choreo fmt` does)",
                )
