"""The compiler: a checked program and its show → a sealed plan of leader trajectories.

    result = compile_program(source, program, show, leader="smooth")
    result.plan          # the sealed plan (a dict; canonical_bytes(result.plan) is the file)
    result.diagnostics   # C4xx findings: deviations (warnings), infeasibility (errors)
    result.timeline      # per formation, each instruction's start and end

Two leader generators (design §3): `smooth` (default) — continuous-curvature paths through the
nominal waypoints and a speed profile within every member's limits (`paths`, `profile`) — and
`thesis`, the thesis's own 10 Hz controllers (`thesis_leader`), the baseline for comparisons.
The smooth plan is then sampled as a robot would see it (`Plan.slot_states` at 100 Hz); where a
slot still exceeds a limit the leader slows down locally and the show is compiled again.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

from choreolang.ast import Program
from choreolang.compiler.timetable import TimelineRow
from choreolang.diagnostics import Diagnostic
from choreolang.models import RobotModel
from choreolang.source import SourceFile
from choreolang.timeline import Show

if TYPE_CHECKING:
    from choreo_runtime import Plan

LeaderMode = Literal["smooth", "thesis"]
LEADERS: tuple[LeaderMode, ...] = ("smooth", "thesis")

VERIFY_RATE_HZ = 100.0
"""The smooth plan is checked at this rate (what the acceptance tests sample)."""
VERIFY_ROUNDS = 6
_REPRESENTATIVES = 64


@dataclass(frozen=True)
class CompileResult:
    """A compiled show: the sealed plan (None when it could not be compiled), the compiler's
    diagnostics, and the timeline (per formation, each instruction's start and end).

    `loaded` is the runtime's `load_plan(plan)`, made once when the plan was sealed, for the
    stages that sample the plan (the compiler's own check, the verifier)."""

    plan: dict[str, Any] | None
    diagnostics: tuple[Diagnostic, ...]
    timeline: tuple[TimelineRow, ...]
    loaded: Plan | None = field(default=None, compare=False, repr=False)

    @property
    def has_errors(self) -> bool:
        """True when any diagnostic is an error (then there is no plan)."""
        return any(d.is_error for d in self.diagnostics)


def compile_program(
    source: SourceFile,
    program: Program,
    show: Show,
    *,
    leader: LeaderMode = "smooth",
    models: Mapping[str, RobotModel] | None = None,
) -> CompileResult:
    """Compile a program that passed the checks into a sealed plan (docs/plan-format.md).

    Never raises for a bad program: what cannot be compiled comes back as diagnostics (C4xx)
    on the instruction to blame, with `plan` None.
    """
    from choreo_runtime import seal_and_load

    from choreolang.compiler.assemble import Assembler, CompileFailure
    from choreolang.models import CATALOGUE

    catalogue = dict(models or CATALOGUE)
    slowdowns: dict[str, list[tuple[float, float, float]]] = {}
    worst: tuple[str, float, float, float] | None = None
    for _ in range(VERIFY_ROUNDS if leader == "smooth" else 1):
        try:
            assembler = Assembler(source, program, show, catalogue, leader, slowdowns)
            content = assembler.run()
        except CompileFailure as failure:
            return CompileResult(None, (failure.diagnostic,), ())
        plan, loaded = seal_and_load(content)
        timeline = tuple(assembler.timeline)
        diagnostics = tuple(assembler.warnings)
        if leader != "smooth":
            return CompileResult(plan, diagnostics, timeline, loaded)
        regions = _regions(_violations(plan, loaded))
        if not regions:
            return CompileResult(plan, diagnostics, timeline, loaded)
        for leader_id, lam0, lam1, ratio in regions:
            # a step in turn rate grows with the speed, an acceleration with its square:
            # slowing down by the ratio itself settles both
            factor = min(0.95, max(0.2, 0.97 / ratio))
            slowdowns.setdefault(leader_id, []).append((lam0 - 0.3, lam1 + 0.3, factor))
        worst = max(regions, key=lambda r: r[3])
    return CompileResult(None, (_unreachable_limits(assembler, worst),), ())


def _unreachable_limits(
    assembler: Any, worst: tuple[str, float, float, float] | None
) -> Diagnostic:
    """C402 on the movement where slowing down did not bring a slot within its limits."""
    from choreolang import codes
    from choreolang.source import Span

    step = assembler.movement_at(worst[0], worst[1]) if worst is not None else None
    return codes.NO_FEASIBLE_PATH.at(
        step.span if step is not None else Span(0, 0),
        "no speed keeps every robot within its limits here (a robot's turn rate would jump)",
        label="too demanding",
        hint="a formation change over a turn asks most of the robots: change the formation "
        "over a straight movement, or turn more gently",
    )


def _violations(plan: dict[str, Any], loaded: Plan) -> list[tuple[str, float, float]]:
    """(leader, arc length, how many times the limit) where a sampled slot of `plan` (`loaded`
    its Plan) exceeds its robot's limits (1 % slack on accelerations; the acceptance tests
    allow 2 %)."""
    import numpy as np

    dt = 1.0 / VERIFY_RATE_HZ
    ts = np.arange(0.0, loaded.duration + dt, dt)
    found: dict[tuple[str, float], float] = {}
    samples_of = {ld["id"]: np.array(ld["samples"]) for ld in plan["leaders"]}
    for role in _representatives(plan):
        spec = loaded.robots[role]
        states = loaded.slot_states(role, ts)
        v, w = states[:, 3], states[:, 4]
        ratio = np.maximum(v / spec.v_max_m_s, np.abs(w) / spec.w_max_rad_s) * (1 - 1e-6)
        # as a tracker sees it, too: poses differenced (catches steps shorter than a period)
        step = np.diff(states[:, :2], axis=0)
        speed = np.hypot(step[:, 0], step[:, 1]) / dt
        turn = np.diff(states[:, 2]) / dt
        accel = np.zeros_like(v)
        accel[1:] = np.abs(np.diff(v)) / dt / (spec.a_max_m_s2 * 1.01)
        accel[1:] = np.maximum(accel[1:], np.abs(np.diff(w)) / dt / (spec.alpha_max_rad_s2 * 1.01))
        accel[2:] = np.maximum(accel[2:], np.abs(np.diff(speed)) / dt / (spec.a_max_m_s2 * 1.01))
        accel[2:] = np.maximum(
            accel[2:], np.abs(np.diff(turn)) / dt / (spec.alpha_max_rad_s2 * 1.01)
        )
        ratio = np.maximum(ratio, accel)
        ratio[v < -1e-6] = 2.0
        for k in np.nonzero(ratio > 1.0)[0][:200].tolist():
            t = float(ts[k])
            leader_id, _, _ = loaded.assignment_at(role, t)
            samples = samples_of[leader_id]
            arc = round(float(np.interp(t, samples[:, 0], samples[:, 6])), 2)
            key = (leader_id, arc)
            found[key] = max(found.get(key, 0.0), float(ratio[k]))
    return sorted((leader, arc, r) for (leader, arc), r in found.items())


def _regions(found: list[tuple[str, float, float]]) -> list[tuple[str, float, float, float]]:
    """Violations merged into regions per leader: (leader, from, to, worst ratio)."""
    regions: list[list[Any]] = []
    for leader_id, arc, ratio in sorted(found):
        if regions and regions[-1][0] == leader_id and arc - regions[-1][2] <= 0.6:
            regions[-1][2] = arc
            regions[-1][3] = max(regions[-1][3], ratio)
        else:
            regions.append([leader_id, arc, arc, ratio])
    return [(str(r[0]), float(r[1]), float(r[2]), float(r[3])) for r in regions]


def _representatives(plan: dict[str, Any]) -> list[str]:
    """The roles to verify: all of them for small shows, a spread of them for big ones."""
    roles = sorted(plan["robots"])
    if len(roles) <= _REPRESENTATIVES:
        return roles
    # the extreme offsets of each segment's leader bound the others (see profile)
    chosen: set[str] = set()
    by_offset: dict[tuple[str, float], list[tuple[float, str]]] = {}
    for role, segments in plan["assignments"].items():
        for seg in segments:
            key = (seg["leader"], round(seg["offset_from"][0], 6))
            by_offset.setdefault(key, []).append((seg["offset_from"][1], role))
    for items in by_offset.values():
        items.sort()
        chosen.update({items[0][1], items[-1][1]})
    return sorted(chosen)


_CACHE: OrderedDict[tuple[Any, ...], CompileResult] = OrderedDict()
_CACHE_SIZE = 8


def compile_cached(
    source: SourceFile,
    program: Program,
    show: Show,
    *,
    leader: LeaderMode = "smooth",
    models: Mapping[str, RobotModel] | None = None,
) -> CompileResult:
    """`compile_program`, remembered for the last few sources, so that `choreo check` and
    `choreo compile` (and the stages after the compiler) compile a file once."""
    key = (source.name, source.text, leader, tuple(sorted((models or {}).items())))
    if key in _CACHE:
        _CACHE.move_to_end(key)
        return _CACHE[key]
    result = compile_program(source, program, show, leader=leader, models=models)
    _CACHE[key] = result
    while len(_CACHE) > _CACHE_SIZE:
        _CACHE.popitem(last=False)
    return result


def compile_text(
    name: str,
    text: str,
    *,
    leader: LeaderMode = "smooth",
    models: Mapping[str, RobotModel] | None = None,
) -> CompileResult:
    """Parse `text`, build its show and compile it (for tools and tests; the checker's
    diagnostics are not included: run `choreo check` for those)."""
    from choreolang import timeline
    from choreolang.parser import parse

    source = SourceFile(name, text)
    parsed = parse(source)
    if parsed.program is None:
        return CompileResult(None, tuple(parsed.diagnostics), ())
    show, _ = timeline.build(parsed.program)
    return compile_cached(source, parsed.program, show, leader=leader, models=models)


__all__ = [
    "LEADERS",
    "CompileResult",
    "LeaderMode",
    "TimelineRow",
    "compile_cached",
    "compile_program",
    "compile_text",
]
