"""Robot–robot clearance over the whole show, continuous in time.

1. Broad phase (`broadphase`): pairs whose footprints can come within `reach` of each other
   in a window of SAMPLES_PER_WINDOW samples.
2. Coarse pass (large shows only): a near pair's window is certified whole from every
   COARSE_STEP-th sample, with the interval bound over each stretch (relative speed plus
   rotation, and how fast they can change there). Formations that move together certify
   here: their relative speed is next to nothing.
3. Fine pass on the windows left (on every window of small shows): every sample, a cheap
   separating-axis bound first, the exact oriented-rectangle distance where the bound is not
   enough (near the margin, or where the pair may be the closest one at that sample), and the
   interval bound between samples.
4. Bisection (`continuous.refine`) wherever an interval's bound falls below the margin.
5. Conflicts: every stretch of time a pair spends closer than the margin, refined and merged.

Alongside, the closest-pair distance (the clearance series of the report), at every sample of
small shows and at every COARSE_STEP-th sample of large ones. It is exact wherever it is below
`reach`; above, it is an upper bound on the closest distance (pairs never looked at are at
least `reach` apart).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from choreolang.verify.broadphase import near_pairs, window_boxes, window_starts
from choreolang.verify.continuous import (
    Pending,
    Points,
    Windows,
    conflict_windows,
    lower_bound,
    refine,
    scan_rows,
)
from choreolang.verify.footprint import Array, box_distance, box_gap_lower
from choreolang.verify.samples import Fleet, interval_rate

SAMPLES_PER_WINDOW = 20
"""Samples per broad-phase window (2 s at 10 Hz)."""
COARSE_STEP = 10
"""Samples per interval of the coarse pass, and the step of the series for large shows."""
FINE_BUDGET = 2_000_000
"""Near (pair, sample) elements below which every window is examined sample by sample."""
_CHUNK_ELEMENTS = 120_000  # (pair, sample) elements handled at once: fits the CPU caches


@dataclass(frozen=True, eq=False)
class PairFindings:
    """What the robot–robot check found: conflict windows over a table of pairs, the series."""

    pair_a: Array  # robot indices of every pair looked at
    pair_b: Array
    windows: Windows  # item = index into pair_a/pair_b
    series_t: Array  # the times of the closest-pair series (every sample, or every COARSE_STEP-th)
    closest_m: Array  # closest-pair distance there (inf: no pair looked at)
    closest_pair: Array  # index into pair_a/pair_b of that pair, -1 where none
    reach_m: float
    candidate_windows: int
    refinements: int


class PairOracle:
    """Distances of pairs (indices into pair_a/pair_b) at arbitrary times, with rate bounds."""

    def __init__(self, fleet: Fleet, pair_a: Array, pair_b: Array) -> None:
        self.fleet, self.pair_a, self.pair_b = fleet, pair_a, pair_b
        self.accel_table = fleet.lin_accel + fleet.rot_accel

    def __call__(self, items: Array, times: Array) -> tuple[Array, Array]:
        """(distance, bound on its rate of change) of each pair at its time."""
        fleet = self.fleet
        a, b = self.pair_a[items], self.pair_b[items]
        k = len(items)
        xs, ys, cs, ss, _, vs, ws = fleet.states_at(np.r_[a, b], np.r_[times, times])
        d = box_distance(
            xs[:k],
            ys[:k],
            cs[:k],
            ss[:k],
            fleet.half_length[a],
            fleet.half_width[a],
            xs[k:],
            ys[k:],
            cs[k:],
            ss[k:],
            fleet.half_length[b],
            fleet.half_width[b],
        )
        vx, vy = cs * vs, ss * vs
        rel = np.hypot(vx[k:] - vx[:k], vy[k:] - vy[:k])
        f = rel + np.abs(ws[:k]) * fleet.radius[a] + np.abs(ws[k:]) * fleet.radius[b]
        return d, f

    def accel(self, items: Array, t_a: Array, t_b: Array) -> Array:
        """Bound on how fast the rate bound changes over [t_a, t_b]."""
        a, b = self.pair_a[items], self.pair_b[items]
        table, fleet = self.accel_table, self.fleet
        return fleet.interval_max(table, a, t_a, t_b) + fleet.interval_max(table, b, t_a, t_b)


def check_pairs(
    fleet: Fleet, margin_m: float, tol_m: float, reach_m: float, merge_gap_s: float
) -> PairFindings:
    """Every pair's clearance over the whole show (see the module docstring)."""
    m = len(fleet.t)
    reach_m = max(reach_m, margin_m)
    boxes = window_boxes(fleet, SAMPLES_PER_WINDOW)
    window, cand_a, cand_b = near_pairs(boxes, reach_m)
    n = fleet.n_robots
    pair_code, pair_of = np.unique(cand_a * n + cand_b, return_inverse=True)
    pair_a, pair_b = pair_code // n, pair_code % n
    starts = window_starts(m, SAMPLES_PER_WINDOW)
    ends = np.minimum(starts + SAMPLES_PER_WINDOW, m - 1)

    # Small shows: every sample of every near pair, and the series at every sample. Large
    # ones: windows certified whole from their two ends first, the series at window ends.
    fine_all = len(window) * (SAMPLES_PER_WINDOW + 1) <= FINE_BUDGET
    coarse_index = np.r_[np.arange(0, m, COARSE_STEP), m - 1]
    series_index = np.arange(m) if fine_all else np.unique(coarse_index)
    series = _Series(series_index)
    scan = _Scan(fleet, margin_m, tol_m, series, starts, ends)
    bounds = _chunk_bounds(window, _CHUNK_ELEMENTS // (SAMPLES_PER_WINDOW + 1))
    for lo, hi in bounds:
        w, a, b, item = window[lo:hi], cand_a[lo:hi], cand_b[lo:hi], pair_of[lo:hi]
        if fine_all:
            scan.fine(w, a, b, item, with_series=True)
            continue
        keep = ~scan.coarse(w, a, b, item)
        if keep.any():
            scan.fine(w[keep], a[keep], b[keep], item[keep], with_series=False)

    oracle = PairOracle(fleet, pair_a, pair_b)
    refinements = refine(scan.pending, oracle, margin_m, tol_m, scan.points)
    windows = conflict_windows(scan.points, oracle, margin_m, tol_m, merge_gap_s)
    return PairFindings(
        pair_a,
        pair_b,
        windows,
        fleet.t[series_index],
        series.closest,
        series.pair,
        reach_m,
        len(window),
        refinements,
    )


def _chunk_bounds(window: Array, per_chunk: int) -> list[tuple[int, int]]:
    """[lo, hi) ranges of the candidate list, each about per_chunk long, cut between windows."""
    if not len(window):
        return []
    cuts = np.flatnonzero(np.r_[True, window[1:] != window[:-1]])
    bounds: list[tuple[int, int]] = []
    lo = 0
    for cut in cuts[1:]:
        if cut - lo >= per_chunk:
            bounds.append((lo, int(cut)))
            lo = int(cut)
    bounds.append((lo, len(window)))
    return bounds


def _blocks(window: Array) -> Array:
    """Start rows of the runs of equal windows (candidates are sorted by window)."""
    return np.flatnonzero(np.r_[True, window[1:] != window[:-1]])


def _block_argmin(values: Array, block_starts: Array) -> tuple[Array, Array]:
    """Per block of rows and per column: the smallest value and the first row holding it."""
    mins = np.minimum.reduceat(values, block_starts, axis=0)
    lengths = np.diff(np.r_[block_starts, len(values)])
    at_min = values == np.repeat(mins, lengths, axis=0)
    rows = np.where(at_min, np.arange(len(values))[:, None], len(values))
    return mins, np.minimum.reduceat(rows, block_starts, axis=0)


class _Series:
    """The closest pair at chosen samples, updated chunk by chunk."""

    def __init__(self, index: Array) -> None:
        self.index = index
        self.closest = np.full(len(index), np.inf)
        self.pair = np.full(len(index), -1, dtype=np.int64)

    def update(self, exact: Array, sample: Array, item: Array, block_starts: Array) -> None:
        """Fold in exact distances (k, c) (inf where not known) of items at samples (k, c)."""
        mins, rows = _block_argmin(exact, block_starts)
        for col in range(exact.shape[1]):
            slot = np.searchsorted(self.index, sample[block_starts, col])
            better = mins[:, col] < self.closest[slot]
            self.closest[slot[better]] = mins[better, col]
            self.pair[slot[better]] = item[rows[better, col]]


class _Pairs:
    """Both robots' footprints of candidate pairs at their samples (arrays (k, c))."""

    def __init__(self, fleet: Fleet, a: Array, b: Array, sample: Array) -> None:
        ai, bi = a[:, None], b[:, None]
        self.hl_a, self.hw_a = fleet.half_length[ai], fleet.half_width[ai]
        self.hl_b, self.hw_b = fleet.half_length[bi], fleet.half_width[bi]
        self.xa, self.ya = fleet.x[ai, sample], fleet.y[ai, sample]
        self.ca, self.sa = fleet.cos[ai, sample], fleet.sin[ai, sample]
        self.xb, self.yb = fleet.x[bi, sample], fleet.y[bi, sample]
        self.cb, self.sb = fleet.cos[bi, sample], fleet.sin[bi, sample]
        rel = np.hypot(
            fleet.vx[bi, sample] - fleet.vx[ai, sample], fleet.vy[bi, sample] - fleet.vy[ai, sample]
        )
        # How fast the distance can change at each sample (see `samples`).
        self.rate = rel + fleet.rot[ai, sample] + fleet.rot[bi, sample]

    def gap(self) -> Array:
        """The separating-axis lower bound on the distance (exact when overlapping)."""
        return box_gap_lower(
            self.xa,
            self.ya,
            self.ca,
            self.sa,
            self.hl_a,
            self.hw_a,
            self.xb,
            self.yb,
            self.cb,
            self.sb,
            self.hl_b,
            self.hw_b,
        )

    def exact(self, r: Array, c: Array) -> Array:
        """The exact signed distance at elements (r, c)."""
        return box_distance(
            self.xa[r, c],
            self.ya[r, c],
            self.ca[r, c],
            self.sa[r, c],
            self.hl_a[r, 0],
            self.hw_a[r, 0],
            self.xb[r, c],
            self.yb[r, c],
            self.cb[r, c],
            self.sb[r, c],
            self.hl_b[r, 0],
            self.hw_b[r, 0],
        )


def _series_exact(p: _Pairs, gap: Array, need: Array, block_starts: Array) -> Array:
    """Mark the elements whose exact distance decides the closest pair of their sample.

    The exact distance of the pair with the smallest bound is an upper bound on the closest
    distance; only pairs whose bound lies below it can be closer.
    """
    _, rows = _block_argmin(gap, block_starts)
    cols = np.broadcast_to(np.arange(gap.shape[1]), rows.shape)
    upper = p.exact(rows.ravel(), cols.ravel()).reshape(rows.shape)
    lengths = np.diff(np.r_[block_starts, len(gap)])
    need = need | (gap < np.repeat(upper, lengths, axis=0))
    need[rows.ravel(), cols.ravel()] = True
    return need


class _Scan:
    """The narrow phase over chunks of candidates, accumulating points, intervals and series."""

    def __init__(
        self,
        fleet: Fleet,
        margin_m: float,
        tol_m: float,
        series: _Series,
        starts: Array,
        ends: Array,
    ) -> None:
        self.fleet, self.margin, self.tol, self.series = fleet, margin_m, tol_m, series
        self.starts, self.ends = starts, ends
        self.points, self.pending = Points(), Pending()
        m = len(fleet.t)
        self.coarse_columns = np.arange(0, SAMPLES_PER_WINDOW + 1, COARSE_STEP)
        if m > 1:
            steps = np.arange(0, m - 1, COARSE_STEP)
            lin_w = np.maximum.reduceat(fleet.lin_accel, steps, axis=1)
            rot_rate = interval_rate(
                fleet.rot[:, :-1], fleet.rot[:, 1:], fleet.rot_accel, fleet.dt[None, :]
            )
            # per coarse interval (COARSE_STEP samples): the largest bounds within it
            self.lin_w, self.rot_w = lin_w, np.maximum.reduceat(rot_rate, steps, axis=1)
            self.accel = fleet.lin_accel + fleet.rot_accel
        self.columns = np.arange(SAMPLES_PER_WINDOW + 1)

    def coarse(self, w: Array, a: Array, b: Array, item: Array) -> Array:
        """Certify whole windows from every COARSE_STEP-th sample; returns the certified mask.

        Each coarse interval is bounded with the largest rates its fine intervals allow.
        Updates the series at those samples (for every candidate)."""
        fleet = self.fleet
        m = len(fleet.t)
        sample = np.minimum(self.starts[w][:, None] + self.coarse_columns[None, :], m - 1)
        p = _Pairs(fleet, a, b, sample)
        gap = p.gap()
        span = fleet.t[sample[:, 1:]] - fleet.t[sample[:, :-1]]
        interval = np.minimum(sample[:, :-1] // COARSE_STEP, self.lin_w.shape[1] - 1)
        ai, bi = a[:, None], b[:, None]
        rate = (
            0.5 * (p.rate[:, :-1] + p.rate[:, 1:])
            + 0.5 * (self.lin_w[ai, interval] + self.lin_w[bi, interval]) * span
            + self.rot_w[ai, interval]
            + self.rot_w[bi, interval]
        )
        bound = lower_bound(gap[:, :-1], gap[:, 1:], rate, span)
        certified: Array = np.asarray((bound >= self.margin).all(axis=1))
        blocks = _blocks(w)
        need = _series_exact(p, gap, gap < self.margin, blocks)
        r, c = np.nonzero(need)
        exact = np.full(gap.shape, np.inf)
        exact[r, c] = p.exact(r, c)
        self.series.update(exact, sample, item, blocks)
        return certified

    def fine(self, w: Array, a: Array, b: Array, item: Array, *, with_series: bool) -> None:
        """Every sample of the windows: bounds, exact distances where needed, conflicts."""
        fleet, margin = self.fleet, self.margin
        m = len(fleet.t)
        sample = np.minimum(self.starts[w][:, None] + self.columns[None, :], m - 1)
        p = _Pairs(fleet, a, b, sample)
        gap = p.gap()
        t = fleet.t[sample]
        if m > 1:
            interval = np.minimum(sample[:, :-1], m - 2)
            accel = self.accel[a[:, None], interval] + self.accel[b[:, None], interval]
        else:
            accel = np.zeros((len(a), sample.shape[1] - 1))
        # Where the cheap bound cannot certify an interval, both ends need the exact distance.
        need = gap < margin
        if sample.shape[1] > 1:
            dt = t[:, 1:] - t[:, :-1]
            rate = interval_rate(p.rate[:, :-1], p.rate[:, 1:], accel, dt)
            weak = lower_bound(gap[:, :-1], gap[:, 1:], rate, dt) < margin
            need[:, :-1] |= weak
            need[:, 1:] |= weak
        blocks = _blocks(w)
        if with_series:
            need = _series_exact(p, gap, need, blocks)
        d = gap.copy()
        r, c = np.nonzero(need)
        d[r, c] = p.exact(r, c)
        if with_series:
            self.series.update(np.where(need, d, np.inf), sample, item, blocks)
        scan_rows(item, t, d, need, p.rate, accel, margin, self.tol, self.points, self.pending)
