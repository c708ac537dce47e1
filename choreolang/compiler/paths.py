"""Continuous-curvature leader paths: pieces of linear curvature, and the turns that round corners.

A path is a start pose and a chain of pieces whose curvature changes linearly with arc length:
lines (κ = 0), arcs (κ constant) and clothoids (κ linear in s). Curvature is continuous from one
piece to the next, so a slot's turn rate never jumps (design §3, the smooth leader).

The nominal path of a run (docs/language.md §7) is a chain of straight legs with *turns*
between them: a `move` that turns is a corner (a heading jump at its waypoint), a `circle` is an
arc. Every turn is replaced by a *turn shape*: a ramp of curvature up, a plateau (an arc), a
ramp down — the curvature profile of a chain of `Chunk`s. A shape leaves its incoming leg and
lands on its outgoing leg exactly, so the path is back on the nominal one after every turn and
rounding never accumulates. Where two turns are too close for both shapes, they are scaled down
(corners only, never below the design's smallest radius: the footprints' or the one at which
the inner robot would reverse) and, failing that, merged into one compound shape. A turn from
standstill starts at the standing pose: its shape gets a counter-turn (an S) so that it still
lands on the nominal leg, unless it is merged with corners that all turn its way: those are
widened into one turn that lands.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

Pose = tuple[float, float, float]
Array = NDArray[Any]
"""A numpy array (of floats: arc lengths, times, coordinates)."""
"""(x_m, y_m, theta_rad)."""

# Clothoids are split so that each piece turns at most this much: 8-point Gauss-Legendre then
# integrates their position to machine precision.
_MAX_PIECE_TURN_RAD = 0.3
_MAX_PIECE_LENGTH_M = 2.0
_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(8)
_GL_X: Array = (_GL_NODES + 1.0) / 2.0
_GL_W: Array = _GL_WEIGHTS / 2.0

_SOLVE_TOL_M = 1e-11
"""How exactly a turn shape must land on its outgoing leg."""
_SLIDE_RADII = 4.0
_MAX_WIDENING = 4.0
"""A chain of corners from standstill is widened at most this much to land as one turn."""


@dataclass(frozen=True)
class Piece:
    """A stretch of path whose curvature goes linearly from `kappa0` to `kappa1` (1/m)."""

    length_m: float
    kappa0: float
    kappa1: float


def _advance(pose: Pose, piece: Piece) -> Pose:
    """The pose at the end of `piece` driven from `pose` (exact)."""
    x, y, th = pose
    length, k0, k1 = piece.length_m, piece.kappa0, piece.kappa1
    if k0 == k1:
        half = k0 * length / 2.0
        chord = length * float(np.sinc(half / math.pi))
        return (
            x + chord * math.cos(th + half),
            y + chord * math.sin(th + half),
            th + k0 * length,
        )
    c = (k1 - k0) / length
    u = _GL_X * length
    phase = th + k0 * u + 0.5 * c * u * u
    return (
        x + length * float(np.dot(_GL_W, np.cos(phase))),
        y + length * float(np.dot(_GL_W, np.sin(phase))),
        th + k0 * length + 0.5 * c * length * length,
    )


def _split(pieces: Sequence[Piece]) -> list[Piece]:
    out: list[Piece] = []
    for p in pieces:
        if p.length_m <= 1e-12:
            continue
        if p.kappa0 == p.kappa1:
            out.append(p)
            continue
        turn = max(abs(p.kappa0), abs(p.kappa1)) * p.length_m
        n = max(
            1, math.ceil(turn / _MAX_PIECE_TURN_RAD), math.ceil(p.length_m / _MAX_PIECE_LENGTH_M)
        )
        for j in range(n):
            ka = p.kappa0 + (p.kappa1 - p.kappa0) * j / n
            kb = p.kappa0 + (p.kappa1 - p.kappa0) * (j + 1) / n
            out.append(Piece(p.length_m / n, ka, kb))
    return out


class Path:
    """A start pose and pieces: exact pose, curvature and its slope at any arc length.

    Beyond either end the path continues straight along its end heading (κ = 0), as the plan
    evaluator's leader paths do.
    """

    def __init__(self, start: Pose, pieces: Sequence[Piece] = ()) -> None:
        self.start = (float(start[0]), float(start[1]), float(start[2]))
        self.pieces = tuple(_split(pieces))
        poses = [self.start]
        for p in self.pieces:
            poses.append(_advance(poses[-1], p))
        lengths = np.array([p.length_m for p in self.pieces])
        self.knots = np.concatenate([[0.0], np.cumsum(lengths)])
        self.length_m = float(self.knots[-1])
        table = np.array(poses)
        self._x, self._y, self._theta = table[:, 0], table[:, 1], table[:, 2]
        self._k0 = np.array([p.kappa0 for p in self.pieces] + [0.0])
        self._c = np.array([(p.kappa1 - p.kappa0) / p.length_m for p in self.pieces] + [0.0])

    @property
    def end(self) -> Pose:
        """The pose at the end of the last piece."""
        return (float(self._x[-1]), float(self._y[-1]), float(self._theta[-1]))

    def extended(self, pieces: Sequence[Piece]) -> Path:
        """This path with `pieces` driven after its end."""
        return Path(self.start, [*self.pieces, *pieces])

    def _local(self, s: Array) -> tuple[Array, ...]:
        """(s clipped to the path, piece index, arc length into the piece, its start heading,
        start curvature and dκ/ds) at the arc lengths `s`."""
        n = len(self.pieces)
        sc = np.clip(s, 0.0, self.length_m)
        i = np.clip(np.searchsorted(self.knots, sc, side="right") - 1, 0, max(n - 1, 0))
        u = sc - self.knots[i]
        th0, k0, c = self._theta[i], self._k0[i], self._c[i]
        if n == 0:
            u = np.zeros_like(sc)
            k0 = c = np.zeros_like(sc)
        return sc, i, u, th0, k0, c

    def heading(self, s: Array) -> tuple[Array, Array]:
        """(theta, kappa) at the arc lengths `s`: `evaluate` without the position."""
        s = np.asarray(s, dtype=float)
        sc, _, u, th0, k0, c = self._local(s)
        theta = th0 + k0 * u + 0.5 * c * u * u
        return theta, np.where(s == sc, k0 + c * u, 0.0)

    def evaluate(self, s: Array) -> tuple[Array, ...]:
        """(x, y, theta, kappa, dkappa/ds) at the arc lengths `s` (an array)."""
        s = np.asarray(s, dtype=float)
        sc, i, u, th0, k0, c = self._local(s)
        x0, y0 = self._x[i], self._y[i]
        kappa = k0 + c * u
        theta = th0 + k0 * u + 0.5 * c * u * u
        half = k0 * u / 2.0
        chord = u * np.sinc(half / math.pi)
        x = x0 + chord * np.cos(th0 + half)
        y = y0 + chord * np.sin(th0 + half)
        spiral = c != 0.0
        if spiral.any():
            us = u[spiral][:, None] * _GL_X[None, :]
            phase = (
                th0[spiral][:, None] + k0[spiral][:, None] * us + 0.5 * c[spiral][:, None] * us**2
            )
            x[spiral] = x0[spiral] + u[spiral] * (np.cos(phase) @ _GL_W)
            y[spiral] = y0[spiral] + u[spiral] * (np.sin(phase) @ _GL_W)
        beyond = s - sc
        inside = beyond == 0.0
        x = x + beyond * np.cos(theta)
        y = y + beyond * np.sin(theta)
        return x, y, theta, np.where(inside, kappa, 0.0), np.where(inside, c, 0.0)

    def even_stretches(self) -> list[tuple[float, float]]:
        """Maximal arc-length intervals on which dκ/ds is constant (beyond the ends: lines).

        A slot whose offset changes (a morph) turns at a rate that depends on dκ/ds: where
        that jumps, so does the slot's turn rate. Morphs are placed inside these stretches.
        """
        out: list[list[float]] = []
        slopes = [(p.kappa1 - p.kappa0) / p.length_m for p in self.pieces]
        start = 0.0
        for k, p in enumerate(self.pieces):
            end = start + p.length_m
            if out and abs(slopes[k] - slopes[k - 1]) <= 1e-12:
                out[-1][1] = end
            else:
                out.append([start, end])
            start = end
        if not out:
            return [(-math.inf, math.inf)]
        if slopes[0] == 0.0 and self.pieces[0].kappa0 == 0.0:
            out[0][0] = -math.inf
        if slopes[-1] == 0.0 and self.pieces[-1].kappa1 == 0.0:
            out[-1][1] = math.inf
        return [(a, b) for a, b in out]

    def pose_at(self, s: float) -> Pose:
        """The pose at arc length `s`."""
        x, y, th, _, _ = self.evaluate(np.array([s]))
        return float(x[0]), float(y[0]), float(th[0])


# ---------------------------------------------------------------------------- turn shapes


@dataclass(frozen=True)
class Chunk:
    """One turn of a shape: plateau curvature `kappa` (1/m, signed), heading change `angle`
    (rad, same sign) and the slope of its ramps `sharpness` (|dκ/ds|, 1/m²)."""

    kappa: float
    angle: float
    sharpness: float


def corner_chunk(radius_m: float, angle_rad: float, ramp_ratio: float) -> Chunk:
    """A corner turning `angle_rad` on `radius_m`, its ramps `ramp_ratio` times the radius."""
    ramp_m = ramp_ratio * radius_m
    return Chunk(math.copysign(1.0 / radius_m, angle_rad), angle_rad, 1.0 / (radius_m * ramp_m))


def chunk_pieces(chunks: Sequence[Chunk]) -> list[Piece]:
    """The pieces of a chain of turns: ramp up, plateau, ramp to the next plateau, …, ramp down.

    A ramp between plateaus a and b gives a·ℓ/2 of heading to a and b·ℓ/2 to b, so each chunk
    turns exactly its angle. A chunk too small to reach its plateau curvature over its ramps
    gets a lower one (a pure clothoid pair for a small turn).
    """
    items = [c for c in chunks if abs(c.angle) > 1e-12]
    if not items:
        return []
    kap = [math.copysign(abs(c.kappa), c.angle) for c in items]
    sig = [c.sharpness for c in items]
    phi = [c.angle for c in items]
    n = len(items)

    def ramp_sharpness(i: int, j: int) -> float:
        if j < 0 or j >= n:
            return sig[i]
        return max(sig[i], sig[j])

    def extent(i: int, k: float) -> float:
        left = kap[i - 1] if i > 0 else 0.0
        right = kap[i + 1] if i < n - 1 else 0.0
        return (
            k
            * (abs(k - left) / ramp_sharpness(i, i - 1) + abs(k - right) / ramp_sharpness(i, i + 1))
            / 2
        )

    for _ in range(60):
        changed = False
        for i in range(n):
            if abs(extent(i, kap[i])) <= abs(phi[i]) * (1.0 + 1e-12):
                continue
            lo, hi, sign = 0.0, abs(kap[i]), math.copysign(1.0, phi[i])
            for _ in range(80):
                mid = (lo + hi) / 2
                if abs(extent(i, sign * mid)) > abs(phi[i]):
                    hi = mid
                else:
                    lo = mid
            kap[i] = sign * lo
            changed = True
        if not changed:
            break
    pieces: list[Piece] = []
    previous = 0.0
    for i in range(n):
        pieces.append(Piece(abs(kap[i] - previous) / ramp_sharpness(i, i - 1), previous, kap[i]))
        plateau = (phi[i] - extent(i, kap[i])) / kap[i] if kap[i] != 0.0 else 0.0
        pieces.append(Piece(max(plateau, 0.0), kap[i], kap[i]))
        previous = kap[i]
    pieces.append(Piece(abs(previous) / sig[-1], previous, 0.0))
    return [p for p in pieces if p.length_m > 1e-12]


def shape_end(pieces: Sequence[Piece]) -> Pose:
    """Where a shape ends when driven from the origin heading +x."""
    pose: Pose = (0.0, 0.0, 0.0)
    for p in _split(pieces):
        pose = _advance(pose, p)
    return pose


# ---------------------------------------------------------------------------- nominal runs


@dataclass(frozen=True)
class Element:
    """One nominal movement of a run, from waypoint `start` to waypoint `end`.

    `turn_rad` is a move's turn (normalised to (−π, π]) or a circle's signed central angle;
    `length_m` what it drives nominally (a circle: its arc length); `radius_m` a circle's signed
    radius (0 for a move).
    """

    kind: str
    start: Pose
    end: Pose
    turn_rad: float
    length_m: float
    radius_m: float = 0.0


def normalised_turn(angle_deg: float) -> float:
    """A move's turn in radians, the shorter way round: (−π, π] (180° turns left)."""
    turn = math.fmod(angle_deg, 360.0)
    if turn > 180.0:
        turn -= 360.0
    elif turn <= -180.0:
        turn += 360.0
    return math.radians(turn)


def move_element(start: Pose, distance_m: float, angle_deg: float) -> Element:
    """`move X THETA` from waypoint `start`: turn, then drive X along the new heading."""
    x, y, th = start
    turn = normalised_turn(angle_deg)
    heading = th + turn
    end = (x + distance_m * math.cos(heading), y + distance_m * math.sin(heading), heading)
    return Element("move", start, end, turn, max(distance_m, 0.0))


def circle_element(start: Pose, radius_m: float, angle_deg: float) -> Element:
    """`circle R THETA`: an arc whose centre is at (0, R) in the leader frame at `start`."""
    x, y, th = start
    sweep = math.copysign(math.radians(angle_deg), radius_m)
    cx, cy = x - radius_m * math.sin(th), y + radius_m * math.cos(th)
    c, s = math.cos(sweep), math.sin(sweep)
    ex = cx + c * (x - cx) - s * (y - cy)
    ey = cy + s * (x - cx) + c * (y - cy)
    return Element(
        "circle", start, (ex, ey, th + sweep), sweep, abs(radius_m) * abs(sweep), radius_m
    )


def nominal_points(elements: Sequence[Element], s: Array) -> tuple[Array, ...]:
    """(x, y, element index) of the nominal path at nominal arc lengths `s` (clipped)."""
    lengths = np.array([e.length_m for e in elements])
    starts = np.concatenate([[0.0], np.cumsum(lengths)])
    s = np.clip(np.asarray(s, dtype=float), 0.0, starts[-1])
    index = np.clip(np.searchsorted(starts, s, side="right") - 1, 0, len(elements) - 1)
    u = s - starts[index]
    x = np.empty_like(s)
    y = np.empty_like(s)
    for k, e in enumerate(elements):
        mask = index == k
        if not mask.any():
            continue
        uk = u[mask]
        if e.kind == "move":
            heading = e.end[2]
            x[mask] = e.start[0] + uk * math.cos(heading)
            y[mask] = e.start[1] + uk * math.sin(heading)
        else:
            kappa = 1.0 / e.radius_m
            half = kappa * uk / 2.0
            chord = uk * np.sinc(half / math.pi)
            x[mask] = e.start[0] + chord * np.cos(e.start[2] + half)
            y[mask] = e.start[1] + chord * np.sin(e.start[2] + half)
    return x, y, index


# ---------------------------------------------------------------------------- layout


@dataclass(frozen=True)
class TurnDesign:
    """How the smooth leader shapes turns for one formation.

    Corners use radius `corner_radius_m` (the inner robot keeps `corner_radius_m − max|d|`
    of radius) with ramps `ramp_ratio` times the radius long; when legs are short they shrink
    geometrically down to `min_radius_m`. Arcs keep their radius and get short ramps,
    `arc_ramp_ratio·|R|` clamped to [`arc_ramp_min_m`, `arc_ramp_max_m`]: an arc that starts or
    ends at rest must leave its nominal circle by about a ramp's length.
    """

    corner_radius_m: float
    min_radius_m: float
    ramp_ratio: float = 0.5
    arc_ramp_ratio: float = 0.07
    arc_ramp_min_m: float = 0.1
    arc_ramp_max_m: float = 0.3

    def arc_ramp_m(self, radius_m: float) -> float:
        """The ramp length of an arc of radius `radius_m`."""
        return min(
            max(self.arc_ramp_ratio * abs(radius_m), self.arc_ramp_min_m), self.arc_ramp_max_m
        )


@dataclass
class _Turn:
    kind: str  # "corner" | "arc"
    element: int
    angle: float
    n_in: tuple[float, float]
    theta_in: float
    n_out: tuple[float, float]
    theta_out: float
    radius_m: float = 0.0  # arcs: signed radius
    scale: float = 1.0  # corners: geometric scale of the design radius


@dataclass(frozen=True)
class _Params:
    """What a turn shape is solved for: where it starts (`entry`, metres before the group's
    first nominal turn point), a counter-turn after its first corner (rad), and scales of its
    first arc's radius, its last arc's radius and its last arc's ramps."""

    entry: float = 0.0
    counter: float = 0.0
    arc_scale: float = 1.0
    exit_scale: float = 1.0
    ramp_scale: float = 1.0
    counter_at: int = -1  # which turn of the group the counter-turn follows (-1: the main one)
    corner_scale: float = 1.0  # a pinned chain of corners one way: all its radii widened
    shift: float = 0.0  # heading handed from a leading arc to the turn after it (rad)


@dataclass
class _Solution:
    pieces: list[Piece]
    entry_m: float  # how far before the group's first nominal turn point the shape starts
    exit_m: float  # how far after the group's last nominal turn point it lands
    params: _Params


@dataclass(frozen=True)
class RunPath:
    """The smooth path of one run (standstill to standstill) and how it relates to the nominal.

    `pieces` start at the run's standing pose. `boundaries_m` are the smooth arc lengths (from
    the run's start) at which each element starts and the last one ends. `overshoot_m` is how
    far past its nominal end the run stops (when the last turn needs more room than the last
    leg has), along the final heading. `deviation_m[i]` is how far the driven path leaves
    element i's nominal path. `failure` names an element for which no shape was found.
    """

    pieces: tuple[Piece, ...]
    boundaries_m: tuple[float, ...]
    overshoot_m: float
    deviation_m: tuple[float, ...]
    failure: int | None = None
    corner_radii_m: dict[int, float] = field(default_factory=dict)


def _turns_and_legs(elements: Sequence[Element]) -> tuple[list[_Turn], list[float]]:
    turns: list[_Turn] = []
    legs = [0.0]
    for k, e in enumerate(elements):
        if e.kind == "move":
            if e.turn_rad != 0.0:
                v = (e.start[0], e.start[1])
                turns.append(_Turn("corner", k, e.turn_rad, v, e.start[2], v, e.end[2]))
                legs.append(0.0)
            legs[-1] += e.length_m
        else:
            turns.append(
                _Turn(
                    "arc",
                    k,
                    e.turn_rad,
                    (e.start[0], e.start[1]),
                    e.start[2],
                    (e.end[0], e.end[1]),
                    e.end[2],
                    radius_m=e.radius_m,
                )
            )
            legs.append(0.0)
    return turns, legs


class _Layout:
    """Places the turn shapes of one run on its legs (see the module docstring)."""

    def __init__(
        self, elements: Sequence[Element], design: TurnDesign, delta_m: float, tail_m: float
    ) -> None:
        self.elements = elements
        self.design = design
        self.turns, self.legs = _turns_and_legs(elements)
        self.delta_m = delta_m
        self.tail_m = tail_m
        self.min_scale = min(1.0, design.min_radius_m / design.corner_radius_m)
        self._cache: dict[object, _Solution | None] = {}

    # -- shapes --------------------------------------------------------------------------

    def _chunk(self, turn: _Turn, arc_scale: float = 1.0, ramp_scale: float = 1.0) -> Chunk:
        d = self.design
        if turn.kind == "corner":
            return corner_chunk(
                turn.scale * d.corner_radius_m * arc_scale, turn.angle, d.ramp_ratio
            )
        radius = abs(turn.radius_m)
        ramp = d.arc_ramp_m(radius) * ramp_scale
        kappa = math.copysign(1.0 / (radius * arc_scale), turn.radius_m)
        return Chunk(kappa, turn.angle, abs(kappa) / ramp)

    def _chunks(self, group: Sequence[_Turn], p: _Params) -> list[Chunk]:
        chunks: list[Chunk] = []
        arcs = [i for i, t in enumerate(group) if t.kind == "arc"]
        corners = [i for i, t in enumerate(group) if t.kind == "corner"]
        # the counter-turn follows the group's main corner (or the one asked for): an S is a
        # turn overdone and taken back
        if p.counter_at >= 0:
            main = p.counter_at
        else:
            main = max(corners, key=lambda i: (abs(group[i].angle), -i)) if corners else -1
        for i, turn in enumerate(group):
            if turn.kind == "arc":
                scale = (p.arc_scale if i == arcs[0] else 1.0) * (
                    p.exit_scale if i == arcs[-1] else 1.0
                )
                chunk = self._chunk(turn, scale, p.ramp_scale if i == arcs[-1] else 1.0)
                if p.shift != 0.0 and i in (0, 1):
                    chunk = dataclasses.replace(
                        chunk, angle=chunk.angle + (p.shift if i else -p.shift)
                    )
                chunks.append(chunk)
                continue
            chunk = self._chunk(turn, p.corner_scale)
            if i == 1 and p.shift != 0.0:
                chunk = dataclasses.replace(chunk, angle=chunk.angle + p.shift)
            if i == main and p.counter != 0.0:
                angle = chunk.angle + p.counter
                chunks.append(Chunk(math.copysign(abs(chunk.kappa), angle), angle, chunk.sharpness))
                chunks.append(
                    Chunk(math.copysign(abs(chunk.kappa), -p.counter), -p.counter, chunk.sharpness)
                )
                continue
            chunks.append(chunk)
        return chunks

    def _landing(self, group: Sequence[_Turn]) -> Callable[[_Params], tuple[float, float]]:
        """(lateral, along) of a shape's exit from the group's last nominal turn point."""
        first, last = group[0], group[-1]
        c0, s0 = math.cos(first.theta_in), math.sin(first.theta_in)
        dx, dy = last.n_out[0] - first.n_in[0], last.n_out[1] - first.n_in[1]
        tx, ty = c0 * dx + s0 * dy, -s0 * dx + c0 * dy  # target point in the group frame
        total = last.theta_out - first.theta_in
        ct, st = math.cos(total), math.sin(total)

        def landing(p: _Params) -> tuple[float, float]:
            ex, ey, _ = shape_end(chunk_pieces(self._chunks(group, p)))
            rx, ry = ex - p.entry - tx, ey - ty
            return -st * rx + ct * ry, ct * rx + st * ry

        return landing

    def _solve(self, group: Sequence[_Turn], pinned_entry_m: float | None) -> _Solution | None:
        first, last = group[0], group[-1]
        st = math.sin(last.theta_out - first.theta_in)
        landing = self._landing(group)
        has_corner = any(t.kind == "corner" for t in group)
        if pinned_entry_m is None and first.kind == "arc" and len(group) > 1:
            # an arc followed too closely by another turn: keep the arc where it is written
            # (entering as it would alone) and leave it early or late, handing heading over
            # to the next turn
            alone = self._solve_cached([first], None)
            if alone is not None:
                entry = alone.entry_m
                reach = 0.9 * abs(first.angle)
                grid = np.linspace(-reach, reach, 37) * math.copysign(1.0, first.angle)
                shift = _root(lambda x: landing(_Params(entry, shift=x))[0], grid, prefer=0.0)
                if shift is not None:
                    return self._solution(group, _Params(entry, shift=shift), landing)
        if pinned_entry_m is None and abs(st) > 1e-9:
            # slide the shape along its incoming leg until it lands; a sharp corner (near a
            # U-turn) would slide very far back on long tangents: it gets an S instead
            lateral0, _ = landing(_Params())
            entry = lateral0 / -st
            if abs(entry) <= self._slide_limit(group):
                return self._solution(group, _Params(entry=entry), landing)
        if pinned_entry_m is not None:
            entry = pinned_entry_m
        elif has_corner:
            entry = 0.0
        else:
            ramp = self.design.arc_ramp_m(first.radius_m)
            entry = ramp / 2.0
        if has_corner:
            if (
                pinned_entry_m is not None
                and len(group) > 1
                and all(t.kind == "corner" and t.angle * first.angle > 0.0 for t in group)
            ):
                # corners one way from standstill, merged: one turn, widened until it lands,
                # rather than an S
                grid = np.linspace(1.0, _MAX_WIDENING, 31)
                scale = _root(lambda x: landing(_Params(entry, corner_scale=x))[0], grid, 1.0)
                if scale is not None:
                    return self._solution(group, _Params(entry, corner_scale=scale), landing)
            grid = np.linspace(-0.9 * math.pi, 0.9 * math.pi, 73)
            corners = [i for i, t in enumerate(group) if t.kind == "corner"]
            main = max(corners, key=lambda i: (abs(group[i].angle), -i))
            for at in dict.fromkeys([main, corners[0], corners[-1]]):

                def lateral(b: float, at: int = at) -> float:
                    return landing(_Params(entry, counter=b, counter_at=at))[0]

                counter = _root(lateral, grid, prefer=0.0)
                if counter is not None:
                    return self._solution(
                        group, _Params(entry, counter=counter, counter_at=at), landing
                    )
            return None
        if abs(landing(_Params(entry))[0]) <= _SOLVE_TOL_M:
            return self._solution(group, _Params(entry), landing)
        grid = np.linspace(0.6, 1.6, 41)
        arc_scale = _root(lambda a: landing(_Params(entry, arc_scale=a))[0], grid, 1.0)
        if arc_scale is None:
            return None
        return self._solution(group, _Params(entry, arc_scale=arc_scale), landing)

    def _slide_limit(self, group: Sequence[_Turn]) -> float:
        """How far a shape may start before its turn point: four turn radii (a corner of
        up to about 150° is rounded with tangents, a sharper one with an S)."""
        radii = [
            t.scale * self.design.corner_radius_m if t.kind == "corner" else abs(t.radius_m)
            for t in group
        ]
        return _SLIDE_RADII * max(radii) + self.design.arc_ramp_max_m

    def _solution(
        self,
        group: Sequence[_Turn],
        p: _Params,
        landing: Callable[[_Params], tuple[float, float]],
    ) -> _Solution:
        _, along = landing(p)
        return _Solution(chunk_pieces(self._chunks(group, p)), p.entry, along, p)

    def pin_exit(
        self, group: Sequence[_Turn], sol: _Solution, pinned: bool, room_m: float
    ) -> _Solution | None:
        """The last group re-shaped to stop exactly `room_m` past its last arc's end (an arc
        ending a run stops at its nominal end instead of running out past it), or None."""
        if group[-1].kind != "arc":
            return None
        landing = self._landing(group)
        p0 = sol.params
        has_corner = any(t.kind == "corner" for t in group)
        names = (
            ("counter" if has_corner else "ramp_scale", "exit_scale")
            if pinned
            else ("entry", "exit_scale")
        )
        x = np.array([getattr(p0, n) for n in names], dtype=float)

        def residual(x: Array) -> Array:
            lateral, along = landing(_with(p0, names, x))
            return np.array([lateral, along - room_m])

        r = residual(x)
        for _ in range(40):
            if np.max(np.abs(r)) <= _SOLVE_TOL_M:
                break
            jac = np.empty((2, 2))
            for k in range(2):
                step = np.zeros(2)
                step[k] = 1e-6
                jac[:, k] = (residual(x + step) - r) / 1e-6
            dx = np.linalg.lstsq(jac, -r, rcond=None)[0]
            for damping in (1.0, 0.5, 0.25, 0.125, 0.0625):
                trial = x + damping * dx
                if not (trial[1] > 0.5 and (names[0] != "ramp_scale" or trial[0] > 0.05)):
                    continue
                rt = residual(trial)
                if np.max(np.abs(rt)) < np.max(np.abs(r)):
                    x, r = trial, rt
                    break
            else:
                return None
        if np.max(np.abs(r)) > 1e-9:
            return None
        return self._solution(group, _with(p0, names, x), landing)

    # -- fitting -------------------------------------------------------------------------

    def _shrink(self, group: Sequence[_Turn], factor: float) -> bool:
        changed = False
        for t in group:
            if t.kind == "corner" and t.scale > self.min_scale + 1e-9:
                t.scale = max(self.min_scale, t.scale * min(max(factor, 0.5), 0.98))
                changed = True
        return changed

    def fit(self) -> tuple[list[list[_Turn]], list[_Solution], bool] | int:
        """Groups of turns and their solutions, and whether the first is pinned to the start.

        An int is the element index of a turn for which no shape exists.
        """
        groups = [[t] for t in self.turns]
        pinned = False
        for _ in range(40 * (len(groups) + 2)):
            solutions: list[_Solution] = []
            failed = None
            for gi, group in enumerate(groups):
                entry = self.legs[0] - self.delta_m if gi == 0 and pinned else None
                sol = self._solve_cached(group, entry)
                if sol is None:
                    failed = gi
                    break
                solutions.append(sol)
            if failed is not None:
                if len(groups) == 1:
                    return groups[0][0].element
                j = failed if failed + 1 < len(groups) else failed - 1
                groups[j : j + 2] = [groups[j] + groups[j + 1]]
                continue
            action = self._adjust(groups, solutions, pinned)
            if action == "done":
                room = self.legs[-1]
                if solutions[-1].exit_m > room + 1e-9:
                    exact = self.pin_exit(
                        groups[-1], solutions[-1], pinned and len(groups) == 1, room
                    )
                    before = (
                        self.legs[0] - self.delta_m
                        if len(groups) == 1
                        else self._room_before(groups, solutions)
                    )
                    if exact is not None and (
                        (pinned and len(groups) == 1) or exact.entry_m <= before + 1e-9
                    ):
                        solutions[-1] = exact
                return groups, solutions, pinned
            pinned |= action == "pin"
        return groups[0][0].element

    def _room_before(self, groups: list[list[_Turn]], sols: list[_Solution]) -> float:
        """The room the last group's entry has on its leg after the previous group's exit."""
        leg = sum(len(g) for g in groups[:-1])
        return self.legs[leg] - sols[-2].exit_m

    def _solve_cached(self, group: Sequence[_Turn], entry: float | None) -> _Solution | None:
        key = (tuple((id(t), t.scale) for t in group), entry)
        if key not in self._cache:
            self._cache[key] = self._solve(group, entry)
        return self._cache[key]

    def _adjust(self, groups: list[list[_Turn]], sols: list[_Solution], pinned: bool) -> str:
        """One fitting step: "done" when every shape fits its legs, "pin" to pin the first
        group to the standing pose, "changed" after shrinking or merging."""
        tol = 1e-9
        available = self.legs[0] - self.delta_m
        if not pinned and sols[0].entry_m > available + tol:
            if available > 0.0 and self._shrink(groups[0], available / sols[0].entry_m):
                return "changed"
            return "pin"
        leg = 1
        for gi in range(len(groups) - 1):
            leg += len(groups[gi]) - 1
            need = sols[gi].exit_m + sols[gi + 1].entry_m
            if need > self.legs[leg] + tol:
                factor = self.legs[leg] / need if need > 0 else 0.5
                shrunk = self._shrink(groups[gi], factor) | self._shrink(groups[gi + 1], factor)
                if not shrunk:
                    groups[gi : gi + 2] = [groups[gi] + groups[gi + 1]]
                return "changed"
            leg += 1
        need = sols[-1].exit_m
        room = self.legs[-1] - self.tail_m
        if need > room + tol and self._shrink(groups[-1], max(room, 0.0) / need if need else 0.5):
            return "changed"
        return "done"


def _with(p: _Params, names: Sequence[str], values: Array) -> _Params:
    """`p` with the named float parameters set to `values`."""
    changes: dict[str, float] = {n: float(v) for n, v in zip(names, values, strict=True)}
    return dataclasses.replace(p, **changes)  # type: ignore[arg-type]


def _root(f: Callable[[float], float], grid: Array, prefer: float) -> float | None:
    """A root of f bracketed on `grid` (the one nearest `prefer`), refined by bisection."""
    xs = [float(x) for x in grid]
    values = [f(x) for x in xs]
    candidates: list[tuple[float, int, bool]] = []  # (distance to prefer, index, exact)
    for k, x in enumerate(xs):
        if abs(values[k]) <= _SOLVE_TOL_M:
            candidates.append((abs(x - prefer), k, True))
        elif k + 1 < len(xs) and values[k] * values[k + 1] < 0.0:
            candidates.append((abs((x + xs[k + 1]) / 2 - prefer), k, False))
    if not candidates:
        return None
    _, k, exact = min(candidates)
    if exact:
        return xs[k]
    lo, hi, f_lo = xs[k], xs[k + 1], values[k]
    for _ in range(200):
        mid = (lo + hi) / 2
        f_mid = f(mid)
        if abs(f_mid) <= _SOLVE_TOL_M or hi - lo < 1e-15:
            return mid
        if (f_mid < 0.0) == (f_lo < 0.0):
            lo, f_lo = mid, f_mid
        else:
            hi = mid
    return (lo + hi) / 2


def build_run_path(
    elements: Sequence[Element], design: TurnDesign, delta_m: float = 0.0, tail_m: float = 0.0
) -> RunPath:
    """The smooth path of a run whose nominal movements are `elements`.

    The leader stands `delta_m` past the nominal start, on its heading (where an earlier run
    stopped past its nominal end). `tail_m` asks for that much straight path before the end
    where the turns can be shrunk to leave it (so that the formation stands straight when a
    `newVL` re-places it).
    """
    n = len(elements)
    layout = _Layout(elements, design, delta_m, tail_m)
    if not layout.turns:
        straight = layout.legs[0] - delta_m
        line = (Piece(straight, 0.0, 0.0),) if straight > 1e-12 else ()
        starts = np.concatenate([[0.0], np.cumsum([e.length_m for e in elements])])
        bounds = tuple(float(min(max(b - delta_m, 0.0), max(straight, 0.0))) for b in starts)
        return RunPath(line, bounds, max(-straight, 0.0), (0.0,) * n)
    fitted = layout.fit()
    if isinstance(fitted, int):
        return RunPath((), (0.0,) * (n + 1), 0.0, (0.0,) * n, failure=fitted)
    groups, sols, _pinned = fitted
    nominal_starts = np.concatenate([[0.0], np.cumsum([e.length_m for e in elements])])

    def nominal_at_turn_in(t: _Turn) -> float:
        return float(nominal_starts[t.element])

    def nominal_at_turn_out(t: _Turn) -> float:
        return float(
            nominal_starts[t.element] + (elements[t.element].length_m if t.kind == "arc" else 0.0)
        )

    pieces: list[Piece] = []
    knots_nominal: list[float] = [delta_m]
    knots_smooth: list[float] = [0.0]
    smooth_s = 0.0
    # smooth and nominal extents of the groups, and the elements whose turns they shape
    spans: list[tuple[float, float, float, float, tuple[int, ...]]] = []
    for gi, (group, sol) in enumerate(zip(groups, sols, strict=True)):
        entry_nominal = nominal_at_turn_in(group[0]) - sol.entry_m
        straight = entry_nominal - knots_nominal[-1]
        if straight > 1e-12:
            pieces.append(Piece(straight, 0.0, 0.0))
            smooth_s += straight
        knots_nominal.append(entry_nominal)
        knots_smooth.append(smooth_s)
        pieces.extend(sol.pieces)
        group_length = sum(p.length_m for p in sol.pieces)
        smooth_s += group_length
        exit_nominal = nominal_at_turn_out(group[-1]) + sol.exit_m
        knots_nominal.append(exit_nominal)
        knots_smooth.append(smooth_s)
        turns = tuple(t.element for t in group)
        spans.append((smooth_s - group_length, smooth_s, entry_nominal, exit_nominal, turns))
        del gi
    total_nominal = float(nominal_starts[-1])
    final = total_nominal - knots_nominal[-1]
    if final > 1e-12:
        pieces.append(Piece(final, 0.0, 0.0))
        smooth_s += final
        knots_nominal.append(total_nominal)
        knots_smooth.append(smooth_s)
    overshoot = max(-final, 0.0)
    bounds = np.interp(nominal_starts, knots_nominal, knots_smooth)
    bounds = np.clip(bounds, 0.0, smooth_s)
    bounds[-1] = smooth_s
    path = Path((0.0, 0.0, 0.0), pieces)
    deviation = _deviations(elements, path, spans, delta_m)
    if overshoot > 0.0:
        deviation[-1] = max(deviation[-1], overshoot)
    radii = {
        t.element: t.scale * design.corner_radius_m for g in groups for t in g if t.kind == "corner"
    }
    return RunPath(
        tuple(pieces), tuple(float(b) for b in bounds), overshoot, tuple(deviation), None, radii
    )


def _deviations(
    elements: Sequence[Element],
    local: Path,
    spans: Sequence[tuple[float, float, float, float, tuple[int, ...]]],
    delta_m: float,
) -> list[float]:
    """How far the driven path leaves the nominal path, per element, within the turn shapes.

    The deviation of a point of the driven path is its distance to the nearest point of the
    nominal path (the written one, ending at the run's last waypoint). It is counted against
    the turn of the shape nearest (in the run's order) to that nominal point's element: a
    corner's shape leaves the leg before it too, but the corner is to blame. `local` is the
    run's path from the origin; it is placed at the run's standing pose.
    """
    deviation = [0.0] * len(elements)
    x0, y0, th0 = elements[0].start
    x0 += delta_m * math.cos(th0)
    y0 += delta_m * math.sin(th0)
    c, s = math.cos(th0), math.sin(th0)
    total = sum(e.length_m for e in elements)
    for a, b, na, nb, turns in spans:
        length = max(b - a, nb - na, 1e-6)
        step = min(max(length / 400.0, 0.005), 0.05)
        ss = np.linspace(a, b, max(math.ceil((b - a) / step) + 1, 2))
        lx, ly, _, _, _ = local.evaluate(ss)
        px, py = x0 + c * lx - s * ly, y0 + s * lx + c * ly
        lo, hi = max(na - step, 0.0), min(nb + step, total)
        ns = np.linspace(lo, hi, max(math.ceil((hi - lo) / step) + 1, 2))
        qx, qy, qi = nominal_points(elements, ns)
        block = 256
        for k in range(0, len(px), block):
            dist = np.hypot(
                px[k : k + block, None] - qx[None, :], py[k : k + block, None] - qy[None, :]
            )
            j = np.argmin(dist, axis=1)
            nearest = dist[np.arange(len(j)), j]
            for i, d in zip(qi[j].tolist(), nearest.tolist(), strict=True):
                blamed = min(turns, key=lambda k: (abs(k - i), -k))
                if d > deviation[blamed]:
                    deviation[blamed] = d
    return deviation
