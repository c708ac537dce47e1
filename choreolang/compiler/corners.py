"""Corner radii that keep real footprints clear (the smooth leader's corners, docs/language.md §7).

A corner of design radius r is a lone turn shape of `paths` (ramp up, arc, ramp down). A
robot at lateral offset d drives it on its own offset track, and its distance behind the
leader, Δs, is measured along that track (own-track slots): two robots of one column keep
their gap along their common track. Their footprints still close in, because the rectangles
sit on a chord and rotate against each other; and a robot that turns swings its rear corners
to the outside of the turn. Both are measured here on the corner itself, with the verifier's
footprint geometry, and the radius is searched for at which they stay clear.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import lru_cache

import numpy as np

from choreolang.compiler import paths as geo
from choreolang.models import RobotModel
from choreolang.verify.footprint import Array, box_corners, box_distance

RESERVE_M = 0.02
"""Clearance kept beyond the margin: the shapes the layout fits differ a little from a lone
corner (ramps sharpened by short legs, the verifier's sampling)."""
MAX_RADIUS_M = 12.0
"""No corner is made wider than this for its footprints' sake."""
_STEP_M = 0.01
_RADIUS_TOL_M = 0.005


@lru_cache(maxsize=4096)
def _corner(radius_m: float, angle_rad: float, ramp_ratio: float, lead_m: float) -> geo.Path:
    """A lone corner (ramp, arc, ramp) with `lead_m` of straight before and after it."""
    shape = geo.chunk_pieces([geo.corner_chunk(radius_m, angle_rad, ramp_ratio)])
    return geo.Path(
        (0.0, 0.0, 0.0), [geo.Piece(lead_m, 0.0, 0.0), *shape, geo.Piece(lead_m, 0.0, 0.0)]
    )


def _track(path: geo.Path, d: float) -> tuple[Array, Array, Array, Array, Array]:
    """Leader arc lengths s and the offset track at d: its own arc length σ(s), x, y, heading."""
    s = np.linspace(0.0, path.length_m, max(math.ceil(path.length_m / _STEP_M), 2) + 1)
    x, y, th, _, _ = path.evaluate(s)
    tx, ty = x - d * np.sin(th), y + d * np.cos(th)
    sigma = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(tx), np.diff(ty)))])
    return s, sigma, tx, ty, th


def track_poses(path: geo.Path, ds: float, d: float, lam: Array) -> tuple[Array, ...]:
    """(x, y, cos θ, sin θ) of an own-track slot (Δs, d) when the leader is at arc lengths
    `lam`: on the offset track at d, Δs (along that track) behind the point abeam the leader."""
    s, sigma, tx, ty, th = _track(path, d)
    at = np.interp(lam, s, sigma) - ds
    h = np.interp(at, sigma, th)
    return np.interp(at, sigma, tx), np.interp(at, sigma, ty), np.cos(h), np.sin(h)


def follower_clearance(
    radius_m: float,
    angle_rad: float,
    ramp_ratio: float,
    front: tuple[float, float, RobotModel],
    behind: tuple[float, float, RobotModel],
) -> float:
    """The smallest footprint distance of two own-track slots (Δs, d, model) through a lone
    corner, from both on its straight lead-in until both are on its lead-out."""
    (ds_a, d_a, ma), (ds_b, d_b, mb) = front, behind
    lead = max(ds_a, ds_b) + max(ma.length_m, mb.length_m) + 1.0
    path = _corner(radius_m, angle_rad, ramp_ratio, lead)
    lam = np.arange(max(ds_a, ds_b), path.length_m, _STEP_M)
    ax, ay, ac, as_ = track_poses(path, ds_a, d_a, lam)
    bx, by, bc, bs = track_poses(path, ds_b, d_b, lam)
    half = np.asarray([ma.length_m, ma.width_m, mb.length_m, mb.width_m]) / 2
    dist = box_distance(ax, ay, ac, as_, half[0], half[1], bx, by, bc, bs, half[2], half[3])
    return float(np.min(dist))


def outward_swing(
    radius_m: float, angle_rad: float, ramp_ratio: float, d: float, model: RobotModel
) -> float:
    """How far a robot at offset d swings beyond its own side on the outside of a lone corner.

    Its outer rear corner comes out first (about (L/2)·sin α before the track has moved the
    robot inwards by ρ(1 − cos α)); the excursion is measured against the line its outer side
    drove along before the corner.
    """
    path = _corner(radius_m, angle_rad, ramp_ratio, model.length_m)
    _, _, tx, ty, th = _track(path, d)
    half = np.asarray([model.length_m, model.width_m]) / 2
    corners = box_corners(tx, ty, np.cos(th), np.sin(th), half[0], half[1])
    side = d - model.width_m / 2 if angle_rad > 0 else d + model.width_m / 2
    lateral = corners[..., 1]
    excursion = side - lateral if angle_rad > 0 else lateral - side
    return max(float(np.max(excursion)), 0.0)


def smallest_radius(clear: Callable[[float], bool], lo_m: float) -> float | None:
    """The smallest radius ≥ lo_m at which `clear` holds (assumed to hold from there on),
    or None when it does not even at MAX_RADIUS_M."""
    if clear(lo_m):
        return lo_m
    if not clear(MAX_RADIUS_M):
        return None
    ok, bad = MAX_RADIUS_M, lo_m
    r = lo_m
    while r < MAX_RADIUS_M:  # a geometric scan first: clearance need not be monotone near lo
        r = min(r * 1.25, MAX_RADIUS_M)
        if clear(r):
            ok = r
            break
        bad = r
    while ok - bad > _RADIUS_TOL_M:
        mid = (ok + bad) / 2
        if clear(mid):
            ok = mid
        else:
            bad = mid
    return ok


@lru_cache(maxsize=1024)
def follower_radius(
    angle_rad: float,
    ramp_ratio: float,
    front: tuple[float, float, RobotModel],
    behind: tuple[float, float, RobotModel],
    clearance_m: float,
    lo_m: float,
) -> float | None:
    """The smallest corner radius ≥ lo_m at which `front` and `behind` keep `clearance_m`."""

    def clear(radius_m: float) -> bool:
        return follower_clearance(radius_m, angle_rad, ramp_ratio, front, behind) >= clearance_m

    return smallest_radius(clear, lo_m)


@lru_cache(maxsize=1024)
def swing_radius(
    angle_rad: float, ramp_ratio: float, d: float, model: RobotModel, share_m: float, lo_m: float
) -> float | None:
    """The smallest corner radius ≥ lo_m at which a robot swings out by at most `share_m`."""

    def clear(radius_m: float) -> bool:
        return outward_swing(radius_m, angle_rad, ramp_ratio, d, model) <= share_m

    return smallest_radius(clear, lo_m)
