"""The smooth leader's speed profile: as fast as every member's own slot allows, no faster.

A slot at lateral offset d follows the leader's path at v = ṡ·F(λ) and ω = ṡ·W(λ), where ṡ is
the leader's speed and F, W depend only on the geometry at the leader's arc length λ. Slots
keep their distance behind along their own track (plan version 2, `track_station`): the slot
sits at the station σ with Φ_d(σ) = Φ_d(λ − a) − (Δs − a), Φ_d(s) = s − d·θ(s), a the leader's
anchor (its front row), so on a constant offset F = 1 − κ(λ − a)·d and
W = κ(σ)·(1 − κ(λ − a)d)/(1 − κ(σ)d); during a formation change the morph's terms join in —
`slot_on_path` of the plan evaluator computes both. Its accelerations are then

    a = s̈·F + ṡ²·F'        α = s̈·W + ṡ²·W'        (F', W' = d/dλ)

so with u = ṡ² every limit is linear in (u, s̈). On a grid of leader arc lengths with s̈
constant per cell (u linear), F is linear per cell wherever the grid has a node at every
curvature knot (shifted by a), and W is smooth per cell wherever it also has one at every λ at
which a member reaches a knot with its station (Φ_d inverted: `reaching`); between nodes W is
close to linear
on the grid's few centimetres, and the 100 Hz verify-and-slow loop (compiler/__init__.py) catches
what is not. A backward pass (how fast may the leader be here and still stop in time) and a
forward pass (how fast can it get here) give the time-optimal profile within every member's v_max
(capped by the cruise speed), ω_max, a_max and alpha_max, and the leader's own cruise speed and
π/2 rad/s.

Members that share Δs, limits and a constant offset constrain only through their extreme d
(F is linear in d; W lies between the extremes' wherever the stations of a column's members
see the same curvature, and the verification checks the extremes at 100 Hz), so a 32 × 32 grid
costs 32 × 2 members, not 1,024.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from choreo_runtime.plan_eval import (
    ARRAY,
    morph_offsets,
    needs_track_solve,
    slot_on_path,
    track_station,
)

from choreolang.compiler.paths import Array, Path

_ACCEL_RESERVE = 0.9
"""Share of an acceleration limit that the speed alone (ṡ²·F') may use, so that the
profile can always hold its speed and still has some acceleration left."""
_NODE_TOL_M = 1e-7
_MIN_CELL_M = 1e-3
JUMP_DT_S = 0.01
"""Where a slot's turn rate must step (see `_turn_rate_jumps`), the step is at most what its
angular acceleration limit allows over this time: the robots' control period at 100 Hz."""
_STALL_U = 1e-8
"""Below (0.1 mm/s)² the profile would stop inside a movement: no path within the limits."""
_MORPH_STEP_M = 0.005
"""Grid step inside a formation change (elsewhere: `step_m`)."""


@dataclass(frozen=True)
class Limits:
    """A robot's limits: top speed, turn rate, linear and angular acceleration."""

    v_m_s: float
    w_rad_s: float
    a_m_s2: float
    alpha_rad_s2: float


@dataclass(frozen=True)
class OffsetSpan:
    """A slot's offset over leader arc lengths [lam0_m, lam1_m]: constant, or a morph."""

    lam0_m: float
    lam1_m: float
    offset_from: tuple[float, float]
    offset_to: tuple[float, float]
    anchor_m: float = 0.0
    """The leader's own-track anchor (plan version 2, `slot_on_path`)."""

    @property
    def morphs(self) -> bool:
        """Whether the offset changes over the span."""
        return self.offset_from != self.offset_to


@dataclass(frozen=True)
class Member:
    """A slot the profile must respect: its offsets over the run and its robot's limits."""

    spans: tuple[OffsetSpan, ...]
    limits: Limits


@dataclass(frozen=True)
class SpeedCap:
    """Over leader arc lengths [lam0_m, lam1_m] the leader may not exceed `leader_m_s` (a
    movement's cruise speed, or an arc's speed) and no slot `cruise_m_s`."""

    lam0_m: float
    lam1_m: float
    leader_m_s: float
    cruise_m_s: float


@dataclass(frozen=True)
class Profile:
    """A speed profile on leader arc-length nodes: u = ṡ² at every node, times from the start.

    `reverses` is the first arc length at which some member's slot would have to drive
    backwards, or at which the limits leave no speed at all (or None): the geometry is
    infeasible there.
    """

    lam_m: Array
    u: Array
    t_s: Array
    reverses: float | None = None

    @property
    def duration_s(self) -> float:
        """How long the run takes."""
        return float(self.t_s[-1])

    def time_at(self, lam_m: float) -> float:
        """When the leader passes arc length `lam_m` (exact for nodes; the profile is
        constant-acceleration between nodes)."""
        lam = self.lam_m
        j = int(np.clip(np.searchsorted(lam, lam_m, side="right") - 1, 0, len(lam) - 1))
        if j >= len(lam) - 1:
            return float(self.t_s[-1])
        h = lam[j + 1] - lam[j]
        u0, u1 = self.u[j], self.u[j + 1]
        x = lam_m - lam[j]
        if x <= 0.0:
            return float(self.t_s[j])
        ux = u0 + (u1 - u0) * x / h
        return float(self.t_s[j] + 2.0 * x / (math.sqrt(u0) + math.sqrt(max(ux, 0.0))))


def _turning(path: Path) -> Callable[[Array], tuple[Array, Array, Array]]:
    def turning_at(s: Array) -> tuple[Array, Array, Array]:
        _, _, theta, kappa, dkappa = path.evaluate(s)
        return theta, kappa, dkappa

    return turning_at


def factors(path: Path, lam: Array, spans: Sequence[OffsetSpan]) -> tuple[Array, ...]:
    """(F, W): a slot's speed and turn rate per unit of leader speed at leader arc lengths
    (the plan evaluator's own-track slot, `slot_on_path`, on the compiler's exact path)."""
    speed = np.zeros_like(lam)
    turn = np.zeros_like(lam)
    for span in spans:
        mask = (lam >= span.lam0_m - _NODE_TOL_M) & (lam <= span.lam1_m + _NODE_TOL_M)
        if not mask.any():
            continue
        at = lam[mask]
        if span.morphs:
            offsets = morph_offsets(
                ARRAY,
                at,
                span.lam0_m,
                span.lam1_m - span.lam0_m,
                span.offset_from,
                span.offset_to,
            )
        else:
            ds, d = span.offset_from
            offsets = (ds, 0.0, 0.0, d, 0.0, 0.0)
        own_track = needs_track_solve(span.offset_from, span.offset_to, span.anchor_m)
        _, _, _, v, w = slot_on_path(
            ARRAY,
            path.evaluate,
            path.heading,
            _turning(path),
            at,
            offsets,
            own_track,
            span.anchor_m,
        )
        speed[mask] = v
        turn[mask] = w
    return speed, turn


def station_of(path: Path, lam: Array, span: OffsetSpan) -> Array:
    """The own-track station σ on `path` of a slot with `span`'s offsets at leader arc lengths
    `lam` (the plan evaluator's `track_station`, from the span's anchor)."""
    lam = np.asarray(lam, dtype=float)
    if span.morphs:
        ds, _, _, d, _, _ = morph_offsets(
            ARRAY, lam, span.lam0_m, span.lam1_m - span.lam0_m, span.offset_from, span.offset_to
        )
    else:
        ds, d = span.offset_from
    if not needs_track_solve(span.offset_from, span.offset_to, span.anchor_m):
        return np.asarray(lam - ds)
    at = lam - span.anchor_m
    theta, kappa = path.heading(at)
    return np.asarray(track_station(ARRAY, path.heading, at, theta, ds - span.anchor_m, d, kappa))


def reaching(path: Path, stations: Array, span: OffsetSpan) -> Array:
    """The leader arc lengths at which a constant own-track slot (`span`) reaches `stations`
    on the path: Φ_d inverted, `track_station` with the distance negated."""
    stations = np.asarray(stations, dtype=float)
    ds, d = span.offset_from
    if not needs_track_solve(span.offset_from, span.offset_to, span.anchor_m):
        return stations + ds
    a = span.anchor_m
    theta, kappa = path.heading(stations)
    return a + np.asarray(track_station(ARRAY, path.heading, stations, theta, a - ds, d, kappa))


def _turn_rate_jumps(path: Path, member: Member) -> list[tuple[float, float, float]]:
    """(leader arc length, size of the step in W, alpha limit) wherever a morphing slot's
    station or its leader passes a path knot at which dκ/ds changes: its turn rate may step
    there (see `factors`; the step is 0 where it only kinks, and the node is still wanted)."""
    out: list[tuple[float, float, float]] = []
    if not path.pieces:
        return out
    # beyond both ends the path runs straight: dκ/ds is 0 there
    slopes = np.array([0.0] + [(p.kappa1 - p.kappa0) / p.length_m for p in path.pieces] + [0.0])
    knots = path.knots[np.abs(np.diff(slopes)) > 1e-9]
    for span in member.spans:
        if not span.morphs:
            continue

        def sigma(lam: float, span: OffsetSpan = span) -> float:
            return float(station_of(path, np.array([lam]), span)[0])

        lo_s, hi_s = sigma(span.lam0_m), sigma(span.lam1_m)
        behind = knots + span.anchor_m
        crossings = behind[(behind > span.lam0_m) & (behind < span.lam1_m)].tolist()
        for knot in knots[(knots > lo_s) & (knots < hi_s)].tolist():
            a, b = span.lam0_m, span.lam1_m
            for _ in range(60):  # sigma is increasing wherever the slot drives forward
                mid = (a + b) / 2
                a, b = (mid, b) if sigma(mid) < knot else (a, mid)
            crossings.append((a + b) / 2)
        for at in crossings:
            _, w = factors(path, np.array([at - 1e-6, at + 1e-6]), [span])
            out.append((at, abs(float(w[1] - w[0])), member.limits.alpha_rad_s2))
    return out


_CURVE_SPLIT = 0.25
"""A cell of a member whose turn rate curves (`_turn_rate_curves`) is halved while its turn
rate at the middle is more than this share of the rise across it off the straight line (the
parabola's end slopes then differ from the secant by at most this share)."""
_CURVE_ROUNDS = 4


def _turn_rate_curves(member: Member) -> bool:
    """Whether a member's W is not linear per cell: an own-track slot at a constant offset (its
    station reaches curvature at its own pace, and W carries 1/(1 − κ(σ)d)). Morphs are on a
    fine grid with nodes where their turn rate steps (`_turn_rate_jumps`), where a parabola
    through a step would mislead."""
    return any(
        not s.morphs and needs_track_solve(s.offset_from, s.offset_to, s.anchor_m)
        for s in member.spans
    )


def _refine(path: Path, lam: Array, curved: Sequence[Member]) -> Array:
    """`lam` with the cells halved where a curved member's turn rate bends (see _CURVE_SPLIT);
    after the first round only the halves of split cells are looked at again."""
    if not curved:
        return lam
    values = [factors(path, lam, m.spans)[1] for m in curved]
    candidates = np.ones(len(lam) - 1, dtype=bool)
    for _ in range(_CURVE_ROUNDS):
        idx = np.nonzero(candidates & (np.diff(lam) > 2.0 * _MIN_CELL_M))[0]
        if not len(idx):
            break
        mid = 0.5 * (lam[idx] + lam[idx + 1])
        split = np.zeros(len(idx), dtype=bool)
        middles = []
        for member, turn in zip(curved, values, strict=True):
            middle = factors(path, mid, member.spans)[1]
            bend = np.abs(middle - 0.5 * (turn[idx] + turn[idx + 1]))
            split |= 4.0 * bend > _CURVE_SPLIT * np.abs(turn[idx + 1] - turn[idx]) + 1e-9
            middles.append(middle)
        if not split.any():
            break
        order = np.argsort(np.concatenate([lam, mid[split]]), kind="stable")
        lam = np.concatenate([lam, mid[split]])[order]
        values = [
            np.concatenate([turn, middle[split]])[order]
            for turn, middle in zip(values, middles, strict=True)
        ]
        new = np.concatenate(
            [np.zeros(len(order) - int(split.sum()), bool), np.ones(int(split.sum()), bool)]
        )[order]
        candidates = new[:-1] | new[1:]
    return lam


def _grid(
    path: Path,
    lam0: float,
    lam1: float,
    members: Sequence[Member],
    extra: Sequence[float],
    step_m: float,
) -> Array:
    n = max(1, math.ceil((lam1 - lam0) / step_m))
    nodes = [np.linspace(lam0, lam1, n + 1)]
    knots = path.knots
    nodes.append(knots[(knots > lam0) & (knots < lam1)])
    shifts = set()
    for m in members:
        for span in m.spans:
            nodes.append(np.array([span.lam0_m, span.lam1_m]))
            if not span.morphs:
                shifts.add(span)
            else:
                # a morph's turn rate changes fast near its ends: resolve it finely
                fine = max(8, math.ceil((span.lam1_m - span.lam0_m) / min(step_m, _MORPH_STEP_M)))
                nodes.append(np.linspace(span.lam0_m, span.lam1_m, fine + 1))
    exact = [knots[(knots > lam0 + _MIN_CELL_M) & (knots < lam1 - _MIN_CELL_M)]]
    for span in sorted(shifts, key=repr):
        a, b = span.lam0_m, span.lam1_m
        # where its station reaches a knot, and (F = 1 − κ(λ − anchor)·d) where λ − anchor does
        shifted = np.concatenate([reaching(path, knots, span), knots + span.anchor_m])
        lo, hi = max(a, lam0) + _MIN_CELL_M, min(b, lam1) - _MIN_CELL_M
        exact.append(shifted[(shifted > lo) & (shifted < hi)])
    nodes.append(np.asarray(extra, dtype=float))
    nodes.extend(exact)
    grid = np.unique(np.clip(np.concatenate(nodes), lam0, lam1))
    # Nodes closer than a millimetre merge: a cell that short would turn a jump of a slot's
    # turn rate (where dκ/ds jumps under a morphing slot) into an arbitrarily steep slope.
    # The knots stay where they are, the path's own (they become leader samples, which the
    # plan's interpolation needs at every change of dκ/ds) and those each constant slot sees
    # (the profile is exact only with them).
    fixed = np.zeros(len(grid), dtype=bool)
    for points in exact:
        fixed[np.searchsorted(grid, np.clip(points, lam0, lam1))] = True
    fixed[0] = fixed[-1] = True
    keep: list[int] = []
    for k in range(len(grid)):
        if keep and grid[k] - grid[keep[-1]] < _MIN_CELL_M:
            if fixed[k] and not fixed[keep[-1]]:
                keep[-1] = k
            elif fixed[k] and fixed[keep[-1]]:
                keep.append(k)
            continue
        keep.append(k)
    out: Array = grid[keep]
    if len(out) == 2 and lam1 > lam0:
        # A movement shorter than a grid step (or than two cells): it starts and ends at
        # rest, which one cell of constant acceleration cannot do — it needs a node between.
        out = np.array([lam0, 0.5 * (lam0 + lam1), lam1])
    return out


def speed_profile(
    path: Path,
    lam0_m: float,
    lam1_m: float,
    members: Sequence[Member],
    leader_caps: Sequence[SpeedCap],
    leader_w_rad_s: float,
    leader_a_m_s2: float,
    slowdowns: Sequence[tuple[float, float, float]] = (),
    step_m: float = 0.04,
) -> Profile:
    """The time-optimal profile from rest at `lam0_m` to rest at `lam1_m` (see the module doc).

    `leader_caps` bound the leader's own speed (the cruise speed of each movement, an arc's
    speed); every member's speed is bounded by its v_max and by the cruise cap in force there.
    `slowdowns` are (lam0, lam1, factor) windows in which every speed limit is multiplied by
    factor (the verification's local corrections; overlapping windows multiply).
    """
    extra = [c.lam0_m for c in leader_caps] + [c.lam1_m for c in leader_caps]
    extra += [w[0] for w in slowdowns] + [w[1] for w in slowdowns]
    crossings = [j for m in members for j in _turn_rate_jumps(path, m)]
    extra += [j[0] for j in crossings]
    jumps = [j for j in crossings if j[1] > 1e-6]
    lam = _grid(path, lam0_m, lam1_m, members, extra, step_m)
    curved = [m for m in members if _turn_rate_curves(m)]
    lam = _refine(path, lam, curved)
    mid = 0.5 * (lam[1:] + lam[:-1])
    n = len(lam)
    h = np.diff(lam)
    factor = np.ones(n)
    for a, b, f in slowdowns:
        factor[(lam >= a - _NODE_TOL_M) & (lam <= b + _NODE_TOL_M)] *= f

    # the caps per node: the lower where two movements meet
    lead: Array = np.full(n, np.inf)
    cruise: Array = np.full(n, np.inf)
    for cap in leader_caps:
        inside = (lam >= cap.lam0_m - _NODE_TOL_M) & (lam <= cap.lam1_m + _NODE_TOL_M)
        lead[inside] = np.minimum(lead[inside], cap.leader_m_s)
        cruise[inside] = np.minimum(cruise[inside], cap.cruise_m_s)
    lead = np.where(np.isfinite(lead), lead, min(c.leader_m_s for c in leader_caps))
    cruise = np.where(np.isfinite(cruise), cruise, min(c.cruise_m_s for c in leader_caps))
    _, _, _, kappa, _ = path.evaluate(lam)
    vcap = lead * factor
    with np.errstate(divide="ignore"):
        vcap = np.minimum(vcap, leader_w_rad_s * factor / np.abs(kappa))
    ucap = vcap**2
    sdd_bound: Array = np.full(n - 1, leader_a_m_s2)
    rows: list[list[tuple[float, float, float]]] = [[] for _ in range(n - 1)]
    reverses = None
    for m in members:
        speed, turn = factors(path, lam, m.spans)
        bad = np.nonzero(speed <= 1e-9)[0]
        if len(bad):
            first = float(lam[bad[0]])
            reverses = first if reverses is None else min(reverses, first)
            continue
        lim = m.limits
        v_lim = np.minimum(lim.v_m_s, cruise) * factor
        with np.errstate(divide="ignore"):
            ucap = np.minimum(ucap, (v_lim / speed) ** 2)
            ucap = np.minimum(ucap, (lim.w_rad_s * factor / np.abs(turn)) ** 2)
        secant = np.diff(speed) / h
        slopes = [(speed, secant, secant, lim.a_m_s2)]
        if m in curved:
            # W is not linear per cell: its slope at each end of the cell from the parabola
            # through both ends and the middle
            _, middle = factors(path, mid, m.spans)
            w0, w1 = turn[:-1], turn[1:]
            slope0 = (4.0 * middle - 3.0 * w0 - w1) / h
            slope1 = (3.0 * w1 + w0 - 4.0 * middle) / h
            slopes.append((turn, slope0, slope1, lim.alpha_rad_s2))
        else:
            secant = np.diff(turn) / h
            slopes.append((turn, secant, secant, lim.alpha_rad_s2))
        for values, slope0, slope1, limit in slopes:
            limit_c = np.full(n - 1, limit)
            steepest = np.maximum(np.abs(slope0), np.abs(slope1))
            with np.errstate(divide="ignore"):
                hold = _ACCEL_RESERVE * limit_c / steepest
            ucap[:-1] = np.minimum(ucap[:-1], hold)
            ucap[1:] = np.minimum(ucap[1:], hold)
            flat = steepest <= 1e-12
            mag = np.maximum(np.abs(values[:-1]), np.abs(values[1:]))
            with np.errstate(divide="ignore"):
                sdd_bound = np.where(flat, np.minimum(sdd_bound, limit_c / mag), sdd_bound)
            for j in np.nonzero(~flat)[0].tolist():
                two_h = 2.0 * h[j]
                f0, f1, a = values[j], values[j + 1], limit_c[j]
                fp0, fp1 = slope0[j], slope1[j]
                # value at end 0 = p·u1 + q·u0, at end 1 likewise (s̈ = (u1 − u0) / 2h)
                rows[j].append((f0 / two_h, fp0 - f0 / two_h, a))
                rows[j].append((f1 / two_h + fp1, -f1 / two_h, a))
    for at, jump, alpha in jumps:
        # a slot's turn rate steps here: keep the step within what the limit allows in one
        # sampling period of the robots' controllers (and of the acceptance checks)
        j = int(np.argmin(np.abs(lam - at)))
        ucap[j] = min(ucap[j], (_ACCEL_RESERVE * alpha * JUMP_DT_S * factor[j] / jump) ** 2)
    ucap[0] = ucap[-1] = 0.0
    if reverses is not None:
        return Profile(lam, np.zeros(n), np.zeros(n), reverses)
    u = _passes(h, ucap, sdd_bound, rows)
    stall = np.nonzero(u[1:-1] < _STALL_U)[0]
    if len(stall):  # the limits leave no speed at all here: a stop inside a movement
        return Profile(lam, u, np.zeros(n), float(lam[stall[0] + 1]))
    root = np.sqrt(np.maximum(u, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        dt = 2.0 * h / (root[:-1] + root[1:])
    t = np.concatenate([[0.0], np.cumsum(dt)])
    return Profile(lam, u, t)


def _passes(
    h: Array,
    ucap: Array,
    sdd_bound: Array,
    rows: list[list[tuple[float, float, float]]],
) -> Array:
    n = len(ucap)
    cap = ucap.tolist()
    hh = h.tolist()
    bound = sdd_bound.tolist()
    back = [0.0] * n
    for j in range(n - 2, -1, -1):
        u1 = back[j + 1]
        best = min(cap[j], u1 + 2.0 * hh[j] * bound[j])
        for p, q, a in rows[j]:
            if q > 0.0:
                best = min(best, (a - p * u1) / q)
            elif q < 0.0:
                best = min(best, (-a - p * u1) / q)
        back[j] = max(best, 0.0)
    forward = [0.0] * n
    for j in range(n - 1):
        u0 = forward[j]
        best = min(cap[j + 1], back[j + 1], u0 + 2.0 * hh[j] * bound[j])
        for p, q, a in rows[j]:
            if p > 0.0:
                best = min(best, (a - q * u0) / p)
            elif p < 0.0:
                best = min(best, (-a - q * u0) / p)
        forward[j + 1] = max(best, 0.0)
    forward[-1] = 0.0
    return np.array(forward)


def sample_profile(profile: Profile, path: Path, dt_max_s: float = 0.05) -> Array:
    """Leader samples [t, x, y, theta, v, omega, s, kappa] of a profile (t from its start).

    Samples sit at every node where the acceleration changes and at every path knot, and
    between them at most `dt_max_s` apart; s(t) is exactly quadratic between them, as the
    plan's interpolation assumes.
    """
    lam, u, t = profile.lam_m, profile.u, profile.t_s
    if len(lam) < 2 or lam[-1] - lam[0] <= 0.0:
        x, y, th, _, _ = path.evaluate(lam[:1])
        return np.array([[0.0, x[0], y[0], th[0], 0.0, 0.0, lam[0], 0.0]])
    h = np.diff(lam)
    acc = np.diff(u) / (2.0 * h)
    knots = set(np.round(path.knots, 9).tolist())
    keep = [0]
    for j in range(1, len(lam) - 1):
        if abs(acc[j] - acc[j - 1]) > 1e-9 * (1.0 + abs(acc[j])) or round(lam[j], 9) in knots:
            keep.append(j)
    keep.append(len(lam) - 1)
    ts: list[Array] = []
    ss: list[Array] = []
    vs: list[Array] = []
    root = np.sqrt(np.maximum(u, 0.0))
    for a, b in itertools.pairwise(keep):
        span = t[b] - t[a]
        k = max(1, math.ceil(span / dt_max_s - 1e-9))
        tau = np.arange(k) * (span / k)
        accel = acc[a]
        ts.append(t[a] + tau)
        ss.append(lam[a] + root[a] * tau + 0.5 * accel * tau * tau)
        vs.append(root[a] + accel * tau)
    ts.append(t[-1:])
    ss.append(lam[-1:])
    vs.append(np.zeros(1))
    t_all = np.concatenate(ts)
    s_all = np.minimum(np.concatenate(ss), lam[-1])
    v_all = np.maximum(np.concatenate(vs), 0.0)
    x, y, th, kappa, _ = path.evaluate(s_all)
    return np.stack([t_all, x, y, th, v_all, v_all * kappa, s_all, kappa], axis=1)
