"""The stages behind `choreo check`, run in order on one source file.

Each stage returns values and diagnostics; nothing here prints or exits. Today: decoding and
parsing (with the block structure); the semantic checker, compiler and verifier plug in here.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

from choreolang import codes
from choreolang.ast import Program
from choreolang.diagnostics import Diagnostic
from choreolang.models import RobotModel
from choreolang.source import SourceFile, Span

if TYPE_CHECKING:
    from choreolang.compiler import CompileResult, LeaderMode
    from choreolang.verify import VerifyResult
    from choreolang.world import World

_BOM = b"\xef\xbb\xbf"


@dataclass(frozen=True)
class CheckResult:
    """What `check` found in one file: the program (None when it did not parse) and findings."""

    source: SourceFile
    program: Program | None
    diagnostics: tuple[Diagnostic, ...]
    verification: VerifyResult | None = None  # the verifier's findings, when it ran
    compiled: CompileResult | None = None  # the compiler's result, when it ran

    @property
    def has_errors(self) -> bool:
        """True when any diagnostic is an error."""
        return any(d.is_error for d in self.diagnostics)


def decode(name: str, data: bytes) -> tuple[SourceFile, Diagnostic | None]:
    """Decode UTF-8 (a leading BOM is dropped); on bad bytes, a P001 naming the byte offset.

    The returned source is always renderable: undecodable bytes become U+FFFD.
    """
    body = data[len(_BOM) :] if data.startswith(_BOM) else data
    skipped = len(data) - len(body)
    try:
        return SourceFile(name, body.decode("utf-8")), None
    except UnicodeDecodeError as error:
        source = SourceFile(name, body.decode("utf-8", errors="replace"))
        offset = len(body[: error.start].decode("utf-8"))
        bad = " ".join(f"0x{b:02x}" for b in body[error.start : error.end])
        noun = "byte" if error.end - error.start == 1 else "bytes"
        diagnostic = codes.NOT_UTF8.at(
            Span(offset, offset + 1),
            f"not valid UTF-8: {noun} {bad} at byte offset {error.start + skipped}",
            label="not UTF-8",
            hint="save the scenario as UTF-8 text",
        )
        return source, diagnostic


def check_source(
    source: SourceFile,
    models: Mapping[str, RobotModel] | None = None,
    *,
    world: World | None = None,
    margin_m: float | None = None,
    leader: LeaderMode = "smooth",
    through: Literal["check", "verify"] = "verify",
) -> CheckResult:
    """Run every stage that applies; later stages run only on what earlier ones accepted.

    `models` is the robot model catalogue (default: the built-in one; a fleet file's). The
    compiler generates the leaders with `leader` (`choreo compile --leader`); the verifier
    checks that plan in `world` (default: the open floor) with `margin_m` between footprints
    (default: `choreolang.verify.DEFAULT_MARGIN_M`). `through="check"`
    stops after the semantic checker (parse, timeline, checker): the fast stages, which the
    language server publishes while the slow compile and verify stages still run.
    """
    from choreolang import checker, timeline
    from choreolang.diagnostics import sort_key
    from choreolang.parser import parse

    parsed = parse(source)
    if parsed.program is None:
        return CheckResult(source, None, parsed.diagnostics)
    show, structure = timeline.build(parsed.program)
    checked = checker.check(source, parsed.program, show, structure, models)
    if through == "check":
        return CheckResult(source, parsed.program, tuple(sorted(checked, key=sort_key)))
    compiled = None
    if not any(d.is_error for d in checked):
        from choreolang.compiler import compile_cached

        compiled = compile_cached(source, parsed.program, show, leader=leader, models=models)
        checked = [*checked, *compiled.diagnostics]
    verification = None
    if compiled is not None and not any(d.is_error for d in checked):
        from choreolang.verify import DEFAULT_MARGIN_M, verify_stage

        margin = DEFAULT_MARGIN_M if margin_m is None else margin_m
        verification = verify_stage(source, parsed.program, compiled, world=world, margin_m=margin)
        checked = [*checked, *(verification.diagnostics if verification else ())]
    diagnostics = tuple(sorted(checked, key=sort_key))
    return CheckResult(source, parsed.program, diagnostics, verification, compiled)


def check_bytes(
    name: str,
    data: bytes,
    models: Mapping[str, RobotModel] | None = None,
    *,
    world: World | None = None,
    margin_m: float | None = None,
    leader: LeaderMode = "smooth",
) -> CheckResult:
    """Decode, then check; undecodable input stops after its P001."""
    source, error = decode(name, data)
    if error is not None:
        return CheckResult(source, None, (error,))
    return check_source(source, models, world=world, margin_m=margin_m, leader=leader)
