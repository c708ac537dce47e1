"""Runtime core benchmark: obstacle detection per LIDAR frame and one control step.

    .venv/bin/python benchmarks/bench_runtime.py [--frames N]

Prints, for an Ouster-like frame of 1024 × 128 = 131,072 points and one of 2048 × 128 =
262,144 points (targets ≤ 5 ms and ≤ 10 ms per frame): the time of `SafetyMonitor.
process_cloud` (crop, height band, masking two teammates, lag shift, stop lanes) and of the
whole `RobotRuntime.on_cloud` around it; then the time of one tracking-controller command and
of one whole `RobotRuntime.step` (in µs). The frames are ray-cast analytically in a furnished
room (floor, ceiling, walls, two teammates, people), so the share of points that survive the
crop is realistic. Figures are medians (p90 in brackets) over repeated runs, wall-clock,
single-threaded, on the machine printed first.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "runtime"))

from _machine import machine  # noqa: E402
from choreo_runtime.control import (  # noqa: E402
    STOP,
    Limits,
    Reference,
    TrackingController,
)
from choreo_runtime.safety import SafetyMonitor, TeammateFootprint  # noqa: E402


def row(label: str, figure: str, note: str = "") -> None:
    """One aligned line of output."""
    print(f"  {label:<46} {figure:>10}  {note}".rstrip())


def ouster_frame(columns: int, rows: int = 128, seed: int = 0) -> np.ndarray:
    """A (columns · rows, 3) float32 frame in base_link: a 45° vertical field of view from a
    sensor 0.6 m above the floor, in a 10 × 8 × 3 m room with a person 0.9 m ahead, two
    teammates beside and behind, and a pillar; 2 cm range noise, like a real frame."""
    rng = np.random.default_rng(seed)
    az = np.linspace(-math.pi, math.pi, columns, endpoint=False)
    el = np.radians(np.linspace(-22.5, 22.5, rows))
    az_g, el_g = np.meshgrid(az, el, indexing="xy")
    d = np.stack(
        [np.cos(el_g) * np.cos(az_g), np.cos(el_g) * np.sin(az_g), np.sin(el_g)], axis=-1
    ).reshape(-1, 3)
    origin = np.array([0.0, 0.0, 0.6])
    # Robot at (3, 4) in a room [0, 10] × [0, 8] × [0, 3]: distances to the six planes.
    pos = np.array([3.0, 4.0, 0.6])
    t = np.full(len(d), np.inf)
    for axis, lo, hi in ((0, 0.0, 10.0), (1, 0.0, 8.0), (2, 0.0, 3.0)):
        comp = d[:, axis]
        with np.errstate(divide="ignore", invalid="ignore"):
            t_hi = np.where(comp > 1e-9, (hi - pos[axis]) / comp, np.inf)
            t_lo = np.where(comp < -1e-9, (lo - pos[axis]) / comp, np.inf)
        t = np.minimum(t, np.minimum(t_hi, t_lo))
    # Upright cylinders (x, y, radius, height) in base_link: a person, two teammates, a pillar.
    for cx, cy, r, h in (
        (0.9 + 0.6, 0.1, 0.25, 1.8),
        (0.0, 1.0, 0.5, 0.8),
        (-1.6, 0.0, 0.5, 0.8),
        (2.5, -1.5, 0.3, 3.0),
    ):
        dx, dy = d[:, 0], d[:, 1]
        a = dx * dx + dy * dy
        b = -2.0 * (dx * cx + dy * cy)
        c = cx * cx + cy * cy - r * r
        disc = b * b - 4 * a * c
        with np.errstate(invalid="ignore", divide="ignore"):
            hit = (disc >= 0) & (a > 1e-12)
            tc = np.where(hit, (-b - np.sqrt(np.where(hit, disc, 0.0))) / (2 * a), np.inf)
        z = origin[2] + tc * d[:, 2]
        ok = (tc > 0) & (z >= 0.0) & (z <= h)
        t = np.where(ok & (tc < t), tc, t)
    t = t + rng.normal(0.0, 0.02, len(t))
    t[t < 0.3] = np.nan  # the LIDAR sees nothing nearer than 30 cm
    pts = origin + d * t[:, None]
    return pts.astype(np.float32)


def timed(fn, repeats: int) -> tuple:
    """(median, p90) wall time of fn() in seconds."""
    fn()  # warm up
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t0)
    samples.sort()
    return statistics.median(samples), samples[int(0.9 * (len(samples) - 1))]


def bench_detection(frames: int) -> None:
    teammates = [
        TeammateFootprint("R2", (3.0, 5.0, 0.0), 1.2, 0.6),
        TeammateFootprint("R3", (1.4, 4.0, 0.0), 1.2, 0.6),
    ]
    pose_then = (3.0, 4.0, 0.0)
    pose_now = (3.21, 4.0, 0.02)  # 0.3 s later at 0.7 m/s
    print("obstacle detection per frame (crop + band + 2 teammates + lag shift + lanes):")
    for columns, target_ms in ((1024, 5.0), (2048, 10.0)):
        frame = ouster_frame(columns)
        monitor = SafetyMonitor(1.2, 0.6, 1.0)
        for dtype in (np.float32, np.float64):
            pts = frame.astype(dtype)

            def detect(m=monitor, p=pts):
                return m.process_cloud(1.0, 0.7, p, pose_then, pose_now, teammates)

            med, p90 = timed(detect, frames)
            report = detect()
            row(
                f"{len(pts):,} points, {np.dtype(dtype).name}",
                f"{med * 1e3:.2f} ms",
                f"(p90 {p90 * 1e3:.2f}; target ≤ {target_ms:.0f} ms) {len(report.points_xy):,}"
                f" kept, {report.n_teammate_masked:,} teammate points masked,"
                f" stop_front={report.stop_front}",
            )
        med, p90 = timed(lambda m=monitor: m.assess(pose_now, 0.7), frames * 5)
        row(
            "  re-used at a later pose (each control step)",
            f"{med * 1e6:.0f} µs",
            f"(p90 {p90 * 1e6:.0f})",
        )


def bench_runtime_on_cloud(frames: int) -> None:
    from choreo_runtime.robot import RobotRuntime

    runtime = RobotRuntime(_bench_plan(), "R1")
    for k in range(40):
        runtime.on_pose(0.05 * k, 0.035 * k, 0.0, 0.0)
    frame = ouster_frame(1024)
    med, p90 = timed(lambda: runtime.on_cloud(2.0, 1.7, frame), frames)
    row(
        "RobotRuntime.on_cloud, 131,072 points",
        f"{med * 1e3:.2f} ms",
        f"(p90 {p90 * 1e3:.2f}; before the start: no teammate masked)",
    )


def _bench_plan():
    from choreo_runtime.plan import load_plan, seal_plan

    n = 101
    samples = [[0.1 * k, 0.07 * k, 0.0, 0.0, 0.7, 0.0, 0.07 * k, 0.0] for k in range(n)]
    samples[0][4] = 0.7
    content = {
        "duration": 10.0,
        "robots": {
            role: {
                "model": "sim2d",
                "length": 1.2,
                "width": 0.6,
                "v_max": 1.0,
                "w_max": math.pi,
                "a_max": 1.0,
                "alpha_max": 2.0,
            }
            for role in ("R1", "R2")
        },
        "leaders": [{"id": "L0", "samples": samples}],
        "assignments": {
            "R1": [
                {
                    "t0": 0.0,
                    "t1": 10.0,
                    "leader": "L0",
                    "offset_from": [0.5, 0.6],
                    "offset_to": [0.5, 0.6],
                }
            ],
            "R2": [
                {
                    "t0": 0.0,
                    "t1": 10.0,
                    "leader": "L0",
                    "offset_from": [0.5, -0.6],
                    "offset_to": [0.5, -0.6],
                }
            ],
        },
        "events": [],
    }
    return load_plan(seal_plan(content))


def bench_control(calls: int) -> None:
    limits = Limits(1.0, math.pi, 1.0, 2.0)
    controller = TrackingController(limits)
    ref = Reference((1.0, 0.1, 0.05), 0.7, 0.1)
    state = {"t": 0.0}

    def one() -> None:
        state["t"] += 0.1
        controller.command(state["t"], (0.98, 0.12, 0.04), ref, STOP)

    samples = []
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(calls):
            one()
        samples.append((time.perf_counter() - t0) / calls)
    print("control step:")
    row("TrackingController.command", f"{min(samples) * 1e6:.1f} µs", f"(best of 5 × {calls:,})")

    plan = _bench_plan()
    from choreo_runtime.robot import RobotRuntime

    runtime = RobotRuntime(plan, "R1")
    # Start it alone: a one-robot view of a two-robot plan would wait for R2, so fake R2's
    # messages by running a second runtime alongside until both start.
    other = RobotRuntime(plan, "R2")
    t = 0.0
    empty = np.zeros((0, 3), np.float32)
    while not (runtime.started and other.started):
        for rt, y in ((runtime, 0.6), (other, -0.6)):
            rt.on_pose(t, -0.5, y, 0.0)
            rt.on_cloud(t, t - 0.3, empty)
        a, b = runtime.step(t), other.step(t)
        if a.sync_message:
            other.on_sync_message(t, a.sync_message)
        if b.sync_message:
            runtime.on_sync_message(t, b.sync_message)
        t += 0.1
    cloud = ouster_frame(1024)
    runtime.on_cloud(t, t - 0.3, cloud)
    steps = 2000
    t0 = time.perf_counter()
    for k in range(steps):
        tk = t + 0.001 * k
        runtime.on_pose(tk, -0.5 + 0.0007 * k, 0.6, 0.0)
        runtime.step(tk)
    per = (time.perf_counter() - t0) / steps
    kept = len(runtime.safety.cloud.points_xy)
    row(
        "RobotRuntime.on_pose + step (tracking)",
        f"{per * 1e6:.0f} µs",
        f"(mean of {steps:,}; re-shifts a cloud of {kept:,} kept points)",
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=100, help="timed frames per figure")
    args = parser.parse_args()
    print(f"machine: {machine()}")
    bench_detection(args.frames)
    bench_runtime_on_cloud(args.frames)
    bench_control(20000)


if __name__ == "__main__":
    main()
