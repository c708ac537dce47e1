"""Vectorised geometry of footprints: oriented rectangles against rectangles, segments, polygons.

A footprint is a rectangle centred on the robot's base_link: centre (x, y), heading given as
(cos θ, sin θ), half-length `hl` along the heading and half-width `hw` across it. Every function
takes numpy arrays that broadcast against each other and works element by element; this is
the verifier's hot path, so it avoids trigonometry (callers pass cos/sin) and Python loops over
elements.
"""

from __future__ import annotations

from typing import Any, TypeAlias

import numpy as np
from numpy.typing import NDArray

Array: TypeAlias = NDArray[Any]


def _point_box_sq(px: Array, py: Array, hl: Array, hw: Array) -> Array:
    """Squared distance from points (in a box's own frame) to the solid box."""
    dx = np.maximum(np.abs(px) - hl, 0.0)
    dy = np.maximum(np.abs(py) - hw, 0.0)
    d_sq: Array = dx * dx + dy * dy
    return d_sq


def _corners_to_box_sq(
    cx: Array, cy: Array, c: Array, s: Array, hl_b: Array, hw_b: Array, hl_a: Array, hw_a: Array
) -> Array:
    """min squared distance of box B's corners to box A, B given in A's frame.

    (cx, cy) is B's centre in A's frame, (c, s) the cosine and sine of B's heading there.
    """
    ex, ey = hl_b * c, hl_b * s  # B's half-length axis
    fx, fy = -hw_b * s, hw_b * c  # B's half-width axis
    best = _point_box_sq(cx + ex + fx, cy + ey + fy, hl_a, hw_a)
    best = np.minimum(best, _point_box_sq(cx + ex - fx, cy + ey - fy, hl_a, hw_a))
    best = np.minimum(best, _point_box_sq(cx - ex + fx, cy - ey + fy, hl_a, hw_a))
    return np.minimum(best, _point_box_sq(cx - ex - fx, cy - ey - fy, hl_a, hw_a))


def _relative(
    xa: Array, ya: Array, ca: Array, sa: Array, xb: Array, yb: Array, cb: Array, sb: Array
) -> tuple[Array, Array, Array, Array]:
    """B's centre and heading (cos, sin) in A's frame."""
    dx, dy = xb - xa, yb - ya
    cx = ca * dx + sa * dy
    cy = ca * dy - sa * dx
    c = ca * cb + sa * sb  # cos(θb − θa)
    s = ca * sb - sa * cb  # sin(θb − θa)
    return cx, cy, c, s


def _sat_overlap(
    cx: Array, cy: Array, c: Array, s: Array, hl_a: Array, hw_a: Array, hl_b: Array, hw_b: Array
) -> Array:
    """Smallest overlap of the two boxes' projections over their four edge normals.

    Negative: the boxes are separated by at least its magnitude. Positive: they overlap, and
    it is the exact penetration depth (for convex polygons the minimum translation is along an
    edge normal).
    """
    ac, as_ = np.abs(c), np.abs(s)
    o1 = hl_a + hl_b * ac + hw_b * as_ - np.abs(cx)
    o2 = hw_a + hl_b * as_ + hw_b * ac - np.abs(cy)
    bx = c * cx + s * cy  # A's centre seen from B is −(bx, by)
    by = c * cy - s * cx
    o3 = hl_b + hl_a * ac + hw_a * as_ - np.abs(bx)
    o4 = hw_b + hl_a * as_ + hw_a * ac - np.abs(by)
    overlap: Array = np.minimum(np.minimum(o1, o2), np.minimum(o3, o4))
    return overlap


def box_gap_lower(
    xa: Array,
    ya: Array,
    ca: Array,
    sa: Array,
    hl_a: Array,
    hw_a: Array,
    xb: Array,
    yb: Array,
    cb: Array,
    sb: Array,
    hl_b: Array,
    hw_b: Array,
) -> Array:
    """A cheap lower bound on the signed distance between two boxes (separating axes).

    Exact when the boxes overlap (minus the penetration depth) and whenever the closest points
    lie across an edge normal (side by side, nose to tail); below the true distance only where
    two corners are closest.
    """
    cx, cy, c, s = _relative(xa, ya, ca, sa, xb, yb, cb, sb)
    return -_sat_overlap(cx, cy, c, s, hl_a, hw_a, hl_b, hw_b)


def box_distance(
    xa: Array,
    ya: Array,
    ca: Array,
    sa: Array,
    hl_a: Array,
    hw_a: Array,
    xb: Array,
    yb: Array,
    cb: Array,
    sb: Array,
    hl_b: Array,
    hw_b: Array,
) -> Array:
    """Signed distance between two boxes: the gap when apart, minus the penetration depth when
    they overlap (0 when they touch)."""
    cx, cy, c, s = _relative(xa, ya, ca, sa, xb, yb, cb, sb)
    overlap = _sat_overlap(cx, cy, c, s, hl_a, hw_a, hl_b, hw_b)
    # Disjoint convex polygons: the closest pair of points includes a corner of one of them.
    d_sq = _corners_to_box_sq(cx, cy, c, s, hl_b, hw_b, hl_a, hw_a)
    bx = -(c * cx + s * cy)  # A's centre and heading in B's frame
    by = -(c * cy - s * cx)
    d_sq = np.minimum(d_sq, _corners_to_box_sq(bx, by, c, -s, hl_a, hw_a, hl_b, hw_b))
    return np.where(overlap > 0.0, -overlap, np.sqrt(d_sq))


def box_corners(x: Array, y: Array, c: Array, s: Array, hl: Array, hw: Array) -> Array:
    """(..., 4, 2) corners, counter-clockwise from front left."""
    ex, ey = hl * c, hl * s
    fx, fy = -hw * s, hw * c
    xs = np.stack([x + ex + fx, x - ex + fx, x - ex - fx, x + ex - fx], axis=-1)
    ys = np.stack([y + ey + fy, y - ey + fy, y - ey - fy, y + ey - fy], axis=-1)
    return np.stack([xs, ys], axis=-1)


def _point_segment_sq(px: Array, py: Array, ax: Array, ay: Array, bx: Array, by: Array) -> Array:
    ux, uy = bx - ax, by - ay
    length_sq = ux * ux + uy * uy
    safe = np.where(length_sq > 0.0, length_sq, 1.0)
    u = np.clip(((px - ax) * ux + (py - ay) * uy) / safe, 0.0, 1.0)
    u = np.where(length_sq > 0.0, u, 0.0)
    dx, dy = px - (ax + u * ux), py - (ay + u * uy)
    d_sq: Array = dx * dx + dy * dy
    return d_sq


def box_segment_distance(
    x: Array,
    y: Array,
    c: Array,
    s: Array,
    hl: Array,
    hw: Array,
    ax: Array,
    ay: Array,
    bx: Array,
    by: Array,
) -> Array:
    """Distance between boxes and segments A→B (0 when they touch or cross)."""
    # The segment's ends in the box's frame.
    pax = c * (ax - x) + s * (ay - y)
    pay = c * (ay - y) - s * (ax - x)
    pbx = c * (bx - x) + s * (by - y)
    pby = c * (by - y) - s * (bx - x)
    # Separating axes: the box's two axes and the segment's normal.
    apart = (np.minimum(pax, pbx) > hl) | (np.maximum(pax, pbx) < -hl)
    apart |= (np.minimum(pay, pby) > hw) | (np.maximum(pay, pby) < -hw)
    nx, ny = pay - pby, pbx - pax  # normal of the segment (unnormalised)
    apart |= np.abs(nx * pax + ny * pay) > hl * np.abs(nx) + hw * np.abs(ny)
    d_sq = np.minimum(_point_box_sq(pax, pay, hl, hw), _point_box_sq(pbx, pby, hl, hw))
    for sx, sy in ((1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)):
        d_sq = np.minimum(d_sq, _point_segment_sq(sx * hl, sy * hw, pax, pay, pbx, pby))
    return np.where(apart, np.sqrt(d_sq), 0.0)


def points_in_polygon(px: Array, py: Array, polygon: Array) -> Array:
    """Whether each point lies inside the simple polygon (K, 2) (crossing number)."""
    inside = np.zeros(np.broadcast(px, py).shape, dtype=bool)
    xs, ys = polygon[:, 0], polygon[:, 1]
    for i in range(len(polygon)):
        x0, y0 = xs[i - 1], ys[i - 1]
        x1, y1 = xs[i], ys[i]
        if y0 == y1:
            continue
        crosses = (y0 > py) != (y1 > py)
        x_at = x0 + (py - y0) * (x1 - x0) / (y1 - y0)
        inside ^= crosses & (px < x_at)
    return inside
