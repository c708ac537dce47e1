"""Structural validation of a plan document, with messages that name the JSON path.

Hand-written rather than driven by `plan.schema.json` because the robots must not need the
`jsonschema` package, and because most of what matters is beyond a schema anyway (sample times
that increase, a leader that never turns on the spot, segments that name a known leader). The
schema and these checks describe the same structure; tests keep their key lists in step.

Input is a document already passed through `plan_canonical.normalise`: plain JSON types only,
every number finite.
"""

from __future__ import annotations

import math
import re
import sys
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from .plan_canonical import DIGEST_PREFIX, child_path
from .plan_types import (
    EVENT_KINDS,
    PLAN_FORMAT,
    SAMPLE_FIELDS,
    SUPPORTED_VERSIONS,
    Event,
    PlanError,
    RobotSpec,
    Segment,
    Turn,
)

TOP_REQUIRED = (
    "format",
    "version",
    "digest",
    "duration",
    "robots",
    "leaders",
    "assignments",
    "events",
)
TOP_OPTIONAL = ("spins", "meta")
ROBOT_KEYS = ("model", "length", "width", "v_max", "w_max", "a_max", "alpha_max", "start")
LEADER_KEYS = ("id", "samples")
LEADER_OPTIONAL = ("anchor",)
"""Version 2: `anchor`, the distance behind the leader (m) from which its slots' distances
along their own tracks are measured (default 0)."""
SEGMENT_KEYS = ("t0", "t1", "leader", "offset_from", "offset_to")
TURN_KEYS = ("t0", "t1", "angle")
EVENT_REQUIRED = ("t", "kind", "line", "roles")
EVENT_OPTIONAL = ("t_end", "group", "text", "source")

MAX_DURATION_S = 86400.0
"""The longest plan, a day (the compiler makes none of more than an hour, C248): a runtime
prepares its stop lanes for the whole show, and 1e300 s is a typo, not a show."""
MAX_SAMPLE_STEP_S = 0.1
"""Leaders are sampled at 10 Hz or faster while they move (a resting leader may skip)."""
ROUNDING_TOL = 1e-9
"""Slack where values must be equal (times, arc lengths at rest, zero speeds): the canonical
form rounds every float to 1e-9."""
LENGTH_TOL_M = 1e-6
"""Slack on the consistency of a leader's positions with its arc length."""
ANGLE_TOL_RAD = 1e-6
"""Slack on the consistency of a leader's headings with its curvature."""
CURVATURE_SLACK = 1.5
"""How much more a heading may turn between samples than the sampled curvatures say: room
for a curvature profile that bulges between two samples, none for a turn on the spot."""
MAX_HEADING_STEP_RAD = math.pi / 2
"""Largest heading change between two samples (beyond it the unwrapping is ambiguous)."""

_ROLE_RE = re.compile(r"^[^\s,;:]+$")
_DIGEST_RE = re.compile(r"^sha256:[0-9a-f]{64}$")
_JSON_TYPES = (
    (bool, "a boolean"),
    (int, "a number"),
    (float, "a number"),
    (str, "a string"),
    (list, "an array"),
    (dict, "an object"),
    (type(None), "null"),
)


def _kind(value: Any) -> str:
    for cls, name in _JSON_TYPES:
        if isinstance(value, cls):
            return name
    return type(value).__name__


def _fail(path: str, message: str) -> PlanError:
    return PlanError(message, path)


def expect_object(
    value: Any, path: str, required: Sequence[str], optional: Sequence[str] = ()
) -> Dict[str, Any]:
    """`value` as a dict with all `required` keys and no key outside required + optional."""
    if not isinstance(value, dict):
        raise _fail(path, "expected an object, got {}".format(_kind(value)))
    for key in required:
        if key not in value:
            raise _fail(path, "missing key '{}'".format(key))
    allowed = set(required) | set(optional)
    for key in value:
        if key not in allowed:
            raise _fail(
                path, "unknown key '{}' (expected {})".format(key, ", ".join(sorted(allowed)))
            )
    return value


def expect_number(
    value: Any,
    path: str,
    minimum: Optional[float] = None,
    positive: bool = False,
    maximum: Optional[float] = None,
) -> float:
    """`value` as a float; `minimum` and `maximum` inclusive, `positive` meaning strictly
    above 0."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _fail(path, "expected a number, got {}".format(_kind(value)))
    x = float(value)
    if positive and not x > 0.0:
        raise _fail(path, "must be positive, got {!r}".format(value))
    if minimum is not None and x < minimum:
        raise _fail(path, "must be at least {!r}, got {!r}".format(minimum, value))
    if maximum is not None and x > maximum:
        raise _fail(path, "must be at most {!r}, got {!r}".format(maximum, value))
    return x


def expect_int(value: Any, path: str, minimum: int) -> int:
    """`value` as an int of at least `minimum` (a JSON integer, not 1.0)."""
    if isinstance(value, bool) or not isinstance(value, int):
        got = repr(value) if isinstance(value, float) else _kind(value)
        raise _fail(path, "expected an integer, got {}".format(got))
    if value < minimum:
        raise _fail(path, "must be at least {}, got {}".format(minimum, value))
    return value


def expect_string(value: Any, path: str) -> str:
    """`value` as a non-empty str."""
    if not isinstance(value, str):
        raise _fail(path, "expected a string, got {}".format(_kind(value)))
    if not value:
        raise _fail(path, "must not be empty")
    return value


def expect_array(value: Any, path: str, min_len: int = 0) -> List[Any]:
    """`value` as a list of at least `min_len` items."""
    if not isinstance(value, list):
        raise _fail(path, "expected an array, got {}".format(_kind(value)))
    if len(value) < min_len:
        raise _fail(
            path,
            "expected at least {} item{}, got {}".format(
                min_len, "" if min_len == 1 else "s", len(value)
            ),
        )
    return value


def expect_numbers(value: Any, path: str, count: int) -> Tuple[float, ...]:
    """`value` as a tuple of exactly `count` floats."""
    items = expect_array(value, path)
    if len(items) != count:
        raise _fail(
            path,
            "expected {} numbers, got {} item{}".format(
                count, len(items), "" if len(items) == 1 else "s"
            ),
        )
    return tuple(expect_number(x, child_path(path, i)) for i, x in enumerate(items))


def check_header(doc: Any) -> int:
    """Check format, version and digest form before anything else; return the version.

    These come first because a plan of another version may differ in every other respect,
    and the person reading the error must learn that before a list of structural complaints.
    """
    if not isinstance(doc, dict):
        raise PlanError("a plan must be a JSON object, got {}".format(_kind(doc)))
    if "format" not in doc:
        raise PlanError(
            "not a choreo plan: it has no 'format' key (expected \"{}\")".format(PLAN_FORMAT)
        )
    if doc["format"] != PLAN_FORMAT:
        raise PlanError(
            "not a choreo plan: format is {!r}, expected {!r}".format(doc["format"], PLAN_FORMAT)
        )
    if "version" not in doc:
        raise _fail("", "missing key 'version'")
    version = expect_int(doc["version"], "version", -sys.maxsize)
    if version not in SUPPORTED_VERSIONS:
        raise PlanError(
            "plan version {} is not supported by this choreo_runtime (supports {}); compile "
            "the scenario with the choreo that matches this runtime, or update choreo_runtime "
            "here".format(version, ", ".join(str(v) for v in SUPPORTED_VERSIONS))
        )
    if "digest" not in doc:
        raise PlanError("the plan has no 'digest': it was not sealed (seal_plan) — recompile it")
    digest = doc["digest"]
    if not isinstance(digest, str) or not _DIGEST_RE.match(digest):
        raise _fail(
            "digest",
            'expected "{}" followed by 64 lowercase hex digits, got {!r}'.format(
                DIGEST_PREFIX, digest
            ),
        )
    return version


class ValidatedPlan:
    """The typed content of a structurally valid plan document."""

    def __init__(self) -> None:
        self.duration_s = 0.0
        self.robots: Dict[str, RobotSpec] = {}
        self.leaders: List[Tuple[str, np.ndarray, float]] = []
        self.assignments: Dict[str, Tuple[Segment, ...]] = {}
        self.spins: Dict[str, Tuple[Turn, ...]] = {}
        self.events: Tuple[Event, ...] = ()


def validate_structure(doc: Dict[str, Any]) -> ValidatedPlan:
    """Check everything that needs no evaluation; return the content as typed records."""
    expect_object(doc, "", TOP_REQUIRED, TOP_OPTIONAL)
    out = ValidatedPlan()
    out.duration_s = expect_number(doc["duration"], "duration", minimum=0.0, maximum=MAX_DURATION_S)
    out.robots = _robots(doc["robots"])
    out.leaders = _leaders(doc["leaders"], out.duration_s, int(doc["version"]))
    leader_ids = [leader_id for leader_id, _, _ in out.leaders]
    out.assignments = _assignments(doc["assignments"], out.robots, leader_ids, out.duration_s)
    out.spins = _spins(doc.get("spins", {}), out.robots, out.duration_s)
    out.events = _events(doc["events"], out.robots, out.duration_s)
    if "meta" in doc and not isinstance(doc["meta"], dict):
        raise _fail("meta", "expected an object, got {}".format(_kind(doc["meta"])))
    return out


def known_list(names: Sequence[str]) -> str:
    """'A, B, C' for messages about unknown names."""
    return ", ".join(names) if names else "none"


def _role_key(role: str, path: str) -> None:
    if not _ROLE_RE.match(role):
        raise _fail(
            path,
            "role name {!r} must be non-empty without spaces, commas, semicolons or colons".format(
                role
            ),
        )


def _robots(value: Any) -> Dict[str, RobotSpec]:
    robots = {}
    if not isinstance(value, dict):
        raise _fail("robots", "expected an object, got {}".format(_kind(value)))
    if not value:
        raise _fail("robots", "a plan needs at least one robot")
    for role, spec in value.items():
        path = child_path("robots", role)
        _role_key(role, path)
        expect_object(spec, path, ROBOT_KEYS)
        start = expect_numbers(spec["start"], child_path(path, "start"), 3)
        robots[role] = RobotSpec(
            role=role,
            model=expect_string(spec["model"], child_path(path, "model")),
            length_m=expect_number(spec["length"], child_path(path, "length"), positive=True),
            width_m=expect_number(spec["width"], child_path(path, "width"), positive=True),
            v_max_m_s=expect_number(spec["v_max"], child_path(path, "v_max"), positive=True),
            w_max_rad_s=expect_number(spec["w_max"], child_path(path, "w_max"), positive=True),
            a_max_m_s2=expect_number(spec["a_max"], child_path(path, "a_max"), positive=True),
            alpha_max_rad_s2=expect_number(
                spec["alpha_max"], child_path(path, "alpha_max"), positive=True
            ),
            start_pose=(start[0], start[1], start[2]),
        )
    return robots


def _leaders(value: Any, duration_s: float, version: int) -> List[Tuple[str, np.ndarray, float]]:
    items = expect_array(value, "leaders", min_len=1)
    leaders: List[Tuple[str, np.ndarray, float]] = []
    seen = set()
    for i, item in enumerate(items):
        path = child_path("leaders", i)
        expect_object(item, path, LEADER_KEYS, LEADER_OPTIONAL if version >= 2 else ())
        leader_id = expect_string(item["id"], child_path(path, "id"))
        if leader_id in seen:
            raise _fail(child_path(path, "id"), "duplicate leader id {!r}".format(leader_id))
        seen.add(leader_id)
        samples = _samples(item["samples"], child_path(path, "samples"), duration_s)
        if i == 0:
            _check_origin(samples, child_path(child_path(path, "samples"), 0))
        anchor = 0.0
        if "anchor" in item:
            anchor = expect_number(item["anchor"], child_path(path, "anchor"))
        leaders.append((leader_id, samples, anchor))
    return leaders


def _samples(value: Any, path: str, duration_s: float) -> np.ndarray:
    rows = expect_array(value, path, min_len=1)
    width = len(SAMPLE_FIELDS)
    for k, row in enumerate(rows):
        if not isinstance(row, list) or len(row) != width:
            raise _fail(
                child_path(path, k),
                "a sample is [{}] ({} numbers), got {}".format(
                    ", ".join(SAMPLE_FIELDS),
                    width,
                    "{} items".format(len(row)) if isinstance(row, list) else _kind(row),
                ),
            )
        for j, x in enumerate(row):
            if isinstance(x, bool) or not isinstance(x, (int, float)):
                raise _fail(
                    child_path(child_path(path, k), j),
                    "{} must be a number, got {}".format(SAMPLE_FIELDS[j], _kind(x)),
                )
    a = np.array(rows, dtype=float)
    t, x, y, theta, v, omega, s, kappa = (a[:, j] for j in range(width))

    def at(k: int, field: str) -> str:
        return child_path(child_path(path, k), SAMPLE_FIELDS.index(field))

    def first(mask: np.ndarray) -> Optional[int]:
        hits = np.flatnonzero(mask)
        return int(hits[0]) if len(hits) else None

    k = first((t < 0.0) | (t > duration_s + ROUNDING_TOL))
    if k is not None:
        raise _fail(
            at(k, "t"),
            "sample time {!r} s is outside the plan [0, {!r}] s".format(t[k], duration_s),
        )
    dt = np.diff(t)
    k = first(dt <= 0.0)
    if k is not None:
        raise _fail(
            at(k + 1, "t"),
            "sample times must increase strictly ({!r} s after {!r} s)".format(t[k + 1], t[k]),
        )
    k = first(v < 0.0)
    if k is not None:
        raise _fail(at(k, "v"), "a leader never drives backwards (v = {!r})".format(v[k]))
    if abs(s[0]) > ROUNDING_TOL:
        raise _fail(
            at(0, "s"), "arc length starts at 0 at a leader's first sample, got {!r}".format(s[0])
        )
    ds = np.diff(s)
    k = first(ds < 0.0)
    if k is not None:
        raise _fail(
            at(k + 1, "s"), "arc length must not decrease ({!r} after {!r})".format(s[k + 1], s[k])
        )
    k = first(np.abs(omega - v * kappa) > ANGLE_TOL_RAD * (1.0 + np.abs(omega)))
    if k is not None:
        raise _fail(
            at(k, "omega"),
            "omega must equal v·kappa ({!r} ≠ {!r}·{!r})".format(omega[k], v[k], kappa[k]),
        )
    resting = (ds <= ROUNDING_TOL) & (v[:-1] <= ROUNDING_TOL) & (v[1:] <= ROUNDING_TOL)
    k = first((dt > MAX_SAMPLE_STEP_S + 1e-6) & ~resting)
    if k is not None:
        raise _fail(
            at(k + 1, "t"),
            "samples {:.9g} s apart while the leader moves; sample at 10 Hz or faster".format(
                dt[k]
            ),
        )
    chord = np.hypot(np.diff(x), np.diff(y))
    k = first(chord > ds * (1.0 + LENGTH_TOL_M) + LENGTH_TOL_M)
    if k is not None:
        raise _fail(
            child_path(path, k + 1),
            "the leader moves {:.6g} m from the previous sample "
            "but its arc length s grows by only {:.6g} m".format(chord[k], ds[k]),
        )
    dtheta = np.angle(np.exp(1j * np.diff(theta)))
    k = first(np.abs(dtheta) > MAX_HEADING_STEP_RAD)
    if k is not None:
        raise _fail(
            at(k + 1, "theta"),
            "the heading jumps {:.6g} rad from the previous sample; sample more densely".format(
                dtheta[k]
            ),
        )
    kappa_bound = np.maximum(np.abs(kappa[:-1]), np.abs(kappa[1:]))
    k = first(np.abs(dtheta) > CURVATURE_SLACK * kappa_bound * ds + ANGLE_TOL_RAD)
    if k is not None:
        raise _fail(
            at(k + 1, "theta"),
            "the heading turns {:.6g} rad over {:.6g} m of path, more "
            "than its curvature allows; a leader never turns on the "
            "spot (check theta, s and kappa)".format(dtheta[k], ds[k]),
        )
    k = first((ds == 0.0) & (np.abs(np.diff(kappa)) > ANGLE_TOL_RAD))
    if k is not None:
        raise _fail(
            at(k + 1, "kappa"),
            "the curvature changes while the leader stands still (same s as the previous sample)",
        )
    a.flags.writeable = False
    return a


def _check_origin(samples: np.ndarray, path: str) -> None:
    x, y, theta = samples[0, 1:4]
    if max(abs(x), abs(y), abs(theta)) > ROUNDING_TOL:
        raise _fail(
            path,
            "the first leader starts at the origin heading +x: expected x = y = "
            "theta = 0, got ({!r}, {!r}, {!r})".format(x, y, theta),
        )


def _check_times(t0: float, t1: float, path: str, duration_s: float, strict: bool) -> None:
    if t0 < 0.0:
        raise _fail(child_path(path, "t0"), "must be at least 0, got {!r}".format(t0))
    if t1 < t0 or (strict and t1 == t0):
        raise _fail(
            child_path(path, "t1"),
            "must be {} t0 ({!r}), got {!r}".format("after" if strict else "at or after", t0, t1),
        )
    if t1 > duration_s + ROUNDING_TOL:
        raise _fail(
            child_path(path, "t1"), "{!r} s is after the plan's end ({!r} s)".format(t1, duration_s)
        )


def _per_role(
    value: Any, path: str, robots: Dict[str, RobotSpec], every_role: bool
) -> Dict[str, List[Any]]:
    if not isinstance(value, dict):
        raise _fail(path, "expected an object, got {}".format(_kind(value)))
    for role in value:
        if role not in robots:
            raise _fail(
                child_path(path, role),
                "unknown role {!r} (known: {})".format(role, known_list(list(robots))),
            )
    if every_role:
        for role in robots:
            if role not in value:
                raise _fail(path, "missing role '{}': every robot needs its segments".format(role))
    return {
        role: expect_array(items, child_path(path, role), min_len=1 if every_role else 0)
        for role, items in value.items()
    }


def _window(
    item: Any,
    path: str,
    keys: Any,
    previous_end: Optional[float],
    duration_s: float,
    noun: str,
    strict: bool,
) -> Tuple[float, float]:
    """An entry of a per-role time track: its object shape, [t0, t1], and its order."""
    expect_object(item, path, keys)
    t0 = expect_number(item["t0"], child_path(path, "t0"))
    t1 = expect_number(item["t1"], child_path(path, "t1"))
    _check_times(t0, t1, path, duration_s, strict=strict)
    if previous_end is not None and t0 < previous_end:
        raise _fail(
            child_path(path, "t0"),
            "{} must be in time order without overlap: starts at {!r} s before the "
            "previous one ends ({!r} s)".format(noun, t0, previous_end),
        )
    return t0, t1


def _assignments(
    value: Any, robots: Dict[str, RobotSpec], leader_ids: List[str], duration_s: float
) -> Dict[str, Tuple[Segment, ...]]:
    out = {}
    for role, items in _per_role(value, "assignments", robots, every_role=True).items():
        segments: List[Segment] = []
        for i, item in enumerate(items):
            path = child_path(child_path("assignments", role), i)
            previous_end = segments[-1].t1_s if segments else None
            t0, t1 = _window(item, path, SEGMENT_KEYS, previous_end, duration_s, "segments", False)
            leader = expect_string(item["leader"], child_path(path, "leader"))
            if leader not in leader_ids:
                raise _fail(
                    child_path(path, "leader"),
                    "unknown leader {!r} (known: {})".format(leader, known_list(leader_ids)),
                )
            offset_from = expect_numbers(item["offset_from"], child_path(path, "offset_from"), 2)
            offset_to = expect_numbers(item["offset_to"], child_path(path, "offset_to"), 2)
            segments.append(
                Segment(
                    t0, t1, leader, (offset_from[0], offset_from[1]), (offset_to[0], offset_to[1])
                )
            )
        out[role] = tuple(segments)
    return out


def _spins(
    value: Any, robots: Dict[str, RobotSpec], duration_s: float
) -> Dict[str, Tuple[Turn, ...]]:
    out = {}
    for role, items in _per_role(value, "spins", robots, every_role=False).items():
        turns: List[Turn] = []
        for i, item in enumerate(items):
            path = child_path(child_path("spins", role), i)
            previous_end = turns[-1].t1_s if turns else None
            t0, t1 = _window(item, path, TURN_KEYS, previous_end, duration_s, "turns", True)
            angle = expect_number(item["angle"], child_path(path, "angle"))
            turns.append(Turn(t0, t1, angle))
        out[role] = tuple(turns)
    return out


def _events(value: Any, robots: Dict[str, RobotSpec], duration_s: float) -> Tuple[Event, ...]:
    items = expect_array(value, "events")
    events: List[Event] = []
    for i, item in enumerate(items):
        path = child_path("events", i)
        expect_object(item, path, EVENT_REQUIRED, EVENT_OPTIONAL)
        t = expect_number(item["t"], child_path(path, "t"), minimum=0.0)
        t_end = expect_number(item.get("t_end", t), child_path(path, "t_end"))
        if t_end < t:
            raise _fail(
                child_path(path, "t_end"), "must be at or after t ({!r}), got {!r}".format(t, t_end)
            )
        if t_end > duration_s + ROUNDING_TOL:
            raise _fail(
                child_path(path, "t_end" if "t_end" in item else "t"),
                "{!r} s is after the plan's end ({!r} s)".format(t_end, duration_s),
            )
        if events and t < events[-1].t_s:
            raise _fail(
                child_path(path, "t"),
                "events must be in time order ({!r} s after {!r} s)".format(t, events[-1].t_s),
            )
        kind = expect_string(item["kind"], child_path(path, "kind"))
        if kind not in EVENT_KINDS:
            raise _fail(
                child_path(path, "kind"),
                "unknown event kind {!r} (known: {})".format(kind, known_list(list(EVENT_KINDS))),
            )
        line = expect_int(item["line"], child_path(path, "line"), 1)
        role_items = expect_array(item["roles"], child_path(path, "roles"), min_len=1)
        roles = []
        for j, role in enumerate(role_items):
            role_path = child_path(child_path(path, "roles"), j)
            if expect_string(role, role_path) not in robots:
                raise _fail(
                    role_path,
                    "unknown role {!r} (known: {})".format(role, known_list(list(robots))),
                )
            if role in roles:
                raise _fail(role_path, "role {!r} is listed twice".format(role))
            roles.append(role)
        text = None
        if kind == "say":
            if "text" not in item:
                raise _fail(path, "a say event needs its 'text'")
            text = expect_string(item["text"], child_path(path, "text"))
        elif "text" in item:
            raise _fail(child_path(path, "text"), "only say events carry text")
        group = _optional_string(item, "group", path)
        source = _optional_string(item, "source", path)
        events.append(Event(t, t_end, kind, line, tuple(roles), group, text, source))
    return tuple(events)


def _optional_string(item: Dict[str, Any], key: str, path: str) -> Optional[str]:
    if item.get(key) is None:
        return None
    return expect_string(item[key], child_path(path, key))
