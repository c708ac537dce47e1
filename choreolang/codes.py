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
    _HEADER + "row R1,R2 0 1.2\n2 move\n",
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

# ---------------------------------------------------------------------------- check: rules
# The semantic checker (choreolang.checker, rules in choreolang.rules). C20x roles and models,
# C21x groups, C22x formation changes on the timelines, C23x formation lines, C24x movement.

_W = Severity.WARNING
_ROW2 = "robots R1 R2\nrow R1,R2 0 1.2\n"
_GROUPS = "robots R1 R2\ngroups\nleft R1\nright R2\nstart\nrow R1,R2 0 1.6\nmove 2 0\n"
_SPLIT = "row R1 0 0\nrow R2 0 0\nnewVL\nmove 2 20 left\nmove 2 -20 right\n"

DUPLICATE_ROLE = _register(
    "C201",
    "duplicate-role",
    _E,
    "A role listed twice on the `robots` line.",
    "Every robot has one role, and every role names one robot: list each role once.",
    "robots R1 R2 R1\nrow R1,R2 0 1.2\nmove 2 0\n",
    "robots R1 R2 R3\nrow R1,R2,R3 0 1.2\nmove 2 0\n",
)
UNKNOWN_ROLE = _register(
    "C202",
    "unknown-role",
    _E,
    "A role that the `robots` line does not declare, in a formation line or as whom `say` "
    "addresses.",
    "Formation lines place declared robots only, and `say` speaks through a group or a "
    "declared robot. The hint names the closest declared role.",
    "robots R1 R2\nrow R1,R3 0 1.2\nmove 2 0\n",
    "robots R1 R2\nrow R1,R2 0 1.2\nmove 2 0\n",
)
ROLE_TWICE_IN_FORMATION = _register(
    "C203",
    "role-twice-in-formation",
    _E,
    "A formation line that lists a robot twice.",
    "A robot has one slot in a formation: list each robot once.",
    "robots R1 R2\nrow R1,R1 0 1.2\nmove 2 0\n",
    "robots R1 R2\nrow R1,R2 0 1.2\nmove 2 0\n",
)
UNKNOWN_MODEL = _register(
    "C204",
    "unknown-model",
    _E,
    "A robot model that is neither in the catalogue nor in the fleet file.",
    "The catalogue has `husky`, `tradr` and `sim2d` (the default); `--fleet FILE` adds "
    "models or overrides their figures. Model names are case-sensitive.",
    "robots R1:huskey R2:husky\nrow R1,R2 0 1.2\nmove 2 0\n",
    "robots R1:husky R2:husky\nrow R1,R2 0 1.2\nmove 2 0\n",
)
EMPTY_BODY = _register(
    "C205",
    "empty-body",
    _E,
    "The scenario has no instructions: nothing places the robots.",
    "After the header comes the body, starting with a formation line that places every robot.",
    "robots R1 R2\n",
    "robots R1 R2\nrow R1,R2 0 1.2\nmove 2 0\n",
)

UNKNOWN_GROUP_MEMBER = _register(
    "C210",
    "unknown-group-member",
    _E,
    "A group lists a robot that the `robots` line does not declare.",
    "A group's members are roles of the `robots` line. The hint names the closest role.",
    "robots R1 R2\ngroups\nleft R1\nright R3\nstart\nrow R1,R2 0 1.6\nmove 2 0\n" + _SPLIT,
    _GROUPS + _SPLIT,
)
EMPTY_GROUP = _register(
    "C211",
    "empty-group",
    _E,
    "A group without robots.",
    "A group line is its name followed by its robots; a group without robots can never be "
    "a subformation.",
    "robots R1 R2\ngroups\nleft R1\nright R2\nnobody\nstart\nrow R1,R2 0 1.6\nmove 2 0\n" + _SPLIT,
    _GROUPS + _SPLIT,
)
DUPLICATE_GROUP = _register(
    "C212",
    "duplicate-group",
    _E,
    "A group name defined twice.",
    "Group names are unique; the first definition counts. Rename one of them, or merge "
    "their lines.",
    "robots R1 R2\ngroups\nleft R1\nleft R2\nright R2\nstart\nrow R1,R2 0 1.6\nmove 2 0\n" + _SPLIT,
    _GROUPS + _SPLIT,
)
SAME_ROBOTS_AS_GROUP = _register(
    "C213",
    "same-robots-as-group",
    _E,
    "A group with exactly the robots of an earlier group.",
    "A formation line with those robots defines the subformation of the first such group, "
    "so the second name could never be used. Use the first name, or change the members.",
    "robots R1 R2\ngroups\nleft R1\nright R2\nport R1\nstart\nrow R1,R2 0 1.6\nmove 2 0\n" + _SPLIT,
    _GROUPS + _SPLIT,
)
MEMBER_TWICE_IN_GROUP = _register(
    "C214",
    "member-twice-in-group",
    _E,
    "A group that lists a robot twice.",
    "A group is a set of robots: list each member once.",
    "robots R1 R2\ngroups\nleft R1 R1\nright R2\nstart\nrow R1,R2 0 1.6\nmove 2 0\n" + _SPLIT,
    _GROUPS + _SPLIT,
)
UNUSED_GROUP = _register(
    "C215",
    "unused-group",
    _W,
    "A group that no formation line and no instruction uses.",
    "A group is used when a formation line splits it off (or merges it) or an instruction "
    "names it. An unused group is harmless but often a leftover or a misspelt name. Not "
    "reported while the show's structure has errors.",
    "robots R1 R2\ngroups\nleft R1\nright R2\nspare R1 R2\nstart\nrow R1,R2 0 1.6\n"
    "move 2 0\n" + _SPLIT,
    _GROUPS + _SPLIT,
)

CHANGE_WITHOUT_MOVEMENT = _register(
    "C220",
    "change-without-movement",
    _E,
    "A formation change that moves slots, with no movement after it.",
    "Slots move to their new offsets while the formation drives (over the next `move` or "
    "`circle`); robots never step sideways on the spot. A change at the end of a timeline "
    "would have to. Add a movement after it, or remove it.",
    _ROW2 + "move 2 0\nrow R1,R2 0 2.4\n",
    _ROW2 + "move 2 0\nrow R1,R2 0 2.4\nmove 2 0\n",
)
NO_EFFECT_AT_END = _register(
    "C221",
    "no-effect-at-end",
    _W,
    "An instruction after the last movement that changes nothing.",
    "At the end of a timeline, `speed` has no movement left to set, `wait` nothing left to "
    "wait for, and a formation line that moves no slot describes what already is.",
    _ROW2 + "move 2 0\nspeed 0.5\n",
    _ROW2 + "speed 0.5\nmove 2 0\n",
)

SHAPE_MISMATCH = _register(
    "C230",
    "shape-mismatch",
    _E,
    "An arrangement that does not fit its shape.",
    "`row`: one row. `column`: one robot per row. `triangle`: two rows, one robot in front "
    "of two or more. `square`: two rows of two. `grid` takes any arrangement; the hint "
    "names the shape that fits.",
    "robots R1 R2\nrow R1;R2 1.8 0\nmove 2 0\n",
    "robots R1 R2\ncolumn R1;R2 1.8 0\nmove 2 0\n",
)
ROW_GAPS_COUNT = _register(
    "C231",
    "row-gaps-count",
    _E,
    "ROW_GAPS has neither one value nor one value per gap between rows.",
    "ROW_GAPS is one value for every gap, or exactly rows − 1 values, front to back. A "
    "single row has no gap: write `0`.",
    "robots R1 R2 R3\ncolumn R1;R2;R3 1.8,1.8,1.8 0\nmove 2 0\n",
    "robots R1 R2 R3\ncolumn R1;R2;R3 1.8,2.0 0\nmove 2 0\n",
)
SPACINGS_COUNT = _register(
    "C232",
    "spacings-count",
    _E,
    "SPACINGS has neither one entry nor one entry per row, or an entry does not fit its row.",
    "SPACINGS has one entry for every row (or one entry for all rows), front to back, "
    "separated by `;`. An entry is one value for every gap of its row, or exactly one value "
    "per gap between neighbours (robots − 1), left to right.",
    "robots R1 R2 R3\nrow R1,R2,R3 0 1.2,1.2,1.2\nmove 2 0\n",
    "robots R1 R2 R3\nrow R1,R2,R3 0 1.2,1.6\nmove 2 0\n",
)
NEGATIVE_DISTANCE = _register(
    "C233",
    "negative-distance",
    _E,
    "A negative row gap or spacing.",
    "Row gaps and spacings are distances between robots' centres, front to back and left "
    "to right: never negative. To swap robots, swap them in the arrangement.",
    "robots R1 R2\nrow R1,R2 0 -1.2\nmove 2 0\n",
    "robots R1 R2\nrow R2,R1 0 1.2\nmove 2 0\n",
)
FOOTPRINTS_OVERLAP = _register(
    "C234",
    "footprints-overlap",
    _E,
    "Two robots of a formation line whose footprints overlap or touch standing still.",
    "Row gaps and spacings are centre to centre. Each robot's footprint is its model's "
    "length × width rectangle along the heading, centred on its slot; two of them must not "
    "overlap or touch. For example `sim2d` robots (1.2 m long) in rows 1.2 m apart stand "
    "bumper to bumper, as in thesis Listing 6.3.",
    "robots R1 R2\ncolumn R1;R2 1.2 0\nmove 2 0\n",
    "robots R1 R2\ncolumn R1;R2 1.8 0\nmove 2 0\n",
)
GAP_UNDER_STOP_DISTANCE = _register(
    "C235",
    "gap-under-stop-distance",
    _W,
    "The free gap between a robot and the one ahead of it is under the stop distance.",
    "Each robot stops for an obstacle closer than the stop distance (0.55 m) in front of or "
    "behind it, and a teammate is such an obstacle: the rear robot would stop for its own "
    "teammate. The free gap is the row gap minus half of each robot's length.",
    "robots R1 R2\ncolumn R1;R2 1.5 0\nmove 2 0\n",
    "robots R1 R2\ncolumn R1;R2 1.8 0\nmove 2 0\n",
)

FORMATION_TOO_LARGE = _register(
    "C236",
    "formation-too-large",
    _E,
    "A formation line more than 200 m wide or deep.",
    "A show's formation fits a hall: the 1,024 robots of the verifier's benchmark (32 rows "
    "2.2 m apart, 1.8 m between neighbours) stand in 68 × 56 m. A formation's turns are "
    "rounded on a radius larger than its widest member's offset, so compiling and verifying "
    "take time and memory in proportion to its "
    "size (a row 1 km wide takes 20 s to check): the checker rejects one wider or deeper than "
    "200 m before compiling it. Often a number with too many digits.",
    "robots R1 R2\nrow R1,R2 0 999999999\nmove 2 0\n",
    "robots R1 R2\nrow R1,R2 0 1.6\nmove 2 0\n",
)

MOVE_BACKWARDS = _register(
    "C240",
    "move-backwards",
    _E,
    "`move` with a negative distance.",
    "The leader never reverses (thesis ch. 6): X is at least 0. To go back, turn (THETA) "
    "and drive forward.",
    _ROW2 + "move -2 0\n",
    _ROW2 + "move 2 0\n",
)
CIRCLE_ANGLE_NOT_POSITIVE = _register(
    "C241",
    "circle-angle-not-positive",
    _E,
    "`circle` with a central angle THETA that is not positive.",
    "THETA is how far round the arc goes, always positive; the sign of R says which way "
    "(R > 0 left, R < 0 right).",
    _ROW2 + "circle 3 -90 0.2\n",
    _ROW2 + "circle -3 90 0.2\n",
)
CIRCLE_OMEGA_NOT_POSITIVE = _register(
    "C242",
    "circle-omega-not-positive",
    _E,
    "`circle` with an angular speed OMEGA that is not positive.",
    "OMEGA is the desired angular speed in rad/s, always positive; it is halved until the "
    "arc's speed is feasible.",
    _ROW2 + "circle 3 90 0\n",
    _ROW2 + "circle 3 90 0.2\n",
)
CIRCLE_TOO_TIGHT = _register(
    "C243",
    "circle-too-tight",
    _E,
    "`circle` whose |R| is not larger than a member's lateral offset.",
    "On an arc of radius |R| a robot |d| metres beside the leader's path drives a circle of "
    "radius |R| − |d|; when |d| reaches |R| the inner robot would have to reverse (thesis "
    "ch. 6). During a formation change both the old and the new offsets count.",
    "robots R1 R2\nrow R1,R2 0 2.4\ncircle 1 90 0.2\n",
    "robots R1 R2\nrow R1,R2 0 2.4\ncircle 2 90 0.2\n",
)
SPEED_ABOVE_V_MAX = _register(
    "C244",
    "speed-above-v-max",
    _E,
    "`speed` faster than the slowest member of the formation can drive.",
    "The cruise speed applies to the whole (sub)formation, so its slowest robot must be able "
    "to drive it; staying at or below 0.7 × its v_max leaves headroom to catch up.",
    "robots R1:husky R2:tradr\nrow R1,R2 0 1.2\nspeed 0.8\nmove 2 0\n",
    "robots R1:husky R2:tradr\nrow R1,R2 0 1.2\nspeed 0.35\nmove 2 0\n",
)
SPEED_NOT_POSITIVE = _register(
    "C245",
    "speed-not-positive",
    _E,
    "`speed` of zero or less.",
    "The cruise speed is in m/s and positive; to stand still, use `wait`.",
    _ROW2 + "speed 0\nmove 2 0\n",
    _ROW2 + "speed 0.5\nmove 2 0\n",
)
WAIT_NOT_POSITIVE = _register(
    "C246",
    "wait-not-positive",
    _E,
    "`wait` of zero or fewer seconds.",
    "`wait SECONDS` stands still for a positive number of seconds.",
    _ROW2 + "move 2 0\nwait 0\nmove 2 0\n",
    _ROW2 + "move 2 0\nwait 1.5\nmove 2 0\n",
)
ZERO_SPIN = _register(
    "C247",
    "zero-spin",
    _E,
    "`spin 0`, a spin that does not turn.",
    "DEGREES is how far every member turns on the spot: positive turns left, negative "
    "right, zero not at all.",
    "robots R1 R2\nrow R1,R2 0 1.6\nmove 2 0\nspin 0\nmove 2 0\n",
    "robots R1 R2\nrow R1,R2 0 1.6\nmove 2 0\nspin 360\nmove 2 0\n",
)

SHOW_TOO_LONG = _register(
    "C248",
    "show-too-long",
    _E,
    "A show that would last more than an hour, or drive more than 10 km.",
    "A show plays in front of an audience: an hour is the most it lasts, and 10 km (an hour "
    "at 2.8 m/s) the most a formation drives. Compiling and verifying a show take time and "
    "memory in proportion to its length (paths are sampled every few centimetres, robots "
    "every 0.1 s and finer), so the checker rejects a longer show before compiling it. Its "
    "length is a lower bound taken from the timeline: every `move` at the cruise speed, "
    "every `circle` at its OMEGA as halved to fit the cruise speed and π/2 rad/s, every "
    "`spin` at the fastest member's ω_max, every `wait` as written; subformations run in "
    "parallel. The error points at the instruction during which the show passes the limit, "
    "often a number with too many digits.",
    _ROW2 + "move 99999 0\n",
    _ROW2 + "move 20 0\n",
)
SPEED_TOO_SLOW = _register(
    "C249",
    "speed-too-slow",
    _E,
    "`speed` slower than 0.01 m/s.",
    "At under 1 cm/s the formation stands still to the eye, and a robot's drive cannot hold "
    "such a speed; a movement at it would also make the show last for ages. To stand still, "
    "use `wait`.",
    _ROW2 + "speed 0.0000001\nmove 2 0\n",
    _ROW2 + "speed 0.1\nmove 2 0\n",
)

# ---------------------------------------------------------------------------- check: fleet files
# A fleet file (`--fleet FILE`, choreolang.fleet) overrides catalogue figures and adds models.
# Its examples are TOML, not scenarios.

FLEET_SYNTAX = _register(
    "C250",
    "fleet-syntax",
    _E,
    "The fleet file is not valid TOML.",
    "A fleet file is TOML: one `[models.NAME]` table per model, with `key = value` lines.",
    "[models.husky]\nv_max_m_s = \n",
    "[models.husky]\nv_max_m_s = 0.8\n",
)
FLEET_UNKNOWN_KEY = _register(
    "C251",
    "fleet-unknown-key",
    _E,
    "A key the fleet file does not know, or a model name that is not a name.",
    "The file has one table, `models`, holding one table per model name; a model's keys are "
    "`length_m`, `width_m`, `v_max_m_s`, `w_max_rad_s`, `a_max_m_s2` and "
    "`alpha_max_rad_s2`. Model names follow the rules for names.",
    "[models.husky]\nvmax = 0.8\n",
    "[models.husky]\nv_max_m_s = 0.8\n",
)
FLEET_BAD_VALUE = _register(
    "C252",
    "fleet-bad-value",
    _E,
    "A fleet value that is not a positive, finite number, or beyond what a show's robot has.",
    "Every figure of a model is a positive number in the unit its key names (metres, m/s, "
    "rad/s, m/s², rad/s²), and at most: 10 m long or wide, 10 m/s, 4π rad/s (two turns a "
    "second), 20 m/s², 100 rad/s². Beyond that it is not a robot of a show on a floor, and "
    "the verifier's work grows with how fast robots move and turn. It is at least: 0.05 m "
    "long or wide, 0.05 m/s, 0.1 rad/s, 0.05 m/s², 0.1 rad/s² (below that it is a typo: a "
    "plan keeps nine decimals).",
    "[models.husky]\nv_max_m_s = -0.8\n",
    "[models.husky]\nv_max_m_s = 0.8\n",
)
FLEET_MISSING_FIELD = _register(
    "C253",
    "fleet-missing-field",
    _E,
    "A new model in the fleet file without its footprint or top speed.",
    "A model the catalogue does not have needs `length_m`, `width_m` and `v_max_m_s`; the "
    "other figures default to the catalogue's defaults.",
    "[models.jackal]\nlength_m = 0.51\nwidth_m = 0.43\n",
    "[models.jackal]\nlength_m = 0.51\nwidth_m = 0.43\nv_max_m_s = 2.0\n",
)

# ---------------------------------------------------------------------------- lint
# Style rules of `choreo lint` (choreolang.lint, rules in choreolang.rules): warnings only.
# L1xx layout, L2xx numbers, L3xx the show. `choreo fmt` fixes every L1xx and L2xx.

TAB = _register(
    "L101",
    "tab",
    _W,
    "A tab character outside a string.",
    "Tabs look different in every editor; separate words with single spaces.",
    _ROW2 + "move\t2 0\n",
    _ROW2 + "move 2 0\n",
)
TRAILING_WHITESPACE = _register(
    "L102",
    "trailing-whitespace",
    _W,
    "Whitespace at the end of a line.",
    "Invisible and easily changed by editors, it makes diffs noisy.",
    _ROW2 + "move 2 0   \n",
    _ROW2 + "move 2 0\n",
)
COMMENT_SPACE = _register(
    "L103",
    "comment-space",
    _W,
    "A comment without a space after `#`.",
    "Comments read `# text`, as in the thesis. `#` alone and `##` banners are fine.",
    _ROW2 + "move 2 0  #forward\n",
    _ROW2 + "move 2 0  # forward\n",
)
SPACE_IN_LIST = _register(
    "L104",
    "space-in-list",
    _W,
    "Spaces inside an arrangement, a number list or `ROLE:MODEL`.",
    "Spaces next to `,`, `;` and `:` are tolerated, but the canonical form has none, so that "
    "every part of a formation line is one word.",
    "robots R1 R2\nrow R1 , R2 0 1.2\nmove 2 0\n",
    "robots R1 R2\nrow R1,R2 0 1.2\nmove 2 0\n",
)
NUMBER_STYLE = _register(
    "L201",
    "number-style",
    _W,
    "A number written `1.` or `.5`.",
    "Both parse, but `1.0` and `0.5` are easier to read (and harder to misread).",
    _ROW2 + "move 2. 0\nwait .5\nmove 2 0\n",
    _ROW2 + "move 2.0 0\nwait 0.5\nmove 2 0\n",
)
REDUNDANT_SIGN = _register(
    "L202",
    "redundant-sign",
    _W,
    "A number with a `+` sign, or a `-` before zero.",
    "Numbers without a sign are positive, and zero has none.",
    _ROW2 + "move +2 -0\n",
    _ROW2 + "move 2 0\n",
)
ZERO_LENGTH_MOVE = _register(
    "L301",
    "zero-length-move",
    _W,
    "`move 0 THETA`: a move that drives nowhere.",
    "`move 0 0` does nothing. `move 0 THETA` asks to turn without driving, and the "
    "formation cannot turn on the spot: give the turn a distance, or use `spin` to turn the "
    "robots where they stand.",
    _ROW2 + "move 2 0\nmove 0 0\nmove 2 0\n",
    _ROW2 + "move 2 0\nmove 2 0\n",
)
REPLACED_FORMATION = _register(
    "L302",
    "replaced-formation",
    _W,
    "A formation line that another one replaces before any movement.",
    "Slots move to a formation line's offsets over the next movement; when another "
    "formation line for the same robots comes first, the robots never take this one.",
    _ROW2 + "move 2 0\nrow R1,R2 0 2.4\nrow R1,R2 0 1.6\nmove 2 0\n",
    _ROW2 + "move 2 0\nrow R1,R2 0 1.6\nmove 2 0\n",
)
LARGE_TURN = _register(
    "L303",
    "large-turn",
    _W,
    "A `move` whose THETA is more than 180° either way: the leader turns the short way round.",
    "THETA is taken the shorter way round, in (−180°, 180°] (docs/language.md §7.3): `move X "
    "270` turns a quarter to the right, like `move X -90`, and `move X 720` does not turn at "
    "all. Whoever wrote 270 most likely meant three quarters to the left, which a `move` "
    "cannot do; write the turn the robots will make, or use `circle` for a loop.",
    _ROW2 + "move 2 0\nmove 2 270\n",
    _ROW2 + "move 2 0\nmove 2 -90\n",
)
EMPTY_SAY = _register(
    "L304",
    "empty-say",
    _W,
    "`say` with an empty text.",
    "There is nothing to speak; write the sentence or remove the line.",
    _ROW2 + 'say ""\nmove 2 0\n',
    _ROW2 + 'say "Hello"\nmove 2 0\n',
)
REPLACED_SPEED = _register(
    "L305",
    "replaced-speed",
    _W,
    "A `speed` that another `speed` replaces before any movement.",
    "The cruise speed takes effect at the next movement; the earlier `speed` never does.",
    _ROW2 + "speed 0.3\nspeed 0.5\nmove 2 0\n",
    _ROW2 + "speed 0.5\nmove 2 0\n",
)
UNUSED_DISTANCE = _register(
    "L306",
    "unused-distance",
    _W,
    "A non-zero row gap or spacing that separates nothing.",
    "A single row has no gap between rows, and a row of one robot no gap between "
    "neighbours; their value is ignored, and `0` says so.",
    "robots R1 R2\ncolumn R1;R2 1.8 1.2\nmove 2 0\n",
    "robots R1 R2\ncolumn R1;R2 1.8 0\nmove 2 0\n",
)

# ---------------------------------------------------------------------------- verify
# The verifier (choreolang.verify) on the compiled plan: V1xx robots against robots, V2xx the
# arena (a world file, `--world`), V3xx feasibility against the robots' limits.

_I = Severity.INFO
_PAIR = "robots R1 R2\n"

ROBOTS_COLLIDE = _register(
    "V101",
    "robots-collide",
    _E,
    "Two robots' footprints come closer than the margin.",
    "The verifier poses every robot's footprint (its model's rectangle) at its slot over the "
    "whole show, continuously in time, and requires at least `--margin` (default 0.10 m) of "
    "free space between any two: the room tracking errors need. The message names both "
    "robots, when, and how close they come; the primary span is what to change (the formation "
    "line whose spacing is too small, the formation change or `spin`, or for subformations "
    "the instruction of one group, with the other group's as a secondary span).",
    _PAIR + "row R1,R2 0 1.2\nmove 2 0\nspin 90\n",
    _PAIR + "row R1,R2 0 1.6\nmove 2 0\nspin 90\n",
)
LEAVES_ROOM = _register(
    "V201",
    "leaves-room",
    _E,
    "A robot's footprint leaves the room, or comes closer to a wall than the margin.",
    "With a world file (`--world W`, or `--world thesis-room`) the room's outline is known, "
    "and where the formation starts in it. Every footprint must stay inside, at least the "
    "margin away from the walls. Shorten or turn the paths, or move the start in the world "
    "file. (The examples assume `--world thesis-room`.)",
    _PAIR + "row R1,R2 0 1.2\nmove 12 0\n",
    _PAIR + "row R1,R2 0 1.2\nmove 5 0\n",
)
HITS_OBSTACLE = _register(
    "V202",
    "hits-obstacle",
    _E,
    "A robot's footprint touches a world obstacle, or comes closer to it than the margin.",
    "Obstacles of the world file (polygons and polylines, with names) are checked while they "
    "are present (world events make them appear and disappear). The message names the robot "
    "and the obstacle. Change the path around it, or move the obstacle. (The examples assume "
    "a world with a box 0.6 m wide, 4.0 to 4.4 m ahead of the formation's start, on its "
    "path.)",
    _PAIR + "row R1,R2 0 1.2\nmove 6 0\n",
    _PAIR + "row R1,R2 0 1.2\nmove 2 0\n",
)
STOPS_FOR_OBSTACLE = _register(
    "V203",
    "stops-for-obstacle",
    _E,
    "A wall or an obstacle comes into a moving robot's stop lane: the robot would stop there "
    "and hold the formation for good.",
    "The robots stop for anything in their stop lanes (docs/runtime.md): as wide as the robot "
    "plus 0.15 m on each side, reaching 0.55 m beyond the bumper at standstill and farther "
    "with speed, bent along the path ahead. A stopped robot holds the whole formation until "
    "its way is clear, and a wall or an obstacle that stays never clears, so a plan whose "
    "footprints keep the margin can still freeze: a move that ends just in front of a wall, "
    "a straight 0.12 m beside one. With a world file the verifier runs the robots' own stop "
    "rule along every slot, with the runtime's default safety settings and slack for "
    "following: the robot up to 0.12 m/s faster than its slot (it catches up) and 0.02 m off "
    "it. It reports the first moment of each stop, and what to change: how much farther the "
    "path must keep from the wall or obstacle. Not reported: stops for an obstacle a world "
    "event removes later (the formation waits for it), shapes lower than the LIDAR's 0.10 m "
    "height band, and stops that run into a V201 or V202 of the same robot and shape (a note "
    "on that one says when the robot would already stop). "
    "(The examples assume a world with a box 0.6 m wide, 4.0 to 4.4 m ahead of the "
    "formation's start, on its path.)",
    _PAIR + "row R1,R2 0 1.2\nmove 3.2 0\n",
    _PAIR + "row R1,R2 0 1.2\nmove 2 0\n",
)
WORLD_UNKNOWN_ROBOT = _register(
    "V204",
    "world-unknown-robot",
    _E,
    "The world file names a robot that the show does not have.",
    "A world's `lidar_dropout` event names the robot whose LIDAR goes silent, and "
    "`network.clock_offsets_s` the robots whose clocks are off; a robot the scenario's "
    "`robots` line does not have is a world written for another show (`choreo simulate` "
    "refuses it). Name a robot of this show, or add the robot. (The examples assume a world "
    "with a `lidar_dropout` event for R3.)",
    _PAIR + "row R1,R2 0 1.2\nmove 2 0\n",
    "robots R1 R2 R3\nrow R1,R2,R3 0 1.2\nmove 2 0\n",
)
EXCEEDS_LIMITS = _register(
    "V301",
    "exceeds-limits",
    _I,
    "A robot's slot asks for more speed, turn rate or acceleration than the robot has.",
    "The verifier samples every slot's speed and turn rate, and their rates of change, and "
    "compares the peaks with the robot's model (v_max, w_max, a_max, alpha_max). The smooth "
    "leader stays within them by construction; the thesis's leader (`--leader thesis`) turns "
    "corners at a step in turn rate and is reported here. The robot will lag behind its slot "
    "where this happens. (The example is reported with `--leader thesis`; the same scenario "
    "with the smooth leader, the default, is the fix.)",
    "robots R1:tradr R2:tradr\nrow R1,R2 0 1.2\nmove 2 0\nmove 2 -90\n",
    "robots R1:tradr R2:tradr\nrow R1,R2 0 1.2\nmove 2 0\nmove 2 -90\n",
)

# ---------------------------------------------------------------------------- compile
# The compiler (choreolang.compiler): what only the compiled paths can tell.

_SPLIT2 = "robots R1 R2\ngroups\nleft R1\nright R2\nstart\nrow R1,R2 0 1.6\nmove 2 0\n"

TURN_LEAVES_PATH = _register(
    "C401",
    "turn-leaves-path",
    _W,
    "A rounded turn takes the leader more than 0.3 m away from the path as written.",
    "The leader never turns on the spot: corners are rounded on a radius larger than the "
    "formation's widest lateral offset, and a turn from standstill becomes an S to the "
    "written leg (docs/language.md §7.3). The deviation is how far the driven path gets from "
    "the nearest point of the written one. A wide formation, a sharp turn, a turn from "
    "standstill or short legs make it large; the audience sees a different line.",
    "robots R1 R2\nrow R1,R2 0 3\nmove 3 0\nmove 3 90\nmove 3 0\n",
    "robots R1 R2\nrow R1,R2 0 3\nmove 3 0\nmove 3 30\nmove 3 0\n",
)
NO_FEASIBLE_PATH = _register(
    "C402",
    "no-feasible-path",
    _E,
    "No path within the robots' limits exists for this movement.",
    "The compiler found no continuous-curvature path for the leader here on which every "
    "robot keeps driving forward within its limits (or, with `--leader thesis`, the thesis's "
    "controller never reaches the waypoint). It reports this rather than drive a distorted "
    "path.",
    "",
    "",
)
HEADINGS_DIFFER = _register(
    "C403",
    "headings-differ",
    _E,
    "Formations brought together under one new leader head more than 5° apart.",
    "A merge's `newVL` places one leader with the formations' common heading; formations "
    "that stopped heading different ways cannot share it. (Robots of one formation that "
    "stopped in a curve turn on the spot to the new heading before it moves; that is in the "
    "plan.)",
    _SPLIT2 + "row R1 0 0\nrow R2 0 0\nnewVL\nmove 2 20 left\nmove 2 -20 right\n"
    "row R1,R2 0 1.6\nnewVL\nmove 2 0\n",
    _SPLIT2 + "row R1 0 0\nrow R2 0 0\nnewVL\nmove 2 20 left\nmove 2 -20 right\n"
    "move 2 -20 left\nmove 2 20 right\nrow R1,R2 0 3.2\nnewVL\nmove 2 0\n",
)
CHANGE_INFEASIBLE = _register(
    "C404",
    "change-infeasible",
    _E,
    "A formation change that the movement after it cannot realise.",
    "Slots move to their new places while the formation drives the next movement. Over too "
    "short a movement a slot would have to drive backwards; with no movement at all "
    "(robots left away from their new places by `newVL`) it would move sideways on the spot.",
    "robots R1 R2 R3\nrow R1,R2,R3 0 2\nmove 2 0\ncolumn R1;R2;R3 2 0\nmove 1 0\n",
    "robots R1 R2 R3\nrow R1,R2,R3 0 2\nmove 2 0\ncolumn R1;R2;R3 2 0\nmove 9 0\n",
)
NOT_COMPILABLE = _register(
    "C499",
    "not-compilable",
    _E,
    "The compiler was given a program with mistakes that `choreo check` reports.",
    "The compiler runs only on programs that passed the checks; called on another, it says "
    "so instead of failing.",
    "",
    "",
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
