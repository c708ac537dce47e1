"""The verifier's geometry kernels and broad phase, against shapely and brute force."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from shapely.geometry import LineString, Point, Polygon

from choreolang.verify.broadphase import WindowBoxes, near_pairs
from choreolang.verify.footprint import (
    box_corners,
    box_distance,
    box_gap_lower,
    box_segment_distance,
    points_in_polygon,
)


def _boxes(rng: np.random.Generator, n: int, spread: float) -> dict[str, np.ndarray]:
    theta = rng.uniform(-math.pi, math.pi, n)
    return {
        "x": rng.uniform(-spread, spread, n),
        "y": rng.uniform(-spread, spread, n),
        "c": np.cos(theta),
        "s": np.sin(theta),
        "hl": rng.uniform(0.2, 0.8, n),
        "hw": rng.uniform(0.1, 0.5, n),
    }


def _polygons(b: dict[str, np.ndarray]) -> np.ndarray:
    corners = box_corners(b["x"], b["y"], b["c"], b["s"], b["hl"], b["hw"])
    return shapely.polygons(corners)


def _pair_args(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> tuple[np.ndarray, ...]:
    keys = ("x", "y", "c", "s", "hl", "hw")
    return tuple(a[k] for k in keys) + tuple(b[k] for k in keys)


def test_box_distance_matches_shapely_and_gives_penetration_when_overlapping() -> None:
    rng = np.random.default_rng(1)
    a, b = _boxes(rng, 4000, 1.0), _boxes(rng, 4000, 1.0)
    ours = box_distance(*_pair_args(a, b))
    pa, pb = _polygons(a), _polygons(b)
    reference = shapely.distance(pa, pb)
    apart = reference > 1e-9
    assert apart.sum() > 1000 and (~apart).sum() > 1000  # both cases are exercised
    assert np.allclose(ours[apart], reference[apart], atol=1e-9)
    assert (ours[~apart] <= 1e-9).all()
    # Overlapping: minus the penetration depth, the shortest move that separates the boxes.
    angles = np.linspace(0, 2 * math.pi, 360, endpoint=False)
    for k in np.flatnonzero(ours < -1e-2)[:40]:
        depth = -ours[k]

        def separates(scale: float, k: int = k, depth: float = depth) -> np.ndarray:
            moved = [
                shapely.affinity.translate(
                    pb[k], scale * depth * math.cos(t), scale * depth * math.sin(t)
                )
                for t in angles
            ]
            return ~shapely.intersects(pa[k], np.array(moved))

        assert separates(1.001).any()
        assert not separates(0.99).any()


def test_gap_lower_bound_never_exceeds_the_distance() -> None:
    rng = np.random.default_rng(2)
    a, b = _boxes(rng, 5000, 2.0), _boxes(rng, 5000, 2.0)
    args = _pair_args(a, b)
    gap, exact = box_gap_lower(*args), box_distance(*args)
    assert (gap <= exact + 1e-12).all()
    overlapping = exact < 0
    assert np.allclose(gap[overlapping], exact[overlapping])


def test_side_by_side_boxes_are_exactly_their_gap_apart() -> None:
    one = np.array([1.0])
    d = box_distance(
        0 * one,
        0 * one,
        one,
        0 * one,
        0.6 * one,
        0.3 * one,
        0 * one,
        1.0 * one,
        one,
        0 * one,
        0.6 * one,
        0.3 * one,
    )
    assert d[0] == pytest.approx(0.4)


def test_box_segment_distance_matches_shapely() -> None:
    rng = np.random.default_rng(3)
    b = _boxes(rng, 3000, 1.0)
    seg = rng.uniform(-2, 2, (3000, 4))
    ours = box_segment_distance(
        b["x"], b["y"], b["c"], b["s"], b["hl"], b["hw"], seg[:, 0], seg[:, 1], seg[:, 2], seg[:, 3]
    )
    lines = shapely.linestrings(seg.reshape(-1, 2, 2))
    reference = shapely.distance(_polygons(b), lines)
    assert (reference == 0).sum() > 300 and (reference > 0).sum() > 300
    assert np.allclose(ours, reference, atol=1e-9)


def test_points_in_polygon_matches_shapely_on_a_concave_room() -> None:
    room = np.array([[0, 0], [6, 0], [6, 4], [3, 2], [0, 4]], dtype=float)
    rng = np.random.default_rng(4)
    px, py = rng.uniform(-1, 7, 5000), rng.uniform(-1, 5, 5000)
    ours = points_in_polygon(px, py, room)
    poly = Polygon(room)
    reference = np.array([poly.contains(Point(x, y)) for x, y in zip(px, py, strict=True)])
    assert (ours == reference).all()
    assert LineString(room).length > 0  # the room is a real outline


def _brute_pairs(boxes: WindowBoxes, reach: float) -> set[tuple[int, int, int]]:
    n, windows = boxes.x_min.shape
    found = set()
    for w in range(windows):
        for a in range(n):
            for b in range(a + 1, n):
                gap_x = max(
                    boxes.x_min[b, w] - boxes.x_max[a, w], boxes.x_min[a, w] - boxes.x_max[b, w]
                )
                gap_y = max(
                    boxes.y_min[b, w] - boxes.y_max[a, w], boxes.y_min[a, w] - boxes.y_max[b, w]
                )
                if gap_x <= reach and gap_y <= reach:
                    found.add((w, a, b))
    return found


@pytest.mark.parametrize("spread", [3.0, 30.0])
def test_near_pairs_finds_exactly_the_pairs_whose_boxes_come_within_reach(spread: float) -> None:
    rng = np.random.default_rng(5)
    n, windows = 60, 7
    lo_x = rng.uniform(-spread, spread, (n, windows))
    lo_y = rng.uniform(-spread, spread, (n, windows))
    size = rng.uniform(0.5, 4.0, (n, windows)) ** 2  # a few boxes far larger than the rest
    boxes = WindowBoxes(10, lo_x, lo_y, lo_x + size, lo_y + rng.uniform(0.5, 2.0, (n, windows)))
    w, a, b = near_pairs(boxes, 0.3)
    ours = set(zip(w.tolist(), a.tolist(), b.tolist(), strict=True))
    assert len(ours) == len(w)  # each pair once
    assert ours == _brute_pairs(boxes, 0.3)
    assert list(w) == sorted(w)
