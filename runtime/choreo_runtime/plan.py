"""The plan: loading, sealing and the one evaluator of slots and leaders.

A plan (docs/plan-format.md) is the contract between the compiler and everything that runs a
show: the verifier, the simulator and the robots all evaluate it here, so they all see the same
slot at the same time. `load_plan` refuses any plan whose digest or version does not match;
`Plan.slot_pose(role, t)` answers where a role's robot should be at plan time t.

Python 3.8-compatible and numpy-only: this module runs on the robots.
"""

from __future__ import annotations

import json
import math
import numbers
import os
import re
from bisect import bisect_right
from types import MappingProxyType
from typing import Any, Dict, List, Mapping, Optional, Tuple, Union

import numpy as np

from .plan_canonical import (
    FLOAT_DECIMALS,
    canonical_bytes,
    child_path,
    digest_normalised,
    dumps_normalised,
    normalise,
    plan_digest,
)
from .plan_eval import (
    ARRAY,
    SCALAR,
    SMOOTH_PEAK_CURVATURE,
    SMOOTH_PEAK_SLOPE,
    LeaderTable,
    SegmentTable,
    TurnTable,
    smooth_profile,
)
from .plan_types import (
    EVENT_KINDS,
    OWN_TRACK_VERSION,
    PLAN_FORMAT,
    PLAN_VERSION,
    SAMPLE_FIELDS,
    SUPPORTED_VERSIONS,
    Event,
    PlanError,
    RobotSpec,
    Segment,
    Turn,
)
from .plan_validate import ROUNDING_TOL, ValidatedPlan, check_header, known_list, validate_structure

__all__ = [
    "EVENT_KINDS",
    "FLOAT_DECIMALS",
    "JOIN_TOL_M",
    "MIN_MORPH_TRAVEL_M",
    "OWN_TRACK_VERSION",
    "PLAN_FORMAT",
    "PLAN_VERSION",
    "SAMPLE_FIELDS",
    "START_HEADING_TOL_RAD",
    "SUPPORTED_VERSIONS",
    "Event",
    "Plan",
    "PlanError",
    "RobotSpec",
    "Segment",
    "Turn",
    "canonical_bytes",
    "load_plan",
    "plan_digest",
    "seal_plan",
    "turn_duration_s",
]

JOIN_TOL_M = 1e-3
"""How far a slot may jump where one segment ends and the next starts, and how far the
`start` pose may be from the slot at t = 0. Offsets computed with this evaluator land within
nanometres; a millimetre only forgives a different float order."""
START_HEADING_TOL_RAD = 1e-3
"""How far `start`'s heading may be from the slot's at t = 0."""
MIN_MORPH_TRAVEL_M = 1e-6
"""A formation change needs the leader to drive; less than this counts as standing still."""
MIN_TRACK_FACTOR = 1e-3
"""Version 2: 1 − κ·d, the rate of a slot's own track per metre of path, stays above this
wherever the slot goes (the slot stays inside every curve's centre)."""

_TWO_PI = 2.0 * math.pi

PlanSource = Union[str, "os.PathLike[str]", bytes, Mapping[str, Any]]


def turn_duration_s(angle_rad: float, w_max_rad_s: float, alpha_max_rad_s2: float) -> float:
    """Shortest duration of one smooth on-the-spot turn by `angle_rad` within both limits.

    Turns follow the smootherstep profile, whose peak rate is 15/8 and whose peak angular
    acceleration is 10/√3 times those of a turn at constant rate; the compiler sizes `spins`
    with this so that every turn it writes is one the robot can make.
    """
    if not (w_max_rad_s > 0.0 and alpha_max_rad_s2 > 0.0):
        raise PlanError(
            "turn limits must be positive (w_max {!r}, alpha_max {!r})".format(
                w_max_rad_s, alpha_max_rad_s2
            )
        )
    angle = abs(float(angle_rad))
    return max(
        SMOOTH_PEAK_SLOPE * angle / w_max_rad_s,
        math.sqrt(SMOOTH_PEAK_CURVATURE * angle / alpha_max_rad_s2),
    )


def _natural_key(name: str) -> Tuple[Tuple[int, int, str], ...]:
    # R2 before R10: roles are read by people, in plots and logs.
    return tuple(
        (0, int(p), "") if p.isdigit() else (1, 0, p) for p in re.split(r"(\d+)", name) if p
    )


def _wrap(angle: float) -> float:
    return (angle + math.pi) % _TWO_PI - math.pi


class _RoleTables:
    """A role's segments and turns, ready to evaluate."""

    def __init__(self, segments: List[SegmentTable], turns: TurnTable) -> None:
        self.segments = segments
        self.t0s = [seg.t0 for seg in segments]
        self.t0s_array = np.array(self.t0s)
        self.turns = turns

    def segment_index(self, t: float) -> int:
        i = bisect_right(self.t0s, t) - 1
        return 0 if i < 0 else i


class Plan:
    """A loaded, verified plan: ask it where slots and leaders are at any plan time.

    Build one with `load_plan`. Times are plan seconds (0 at the agreed start); poses are
    (x_m, y_m, theta_rad) in the plan frame, theta continuous in time (not wrapped: compare
    headings modulo 2π). Before the plan starts and after it ends every slot holds its pose.
    """

    def __init__(
        self, document: Dict[str, Any], content: ValidatedPlan, check_start: bool = True
    ) -> None:
        # `document` is the normalised copy made by load_plan; nobody else holds it.
        self._bytes = dumps_normalised(document)
        self._version = int(document["version"])
        self._digest = str(document["digest"])
        self._duration_s = content.duration_s
        self._roles = tuple(sorted(content.robots, key=_natural_key))
        self._robots = MappingProxyType({role: content.robots[role] for role in self._roles})
        self._leader_ids = tuple(leader_id for leader_id, _, _ in content.leaders)
        self._leaders = {
            leader_id: LeaderTable(leader_id, samples, anchor)
            for leader_id, samples, anchor in content.leaders
        }
        self._assignments = MappingProxyType(
            {role: content.assignments[role] for role in self._roles}
        )
        self._spins = MappingProxyType({role: content.spins.get(role, ()) for role in self._roles})
        self._events = content.events
        self._event_times = [event.t_s for event in content.events]
        self._tables: Dict[str, _RoleTables] = {}
        for role in self._roles:
            self._tables[role] = self._build_role(role)
        for role in self._roles:
            self._check_spins_on_the_spot(role)
            if check_start:
                self._check_start(role)

    # -- construction -----------------------------------------------------------------------

    def _build_role(self, role: str) -> _RoleTables:
        segments: List[SegmentTable] = []
        for i, seg in enumerate(self._assignments[role]):
            path = child_path(child_path("assignments", role), i)
            table = SegmentTable(
                seg.t0_s,
                seg.t1_s,
                self._leaders[seg.leader],
                seg.offset_from,
                seg.offset_to,
                own_track=self._version >= OWN_TRACK_VERSION,
            )
            if seg.morphs and not table.travel_m >= MIN_MORPH_TRAVEL_M:
                raise PlanError(
                    "the offset changes from {} to {} but leader {!r} does not move between "
                    "t0 = {!r} s and t1 = {!r} s; a formation changes while it drives, never "
                    "sideways on the spot".format(
                        list(seg.offset_from), list(seg.offset_to), seg.leader, seg.t0_s, seg.t1_s
                    ),
                    path,
                )
            if table.own_track:
                self._check_track(table, role, path)
            if segments:
                self._join(segments[-1], table, role, i, path)
            segments.append(table)
        turns = TurnTable([(turn.t0_s, turn.t1_s, turn.angle_rad) for turn in self._spins[role]])
        return _RoleTables(segments, turns)

    @staticmethod
    def _check_track(table: SegmentTable, role: str, path: str) -> None:
        """An own-track slot must stay inside every curve between it and its leader:
        1 − κd > 0 (version 2), so that its track runs forward and its station is unique."""
        a = float(table.station_at(SCALAR, table.t0))
        b = float(table.station_at(SCALAR, table.t1))
        anchor = table.anchor if table.own_track else 0.0
        lo = min(a, b, table.s_start - anchor)
        hi = max(a, b, table.s_start + table.travel_m - anchor)
        k_lo, k_hi = table.leader.kappa_range(lo, hi)
        d_lo = min(table.offset_from[1], table.offset_to[1])
        d_hi = max(table.offset_from[1], table.offset_to[1])
        worst = max(d * k for d in (d_lo, d_hi) for k in (k_lo, k_hi))
        if 1.0 - worst <= MIN_TRACK_FACTOR:
            raise PlanError(
                "{}'s slot at {:.6g} m beside leader {!r} passes a curve of radius {:.6g} m "
                "between t = {!r} s and t = {!r} s: a slot's own track needs every radius it "
                "passes larger than its offset (1 − κ·d > 0)".format(
                    role,
                    d_hi if abs(d_hi) >= abs(d_lo) else d_lo,
                    table.leader.leader_id,
                    1.0 / max(abs(k_lo), abs(k_hi)),
                    table.t0,
                    table.t1,
                ),
                path,
            )

    @staticmethod
    def _join(previous: SegmentTable, table: SegmentTable, role: str, i: int, path: str) -> None:
        x0, y0, th0, _, _ = previous.state_at(SCALAR, previous.t1, 0.0)
        x1, y1, th1, _, _ = table.state_at(SCALAR, table.t0, 0.0)
        jump = math.hypot(x1 - x0, y1 - y0)
        if jump > JOIN_TOL_M:
            raise PlanError(
                "{}'s slot jumps {:.6g} m between segment {} (ends at t = {!r} s) and segment "
                "{} (starts at t = {!r} s); consecutive segments must join".format(
                    role, jump, i - 1, previous.t1, i, table.t0
                ),
                path,
            )
        # Headings of different leaders may be written 2π apart; keep the slot's continuous.
        table.theta_shift = _TWO_PI * round((th0 - th1) / _TWO_PI)

    def _check_spins_on_the_spot(self, role: str) -> None:
        turns = self._spins[role]
        for k, turn in enumerate(turns):
            spans = [(turn.t0_s, turn.t1_s)]
            residue = turn.angle_rad - _TWO_PI * round(turn.angle_rad / _TWO_PI)
            if abs(residue) > 1e-6:
                # Still turned away from the formation heading until the next turn.
                until = turns[k + 1].t0_s if k + 1 < len(turns) else math.inf
                spans.append((turn.t1_s, until))
            for a, b in spans:
                for seg in self._tables[role].segments:
                    lo, hi = max(a, seg.t0), min(b, seg.t1)
                    if lo >= hi:
                        continue
                    s_lo = seg.leader.s_at(SCALAR, lo)[0]
                    s_hi = seg.leader.s_at(SCALAR, hi)[0]
                    if s_hi - s_lo > ROUNDING_TOL:
                        raise PlanError(
                            "{}'s slot moves while it is turned by a spin: leader {!r} travels "
                            "{:.6g} m between t = {!r} s and t = {!r} s; a spin happens on the "
                            "spot and turns back before the next movement".format(
                                role, seg.leader.leader_id, s_hi - s_lo, lo, hi
                            ),
                            child_path(child_path("spins", role), k),
                        )

    def _check_start(self, role: str) -> None:
        x, y, theta = self.slot_pose(role, 0.0)
        sx, sy, stheta = self._robots[role].start_pose
        off_m = math.hypot(x - sx, y - sy)
        off_rad = abs(_wrap(theta - stheta))
        if off_m > JOIN_TOL_M or off_rad > START_HEADING_TOL_RAD:
            raise PlanError(
                "[{:.9g}, {:.9g}, {:.9g}] is not where the plan puts {} at t = 0: its slot is at "
                "[{:.9g}, {:.9g}, {:.9g}] ({:.6g} m, {:.6g} rad off)".format(
                    sx, sy, stheta, role, x, y, theta, off_m, off_rad
                ),
                child_path(child_path("robots", role), "start"),
            )

    # -- what the plan is -------------------------------------------------------------------

    @property
    def version(self) -> int:
        """The plan format version."""
        return self._version

    @property
    def digest(self) -> str:
        """``"sha256:" + hex`` of the plan's canonical content; robots agree on it at start."""
        return self._digest

    @property
    def duration(self) -> float:
        """Length of the show in seconds."""
        return self._duration_s

    @property
    def roles(self) -> Tuple[str, ...]:
        """Every role, in natural order (R2 before R10)."""
        return self._roles

    @property
    def robots(self) -> Mapping[str, RobotSpec]:
        """Role → its robot's model, limits and start pose (read-only)."""
        return self._robots

    @property
    def leader_ids(self) -> Tuple[str, ...]:
        """Leader ids in order of creation."""
        return self._leader_ids

    @property
    def assignments(self) -> Mapping[str, Tuple[Segment, ...]]:
        """Role → its segments in time order (read-only)."""
        return self._assignments

    @property
    def spins(self) -> Mapping[str, Tuple[Turn, ...]]:
        """Role → its on-the-spot turns in time order (empty for most roles)."""
        return self._spins

    @property
    def events(self) -> Tuple[Event, ...]:
        """Every event, in time order."""
        return self._events

    def events_between(
        self, t_from_s: float, t_to_s: float, role: Optional[str] = None
    ) -> Tuple[Event, ...]:
        """Events with t_from_s < t ≤ t_to_s, optionally only those concerning `role`.

        Half-open so that a robot asking once per control step sees every event exactly once.
        """
        if role is not None:
            self._role(role)
        lo = bisect_right(self._event_times, _time(t_from_s))
        hi = bisect_right(self._event_times, _time(t_to_s))
        return tuple(event for event in self._events[lo:hi] if role is None or role in event.roles)

    @property
    def meta(self) -> Dict[str, Any]:
        """A fresh copy of the plan's free-form `meta` object (empty when absent)."""
        return dict(json.loads(self._bytes).get("meta", {}))

    def to_dict(self) -> Dict[str, Any]:
        """A fresh copy of the sealed plan document."""
        return dict(json.loads(self._bytes))

    def to_bytes(self) -> bytes:
        """The plan's canonical bytes, exactly as the compiler writes the file."""
        return self._bytes

    def __repr__(self) -> str:
        return "Plan(version={}, digest={}…, duration={:.6g} s, roles={}, leaders={})".format(
            self._version,
            self._digest[:19],
            self._duration_s,
            len(self._roles),
            len(self._leader_ids),
        )

    # -- evaluation: one time ---------------------------------------------------------------

    def slot_state(self, role: str, t: float) -> Tuple[float, float, float, float, float]:
        """(x_m, y_m, theta_rad, v_m_s, omega_rad_s) of `role`'s slot at plan time t."""
        tables = self._role(role)
        t = _time(t)
        seg = tables.segments[tables.segment_index(t)]
        if t < seg.t0:
            state = seg.state_at(SCALAR, seg.t0, 0.0)
        elif t > seg.t1:
            state = seg.state_at(SCALAR, seg.t1, 0.0)
        else:
            state = seg.state_at(SCALAR, t, 1.0)
        x, y, theta, v, omega = state
        if not tables.turns.empty:
            psi, psi_rate = tables.turns.offset_at(SCALAR, t)
            theta += psi
            omega += psi_rate
        return float(x), float(y), float(theta), float(v), float(omega)

    def slot_pose(self, role: str, t: float) -> Tuple[float, float, float]:
        """(x_m, y_m, theta_rad) of `role`'s slot at plan time t.

        theta is the direction of travel, the spin angle while spinning, the last heading at
        rest; continuous in time, so compare it with other headings modulo 2π.
        """
        x, y, theta, _, _ = self.slot_state(role, t)
        return x, y, theta

    def slot_twist(self, role: str, t: float) -> Tuple[float, float]:
        """(v_m_s, omega_rad_s) of `role`'s slot at plan time t: the exact time derivative."""
        _, _, _, v, omega = self.slot_state(role, t)
        return v, omega

    def assignment_at(self, role: str, t: float) -> Tuple[str, float, float]:
        """(leader_id, ds_m, d_m): whose slot `role` holds at t, and its offset then."""
        tables = self._role(role)
        t = _time(t)
        i = tables.segment_index(t)
        seg = tables.segments[i]
        spec = self._assignments[role][i]
        ds, d = spec.offset_from
        if seg.morphs:
            s_lead = seg.leader.s_at(SCALAR, min(max(t, seg.t0), seg.t1))[0]
            u = min(max((s_lead - seg.s_start) / seg.travel_m, 0.0), 1.0)
            sigma = smooth_profile(u)[0]
            ds, d = ds + seg.dds * sigma, d + seg.dd * sigma
        return spec.leader, float(ds), float(d)

    def leader_pose(self, leader_id: str, t: float) -> Tuple[float, float, float]:
        """(x_m, y_m, theta_rad) of a leader at plan time t (held before and after)."""
        x, y, theta = self._leader(leader_id).pose_at(SCALAR, _time(t))
        return float(x), float(y), float(theta)

    # -- evaluation: many times -------------------------------------------------------------

    def slot_states(self, role: str, ts: Any) -> np.ndarray:
        """(N, 5) array of (x, y, theta, v, omega) of `role`'s slot at the N times `ts`."""
        tables = self._role(role)
        times = _times(ts)
        out = np.empty((len(times), 5))
        index = np.searchsorted(tables.t0s_array, times, side="right") - 1
        np.clip(index, 0, len(tables.segments) - 1, out=index)
        for i, seg in enumerate(tables.segments):
            mask = index == i
            if not mask.any():
                continue
            t_seg = times[mask]
            t_eval = np.clip(t_seg, seg.t0, seg.t1)
            moving = (t_eval == t_seg).astype(float)
            for j, column in enumerate(seg.state_at(ARRAY, t_eval, moving)):
                out[mask, j] = column
        if not tables.turns.empty:
            psi, psi_rate = tables.turns.offset_at(ARRAY, times)
            out[:, 2] += psi
            out[:, 4] += psi_rate
        return out

    def slot_poses(self, role: str, ts: Any) -> np.ndarray:
        """(N, 3) array of (x, y, theta) of `role`'s slot at the N times `ts`."""
        return np.ascontiguousarray(self.slot_states(role, ts)[:, :3])

    def slot_twists(self, role: str, ts: Any) -> np.ndarray:
        """(N, 2) array of (v, omega) of `role`'s slot at the N times `ts`."""
        return np.ascontiguousarray(self.slot_states(role, ts)[:, 3:])

    def leader_poses(self, leader_id: str, ts: Any) -> np.ndarray:
        """(N, 3) array of (x, y, theta) of a leader at the N times `ts`."""
        leader = self._leader(leader_id)
        x, y, theta = leader.pose_at(ARRAY, _times(ts))
        return np.stack([x, y, theta], axis=1)

    # -- lookups ----------------------------------------------------------------------------

    def _role(self, role: str) -> _RoleTables:
        try:
            return self._tables[role]
        except (KeyError, TypeError):
            raise PlanError(
                "unknown role {!r} (known: {})".format(role, known_list(self._roles))
            ) from None

    def _leader(self, leader_id: str) -> LeaderTable:
        try:
            return self._leaders[leader_id]
        except (KeyError, TypeError):
            raise PlanError(
                "unknown leader {!r} (known: {})".format(leader_id, known_list(self._leader_ids))
            ) from None


def _time(t: Any) -> float:
    if type(t) is float and math.isfinite(t):  # the usual case, without the ABC checks
        return t
    if isinstance(t, (bool, np.bool_)) or not isinstance(t, numbers.Real):
        raise PlanError("plan time must be a number of seconds, got {!r}".format(t))
    value = float(t)
    if not math.isfinite(value):
        raise PlanError("plan time must be finite, got {!r}".format(value))
    return value


def _times(ts: Any) -> np.ndarray:
    try:
        times = np.asarray(ts, dtype=float)
    except (TypeError, ValueError):
        raise PlanError("plan times must be numbers of seconds") from None
    if times.ndim != 1:
        raise PlanError("plan times must be a 1-D array, got shape {}".format(times.shape))
    if not np.isfinite(times).all():
        raise PlanError("plan times must be finite (found NaN or infinity)")
    return times


# -- reading and sealing --------------------------------------------------------------------


def _reject_constant(name: str) -> Any:
    raise PlanError("{} is not allowed in a plan (numbers must be finite)".format(name))


def _no_duplicates(pairs: List[Tuple[str, Any]]) -> Dict[str, Any]:
    out: Dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise PlanError("duplicate key {!r} in a JSON object".format(key))
        out[key] = value
    return out


def _parse(data: bytes) -> Any:
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise PlanError("a plan file is UTF-8 text: {}".format(exc)) from None
    try:
        return json.loads(text, parse_constant=_reject_constant, object_pairs_hook=_no_duplicates)
    except json.JSONDecodeError as exc:
        raise PlanError(
            "invalid JSON at line {}, column {}: {}".format(exc.lineno, exc.colno, exc.msg)
        ) from None


def _read(source: Any) -> Tuple[Any, str]:
    """The plan document in `source`, and what to call its digest in messages."""
    if isinstance(source, Mapping):
        return source, "the plan says"
    if isinstance(source, (bytes, bytearray, memoryview)):
        return _parse(bytes(source)), "the plan says"
    if isinstance(source, str) and source.lstrip().startswith("{"):
        raise PlanError(
            "load_plan takes a str as a file path; this one looks like JSON text "
            "— pass it as bytes (text.encode()) or as a dict"
        )
    if isinstance(source, (str, os.PathLike)):
        try:
            with open(source, "rb") as handle:
                data = handle.read()
        except OSError as exc:
            raise PlanError(
                "{}: cannot read the plan file: {}".format(os.fspath(source), exc.strerror or exc)
            ) from None
        return _parse(data), "the file says"
    raise PlanError(
        "load_plan takes a file path, JSON bytes or a dict, got {}".format(type(source).__name__)
    )


def load_plan(source: PlanSource) -> Plan:
    """Load, verify and prepare a plan from a path (str or PathLike), JSON bytes or a dict.

    Refuses, with a PlanError saying which, a plan that is not a choreo plan, whose version
    this runtime does not read, whose digest does not match its content, or whose structure is
    wrong (the message names the JSON path). The Plan keeps no reference to `source`.
    """
    return _load(source, check_start=True)


def _load(source: PlanSource, check_start: bool) -> Plan:
    name = os.fspath(source) if isinstance(source, (str, os.PathLike)) else None
    try:
        raw, says = _read(source)
        document = normalise(raw)
        check_header(document)
        digest = digest_normalised(document)
        if document["digest"] != digest:
            raise PlanError(
                "plan digest mismatch: {} {}, content is {} — the plan was edited or "
                "corrupted; recompile it".format(says, document["digest"], digest)
            )
        return Plan(document, validate_structure(document), check_start)
    except PlanError as exc:
        if name is None or str(exc).startswith(str(name)):
            raise
        wrapped = PlanError("{}: {}".format(name, exc))
        wrapped.path = exc.path
        raise wrapped from None


def seal_plan(plan: Mapping[str, Any]) -> Dict[str, Any]:
    """A validated copy of `plan` with `format`, `version` and its `digest` set.

    The version is `PLAN_VERSION` unless the content names another version this runtime reads
    (version 1 keeps the Frenet slot rule, for plans written before version 2).

    This is what the compiler writes, as ``canonical_bytes(seal_plan(content))``. A robot
    whose `start` is left out gets it computed here (its slot pose at t = 0), so the compiler
    need not evaluate slots itself. Raises PlanError (naming the JSON path) if the content is
    not a valid plan.
    """
    return seal_and_load(plan)[0]


def seal_and_load(plan: Mapping[str, Any]) -> Tuple[Dict[str, Any], Plan]:
    """`seal_plan(plan)` and the Plan that `load_plan` makes of it: sealing ends by loading
    the sealed document (that is its validation), and a caller that goes on to sample the plan
    (the compiler, the verifier) keeps that Plan instead of loading the document again."""
    document = normalise(plan)
    if not isinstance(document, dict):
        raise PlanError("a plan must be a JSON object, got {}".format(type(plan).__name__))
    if document.get("format", PLAN_FORMAT) != PLAN_FORMAT:
        raise PlanError(
            "not a choreo plan: format is {!r}, expected {!r}".format(
                document["format"], PLAN_FORMAT
            ),
            "format",
        )
    version = document.get("version", PLAN_VERSION)
    if isinstance(version, bool) or version not in SUPPORTED_VERSIONS:
        raise PlanError(
            "seal_plan writes version {} (or an older one it reads: {}), the content says "
            "{!r}".format(
                PLAN_VERSION, ", ".join(str(v) for v in SUPPORTED_VERSIONS), document["version"]
            ),
            "version",
        )
    document.pop("digest", None)
    document["format"] = PLAN_FORMAT
    document["version"] = int(version)
    robots = document.get("robots")
    missing = (
        [role for role, spec in robots.items() if isinstance(spec, dict) and "start" not in spec]
        if isinstance(robots, dict)
        else []
    )
    if missing:
        for role in missing:
            robots[role]["start"] = [0.0, 0.0, 0.0]
        document["digest"] = digest_normalised(document)
        draft = _load(document, check_start=False)
        for role in missing:
            robots[role]["start"] = normalise(list(draft.slot_pose(role, 0.0)))
    document["digest"] = digest_normalised(document)
    return document, load_plan(document)
