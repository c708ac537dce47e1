"""Pictures of a run: the room from above with every robot's path (like thesis fig. 7.6), the
commanded speeds and the distances over time (like fig. 7.5), and an animation.

matplotlib is imported only here, with the Agg backend unless a live view asked for another:
simulating needs no display. Files go directly into the output directory: `paths.png`,
`speeds.png`, and `animation.gif` (Pillow, which comes with matplotlib) or `animation.mp4`
where ffmpeg is installed and asked for (`has_ffmpeg`; else the GIF).
"""

from __future__ import annotations

import itertools
import math
import shutil
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from choreolang.sim.engine import Simulation

PATHS_PNG = "paths.png"
SPEEDS_PNG = "speeds.png"
ANIMATION_GIF = "animation.gif"
ANIMATION_MP4 = "animation.mp4"


def has_ffmpeg() -> bool:
    """Whether an MP4 animation can be written here (ffmpeg on the PATH)."""
    return shutil.which("ffmpeg") is not None


def _pyplot(backend: str = "Agg") -> Any:
    import matplotlib

    if backend:
        matplotlib.use(backend, force=False)
    import matplotlib.pyplot as plt

    return plt


def _colours(n: int) -> list[Any]:
    import matplotlib

    cmap = matplotlib.colormaps["tab10" if n <= 10 else "turbo"]
    return [cmap(i % 10) if n <= 10 else cmap(i / max(n - 1, 1)) for i in range(n)]


_DASHES = ("-", "--", "-.", ":")


def _line_styles(n: int) -> list[dict[str, Any]]:
    """Per robot: colour, line style and width, so that robots whose lines coincide all stay
    visible — the first robot widest and solid underneath, each later one narrower and
    dashed differently on top (a large fleet: thin solid lines, told apart by colour)."""
    colours = _colours(n)
    if n > len(_DASHES) * 3:
        return [{"color": c, "ls": "-", "lw": 1.0} for c in colours]
    return [
        {"color": c, "ls": _DASHES[i % len(_DASHES)], "lw": 3.4 - 2.1 * i / max(n - 1, 1)}
        for i, c in enumerate(colours)
    ]


STOP_MARKER: dict[str, Any] = {"marker": "D", "ms": 7, "mfc": "white", "mew": 2.0, "ls": ""}
"""How an obstacle stop is marked, in the colour of the robot that stopped."""
FAULT_MARKER: dict[str, Any] = {
    "marker": "o",
    "color": "red",
    "ms": 9,
    "mfc": "none",
    "mew": 2.0,
    "ls": "",
}
"""Where a robot entered its error state (a fault: LIDAR or pose lost, ...)."""
HOLD_COLOUR = "0.5"
HOLD_ALPHA = 0.2


def first_faults(data: dict[str, Any]) -> list[tuple[int, int]]:
    """(robot, trace step) of each robot's first step in its error state, of a trace's
    `arrays()`."""
    from choreo_runtime.robot import Mode

    from choreolang.sim.engine import MODE_CODE

    faulted = data["modes"] == MODE_CODE[Mode.ERROR]
    return [
        (i, int(np.argmax(faulted[:, i]))) for i in range(faulted.shape[1]) if faulted[:, i].any()
    ]


def show_times(sim: Simulation, t_true: NDArray[Any]) -> NDArray[Any]:
    """The show's clock at the trace's true times: the simulation clock counted from the
    agreed start (`Simulation.world_time`), which keeps running while the formation holds;
    −inf before any start is agreed."""
    t = np.asarray(t_true, dtype=float)
    if sim.formation_start_s is None:
        return np.full(len(t), -np.inf)
    out: NDArray[Any] = t - sim.formation_start_s
    return out


def _runs(column: NDArray[Any], times: NDArray[Any], end: float) -> list[tuple[int, float, float]]:
    """(first index, begin, end) in `times` of each run of True in `column` (a run still
    going at the end of the trace ends at `end`)."""
    from choreolang.sim.metrics import _intervals

    return [
        (int(b), float(times[b]), float(times[e]) if e < len(times) else end)
        for b, e in _intervals(column)
    ]


def hold_spans(sim: Simulation, data: dict[str, Any] | None = None) -> list[tuple[float, float]]:
    """(begin, end) in show time of every stretch while any robot's plan clock stood still
    in a formation hold (`data`: the trace's arrays, if at hand)."""
    if data is None:
        data = sim.trace.arrays()
    show_t = show_times(sim, data["t_s"])
    end = float(show_times(sim, np.array([sim.t_s]))[0])
    held = data["held"]
    if not held.size:
        return []
    return [(b, e) for _, b, e in _runs(held.any(axis=1), show_t, end)]


def _footprint(x: float, y: float, theta: float, length: float, width: float) -> NDArray[Any]:
    c, s = math.cos(theta), math.sin(theta)
    local = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1], [1, 1]]) * [length / 2, width / 2]
    return np.column_stack(
        [x + c * local[:, 0] - s * local[:, 1], y + s * local[:, 0] + c * local[:, 1]]
    )


def _draw_world(ax: Any, sim: Simulation, present: tuple[bool, ...] | None = None) -> None:
    """Room walls and obstacles (dashed: not there all the time, or absent at `present`)."""
    ws = sim.world_state
    if ws.room_polygon is not None:
        outline = np.vstack([ws.room_polygon, ws.room_polygon[:1]])
        ax.plot(outline[:, 0], outline[:, 1], color="black", lw=2.0)
    for k, obstacle in enumerate(ws.obstacles):
        pts = np.array(sim.world.obstacles[k].points)
        if obstacle.polygon is not None:
            pts = np.vstack([pts, pts[:1]])
        always = ws.world.presence_s(obstacle.name) == ((0.0, math.inf),)
        here = True if present is None else present[k]
        if not here:
            ax.plot(pts[:, 0], pts[:, 1], color="0.6", lw=1.0, ls=":")
            continue
        if obstacle.polygon is not None:
            ax.fill(pts[:, 0], pts[:, 1], color="0.35" if always else "0.6", alpha=0.8)
        ax.plot(pts[:, 0], pts[:, 1], color="black", lw=1.5, ls="-" if always else "--")
        if present is None:
            cx, cy = pts[:-1].mean(axis=0) if obstacle.polygon is not None else pts.mean(axis=0)
            ax.annotate(
                obstacle.name,
                (cx, cy),
                fontsize=7,
                ha="center",
                va="center",
                color="white" if obstacle.polygon is not None else "black",
            )


def _title(sim: Simulation) -> str:
    return f"{sim.world.name} · {sim.controller} controller · seed {sim.seed}"


def _spectator_walks(ax: Any, sim: Simulation) -> None:
    """Each spectator's scripted walk, with an arrow on every leg showing which way they go."""
    for spectator in sim.world.spectators:
        walk = np.array(spectator.path)
        if spectator.loop and len(walk) > 2:
            walk = np.vstack([walk, walk[:1]])
        ax.plot(walk[:, 0], walk[:, 1], color="tab:purple", lw=1.0, ls="-.", alpha=0.7)
        ax.plot(*walk[0], marker="o", color="tab:purple", ms=5)
        for a, b in itertools.pairwise(walk):
            mid, step = (a + b) / 2.0, (b - a) / max(float(np.hypot(*(b - a))), 1e-9) * 0.15
            ax.annotate(
                "",
                xy=mid + step,
                xytext=mid - step,
                arrowprops={
                    "arrowstyle": "-|>",
                    "color": "tab:purple",
                    "lw": 1.2,
                    "mutation_scale": 16,
                },
            )
        ax.annotate(
            spectator.name,
            walk[0],
            fontsize=7,
            color="tab:purple",
            xytext=(4, 4),
            textcoords="offset points",
        )


def paths_figure(sim: Simulation) -> Any:
    """The room from above: walls, obstacles, spectators' walks (with their direction), every
    robot's path (solid) over its slot's (dashed), its footprint at the start (light) and at
    the end (dark), its obstacle stops (a diamond in its colour), faults and contacts."""
    plt = _pyplot()
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    from choreolang.sim.metrics import plan_times_of, show_slots

    data = sim.trace.arrays()
    poses = data["poses"]
    plan_t = plan_times_of(sim, data["t_s"])
    slots = np.where((plan_t >= 0.0)[:, None, None], show_slots(sim, plan_t), np.nan)
    roles = sim.roles
    colours = _colours(len(roles))
    widths = [0.3 + 0.6 * style["lw"] for style in _line_styles(len(roles))]
    fig, ax = plt.subplots(figsize=(8, 8), dpi=110)
    _draw_world(ax, sim)
    _spectator_walks(ax, sim)
    legend = len(roles) <= 12
    for i, role in enumerate(roles):
        colour = colours[i]
        ok = np.isfinite(slots[:, i, 0])
        ax.plot(slots[ok, i, 0], slots[ok, i, 1], color=colour, lw=0.8, ls="--", alpha=0.6)
        ax.plot(
            poses[:, i, 0],
            poses[:, i, 1],
            color=colour,
            # Solid, the first robot widest: one that drives in another's tracks shows its own.
            lw=widths[i],
            label=role if legend else None,
        )
        spec = sim.plan.robots[role]
        for k, alpha in ((0, 0.35), (-1, 0.9)):
            x, y, th = poses[k, i]
            box = _footprint(x, y, th, spec.length_m, spec.width_m)
            ax.fill(box[:, 0], box[:, 1], color=colour, alpha=alpha * 0.5)
            ax.plot(box[:, 0], box[:, 1], color=colour, lw=0.8, alpha=alpha)
    t = data["t_s"]
    index = {role: i for i, role in enumerate(roles)}
    stopped = False
    for i in range(len(roles)):
        for k, _, _ in _runs(data["blocked"][:, i], t, sim.t_s):
            ax.plot(poses[k, i, 0], poses[k, i, 1], color=colours[i], zorder=5, **STOP_MARKER)
            stopped = True
    faults = first_faults(data)
    for i, k in faults:
        ax.plot(poses[k, i, 0], poses[k, i, 1], gid="fault", **FAULT_MARKER)
    for contact in sim.contact_list:
        k = int(np.clip(np.searchsorted(t, contact.t_s), 0, len(t) - 1))
        x, y = poses[k, index[contact.a], :2]
        ax.plot(x, y, marker="x", color="red", ms=10, mew=2.5)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True, lw=0.3, alpha=0.5)
    ax.set_title(f"Robot paths and their slots — {_title(sim)}", fontsize=9)
    handles = ax.get_legend_handles_labels()[0] if legend else []
    grey = "0.3"
    handles += [
        Line2D([], [], color=grey, lw=1.6, label="path driven"),
        Line2D([], [], color=grey, lw=0.8, ls="--", alpha=0.6, label="slot (planned)"),
        Patch(facecolor=grey, alpha=0.175, edgecolor=grey, label="footprint at start"),
        Patch(facecolor=grey, alpha=0.45, edgecolor=grey, label="footprint at end"),
    ]
    if sim.world.spectators:
        handles.append(
            Line2D([], [], color="tab:purple", ls="-.", marker=">", ms=5, label="spectator's walk")
        )
    always = [sim.world.presence_s(o.name) == ((0.0, math.inf),) for o in sim.world_state.obstacles]
    if any(always):
        handles.append(Patch(facecolor="0.35", alpha=0.8, edgecolor="black", label="obstacle"))
    if not all(always):  # as `_draw_world` draws them
        handles.append(
            Patch(
                facecolor="0.6",
                alpha=0.8,
                edgecolor="black",
                ls="--",
                label="obstacle there part of the show",
            )
        )
    if stopped:
        handles.append(Line2D([], [], color=grey, label="stop", **STOP_MARKER))
    if faults:
        handles.append(Line2D([], [], label="fault", **FAULT_MARKER))
    if sim.contact_list:
        handles.append(Line2D([], [], marker="x", color="red", mew=2, ls="", label="contact"))
    ax.legend(handles=handles, fontsize=7, loc="best")
    # Fixed margins: tight_layout would draw the whole figure once more only to measure it.
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.06, top=0.96)
    return fig


def plot_paths(sim: Simulation, path: Path) -> Path:
    """`paths_figure` written to `path`."""
    return _save(paths_figure(sim), path)


def _save(fig: Any, path: Path) -> Path:
    import matplotlib.pyplot as plt

    fig.savefig(path)
    plt.close(fig)
    return path


PAIR_LINES = 8
"""The most robot pairs whose distance `speeds_figure` draws (Dark2 has 8 colours)."""


def formation_pairs(
    leaders: NDArray[Any], slots: NDArray[Any], started: NDArray[Any], most: int = PAIR_LINES
) -> list[tuple[tuple[int, int], NDArray[Any]]]:
    """The robot pairs (i < j) whose distance the speeds plot draws, each with when the two
    share a formation — `leaders` (T, R) the leader each follows, `slots` (T, R, 3) where
    they should be, `started` (T,): every pair that ever shares one when there are at most
    `most`; else each robot's nearest neighbour (by planned distance) in each formation it
    is in, one pair of every formation before a second of any, at most `most`. (The first
    pairs by index would leave a formation of later robots out: the split columns of
    examples/six-split-merge.choreo but the first.)"""
    robots = leaders.shape[1]
    together: dict[tuple[int, int], NDArray[Any]] = {}
    for i in range(robots):
        for j in range(i + 1, robots):
            mask = started & (leaders[:, i] == leaders[:, j])
            if mask.any():
                together[(i, j)] = mask
    if len(together) <= most:
        return list(together.items())
    per_formation: list[list[tuple[int, int]]] = []
    for code in dict.fromkeys(leaders[started].ravel().tolist()):  # in order of appearance
        on = started[:, None] & (leaders == code)
        members = [i for i in range(robots) if on[:, i].any()]
        pairs: list[tuple[int, int]] = []
        for i in members:
            nearest = None
            for j in members:
                both = on[:, i] & on[:, j]
                if j == i or not both.any():
                    continue
                gap = float(np.median(np.hypot(*(slots[both, i, :2] - slots[both, j, :2]).T)))
                if nearest is None or gap < nearest[0]:
                    nearest = (gap, (min(i, j), max(i, j)))
            if nearest is not None and nearest[1] not in pairs:
                pairs.append(nearest[1])
        per_formation.append(pairs)
    chosen: list[tuple[int, int]] = []
    for pair in itertools.chain.from_iterable(itertools.zip_longest(*per_formation)):
        if pair is not None and pair not in chosen and len(chosen) < most:
            chosen.append(pair)
    return [(pair, together[pair]) for pair in chosen]


def speeds_figure(sim: Simulation) -> Any:
    """Over show time (the simulation clock from the agreed start, running on through formation
    holds, which are shaded): commanded v and ω per robot, with each robot's obstacle stops
    marked in its colour and its fault (error state), if any, in red; the distance of
    formation pairs (`formation_pairs`) against their planned distance (the thesis measure);
    each robot's distance from its slot."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    from choreolang.sim.metrics import leader_codes, plan_times_of, show_slots

    plt = _pyplot()
    data = sim.trace.arrays()
    t = show_times(sim, data["t_s"])
    plan_t = plan_times_of(sim, data["t_s"])
    poses, cmd = data["poses"], data["commands"]
    slots = show_slots(sim, plan_t)
    roles = sim.roles
    styles = _line_styles(len(roles))
    fig, axes = plt.subplots(4, 1, figsize=(10, 10), dpi=100, sharex=True)
    started = t >= 0.0
    legend = len(roles) <= 12
    ts = t[started]
    for i, role in enumerate(roles):
        style = styles[i]
        axes[0].plot(ts, cmd[started, i, 0], label=role if legend else None, **style)
        axes[1].plot(ts, cmd[started, i, 1], **style)
        err = np.hypot(poses[:, i, 0] - slots[:, i, 0], poses[:, i, 1] - slots[:, i, 1])
        axes[3].plot(ts, err[started], **style)
    holds = hold_spans(sim, data)
    for begin, end in holds:
        for ax in axes:
            ax.axvspan(begin, end, color=HOLD_COLOUR, alpha=HOLD_ALPHA, lw=0, gid="hold")
    stopped = False
    for i in range(len(roles)):
        for k, begin, end in _runs(data["blocked"][:, i], t, float(t[-1]) if len(t) else 0.0):
            colour = styles[i]["color"]
            axes[0].plot([begin, end], [0.0, 0.0], color=colour, lw=4, alpha=0.6, gid="stop")
            axes[0].plot(begin, cmd[k, i, 0], color=colour, gid="stop", **STOP_MARKER)
            stopped = True
    faults = first_faults(data)
    for i, k in faults:  # where its command drops to zero, as it faults
        axes[0].plot(t[k], cmd[k, i, 0], gid="fault", **FAULT_MARKER)
    axes[0].set_ylabel("commanded v (m/s)")
    axes[1].set_ylabel("commanded ω (rad/s)")
    axes[3].set_ylabel("distance from slot (m)")
    handles = axes[0].get_legend_handles_labels()[0] if legend else []
    if holds:
        handles.append(
            Patch(color=HOLD_COLOUR, alpha=HOLD_ALPHA, label="formation hold (plan clock stands)")
        )
    if stopped:
        handles.append(Line2D([], [], color="0.3", label="stop", **STOP_MARKER))
    if faults:
        handles.append(Line2D([], [], label="fault", **FAULT_MARKER))
    if handles:
        axes[0].legend(
            handles=handles,
            fontsize=7,
            ncol=min(len(handles), 7),
            loc="lower left",
            bbox_to_anchor=(0.0, 1.0),
            frameon=False,
        )
    # Formation pairs: a handful of lines however large the fleet (`formation_pairs`).
    leaders = leader_codes(sim, np.repeat(plan_t[:, None], len(roles), axis=1))
    import matplotlib

    pair_colours = matplotlib.colormaps["Dark2"]
    shown = 0
    for (i, j), together in formation_pairs(leaders, slots, started):
        actual = np.hypot(*(poses[:, i, :2] - poses[:, j, :2]).T)
        planned = np.hypot(*(slots[:, i, :2] - slots[:, j, :2]).T)
        actual = np.where(together, actual, np.nan)
        planned = np.where(together, planned, np.nan)
        colour = pair_colours(shown)
        axes[2].plot(t, actual, lw=1.2, color=colour, label=f"{roles[i]}–{roles[j]}")
        axes[2].plot(t, planned, lw=0.8, ls="--", color=colour)
        shown += 1
    axes[2].set_ylabel("distance between robots (m)")
    axes[2].ticklabel_format(axis="y", useOffset=False)
    if shown:
        pairs = axes[2].get_legend_handles_labels()[0]
        pairs += [
            Line2D([], [], color="0.3", lw=1.2, label="actual"),
            Line2D([], [], color="0.3", lw=0.8, ls="--", label="planned"),
        ]
        axes[2].legend(handles=pairs, fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    for ax in axes:
        ax.grid(True, lw=0.3, alpha=0.5)
    axes[-1].set_xlabel("show time (s) — the clock from the agreed start, running on in holds")
    fig.suptitle(f"Commanded speeds and distances — {_title(sim)}", fontsize=9, y=0.99)
    fig.subplots_adjust(left=0.08, right=0.88, bottom=0.06, top=0.93, hspace=0.12)
    return fig


def plot_speeds(sim: Simulation, path: Path) -> Path:
    """`speeds_figure` written to `path`."""
    return _save(speeds_figure(sim), path)


def write_plots(sim: Simulation, out_dir: Path) -> list[Path]:
    """The PNGs of a finished run, in `out_dir`."""
    return [plot_paths(sim, out_dir / PATHS_PNG), plot_speeds(sim, out_dir / SPEEDS_PNG)]


class _Scene:
    """The artists of one animated (or live) picture of the run."""

    def __init__(self, sim: Simulation, ax: Any) -> None:
        self.sim = sim
        self.ax = ax
        self.roles = sim.roles
        self.colours = _colours(len(self.roles))
        self.bodies = [ax.fill([], [], color=c, alpha=0.6, zorder=3)[0] for c in self.colours]
        self.trails = [ax.plot([], [], color=c, lw=1.0, zorder=2)[0] for c in self.colours]
        self.names = [
            ax.annotate(
                role,
                (0.0, 0.0),
                xytext=(6, 6),
                textcoords="offset points",
                fontsize=7,
                color=c,
                fontweight="bold",
                zorder=5,
            )
            for role, c in zip(self.roles, self.colours, strict=True)
        ]
        self.spectators: list[Any] = []
        import matplotlib.patches as patches

        for spectator in sim.world.spectators:
            circle = patches.Circle(
                (0, 0), spectator.radius_m, color="tab:purple", alpha=0.7, zorder=4
            )
            ax.add_patch(circle)
            self.spectators.append(circle)
        self.obstacles: list[Any] = []
        for obstacle in sim.world_state.obstacles:
            pts = np.array([*obstacle.start, obstacle.end[-1]])
            if obstacle.polygon is not None:
                artist = ax.fill(pts[:, 0], pts[:, 1], color="0.35", zorder=1)[0]
            else:
                artist = ax.plot(pts[:, 0], pts[:, 1], color="black", lw=2, zorder=1)[0]
            self.obstacles.append(artist)
        self.clock = ax.text(0.01, 0.99, "", transform=ax.transAxes, va="top", fontsize=8)

    def draw(
        self,
        poses: NDArray[Any],
        trail: NDArray[Any],
        t_show: float,
        present: Any,
        spectators: NDArray[Any],
        blocked: Any,
        held: bool = False,
    ) -> list[Any]:
        for i, role in enumerate(self.roles):
            spec = self.sim.plan.robots[role]
            x, y, theta = (float(v) for v in poses[i])
            box = _footprint(x, y, theta, spec.length_m, spec.width_m)
            self.bodies[i].set_xy(box)
            self.bodies[i].set_edgecolor("black" if blocked[i] else "none")
            self.bodies[i].set_linewidth(2.0 if blocked[i] else 0.0)
            self.trails[i].set_data(trail[:, i, 0], trail[:, i, 1])
            self.names[i].xy = (x, y)
            self.names[i].set_text(f"{role} · stop" if blocked[i] else role)
        for circle, p in zip(self.spectators, spectators, strict=True):
            circle.center = (float(p[0]), float(p[1]))
        for artist, here in zip(self.obstacles, present, strict=True):
            artist.set_visible(bool(here))
        hold = " · formation hold" if held else ""
        self.clock.set_text(f"show time {t_show:6.1f} s{hold}")
        return self.artists

    @property
    def artists(self) -> list[Any]:
        """Everything that changes from frame to frame."""
        return [
            *self.obstacles,
            *self.trails,
            *self.bodies,
            *self.spectators,
            *self.names,
            self.clock,
        ]


def _frame_limits(sim: Simulation, poses: NDArray[Any]) -> tuple[float, float, float, float]:
    ws = sim.world_state
    pts: list[NDArray[Any]] = [poses[..., :2].reshape(-1, 2)]
    if ws.room_polygon is not None:
        pts.append(ws.room_polygon)
    for o in ws.obstacles:
        pts.append(o.start)
    for s in sim.world.spectators:
        pts.append(np.array(s.path))
    allp = np.concatenate(pts)
    lo, hi = allp.min(axis=0) - 1.0, allp.max(axis=0) + 1.0
    return float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])


def write_animation(
    sim: Simulation,
    out_dir: Path,
    *,
    fps: int = 10,
    seconds_per_frame: float = 0.5,
    max_frames: int = 240,
    mp4: bool = False,
) -> Path:
    """An animation of the run from above: GIF (Pillow), or MP4 when `mp4` and ffmpeg exist
    (`has_ffmpeg`); the file written.

    One frame per `seconds_per_frame` of simulated time (fewer for long runs: at most
    `max_frames`), played at `fps`.
    """
    plt = _pyplot()
    from matplotlib import animation

    data = sim.trace.arrays()
    poses = data["poses"]
    t = show_times(sim, data["t_s"])
    begin = int(np.searchsorted(t, -0.5))  # from just before the start
    steps = np.arange(begin, len(t))
    stride = max(1, round(seconds_per_frame / sim.config.control_period_s))
    if len(steps) / stride > max_frames:
        stride = math.ceil(len(steps) / max_frames)
    frames = steps[::stride]
    fig, ax = plt.subplots(figsize=(6, 6), dpi=80)
    x0, x1, y0, y1 = _frame_limits(sim, poses[begin:])
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.grid(True, lw=0.3, alpha=0.4)
    _draw_world(ax, sim, present=tuple(False for _ in sim.world_state.obstacles))
    scene = _Scene(sim, ax)
    ax.set_title(_title(sim), fontsize=8)
    spectators = sim.trace.spectators
    present = sim.trace.present
    blocked = data["blocked"]
    held = data["held"].any(axis=1)

    def update(k: int) -> list[Any]:
        return scene.draw(
            poses[k],
            poses[begin : k + 1],
            float(t[k]),
            present[k],
            spectators[k],
            blocked[k],
            bool(held[k]),
        )

    if mp4 and has_ffmpeg():
        anim = animation.FuncAnimation(fig, update, frames=frames, blit=False)
        out = out_dir / ANIMATION_MP4
        anim.save(str(out), writer=animation.FFMpegWriter(fps=fps))
        plt.close(fig)
        return out
    # GIF: the static picture (axes, walls, grid) is drawn once and only the moving artists
    # are drawn over it for each frame — ten times faster than redrawing every frame.
    from PIL import Image

    for artist in scene.artists:
        artist.set_animated(True)
    fig.canvas.draw()
    background = fig.canvas.copy_from_bbox(fig.bbox)
    images = []
    for k in frames:
        fig.canvas.restore_region(background)
        for artist in update(int(k)):
            if artist.get_visible():
                ax.draw_artist(artist)
        rgba = np.asarray(fig.canvas.buffer_rgba())
        images.append(Image.fromarray(rgba[..., :3].copy()).quantize(64, Image.Quantize.FASTOCTREE))
    plt.close(fig)
    out = out_dir / ANIMATION_GIF
    images[0].save(out, save_all=True, append_images=images[1:], duration=round(1000 / fps), loop=0)
    return out


NON_INTERACTIVE = frozenset({"agg", "cairo", "pdf", "pgf", "ps", "svg", "template"})
"""matplotlib's backends that draw into files only: no window."""


class NoWindow(RuntimeError):
    """A live view cannot open a window here."""


class LiveView:
    """A window that shows the run as it happens (`choreo simulate --realtime`); NoWindow
    where matplotlib has only a non-interactive backend."""

    def __init__(self, sim: Simulation) -> None:
        plt = _pyplot(backend="")
        backend = str(plt.get_backend())
        if backend.lower() in NON_INTERACTIVE:
            raise NoWindow(
                f"matplotlib can open no window here (its backend is {backend}): no display "
                "server answered, or no GUI toolkit such as Tk (python3-tk) is installed"
            )
        self.plt = plt
        self.sim = sim
        self.fig, self.ax = plt.subplots(figsize=(7, 7))
        x0, x1, y0, y1 = _frame_limits(sim, sim.body.poses[None])
        pad = 6.0 if sim.world_state.room_polygon is None else 0.0
        self.ax.set_xlim(x0 - pad, x1 + pad)
        self.ax.set_ylim(y0 - pad, y1 + pad)
        self.ax.set_aspect("equal")
        _draw_world(self.ax, sim, present=tuple(False for _ in sim.world_state.obstacles))
        self.scene = _Scene(sim, self.ax)
        self.trail: list[NDArray[Any]] = []
        plt.ion()
        plt.show(block=False)

    def update(self, sim: Simulation) -> None:
        """Draw the newest step."""
        tr = sim.trace
        self.trail.append(tr.poses[-1])
        if len(self.trail) % 2:
            return  # 5 frames per second are plenty
        t_show = sim.world_time(tr.t_s[-1])
        self.scene.draw(
            tr.poses[-1],
            np.array(self.trail),
            t_show if math.isfinite(t_show) else -1.0,
            tr.present[-1],
            tr.spectators[-1],
            tr.blocked[-1],
            bool(tr.held and any(tr.held[-1])),
        )
        self.fig.canvas.draw_idle()
        self.plt.pause(0.001)

    @property
    def open(self) -> bool:
        """Whether the window is still open."""
        return bool(self.plt.fignum_exists(self.fig.number))
