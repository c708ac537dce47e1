"""V203: the verifier predicts the stops the robots' own safety makes for walls and obstacles
(choreolang/verify/lanes.py), and the simulator — the robots' runtime among LIDAR points —
agrees with it on both sides of the line."""

from __future__ import annotations

import pytest

from choreolang.pipeline import check_bytes
from choreolang.sim import simulate
from choreolang.verify import verify_plan
from choreolang.verify.lanes import SLACK_M
from choreolang.world import World, load_world, parse_world
from tests.compiler_support import plan_of
from tests.conftest import BOX_AHEAD, EXAMPLES


def _towards_box(length_m: float) -> str:
    return f"robots R1 R2\nrow R1,R2 0 1.2\nmove {length_m} 0\n"


def _codes(text: str, world: World) -> list[str]:
    return [d.code for d in check_bytes("t.choreo", text.encode(), world=world).diagnostics]


def _stops_in_sim(text: str, world: World) -> list[dict]:
    stops: list[dict] = simulate(plan_of(text), world, seed=1).metrics["stops"]
    return stops


@pytest.mark.parametrize("length_m, stops", [(3.0, False), (3.3, True)])
def test_the_prediction_agrees_with_the_simulator(length_m: float, stops: bool) -> None:
    # A row drives straight at a box 4.0 m ahead: with 3.0 m the slots keep 0.22 m more than
    # the stop distance, with 3.3 m 0.08 m less; the footprints keep the margin either way.
    box = parse_world(BOX_AHEAD)
    text = _towards_box(length_m)
    found = _codes(text, box)
    assert "V202" not in found
    assert ("V203" in found) is stops
    in_sim = _stops_in_sim(text, box)
    assert bool(in_sim) is stops
    if stops:
        # ... and it is the deadlock the diagnostic warns of: the stops never end.
        assert {s["robot"] for s in in_sim} == {"R1", "R2"}
        assert not any(s["ended"] for s in in_sim)
        predicted = verify_plan(plan_of(text), world=box).lane_stops
        assert {p.robot for p in predicted} == {"R1", "R2"}
        # the simulated robots stop within a control period or two of the prediction
        assert all(abs(p.t_start_s - in_sim[0]["t"]) <= 0.25 for p in predicted)


def test_a_wall_beside_the_path_within_the_lane_but_beyond_the_margin() -> None:
    # The gap of the earlier verifier: a footprint 0.12 m from a wall keeps the 0.10 m margin,
    # but the wall is in the 0.15 m side margin of the stop lane.
    text = "robots R1\nrow R1 0 0\nmove 4 0\n"
    plan = plan_of(text)
    width = plan.robots["R1"].width_m

    def room(gap_m: float) -> World:
        wall = 0.5 * width + gap_m
        return parse_world(
            "version = 1\nname = 'corridor'\n[room]\n"
            f"outline = [[-2, {-wall}], [8, {-wall}], [8, 3], [-2, 3]]\n"
        )

    near = verify_plan(plan, world=room(0.12))
    assert [d.code for d in near.diagnostics] == ["V203"]
    assert near.lane_stops[0].shape is None and near.lane_stops[0].t_start_s < 0.5
    assert verify_plan(plan, world=room(0.20)).diagnostics == ()
    assert verify_plan(plan, world=room(0.08)).diagnostics[0].code == "V201"  # not V203 too
    assert [d.code for d in verify_plan(plan, world=room(0.08)).diagnostics] == ["V201"]


def test_no_stop_while_the_slot_stands_or_the_obstacle_is_gone() -> None:
    # The box of the box-on-path world is in R1's lane for good only while it is there:
    # Listing 7.1 meets it (V202) — and the predicted stop is not reported a second time.
    world = load_world(EXAMPLES / "worlds" / "sim-box-on-path.toml")
    text = (EXAMPLES / "thesis-7.1.choreo").read_text(encoding="utf-8")
    assert _codes(text, world) == ["V202"]
    # a formation standing 0.3 m in front of a wall is no stop: nothing moves
    standing = _towards_box(0.0001)
    assert "V203" not in _codes(standing, parse_world(BOX_AHEAD))


def test_the_message_names_the_robot_the_obstacle_and_the_distances() -> None:
    text = _towards_box(3.3)
    result = check_bytes("t.choreo", text.encode(), world=parse_world(BOX_AHEAD))
    (first, second) = [d for d in result.diagnostics if d.code == "V203"]
    assert first.message.startswith("R1 would stop for obstacle 'box' at t = ")
    assert f"allowing {SLACK_M:.2f} m of tracking error" in first.message
    assert any("holds the whole formation" in note for note in first.notes)
    assert text[first.span.start : first.span.end] == "move 3.3 0"
    assert second.message.startswith("R2 would stop")


def test_the_report_lists_the_predicted_stops() -> None:
    from choreolang.verify.report import report_data

    plan = plan_of(_towards_box(3.3))
    result = verify_plan(plan, world=parse_world(BOX_AHEAD))
    stops = report_data(result, plan)["lane_stops"]
    assert [(s["robot"], s["obstacle"], s["forward"]) for s in stops] == [
        ("R1", "box", True),
        ("R2", "box", True),
    ]
    assert all(s["ahead_m"] < s["limit_m"] + SLACK_M for s in stops)
