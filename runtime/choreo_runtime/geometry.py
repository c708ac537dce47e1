"""Planar pose helpers shared by the runtime: angle wrapping, frame composition, point transforms
and a short history of the robot's own poses.

A pose is a plain tuple ``(x_m, y_m, theta_rad)``: the position of a frame's origin and the
heading of its x axis, expressed in a parent frame. ``compose(a, b)`` is the pose of frame b
(given relative to frame a) in a's parent frame; ``relative(a, b)`` is the inverse question:
where is b (given in the parent frame) as seen from a. These are the only implementations of
these operations in the runtime; controllers, safety and the robot integration all use them.
"""

from __future__ import annotations

import bisect
import math
from typing import TYPE_CHECKING, Any, List, Optional, Tuple

import numpy as np

if TYPE_CHECKING:
    from numpy.typing import NDArray

Pose = Tuple[float, float, float]
"""(x_m, y_m, theta_rad) of a frame in its parent frame."""

TWO_PI = 2.0 * math.pi


class RuntimeInputError(ValueError):
    """An input handed to the runtime that it cannot use (wrong shape, non-finite, time going
    backwards). The message says which input and what was wrong with it."""


def wrap_angle(angle_rad: float) -> float:
    """`angle_rad` wrapped to [-pi, pi)."""
    return (angle_rad + math.pi) % TWO_PI - math.pi


def compose(a: Pose, b: Pose) -> Pose:
    """The pose of frame b, given relative to frame a, in a's parent frame (a ⊕ b)."""
    ax, ay, ath = a
    bx, by, bth = b
    c, s = math.cos(ath), math.sin(ath)
    return (ax + c * bx - s * by, ay + s * bx + c * by, wrap_angle(ath + bth))


def inverse(a: Pose) -> Pose:
    """The pose of the parent frame as seen from frame a (a⁻¹)."""
    ax, ay, ath = a
    c, s = math.cos(ath), math.sin(ath)
    return (-(c * ax + s * ay), s * ax - c * ay, wrap_angle(-ath))


def relative(a: Pose, b: Pose) -> Pose:
    """Pose b (in the common parent frame) as seen from frame a: a⁻¹ ⊕ b."""
    ax, ay, ath = a
    bx, by, bth = b
    c, s = math.cos(ath), math.sin(ath)
    dx, dy = bx - ax, by - ay
    return (c * dx + s * dy, -s * dx + c * dy, wrap_angle(bth - ath))


def to_frame(pose: Pose, x_m: float, y_m: float) -> Tuple[float, float]:
    """The point (x_m, y_m) of the parent frame expressed in the frame `pose`."""
    px, py, th = pose
    c, s = math.cos(th), math.sin(th)
    dx, dy = x_m - px, y_m - py
    return (c * dx + s * dy, -s * dx + c * dy)


def arc(distance_m: float, turn_rad: float) -> Pose:
    """The pose change of a unicycle that drives `distance_m` while turning by `turn_rad` at
    constant rates (a circular arc; a straight line when the turn is zero)."""
    if abs(turn_rad) < 1e-9:
        return (distance_m, 0.5 * distance_m * turn_rad, turn_rad)
    r = distance_m / turn_rad
    return (r * math.sin(turn_rad), r * (1.0 - math.cos(turn_rad)), turn_rad)


def transform_points(pose: Pose, points_xy: NDArray[Any]) -> NDArray[Any]:
    """Points (N, 2) given in frame `pose`, expressed in its parent frame; keeps the dtype."""
    px, py, th = pose
    c, s = math.cos(th), math.sin(th)
    dtype = points_xy.dtype
    out = np.empty_like(points_xy)
    x = points_xy[:, 0]
    y = points_xy[:, 1]
    # Python floats would upcast float32 columns to float64; cast the coefficients instead.
    cc, ss = dtype.type(c), dtype.type(s)
    # (c·x − s·y) + px and (s·x + c·y) + py, in place
    column = cc * x
    column -= ss * y
    column += dtype.type(px)
    out[:, 0] = column
    column = ss * x
    column += cc * y
    column += dtype.type(py)
    out[:, 1] = column
    return out


def footprint_distance(
    length_m: float, width_m: float, x_m: NDArray[Any], y_m: NDArray[Any]
) -> NDArray[Any]:
    """Distance (m) of points in a robot's own frame from its rectangular footprint (0 inside)."""
    dx = np.maximum(np.abs(x_m) - 0.5 * length_m, 0.0)
    dy = np.maximum(np.abs(y_m) - 0.5 * width_m, 0.0)
    distance: NDArray[Any] = np.hypot(dx, dy)
    return distance


def check_pose(name: str, x_m: float, y_m: float, theta_rad: float) -> Pose:
    """(x, y, theta) as floats, or RuntimeInputError naming `name` if any is not finite."""
    try:
        pose = (float(x_m), float(y_m), float(theta_rad))
    except (TypeError, ValueError):
        raise RuntimeInputError(
            "{} must be three numbers (x_m, y_m, theta_rad), got {!r}".format(
                name, (x_m, y_m, theta_rad)
            )
        ) from None
    if not all(math.isfinite(v) for v in pose):
        raise RuntimeInputError("{} must be finite, got {!r}".format(name, pose))
    return pose


def check_time(name: str, t_s: float) -> float:
    """`t_s` as a float, or RuntimeInputError naming `name` if it is not a finite number."""
    if type(t_s) is float and t_s - t_s == 0.0:  # the usual case: finite (inf − inf is nan)
        return t_s
    try:
        value = float(t_s)
    except (TypeError, ValueError):
        raise RuntimeInputError(
            "{} must be a number of seconds, got {!r}".format(name, t_s)
        ) from None
    if not math.isfinite(value):
        raise RuntimeInputError("{} must be finite, got {!r}".format(name, t_s))
    return value


class PoseHistory:
    """The robot's own recent poses (in its world frame), to ask where it was at a past instant.

    Used to shift a LIDAR cloud from the robot's pose at the scan's stamp to its pose now, and
    to place teammates' planned footprints in the frame the scan was taken in. Poses are kept
    for `horizon_s` seconds. Between samples the pose is interpolated linearly (heading along
    the shorter arc); outside the samples it is held at the nearest one, because extrapolating
    a noisy pose is worse than a bounded error of one sample interval.
    """

    def __init__(self, horizon_s: float = 3.0, rate_radius_m: float = 0.0) -> None:
        self.horizon_s = horizon_s
        self.rate_radius_m = rate_radius_m
        self._times: List[float] = []
        self._poses: List[Pose] = []

    def __len__(self) -> int:
        return len(self._times)

    def add(self, t_s: float, pose: Pose) -> None:
        """Record `pose` at `t_s`; a sample older than the newest one replaces nothing and is
        inserted in order (poses may arrive slightly out of order from a TF buffer)."""
        if self._times and t_s >= self._times[-1]:
            if t_s == self._times[-1]:
                self._poses[-1] = pose
            else:
                self._times.append(t_s)
                self._poses.append(pose)
        else:
            i = bisect.bisect_left(self._times, t_s)
            if i < len(self._times) and self._times[i] == t_s:
                self._poses[i] = pose
            else:
                self._times.insert(i, t_s)
                self._poses.insert(i, pose)
        times = self._times
        cutoff = times[-1] - self.horizon_s
        # Keep one sample before the cutoff so that instants right at the horizon interpolate:
        # drop the samples before the last one older than the cutoff, if there are any.
        if len(times) > 1 and times[1] < cutoff:
            drop = bisect.bisect_left(times, cutoff)
            del times[: drop - 1]
            del self._poses[: drop - 1]

    @property
    def latest(self) -> Optional[Tuple[float, Pose]]:
        """(t_s, pose) of the newest sample, or None."""
        if not self._times:
            return None
        return self._times[-1], self._poses[-1]

    def at(self, t_s: float) -> Optional[Pose]:
        """The pose at `t_s` (interpolated, or held at the nearest sample); None when empty."""
        times = self._times
        if not times:
            return None
        if t_s <= times[0]:
            return self._poses[0]
        if t_s >= times[-1]:
            return self._poses[-1]
        i = bisect.bisect_right(times, t_s)
        t0, t1 = times[i - 1], times[i]
        p0, p1 = self._poses[i - 1], self._poses[i]
        f = (t_s - t0) / (t1 - t0)
        dth = wrap_angle(p1[2] - p0[2])
        return (
            p0[0] + f * (p1[0] - p0[0]),
            p0[1] + f * (p1[1] - p0[1]),
            wrap_angle(p0[2] + f * dth),
        )

    def nearest(self, t_s: float) -> Optional[Tuple[float, Pose, int]]:
        """(stamp, pose, index) of the sample nearest to `t_s`, or None when empty; `rate`
        tells how fast it moved around the sample `index` (asked separately: a caller that
        discards the sample saves the arithmetic)."""
        times = self._times
        if not times:
            return None
        i = bisect.bisect_left(times, t_s)
        if i == len(times) or (i > 0 and t_s - times[i - 1] <= times[i] - t_s):
            i -= 1
        return times[i], self._poses[i], i

    def rate(self, index: int) -> Optional[float]:
        """How fast the footprint moved around the sample `index` (from `nearest`, before
        the next `add`), None with a single sample: the larger over the two sample intervals
        next to it of (distance + radius × turn) / time, for the radius `rate_radius_m` —
        multiply by a time to bound how far any point of a body of that radius moved."""
        times = self._times
        poses = self._poses
        rate: Optional[float] = None
        for j in (index - 1, index):
            if j >= 0 and j + 1 < len(times):
                a, b = poses[j], poses[j + 1]
                moved = math.hypot(b[0] - a[0], b[1] - a[1])
                turn = abs(wrap_angle(b[2] - a[2]))
                r = (moved + self.rate_radius_m * turn) / (times[j + 1] - times[j])
                rate = r if rate is None else max(rate, r)
        return rate

    def speed(self, t_s: float, window_s: float = 0.2) -> Optional[float]:
        """Signed forward speed (m/s) over the `window_s` before `t_s`, from the poses; None if
        fewer than two samples lie in reach."""
        if len(self._times) < 2:
            return None
        t0 = max(self._times[0], t_s - window_s)
        t1 = min(self._times[-1], t_s)
        if t1 - t0 <= 1e-6:
            return None
        a = self.at(t0)
        b = self.at(t1)
        assert a is not None and b is not None
        along, _, _ = relative(a, b)
        return along / (t1 - t0)
