"""From a show's units to plan content: leaders, assignments, spins, events and the timeline.

Units (choreolang.timeline) run in parallel; a unit starts when all its parents are done. Each
unit has one leader per *epoch* (a new one at every `newVL`), and its steps are walked in order:
movements collect into *runs* — from standstill to standstill — that `wait`, `spin`, a
re-placing `newVL` or the unit's end close. A run's leader path comes from the chosen generator
(smooth: `paths` + `profile`; thesis: `thesis_leader`); `say`, `speed` and formation changes
between its movements happen at the times the leader passes from one movement to the next.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from choreo_runtime import turn_duration_s
from choreo_runtime.plan import OWN_TRACK_VERSION, PLAN_VERSION
from choreo_runtime.plan_eval import SCALAR, LeaderTable, SegmentTable

from choreolang import codes
from choreolang.ast import (
    Circle,
    Formation,
    Instruction,
    Move,
    NewVL,
    Program,
    Say,
    Speed,
    Spin,
    Wait,
)
from choreolang.compiler import corners
from choreolang.compiler import paths as geo
from choreolang.compiler.paths import Array
from choreolang.compiler.placement import (
    HEADING_TOLERANCE_RAD,
    Standing,
    alignment_turn,
    common_heading,
    offsets_in_frame,
    place_leader,
)
from choreolang.compiler.profile import (
    Limits,
    Member,
    OffsetSpan,
    SpeedCap,
    sample_profile,
    speed_profile,
)
from choreolang.compiler.thesis_leader import drive_run
from choreolang.compiler.timetable import TimelineRow
from choreolang.diagnostics import Diagnostic, Label
from choreolang.formation import slot_offsets
from choreolang.models import (
    DEFAULT_MODEL,
    LEADER_W_MAX_RAD_S,
    RobotModel,
    cruise_speed_m_s,
    halved_omega,
)
from choreolang.source import SourceFile, Span
from choreolang.timeline import Show, Unit, nominal_length_m

CORNER_MARGIN_M = 0.2
"""A corner's radius exceeds the formation's widest |d| by this: the inner robot keeps driving
forward on a circle of at least this radius."""
MIN_CORNER_RADIUS_M = 0.5
"""No corner is rounded tighter than this by default (a column or a single robot)."""
HARD_MARGIN_M = 0.1
"""Where legs are short, corners shrink down to the widest |d| plus this, and no further; the
footprints are kept this far apart (the verifier's default margin)."""
MORPH_MIN_TRAVEL_M = 1e-3
MORPH_MIN_M = 1.0
MORPH_ROOM = 2.5
"""A formation change is placed on an even stretch of path when one of at least MORPH_MIN_M
and MORPH_ROOM times its largest change of distance behind exists (a slot drives backwards
when the stretch is shorter than 15/8 of that change)."""
ROW_CLEARANCE_M = 0.1
"""Robots whose tracks are further apart than their half-widths plus this drive side by side
through a corner: only robots closer than that are kept clear one behind the other."""
DEVIATION_WARNING_M = 0.3
PLANNING_MARGIN_V = 0.995
PLANNING_MARGIN_A = 0.98
SAMPLE_DT_S = 0.05
"""The smooth leader's samples are at most this far apart (20 Hz)."""
_SAME_OFFSET_M = 1e-6
_TWO_PI = 2.0 * math.pi


class CompileFailure(Exception):
    """The show cannot be compiled; `diagnostic` says why, on the instruction to blame."""

    def __init__(self, diagnostic: Diagnostic) -> None:
        super().__init__(diagnostic.message)
        self.diagnostic = diagnostic


def natural_key(name: str) -> tuple[tuple[int, int, str], ...]:
    """R2 before R10, as the plan lists roles."""
    return tuple(
        (0, int(p), "") if p.isdigit() else (1, 0, p) for p in re.split(r"(\d+)", name) if p
    )


@dataclass
class _Epoch:
    """One leader of a unit: from its placement to the next `newVL` or the unit's end."""

    leader_id: str
    nominal: geo.Pose  # the nominal waypoint where the leader stands (chain origin)
    delta_m: float  # how far past `nominal` it stands, along nominal's heading
    pose: geo.Pose  # where it stands now
    path: geo.Path  # smooth leader: its path so far
    samples: list[list[float]]
    s_m: float = 0.0  # thesis leader: arc length driven so far
    offsets: dict[str, tuple[float, float]] = field(default_factory=dict)
    pending: dict[str, tuple[float, float]] | None = None  # offsets the next movement reaches
    pending_step: Instruction | None = None  # the instruction that asked for them
    seg_start: dict[str, float] = field(default_factory=dict)
    # how far each robot may swing out to its left and right (another formation beside it)
    beside: dict[str, tuple[float, float]] = field(default_factory=dict)


@dataclass
class _Final:
    """How a unit ended: its leader's pose and nominal waypoint, and its cruise speed."""

    pose: geo.Pose
    nominal: geo.Pose
    delta_m: float
    cruise_m_s: float


@dataclass
class _Run:
    """Movements from standstill to standstill, with the steps between them."""

    movements: list[Move | Circle] = field(default_factory=list)
    cruise: list[float] = field(default_factory=list)
    morph: list[tuple[dict[str, tuple[float, float]], Instruction] | None] = field(
        default_factory=list
    )
    attached: list[tuple[int, Instruction]] = field(default_factory=list)  # (boundary, step)


def _same(a: tuple[float, float], b: tuple[float, float]) -> bool:
    return math.hypot(a[0] - b[0], a[1] - b[1]) <= _SAME_OFFSET_M


def _first_turn(unit: Unit) -> float:
    """The sign of a unit's first turn (+1 left, −1 right), 0 when it never turns."""
    for step in unit.steps:
        if isinstance(step, Move) and geo.normalised_turn(step.angle_deg.value) != 0.0:
            return math.copysign(1.0, geo.normalised_turn(step.angle_deg.value))
        if isinstance(step, Circle):
            return math.copysign(1.0, step.radius_m.value)
    return 0.0


class Assembler:
    """Compiles one program; `run()` returns plan content (not yet sealed) or raises."""

    def __init__(
        self,
        source: SourceFile,
        program: Program,
        show: Show,
        models: Mapping[str, RobotModel],
        leader: str,
        slowdowns: Mapping[str, Sequence[tuple[float, float, float]]],
    ) -> None:
        self.source = source
        self.program = program
        self.show = show
        self.leader_mode = leader
        # The smooth leader's slots keep their row gaps along their own tracks (plan version
        # 2); the thesis leader reproduces the thesis, whose slots sit at σ = λ − Δs on the
        # leader's path (version 1, the Frenet frame of §5.3).
        self.plan_version = PLAN_VERSION if leader == "smooth" else 1
        self.slowdowns = slowdowns
        self.roles = sorted(program.roles, key=natural_key)
        self.models: dict[str, RobotModel] = {}
        for decl in program.robots.robots:
            name = decl.model.text if decl.model is not None else DEFAULT_MODEL
            model = models.get(name)
            if model is None:
                raise self._fail(decl.span, f"unknown robot model `{name}`")
            self.models.setdefault(decl.role.text, model)
        self.limits = {
            r: Limits(m.v_max_m_s, m.w_max_rad_s, m.a_max_m_s2, m.alpha_max_rad_s2)
            for r, m in self.models.items()
        }
        # the profile plans a little inside the limits: between its nodes a morphing slot's
        # kinematics are not exactly linear, and the plan must hold them everywhere
        self.profile_limits = {
            r: Limits(
                lim.v_m_s * PLANNING_MARGIN_V,
                lim.w_rad_s * PLANNING_MARGIN_V,
                lim.a_m_s2 * PLANNING_MARGIN_A,
                lim.alpha_rad_s2 * PLANNING_MARGIN_A,
            )
            for r, lim in self.limits.items()
        }
        self.leaders: list[dict[str, Any]] = []
        self.assignments: dict[str, list[dict[str, Any]]] = {r: [] for r in self.roles}
        self.spins: dict[str, list[dict[str, Any]]] = {}
        self.events: list[dict[str, Any]] = []
        self.timeline: list[TimelineRow] = []
        self.warnings: list[Diagnostic] = []
        self.psi: dict[str, float] = dict.fromkeys(self.roles, 0.0)
        self.psi_rest: dict[str, float] = dict.fromkeys(self.roles, 0.0)
        self.finals: dict[int, _Final] = {}
        self.unit_end: dict[int, float] = {}
        self.end_s = 0.0
        self.starts: dict[str, list[float]] = {}
        # (leader, λ from, λ to, instruction): which movement drove which part of a path
        self.movement_spans: list[tuple[str, float, float, Instruction]] = []

    # -- helpers -------------------------------------------------------------------------

    def _fail(self, span: Span, message: str, hint: str | None = None) -> CompileFailure:
        return CompileFailure(
            codes.NOT_COMPILABLE.at(
                span,
                f"cannot compile: {message}",
                label="here",
                hint=hint or "run `choreo check` and fix the errors it reports",
            )
        )

    def _text(self, span: Span) -> str:
        return self.source.text[span.start : span.end].strip()

    def _line(self, span: Span) -> int:
        return self.source.position(span.start).line

    def _event(
        self,
        kind: str,
        step: Instruction,
        roles: Sequence[str],
        t: float,
        t_end: float,
        unit: Unit,
        text: str | None = None,
    ) -> None:
        event: dict[str, Any] = {
            "kind": kind,
            "line": self._line(step.span),
            "roles": sorted(roles, key=natural_key),
            "t": t,
            "source": self._text(step.span),
            "group": unit.group,
        }
        if t_end > t:
            event["t_end"] = t_end
        if text is not None:
            event["text"] = text
        self.events.append(event)
        self.timeline.append(
            TimelineRow(
                unit.id, self._unit_label(unit), event["line"], event["source"], t, max(t, t_end)
            )
        )
        self.end_s = max(self.end_s, t_end)

    def _unit_label(self, unit: Unit) -> str:
        if unit.group is not None:
            return unit.group
        if unit.roles == frozenset(self.roles):
            return "all robots"
        return "+".join(sorted(unit.roles, key=natural_key))

    def _offsets(self, formation: Formation) -> dict[str, tuple[float, float]]:
        offsets = slot_offsets(formation)
        if offsets is None:
            raise self._fail(formation.span, "ROW_GAPS or SPACINGS do not fit the arrangement")
        if len(offsets) != len(formation.roles) or not set(offsets) <= set(self.models):
            raise self._fail(formation.span, "a robot is unknown or listed twice")
        return {r: (o.behind_m, o.left_m) for r, o in offsets.items()}

    def _anchor(self, leader_id: str) -> float:
        """The leader's own-track anchor (0 where it has none)."""
        return float(next(ld for ld in self.leaders if ld["id"] == leader_id).get("anchor", 0.0))

    def _new_leader(self, pose: geo.Pose, t: float) -> tuple[str, list[list[float]]]:
        leader_id = f"L{len(self.leaders)}"
        samples = [[t, pose[0], pose[1], pose[2], 0.0, 0.0, 0.0, 0.0]]
        self.leaders.append({"id": leader_id, "samples": samples})
        return leader_id, samples

    # -- the show ------------------------------------------------------------------------

    def run(self) -> dict[str, Any]:
        """Plan content: robots, leaders, assignments, spins, events and duration."""
        if not self.show.units:
            raise self._fail(self.program.robots.span, "the scenario has no formation line")
        for unit in self.show.units:
            self._unit(unit)
        robots = {
            role: {**self.models[role].plan_entry(), "start": self.starts[role]}
            for role in self.roles
        }
        return self._content(robots, self.end_s)

    def _content(self, robots: dict[str, Any], duration: float) -> dict[str, Any]:
        events = sorted(self.events, key=lambda e: (e["t"], e["line"], e["kind"], e["roles"]))
        content: dict[str, Any] = {
            "duration": duration,
            "robots": robots,
            "leaders": [
                {"id": ld["id"], "samples": [list(s) for s in ld["samples"]]}
                | ({"anchor": ld["anchor"]} if "anchor" in ld else {})
                for ld in self.leaders
            ],
            "assignments": {r: list(segs) for r, segs in self.assignments.items()},
            "events": events,
            "meta": {"leader": self.leader_mode},
            "version": self.plan_version,
        }
        spins = {r: turns for r, turns in self.spins.items() if turns}
        if spins:
            content["spins"] = spins
        return content

    def _standing(self, roles: Sequence[str], t: float) -> dict[str, Standing]:
        """Where the robots' slots are at `t` (spins excluded): the plan evaluator's slot of
        each robot's segment holding `t` (or the last one before it), on its leader's samples
        as the plan will hold them."""
        tables: dict[str, LeaderTable] = {}
        out = {}
        for role in roles:
            # the segment holding `t` (a formation running in parallel may have driven on)
            seg = next(
                (g for g in reversed(self.assignments[role]) if g["t0"] <= t + 1e-9),
                self.assignments[role][0],
            )
            leader_id = seg["leader"]
            if leader_id not in tables:
                leader = next(ld for ld in self.leaders if ld["id"] == leader_id)
                tables[leader_id] = LeaderTable(
                    leader_id,
                    np.round(np.array(leader["samples"], dtype=float), 9),
                    leader.get("anchor", 0.0),
                )
            table = SegmentTable(
                seg["t0"],
                seg["t1"],
                tables[leader_id],
                tuple(seg["offset_from"]),
                tuple(seg["offset_to"]),
                own_track=self.plan_version >= OWN_TRACK_VERSION,
            )
            x, y, theta, _, _ = table.state_at(SCALAR, min(max(t, seg["t0"]), seg["t1"]), 0.0)
            out[role] = Standing(float(x), float(y), float(theta))
        return out

    # -- units ---------------------------------------------------------------------------

    def _unit(self, unit: Unit) -> None:
        formation = unit.opening
        roles = sorted(unit.roles, key=natural_key)
        target = self._offsets(formation)
        new_vl = unit.steps[1] if unit.new_leader else None
        if frozenset(target) != unit.roles:
            raise self._fail(
                formation.span, "this formation line does not hold its formation's robots"
            )
        if not unit.parents:
            if unit.roles != frozenset(self.roles):
                raise self._fail(formation.span, "the first formation line must hold every robot")
            t = 0.0
            pose: geo.Pose = (0.0, 0.0, 0.0)
            nominal, delta = pose, 0.0
            cruise = cruise_speed_m_s([self.models[r] for r in roles])
            for role in roles:
                ds, d = target[role]
                self.starts[role] = [-ds, d, 0.0]
            current = dict(target)
        else:
            parents = [self.finals[p] for p in unit.parents]
            t = max(self.unit_end[p] for p in unit.parents)
            cruise = min(p.cruise_m_s for p in parents)
            # as written, the formations must head the same way; the new leader takes the
            # way their leaders actually head (the thesis's leader ends near, not on, it)
            written = [p.nominal[2] for p in parents]
            spread = max(abs(math.remainder(a - b, _TWO_PI)) for a in written for b in written)
            if spread > HEADING_TOLERANCE_RAD:
                raise self._headings_differ(unit, parents, new_vl or formation)
            heading, _ = common_heading([p.pose[2] for p in parents])
            standing = self._standing(roles, t)
            if new_vl is not None or len(parents) > 1:
                front = [n.text for n in formation.rows[0]]
                pose = place_leader(standing, front, heading)
                nominal, delta = pose, 0.0
            else:
                p = parents[0]
                pose, nominal, delta = p.pose, p.nominal, p.delta_m
            t_aligned = self._align(unit, roles, standing, pose[2], t, new_vl or formation)
            current = offsets_in_frame(pose, standing)
        self._event("formation", formation, roles, t, t, unit)
        if new_vl is not None:
            self._event("newVL", new_vl, roles, t, t_aligned if unit.parents else t, unit)
        if unit.parents:
            t = t_aligned
        epoch = self._epoch(
            pose, nominal, delta, t, roles, current, target, new_vl or formation, unit
        )
        steps = list(unit.steps[2:] if new_vl is not None else unit.steps[1:])
        t, epoch, cruise = self._walk(unit, roles, steps, epoch, t, cruise)
        self._close_epoch(epoch, roles, t, unit)
        self.unit_end[unit.id] = t
        self.finals[unit.id] = _Final(epoch.pose, epoch.nominal, epoch.delta_m, cruise)
        self.end_s = max(self.end_s, t)

    def _headings_differ(
        self, unit: Unit, parents: Sequence[_Final], at: Instruction
    ) -> CompileFailure:
        degrees = [math.degrees(p.nominal[2]) for p in parents]
        spread = max(
            abs(math.degrees(math.remainder(math.radians(a - b), _TWO_PI)))
            for a in degrees
            for b in degrees
        )
        names = [self.show.units[p].group or f"formation {p}" for p in unit.parents]
        return CompileFailure(
            codes.HEADINGS_DIFFER.at(
                at.span,
                f"the formations brought together here head {spread:.0f}° apart (at most 5°)",
                label="merges " + ", ".join(f"`{n}`" for n in names),
                hint="end the groups' movements heading the same way (their turns' angles "
                "adding up to the same total) before merging them",
            )
        )

    def _align(
        self,
        unit: Unit,
        roles: Sequence[str],
        standing: Mapping[str, Standing],
        heading: float,
        t: float,
        at: Instruction,
    ) -> float:
        """Robots not heading the new leader's way turn on the spot to it; returns when done."""
        turns = {}
        for role in roles:
            lim = self.limits[role]
            turn = alignment_turn(standing[role], heading, lim.w_rad_s, lim.alpha_rad_s2)
            if turn is not None:
                turns[role] = turn
        if not turns:
            return t
        t = self._turn_back(roles, t)
        end = t + max(turn.duration_s for turn in turns.values())
        for role, turn in turns.items():
            samples = turn.samples.copy()
            samples[:, 0] += t
            leader_id = f"L{len(self.leaders)}"
            self.leaders.append({"id": leader_id, "samples": samples.tolist()})
            self._segment(role, t, end, leader_id, turn.offset, turn.offset)
        del unit, at
        return end

    def movement_at(self, leader_id: str, lam: float) -> Instruction | None:
        """The movement during which `leader_id` drove through arc length `lam`."""
        for leader, a, b, step in self.movement_spans:
            if leader == leader_id and a - 1e-6 <= lam <= b + 1e-6:
                return step
        return None

    def _segment(
        self,
        role: str,
        t0: float,
        t1: float,
        leader: str,
        offset_from: tuple[float, float],
        offset_to: tuple[float, float],
    ) -> None:
        self.assignments[role].append(
            {
                "t0": t0,
                "t1": t1,
                "leader": leader,
                "offset_from": [offset_from[0], offset_from[1]],
                "offset_to": [offset_to[0], offset_to[1]],
            }
        )

    def _epoch(
        self,
        pose: geo.Pose,
        nominal: geo.Pose,
        delta: float,
        t: float,
        roles: Sequence[str],
        current: dict[str, tuple[float, float]],
        target: dict[str, tuple[float, float]],
        step: Instruction,
        unit: Unit,
    ) -> _Epoch:
        leader_id, samples = self._new_leader(pose, t)
        if self.plan_version >= OWN_TRACK_VERSION:
            # own-track distances count from the formation's front row: it stays abreast on
            # the path's normal in a turn, and every slot behind keeps its gap to it along its
            # own track (docs/plan-format.md)
            self.leaders[-1]["anchor"] = min(target[r][0] for r in roles)
        offsets = {}
        for role in roles:
            a, b = current[role], target[role]
            same = math.hypot(a[0] - b[0], a[1] - b[1]) <= _SAME_OFFSET_M
            offsets[role] = b if same else a
        epoch = _Epoch(leader_id, nominal, delta, pose, geo.Path(pose), samples, offsets=offsets)
        epoch.seg_start = dict.fromkeys(roles, t)
        epoch.beside = self._beside(roles, pose[2], t, unit)
        if any(offsets[r] != target[r] for r in roles):
            epoch.pending, epoch.pending_step = dict(target), step
        return epoch

    def _close_epoch(self, epoch: _Epoch, roles: Sequence[str], t: float, unit: Unit) -> None:
        # A change still pending here is superseded: the next `newVL` (or the unit that
        # follows) places the robots from where they stand, and at the show's end they stay.
        epoch.pending, epoch.pending_step = None, None
        for role in roles:
            off = epoch.offsets[role]
            self._segment(role, epoch.seg_start[role], t, epoch.leader_id, off, off)
        del unit

    # -- steps ---------------------------------------------------------------------------

    def _walk(
        self,
        unit: Unit,
        roles: Sequence[str],
        steps: list[Instruction],
        epoch: _Epoch,
        t: float,
        cruise: float,
    ) -> tuple[float, _Epoch, float]:
        run = _Run()
        i = 0
        while i < len(steps):
            step = steps[i]
            if isinstance(step, Move | Circle):
                run.movements.append(step)
                run.cruise.append(cruise)
                run.morph.append(None)
            elif isinstance(step, Say):
                run.attached.append((len(run.movements), step))
            elif isinstance(step, Speed):
                cruise = step.speed_m_s.value
                run.attached.append((len(run.movements), step))
            elif isinstance(step, Formation):
                follows_newvl = i + 1 < len(steps) and isinstance(steps[i + 1], NewVL)
                if follows_newvl:
                    t = self._finish(unit, roles, run, epoch, t)
                    run = _Run()
                    new_vl = steps[i + 1]
                    assert isinstance(new_vl, NewVL)
                    t, epoch = self._replace(unit, roles, step, new_vl, epoch, t)
                    i += 2
                    continue
                if frozenset(self._offsets(step)) != frozenset(roles):
                    raise self._fail(
                        step.span, "this formation line does not hold the formation's robots"
                    )
                run.attached.append((len(run.movements), step))
            elif isinstance(step, Wait):
                t = self._finish(unit, roles, run, epoch, t)
                run = _Run()
                self._event("wait", step, roles, t, t + step.seconds.value, unit)
                t += step.seconds.value
            elif isinstance(step, Spin):
                t = self._finish(unit, roles, run, epoch, t)
                run = _Run()
                t = self._spin(unit, roles, step, t)
            i += 1
        t = self._finish(unit, roles, run, epoch, t)
        return t, epoch, cruise

    def _replace(
        self,
        unit: Unit,
        roles: Sequence[str],
        formation: Formation,
        new_vl: NewVL,
        epoch: _Epoch,
        t: float,
    ) -> tuple[float, _Epoch]:
        """A reshape followed by `newVL` inside a unit: its robots get a fresh leader."""
        self._close_epoch(epoch, roles, t, unit)
        target = self._offsets(formation)
        standing = self._standing(roles, t)
        pose = place_leader(standing, [n.text for n in formation.rows[0]], epoch.pose[2])
        self._event("formation", formation, roles, t, t, unit)
        t_aligned = self._align(unit, roles, standing, pose[2], t, new_vl)
        self._event("newVL", new_vl, roles, t, t_aligned, unit)
        current = offsets_in_frame(pose, standing)
        return t_aligned, self._epoch(
            pose, pose, 0.0, t_aligned, roles, current, target, new_vl, unit
        )

    def _spin(self, unit: Unit, roles: Sequence[str], step: Spin, t: float) -> float:
        angle = math.radians(step.angle_deg.value)
        duration = max(
            float(turn_duration_s(angle, self.limits[r].w_rad_s, self.limits[r].alpha_rad_s2))
            for r in roles
        )
        for role in roles:
            if abs(self._residue(self.psi[role])) <= 1e-9:
                self.psi_rest[role] = self.psi[role]
            self.psi[role] += angle
            self.spins.setdefault(role, []).append(
                {"t0": t, "t1": t + duration, "angle": self.psi[role]}
            )
        self._event("spin", step, roles, t, t + duration, unit)
        return t + duration

    @staticmethod
    def _residue(psi: float) -> float:
        return psi - _TWO_PI * round(psi / _TWO_PI)

    def _turn_back(self, roles: Sequence[str], t: float) -> float:
        """Members turned by a spin turn back to the formation heading; returns when done."""
        targets = {}
        for role in roles:
            psi = self.psi[role]
            if abs(self._residue(psi)) <= 1e-9:
                continue
            below = _TWO_PI * math.floor(psi / _TWO_PI)
            above = below + _TWO_PI
            if abs(psi - below) < abs(above - psi) - 1e-12:
                targets[role] = below
            elif abs(above - psi) < abs(psi - below) - 1e-12:
                targets[role] = above
            else:  # halfway: undo the spins
                rest = self.psi_rest[role]
                targets[role] = below if abs(below - rest) <= abs(above - rest) else above
        if not targets:
            return t
        duration = max(
            float(
                turn_duration_s(
                    targets[r] - self.psi[r], self.limits[r].w_rad_s, self.limits[r].alpha_rad_s2
                )
            )
            for r in targets
        )
        for role, angle in targets.items():
            self.psi[role] = angle
            self.psi_rest[role] = angle
            self.spins.setdefault(role, []).append({"t0": t, "t1": t + duration, "angle": angle})
        return t + duration

    # -- runs ----------------------------------------------------------------------------

    def _finish(
        self, unit: Unit, roles: Sequence[str], run: _Run, epoch: _Epoch, t: float
    ) -> float:
        """Drive a run's movements; returns when the formation stands again."""
        morphs, noops = self._plan_morphs(roles, run, epoch)
        if not run.movements:
            for _, step in run.attached:
                if not isinstance(step, Formation) or step in noops:
                    self._attached_event(unit, roles, step, t, t)
            return t
        ready = t
        t = self._turn_back(roles, t)
        elements = self._elements(epoch.nominal, run.movements)
        if self.leader_mode == "thesis":
            boundaries_t, boundaries_s, samples, end_pose = self._thesis_run(epoch, run, elements)
            lam0 = epoch.s_m
            epoch.s_m += boundaries_s[-1]
            lam = [lam0 + s for s in boundaries_s]
            times = [t + x for x in boundaries_t]
            epoch.pose = end_pose
            self._append_samples(epoch, samples, t, lam0)
            morph_times = {
                k: (times[k], times[k + 1]) for k, m in enumerate(morphs) if m is not None
            }
        else:
            lam, times, morph_times = self._smooth_run(run, epoch, roles, elements, morphs, t)
        self._morph_segments(epoch, roles, morphs, morph_times)
        for k, step in enumerate(run.movements):
            self.movement_spans.append((epoch.leader_id, lam[k], lam[k + 1], step))
        epoch.nominal = elements[-1].end
        for k, step in enumerate(run.movements):
            kind = "move" if isinstance(step, Move) else "circle"
            # the first movement begins with the members turning back from a spin
            self._event(kind, step, roles, ready if k == 0 else times[k], times[k + 1], unit)
            morph = morphs[k]
            if morph is not None:
                self._attached_event(unit, roles, morph[1], *morph_times[k])
        for boundary, step in run.attached:
            if not isinstance(step, Formation) or step in noops:
                self._attached_event(unit, roles, step, times[boundary], times[boundary])
        return times[-1]

    def _plan_morphs(
        self, roles: Sequence[str], run: _Run, epoch: _Epoch
    ) -> tuple[list[tuple[dict[str, tuple[float, float]], Instruction] | None], list[Formation]]:
        """Which movement of the run realises which formation change.

        A change is reached over the next movement that drives (a formation line, or a
        `newVL` that left robots away from their places); one that moves no slot happens at
        once. A change still pending at the end of the run waits for the next run.
        """
        lines: dict[int, list[Formation]] = {}
        for boundary, step in run.attached:
            if isinstance(step, Formation):
                lines.setdefault(boundary, []).append(step)
        current = dict(epoch.offsets)
        morphs: list[tuple[dict[str, tuple[float, float]], Instruction] | None] = []
        noops: list[Formation] = []
        for k in range(len(run.movements) + 1):
            for line in lines.get(k, []):
                target = self._offsets(line)
                if all(_same(target[r], current[r]) for r in roles):
                    epoch.pending, epoch.pending_step = None, None
                    noops.append(line)
                    continue
                epoch.pending, epoch.pending_step = target, line
            if k == len(run.movements):
                break
            if epoch.pending is not None and nominal_length_m(run.movements[k]) > 1e-9:
                assert epoch.pending_step is not None
                morphs.append((epoch.pending, epoch.pending_step))
                current = dict(epoch.pending)
                epoch.pending, epoch.pending_step = None, None
            else:
                morphs.append(None)
        return morphs, noops

    def _attached_event(
        self, unit: Unit, roles: Sequence[str], step: Instruction, t0: float, t1: float
    ) -> None:
        if isinstance(step, Say):
            target = step.target.text if step.target is not None else None
            if target is None:
                speakers = list(roles)
            elif target in self.show.group_roles:
                speakers = sorted(self.show.group_roles[target], key=natural_key)
            else:
                speakers = [target]
            if step.text:  # an empty sentence says nothing (the plan has no empty `say`)
                self._event("say", step, speakers, t0, t0, unit, text=step.text)
        elif isinstance(step, Speed):
            self._event("speed", step, roles, t0, t0, unit)
        elif isinstance(step, Formation):
            self._event("formation", step, roles, t0, t1, unit)

    def _elements(self, start: geo.Pose, movements: Sequence[Move | Circle]) -> list[geo.Element]:
        elements = []
        pose = start
        for step in movements:
            if isinstance(step, Move):
                e = geo.move_element(pose, step.distance_m.value, step.angle_deg.value)
            else:
                if abs(step.radius_m.value) < 1e-9 or step.angle_deg.value <= 0:
                    raise self._fail(step.span, "a circle needs a radius and a positive angle")
                e = geo.circle_element(pose, step.radius_m.value, step.angle_deg.value)
            elements.append(e)
            pose = e.end
        return elements

    def _append_samples(self, epoch: _Epoch, samples: Array, t0: float, s0: float) -> None:
        rows = samples.copy()
        rows[:, 0] += t0
        rows[:, 6] += s0
        last = epoch.samples[-1]
        for row in rows.tolist():
            if row[0] <= last[0] + 1e-9:
                continue
            epoch.samples.append(row)
            last = row

    def _thesis_run(
        self, epoch: _Epoch, run: _Run, elements: Sequence[geo.Element]
    ) -> tuple[list[float], list[float], Array, geo.Pose]:
        omegas = [s.omega_rad_s.value if isinstance(s, Circle) else 0.0 for s in run.movements]
        driven = drive_run(epoch.pose, elements, run.cruise, omegas)
        if driven.failure is not None:
            step = run.movements[driven.failure]
            raise CompileFailure(
                codes.NO_FEASIBLE_PATH.at(
                    step.span,
                    "the thesis's leader controller never reaches this waypoint",
                    label="not reached",
                    hint="the thesis controller only reaches waypoints it can turn towards; "
                    "try the default `--leader smooth`",
                )
            )
        return (
            [b[0] for b in driven.boundaries],
            [b[1] for b in driven.boundaries],
            driven.samples,
            driven.end,
        )

    # -- the smooth leader ---------------------------------------------------------------

    def _design(
        self,
        roles: Sequence[str],
        offsets: Sequence[Mapping[str, tuple[float, float]]],
        held: Sequence[Mapping[str, tuple[float, float]]],
        elements: Sequence[geo.Element],
        beside: Mapping[str, tuple[float, float]],
    ) -> geo.TurnDesign:
        """The corner radius for a formation whose offsets over a run are `offsets`.

        At least the widest |d| plus a margin (the inner robot keeps driving forward), and
        large enough that the footprints of the formations `held` (the offsets the robots
        hold between formation changes) stay clear through a corner (`corners`): two robots
        one behind the other keep the margin, and a robot does not swing out of its share of
        the free space to a robot of another formation beside it (`beside`: the free space
        to its left and right when its leader was placed, see `_beside`). Where legs are
        short, corners shrink down to the widest |d| plus HARD_MARGIN_M, never below what
        keeps the footprints clear: a turn that then leaves its written path gets a C401
        warning rather than a collision.
        """
        widest = max((abs(o[r][1]) for o in offsets for r in roles if r in o), default=0.0)
        base = max(widest + CORNER_MARGIN_M, MIN_CORNER_RADIUS_M)
        ramp = geo.TurnDesign(base, base).ramp_ratio
        # a sharper corner needs at least the radius a gentler one does (the rectangles turn
        # further against each other, the rear swings further out): the sharpest each way
        turns = [e.turn_rad for e in elements if e.kind == "move" and e.turn_rad != 0.0]
        angles = [a for a in (max(turns, default=0.0), min(turns, default=0.0)) if a != 0.0]
        floor = widest + HARD_MARGIN_M
        needs = [floor]
        for angle in angles:
            needs += self._clear_radii(roles, held, angle, ramp, floor, beside)
        radius = max(base, *needs)
        return geo.TurnDesign(corner_radius_m=radius, min_radius_m=min(radius, max(needs)))

    def _clear_radii(
        self,
        roles: Sequence[str],
        offsets: Sequence[Mapping[str, tuple[float, float]]],
        angle: float,
        ramp: float,
        floor: float,
        beside: Mapping[str, tuple[float, float]],
    ) -> list[float]:
        """The radii (at least `floor`) a corner turning `angle` needs for the footprints (see
        `_design`): of robots one behind the other, and of robots beside another formation."""
        needs: list[float] = []
        margin = HARD_MARGIN_M + corners.RESERVE_M
        for o in offsets:
            placed = sorted((o[r][0], o[r][1], r) for r in roles if r in o)
            for i, (ds_a, d_a, a) in enumerate(placed):
                ma = self.models[a]
                # the next robot behind on a track this close (robots further back are
                # further away along it)
                behind = next(
                    (
                        (ds_b, d_b, self.models[b])
                        for ds_b, d_b, b in placed[i + 1 :]
                        if abs(d_a - d_b)
                        < (ma.width_m + self.models[b].width_m) / 2 + ROW_CLEARANCE_M
                    ),
                    None,
                )
                if behind is None:
                    continue
                ds_b, _, mb = behind
                if ds_b - ds_a - (ma.length_m + mb.length_m) / 2 < margin + corners.RESERVE_M:
                    continue  # too close on a straight already: the checker says so
                need = corners.follower_radius(angle, ramp, (ds_a, d_a, ma), behind, margin, floor)
                if need is not None:
                    needs.append(need)
            for r in roles:
                if r not in o or r not in beside:
                    continue
                # a left turn swings the rear to the right, towards the robot there
                share = beside[r][1] if angle > 0 else beside[r][0]
                if not 0.0 < share < self.models[r].length_m / 2:
                    continue  # too close already (the verifier says so), or far enough
                need = corners.swing_radius(angle, ramp, o[r][1], self.models[r], share, floor)
                if need is not None:
                    needs.append(need)
        return needs

    def _beside(
        self, roles: Sequence[str], heading: float, t: float, unit: Unit
    ) -> dict[str, tuple[float, float]]:
        """How far each of `roles` may swing out to its left and right, from the free space
        at `t` to the nearest robot of another formation beside it (overlapping it along
        `heading`), less the margin and the reserve.

        A robot's turn swings its rear out to the other side. The neighbour's formation
        (split off with this one) may do the same: where its first turn is away from this
        robot, each keeps to half the space; where it drives straight on, this robot may
        use all of it; where it turns towards this robot their paths meet whatever the
        radius, and the verifier reports it. A neighbour of another kind of formation is
        taken to turn away.
        """
        others = [r for r in self.roles if r not in roles and self.assignments[r]]
        if not others:
            return {}
        at = self._standing([*roles, *others], t)
        siblings = [u for u in self.show.units if u.parents == unit.parents and u.id != unit.id]
        first_turn = {o: 0.0 for o in others}
        for o in others:
            holder = next((u for u in siblings if o in u.roles), None)
            first_turn[o] = _first_turn(holder) if holder is not None else math.nan
        c, s = math.cos(heading), math.sin(heading)
        out = {}
        for r in roles:
            left = right = math.inf
            for o in others:
                dx, dy = at[o].x_m - at[r].x_m, at[o].y_m - at[r].y_m
                ahead, lateral = c * dx + s * dy, c * dy - s * dx
                mr, mo = self.models[r], self.models[o]
                if abs(ahead) >= (mr.length_m + mo.length_m) / 2 + HARD_MARGIN_M:
                    continue
                free = abs(lateral) - (mr.width_m + mo.width_m) / 2 - HARD_MARGIN_M
                away = first_turn[o] if lateral > 0 else -first_turn[o]  # + : turns away
                if away < 0.0:
                    continue  # it turns towards this robot
                share = (free if away == 0.0 else free / 2) - corners.RESERVE_M
                if lateral > 0:
                    left = min(left, share)
                else:
                    right = min(right, share)
            out[r] = (left, right)
        return out

    def _smooth_run(
        self,
        run: _Run,
        epoch: _Epoch,
        roles: Sequence[str],
        elements: Sequence[geo.Element],
        morphs: Sequence[tuple[dict[str, tuple[float, float]], Instruction] | None],
        t: float,
    ) -> tuple[list[float], list[float], dict[int, tuple[float, float]]]:
        """Shape and time one run with the smooth leader: its boundaries (λ, t) and the
        times of its formation changes."""
        targets = [m[0] for m in morphs if m is not None]
        # offsets left over from a re-placement are reshaped on the first movement: the
        # footprints are kept clear for the formations the robots hold
        held = targets if morphs and morphs[0] is not None else [epoch.offsets, *targets]
        design = self._design(roles, [epoch.offsets, *targets], held, elements, epoch.beside)
        shaped = geo.build_run_path(elements, design, delta_m=epoch.delta_m)
        if shaped.failure is not None:
            step = run.movements[shaped.failure]
            raise CompileFailure(
                codes.NO_FEASIBLE_PATH.at(
                    step.span,
                    "no continuous-curvature path within the robots' limits for this turn",
                    label="cannot be rounded",
                    hint="give the turn longer legs before and after it, or turn less sharply",
                )
            )
        for k, dev in enumerate(shaped.deviation_m):
            if dev > DEVIATION_WARNING_M:
                self.warnings.append(self._deviation_warning(run.movements[k], dev, design))
        lam0 = epoch.path.length_m
        path = epoch.path.extended(shaped.pieces)
        lam1 = path.length_m
        lam = [lam0 + b for b in shaped.boundaries_m]
        spans: dict[str, list[OffsetSpan]] = {r: [] for r in roles}
        anchor = self._anchor(epoch.leader_id)
        current = dict(epoch.offsets)
        cursor = lam0
        morph_lam: dict[int, tuple[float, float]] = {}
        for k, morph in enumerate(morphs):
            if morph is None:
                continue
            a, b = self._morph_span(path, lam[k], lam[k + 1], current, morph[0], roles)
            if b - a < MORPH_MIN_TRAVEL_M:
                raise CompileFailure(
                    codes.CHANGE_INFEASIBLE.at(
                        morph[1].span,
                        "the movement after this formation change drives too little to make it",
                        label="changes over one movement",
                        labels=[Label(run.movements[k].span, "drives almost nothing")],
                        hint="follow the formation line with a longer movement",
                    )
                )
            morph_lam[k] = (a, b)
            for role in roles:
                if a > cursor:
                    spans[role].append(OffsetSpan(cursor, a, current[role], current[role], anchor))
                spans[role].append(OffsetSpan(a, b, current[role], morph[0][role], anchor))
            current = dict(morph[0])
            cursor = b
        for role in roles:
            if lam1 > cursor or not spans[role]:
                spans[role].append(
                    OffsetSpan(cursor, max(lam1, cursor), current[role], current[role], anchor)
                )
        caps = []
        for k, step in enumerate(run.movements):
            cruise = v = run.cruise[k]
            if isinstance(step, Circle):
                radius = abs(step.radius_m.value)
                v = min(v, halved_omega(step.omega_rad_s.value, radius, v) * radius)
            caps.append(SpeedCap(lam[k], lam[k + 1], v, cruise))
        profile = speed_profile(
            path,
            lam0,
            lam1,
            self._members(roles, spans),
            caps,
            LEADER_W_MAX_RAD_S,
            min(self.profile_limits[r].a_m_s2 for r in roles),
            self.slowdowns.get(epoch.leader_id, ()),
        )
        if profile.reverses is not None:
            raise self._reversal(run, morphs, lam, profile.reverses)
        self._append_samples(epoch, sample_profile(profile, path, SAMPLE_DT_S), t, 0.0)
        times = [t + profile.time_at(x) for x in lam]
        times[-1] = t + profile.duration_s
        morph_times = {
            k: (t + profile.time_at(a), t + profile.time_at(b)) for k, (a, b) in morph_lam.items()
        }
        epoch.path = path
        epoch.pose = path.end
        epoch.delta_m = shaped.overshoot_m
        return lam, times, morph_times

    @staticmethod
    def _morph_span(
        path: geo.Path,
        lam_a: float,
        lam_b: float,
        before: Mapping[str, tuple[float, float]],
        after: Mapping[str, tuple[float, float]],
        roles: Sequence[str],
    ) -> tuple[float, float]:
        """The part of a movement [lam_a, lam_b] over which a formation change happens.

        Preferably where every slot stays on one even stretch of the path (a straight leg or
        an arc's plateau), so that no slot's turn rate jumps (see `Path.even_stretches`); the
        whole movement where no such part is long enough for the change.
        """
        behind = [before[r][0] for r in roles] + [after[r][0] for r in roles]
        ds_lo, ds_hi = min(behind), max(behind)
        need = max(MORPH_MIN_M, MORPH_ROOM * max(abs(after[r][0] - before[r][0]) for r in roles))
        best = (lam_a, lam_b)
        length = 0.0
        for p, q in path.even_stretches():
            a, b = max(lam_a, p + ds_hi), min(lam_b, q + ds_lo)
            if b - a > length:
                best, length = (a, b), b - a
        if length >= min(need, lam_b - lam_a) and length > 1e-6:
            return best
        return lam_a, lam_b

    def _members(self, roles: Sequence[str], spans: Mapping[str, list[OffsetSpan]]) -> list[Member]:
        """The slots that bound the profile: every morphing one, and for constant offsets the
        extreme lateral offsets per distance behind and model limits."""
        members: list[Member] = []
        groups: dict[tuple[float, Limits], list[tuple[float, str]]] = {}
        for role in roles:
            role_spans = spans[role]
            if any(s.morphs for s in role_spans):
                members.append(Member(tuple(role_spans), self.profile_limits[role]))
                continue
            ds, d = role_spans[0].offset_from
            groups.setdefault((ds, self.profile_limits[role]), []).append((d, role))
        for (_, limits), items in sorted(groups.items(), key=lambda kv: (kv[0][0], repr(kv[0][1]))):
            items.sort()
            for _, role in [items[0]] if items[0] == items[-1] else [items[0], items[-1]]:
                members.append(Member(tuple(spans[role]), limits))
        return members

    def _reversal(
        self,
        run: _Run,
        morphs: Sequence[tuple[dict[str, tuple[float, float]], Instruction] | None],
        lam: Sequence[float],
        where: float,
    ) -> CompileFailure:
        k = max(0, min(int(np.searchsorted(lam, where, side="right")) - 1, len(run.movements) - 1))
        morph = morphs[k]
        if morph is not None:
            return CompileFailure(
                codes.CHANGE_INFEASIBLE.at(
                    morph[1].span,
                    "this formation change is too abrupt for the movement after it: a robot "
                    "would have to drive backwards",
                    label="changes over one movement",
                    labels=[Label(run.movements[k].span, "too short for it")],
                    hint="make the movement after it longer, or change the formation in "
                    "smaller steps over several movements",
                )
            )
        step = run.movements[k]
        return CompileFailure(
            codes.NO_FEASIBLE_PATH.at(
                step.span,
                "a robot would have to drive backwards to keep its place here",
                label="too tight for the formation",
                hint="turn on a larger radius, or make the formation narrower",
            )
        )

    def _deviation_warning(
        self, step: Move | Circle, dev: float, design: geo.TurnDesign
    ) -> Diagnostic:
        token = step.angle_deg if isinstance(step, Move) else step.radius_m
        return codes.TURN_LEAVES_PATH.at(
            token.span,
            f"the leader's path leaves the written one by {dev:.2f} m here (more than 0.3 m)",
            label="rounded turn",
            hint=f"this formation turns on a radius of at least {design.min_radius_m:.2f} m: "
            "give the turn longer legs, turn less sharply from standstill, or narrow the formation",
        )

    def _morph_segments(
        self,
        epoch: _Epoch,
        roles: Sequence[str],
        morphs: Sequence[tuple[dict[str, tuple[float, float]], Instruction] | None],
        morph_times: Mapping[int, tuple[float, float]],
    ) -> None:
        for k, morph in enumerate(morphs):
            if morph is None:
                continue
            t0, t1 = morph_times[k]
            for role in roles:
                before, after = epoch.offsets[role], morph[0][role]
                if t0 > epoch.seg_start[role]:
                    self._segment(role, epoch.seg_start[role], t0, epoch.leader_id, before, before)
                self._segment(role, t0, t1, epoch.leader_id, before, after)
                epoch.seg_start[role] = t1
            epoch.offsets = dict(morph[0])
