"""The registry of diagnostic codes. Codes are stable: never renumber or reuse one.

The letter says the stage: `P` parse, `C` check, `V` verify, `L` lint, `E` internal.
docs/diagnostics.md is generated from this registry.
"""

from __future__ import annotations

from choreolang.diagnostics import Code, Severity

REGISTRY: dict[str, Code] = {}


def _register(
    code: str,
    name: str,
    severity: Severity,
    summary: str,
    explanation: str,
    bad: str,
    good: str,
) -> Code:
    if code in REGISTRY:
        raise ValueError(f"diagnostic code {code} registered twice")
    entry = Code(code, name, severity, summary, explanation.strip(), bad, good)
    REGISTRY[code] = entry
    return entry


_E = Severity.ERROR
_HEADER = "robots R1 R2\n"

# ---------------------------------------------------------------------------- parse: files

NOT_UTF8 = _register(
    "P001",
    "not-utf8",
    _E,
    "The file is not valid UTF-8 text.",
    "Scenarios are UTF-8 text. The message names the byte offset of the first byte that is "
    "not UTF-8; re-save the file as UTF-8.",
    "robots R1 R2\\xff\n",
    _HEADER,
)
EMPTY_SCENARIO = _register(
    "P002",
    "empty-scenario",
    _E,
    "The scenario has no statements.",
    "A scenario begins with a `robots` line naming the robots. `choreo demo` prints a "
    "commented example.",
    "# nothing here yet\n",
    _HEADER + "row R1,R2 0 1.2\nmove 2 0\n",
)
MISSING_ROBOTS = _register(
    "P003",
    "missing-robots-line",
    _E,
    "The scenario does not begin with a `robots` line.",
    "The first statement of every scenario lists the robots' roles: `robots R1 R2`.",
    "row R1,R2 0 1.2\nmove 2 0\n",
    _HEADER + "row R1,R2 0 1.2\nmove 2 0\n",
)
DUPLICATE_ROBOTS = _register(
    "P004",
    "duplicate-robots-line",
    _E,
    "A second `robots` line.",
    "A scenario has exactly one `robots` line, its first statement; list every robot there.",
    _HEADER + "robots R3\n",
    "robots R1 R2 R3\n",
)
UNCLOSED_GROUPS = _register(
    "P005",
    "unclosed-groups-block",
    _E,
    "The `groups` block is not closed by `start`.",
    "Group definitions stand between `groups` and `start`; the first instruction must come "
    "after `start`.",
    _HEADER + "groups\ng1 R1\ng2 R2\nrow R1,R2 0 1.2\n",
    _HEADER + "groups\ng1 R1\ng2 R2\nstart\nrow R1,R2 0 1.2\n",
)
MISPLACED_BLOCK = _register(
    "P006",
    "misplaced-block",
    _E,
    "`groups` or `start` in the wrong place.",
    "The `groups` block comes right after the `robots` line, once, and `start` closes it; "
    "neither may appear among the instructions.",
    _HEADER + "row R1,R2 0 1.2\ngroups\n",
    _HEADER + "groups\ng1 R1\nstart\nrow R1,R2 0 1.2\n",
)
GROUP_OUTSIDE_BLOCK = _register(
    "P007",
    "group-outside-block",
    _E,
    "A line that is not an instruction (a group definition outside the `groups` block?).",
    "Every body line starts with a shape (`row`, `column`, `triangle`, `square`, `grid`) or "
    "an instruction (`move`, `circle`, `newVL`, `wait`, `spin`, `say`, `speed`). Lines of the "
    "form `NAME ROLE...` define groups and belong between `groups` and `start`.",
    _HEADER + "g1 R1\nrow R1,R2 0 1.2\n",
    _HEADER + "groups\ng1 R1\nstart\nrow R1,R2 0 1.2\n",
)

RESERVED_NAME = _register(
    "P008",
    "reserved-name",
    _E,
    "A keyword used as the name of a robot, a group or a model.",
    "Keywords (`robots`, `groups`, `start`, the shapes and the instructions) are reserved: a "
    "role or group called `row` or `move` would read like an instruction.",
    "robots row R2\n",
    "robots R1 R2\n",
)

# ---------------------------------------------------------------------------- parse: lines

UNKNOWN_WORD = _register(
    "P101",
    "unknown-keyword",
    _E,
    "A word where a keyword was expected, most likely a misspelling.",
    "The hint names the closest keyword (`newV1` → `newVL`, `circel` → `circle`, `robot` → "
    "`robots`). Keywords are case-sensitive.",
    _HEADER + "row R1,R2 0 1.2\nnewV1\n",
    _HEADER + "row R1,R2 0 1.2\nnewVL\n",
)
MISSING_ARGUMENT = _register(
    "P102",
    "missing-argument",
    _E,
    "A statement has too few arguments.",
    "The message names the missing parameter and shows the statement's signature.",
    _HEADER + "row R1,R2 0 1.2\nmove 2\n",
    _HEADER + "row R1,R2 0 1.2\nmove 2 0\n",
)
EXTRA_ARGUMENT = _register(
    "P103",
    "extra-argument",
    _E,
    "A statement has more arguments than its signature allows.",
    "Remove the extra argument; the message shows the signature.",
    _HEADER + "row R1,R2 0 1.2\nmove 2 0 0\n",
    _HEADER + "row R1,R2 0 1.2\nmove 2 0\n",
)
MALFORMED_NUMBER = _register(
    "P104",
    "malformed-number",
    _E,
    "A number that is not a plain decimal.",
    "Numbers are an optional sign and digits with an optional decimal point (`2`, `-1.5`, "
    "`0.25`), at most 9 digits before the point and 16 after it. Exponents (`1e3`), `nan`, "
    "`inf`, a decimal comma (`1,5`) and units (`2m`) are not numbers.",
    _HEADER + "row R1,R2 0 1.2\nmove 1e3 0\n",
    _HEADER + "row R1,R2 0 1.2\nmove 1000 0\n",
)
UNTERMINATED_STRING = _register(
    "P105",
    "unterminated-string",
    _E,
    "A string without its closing double quote.",
    'Text for `say` stands in double quotes on one line: `say "Hello"`.',
    _HEADER + 'row R1,R2 0 1.2\nsay "Hello\n',
    _HEADER + 'row R1,R2 0 1.2\nsay "Hello"\n',
)
BAD_NAME = _register(
    "P106",
    "bad-name",
    _E,
    "A role, group or model name with characters names may not contain.",
    "Names start with a letter or `_` and continue with letters, digits, `_` or `-`. Spaces, "
    "`,`, `;` and `:` separate things, so they can never be part of a name.",
    "robots R1 R$2\n",
    "robots R1 R2\n",
)
SEPARATOR_MIXUP = _register(
    "P107",
    "separator-mixup",
    _E,
    "`,` and `;` mixed up, doubled or dangling in an arrangement, row gaps or spacings.",
    "In an arrangement `;` separates rows (front to back) and `,` separates robots in a row "
    "(left to right). ROW_GAPS is one value or values separated by `,`. SPACINGS has one "
    "entry per row separated by `;`, each one value or values separated by `,`.",
    "robots R1 R2 R3 R4\nsquare R1,R2;R3,R4 1.2;1 1\n",
    "robots R1 R2 R3 R4\nsquare R1,R2;R3,R4 1.2 1;1\n",
)
WRONG_ARGUMENT = _register(
    "P108",
    "wrong-argument",
    _E,
    "An argument of the wrong kind (a name where a number belongs, or the other way round).",
    "The message names the parameter and what it must be.",
    _HEADER + "row R1,R2 0 1.2\nmove far 0\n",
    _HEADER + "row R1,R2 0 1.2\nmove 2 0\n",
)
UNEXPECTED_CHARACTER = _register(
    "P109",
    "unexpected-character",
    _E,
    "A character that has no meaning in the language.",
    "Only names, numbers, double-quoted strings, `,`, `;`, `:` and `#` comments appear in a "
    "scenario.",
    _HEADER + "row R1,R2 0 1.2\nmove 2 0 !\n",
    _HEADER + "row R1,R2 0 1.2\nmove 2 0\n",
)
SYNTAX_ERROR = _register(
    "P199",
    "syntax-error",
    _E,
    "Any other syntax error.",
    "The message says what was found and what the statement's signature is.",
    _HEADER + "row R1,R2 0 1.2\nmove : 0\n",
    _HEADER + "row R1,R2 0 1.2\nmove 2 0\n",
)

# ---------------------------------------------------------------------------- check: structure
# The show's units and timelines (choreolang.timeline). C1xx: structure; later C-codes: rules.

_SPLIT_HEADER = "robots R1 R2\ngroups\ng1 R1\ng2 R2\nstart\nrow R1,R2 0 1.2\n"

FIRST_NOT_FORMATION = _register(
    "C101",
    "first-not-formation",
    _E,
    "The body does not begin with a formation line holding every robot.",
    "The first instruction places every robot: a formation line listing all roles of the "
    "`robots` line.",
    "robots R1 R2\nmove 2 0\n",
    "robots R1 R2\nrow R1,R2 0 1.2\nmove 2 0\n",
)
UNKNOWN_GROUP = _register(
    "C102",
    "unknown-group",
    _E,
    "An instruction names a group that the `groups` block does not define.",
    "Define every group between `groups` and `start`, or fix the name's spelling.",
    _SPLIT_HEADER + "row R1 0 0\nrow R2 0 0\nnewVL\nmove 1 0 g3\n",
    _SPLIT_HEADER + "row R1 0 0\nrow R2 0 0\nnewVL\nmove 1 0 g1\n",
)
GROUP_NOT_ACTIVE = _register(
    "C103",
    "group-not-active",
    _E,
    "An instruction names a group that is not a subformation at that point.",
    "A group's instructions run on its own timeline, which exists only between the split "
    "that forms it (its formation line, then `newVL`) and the merge that ends it.",
    _SPLIT_HEADER + "move 1 0 g1\n",
    _SPLIT_HEADER + "row R1 0 0\nrow R2 0 0\nnewVL\nmove 1 0 g1\n",
)
NO_GROUP_WHILE_SPLIT = _register(
    "C104",
    "no-group-while-split",
    _E,
    "An instruction without a group while the formation is split.",
    "While split, every instruction names the subformation it moves.",
    _SPLIT_HEADER + "row R1 0 0\nrow R2 0 0\nnewVL\nmove 1 0\n",
    _SPLIT_HEADER + "row R1 0 0\nrow R2 0 0\nnewVL\nmove 1 0 g1\nmove 1 0 g2\n",
)
NOT_A_SUBFORMATION = _register(
    "C105",
    "not-a-subformation",
    _E,
    "A formation line whose robots are neither all robots, nor a group, nor a union of the "
    "current subformations.",
    "A formation line reshapes the whole formation (every robot), defines a group's "
    "subformation (exactly its robots) or merges whole subformations.",
    "robots R1 R2 R3\nrow R1,R2,R3 0 1.2\nrow R1,R2 0 1.2\n",
    "robots R1 R2 R3\nrow R1,R2,R3 0 1.2\nrow R2,R1,R3 0 1.2\nmove 1 0\n",
)
STRAY_NEWVL = _register(
    "C106",
    "stray-newvl",
    _E,
    "`newVL` not directly after formation lines.",
    "`newVL` gives the formations described by the formation lines just before it a fresh "
    "leader; nothing but those lines may stand between them.",
    "robots R1 R2\nrow R1,R2 0 1.2\nmove 1 0\nnewVL\n",
    "robots R1 R2\nrow R1,R2 0 1.2\nnewVL\nmove 1 0\n",
)
MERGE_WITHOUT_NEWVL = _register(
    "C107",
    "merge-without-newvl",
    _E,
    "A merge that is not followed by `newVL`.",
    "Merged subformations had leaders of their own; `newVL` places the one leader of the "
    "merged formation.",
    _SPLIT_HEADER + "row R1 0 0\nrow R2 0 0\nnewVL\nmove 1 0 g1\nmove 1 0 g2\n"
    "row R1,R2 0 1.2\nmove 1 0\n",
    _SPLIT_HEADER + "row R1 0 0\nrow R2 0 0\nnewVL\nmove 1 0 g1\nmove 1 0 g2\n"
    "row R1,R2 0 1.2\nnewVL\nmove 1 0\n",
)
BAD_SPLIT = _register(
    "C108",
    "bad-split",
    _E,
    "A split whose subformations do not divide one formation: robots left over, or a robot "
    "in two subformations at once.",
    "The formation lines of a split hold one group each; together they hold exactly the "
    "robots of the formation being split, each robot once.",
    "robots R1 R2 R3\ngroups\ng1 R1\ng2 R2\nstart\nrow R1,R2,R3 0 1.2\nrow R1 0 0\n"
    "row R2 0 0\nnewVL\n",
    "robots R1 R2 R3\ngroups\ng1 R1\ng2 R2 R3\nstart\nrow R1,R2,R3 0 1.2\nrow R1 0 0\n"
    "row R2,R3 0 1.2\nnewVL\n",
)
UNNAMED_MERGE = _register(
    "C109",
    "unnamed-merge",
    _E,
    "A merge of some subformations whose robots no group names.",
    "After a partial merge, the merged subformation's instructions must name it: define a "
    "group with exactly its robots.",
    "robots R1 R2 R3\ngroups\ng1 R1\ng2 R2\ng3 R3\nstart\nrow R1,R2,R3 0 1.2\n"
    "row R1 0 0\nrow R2 0 0\nrow R3 0 0\nnewVL\nrow R1,R2 0 1.2\nnewVL\n",
    "robots R1 R2 R3\ngroups\ng1 R1\ng2 R2\ng3 R3\ng12 R1 R2\nstart\n"
    "row R1,R2,R3 0 1.2\nrow R1 0 0\nrow R2 0 0\nrow R3 0 0\nnewVL\nrow R1,R2 0 1.2\nnewVL\n",
)

# ---------------------------------------------------------------------------- internal

INTERNAL_ERROR = _register(
    "E001",
    "internal-error",
    _E,
    "choreo itself failed on this input.",
    "This is a bug in choreo, not in the scenario. The message names the exception; please "
    "report it with the scenario. `choreo` exits 2.",
    "",
    "",
)
