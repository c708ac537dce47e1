"""The arithmetic of plan evaluation: interpolation tables, profiles and the slot kinematics.

Every formula is written once and runs on two backends: `SCALAR` (Python floats, `math`,
`bisect` — fast for a robot asking for one slot at 10–50 Hz) and `ARRAY` (numpy arrays — for
the verifier and the simulator asking for thousands of times at once). The backends differ only
in how they branch, search and gather, so the scalar and vectorised answers are the same
numbers.

Notation (docs/plan-format.md has the full story): a leader's sample rows give its arc length
`s` over time and its path (x, y, theta, kappa) over arc length. Both are interpolated by C1
piecewise-cubic Hermite polynomials whose slopes are the sampled derivatives (v = ds/dt,
cos/sin theta = dx/ds, dy/ds, kappa = dtheta/ds), so the interpolant passes through every
sample and is exact for constant-acceleration speed profiles and clothoid paths.

Slots (plan version 2, "own-track"): a slot at offset (Δs, d) sits at lateral d off the
leader's path at the station σ that lies Δs behind the leader *along the slot's own track*,
the offset curve at d, whose arc length is Φ_d(s) = s − d·θ(s) up to a constant:
Φ_d(σ) = Φ_d(λ) − Δs. Robots of one column therefore keep their written gap in every turn.
Version 1 used σ = λ − Δs (the Frenet rule), which squeezes a column on the inner side of a
turn by (1 − κd).

A leader's scalar evaluations that every robot of its formation asks for alike at one plan
time (its arc length, its heading at λ − anchor, a row's path point) are remembered by
argument (`Recalled`): bit for bit what evaluating afresh gives.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from functools import partial
from typing import Any, Callable, Dict, Generic, List, Tuple, TypeVar

import numpy as np

# The quintic "smootherstep" 6u^5 - 15u^4 + 10u^3: zero first and second derivatives at both
# ends, so a morph or a turn starts and ends without a jump in speed or turn rate.
SMOOTH_PEAK_SLOPE = 15.0 / 8.0
"""max |dσ/du| of the profile, reached at u = 1/2."""
SMOOTH_PEAK_CURVATURE = 10.0 / math.sqrt(3.0)
"""max |d²σ/du²| of the profile, reached at u = 1/2 ∓ 1/(2√3)."""

# Below this squared speed-direction norm the direction of travel is undefined (the slot sits
# on its path's centre of curvature); the heading correction is then taken as not turning.
_DIRECTION_EPS = 1e-18


def smooth_profile(u: Any) -> Tuple[Any, Any, Any]:
    """σ(u), σ'(u), σ''(u) of the smootherstep for u in [0, 1] (scalar or array)."""
    one_minus = 1.0 - u
    sigma = u * u * u * (10.0 + u * (-15.0 + 6.0 * u))
    dsigma = 30.0 * u * u * one_minus * one_minus
    ddsigma = 60.0 * u * one_minus * (1.0 - 2.0 * u)
    return sigma, dsigma, ddsigma


class _ScalarOps:
    """Backend for one evaluation at a time: Python floats."""

    sin = staticmethod(math.sin)
    cos = staticmethod(math.cos)
    atan2 = staticmethod(math.atan2)
    hypot = staticmethod(math.hypot)
    fabs = staticmethod(abs)

    @staticmethod
    def clip(x: float, lo: float, hi: float) -> float:
        return lo if x < lo else (hi if x > hi else x)

    @staticmethod
    def where(cond: bool, a: float, b: float) -> float:
        return a if cond else b

    @staticmethod
    def rows(table: "CubicTable", x: float) -> Tuple[float, ...]:
        i = bisect_right(table.knots_list, x) - 1
        last = len(table.rows_list) - 1
        return table.rows_list[0 if i < 0 else (last if i > last else i)]

    @staticmethod
    def iterate(update: Callable[..., Any], state: Tuple[Any, ...], limit: int) -> Tuple[Any, ...]:
        """Apply `update(*state) -> (state, done)` until done, at most `limit` times."""
        for _ in range(limit):
            state, done = update(*state)
            if done:
                break
        return state


class _ArrayOps:
    """Backend for many evaluations at once: numpy arrays of equal shape."""

    sin = staticmethod(np.sin)
    cos = staticmethod(np.cos)
    atan2 = staticmethod(np.arctan2)
    hypot = staticmethod(np.hypot)
    fabs = staticmethod(np.abs)
    clip = staticmethod(np.clip)
    where = staticmethod(np.where)

    @staticmethod
    def rows(table: "CubicTable", x: np.ndarray) -> np.ndarray:
        i = np.searchsorted(table.knots, x, side="right") - 1
        np.clip(i, 0, len(table.rows_list) - 1, out=i)
        # Gathered column by column, so that rows(...)[j] is column j for both backends and
        # every column is contiguous for the arithmetic that follows.
        return np.take(table.columns, i, axis=1)

    @staticmethod
    def iterate(update: Callable[..., Any], state: Tuple[Any, ...], limit: int) -> Tuple[Any, ...]:
        """`_ScalarOps.iterate` element by element: an element that is done stops changing,
        so every element sees exactly the updates the scalar backend would give it."""
        shape = np.broadcast(*state).shape
        full = [np.array(np.broadcast_to(x, shape), dtype=float).ravel() for x in state]
        active = np.arange(full[0].size)
        for _ in range(limit):
            if not active.size:
                break
            new, done = update(*(x[active] for x in full))
            for j, values in enumerate(new):
                full[j][active] = values
            active = active[~done]
        return tuple(x.reshape(shape) for x in full)


SCALAR = _ScalarOps()
ARRAY = _ArrayOps()


class CubicTable:
    """Several C1 piecewise-cubic Hermite channels over one strictly increasing knot vector.

    Row k holds the interval's left knot, then for every channel the power-basis coefficients
    c0..c3 of value(x) = c0 + c1·h + c2·h² + c3·h³ with h = x − knot_k.
    """

    def __init__(self, knots: np.ndarray, channels: List[Tuple[np.ndarray, np.ndarray]]) -> None:
        if len(knots) < 2:
            raise ValueError("CubicTable needs at least two knots")
        h = np.diff(knots)
        columns = [knots[:-1]]
        for values, slopes in channels:
            secant = np.diff(values) / h
            m0 = slopes[:-1]
            m1 = slopes[1:]
            columns += [
                values[:-1],
                m0,
                (3.0 * secant - 2.0 * m0 - m1) / h,
                (m0 + m1 - 2.0 * secant) / (h * h),
            ]
        self.knots = np.ascontiguousarray(knots, dtype=float)
        self.knots.flags.writeable = False
        self.rows = np.ascontiguousarray(np.stack(columns, axis=1))
        self.rows.flags.writeable = False
        self.columns = np.ascontiguousarray(self.rows.T)
        self.columns.flags.writeable = False
        self.knots_list = self.knots.tolist()
        self.rows_list = [tuple(row) for row in self.rows.tolist()]
        self.first = float(knots[0])
        self.last = float(knots[-1])


def _monotone_slopes(t: np.ndarray, s: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Sampled speeds limited so that the cubic s(t) never runs backwards.

    Fritsch–Carlson: a Hermite cubic is monotone when both end slopes lie within three times
    its secant slope. Consistent samples are left alone (an interval of constant acceleration
    from rest has end slopes of 0 and twice its secant); the limiter only matters where a
    generator wrote a speed that its arc lengths contradict.
    """
    secant = np.diff(s) / np.diff(t)
    limit = np.full(len(s), np.inf)
    limit[:-1] = np.minimum(limit[:-1], 3.0 * secant)
    limit[1:] = np.minimum(limit[1:], 3.0 * secant)
    return np.clip(v, 0.0, limit)


def _turning(r: Any, j: int, h: Any) -> Tuple[Any, Any, Any]:
    """theta, its slope kappa and kappa's slope from the heading cubic whose coefficients are
    r[j..j+3], at h past the interval's knot."""
    c0, c1, c2, c3 = r[j : j + 4]
    theta = c0 + h * (c1 + h * (c2 + h * c3))
    kappa = c1 + h * (2.0 * c2 + 3.0 * h * c3)
    dkappa = 2.0 * c2 + 6.0 * h * c3
    return theta, kappa, dkappa


def _kappa_bounds(row: Tuple[float, ...], a: float, b: float) -> Tuple[float, float, float]:
    """Curvature of a path table row at arc lengths a and b and at its extremum between them
    (a repeated where there is none): κ is the quadratic c1 + 2·c2·h + 3·c3·h²."""
    c1, c2, c3 = row[10], row[11], row[12]
    ha, hb = a - row[0], b - row[0]
    points = [ha, hb, ha]
    if c3 != 0.0 and ha < -c2 / (3.0 * c3) < hb:
        points[2] = -c2 / (3.0 * c3)
    k0, k1, k2 = (c1 + h * (2.0 * c2 + 3.0 * h * c3) for h in points)
    return k0, k1, k2


RECALLED = 64
"""How many results a `Recalled` function keeps; beyond this it starts afresh."""

_R = TypeVar("_R")


class Recalled(Generic[_R]):
    """A leader's function of one float for the scalar backend, its latest results kept by
    argument. Every robot of a formation evaluates the same leader at the same plan time in
    its control step (its arc length then, and for an own-track slot its heading
    `anchor` behind), and the robots of one row the same path point: in one process (the
    simulator's robots share one plan) these are computed once. The same argument gives the
    same floats, so every answer is exactly that of evaluating afresh; 0.0 and -0.0, one key
    for a dict, are never kept."""

    __slots__ = ("function", "results")

    def __init__(self, function: Callable[[float], _R]) -> None:
        self.function = function
        self.results: Dict[float, _R] = {}

    def __call__(self, x: float) -> _R:
        results = self.results
        found = results.get(x)
        if found is None:
            found = self.function(x)
            if x != 0.0:
                if len(results) >= RECALLED:
                    results.clear()
                results[x] = found
        return found


class LeaderTable:
    """One leader's interpolants: arc length over time, and its path over arc length."""

    def __init__(self, leader_id: str, samples: np.ndarray, anchor: float = 0.0) -> None:
        t, x, y, theta, v, _omega, s, kappa = (samples[:, j] for j in range(8))
        self.leader_id = leader_id
        # Own-track slots measure their distance behind from `anchor` metres of path behind
        # the leader (plan version 2; see `slot_on_path`).
        self.anchor = float(anchor)
        theta = np.unwrap(theta)
        if len(t) == 1:
            # A leader with one sample never moves: hold it with a flat second sample.
            t = np.array([t[0], t[0] + 1.0])
            s = np.array([s[0], s[0]])
            v = np.zeros(2)
        self.time = CubicTable(t, [(s, _monotone_slopes(t, s, v))])

        # Knots of the path: distinct arc lengths. Samples at rest repeat an arc length (the
        # validator made sure they repeat the pose too); creeping steps below a micrometre
        # carry no geometry and would only make the cubic's coefficients explode.
        keep = [0]
        for k in range(1, len(s)):
            if s[k] - s[keep[-1]] >= 1e-6:
                keep.append(k)
        idx = np.array(keep)
        ks, kx, ky, kth, kkap = s[idx], x[idx], y[idx], theta[idx], kappa[idx]
        if len(idx) == 1:
            # A path of one point: extend it straight along its heading (kappa 0), which is
            # also what evaluation does beyond either end of any path.
            ks = np.array([ks[0], ks[0] + 1.0])
            kx = np.array([kx[0], kx[0] + math.cos(kth[0])])
            ky = np.array([ky[0], ky[0] + math.sin(kth[0])])
            kth = np.array([kth[0], kth[0]])
            kkap = np.zeros(2)
        self.path = CubicTable(ks, [(kx, np.cos(kth)), (ky, np.sin(kth)), (kth, kkap)])
        # The heading channel alone, for the station solve (a third of the gathering).
        self.heading = CubicTable(ks, [(kth, kkap)])
        # A path whose heading never changes: every slot rule is σ = λ − Δs on it.
        self.straight = bool(np.all(self.path.rows[:, 10:13] == 0.0))
        bounds = np.array(
            [
                _kappa_bounds(row, self.path.knots_list[k], self.path.knots_list[k + 1])
                for k, row in enumerate(self.path.rows_list)
            ]
        )
        self._kappa_min = bounds.min(axis=1)
        self._kappa_max = bounds.max(axis=1)
        # The scalar evaluations every robot on this leader asks for alike (`Recalled`).
        self.recalled_s = Recalled(partial(self.s_at, SCALAR))
        self.recalled_path = Recalled(partial(self.path_at, SCALAR))
        self.recalled_turning = Recalled(partial(self.turning_at, SCALAR))

    def s_at(self, ops: Any, t: Any) -> Tuple[Any, Any]:
        """Arc length s (m) and its rate ds/dt (m/s) at time t; held before and after."""
        table = self.time
        tc = ops.clip(t, table.first, table.last)
        r = ops.rows(table, tc)
        h = tc - r[0]
        s = r[1] + h * (r[2] + h * (r[3] + h * r[4]))
        sdot = r[2] + h * (2.0 * r[3] + 3.0 * h * r[4])
        return s, ops.where(tc == t, sdot, 0.0)

    def path_at(self, ops: Any, s: Any) -> Tuple[Any, Any, Any, Any, Any]:
        """Path point (x, y), heading theta, curvature kappa and dkappa/ds at arc length s.

        Beyond either end the path continues straight along the end heading (kappa 0): behind
        the first sample that is where a row behind the leader waits before it starts.
        """
        table = self.path
        sc = ops.clip(s, table.first, table.last)
        r = ops.rows(table, sc)
        h = sc - r[0]
        theta, kappa, dkappa = _turning(r, 9, h)
        beyond = s - sc
        x = r[1] + h * (r[2] + h * (r[3] + h * r[4])) + beyond * ops.cos(theta)
        y = r[5] + h * (r[6] + h * (r[7] + h * r[8])) + beyond * ops.sin(theta)
        inside = beyond == 0.0
        return x, y, theta, ops.where(inside, kappa, 0.0), ops.where(inside, dkappa, 0.0)

    def kappa_range(self, s0: float, s1: float) -> Tuple[float, float]:
        """(min, max) of the path's curvature over arc lengths [s0, s1] (0 beyond the ends)."""
        table = self.path
        out = [0.0] if (s0 < table.first or s1 > table.last) else []
        lo, hi = max(s0, table.first), min(s1, table.last)
        if lo <= hi:
            last_row = len(table.rows_list) - 1
            first = min(max(bisect_right(table.knots_list, lo) - 1, 0), last_row)
            last = min(max(bisect_right(table.knots_list, hi) - 1, 0), last_row)
            # the partial intervals at both ends exactly, whole ones from the table's bounds
            for k in {first, last}:
                a = max(lo, table.knots_list[k])
                b = min(hi, table.knots_list[k + 1])
                out.extend(_kappa_bounds(table.rows_list[k], a, b))
            if last > first + 1:
                out.append(float(self._kappa_min[first + 1 : last].min()))
                out.append(float(self._kappa_max[first + 1 : last].max()))
        return min(out), max(out)

    def heading_at(self, ops: Any, s: Any) -> Tuple[Any, Any]:
        """(theta, kappa) of `path_at`, without the position."""
        theta, kappa, _ = self.turning_at(ops, s)
        return theta, kappa

    def turning_at(self, ops: Any, s: Any) -> Tuple[Any, Any, Any]:
        """(theta, kappa, dkappa/ds) of `path_at`, without the position."""
        table = self.heading
        sc = ops.clip(s, table.first, table.last)
        r = ops.rows(table, sc)
        theta, kappa, dkappa = _turning(r, 1, sc - r[0])
        inside = s == sc
        return theta, ops.where(inside, kappa, 0.0), ops.where(inside, dkappa, 0.0)

    def pose_at(self, ops: Any, t: Any) -> Tuple[Any, Any, Any]:
        """The leader's (x, y, theta) at time t."""
        s, _ = self.s_at(ops, t)
        x, y, theta, _, _ = self.path_at(ops, s)
        return x, y, theta


TRACK_TOL_M = 1e-10
"""The station solve stops after a Newton step shorter than this (both backends alike)."""
TRACK_MAX_STEPS = 100
"""At most this many steps (safeguarded Newton converges in a handful wherever 1 − κd > 0)."""
_TRACK_MIN_SLOPE = 1e-3
"""dΦ/dσ = 1 − κd is at least this in the Newton step, so that every step heads for the root."""
_TRACK_FAR_M = 1e12
"""The initial bracket of the station: everywhere."""


def track_station(
    ops: Any,
    heading_at: Callable[[Any], Tuple[Any, Any]],
    lam: Any,
    theta_lam: Any,
    ds: Any,
    d: Any,
    kappa_lam: Any = 0.0,
) -> Any:
    """The station σ of an own-track slot: Φ_d(σ) = Φ_d(λ) − Δs with Φ_d(s) = s − d·θ(s).

    `heading_at(s)` gives the path's (theta, kappa) at s (theta unwrapped and constant beyond
    the ends, kappa 0 there; anything after those two is ignored, so `turning_at` will do);
    `theta_lam`, `kappa_lam` are theta and kappa at λ. Φ_d increases wherever 1 − κd > 0, so
    the root is unique there; Newton from
    σ = λ − Δs / (1 − κ(λ)d) (exact on a straight and on an arc that holds both), kept inside
    the bracket that the signs seen so far give (a step that would leave it bisects instead),
    stops after the first step shorter than `TRACK_TOL_M`. The same function inverts Φ_d: with
    Δs negated it gives the λ at which a slot reaches a given station.
    """
    target = lam - d * theta_lam - ds
    where, fabs = ops.where, ops.fabs  # looked up once, not at every step

    def update(sigma: Any, lo: Any, hi: Any, target: Any, d: Any) -> Tuple[Tuple[Any, ...], Any]:
        heading = heading_at(sigma)
        theta, kappa = heading[0], heading[1]
        f = sigma - d * theta - target
        hi = where(f > 0.0, sigma, hi)
        lo = where(f < 0.0, sigma, lo)
        slope = 1.0 - d * kappa
        step = f / where(slope > _TRACK_MIN_SLOPE, slope, _TRACK_MIN_SLOPE)
        new = sigma - step
        # σ itself is one end of the bracket, so a step that would not land inside it bisects
        # between σ and the other end; a step below the tolerance is taken, and ends the solve
        outside = (new <= lo) | (new >= hi)
        new = where(outside & (fabs(step) > TRACK_TOL_M), lo + 0.5 * (hi - lo), new)
        new = where(f == 0.0, sigma, new)
        return (new, lo, hi, target, d), fabs(new - sigma) <= TRACK_TOL_M

    rate = 1.0 - d * kappa_lam
    sigma0 = lam - ds / ops.where(rate > _TRACK_MIN_SLOPE, rate, _TRACK_MIN_SLOPE)
    state = (sigma0, sigma0 - _TRACK_FAR_M, sigma0 + _TRACK_FAR_M, target, d)
    return ops.iterate(update, state, TRACK_MAX_STEPS)[0]


def needs_track_solve(
    offset_from: Tuple[float, float], offset_to: Tuple[float, float], anchor: float = 0.0
) -> bool:
    """Whether an own-track slot needs `track_station` at all. Both rules agree exactly,
    σ = λ − Δs, for a constant offset on the path itself (d = 0) and for one abreast of the
    anchor (Δs = anchor: σ = λ − anchor, even at a curve's centre, where a slot turns on the
    spot); and on a straight path (the caller knows)."""
    return offset_from != offset_to or (offset_from[0] != anchor and offset_from[1] != 0.0)


def morph_offsets(
    ops: Any,
    lam: Any,
    lam0: float,
    travel: float,
    offset_from: Tuple[float, float],
    offset_to: Tuple[float, float],
) -> Tuple[Any, Any, Any, Any, Any, Any]:
    """(Δs, d) of a morph at leader arc lengths λ and their first and second derivatives
    with respect to λ: (ds, ds1, ds2, d, d1, d2). The morph runs over [lam0, lam0 + travel]."""
    ds0, d0 = offset_from
    dds, dd = offset_to[0] - ds0, offset_to[1] - d0
    u = ops.clip((lam - lam0) / travel, 0.0, 1.0)
    sigma, dsigma, ddsigma = smooth_profile(u)
    # Derivatives with respect to the leader's arc length, not time: the morph is a shape
    # along the path, so it pauses when the leader pauses.
    return (
        ds0 + dds * sigma,
        dds * dsigma / travel,
        dds * ddsigma / (travel * travel),
        d0 + dd * sigma,
        dd * dsigma / travel,
        dd * ddsigma / (travel * travel),
    )


def slot_on_path(
    ops: Any,
    path_at: Callable[[Any], Tuple[Any, Any, Any, Any, Any]],
    heading_at: Callable[[Any], Tuple[Any, Any]],
    turning_at: Callable[[Any], Tuple[Any, Any, Any]],
    lam: Any,
    offsets: Tuple[Any, Any, Any, Any, Any, Any],
    own_track: bool,
    anchor: float = 0.0,
) -> Tuple[Any, Any, Any, Any, Any]:
    """A slot's (x, y, theta, speed per unit λ, dtheta/dλ) at leader arc lengths λ.

    `path_at(s)` gives the path's (x, y, theta, kappa, dkappa/ds), `heading_at(s)` its
    (theta, kappa), `turning_at(s)` its (theta, kappa, dkappa/ds); `offsets` are
    (ds, ds1, ds2, d, d1, d2) as `morph_offsets` gives them (the derivatives 0 for a constant
    offset). `own_track` places the slot by `track_station`
    (plan version 2) Δs − anchor behind the path point `anchor` behind the leader, along its
    own track: Φ_d(σ) = Φ_d(λ − anchor) − (Δs − anchor); otherwise at σ = λ − Δs (version 1).
    """
    ds, ds1, ds2, d, d1, d2 = offsets
    if not own_track:
        px, py, theta_s, kappa_s, dkappa_s = path_at(lam - ds)
        g1 = 1.0 - ds1
        g2 = -ds2
    else:
        # everything as seen from the anchor: λ − anchor, Δs − anchor (derivatives alike)
        lam = lam - anchor
        ds = ds - anchor
        theta_l, kappa_l, dkappa_l = turning_at(lam)
        sigma = track_station(ops, heading_at, lam, theta_l, ds, d, kappa_l)
        px, py, theta_s, kappa_s, dkappa_s = path_at(sigma)
        # Implicit differentiation of G(σ, λ) = Φ_d(σ) − Φ_d(λ) + Δs = 0 with d, Δs of λ:
        # dσ/dλ = num / den, num = 1 − dκ(λ) − Δs' + d'·(θ(σ) − θ(λ)), den = 1 − dκ(σ).
        turned = theta_s - theta_l
        den = 1.0 - d * kappa_s
        num = 1.0 - d * kappa_l - ds1 + d1 * turned
        g1 = num / den
        dnum = -d1 * kappa_l - d * dkappa_l - ds2 + d2 * turned + d1 * (kappa_s * g1 - kappa_l)
        dden = -d1 * kappa_s - d * dkappa_s * g1
        g2 = (dnum - g1 * dden) / den
    return frenet_slot(ops, px, py, theta_s, kappa_s, dkappa_s, d, g1, g2, d1, d2)


class SegmentTable:
    """One assignment segment ready to evaluate: its leader and its offset morph.

    `own_track` chooses the slot rule: True for plan version 2 (`track_station`), False for
    version 1 (σ = λ − Δs).
    """

    def __init__(
        self,
        t0: float,
        t1: float,
        leader: LeaderTable,
        offset_from: Tuple[float, float],
        offset_to: Tuple[float, float],
        own_track: bool = True,
    ) -> None:
        self.t0 = t0
        self.t1 = t1
        self.leader = leader
        self.offset_from = offset_from
        self.offset_to = offset_to
        self.ds_from, self.d_from = offset_from
        self.dds = offset_to[0] - offset_from[0]
        self.dd = offset_to[1] - offset_from[1]
        self.morphs = offset_from != offset_to
        self._constant_offsets = (self.ds_from, 0.0, 0.0, self.d_from, 0.0, 0.0)
        self.anchor = leader.anchor
        self.own_track = (
            own_track
            and not leader.straight
            and needs_track_solve(offset_from, offset_to, self.anchor)
        )
        # What `state_at` hands `slot_on_path` for one time: the leader's functions bound to
        # the scalar backend (the station solve asks for the heading alone, and takes the
        # first two of `turning_at`'s three values rather than go through `heading_at`).
        # Recalled where robots ask alike: the heading at the leader's arc length (less the
        # anchor), the same for every own-track slot, and the path point of a slot without
        # the station solve, the same for a whole row; the station solve's steps and the
        # path at its result are the slot's own.
        if self.own_track:
            path_at: Callable[[float], Any] = partial(leader.path_at, SCALAR)
        else:
            path_at = leader.recalled_path
        self._scalar_path = (
            path_at,
            partial(leader.turning_at, SCALAR),
            leader.recalled_turning,
        )
        self.s_start = float(leader.s_at(SCALAR, t0)[0])
        self.travel_m = float(leader.s_at(SCALAR, t1)[0]) - self.s_start
        # A whole multiple of 2π chosen when the plan is built so that the heading stays
        # continuous when the role changes leaders.
        self.theta_shift = 0.0

    def offsets_at(self, ops: Any, s_lead: Any) -> Tuple[Any, Any, Any, Any, Any, Any]:
        """(ds, ds1, ds2, d, d1, d2) at leader arc lengths `s_lead` (see `morph_offsets`)."""
        if self.morphs:
            return morph_offsets(
                ops, s_lead, self.s_start, self.travel_m, self.offset_from, self.offset_to
            )
        return self._constant_offsets

    def state_at(self, ops: Any, t: Any, moving: Any) -> Tuple[Any, Any, Any, Any, Any]:
        """(x, y, theta, v, omega) of the slot at times t within [t0, t1].

        `moving` is 1 where the role is really inside this segment at that time and 0 where
        it holds the segment's end pose (so the twist is zero there).
        """
        leader = self.leader
        if ops is SCALAR:
            s_lead, sdot = leader.recalled_s(t)
            path_at, heading_at, turning_at = self._scalar_path
        else:
            s_lead, sdot = leader.s_at(ops, t)
            path_at = partial(leader.path_at, ops)
            heading_at = partial(leader.heading_at, ops)
            turning_at = partial(leader.turning_at, ops)
        sdot = sdot * moving
        x, y, theta, v_per_s, w_per_s = slot_on_path(
            ops,
            path_at,
            heading_at,
            turning_at,
            s_lead,
            self.offsets_at(ops, s_lead),
            self.own_track,
            self.anchor,
        )
        return x, y, theta + self.theta_shift, sdot * v_per_s, sdot * w_per_s

    def station_at(self, ops: Any, t: Any) -> Any:
        """The slot's station σ on its leader's path at times t within [t0, t1]."""
        leader = self.leader
        s_lead, _ = leader.s_at(ops, t)
        ds, _, _, d, _, _ = self.offsets_at(ops, s_lead)
        if not self.own_track:
            return s_lead - ds
        lam = s_lead - self.anchor
        theta_l, kappa_l = leader.heading_at(ops, lam)
        return track_station(
            ops, lambda s: leader.heading_at(ops, s), lam, theta_l, ds - self.anchor, d, kappa_l
        )


def frenet_slot(
    ops: Any,
    px: Any,
    py: Any,
    theta_path: Any,
    kappa: Any,
    dkappa: Any,
    d: Any,
    g1: Any,
    g2: Any,
    d1: Any,
    d2: Any,
) -> Tuple[Any, Any, Any, Any, Any]:
    """Slot pose and its rates per metre of leader travel, from the path frame at the slot.

    The slot is p = P(σ) + d·N(σ) with σ the slot's path arc length; g1, g2 are dσ/dλ and
    d²σ/dλ², d1, d2 are dd/dλ and d²d/dλ² (λ: the leader's arc length). Its velocity per unit
    λ is A·T + B·N with A = g1·(1 − κd), B = d1; the heading is the direction of that
    velocity (the path heading while the offset is constant). Returns (x, y, theta, speed per
    unit λ, dtheta/dλ); multiplied by dλ/dt the last two are the slot's v and omega.
    """
    cos_t = ops.cos(theta_path)
    sin_t = ops.sin(theta_path)
    x = px - d * sin_t
    y = py + d * cos_t
    along = g1 * (1.0 - kappa * d)
    lateral = d1
    # Driving backwards (along < 0) keeps the heading along the path and makes v negative,
    # rather than flipping the heading by π.
    sign = ops.where(along < 0.0, -1.0, 1.0)
    phi = ops.atan2(lateral * sign, ops.fabs(along))
    dalong = g2 * (1.0 - kappa * d) - g1 * (dkappa * g1 * d + kappa * d1)
    norm2 = along * along + lateral * lateral
    safe = ops.where(norm2 > _DIRECTION_EPS, norm2, 1.0)
    dphi = ops.where(norm2 > _DIRECTION_EPS, (along * d2 - lateral * dalong) / safe, 0.0)
    speed = sign * ops.hypot(along, lateral)
    turn = kappa * g1 + dphi
    return x, y, theta_path + phi, speed, turn


class TurnTable:
    """A role's on-the-spot heading offset over time (its `spins`)."""

    def __init__(self, turns: List[Tuple[float, float, float]]) -> None:
        # A sentinel turn long before the plan starts makes "before the first turn" an
        # ordinary "after a turn to 0" and keeps the search branch-free.
        rows = [(-1e18, 1.0, 0.0, 0.0)]
        previous = 0.0
        for t0, t1, angle in turns:
            rows.append((t0, t1 - t0, previous, angle - previous))
            previous = angle
        self.rows = np.array(rows, dtype=float)
        self.rows.flags.writeable = False
        self.columns = np.ascontiguousarray(self.rows.T)
        self.columns.flags.writeable = False
        self.knots = np.ascontiguousarray(self.rows[:, 0])
        self.knots_list = self.knots.tolist()
        self.rows_list = [tuple(r) for r in self.rows.tolist()]
        self.empty = not turns

    def offset_at(self, ops: Any, t: Any) -> Tuple[Any, Any]:
        """Heading offset psi (rad) and its rate (rad/s) at time t."""
        r = ops.rows(self, t)  # type: ignore[arg-type]
        tau = ops.clip((t - r[0]) / r[1], 0.0, 1.0)
        sigma, dsigma, _ = smooth_profile(tau)
        return r[2] + r[3] * sigma, r[3] * dsigma / r[1]
