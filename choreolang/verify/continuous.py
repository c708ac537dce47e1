"""Continuous-in-time clearance: no contact can hide between two samples.

The verifier evaluates distances on a time grid. Between two samples t_a and t_b a distance d
whose rate of change is bounded by R (see `samples`) cannot fall below

    (d_a + d_b − R·(t_b − t_a)) / 2

so an interval whose bound stays at or above the margin is clear. Where it does not, the
interval is bisected (`refine`): the midpoint is evaluated exactly, and the halves are checked
again, until each half is clear, or the bound is within `tol_m` of its samples (clear within
the tolerance), or a midpoint comes closer than the margin (a conflict found between samples).

The module is generic: an *item* is whatever a distance is measured for (a pair of robots, a
robot and an obstacle), and an `Oracle` evaluates distances of items at arbitrary times, with
the bound f on how fast the distance changes there, and bounds how fast f itself changes.
`conflict_windows` turns every point that came too close into one window per item and stretch
of time, with its edges found by bisection and its closest moment by branch and bound (the
same interval bound, so the reported closest distance is the true minimum within `tol_m`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from choreolang.verify.footprint import Array
from choreolang.verify.samples import interval_rate

MAX_DEPTH = 48  # bisections of one interval: 0.1 s / 2^48 is far below any time resolution
EDGE_RESOLUTION_S = 1e-3  # how precisely conflict windows' start and end times are found
MERGE_GAP_S = 1.0
"""Findings of one pair (or robot and shape) less than this apart are reported as one."""


class Oracle(Protocol):
    """Distances of items at arbitrary times, and bounds on how fast they change."""

    def __call__(self, items: Array, times: Array) -> tuple[Array, Array]:
        """(distance_m, f): the distance of `items[k]` at `times[k]`, and a bound f on |ḋ|."""
        ...

    def accel(self, items: Array, t_a: Array, t_b: Array) -> Array:
        """A bound on |ḟ| over [t_a, t_b] for each item."""
        ...


def lower_bound(d_a: Array, d_b: Array, rate: Array, dt: Array) -> Array:
    """The lowest a distance can be between two samples, given how fast it can change."""
    bound: Array = np.minimum(np.minimum(d_a, d_b), 0.5 * (d_a + d_b - rate * dt))
    return bound


@dataclass
class Points:
    """Evaluated (item, t, distance, rate bound) points, accumulated in chunks."""

    columns: list[tuple[Array, Array, Array, Array]] = field(default_factory=list)

    def add(self, item: Array, t: Array, d: Array, f: Array) -> None:
        """Append points (arrays of one length)."""
        if len(item):
            self.columns.append(
                (
                    np.asarray(item, dtype=np.int64),
                    np.asarray(t, dtype=float),
                    np.asarray(d, dtype=float),
                    np.asarray(f, dtype=float),
                )
            )

    def arrays(self) -> tuple[Array, Array, Array, Array]:
        """All points so far: item, t, d, f."""
        if not self.columns:
            return np.zeros(0, np.int64), np.zeros(0), np.zeros(0), np.zeros(0)
        item, t, d, f = (np.concatenate([c[i] for c in self.columns]) for i in range(4))
        return item, t, d, f


@dataclass
class Pending:
    """Intervals still to bisect: their item, ends, distances and rate bounds at the ends."""

    columns: list[tuple[Array, ...]] = field(default_factory=list)

    def add(
        self,
        item: Array,
        t_a: Array,
        t_b: Array,
        d_a: Array,
        d_b: Array,
        f_a: Array,
        f_b: Array,
        accel: Array,
    ) -> None:
        """Append intervals (arrays of one length); `accel` bounds how fast f changes."""
        if len(item):
            self.columns.append((item, t_a, t_b, d_a, d_b, f_a, f_b, accel))

    def __len__(self) -> int:
        return sum(len(c[0]) for c in self.columns)

    def arrays(self) -> tuple[Array, ...]:
        """The eight columns, concatenated."""
        if not self.columns:
            return tuple(np.zeros(0) for _ in range(8))
        return tuple(np.concatenate([c[i] for c in self.columns]) for i in range(8))


def scan_rows(
    item: Array,
    t: Array,
    d: Array,
    exact: Array,
    f: Array,
    accel: Array,
    margin_m: float,
    tol_m: float,
    points: Points,
    pending: Pending,
    interval_present: Array | None = None,
) -> None:
    """Check rows of consecutive samples of items; record conflicts and intervals to bisect.

    `item` is (k,); `t`, `d`, `exact`, `f` are (k, n): times, distances (lower bounds where
    not `exact`), whether each distance is exact, and the rate bound at each sample; `accel`
    (k, n-1) bounds how fast f changes in each interval. Every interval whose bound falls below
    the margin must have exact distances at both ends. Rows with a conflict, and the ends of
    intervals left to bisect, are added to `points` for `conflict_windows`.
    """
    n = t.shape[1]
    conflict = exact & (d < margin_m)
    rows = conflict.any(axis=1)
    if rows.any():
        points.add(np.repeat(item[rows], n), t[rows].ravel(), d[rows].ravel(), f[rows].ravel())
    if n < 2:
        return
    dt = t[:, 1:] - t[:, :-1]
    rate = interval_rate(f[:, :-1], f[:, 1:], accel, dt)
    lb = lower_bound(d[:, :-1], d[:, 1:], rate, dt)
    if interval_present is not None:
        lb = np.where(interval_present, lb, np.inf)
    unresolved = (lb < margin_m) & ~conflict[:, :-1] & ~conflict[:, 1:]
    unresolved &= 0.5 * rate * dt > tol_m
    r, c = np.nonzero(unresolved)
    if len(r):
        pending.add(
            item[r], t[r, c], t[r, c + 1], d[r, c], d[r, c + 1], f[r, c], f[r, c + 1], accel[r, c]
        )
        points.add(
            np.r_[item[r], item[r]],
            np.r_[t[r, c], t[r, c + 1]],
            np.r_[d[r, c], d[r, c + 1]],
            np.r_[f[r, c], f[r, c + 1]],
        )


def refine(pending: Pending, oracle: Oracle, margin_m: float, tol_m: float, points: Points) -> int:
    """Bisect pending intervals until each is clear or holds a conflict; returns evaluations.

    Every midpoint evaluated goes into `points`. An interval is clear once its lower bound
    reaches the margin, or once the bound is within `tol_m` of its end samples (both of which
    are at least the margin): the guarantee is then margin − tol_m.
    """
    item, t_a, t_b, d_a, d_b, f_a, f_b, accel = pending.arrays()
    item = item.astype(np.int64)
    evaluations = 0
    for _ in range(MAX_DEPTH):
        if not len(item):
            break
        t_m = 0.5 * (t_a + t_b)
        d_m, f_m = oracle(item, t_m)
        evaluations += len(item)
        points.add(item, t_m, d_m, f_m)
        ok = d_m >= margin_m  # a midpoint too close is a conflict: no need to look further
        item, accel = np.r_[item[ok], item[ok]], np.r_[accel[ok], accel[ok]]
        t_a, t_b = np.r_[t_a[ok], t_m[ok]], np.r_[t_m[ok], t_b[ok]]
        d_a, d_b = np.r_[d_a[ok], d_m[ok]], np.r_[d_m[ok], d_b[ok]]
        f_a, f_b = np.r_[f_a[ok], f_m[ok]], np.r_[f_m[ok], f_b[ok]]
        dt = t_b - t_a
        rate = interval_rate(f_a, f_b, accel, dt)
        keep = (lower_bound(d_a, d_b, rate, dt) < margin_m) & (0.5 * rate * dt > tol_m)
        item, t_a, t_b = item[keep], t_a[keep], t_b[keep]
        d_a, d_b, f_a, f_b, accel = d_a[keep], d_b[keep], f_a[keep], f_b[keep], accel[keep]
    return evaluations


@dataclass(frozen=True, eq=False)
class Windows:
    """Conflict windows, one per row: the item, when it starts and ends, and its closest moment."""

    item: Array
    t_start: Array
    t_end: Array
    t_closest: Array
    closest: Array

    def __len__(self) -> int:
        return len(self.item)


def _empty_windows() -> Windows:
    z = np.zeros(0)
    return Windows(np.zeros(0, np.int64), z, z, z, z)


def conflict_windows(
    points: Points, oracle: Oracle, margin_m: float, tol_m: float, merge_gap_s: float
) -> Windows:
    """One window per item and stretch of time closer than the margin.

    Consecutive points of an item below the margin form a stretch. Its edges are found by
    bisection against the neighbouring clear points; what lies between an edge and that clear
    point is then certified like any other interval (a second dip right after the first one is
    found there, and the stretch grows), until no new conflict turns up. The closest moment is
    found by branch and bound. Stretches of one item less than `merge_gap_s` apart are merged,
    so a pair that grazes the margin repeatedly is reported once.
    """
    for _ in range(MAX_DEPTH):
        item, t, d, f = _sorted_points(points)
        conflict = d < margin_m
        if not conflict.any():
            return _empty_windows()
        same_prev = np.r_[False, item[1:] == item[:-1]]
        same_next = np.r_[item[1:] == item[:-1], False]
        prev_conflict = np.r_[False, conflict[:-1]] & same_prev
        next_conflict = np.r_[conflict[1:], False] & same_next
        starts = np.flatnonzero(conflict & ~prev_conflict)
        ends = np.flatnonzero(conflict & ~next_conflict)
        run_item = item[starts]
        before = np.maximum(starts - 1, 0)
        after = np.minimum(ends + 1, len(t) - 1)
        has_before, has_after = same_prev[starts], same_next[ends]
        t_start, clear_start = _edge(oracle, run_item, t[before], t[starts], has_before, margin_m)
        t_end, clear_end = _edge(oracle, run_item, t[after], t[ends], has_after, margin_m)
        # Certify what lies between each edge and its clear neighbour.
        lo = np.r_[t[before][has_before], clear_end[has_after]]
        hi = np.r_[clear_start[has_before], t[after][has_after]]
        items = np.r_[run_item[has_before], run_item[has_after]]
        found = Points()
        if len(items):
            d_lo, f_lo = oracle(items, lo)
            d_hi, f_hi = oracle(items, hi)
            pending = Pending()
            pending.add(items, lo, hi, d_lo, d_hi, f_lo, f_hi, oracle.accel(items, lo, hi))
            refine(pending, oracle, margin_m, tol_m, found)
        new_item, new_t, new_d, new_f = found.arrays()
        if not (new_d < margin_m).any():
            break
        points.add(new_item, new_t, new_d, new_f)
    t_closest, closest = _closest(oracle, run_item, starts, ends, t, d, f, t_start, t_end, tol_m)
    return _merge(Windows(run_item, t_start, t_end, t_closest, closest), merge_gap_s)


def _sorted_points(points: Points) -> tuple[Array, Array, Array, Array]:
    """The points by item, then time; of equal (item, time) the one with the smallest d."""
    item, t, d, f = points.arrays()
    if not len(item):
        return item, t, d, f
    order = np.lexsort((d, t, item))
    item, t, d, f = item[order], t[order], d[order], f[order]
    keep = np.r_[True, (item[1:] != item[:-1]) | (t[1:] != t[:-1])]
    return item[keep], t[keep], d[keep], f[keep]


def _edge(
    oracle: Oracle,
    item: Array,
    t_clear: Array,
    t_conflict: Array,
    has_clear: Array,
    margin_m: float,
) -> tuple[Array, Array]:
    """Bisect between a clear point and a conflicting one for where the conflict begins/ends.

    Returns both ends of the final bracket: the conflict side (the edge) and the clear side
    (the edge itself where there is no clear neighbour: the conflict starts at the show's
    start or lasts to its end)."""
    edge = t_conflict.copy()
    beside = t_conflict.copy()
    idx = np.flatnonzero(has_clear)
    if not len(idx):
        return edge, beside
    clear, hit = t_clear[idx].copy(), t_conflict[idx].copy()
    items = item[idx]
    while True:
        open_ = np.abs(hit - clear) > EDGE_RESOLUTION_S
        if not open_.any():
            break
        mid = 0.5 * (clear + hit)
        d_mid, _ = oracle(items[open_], mid[open_])
        too_close = d_mid < margin_m
        sub_clear, sub_hit = clear[open_], hit[open_]
        sub_hit = np.where(too_close, mid[open_], sub_hit)
        sub_clear = np.where(too_close, sub_clear, mid[open_])
        clear[open_], hit[open_] = sub_clear, sub_hit
    edge[idx], beside[idx] = hit, clear
    return edge, beside


def _closest(
    oracle: Oracle,
    run_item: Array,
    starts: Array,
    ends: Array,
    t: Array,
    d: Array,
    f: Array,
    t_start: Array,
    t_end: Array,
    tol_m: float,
) -> tuple[Array, Array]:
    """The smallest distance of each run over [t_start, t_end], within tol_m (branch and bound).

    The run's points and its two edges split the window into intervals; an interval whose lower
    bound cannot beat the best distance found so far by more than tol_m is dropped, the others
    are bisected.
    """
    runs = len(starts)
    d_start, f_start = oracle(run_item, t_start)
    d_end, f_end = oracle(run_item, t_end)
    # Every run's points in time order, framed by its two edges.
    lengths = ends - starts + 1
    run_of = np.repeat(np.arange(runs), lengths + 2)
    inner = np.concatenate([np.arange(s, e + 1) for s, e in zip(starts, ends, strict=True)])
    first = np.cumsum(np.r_[0, lengths[:-1] + 2])
    last = first + lengths + 1
    mask = np.ones(len(run_of), dtype=bool)
    mask[first] = mask[last] = False
    pt_t, pt_d, pt_f = np.empty(len(run_of)), np.empty(len(run_of)), np.empty(len(run_of))
    pt_t[mask], pt_d[mask], pt_f[mask] = t[inner], d[inner], f[inner]
    pt_t[first], pt_d[first], pt_f[first] = t_start, d_start, f_start
    pt_t[last], pt_d[last], pt_f[last] = t_end, d_end, f_end

    best = np.full(runs, np.inf)
    np.minimum.at(best, run_of, pt_d)
    best_t = np.zeros(runs)
    at_best = pt_d == best[run_of]
    best_t[run_of[at_best]] = pt_t[at_best]

    pair = np.flatnonzero(run_of[1:] == run_of[:-1])  # consecutive points of one run
    run = run_of[pair]
    t_a, t_b, d_a, d_b = pt_t[pair], pt_t[pair + 1], pt_d[pair], pt_d[pair + 1]
    f_a, f_b = pt_f[pair], pt_f[pair + 1]
    keep = t_b > t_a
    run, t_a, t_b, d_a, d_b, f_a, f_b = (x[keep] for x in (run, t_a, t_b, d_a, d_b, f_a, f_b))
    for _ in range(MAX_DEPTH):
        if not len(run):
            break
        dt = t_b - t_a
        rate = interval_rate(f_a, f_b, oracle.accel(run_item[run], t_a, t_b), dt)
        keep = lower_bound(d_a, d_b, rate, dt) < best[run] - tol_m
        run, t_a, t_b, d_a, d_b, f_a, f_b = (x[keep] for x in (run, t_a, t_b, d_a, d_b, f_a, f_b))
        if not len(run):
            break
        t_m = 0.5 * (t_a + t_b)
        d_m, f_m = oracle(run_item[run], t_m)
        improved = d_m < best[run]
        np.minimum.at(best, np.asarray(run[improved], dtype=np.intp), d_m[improved])
        winners = improved & (d_m == best[run])
        best_t[run[winners]] = t_m[winners]
        run = np.r_[run, run]
        t_a, t_b = np.r_[t_a, t_m], np.r_[t_m, t_b]
        d_a, d_b = np.r_[d_a, d_m], np.r_[d_m, d_b]
        f_a, f_b = np.r_[f_a, f_m], np.r_[f_m, f_b]
    return best_t, best


def _merge(w: Windows, merge_gap_s: float) -> Windows:
    order = np.lexsort((w.t_start, w.item))
    item, t0, t1 = w.item[order], w.t_start[order], w.t_end[order]
    tc, dc = w.t_closest[order], w.closest[order]
    out: list[list[float]] = []
    for k in range(len(item)):
        if out and out[-1][0] == item[k] and t0[k] - out[-1][2] <= merge_gap_s:
            last = out[-1]
            last[2] = max(last[2], float(t1[k]))
            if dc[k] < last[4]:
                last[3], last[4] = float(tc[k]), float(dc[k])
        else:
            out.append([float(item[k]), float(t0[k]), float(t1[k]), float(tc[k]), float(dc[k])])
    table = np.array(out, dtype=float).reshape(-1, 5)
    return Windows(table[:, 0].astype(np.int64), table[:, 1], table[:, 2], table[:, 3], table[:, 4])
