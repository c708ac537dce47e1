"""V203: the verifier predicts the stops the robots' own safety makes for walls and obstacles
(choreolang/verify/lanes.py). The simulator — the robots' runtime among LIDAR points — is the
judge: wherever it freezes the show, V203 must have said so, and far from the line neither
does anything."""

from __future__ import annotations

import numpy as np
import pytest

from choreolang.pipeline import check_bytes
from choreolang.sim import simulate
from choreolang.verify import verify_plan
from choreolang.verify.lanes import POSITION_SLACK_M, SPEED_SLACK_M_S
from choreolang.verify.report import report_data
from choreolang.world import World, load_world, parse_world
from tests.compiler_support import plan_of
from tests.conftest import BOX_AHEAD, EXAMPLES


def _towards_box(length_m: float, speed: str = "", robots: str = "R1") -> str:
    formation = "row R1 0 0" if robots == "R1" else "row R1,R2 0 1.2"
    return f"robots {robots}\n{formation}\n{speed}\nmove {length_m} 0\n"


def _codes(text: str, world: World) -> list[str]:
    """The verifier's codes for `text` in `world`."""
    diagnostics = check_bytes("t.choreo", text.encode(), world=world).diagnostics
    return [d.code for d in diagnostics if d.code.startswith("V")]


def _frozen(text: str, world: World) -> bool:
    """Whether the simulated show freezes: a stop that never ends."""
    stops = simulate(plan_of(text), world, seed=1).metrics["stops"]
    return any(not s["ended"] for s in stops)


@pytest.mark.parametrize(
    "speed, length_m",
    [
        # just inside the line the simulator draws (benchmarks/bench_lane_stops.py: the robot
        # froze from about 3.12 m at the cruise speed 0.7 m/s, 3.23 m at 0.4, 3.04 m at 1.0)
        ("", 3.12),
        ("", 3.3),
        ("speed 0.4", 3.235),
        ("speed 1.0", 3.04),
    ],
)
def test_wherever_the_simulator_freezes_v203_said_so(speed: str, length_m: float) -> None:
    # A robot drives straight at a box 4.0 m ahead; its footprint keeps the margin (no V202),
    # but its stop lane reaches the box while it still moves.
    box = parse_world(BOX_AHEAD)
    text = _towards_box(length_m, speed)
    assert _frozen(text, box)
    assert _codes(text, box) == ["V203"]


def test_far_from_the_line_neither_stops() -> None:
    box = parse_world(BOX_AHEAD)
    text = _towards_box(2.9)  # the slot keeps 0.32 m more than the stop distance
    assert not _frozen(text, box)
    assert _codes(text, box) == []


def test_a_row_freezes_together_and_both_are_reported_at_the_moment_they_stop() -> None:
    box = parse_world(BOX_AHEAD)
    text = _towards_box(3.3, robots="R1 R2")
    stops = simulate(plan_of(text), box, seed=1).metrics["stops"]
    assert {s["robot"] for s in stops} == {"R1", "R2"} and not any(s["ended"] for s in stops)
    predicted = verify_plan(plan_of(text), world=box).lane_stops
    assert {p.robot for p in predicted} == {"R1", "R2"}
    # predicted no later than the robots stop, and not long before
    assert all(-0.6 <= p.t_start_s - stops[0]["t"] <= 0.05 for p in predicted)


def test_a_curve_that_ends_in_front_of_a_wall() -> None:
    plan = plan_of("robots R1\nrow R1 0 0\nmove 2 90\n")
    end = plan.slot_states("R1", np.array([plan.duration]))[0]
    front = end[1] + 0.5 * plan.robots["R1"].length_m

    def room(gap_m: float) -> World:
        wall = front + gap_m
        return parse_world(
            f"version = 1\n[room]\noutline = [[-3, -3], [6, -3], [6, {wall}], [-3, {wall}]]\n"
        )

    text = "robots R1\nrow R1 0 0\nmove 2 90\n"
    assert _codes(text, room(0.7)) == ["V203"] and _frozen(text, room(0.7))
    assert _codes(text, room(1.5)) == [] and not _frozen(text, room(1.5))


def _corridor(width_m: float, gap_m: float) -> World:
    wall = 0.5 * width_m + gap_m
    return parse_world(
        f"version = 1\n[room]\noutline = [[-2, {-wall}], [8, {-wall}], [8, 3], [-2, 3]]\n"
    )


def test_a_wall_beside_the_path_within_the_lane_but_beyond_the_margin() -> None:
    # The gap of the footprint margin alone: a footprint 0.12 m from a wall keeps the 0.10 m
    # margin, but the wall is inside the lane's 0.15 m side margin — and the robot freezes.
    text = "robots R1\nrow R1 0 0\nmove 4 0\n"
    plan = plan_of(text)
    width = plan.robots["R1"].width_m
    near = verify_plan(plan, world=_corridor(width, 0.12))
    [d] = near.diagnostics
    assert d.code == "V203" and near.lane_stops[0].shape is None
    assert near.lane_stops[0].beside_m == pytest.approx(0.12, abs=1e-6)
    assert "the wall is 0.12 m beside R1, inside its stop lane (0.15 m beyond each side)" in (
        d.message
    )
    assert d.hint is not None and "keep at least 0.17 m between R1's sides and the wall" in d.hint
    assert _frozen(text, _corridor(width, 0.12))
    assert verify_plan(plan, world=_corridor(width, 0.25)).diagnostics == ()
    assert not _frozen(text, _corridor(width, 0.25))
    # nearer than the margin: V201 says it, V203 not again
    assert [d.code for d in verify_plan(plan, world=_corridor(width, 0.08)).diagnostics] == ["V201"]


def test_an_obstacle_removed_later_delays_the_show_and_is_not_reported() -> None:
    removed = parse_world(
        BOX_AHEAD + '\n[[events]]\nt_s = 8.0\nkind = "obstacle_removed"\nobstacle = "box"\n'
    )
    text = "robots R1\nrow R1 0 0\nmove 3.3 0\nwait 6\nmove 3 0\n"
    assert "V203" not in _codes(text, removed)
    stops = simulate(plan_of(text), removed, seed=1).metrics["stops"]
    assert stops and all(s["ended"] for s in stops)  # the formation waited, then went on


def test_an_obstacle_below_the_lidars_height_band_is_no_stop() -> None:
    cable = parse_world(BOX_AHEAD.replace('name = "box"', 'name = "cable"\nheight_m = 0.05'))
    text = _towards_box(3.3)
    assert "V203" not in _codes(text, cable)
    assert not _frozen(text, cable)


def test_a_formation_that_only_waits_and_spins_in_front_of_a_box_is_no_stop() -> None:
    # 0.3 m between the bumpers and the box: in the lane, but nothing drives.
    near = parse_world(BOX_AHEAD.replace("4.0,", "0.9,").replace("4.4,", "1.3,"))
    assert _codes("robots R1\nrow R1 0 0\nwait 3\nspin 90\n", near) == []


def test_a_stop_before_a_collision_is_a_note_on_it() -> None:
    # The robot would freeze at 4.6 s and never reach the box its path hits from 5.8 s: one
    # problem, reported once, as V202 with a note of when the robot would already stop.
    result = check_bytes("t.choreo", _towards_box(3.9).encode(), world=parse_world(BOX_AHEAD))
    [d] = [d for d in result.diagnostics if d.code.startswith("V")]
    assert d.code == "V202"
    assert any(n.startswith("R1's stop lane already reaches 'box' at t = 4.") for n in d.notes)


def test_listing_7_1_in_the_box_world_is_v202_alone() -> None:
    # The box of the box-on-path world is removed by a world event: no V203 at all.
    world = load_world(EXAMPLES / "worlds" / "sim-box-on-path.toml")
    text = (EXAMPLES / "thesis-7.1.choreo").read_text(encoding="utf-8")
    assert _codes(text, world) == ["V202"]


def test_the_message_names_the_robot_the_obstacle_and_what_to_change() -> None:
    text = _towards_box(3.3, robots="R1 R2")
    result = check_bytes("t.choreo", text.encode(), world=parse_world(BOX_AHEAD))
    first, second = [d for d in result.diagnostics if d.code == "V203"]
    assert first.message.startswith("R1 would stop for obstacle 'box' at t = ")
    assert "m ahead of R1's front bumper, within the " in first.message
    assert first.hint is not None and first.hint.startswith("keep R1's path at least ")
    assert any(f"{SPEED_SLACK_M_S:.2f} m/s faster" in n for n in first.notes)
    assert any(f"{POSITION_SLACK_M:.2f} m ahead of it" in n for n in first.notes)
    assert any("holds the whole formation" in note for note in first.notes)
    assert text[first.span.start : first.span.end] == "move 3.3 0"
    assert second.message.startswith("R2 would stop")


def test_the_report_lists_the_predicted_stops() -> None:
    plan = plan_of(_towards_box(3.3, robots="R1 R2"))
    result = verify_plan(plan, world=parse_world(BOX_AHEAD))
    stops = report_data(result, plan)["lane_stops"]
    assert [(s["robot"], s["obstacle"], s["forward"]) for s in stops] == [
        ("R1", "box", True),
        ("R2", "box", True),
    ]
    assert all(s["ahead_m"] < s["threshold_m"] and s["limit_m"] < s["threshold_m"] for s in stops)


def test_following_the_hint_removes_the_stop() -> None:
    box = parse_world(BOX_AHEAD)
    (stop,) = verify_plan(plan_of(_towards_box(3.3)), world=box).lane_stops
    assert 0.1 < stop.short_m < 0.4
    assert _codes(_towards_box(round(3.3 - stop.short_m - 0.01, 3)), box) == []
    assert _codes(_towards_box(round(3.3 - stop.short_m + 0.02, 3)), box) == ["V203"]
