"""The verifier on whole shows: what it reports, where, and what it leaves alone.

Listings 7.1 and 7.2 are the compiled examples; the other plans are hand-built stand-ins for
compiled scenarios (tests/verify_plans.py), with events carrying the scenario's line numbers so
that every diagnostic can be checked for the line it points at.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from choreo_runtime import load_plan, seal_plan

from choreolang import codes
from choreolang.diagnostics import Severity
from choreolang.pipeline import check_bytes
from choreolang.verify import DEFAULT_MARGIN_M, VerifyError, VerifyResult, verify_plan
from choreolang.verify.report import write_report
from choreolang.world import load_world, parse_world
from tests.compiler_support import EXAMPLES
from tests.runtime.plan_fixtures import (
    SIM2D,
    constant_speed,
    plan_content,
    sample_leader,
    segment,
    single_leader_content,
    straight,
    trapezoid_speed,
)
from tests.sim_plans import compiled
from tests.verify_plans import (
    Show,
    formation_change,
    listing_6_3,
    spin_pair,
    split_crossing,
    straight_row,
)


def _verify(show: Show, **options: object) -> VerifyResult:
    return verify_plan(show.plan, source=show.source, program=show.program, **options)  # type: ignore[arg-type]


def _lines(show: Show, result: VerifyResult, code: str) -> list[int]:
    return [show.source.position(d.span.start).line for d in result.diagnostics if d.code == code]


def _errors(result: VerifyResult) -> list[str]:
    return [d.message for d in result.diagnostics if d.severity is Severity.ERROR]


# ---------------------------------------------------------------------------- thesis listings


@pytest.mark.parametrize("example", ["thesis-7.1", "thesis-7.2"])
def test_thesis_listings_7_1_and_7_2_are_clean_in_the_thesis_room(example: str) -> None:
    plan = compiled(example)
    result = verify_plan(plan, world=load_world("thesis-room"))
    assert result.diagnostics == ()
    assert result.conflicts == () and result.arena == ()
    # The two robots are 1.2 m apart with 0.6 m wide footprints: 0.6 m of floor between them
    # on the straights, and never less than the margin anywhere.
    series = result.clearance_series
    assert np.allclose(series.closest_m[series.t_s < 2.0], 0.6, atol=1e-6)
    assert series.closest_m.min() > DEFAULT_MARGIN_M


def test_listing_6_3_with_sim2d_is_reported_on_its_formation_line() -> None:
    show = listing_6_3()
    result = _verify(show)
    assert {(c.robot_a, c.robot_b) for c in result.conflicts} == {("R1", "R3"), ("R2", "R4")}
    # sim2d robots 1.2 m long in rows 1.2 m apart stand bumper to bumper from the start.
    first = [c for c in result.conflicts if c.t_start_s == 0.0]
    assert len(first) == 2 and all(abs(c.closest_m) < 0.6 for c in first)
    assert set(_lines(show, result, "V101")) == {8}
    d = next(d for d in result.diagnostics if d.code == "V101")
    assert d.label == "this formation places R1 and R3 too close" or "R2 and R4" in d.label
    assert "row gap" in (d.hint or "")
    # Its other formation lines with the same 1.2 m gap are pointed at as well.
    secondary = {show.source.position(label.span.start).line for label in d.labels}
    assert {9}.issubset(secondary) or {10}.issubset(secondary)


def test_listing_6_3_with_real_models_is_clean_of_collisions() -> None:
    """Must-show (issue #5): Listing 6.3 with `robots R1:husky R2:husky R3:tradr R4:tradr`,
    compiled and checked as `choreo check` does. The rows have 1.2 − 0.495 − 0.365 = 0.34 m of
    floor between them, the columns 1.0 − 0.67 = 0.33 m; still every footprint keeps the 0.1 m
    margin all through the show: slots keep their gap along their own track (plan version 2),
    corners are rounded on the radius that keeps the rotated rectangles of robots one behind
    the other apart, and the split's turns from standstill on the one that keeps each robot's
    swinging rear in its half of the space between the columns. What it costs is said: the
    rounded turns leave the written path (C401 warnings)."""
    text = (EXAMPLES / "thesis-6.3.choreo").read_text()
    text = text.replace("robots R1 R2 R3 R4", "robots R1:husky R2:husky R3:tradr R4:tradr")
    result = check_bytes("thesis-6.3.choreo", text.encode())
    assert [d.message for d in result.diagnostics if d.severity is Severity.ERROR] == []
    assert {d.code for d in result.diagnostics} == {"C235", "C401"}  # stop distance, deviation
    assert result.verification is not None
    assert result.verification.conflicts == ()
    series = result.verification.clearance_series
    assert series.closest_m.min() >= DEFAULT_MARGIN_M
    # Before the first corner's shape begins the closest robots are the HUSKYs side by side,
    # 1.0 − 0.67 m apart.
    on_straight = (series.t_s > 0.2) & (series.t_s < 1.2)
    assert np.allclose(series.closest_m[on_straight], 0.33, atol=1e-6)
    assert {series.pairs[k] for k in np.flatnonzero(on_straight)} == {("R1", "R2")}


# ---------------------------------------------------------------------------- each kind of conflict


def test_groups_whose_paths_cross_after_a_split() -> None:
    show = split_crossing()
    result = _verify(show)
    (conflict,) = result.conflicts
    assert (conflict.robot_a, conflict.robot_b, conflict.cause) == ("R1", "R2", "paths")
    (d,) = [d for d in result.diagnostics if d.code == "V101"]
    assert d.message.startswith("R1 and R2 collide from t = ")
    assert f"{conflict.t_start_s:.1f} s to {conflict.t_end_s:.1f} s" in d.message
    # Primary: the left group's instruction; secondary: the right group's.
    assert show.source.position(d.span.start).line == 11
    assert show.source.text[d.span.start : d.span.end] == "move 3 -40 left"
    (label,) = d.labels
    assert show.source.text[label.span.start : label.span.end] == "move 3 40 right"
    assert "group right" in label.message
    assert result.has_errors


def test_groups_on_parallel_paths_are_clean() -> None:
    assert _verify(split_crossing(turn_deg=0.0)).conflicts == ()


def test_robots_spinning_too_close_for_their_diagonals() -> None:
    # sim2d: half diagonal 0.67 m; centres 1.0 m apart leave no room to turn.
    show = spin_pair(1.0)
    result = _verify(show)
    (conflict,) = result.conflicts
    assert conflict.cause == "spin"
    assert _lines(show, result, "V101") == [4]
    (d,) = [d for d in result.diagnostics if d.code == "V101"]
    assert "R1 and R2" in d.message and "t = " in d.message
    assert "1.44 m apart" in (d.hint or "")  # 2 × 0.67 + 0.10
    # Before the spin they drive side by side with 0.4 m between them: no conflict then.
    assert conflict.t_start_s > show.plan.spins["R1"][0].t0_s


def test_robots_spinning_far_enough_apart_are_clean() -> None:
    assert _verify(spin_pair(1.5)).diagnostics == ()


def test_formation_change_that_drives_robots_through_each_other() -> None:
    show = formation_change(swap=True)
    result = _verify(show)
    (conflict,) = result.conflicts
    assert conflict.cause == "morph" and conflict.closest_m < -0.5
    assert _lines(show, result, "V101") == [4]
    (d,) = [d for d in result.diagnostics if d.code == "V101"]
    assert d.label == "this formation change drives R1 and R2 into each other"
    assert [show.source.position(label.span.start).line for label in d.labels] == [5]


def test_formation_change_that_widens_the_row_is_clean() -> None:
    assert _verify(formation_change(swap=False, spacing_to_m=2.0)).diagnostics == ()


# ---------------------------------------------------------------------------- the arena

BOX_WORLD = """
version = 1
name = "box"
[start]
x_m = 0.0
y_m = 0.0
[[obstacles]]
name = "crate"
polygon = [[3.0, -0.9], [3.4, -0.9], [3.4, -0.45], [3.0, -0.45]]
"""


def test_world_obstacle_on_the_path_names_robot_and_obstacle() -> None:
    show = straight_row(6.0)
    result = _verify(show, world=parse_world(BOX_WORLD))
    (violation,) = result.arena
    assert (violation.robot, violation.obstacle) == ("R2", "crate")
    (d,) = result.diagnostics
    assert d.code == codes.HITS_OBSTACLE.code
    assert d.message.startswith("R2 hits obstacle 'crate' from t = ")
    # ... and R2's stop lane reaches the crate first: one problem, so no V203 of its own,
    # but the V202 says when R2 would already stop
    assert result.lane_stops == ()
    assert any(n.startswith("R2's stop lane already reaches 'crate' at t = ") for n in d.notes)
    assert show.source.position(d.span.start).line == 3


def test_obstacle_only_counts_while_it_is_there() -> None:
    show = straight_row(6.0)
    before = _verify(show, world=parse_world(BOX_WORLD)).arena[0]
    removed = BOX_WORLD + (
        f'[[events]]\nt_s = {before.t_start_s - 1.0:.2f}\nkind = "obstacle_removed"\n'
        'obstacle = "crate"\n'
    )
    assert _verify(show, world=parse_world(removed)).arena == ()
    late = BOX_WORLD.replace('name = "crate"', 'name = "crate"\npresent = false') + (
        f'[[events]]\nt_s = {before.t_start_s + 0.5:.2f}\nkind = "obstacle_appears"\n'
        'obstacle = "crate"\n'
    )
    (appeared,) = _verify(show, world=parse_world(late)).arena
    assert appeared.t_start_s == pytest.approx(before.t_start_s + 0.5, abs=0.01)


def test_leaving_the_thesis_room() -> None:
    show = straight_row(12.0)
    result = _verify(show, world=load_world("thesis-room"))
    assert {v.robot for v in result.arena} == {"R1", "R2"}
    assert all(v.obstacle is None for v in result.arena)
    assert _lines(show, result, "V201") == [3, 3]
    assert all("leaves the room" in d.message for d in result.diagnostics)
    # 12 m from x = 2 in a 10.673 m room: the robots end far beyond the wall.
    assert min(v.closest_m for v in result.arena) < -2.0
    assert _verify(straight_row(5.0), world=load_world("thesis-room")).diagnostics == ()


def test_near_a_wall_is_reported_with_the_distance() -> None:
    # Robots 1.2 m apart: R2's footprint reaches y = -0.9; a wall at y = -0.95 leaves 0.05 m.
    world = parse_world(
        "version = 1\n[room]\noutline = [[-3, -0.95], [20, -0.95], [20, 5], [-3, 5]]\n"
    )
    result = _verify(straight_row(4.0), world=world)
    (violation,) = result.arena
    assert violation.robot == "R2" and violation.closest_m == pytest.approx(0.05, abs=1e-6)
    assert "comes within 0.05 m of the wall" in result.diagnostics[0].message
    assert [d.code for d in result.diagnostics] == ["V201"]  # no V203 for the same wall


# ---------------------------------------------------------------------------- continuous in time


def _fast_crossing(v_m_s: float = 20.0) -> dict:
    """R1 along +x, R2 along +y, both 1.05 s from the crossing at x = 21 m: at the 10 Hz
    samples 1.0 s and 1.1 s they are 0.14 m apart, in between they drive through each other."""
    cross = 1.05 * v_m_s
    l0 = sample_leader(straight(), constant_speed(v_m_s), 2.0)
    path1 = straight((cross, -cross, math.pi / 2))
    l1 = sample_leader(path1, constant_speed(v_m_s), 2.0)
    content = plan_content(
        {"L0": l0, "L1": l1},
        {"R1": [segment(0.0, 2.0, (0.0, 0.0))], "R2": [segment(0.0, 2.0, (0.0, 0.0), leader="L1")]},
        2.0,
    )
    return content


def test_a_fast_crossing_between_two_samples_is_caught() -> None:
    plan = load_plan(seal_plan(_fast_crossing()))
    ts = np.arange(0.0, 2.0001, 0.1)
    # What plain 10 Hz sampling sees: never closer than 0.14 m, "clean".
    from shapely import distance, polygons

    from choreolang.verify.footprint import box_corners

    def boxes(role: str, times: np.ndarray) -> np.ndarray:
        p = plan.slot_poses(role, times)
        return polygons(
            box_corners(
                p[:, 0],
                p[:, 1],
                np.cos(p[:, 2]),
                np.sin(p[:, 2]),
                np.full(len(p), 0.6),
                np.full(len(p), 0.3),
            )
        )

    naive = distance(boxes("R1", ts), boxes("R2", ts)).min()
    assert naive > DEFAULT_MARGIN_M
    (conflict,) = verify_plan(plan).conflicts
    assert conflict.closest_m < -0.5  # they cross right through each other
    assert 1.0 < conflict.t_start_s < conflict.t_closest_s < conflict.t_end_s < 1.1
    assert conflict.t_closest_s == pytest.approx(1.05, abs=2e-3)


# ---------------------------------------------------------------------------- reporting


def test_conflicts_of_a_pair_close_in_time_are_reported_once() -> None:
    # R2 weaves in towards R1 (overlapping it) and out again (0.15 m clear), twice: with
    # `hold_s` between the two, the conflicts are about hold_s + 0.1 s apart.
    def weave(hold_s: float) -> VerifyResult:
        duration = 8.0 + hold_s
        samples = sample_leader(straight(), trapezoid_speed(6.0, 0.5, 0.5), duration)
        near, far = (0.0, -0.55), (0.0, -0.75)
        t = 3.3 + hold_s
        assignments = {
            "R1": [segment(0.0, duration, (0.0, 0.0))],
            "R2": [
                segment(0.0, 2.0, far),
                segment(2.0, 2.5, far, near),
                segment(2.5, 3.0, near),
                segment(3.0, 3.3, near, far),
                segment(3.3, t, far),
                segment(t, t + 0.5, far, near),
                segment(t + 0.5, t + 0.8, near, far),
                segment(t + 0.8, duration, far),
            ],
        }
        content = plan_content({"L0": samples}, assignments, duration)
        return verify_plan(load_plan(seal_plan(content)))

    assert len(weave(0.5).conflicts) == 1
    first, second = weave(2.0).conflicts
    assert second.t_start_s - first.t_end_s > 1.0


def test_many_conflicts_are_capped_with_a_note() -> None:
    offsets = {f"R{k + 1}": (0.5, -0.5 * k) for k in range(30)}  # 0.5 m apart, 0.6 m wide
    content = single_leader_content(straight(), trapezoid_speed(2.0, 0.5, 0.5), 6.0, offsets)
    result = verify_plan(load_plan(seal_plan(content)))
    assert len(result.conflicts) == 29
    errors = [d for d in result.diagnostics if d.code == "V101"]
    assert len(errors) == 20
    assert any("and 9 more conflicts" in note for d in errors for note in d.notes)


def test_limits_exceeded_are_info_on_the_instruction() -> None:
    # The leader jumps to 1.5 m/s (sim2d v_max 1.0) at once: speed and acceleration over.
    content = single_leader_content(
        straight(), constant_speed(1.5, 1.0), 4.0, {"R1": (0.5, 0.6), "R2": (0.5, -0.6)}
    )
    content["events"] = [{"t": 0.0, "t_end": 4.0, "kind": "move", "line": 3, "roles": ["R1", "R2"]}]
    result = verify_plan(load_plan(seal_plan(content)))
    infos = [d for d in result.diagnostics if d.code == "V301"]
    assert [d.severity for d in infos] == [Severity.INFO, Severity.INFO]
    assert "R1 and R2 exceed their speed limit: 1.50 m/s" in infos[0].message
    assert "acceleration" in infos[1].message
    assert not result.has_errors
    (r1, _) = result.feasibility
    assert r1.exceeded == ("speed", "acceleration")
    assert r1.speed.value == pytest.approx(1.5)


def test_a_smooth_plan_within_limits_has_no_feasibility_findings() -> None:
    result = verify_plan(compiled("thesis-7.1"))
    assert all(not f.exceeded for f in result.feasibility)
    assert result.feasibility[0].speed.value <= SIM2D["v_max"]


def test_without_a_source_diagnostics_have_empty_spans() -> None:
    result = verify_plan(spin_pair(1.0).plan)
    (d,) = result.diagnostics
    assert (d.span.start, d.span.end) == (0, 0)


def test_bad_options_are_verify_errors() -> None:
    plan = compiled("thesis-7.1")
    with pytest.raises(VerifyError, match="margin"):
        verify_plan(plan, margin_m=-0.1)
    with pytest.raises(VerifyError, match="sample step"):
        verify_plan(plan, sample_step_s=0.5)


def test_a_larger_margin_turns_a_near_pass_into_a_conflict() -> None:
    plan = compiled("thesis-7.1")  # 0.6 m between the robots
    assert verify_plan(plan, margin_m=0.55).conflicts == ()
    (conflict,) = verify_plan(plan, margin_m=0.65).conflicts
    assert conflict.t_start_s == 0.0 and conflict.t_end_s == pytest.approx(plan.duration)


def test_report_writes_plots_and_the_same_data_as_json(tmp_path: Path) -> None:
    show = split_crossing()
    result = _verify(show, world=load_world("thesis-room"))
    written = write_report(result, tmp_path / "report")
    names = sorted(p.name for p in written)
    assert names == ["clearance.png", "paths.png", "report.md", "verify.json"]
    for png in ("clearance.png", "paths.png"):
        assert (tmp_path / "report" / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    data = json.loads((tmp_path / "report" / "verify.json").read_text())
    assert data["margin_m"] == DEFAULT_MARGIN_M and data["world"] == "thesis-room"
    (conflict,) = data["conflicts"]
    assert (conflict["robot_a"], conflict["robot_b"], conflict["line_a"]) == ("R1", "R2", 11)
    series = data["clearance"]
    assert len(series["t_s"]) == len(series["closest_m"]) == len(result.clearance_series.t_s)
    assert min(d for d in series["closest_m"] if d is not None) == pytest.approx(
        float(np.min(result.clearance_series.closest_m))
    )
    assert set(data["paths"]["robots"]) == {"R1", "R2"}
    assert [row["role"] for row in data["feasibility"]] == ["R1", "R2"]
    assert "| R1 | sim2d |" in (tmp_path / "report" / "report.md").read_text()


def test_listing_6_3_compiled_with_real_models_keeps_its_inner_column_apart_on_the_circle() -> None:
    """Issue #5: compiled (plan version 2, own-track slots) the husky/tradr Listing 6.3 keeps
    R2 and R4 1.2 m apart along their common track through `circle -3 270`; the Frenet rule
    (version 1, the hand-built plan above) brought them within 0.05 m there."""
    from choreolang.compiler import compile_text

    text = (EXAMPLES / "thesis-6.3.choreo").read_text("utf-8")
    text = text.replace("robots R1 R2 R3 R4", "robots R1:husky R2:husky R3:tradr R4:tradr")
    result = compile_text("thesis-6.3.choreo", text)
    assert result.plan is not None, result.diagnostics
    plan = load_plan(result.plan)
    assert plan.version == 2
    (circle,) = [e for e in plan.events if e.kind == "circle"]
    assert circle.t_end_s - circle.t_s > 20.0
    found = verify_plan(plan).conflicts
    on_circle = [
        c
        for c in found
        if {c.robot_a, c.robot_b} == {"R2", "R4"}
        and c.t_end_s > circle.t_s
        and c.t_start_s < circle.t_end_s
    ]
    assert on_circle == []
    # and it is the circle's doing: R2 and R4 do drive it, on the inside
    ts = np.linspace(circle.t_s + 5.0, circle.t_end_s - 5.0, 50)
    inner = plan.slot_twists("R2", ts)[:, 0]
    outer = plan.slot_twists("R1", ts)[:, 0]
    assert (inner < outer).all()
