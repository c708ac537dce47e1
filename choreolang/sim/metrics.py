"""What a run measured: the keys of `metrics.json`.

Times called `t` are plan time of the formation — seconds since the agreed start, the clock of
the world file's events — so they line up with the scenario and the world. Keys:

* `collisions`: every contact, once when it begins: {t, a, b, speed, speeds} — a is a robot, b a
  robot, obstacle, spectator or "wall"; `speed` their relative speed (m/s), `speeds` each
  moving body's own speed.
* `formation.max_pair_error_m`: over the pairs of robots following the same leader (one
  formation) at the same instant, the largest |actual distance − distance between their
  planned slots| (the thesis's measure of how well a formation keeps its shape);
  `formation.max_slot_error_m` and `formation.rms_slot_error_m`: each robot's distance from
  its own slot, largest and root-mean-square over robots and control steps. Slots are taken
  at the show's plan time (from the earliest agreed start, less the time the formation held:
  the median of the robots' own plan times while any holds), so a robot that stopped or fell
  behind counts as off its slot; all from the start on, including the settling after the end.
* `min_clearance_m`: the smallest footprint distance to another robot, an obstacle, a wall and a
  spectator (null where there are none), over every kinematic sub-step.
* `stops`: {t, robot, duration_s, reason, ended}: an obstacle stop (the robot held back by its
  stop flags) or a fault (reason: the fault; a fault is latched, so it lasts to the end).
* `holds`: {t, robot, duration_s, plan_time_s, ended}: a formation hold as one robot lived it —
  its plan clock standing still at plan time `plan_time_s` because it or a teammate stopped for
  an obstacle (docs/runtime.md, "Formation hold"); the robot that stopped has a `stops` entry
  too. `t` is the world's time (the show's clock keeps running while the plan holds).
* `errors`: {t, robot, reason}: a robot entering its error state or refusing to start.
* `announcements`: {t, robot, kind, text}: what the robots said, beeped and logged as cleared.
* `start_skew_s`: the spread of the robots' start instants in true time (null if one never
  started). `sim_time_s`, `wall_time_s` (the stepping loop alone), `speedup` = their ratio.
* `robots`: per robot its final mode, the reason for it, and how far it drove.
* `run`: what was simulated (controller, seed, world, plan digest, LIDAR, actuators, network).
"""

from __future__ import annotations

import math
from dataclasses import asdict
from typing import TYPE_CHECKING, Any

import numpy as np
from choreo_runtime.robot import Mode
from numpy.typing import NDArray

if TYPE_CHECKING:
    from choreolang.sim.engine import Simulation

METRIC_KEYS = (
    "collisions",
    "formation",
    "min_clearance_m",
    "stops",
    "holds",
    "errors",
    "announcements",
    "start_skew_s",
    "sim_time_s",
    "wall_time_s",
    "speedup",
    "robots",
    "run",
)


def _round(value: float | None, digits: int = 4) -> float | None:
    if value is None or not math.isfinite(value):
        return None
    return round(float(value), digits)


def compute(sim: Simulation) -> dict[str, Any]:
    """The metrics of a finished simulation (see the module docstring)."""
    from choreolang.sim.engine import MODE_CODE

    trace = sim.trace
    data = trace.arrays()
    origin = sim.formation_start_s if sim.formation_start_s is not None else 0.0
    t_true = data["t_s"]

    def plan_t(t: float) -> float | None:
        return _round(t - origin, 3)

    poses = data["poses"]
    show_t = plan_times_of(sim, t_true)
    slots = show_slots(sim, show_t)
    plan_times = np.repeat(show_t[:, None], len(sim.roles), axis=1)
    valid = plan_times >= 0.0  # (T, R): the show has started
    slot_err = np.hypot(poses[..., 0] - slots[..., 0], poses[..., 1] - slots[..., 1])
    errs = slot_err[valid]
    formation = {
        "max_pair_error_m": _round(_max_pair_error(sim, poses, slots, plan_times, valid)),
        "max_slot_error_m": _round(float(errs.max())) if errs.size else None,
        "rms_slot_error_m": _round(float(np.sqrt(np.mean(errs**2)))) if errs.size else None,
    }
    collisions = [
        {
            "t": plan_t(c.t_s),
            "a": c.a,
            "b": c.b,
            "speed": _round(c.speed_m_s, 3),
            "speeds": {k: _round(v, 3) for k, v in c.speeds_m_s.items()},
        }
        for c in sim.contact_list
    ]
    clearance = {
        kind: _round(sim.contacts.clearance.get(kind))
        for kind in ("robots", "obstacles", "walls", "spectators")
    }
    errors = [
        {"t": plan_t(t), "robot": role, "reason": event.text}
        for t, role, event in trace.events
        if event.kind == "error"
    ]
    announcements = [
        {"t": plan_t(t), "robot": role, "kind": event.kind, "text": event.text}
        for t, role, event in trace.events
        if event.kind in ("say", "beep", "clear")
    ]
    stops = _stops(sim, data, plan_t)
    starts = trace.start_s
    skew = max(starts.values()) - min(starts.values()) if len(starts) == len(sim.roles) else None
    wall = sim.wall_time_s
    sim_time = sim.t_s
    robots = {}
    error_code = MODE_CODE[Mode.ERROR]
    for i, role in enumerate(sim.roles):
        path = poses[:, i, :2]
        driven = float(np.hypot(*np.diff(path, axis=0).T).sum()) if len(path) > 1 else 0.0
        final_mode = sim.runtimes[i].mode
        robots[role] = {
            "mode": final_mode,
            "reason": trace.mode_reasons.get(role),
            "started": role in starts,
            "distance_m": _round(driven, 3),
            "error": bool(np.any(data["modes"][:, i] == error_code)),
        }
    net = sim.network
    run = {
        "controller": sim.controller,
        "seed": sim.seed,
        "world": sim.world.name,
        "plan_digest": sim.plan.digest,
        "plan_duration_s": sim.plan.duration,
        "robots": len(sim.roles),
        "control_period_s": sim.config.control_period_s,
        "substeps": sim.config.substeps,
        "lidar": asdict(sim.lidar),
        "actuators": asdict(sim.actuators),
        "network": {
            **asdict(net.config),
            "sent": net.sent,
            "lost": net.lost,
            "duplicated": net.duplicated,
        },
        "clock_offsets_s": {r: float(o) for r, o in zip(sim.roles, sim.offsets, strict=True)},
        "ended": sim.done_reason,
        "steps": len(t_true),
    }
    return {
        "collisions": collisions,
        "formation": formation,
        "min_clearance_m": clearance,
        "stops": stops,
        "holds": _holds(sim, data, plan_t),
        "errors": errors,
        "announcements": announcements,
        "start_skew_s": _round(skew, 6),
        "sim_time_s": _round(sim_time, 3),
        "wall_time_s": _round(wall, 4),
        "speedup": _round(sim_time / wall, 1) if wall > 0 else None,
        "robots": robots,
        "run": run,
    }


def plan_times_of(sim: Simulation, t_true: NDArray[Any]) -> NDArray[Any]:
    """The show's plan time at the trace's true times `t_true` (from the earliest agreed
    start, less the time the robots' plan clocks stood still in formation holds, averaged
    over the robots; −inf before any start is agreed)."""
    if sim.formation_start_s is None:
        return np.full(len(t_true), -np.inf)
    t = np.asarray(t_true, dtype=float)
    out: NDArray[Any] = t - sim.formation_start_s
    held = np.array(sim.trace.held, dtype=float).reshape(-1, len(sim.roles))
    if len(held) == len(t) and len(t) > 1 and held.any():
        # A step counts as held from its instant to the next one.
        share = held[:-1].mean(axis=1) * np.diff(t)
        out[1:] -= np.cumsum(share)
    return out


def show_slots(sim: Simulation, plan_t: NDArray[Any]) -> NDArray[Any]:
    """(T, R, 3) every robot's slot in the room at the show's plan times `plan_t` — where the
    plan wants it at that instant of the show, whatever the robot's own clock says."""
    clipped = np.clip(np.nan_to_num(plan_t, neginf=0.0), 0.0, sim.plan.duration)
    out = np.empty((len(plan_t), len(sim.roles), 3))
    for i, role in enumerate(sim.roles):
        p = sim.plan.slot_poses(role, clipped)
        x, y, th = sim.world.to_world(p[:, 0], p[:, 1], p[:, 2])
        out[:, i, 0], out[:, i, 1], out[:, i, 2] = x, y, th
    return out


def leader_codes(sim: Simulation, plan_times: NDArray[Any]) -> NDArray[Any]:
    """(T, R) integer code of the leader each robot's slot follows at its plan time."""
    plan = sim.plan
    codes = {leader: k for k, leader in enumerate(plan.leader_ids)}
    out = np.zeros(plan_times.shape, dtype=np.int64)
    for i, role in enumerate(sim.roles):
        segments = plan.assignments[role]
        t0s = np.array([seg.t0_s for seg in segments])
        ids = np.array([codes[seg.leader] for seg in segments])
        pt = np.nan_to_num(plan_times[:, i], nan=0.0)
        index = np.clip(np.searchsorted(t0s, pt, side="right") - 1, 0, len(segments) - 1)
        out[:, i] = ids[index]
    return out


def _max_pair_error(
    sim: Simulation,
    poses: NDArray[Any],
    slots: NDArray[Any],
    plan_times: NDArray[Any],
    valid: NDArray[Any],
) -> float | None:
    n = len(sim.roles)
    if n < 2:
        return None
    leaders = leader_codes(sim, plan_times)
    worst: float | None = None
    for i in range(n - 1):
        j = np.arange(i + 1, n)
        together = valid[:, i : i + 1] & valid[:, j] & (leaders[:, i : i + 1] == leaders[:, j])
        if not together.any():
            continue
        actual = np.hypot(
            poses[:, i : i + 1, 0] - poses[:, j, 0], poses[:, i : i + 1, 1] - poses[:, j, 1]
        )
        planned = np.hypot(
            slots[:, i : i + 1, 0] - slots[:, j, 0], slots[:, i : i + 1, 1] - slots[:, j, 1]
        )
        err = float(np.abs(actual - planned)[together].max())
        worst = err if worst is None else max(worst, err)
    return worst


def _intervals(column: NDArray[Any]) -> list[tuple[int, int]]:
    """(first index, index after the last) of each run of True in `column`."""
    edges = np.diff(np.concatenate([[0], column.astype(np.int8), [0]]))
    return list(zip(np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0], strict=True))


def _holds(sim: Simulation, data: dict[str, Any], plan_t: Any) -> list[dict[str, Any]]:
    t = data["t_s"]
    out: list[dict[str, Any]] = []
    for i, role in enumerate(sim.roles):
        for begin, stop in _intervals(data["held"][:, i]):
            ended = stop < len(t)
            out.append(
                {
                    "t": plan_t(float(t[begin])),
                    "robot": role,
                    "duration_s": _round(float((t[stop] if ended else sim.t_s) - t[begin]), 3),
                    "plan_time_s": _round(float(data["plan_times"][begin, i]), 3),
                    "ended": bool(ended),
                }
            )
    out.sort(key=lambda h: (h["t"], h["robot"]))
    return out


def _stops(sim: Simulation, data: dict[str, Any], plan_t: Any) -> list[dict[str, Any]]:
    from choreolang.sim.engine import MODE_CODE

    t = data["t_s"]
    end = sim.t_s
    out: list[dict[str, Any]] = []
    reasons: dict[str, str] = {}
    for _, role, event in sim.trace.events:
        if event.kind == "error" and role not in reasons:
            reasons[role] = event.text
    error_code = MODE_CODE[Mode.ERROR]
    for i, role in enumerate(sim.roles):
        for kind, column in (
            ("obstacle", data["blocked"][:, i]),
            ("error", data["modes"][:, i] == error_code),
        ):
            for begin, stop in _intervals(column):
                ended = stop < len(t)
                t_end = t[stop] if ended else end
                out.append(
                    {
                        "t": plan_t(float(t[begin])),
                        "robot": role,
                        "duration_s": _round(float(t_end - t[begin]), 3),
                        "reason": kind if kind == "obstacle" else reasons.get(role, "error"),
                        "ended": bool(ended),
                    }
                )
    out.sort(key=lambda s: (s["t"], s["robot"]))
    return out
