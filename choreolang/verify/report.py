"""The verification report (`choreo check --report DIR`): PNG plots and the same data as JSON.

Files written into DIR:

* `clearance.png` — the closest-pair distance over time, the margin as a line, conflicts shaded;
* `paths.png` — the room from above: every slot's path, the obstacles, and the footprints of
  the robots where they come closest in each conflict or arena violation;
* `verify.json` — everything in the plots and the diagnostics' findings: the clearance series,
  conflicts, arena violations, the feasibility table, the (sub-sampled) paths;
* `report.md` — a summary with the feasibility table, for people.

matplotlib is imported here only, and only when a report is written.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from choreo_runtime import Plan

from choreolang.verify.feasibility import QUANTITIES
from choreolang.verify.footprint import Array, box_corners

if TYPE_CHECKING:
    from choreolang.verify import VerifyResult

REPORT_VERSION = 1
_MAX_PATH_POINTS = 400_000  # over all robots, in verify.json and the top-down plot
_MAX_MARKED = 24  # conflicts drawn with footprints and labels; the rest as crosses

_UNITS = {
    "speed": "m/s",
    "turn_rate": "rad/s",
    "acceleration": "m/s²",
    "angular_acceleration": "rad/s²",
}


def _finite(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def _paths(result: VerifyResult, plan: Plan) -> tuple[Array, dict[str, Array]]:
    """Every slot's (x, y) in the world frame on a grid coarse enough for the report."""
    duration = plan.duration
    n_robots = max(len(plan.roles), 1)
    count = int(min(max(_MAX_PATH_POINTS // n_robots, 50), max(duration / 0.05, 2)))
    times = np.linspace(0.0, duration, max(count, 2))
    out = {}
    for role in plan.roles:
        poses = plan.slot_poses(role, times)
        x, y, theta = poses[:, 0], poses[:, 1], poses[:, 2]
        if result.world is not None:
            x, y, theta = result.world.to_world(x, y, theta)
        out[role] = np.stack([x, y, theta], axis=1)
    return times, out


def report_data(result: VerifyResult, plan: Plan) -> dict[str, Any]:
    """The report's JSON document."""
    series = result.clearance_series
    times, paths = _paths(result, plan)
    world = result.world
    return {
        "format": "choreo-verify-report",
        "version": REPORT_VERSION,
        "plan_digest": plan.digest,
        "duration_s": plan.duration,
        "margin_m": result.margin_m,
        "world": None if world is None else world.name,
        "robots": {
            role: {
                "model": spec.model,
                "length_m": spec.length_m,
                "width_m": spec.width_m,
            }
            for role, spec in plan.robots.items()
        },
        "clearance": {
            "exact_up_to_m": series.exact_up_to_m,
            "t_s": [float(t) for t in series.t_s],
            "closest_m": [_finite(d) for d in series.closest_m],
            "pair": [list(p) if p is not None else None for p in series.pairs],
        },
        "conflicts": [
            {
                "robot_a": c.robot_a,
                "robot_b": c.robot_b,
                "t_start_s": c.t_start_s,
                "t_end_s": c.t_end_s,
                "t_closest_s": c.t_closest_s,
                "closest_m": c.closest_m,
                "cause": c.cause,
                "line_a": c.line_a,
                "line_b": c.line_b,
                "pose_a": list(c.pose_a),
                "pose_b": list(c.pose_b),
            }
            for c in result.conflicts
        ],
        "arena": [
            {
                "robot": v.robot,
                "obstacle": v.obstacle,
                "t_start_s": v.t_start_s,
                "t_end_s": v.t_end_s,
                "t_closest_s": v.t_closest_s,
                "closest_m": v.closest_m,
                "line": v.line,
                "pose": list(v.pose),
            }
            for v in result.arena
        ],
        "lane_stops": [
            {
                "robot": s.robot,
                "obstacle": s.shape,
                "t_start_s": s.t_start_s,
                "t_end_s": s.t_end_s,
                "ahead_m": s.ahead_m,
                "beside_m": s.beside_m,
                "limit_m": s.limit_m,
                "threshold_m": s.threshold_m,
                "short_m": s.short_m,
                "speed_m_s": s.speed_m_s,
                "forward": s.forward,
                "pose": list(s.pose),
            }
            for s in result.lane_stops
        ],
        "feasibility": [
            {
                "role": f.role,
                "model": f.model,
                **{
                    q: {
                        "peak": f.peak(q).value,
                        "limit": f.peak(q).limit,
                        "t_s": f.peak(q).t_s,
                        "exceeded": f.peak(q).exceeded,
                    }
                    for q in QUANTITIES
                },
            }
            for f in result.feasibility
        ],
        "paths": {
            "t_s": [float(t) for t in times],
            "robots": {
                role: {"x": p[:, 0].round(4).tolist(), "y": p[:, 1].round(4).tolist()}
                for role, p in paths.items()
            },
        },
        "stats": {
            "robots": result.stats.robots,
            "samples": result.stats.samples,
            "candidate_windows": result.stats.candidate_windows,
            "refinements": result.stats.refinements,
            "total_s": result.stats.total_s,
        },
    }


def write_report(result: VerifyResult, directory: str | Path) -> tuple[Path, ...]:
    """Write the report's files into `directory` (created if missing); returns their paths."""
    plan = result.plan
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    data = report_data(result, plan)
    json_path = out / "verify.json"
    text = json.dumps(data, ensure_ascii=False, separators=(",", ":"))
    json_path.write_text(text + "\n", encoding="utf-8")
    written = [json_path]
    written.append(_plot_clearance(result, out / "clearance.png"))
    written.append(_plot_paths(result, plan, out / "paths.png"))
    md = out / "report.md"
    md.write_text(_markdown(result, plan), encoding="utf-8")
    written.append(md)
    return tuple(written)


def _figure(width_in: float, height_in: float) -> Any:
    from matplotlib.figure import Figure

    return Figure(figsize=(width_in, height_in), dpi=110, layout="constrained")


def _plot_clearance(result: VerifyResult, path: Path) -> Path:
    series = result.clearance_series
    fig = _figure(9.0, 4.0)
    ax = fig.add_subplot()
    t = series.t_s
    d = np.where(np.isfinite(series.closest_m), series.closest_m, np.nan)
    ax.plot(t, d, color="tab:blue", lw=1.2, label="closest pair")
    far = np.where(np.isinf(series.closest_m), series.exact_up_to_m, np.nan)
    if np.isfinite(far).any():
        ax.plot(
            t,
            far,
            color="tab:blue",
            lw=2.5,
            alpha=0.4,
            label=f"no pair within {series.exact_up_to_m:.2f} m",
        )
    ax.axhline(
        result.margin_m, color="tab:red", ls="--", lw=1.0, label=f"margin {result.margin_m:.2f} m"
    )
    ax.axhline(0.0, color="black", lw=0.6)
    finite = d[np.isfinite(d)]
    if len(finite) and np.nanmax(finite) > series.exact_up_to_m:
        ax.axhline(
            series.exact_up_to_m,
            color="grey",
            ls=":",
            lw=0.8,
            label=f"exact below {series.exact_up_to_m:.2f} m (above: upper bound)",
        )
    for k, c in enumerate(result.conflicts):
        ax.axvspan(
            c.t_start_s,
            max(c.t_end_s, c.t_start_s + 0.05),
            color="tab:red",
            alpha=0.15,
            lw=0,
            label="conflict" if k == 0 else None,
        )
    ax.set_xlabel("plan time (s)")
    ax.set_ylabel("closest footprint distance (m)")
    title = "Closest pair of robots over the show"
    if result.conflicts:
        title += f" — {len(result.conflicts)} conflict{'s' if len(result.conflicts) > 1 else ''}"
    ax.set_title(title)
    if len(finite):
        low = min(float(finite.min()), 0.0) - 0.05
        high = max(float(finite.max()), result.margin_m) * 1.1 + 0.05
        ax.set_ylim(low, high)
    ax.set_xlim(float(t[0]), float(t[-1]) if t[-1] > t[0] else float(t[0]) + 1.0)
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize="small")  # "upper right" hid the closest approaches
    fig.savefig(path)
    return path


def _footprint(
    ax: Any, pose: tuple[float, float, float], length_m: float, width_m: float, **style: Any
) -> None:
    from matplotlib.patches import Polygon

    x, y, th = pose
    corners = box_corners(
        np.array(x),
        np.array(y),
        np.array(math.cos(th)),
        np.array(math.sin(th)),
        np.array(length_m / 2),
        np.array(width_m / 2),
    )
    ax.add_patch(Polygon(corners, closed=True, **style))


def _plot_paths(result: VerifyResult, plan: Plan, path: Path) -> Path:
    from matplotlib.patches import Polygon

    _, paths = _paths(result, plan)
    fig = _figure(8.0, 8.0)
    ax = fig.add_subplot()
    world = result.world
    if world is not None and world.room is not None:
        outline = np.array([*world.room.outline, world.room.outline[0]])
        ax.plot(outline[:, 0], outline[:, 1], color="black", lw=2.0)
    if world is not None:
        for obstacle in world.obstacles:
            pts = np.array(obstacle.points)
            if obstacle.closed:
                ax.add_patch(Polygon(pts, closed=True, facecolor="0.6", edgecolor="0.2"))
            else:
                ax.plot(pts[:, 0], pts[:, 1], color="0.2", lw=2.5)
            ax.annotate(obstacle.name, pts.mean(axis=0), ha="center", va="center", fontsize="small")
    many = len(paths) > 12
    colours = [f"C{k % 10}" for k in range(len(paths))]
    for (role, p), colour in zip(paths.items(), colours, strict=True):
        spec = plan.robots[role]
        if many:
            ax.plot(p[:, 0], p[:, 1], color="tab:blue", lw=0.4, alpha=0.5)
        else:
            ax.plot(p[:, 0], p[:, 1], color=colour, lw=1.2, label=f"{role} ({spec.model})")
            _footprint(
                ax, tuple(p[0]), spec.length_m, spec.width_m, fill=False, edgecolor=colour, lw=0.8
            )
    for k, c in enumerate(result.conflicts):
        if k < _MAX_MARKED:
            for role, pose in ((c.robot_a, c.pose_a), (c.robot_b, c.pose_b)):
                spec = plan.robots[role]
                _footprint(
                    ax,
                    pose,
                    spec.length_m,
                    spec.width_m,
                    facecolor="tab:red",
                    alpha=0.35,
                    edgecolor="darkred",
                    lw=1.0,
                )
            mx = 0.5 * (c.pose_a[0] + c.pose_b[0])
            my = 0.5 * (c.pose_a[1] + c.pose_b[1])
            ax.annotate(
                f"{c.robot_a}–{c.robot_b}\nt = {c.t_closest_s:.1f} s",
                (mx, my),
                xytext=(8, 8),
                textcoords="offset points",
                fontsize="small",
                color="darkred",
            )
        else:
            ax.plot(
                0.5 * (c.pose_a[0] + c.pose_b[0]),
                0.5 * (c.pose_a[1] + c.pose_b[1]),
                "x",
                color="darkred",
            )
    for v in result.arena[:_MAX_MARKED]:
        spec = plan.robots[v.robot]
        _footprint(
            ax,
            v.pose,
            spec.length_m,
            spec.width_m,
            facecolor="tab:orange",
            alpha=0.45,
            edgecolor="darkorange",
            lw=1.0,
        )
        what = v.obstacle or "wall"
        ax.annotate(
            f"{v.robot} / {what}\nt = {v.t_closest_s:.1f} s",
            v.pose[:2],
            xytext=(8, -14),
            textcoords="offset points",
            fontsize="small",
            color="darkorange",
        )
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)" + ("" if world is None else f", world '{world.name}'"))
    ax.set_ylabel("y (m)")
    issues = len(result.conflicts) + len(result.arena)
    ax.set_title("Slot paths from above" + (f" — {issues} finding(s) marked" if issues else ""))
    ax.grid(alpha=0.3)
    if not many:
        ax.legend(loc="best", fontsize="small")
    fig.savefig(path)
    return path


def _markdown(result: VerifyResult, plan: Plan) -> str:
    lines = [
        "# Verification report",
        "",
        f"Plan {plan.digest[:19]}…, {plan.duration:.1f} s, {len(plan.roles)} robots, "
        f"margin {result.margin_m:.2f} m"
        + ("" if result.world is None else f", world '{result.world.name}'")
        + ".",
        "",
        f"* {len(result.conflicts)} conflict(s) between robots, {len(result.arena)} in the arena, "
        f"{len(result.lane_stops)} predicted stop(s) for walls and obstacles",
        "* plots: `clearance.png` (closest pair over time), `paths.png` (paths from above)",
        "",
    ]
    if result.conflicts:
        lines += [
            "## Conflicts",
            "",
            "| robots | from (s) | to (s) | closest (m) | at (s) | cause |",
            "|---|---|---|---|---|---|",
        ]
        for c in result.conflicts:
            lines.append(
                f"| {c.robot_a}–{c.robot_b} | {c.t_start_s:.2f} | {c.t_end_s:.2f} | "
                f"{c.closest_m:.3f} | {c.t_closest_s:.2f} | {c.cause} |"
            )
        lines.append("")
    if result.arena:
        lines += [
            "## Arena",
            "",
            "| robot | wall or obstacle | from (s) | to (s) | closest (m) |",
            "|---|---|---|---|---|",
        ]
        for v in result.arena:
            lines.append(
                f"| {v.robot} | {v.obstacle or 'wall'} | {v.t_start_s:.2f} | {v.t_end_s:.2f} | "
                f"{v.closest_m:.3f} |"
            )
        lines.append("")
    if result.lane_stops:
        lines += [
            "## Predicted stops (V203)",
            "",
            "| robot | wall or obstacle | from (s) | to (s) | in the lane (m) | stops within (m) |",
            "|---|---|---|---|---|---|",
        ]
        for stop in result.lane_stops:
            lines.append(
                f"| {stop.robot} | {stop.shape or 'wall'} | {stop.t_start_s:.2f} | "
                f"{stop.t_end_s:.2f} | {stop.ahead_m:.3f} | {stop.threshold_m:.3f} |"
            )
        lines.append("")
    header = (
        "| robot | model | "
        + " | ".join(f"{q.replace('_', ' ')} ({_UNITS[q]}) peak / limit" for q in QUANTITIES)
        + " |"
    )
    lines += ["## Feasibility", "", header, "|---|---|" + "---|" * len(QUANTITIES)]
    for f in result.feasibility:
        cells = []
        for q in QUANTITIES:
            peak = f.peak(q)
            mark = " **over**" if peak.exceeded else ""
            cells.append(f"{peak.value:.2f} / {peak.limit:.2f}{mark}")
        lines.append(f"| {f.role} | {f.model} | " + " | ".join(cells) + " |")
    lines.append("")
    return "\n".join(lines)
