"""The robot model catalogue (design §3): footprints and limits of every robot a show can use."""

from __future__ import annotations

import math
from dataclasses import dataclass

DEFAULT_MODEL = "sim2d"
DEFAULT_A_MAX_M_S2 = 1.0
DEFAULT_ALPHA_MAX_RAD_S2 = 2.0
LEADER_W_MAX_RAD_S = math.pi / 2  # thesis §4.2: the formation may not turn faster
CRUISE_FRACTION = 0.7  # thesis §4.1: the leader drives at 70 % of the slowest v_max
MIN_SPEED_M_S = 0.01  # the slowest cruise speed: slower stands still to the eye (C249)
STOP_DISTANCE_M = 0.55  # thesis §5.2: an obstacle closer than this stops the robot


@dataclass(frozen=True)
class RobotModel:
    """A robot model: its rectangular footprint (centred on base_link) and its limits."""

    name: str
    length_m: float
    width_m: float
    v_max_m_s: float
    w_max_rad_s: float = math.pi
    a_max_m_s2: float = DEFAULT_A_MAX_M_S2
    alpha_max_rad_s2: float = DEFAULT_ALPHA_MAX_RAD_S2

    @property
    def spin_radius_m(self) -> float:
        """Half the footprint's diagonal: the circle the robot sweeps turning on the spot."""
        return math.hypot(self.length_m, self.width_m) / 2

    def plan_entry(self) -> dict[str, float | str]:
        """The robot's entry in a plan's `robots` (docs/plan-format.md), without its `start`."""
        return {
            "model": self.name,
            "length": self.length_m,
            "width": self.width_m,
            "v_max": self.v_max_m_s,
            "w_max": self.w_max_rad_s,
            "a_max": self.a_max_m_s2,
            "alpha_max": self.alpha_max_rad_s2,
        }


CATALOGUE: dict[str, RobotModel] = {
    m.name: m
    for m in (
        RobotModel("husky", 0.99, 0.67, 1.0),
        RobotModel("tradr", 0.73, 0.60, 0.5),
        RobotModel("sim2d", 1.2, 0.6, 1.0),
    )
}


def cruise_speed_m_s(models: list[RobotModel]) -> float:
    """The default cruise speed of a formation: 0.7 x its slowest member's v_max."""
    return CRUISE_FRACTION * min(m.v_max_m_s for m in models)


def halved_omega(omega_rad_s: float, radius_m: float, cruise_m_s: float) -> float:
    """The thesis's rule: halve ω until ω·|r| is at most the cruise speed (and ω ≤ π/2)."""
    omega = omega_rad_s
    while omega > 0.0 and (
        omega * abs(radius_m) > cruise_m_s + 1e-12 or omega > LEADER_W_MAX_RAD_S
    ):
        omega /= 2.0
    return omega
