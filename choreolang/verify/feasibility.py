"""Feasibility: what each robot's slot asks of it, against the robot's own limits.

Peak slot speed and turn rate come from the plan's exact twists at the samples; peak linear and
angular acceleration from their differences between consecutive samples (`samples` records
them while it samples the fleet). The smooth leader
keeps all four within the limits by construction; the thesis's leader (`--leader thesis`) and
hand-written plans may not, and then this is where it shows.
"""

from __future__ import annotations

from dataclasses import dataclass

from choreolang.verify.samples import Fleet

QUANTITIES = ("speed", "turn_rate", "acceleration", "angular_acceleration")
"""The quantities compared with limits, in report order."""

# Sampled peaks of a plan built to the limit land a hair above it through rounding (the plan
# stores 9 decimals) and, for accelerations, through differencing a smooth profile.
_RELATIVE_TOL = {
    "speed": 1e-3,
    "turn_rate": 1e-3,
    "acceleration": 0.02,
    "angular_acceleration": 0.02,
}
_ABSOLUTE_TOL = 1e-6


@dataclass(frozen=True)
class Peak:
    """One quantity's peak over the show: its value, when it happens, and the robot's limit."""

    quantity: str
    value: float
    t_s: float
    limit: float

    @property
    def exceeded(self) -> bool:
        """Whether the peak is above the limit (beyond rounding)."""
        return self.value > self.limit * (1.0 + _RELATIVE_TOL[self.quantity]) + _ABSOLUTE_TOL

    @property
    def ratio(self) -> float:
        """value / limit."""
        return self.value / self.limit


@dataclass(frozen=True)
class RobotFeasibility:
    """One robot's peaks: speed (m/s), turn rate (rad/s), accelerations (m/s², rad/s²)."""

    role: str
    model: str
    speed: Peak
    turn_rate: Peak
    acceleration: Peak
    angular_acceleration: Peak

    def peak(self, quantity: str) -> Peak:
        """The peak of `quantity` (one of QUANTITIES)."""
        peak: Peak = getattr(self, quantity)
        return peak

    @property
    def exceeded(self) -> tuple[str, ...]:
        """The quantities whose peaks are above the robot's limits."""
        return tuple(q for q in QUANTITIES if self.peak(q).exceeded)


def feasibility(fleet: Fleet) -> tuple[RobotFeasibility, ...]:
    """Every robot's peaks (sampled with the fleet) against its limits."""
    out = []
    for i, role in enumerate(fleet.roles):
        spec = fleet.plan.robots[role]
        limits = (spec.v_max_m_s, spec.w_max_rad_s, spec.a_max_m_s2, spec.alpha_max_rad_s2)
        peaks = [
            Peak(q, float(fleet.peaks[i, k, 0]), float(fleet.peaks[i, k, 1]), limit)
            for k, (q, limit) in enumerate(zip(QUANTITIES, limits, strict=True))
        ]
        out.append(RobotFeasibility(role, spec.model, *peaks))
    return tuple(out)
