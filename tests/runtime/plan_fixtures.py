"""Hand-made plans for the plan evaluator's tests: small builders, exact geometry.

A leader is built from a path (pieces of constant or linearly changing curvature: lines, arcs,
clothoids) and a speed profile (s and v over time); both are integrated finely here, then
sampled like a compiler would, so tests can compare the evaluator with the exact answer.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

# (length_m, kappa_start, kappa_end): curvature changes linearly along the piece.
Piece = tuple[float, float, float]
SpeedProfile = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]

SIM2D = {
    "model": "sim2d",
    "length": 1.2,
    "width": 0.6,
    "v_max": 1.0,
    "w_max": math.pi,
    "a_max": 1.0,
    "alpha_max": 2.0,
}


def constant_speed(v_m_s: float, t_start_s: float = 0.0) -> SpeedProfile:
    """Rest until t_start_s, then v_m_s forever (a jump in speed: fine for geometry tests)."""

    def profile(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        moving = t >= t_start_s
        return np.where(moving, v_m_s * (t - t_start_s), 0.0), np.where(moving, v_m_s, 0.0)

    return profile


def trapezoid_speed(
    distance_m: float, v_m_s: float, a_m_s2: float, t_start_s: float = 0.0
) -> SpeedProfile:
    """From rest at t_start_s: accelerate at a, cruise at v, brake at a, stop after distance."""
    t_ramp = v_m_s / a_m_s2
    d_ramp = 0.5 * a_m_s2 * t_ramp * t_ramp
    assert 2 * d_ramp <= distance_m, "trapezoid too short for its cruise speed"
    t_cruise = (distance_m - 2 * d_ramp) / v_m_s
    t_total = 2 * t_ramp + t_cruise

    def profile(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        tau = np.clip(t - t_start_s, 0.0, t_total)
        up = np.minimum(tau, t_ramp)
        cruise = np.clip(tau - t_ramp, 0.0, t_cruise)
        down = np.clip(tau - t_ramp - t_cruise, 0.0, t_ramp)
        s = 0.5 * a_m_s2 * up**2 + v_m_s * cruise + v_m_s * down - 0.5 * a_m_s2 * down**2
        v = np.where(
            tau < t_ramp,
            a_m_s2 * tau,
            np.where(tau < t_ramp + t_cruise, v_m_s, v_m_s - a_m_s2 * down),
        )
        v = np.where((t - t_start_s <= 0.0) | (t - t_start_s >= t_total), 0.0, v)
        return s, v

    return profile


def chained(*profiles: SpeedProfile) -> SpeedProfile:
    """Drive one profile after another (each starts from rest where the previous stopped)."""

    def profile(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s = np.zeros_like(t)
        v = np.zeros_like(t)
        for p in profiles:
            ps, pv = p(t)
            s, v = s + ps, v + pv
        return s, v

    return profile


class ExactPath:
    """A path of curvature pieces from a start pose, with x, y, theta, kappa at any s."""

    def __init__(
        self,
        pieces: Sequence[Piece],
        pose: tuple[float, float, float] = (0, 0, 0),
        tail_m: float = 40.0,
        step_m: float = 1e-4,
    ) -> None:
        pieces = [*pieces, (tail_m, 0.0, 0.0)]
        lengths = np.array([p[0] for p in pieces])
        self.knots = np.concatenate([[0.0], np.cumsum(lengths)])
        self.kappa0 = np.array([p[1] for p in pieces])
        self.kappa1 = np.array([p[2] for p in pieces])
        self.theta_at_knot = np.concatenate(
            [[pose[2]], pose[2] + np.cumsum(0.5 * (self.kappa0 + self.kappa1) * lengths)]
        )
        # Positions by midpoint integration on a fine grid: error ~ step² · kappa, below 1e-8 m.
        total = self.knots[-1]
        n = math.ceil(total / step_m)
        self.grid = np.linspace(0.0, total, n + 1)
        mid = 0.5 * (self.grid[1:] + self.grid[:-1])
        theta_mid = self.theta(mid)
        h = np.diff(self.grid)
        self.gx = pose[0] + np.concatenate([[0.0], np.cumsum(h * np.cos(theta_mid))])
        self.gy = pose[1] + np.concatenate([[0.0], np.cumsum(h * np.sin(theta_mid))])

    def _piece(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        i = np.clip(np.searchsorted(self.knots, s, side="right") - 1, 0, len(self.kappa0) - 1)
        return i, s - self.knots[i]

    def kappa(self, s: np.ndarray) -> np.ndarray:
        i, u = self._piece(np.asarray(s, dtype=float))
        length = self.knots[i + 1] - self.knots[i]
        return self.kappa0[i] + (self.kappa1[i] - self.kappa0[i]) * u / length

    def theta(self, s: np.ndarray) -> np.ndarray:
        i, u = self._piece(np.asarray(s, dtype=float))
        length = self.knots[i + 1] - self.knots[i]
        slope = (self.kappa1[i] - self.kappa0[i]) / length
        return self.theta_at_knot[i] + self.kappa0[i] * u + 0.5 * slope * u * u

    def point(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s = np.asarray(s, dtype=float)
        # The fine grid is dense enough that interpolating along a chord stays within 1e-9 m.
        return np.interp(s, self.grid, self.gx), np.interp(s, self.grid, self.gy)


def sample_leader(
    path: ExactPath,
    speed: SpeedProfile,
    duration_s: float,
    rate_hz: float = 10.0,
    t_from_s: float = 0.0,
) -> list[list[float]]:
    """Samples [t, x, y, theta, v, omega, s, kappa] at rate_hz over [t_from_s, duration_s]."""
    n = round((duration_s - t_from_s) * rate_hz)
    t = np.linspace(t_from_s, duration_s, n + 1)
    s, v = speed(t)
    assert s[-1] <= path.knots[-1], "the exact path is shorter than the leader drives"
    x, y = path.point(s)
    theta = path.theta(s)
    kappa = path.kappa(s)
    return np.stack([t, x, y, theta, v, v * kappa, s, kappa], axis=1).tolist()


def straight(pose: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> ExactPath:
    """A straight path from `pose` (the origin along +x by default)."""
    return ExactPath([], pose)


def arc(radius_m: float, length_m: float = 40.0) -> ExactPath:
    """A circular arc from the origin heading +x, centre at (0, radius_m) (left if positive)."""
    return ExactPath([(length_m, 1.0 / radius_m, 1.0 / radius_m)], tail_m=1.0)


def corner(radius_m: float = 1.5, ramp_m: float = 1.0, lead_m: float = 2.0) -> ExactPath:
    """Straight, clothoid ramp up, arc, ramp down, straight: a 90° left corner."""
    kappa = 1.0 / radius_m
    arc_angle = math.pi / 2 - kappa * ramp_m  # each ramp turns kappa·ramp/2
    assert arc_angle > 0
    return ExactPath(
        [
            (lead_m, 0.0, 0.0),
            (ramp_m, 0.0, kappa),
            (arc_angle / kappa, kappa, kappa),
            (ramp_m, kappa, 0.0),
        ]
    )


def segment(
    t0: float,
    t1: float,
    offset_from: Sequence[float],
    offset_to: Sequence[float] | None = None,
    leader: str = "L0",
) -> dict:
    """One assignment segment (constant offset unless offset_to is given)."""
    return {
        "t0": t0,
        "t1": t1,
        "leader": leader,
        "offset_from": list(offset_from),
        "offset_to": list(offset_to if offset_to is not None else offset_from),
    }


def plan_content(
    leaders: dict[str, list[list[float]]],
    assignments: dict[str, list[dict]],
    duration_s: float,
    spins: dict | None = None,
    events: list[dict] | None = None,
) -> dict:
    """Unsealed plan content: sim2d robots for every role, start poses left to seal_plan."""
    content = {
        "duration": duration_s,
        "robots": {role: dict(SIM2D) for role in assignments},
        "leaders": [
            {"id": leader_id, "samples": samples} for leader_id, samples in leaders.items()
        ],
        "assignments": assignments,
        "events": events or [],
    }
    if spins is not None:
        content["spins"] = spins
    return content


def single_leader_content(
    path: ExactPath,
    speed: SpeedProfile,
    duration_s: float,
    offsets: dict[str, Sequence[float]],
    rate_hz: float = 10.0,
) -> dict:
    """One leader, every role at a constant offset over the whole plan."""
    return plan_content(
        {"L0": sample_leader(path, speed, duration_s, rate_hz)},
        {role: [segment(0.0, duration_s, offset)] for role, offset in offsets.items()},
        duration_s,
    )


def small_content() -> dict:
    """Two robots side by side driving 2 m straight, with a move and a say event."""
    content = single_leader_content(
        straight(), trapezoid_speed(2.0, 0.5, 0.5), 6.0, {"R1": (0.5, 0.5), "R2": (0.5, -0.5)}
    )
    content["events"] = [
        {
            "t": 0.0,
            "t_end": 5.0,
            "kind": "move",
            "line": 3,
            "roles": ["R1", "R2"],
            "source": "move 2 0",
        },
        {"t": 5.0, "kind": "say", "line": 4, "roles": ["R2"], "text": "Dobrý den, světe"},
    ]
    return content
