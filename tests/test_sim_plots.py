"""The pictures of a run (choreolang/sim/plots.py): what they show, checked on the figures'
artists — not pixels."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.colors import to_rgba

from choreolang.sim import plots, simulate
from choreolang.world import load_world
from tests.sim_plans import compiled

WORLDS = Path(__file__).resolve().parent.parent / "examples" / "worlds"


@pytest.fixture(scope="module")
def plan_7_1():
    return compiled("thesis-7.1")


@pytest.fixture(scope="module")
def box_run(plan_7_1):
    """R1 stops 12.3 s for a box; the whole formation holds meanwhile."""
    return simulate(plan_7_1, load_world(WORLDS / "sim-box-on-path.toml"), seed=1)


@pytest.fixture(scope="module")
def plain_run(plan_7_1):
    return simulate(plan_7_1, load_world("thesis-room"))


@pytest.fixture
def figure():
    """Close what a test drew."""
    made: list = []
    yield made.append
    for fig in made:
        plt.close(fig)


def _legend_texts(ax) -> list[str]:
    legend = ax.get_legend()
    return [] if legend is None else [t.get_text() for t in legend.get_texts()]


def _robot_lines(ax, n: int):
    return [line for line in ax.get_lines() if line.get_gid() is None][:n]


def test_speeds_run_on_show_time_with_the_hold_shaded(box_run, figure):
    sim, metrics = box_run.simulation, box_run.metrics
    fig = plots.speeds_figure(sim)
    figure(fig)
    axes = fig.axes
    assert axes[-1].get_xlabel().startswith("show time")
    # Show time runs on through the 12.3 s hold: the lines reach past the plan's end by it.
    end = max(float(np.nanmax(line.get_xdata())) for line in _robot_lines(axes[0], 2))
    assert end > sim.plan.duration + 12.0
    (hold,) = {(h["t"], h["duration_s"]) for h in metrics["holds"]}
    for ax in axes:
        spans = [p for p in ax.patches if p.get_gid() == "hold"]
        assert len(spans) == 1
        x0, x1 = spans[0].get_extents().x0, spans[0].get_extents().x1
        lo, hi = ax.transData.transform([(hold[0], 0), (hold[0] + hold[1], 0)])[:, 0]
        assert (x0, x1) == pytest.approx((lo, hi), abs=1.5)
    labels = _legend_texts(axes[0])
    assert labels[:2] == ["R1", "R2"]
    assert "formation hold (plan clock stands)" in labels and "stop" in labels
    # R1's stop is marked in R1's colour, where its stop began.
    (stop,) = metrics["stops"]
    marks = [line for line in axes[0].get_lines() if line.get_gid() == "stop"]
    r1 = to_rgba(_robot_lines(axes[0], 2)[0].get_color())
    assert marks and all(to_rgba(m.get_color()) == r1 for m in marks)
    starts = [float(np.atleast_1d(m.get_xdata())[0]) for m in marks]
    assert min(starts) == pytest.approx(stop["t"], abs=0.01)


def test_speeds_without_holds_shade_nothing(plain_run, figure):
    assert plain_run.metrics["holds"] == []
    fig = plots.speeds_figure(plain_run.simulation)
    figure(fig)
    assert not [p for ax in fig.axes for p in ax.patches if p.get_gid() == "hold"]
    assert _legend_texts(fig.axes[0]) == ["R1", "R2"]


def test_every_robot_has_its_own_line_style_and_the_pairs_a_real_legend(plain_run, figure):
    fig = plots.speeds_figure(plain_run.simulation)
    figure(fig)
    v, omega, pairs, _ = fig.axes
    for ax in (v, omega):
        r1, r2 = _robot_lines(ax, 2)
        # The first robot's line is wider than the one drawn over it, and dashed differently.
        assert r1.get_linewidth() > r2.get_linewidth() + 0.5
        assert r1.get_linestyle() != r2.get_linestyle()
    assert pairs.get_ylabel() == "distance between robots (m)"
    assert _legend_texts(pairs) == ["R1–R2", "actual", "planned"]


def test_each_formation_of_a_split_has_its_pair_drawn(figure):
    # six robots, 15 pairs: the first pairs by index (R1–R2 … R2–R3) left the centre and right
    # columns of the split out; now every formation has its nearest neighbours
    run = simulate(compiled("six-split-merge"), seed=0)
    fig = plots.speeds_figure(run.simulation)
    figure(fig)
    shown = _legend_texts(fig.axes[2])
    assert {"R1–R4", "R2–R5", "R3–R6"} <= set(shown)  # the three columns
    assert {"R1–R2", "R2–R3", "R4–R5", "R5–R6"} <= set(shown)  # the grid's rows
    assert len(shown) <= plots.PAIR_LINES + 2  # and "actual", "planned"


def test_formation_pairs_take_every_pair_of_a_small_fleet_and_one_of_each_formation_first():
    started = np.array([False, True, True, True])
    slots = np.zeros((4, 3, 3))
    slots[:, 1, 0], slots[:, 2, 0] = 1.0, 3.0  # R1 - R2 - - R3 in a row
    alone = np.array([[0, 0, 0], [0, 0, 0], [0, 0, 1], [0, 0, 1]])  # R3 leaves at step 2
    pairs = plots.formation_pairs(alone, slots, started)
    assert [p for p, _ in pairs] == [(0, 1), (0, 2), (1, 2)]
    assert pairs[1][1].tolist() == [False, True, False, False]  # together only at step 1
    one = plots.formation_pairs(alone, slots, started, most=2)
    # formation 0: R1's and R2's nearest is each other, R3's is R2; formation 1: none
    assert [p for p, _ in one] == [(0, 1), (1, 2)]


def test_line_styles_stay_distinct_for_small_fleets_and_plain_for_large_ones():
    small = plots._line_styles(4)
    assert len({(s["ls"], round(s["lw"], 3)) for s in small}) == 4
    assert all(s["lw"] >= 1.0 for s in small)
    assert {s["ls"] for s in plots._line_styles(30)} == {"-"}


def test_paths_legend_explains_slots_footprints_and_the_stop(box_run, plain_run, figure):
    fig = plots.paths_figure(box_run.simulation)
    figure(fig)
    (ax,) = fig.axes
    labels = _legend_texts(ax)
    for label in ("R1", "R2", "slot (planned)", "footprint at start", "footprint at end", "stop"):
        assert label in labels
    assert "fault" not in labels and "contact" not in labels  # neither happened
    # the box is taken away at 22 s: dashed, and the legend says what dashed means
    assert "obstacle there part of the show" in labels and "obstacle" not in labels
    paths = {line.get_label(): line for line in ax.get_lines() if line.get_label() in ("R1", "R2")}
    assert paths["R1"].get_linewidth() > paths["R2"].get_linewidth()  # R1 shows under R2
    r1 = to_rgba(plots._colours(2)[0])
    stops = [line for line in ax.get_lines() if line.get_marker() == plots.STOP_MARKER["marker"]]
    assert stops and all(to_rgba(line.get_color()) == r1 for line in stops)
    plain = plots.paths_figure(plain_run.simulation)
    figure(plain)
    assert not [t for t in _legend_texts(plain.axes[0]) if t.startswith("obstacle")]  # none


def test_the_spectators_walk_has_direction_arrows(plan_7_1, figure):
    world = load_world(WORLDS / "sim-spectator-crossing.toml")
    result = simulate(plan_7_1, world)
    fig = plots.paths_figure(result.simulation)
    figure(fig)
    (ax,) = fig.axes
    legs = sum(len(s.path) - 1 for s in world.spectators)
    arrows = [t for t in ax.texts if getattr(t, "arrow_patch", None) is not None]
    assert legs >= 1 and len(arrows) == legs
    assert "spectator's walk" in _legend_texts(ax)


def test_the_animation_names_each_robot_beside_it_and_tells_a_hold(box_run, figure):
    sim = box_run.simulation
    fig, ax = plt.subplots()
    figure(fig)
    scene = plots._Scene(sim, ax)
    data = sim.trace.arrays()
    k = int(np.argmax(data["held"].any(axis=1)))
    blocked = data["blocked"][k]
    scene.draw(
        data["poses"][k],
        data["poses"][: k + 1],
        10.4,
        sim.trace.present[k],
        sim.trace.spectators[k],
        blocked,
        True,
    )
    for i, name in enumerate(scene.names):
        assert name.get_text().startswith(sim.roles[i])
        assert name.xy == pytest.approx(tuple(data["poses"][k, i, :2]))
        assert name in scene.artists
    assert "formation hold" in scene.clock.get_text()
    assert scene.clock.get_text().startswith("show time")


def test_a_fault_is_marked_on_both_pictures_where_the_robot_entered_its_error_state(
    plan_7_1, figure
):
    run = simulate(plan_7_1, load_world(WORLDS / "sim-lidar-dropout.toml"), seed=1)
    (error,) = run.metrics["errors"]  # R2's LIDAR goes silent at 6 s
    speeds = plots.speeds_figure(run.simulation)
    paths = plots.paths_figure(run.simulation)
    figure(speeds)
    figure(paths)
    for ax in (speeds.axes[0], paths.axes[0]):
        (mark,) = [line for line in ax.get_lines() if line.get_gid() == "fault"]
        assert "fault" in _legend_texts(ax)
    (mark,) = [line for line in speeds.axes[0].get_lines() if line.get_gid() == "fault"]
    assert float(np.atleast_1d(mark.get_xdata())[0]) == pytest.approx(error["t"], abs=0.11)
    assert float(np.atleast_1d(mark.get_ydata())[0]) == 0.0  # its command: it stands
