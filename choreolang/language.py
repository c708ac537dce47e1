"""The vocabulary of the choreo language: every keyword with its parameters and reference text.

This is the single source of truth for the keyword set. The parser's messages, the language
server's hover and completion, the Pygments lexer and the TextMate grammar are derived from or
tested against it (a test fails when grammar/choreo.lark disagrees).
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass
from enum import Enum


class KeywordKind(Enum):
    """What a keyword starts."""

    BLOCK = "block"  # robots, groups, start: the header of a scenario
    SHAPE = "shape"  # formation lines
    INSTRUCTION = "instruction"  # movements and the extensions


@dataclass(frozen=True)
class Param:
    """One parameter of a statement, as the reference and the error messages name it."""

    name: str
    meaning: str
    optional: bool = False

    @property
    def display(self) -> str:
        """The parameter as written in a signature: `X` or `[GROUP]`."""
        return f"[{self.name}]" if self.optional else self.name


@dataclass(frozen=True)
class Keyword:
    """A keyword of the language with its signature and reference text."""

    word: str
    kind: KeywordKind
    params: tuple[Param, ...]
    summary: str

    @property
    def signature(self) -> str:
        """`move X THETA [GROUP]`."""
        return " ".join([self.word, *(p.display for p in self.params)])

    @property
    def required(self) -> tuple[Param, ...]:
        """The parameters that must be given."""
        return tuple(p for p in self.params if not p.optional)


_GROUP = Param("GROUP", "the group whose subformation runs this instruction", optional=True)
_FORMATION_PARAMS = (
    Param(
        "ARRANGEMENT",
        "rows front to back separated by `;`, robots in a row left to right separated by `,`",
    ),
    Param("ROW_GAPS", "metres between consecutive rows: one value, or one per gap, with `,`"),
    Param(
        "SPACINGS",
        "metres between neighbours in a row: one entry per row separated by `;` (one entry "
        "alone applies to every row); an entry is one value or one per gap, with `,`",
    ),
)


def _shape(word: str, constraint: str) -> Keyword:
    return Keyword(
        word,
        KeywordKind.SHAPE,
        _FORMATION_PARAMS,
        f"Formation line: {constraint}. Rows are centred on the leader's path; the leader is "
        "0.5 m ahead of the front row.",
    )


KEYWORDS: tuple[Keyword, ...] = (
    Keyword(
        "robots",
        KeywordKind.BLOCK,
        (Param("ROLE[:MODEL]...", "the robots' roles, each optionally with its robot model"),),
        "The first line of every scenario: the roles of the robots taking part, each "
        "optionally followed by `:MODEL` (husky, tradr, sim2d; default sim2d).",
    ),
    Keyword(
        "groups",
        KeywordKind.BLOCK,
        (),
        "Opens the optional block of group definitions (`NAME ROLE...` lines), closed by "
        "`start`. Groups are needed once the formation splits.",
    ),
    Keyword("start", KeywordKind.BLOCK, (), "Closes the `groups` block."),
    _shape("row", "one row of robots side by side"),
    _shape("column", "one robot per row, one behind the other"),
    _shape("triangle", "two rows, one robot in front"),
    _shape("square", "two rows of two robots"),
    _shape("grid", "any number of rows of any number of robots"),
    Keyword(
        "move",
        KeywordKind.INSTRUCTION,
        (
            Param("X", "metres to drive along the new heading (X ≥ 0)"),
            Param("THETA", "degrees to turn first; positive turns left (counter-clockwise)"),
            _GROUP,
        ),
        "Turn THETA degrees, then drive X metres along the new heading. The leader never "
        "turns on the spot: the corner is rounded.",
    ),
    Keyword(
        "circle",
        KeywordKind.INSTRUCTION,
        (
            Param(
                "R", "radius in metres; the centre is at (0, R) in the leader frame, R < 0: right"
            ),
            Param("THETA", "central angle in degrees (> 0)"),
            Param("OMEGA", "desired angular speed in rad/s (> 0)"),
            _GROUP,
        ),
        "Drive along a circular arc of radius |R| through THETA degrees at angular speed "
        "OMEGA (halved until the linear speed is feasible).",
    ),
    Keyword(
        "newVL",
        KeywordKind.INSTRUCTION,
        (),
        "Directly after formation lines: each (sub)formation just described gets a fresh "
        "virtual leader 0.5 m ahead of its front row, in the middle.",
    ),
    Keyword(
        "wait",
        KeywordKind.INSTRUCTION,
        (Param("SECONDS", "how long to stand still (> 0)"), _GROUP),
        "Stand still for SECONDS seconds.",
    ),
    Keyword(
        "spin",
        KeywordKind.INSTRUCTION,
        (Param("DEGREES", "how far every member turns on the spot; positive turns left"), _GROUP),
        "Every member turns on the spot by DEGREES while its slot stays; before the next "
        "movement the members turn back to the formation heading.",
    ),
    Keyword(
        "say",
        KeywordKind.INSTRUCTION,
        (
            Param('"TEXT"', "the sentence to speak, in double quotes"),
            Param("GROUP|ROLE", "who speaks (default: every robot)", optional=True),
        ),
        "Speak TEXT (a say event in the plan) without stopping.",
    ),
    Keyword(
        "speed",
        KeywordKind.INSTRUCTION,
        (Param("V", "cruise speed in m/s (> 0)"), _GROUP),
        "Set the cruise speed for the following movements (default 0.7 × the slowest "
        "member's v_max).",
    ),
)

BY_WORD: dict[str, Keyword] = {k.word: k for k in KEYWORDS}
SHAPES: frozenset[str] = frozenset(k.word for k in KEYWORDS if k.kind is KeywordKind.SHAPE)
INSTRUCTIONS: frozenset[str] = frozenset(
    k.word for k in KEYWORDS if k.kind is KeywordKind.INSTRUCTION
)
BLOCK_WORDS: frozenset[str] = frozenset(k.word for k in KEYWORDS if k.kind is KeywordKind.BLOCK)


def closest_keyword(word: str, candidates: frozenset[str] | None = None) -> str | None:
    """The keyword `word` is most likely a misspelling of (case-insensitive), or None."""
    pool = sorted(candidates if candidates is not None else BY_WORD)
    folded = {c.lower(): c for c in pool}
    lowered = word.lower()
    if lowered in folded:
        return folded[lowered]
    # newV1 -> newVL: digits that look like letters are a common slip
    lookalike = lowered.translate(str.maketrans("10", "lo"))
    if lookalike in folded:
        return folded[lookalike]
    match = difflib.get_close_matches(lowered, list(folded), n=1, cutoff=0.7)
    return folded[match[0]] if match else None
