"""Corner radii from footprints (choreolang.compiler.corners): robots one behind the other on
their own tracks, and the swing of a robot's rear beside another formation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from choreo_runtime.plan_eval import ARRAY, track_station

from choreolang.compiler import corners
from choreolang.compiler import paths as geo
from choreolang.models import CATALOGUE
from choreolang.pipeline import check_bytes
from tests.compiler_support import EXAMPLES, compile_scenario

pytestmark = pytest.mark.filterwarnings("error")

HUSKY, TRADR = CATALOGUE["husky"], CATALOGUE["tradr"]
MARGIN = 0.1 + corners.RESERVE_M


@pytest.mark.parametrize(("ds", "d"), [(1.7, 0.0), (1.7, -0.5), (0.9, 0.6)])
def test_track_poses_are_where_the_plan_evaluator_puts_own_track_slots(ds: float, d: float) -> None:
    """The corner model and plan version 2 agree: Δs is measured along the robot's own track."""
    path = geo.Path(
        (0.0, 0.0, 0.0),
        [
            geo.Piece(3.0, 0.0, 0.0),
            *geo.chunk_pieces([geo.Chunk(-1 / 1.5, -math.pi / 2, 1 / (1.5 * 0.75))]),
            geo.Piece(3.0, 0.0, 0.0),
        ],
    )
    lam = np.linspace(ds + 0.1, path.length_m - 0.1, 60)

    def heading_at(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        _, _, theta, kappa, _ = path.evaluate(s)
        return theta, kappa

    sigma = track_station(ARRAY, heading_at, lam, heading_at(lam)[0], ds, d)
    px, py, theta, _, _ = path.evaluate(sigma)
    x, y, c, s = corners.track_poses(path, ds, d, lam)
    assert np.allclose(x, px - d * np.sin(theta), atol=2e-4)
    assert np.allclose(y, py + d * np.cos(theta), atol=2e-4)
    assert np.allclose(np.arctan2(s, c), np.arctan2(np.sin(theta), np.cos(theta)), atol=2e-3)


def test_a_wide_corner_keeps_the_straight_gap_and_a_tight_one_closes_it() -> None:
    front, behind = (0.5, 0.0, HUSKY), (1.7, 0.0, TRADR)
    straight = 1.2 - (HUSKY.length_m + TRADR.length_m) / 2
    wide = corners.follower_clearance(200.0, math.pi / 2, 0.5, front, behind)
    assert wide == pytest.approx(straight, abs=2e-3)
    tight = corners.follower_clearance(0.5, math.pi / 2, 0.5, front, behind)
    assert tight < 0.0  # the rectangles rotate against each other: they overlap


@pytest.mark.parametrize("angle_deg", [45.0, -90.0, 135.0])
@pytest.mark.parametrize("d", [0.0, 0.5, -0.5])
def test_the_follower_radius_is_the_smallest_that_keeps_the_margin(
    angle_deg: float, d: float
) -> None:
    angle = math.radians(angle_deg)
    front, behind = (0.5, d, HUSKY), (1.7, d, TRADR)
    radius = corners.follower_radius(angle, 0.5, front, behind, MARGIN, 0.7)
    assert radius is not None
    assert corners.follower_clearance(radius, angle, 0.5, front, behind) >= MARGIN
    if radius > 0.7:
        below = radius - 2 * corners._RADIUS_TOL_M
        assert corners.follower_clearance(below, angle, 0.5, front, behind) < MARGIN


def test_the_inner_track_needs_a_wider_corner_than_the_outer() -> None:
    right = math.radians(-90.0)  # d < 0 is on the inside of a right turn
    inner = corners.follower_radius(right, 0.5, (0.5, -0.5, HUSKY), (1.7, -0.5, TRADR), MARGIN, 0.7)
    outer = corners.follower_radius(right, 0.5, (0.5, 0.5, HUSKY), (1.7, 0.5, TRADR), MARGIN, 0.7)
    assert inner is not None and outer is not None
    assert inner == pytest.approx(outer + 1.0, abs=0.05)  # the same track radius


def test_no_radius_helps_robots_already_too_close_on_a_straight() -> None:
    front, behind = (0.5, 0.0, HUSKY), (1.45, 0.0, TRADR)  # 0.09 m apart on a straight
    assert corners.follower_radius(math.pi / 2, 0.5, front, behind, MARGIN, 0.7) is None


@pytest.mark.parametrize("rho", [0.6, 1.0, 2.0])
def test_the_swing_of_a_sharp_arc_is_the_rear_corners_radius_minus_the_sides(rho: float) -> None:
    """On an arc of radius ρ (ramps negligible) the outer rear corner is sqrt(hl² + (ρ + hw)²)
    from the centre, the outer side ρ + hw: it swings out by the difference."""
    hl, hw = HUSKY.length_m / 2, HUSKY.width_m / 2
    swing = corners.outward_swing(rho, math.pi / 2, 1e-4, 0.0, HUSKY)
    assert swing == pytest.approx(math.hypot(hl, rho + hw) - (rho + hw), abs=2e-3)
    mirrored = corners.outward_swing(rho, -math.pi / 2, 1e-4, 0.0, HUSKY)
    assert mirrored == pytest.approx(swing, abs=1e-9)


def test_the_swing_radius_keeps_to_the_share_and_shrinks_with_more_room() -> None:
    tight = corners.swing_radius(math.pi / 4, 0.5, 0.0, HUSKY, 0.095, 0.5)
    roomy = corners.swing_radius(math.pi / 4, 0.5, 0.0, HUSKY, 0.2, 0.5)
    assert tight is not None and roomy is not None
    assert corners.outward_swing(tight, math.pi / 4, 0.5, 0.0, HUSKY) <= 0.095
    assert roomy < tight


SPLIT = """robots R1:husky R2:husky

groups
g1 R1
g2 R2

start
row R1,R2 0 1
move 2 0

row R1 0 0
row R2 0 0
newVL

move 1 45 g1
move 1 -45 g2
move 3 -45 g1
move 3 45 g2
"""


def test_robots_splitting_from_standstill_swing_their_rears_past_each_other() -> None:
    """Two HUSKYs 0.33 m apart turn 45° away from each other from standstill: each turns on
    the radius that keeps its outswinging rear within half of the space (the tighter S the
    legs would allow brought them to 0.00 m), and the deviation this costs is a warning."""
    result = check_bytes("split.choreo", SPLIT.encode())
    assert [d.message for d in result.diagnostics if d.is_error] == []
    assert {d.code for d in result.diagnostics} == {"C401"}
    assert result.verification is not None and result.verification.conflicts == ()
    assert result.verification.clearance_series.closest_m.min() >= 0.1


def test_a_neighbour_turning_towards_a_robot_does_not_widen_its_turn() -> None:
    """R2 turns into R1's way first (as in Listing 7.4): no radius of R1's turn would keep
    them apart, so R1 turns as tightly as its legs allow (no deviation warning on its lines),
    and the verifier reports what happens."""
    towards = SPLIT.replace("move 1 -45 g2", "move 1 45 g2").replace(
        "move 3 45 g2", "move 3 -45 g2"
    )
    result = check_bytes("towards.choreo", towards.encode())
    lines = {(result.source.position(d.span.start).line, d.code) for d in result.diagnostics}
    assert not lines & {(15, "C401"), (17, "C401")}
    assert (16, "C401") in lines  # R2 still keeps to its share beside R1, which turns away


def test_corners_one_way_after_a_turn_from_standstill_make_one_turn_without_an_s() -> None:
    """Listing 7.2's split: `move 1 30`, `move 1 90`, `move 2.5 90` from standstill. The 30°
    turn alone would need an S on its 1 m leg; with the corners after it it is one left turn
    whose curvature rises, holds and falls (no loop drawn by a counter-turn)."""
    result = compile_scenario((EXAMPLES / "thesis-7.2.choreo").read_text())
    assert result.plan is not None and result.diagnostics == ()
    for leader, sign in (("L1", 1.0), ("L2", -1.0)):
        (samples,) = [ld["samples"] for ld in result.plan["leaders"] if ld["id"] == leader]
        kappa = sign * np.array([row[7] for row in samples])
        assert kappa.min() >= 0.0 and kappa.max() > 1.0
