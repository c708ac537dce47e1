"""Generate docs/diagnostics.md from the code registry (choreolang.codes).

    python -m choreolang.docs_gen           # rewrite docs/diagnostics.md
    python -m choreolang.docs_gen --check   # exit 1 when it is out of date

Every code gets its meaning, a failing example with what choreo reports on it, and the fixed
example. The failing examples are run through the stage that reports the code, so the page
shows real output; tests hold every failing example to producing its code and every fixed
one to not producing it.
"""

from __future__ import annotations

import argparse
import codecs
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from choreolang import codes
from choreolang.diagnostics import Code, Diagnostic
from choreolang.source import SourceFile

if TYPE_CHECKING:
    from choreolang.compiler import LeaderMode
    from choreolang.world import World

DOC = Path(__file__).resolve().parent.parent / "docs" / "diagnostics.md"
EXAMPLE_NAME = "example.choreo"
FLEET_NAME = "fleet.toml"
FLEET_CODES = frozenset({"C250", "C251", "C252", "C253"})
BYTES_CODES = frozenset({"P001"})  # examples written with `\xNN` escapes for raw bytes
BOX_AHEAD = """
version = 1
name = "box-ahead"
[[obstacles]]
name = "box"
polygon = [[4.0, -0.3], [4.4, -0.3], [4.4, 0.3], [4.0, 0.3]]
"""
"""A world with a box 0.6 m wide, 4.0 to 4.4 m ahead of the formation's start, on its path:
the world the examples of V202 and V203 assume."""
R3_LIDAR_DROPOUT = """
version = 1
name = "r3-lidar-dropout"
[[events]]
t_s = 2.0
kind = "lidar_dropout"
robot = "R3"
"""
"""A world in which R3's LIDAR goes silent at show time 2 s (the examples of V204)."""
EXAMPLE_WORLDS = {
    "V201": "thesis-room",
    "V202": BOX_AHEAD,
    "V203": BOX_AHEAD,
    "V204": R3_LIDAR_DROPOUT,
}
"""The world (a named one or a world file's text) a verifier code's examples are checked in,
as its explanation says."""
EXAMPLE_LEADERS: dict[str, LeaderMode] = {"V301": "thesis"}
"""The leader a code's examples are compiled with (else the smooth one)."""

_STAGES = (
    (
        "P",
        "Parse",
        "The text is not a scenario. The parser reports every broken line of a file in one "
        "run; nothing else is checked until the file parses.",
    ),
    (
        "C",
        "Check",
        "The scenario parses but cannot be driven as written. C1xx: the show's structure "
        "(`choreolang.timeline`); C2xx: the semantic checker (`choreolang.rules`); C25x: fleet "
        "files given with `--fleet`; C4xx: the compiler.",
    ),
    ("V", "Verify", "The compiled plan is unsafe or infeasible: collisions, limits, arena."),
    (
        "L",
        "Lint",
        "Style, reported by `choreo lint` only, always as warnings. `choreo fmt` fixes every "
        "L1xx and L2xx. Choose warnings with `--select`/`--ignore` (code prefixes) or with "
        "`select`/`ignore` in `[tool.choreo.lint]` of `pyproject.toml` (`[lint]` of "
        "`choreo.toml`); errors are always reported.",
    ),
    ("E", "Internal", "choreo itself failed."),
)


def example_diagnostics(code: Code, text: str) -> tuple[SourceFile, tuple[Diagnostic, ...]]:
    """What the stage that reports `code` says about the example `text`."""
    from choreolang.fleet import load_fleet
    from choreolang.lint import lint_bytes
    from choreolang.pipeline import check_bytes

    if code.code in FLEET_CODES:
        fleet = load_fleet(SourceFile(FLEET_NAME, text))
        return fleet.source, fleet.diagnostics
    data = example_bytes(code, text)
    if code.code.startswith("L"):
        result = lint_bytes(EXAMPLE_NAME, data)
    else:
        leader = EXAMPLE_LEADERS.get(code.code, "smooth")
        result = check_bytes(EXAMPLE_NAME, data, world=example_world(code), leader=leader)
    return result.source, result.diagnostics


def example_world(code: Code) -> World | None:
    """The world `code`'s examples are checked in (`EXAMPLE_WORLDS`; None: the open floor)."""
    from choreolang.world import load_world, parse_world

    world = EXAMPLE_WORLDS.get(code.code)
    if world is None:
        return None
    return parse_world(world, "example.toml") if "\n" in world else load_world(world)


def example_bytes(code: Code, text: str) -> bytes:
    """The bytes of an example (`\\xNN` escapes are raw bytes where the code is about bytes)."""
    if code.code in BYTES_CODES:
        decoded, _ = codecs.escape_decode(text.encode("utf-8"))
        return bytes(decoded)
    return text.encode("utf-8")


def _order(code: Code) -> tuple[int, str]:
    letters = [letter for letter, _, _ in _STAGES]
    letter = code.code[0]
    return (letters.index(letter) if letter in letters else len(letters), code.code)


def _anchor(code: Code) -> str:
    return f"{code.code.lower()}-{code.name}"


def _reported_by() -> dict[str, list[str]]:
    from choreolang.rules import RULES

    found: dict[str, list[str]] = {}
    for rule in RULES:
        for code in rule.codes:
            found.setdefault(code.code, []).append(f"choreolang.rules.{rule.name}")
    return found


def _modules_of(code: str, rules: dict[str, list[str]]) -> list[str]:
    if code in rules:
        return rules[code]
    if code.startswith("P"):
        return ["choreolang.parser"]
    if code.startswith("C1"):
        return ["choreolang.timeline"]
    if code in FLEET_CODES:
        return ["choreolang.fleet"]
    return []


def _visible(text: str) -> tuple[str, list[str]]:
    """The example as shown, with invisible characters marked, and notes on the marks."""
    notes = []
    lines = []
    for line in text.split("\n"):
        stripped = line.rstrip(" ")
        if len(stripped) != len(line):
            line = stripped + "·" * (len(line) - len(stripped))
            notes.append("`·` marks a trailing space")
        if "\t" in line:
            line = line.replace("\t", "→")
            notes.append("`→` marks a tab")
        lines.append(line)
    if "\\x" in text:
        notes.append("`\\xNN` stands for the byte NN (hexadecimal)")
    return "\n".join(lines).rstrip("\n"), sorted(set(notes))


def _block(code: Code, text: str) -> list[str]:
    shown, notes = _visible(text)
    language = "toml" if code.code in FLEET_CODES else "choreo"
    out = [f"```{language}", shown, "```"]
    if notes:
        out += ["", "(" + "; ".join(notes) + ")"]
    return out


def _reported(code: Code, text: str) -> list[str]:
    source, diagnostics = example_diagnostics(code, text)
    if not diagnostics:
        return ["```text", "(nothing reported)", "```"]
    out = ["```text"]
    for d in diagnostics:
        p = source.position(d.span.start)
        out.append(f"{source.name}:{p.line}:{p.column}: {d.severity.value}[{d.code}]: {d.message}")
        if d.hint:
            out.append(f"    hint: {d.hint}")
    out.append("```")
    return out


def render() -> str:
    """The text of docs/diagnostics.md."""
    entries = sorted(codes.REGISTRY.values(), key=_order)
    rules = _reported_by()
    out = [
        "# Diagnostics reference",
        "",
        "<!-- Generated from choreolang/codes.py by `python -m choreolang.docs_gen`; do not edit."
        " -->",
        "",
        "Every finding of `choreo check` and `choreo lint` has a stable code: the letter says "
        "the stage, the number the rule, and a code is never renumbered or reused. The JSON "
        "output (`--format json`) carries it as `code`. Each entry below says what the code "
        "means, shows a failing example with what choreo reports on it, and the fixed "
        "example.",
        "",
        "| code | name | severity | summary |",
        "|---|---|---|---|",
    ]
    for code in entries:
        summary = code.summary.replace("|", "\\|")
        out.append(
            f"| [{code.code}](#{_anchor(code)}) | {code.name} | {code.severity.value} | {summary} |"
        )
    for letter, title, intro in _STAGES:
        members = [c for c in entries if c.code.startswith(letter)]
        if not members:
            continue
        out += ["", f"## {title} ({letter})", "", intro]
        for code in members:
            out += ["", f"### {code.code} {code.name}", ""]
            out.append(f"**{code.severity.value}** — {code.summary}")
            if code.explanation:
                out += ["", code.explanation]
            modules = _modules_of(code.code, rules)
            if modules:
                out += ["", "Reported by " + " and ".join(f"`{m}`" for m in modules) + "."]
            if code.bad_example:
                out += ["", "Fails:", "", *_block(code, code.bad_example)]
                out += ["", "reported as:", "", *_reported(code, code.bad_example)]
            if code.good_example:
                out += ["", "Fixed:", "", *_block(code, code.good_example)]
    return "\n".join(out) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    """Write docs/diagnostics.md, or with `--check` say whether it is up to date."""
    parser = argparse.ArgumentParser(prog="python -m choreolang.docs_gen", description=__doc__)
    parser.add_argument("--check", action="store_true", help="exit 1 when the file is stale")
    args = parser.parse_args(argv)
    text = render()
    current = DOC.read_text("utf-8") if DOC.exists() else None
    if args.check:
        if current != text:
            print(f"{DOC} is out of date: run python -m choreolang.docs_gen", file=sys.stderr)
            return 1
        return 0
    if current != text:
        DOC.write_text(text, "utf-8")
        print(f"wrote {DOC}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
