"""Broad phase: which robots can come near each other in which time window.

The show is cut into windows of a few samples. For every robot and window, a box (axis-aligned,
world frame) holds its whole footprint throughout the window: the sampled centres' extent,
grown by the footprint's half diagonal and by how far the centre can stray from its samples
between them. Pairs whose boxes, each grown by half the `reach`, do not overlap are at least
`reach` apart for the whole window and need no narrow phase.

Overlapping boxes are found by spatial hashing: every box is entered into the cells of a
uniform grid it covers (one grid for all windows, the window is part of the key), and pairs
are formed within cells. Everything is numpy: no Python loop over robots or windows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from choreolang.verify.footprint import Array
from choreolang.verify.samples import Fleet

_MAX_ENTRIES = 40_000_000  # (box, cell) entries before the cells are made coarser


@dataclass(frozen=True, eq=False)
class WindowBoxes:
    """Per robot and window, the box holding its footprint (arrays are (robots, windows))."""

    samples_per_window: int
    x_min: Array
    y_min: Array
    x_max: Array
    y_max: Array

    @property
    def n_windows(self) -> int:
        """How many windows."""
        return int(self.x_min.shape[1])

    def sample_range(self, window: int, n_samples: int) -> tuple[int, int]:
        """First and last sample index (inclusive) of `window`."""
        lo = window * self.samples_per_window
        return lo, min(lo + self.samples_per_window, n_samples - 1)


def window_starts(n_samples: int, samples_per_window: int) -> Array:
    """The first sample index of every window (windows share their boundary samples)."""
    return np.arange(0, max(n_samples - 1, 1), samples_per_window)


def window_boxes(fleet: Fleet, samples_per_window: int) -> WindowBoxes:
    """The box of every robot's footprint in every window."""
    m = len(fleet.t)
    starts = window_starts(m, samples_per_window)
    ends = np.minimum(starts + samples_per_window, m - 1)

    def extent(values: Array) -> tuple[Array, Array]:
        lo = np.minimum.reduceat(values, starts, axis=1)
        hi = np.maximum.reduceat(values, starts, axis=1)
        return np.minimum(lo, values[:, ends]), np.maximum(hi, values[:, ends])

    x_lo, x_hi = extent(fleet.x)
    y_lo, y_hi = extent(fleet.y)
    if m > 1:
        # Between samples the centre stays within rate·dt/2 of the chord between them.
        stray = np.maximum.reduceat(fleet.centre_rate() * fleet.dt[None, :] * 0.5, starts, axis=1)
    else:
        stray = np.zeros_like(x_lo)
    pad = fleet.radius[:, None] + stray
    return WindowBoxes(samples_per_window, x_lo - pad, y_lo - pad, x_hi + pad, y_hi + pad)


def near_pairs(boxes: WindowBoxes, reach_m: float) -> tuple[Array, Array, Array]:
    """(window, a, b) with a < b for every pair whose boxes come within `reach_m`, each once.

    Sorted by window.
    """
    n, n_windows = boxes.x_min.shape
    grow = 0.5 * reach_m
    x0 = (boxes.x_min - grow).ravel()
    y0 = (boxes.y_min - grow).ravel()
    x1 = (boxes.x_max + grow).ravel()
    y1 = (boxes.y_max + grow).ravel()
    robot = np.repeat(np.arange(n), n_windows)
    window = np.tile(np.arange(n_windows), n)
    if n < 2:
        empty = np.zeros(0, np.int64)
        return empty, empty, empty

    extent = np.maximum(x1 - x0, y1 - y0)
    # the median extent (np.median would import numpy.ma, a few ms of every `choreo check`)
    cell = max(float(np.percentile(extent, 50.0)), 1e-3)
    origin_x, origin_y = float(x0.min()), float(y0.min())
    while True:
        ix0 = np.floor((x0 - origin_x) / cell).astype(np.int64)
        iy0 = np.floor((y0 - origin_y) / cell).astype(np.int64)
        ix1 = np.floor((x1 - origin_x) / cell).astype(np.int64)
        iy1 = np.floor((y1 - origin_y) / cell).astype(np.int64)
        nx, ny = ix1 - ix0 + 1, iy1 - iy0 + 1
        counts = nx * ny
        span_x, span_y = int(ix1.max()) + 1, int(iy1.max()) + 1
        fits = float(n_windows) * span_x * span_y < 2.0**62
        if int(counts.sum()) <= _MAX_ENTRIES and fits:
            break
        cell *= 2.0

    owner = np.repeat(np.arange(len(counts)), counts)
    offset = np.arange(int(counts.sum())) - np.repeat(np.cumsum(counts) - counts, counts)
    cx = ix0[owner] + offset % nx[owner]
    cy = iy0[owner] + offset // nx[owner]
    key = (window[owner] * span_x + cx) * span_y + cy
    order = np.argsort(key, kind="stable")
    key, owner = key[order], owner[order]
    cx, cy = (key // span_y) % span_x, key % span_y
    # Everything the pair test needs, in cell order: the tests below read it sequentially.
    ex0, ey0, ex1, ey1 = x0[owner], y0[owner], x1[owner], y1[owner]

    # Pairs within each cell: entry k with entry k + s while both are in the same cell. A pair
    # sharing several cells is kept in one only: the cell of the lower left corner of the
    # overlap of their boxes.
    run_start = np.r_[True, key[1:] != key[:-1]]
    run_length = np.bincount(np.cumsum(run_start) - 1)
    found_a: list[Array] = []
    found_b: list[Array] = []
    for shift in range(1, int(run_length.max())):
        first = np.flatnonzero(key[shift:] == key[:-shift])
        if not len(first):
            continue
        second = first + shift
        ax0, bx0, ay0, by0 = ex0[first], ex0[second], ey0[first], ey0[second]
        keep = (ax0 <= ex1[second]) & (bx0 <= ex1[first])
        keep &= (ay0 <= ey1[second]) & (by0 <= ey1[first])
        keep &= cx[first] == np.floor((np.maximum(ax0, bx0) - origin_x) / cell)
        keep &= cy[first] == np.floor((np.maximum(ay0, by0) - origin_y) / cell)
        found_a.append(owner[first[keep]])
        found_b.append(owner[second[keep]])
    if not found_a:
        empty = np.zeros(0, np.int64)
        return empty, empty, empty
    box_a = np.concatenate(found_a)
    box_b = np.concatenate(found_b)
    ra, rb = robot[box_a], robot[box_b]
    w = window[box_a]
    order = np.argsort(w, kind="stable")
    w, ra, rb = w[order], ra[order], rb[order]
    return w, np.minimum(ra, rb), np.maximum(ra, rb)
