"""The plan's vocabulary: its error, its constants and the frozen records it hands out.

Kept apart from the evaluator so that validation, serialisation and evaluation share one set of
names. Everything here is immutable: a `Plan` can be passed between threads and components
without anyone changing it under another's feet.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Tuple

PLAN_FORMAT = "choreo-plan"
"""The value of the plan's `format` key."""

PLAN_VERSION = 2
"""The plan version this choreo_runtime writes (unless the content asks for another it reads)."""

SUPPORTED_VERSIONS = (1, 2)
"""Plan versions this choreo_runtime reads: 1 places slots by the Frenet rule σ = λ − Δs, 2 by
the own-track rule (docs/plan-format.md); everything else is the same in both."""

OWN_TRACK_VERSION = 2
"""The first plan version whose slots keep their gap along their own track."""

SAMPLE_FIELDS = ("t", "x", "y", "theta", "v", "omega", "s", "kappa")
"""The columns of one leader sample, in order (versions 1 and 2)."""

EVENT_KINDS = ("circle", "formation", "move", "newVL", "say", "speed", "spin", "wait")
"""The instruction kinds an event may name (versions 1 and 2)."""


class PlanError(ValueError):
    """A plan that cannot be used, or a question the plan cannot answer.

    `path` is the JSON path of the offending value (e.g. ``robots.R1.v_max``) where there is
    one, otherwise None; the message already starts with it.
    """

    def __init__(self, message: str, path: Optional[str] = None) -> None:
        super().__init__(message if path is None else "{}: {}".format(path or "plan", message))
        self.path = path


@dataclass(frozen=True)
class RobotSpec:
    """One role's robot: its model's footprint and limits, and where its slot starts.

    `start_pose` is (x_m, y_m, theta_rad) in the plan frame at plan time 0.
    """

    role: str
    model: str
    length_m: float
    width_m: float
    v_max_m_s: float
    w_max_rad_s: float
    a_max_m_s2: float
    alpha_max_rad_s2: float
    start_pose: Tuple[float, float, float]


@dataclass(frozen=True)
class Segment:
    """A time span during which a role's slot is placed relative to one leader.

    Offsets are (ds_m, d_m): ds_m metres of the leader's path behind the leader, d_m metres to
    the left of it (negative: right). Over [t0_s, t1_s] the offset morphs from `offset_from`
    to `offset_to` as the leader drives (see docs/plan-format.md).
    """

    t0_s: float
    t1_s: float
    leader: str
    offset_from: Tuple[float, float]
    offset_to: Tuple[float, float]

    @property
    def morphs(self) -> bool:
        """Whether the offset changes during this segment (a formation change)."""
        return self.offset_from != self.offset_to


@dataclass(frozen=True)
class Turn:
    """One on-the-spot turn of a role's slot heading (part of a `spin` or its turn back).

    Over [t0_s, t1_s] the heading offset goes smoothly from the previous turn's `angle_rad`
    (0 before the first turn) to this one's; the slot position does not move meanwhile.
    """

    t0_s: float
    t1_s: float
    angle_rad: float


@dataclass(frozen=True)
class Event:
    """Something the plan does at a time, with the source line of the instruction behind it.

    `roles` are the roles it concerns (for `say`: who speaks). `t_end_s` is the end of the
    instruction (equal to `t_s` for instantaneous ones). `text` is set for `say` only;
    `group` names the group the instruction ran on, `source` is the instruction as written.
    """

    t_s: float
    t_end_s: float
    kind: str
    line: int
    roles: Tuple[str, ...]
    group: Optional[str] = None
    text: Optional[str] = None
    source: Optional[str] = None
