"""The compiler: golden plans, exact endings, every slot within its robot's limits, newVL,
splits and merges, the extensions, the thesis baseline, and what it refuses."""

from __future__ import annotations

import json
import math
import os
import random
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from choreo_runtime import PlanError, canonical_bytes, load_plan

from choreolang.compiler import compile_text
from choreolang.compiler.placement import HEADING_TOLERANCE_RAD
from choreolang.pipeline import check_bytes
from choreolang.source import SourceFile
from tests.compiler_support import (
    COMPILABLE,
    EXAMPLES,
    GOLDEN,
    ROOT,
    compile_scenario,
    measured_peaks,
    plan_of,
    random_scenario,
    zigzag,
)

pytestmark = pytest.mark.filterwarnings("error")


# ---------------------------------------------------------------------------- goldens


EXPECTED_WARNINGS = {
    # The split's turns from standstill (two columns 1 m apart turning ±45° away from each
    # other) are rounded on the radius that keeps each robot's rear inside its half of the
    # 0.4 m between the columns: their S leaves the written diagonal by more than 0.3 m.
    "thesis-6.3": [(18, "C401"), (19, "C401"), (20, "C401"), (21, "C401")],
}


@pytest.mark.parametrize("path", COMPILABLE, ids=lambda p: p.stem)
def test_golden_plan(path: Path, golden: object) -> None:
    text = path.read_text("utf-8")
    result = compile_scenario(text, name=path.name)
    assert result.plan is not None, [d.message for d in result.diagnostics]
    source = SourceFile(path.name, text)
    found = sorted((source.position(d.span.start).line, d.code) for d in result.diagnostics)
    assert found == EXPECTED_WARNINGS.get(path.stem, [])
    golden.check(GOLDEN / f"{path.stem}.plan.json", canonical_bytes(result.plan).decode())  # type: ignore[attr-defined]


@pytest.mark.parametrize("path", COMPILABLE[:3], ids=lambda p: p.stem)
def test_compiling_twice_gives_identical_bytes(path: Path) -> None:
    text = path.read_text("utf-8")
    first = compile_scenario(text).plan
    second = compile_scenario(text).plan
    assert first is not None and second is not None
    assert canonical_bytes(first) == canonical_bytes(second)


def test_bytes_do_not_depend_on_the_process() -> None:
    """Another interpreter with another hash seed writes the same bytes (no set order leaks)."""
    path = EXAMPLES / "six-split-merge.choreo"
    script = (
        "import sys; from choreolang.compiler import compile_text; from choreo_runtime import "
        "canonical_bytes; r = compile_text(sys.argv[1], open(sys.argv[1]).read()); "
        "sys.stdout.buffer.write(canonical_bytes(r.plan))"
    )
    env = {**os.environ, "PYTHONHASHSEED": "12345", "PYTHONPATH": f"{ROOT}:{ROOT / 'runtime'}"}
    out = subprocess.run(
        [sys.executable, "-c", script, str(path)],
        capture_output=True,
        env=env,
        cwd=ROOT,
        check=True,
    ).stdout
    here = compile_scenario(path.read_text("utf-8"), name=str(path)).plan
    assert here is not None
    assert out == canonical_bytes(here)


def test_the_typo_listing_has_no_plan() -> None:
    result = compile_text("typo", (EXAMPLES / "thesis-7.4-typo.choreo").read_text("utf-8"))
    assert result.plan is None
    assert [d.code for d in result.diagnostics] == ["P101"]


# ---------------------------------------------------------------------------- exact endings


def test_listing_71_ends_on_its_nominal_pose() -> None:
    plan = plan_of((EXAMPLES / "thesis-7.1.choreo").read_text("utf-8"))
    x, y, theta = plan.leader_pose("L0", plan.duration)
    assert math.hypot(x - 6.0, y + 2.0) < 0.05
    assert abs(math.degrees(math.remainder(theta, 2 * math.pi))) < 1.0


@pytest.mark.parametrize("turns", [4, 40])
def test_zigzag_error_does_not_grow_with_the_turns(turns: int) -> None:
    plan = plan_of(zigzag(turns))
    x = y = heading = 0.0
    x += 3.0
    for k in range(turns):
        heading += math.radians(45 if k % 2 == 0 else -45)
        x, y = x + 3.0 * math.cos(heading), y + 3.0 * math.sin(heading)
    ex, ey, _ = plan.leader_pose("L0", plan.duration)
    assert math.hypot(ex - x, ey - y) < 0.05
    assert math.hypot(ex - x, ey - y) < 1e-6  # in fact exact: waypoints chain nominally


# ---------------------------------------------------------------------------- limits


@pytest.mark.parametrize("path", COMPILABLE, ids=lambda p: p.stem)
def test_every_slot_stays_within_its_robots_limits(path: Path) -> None:
    plan = plan_of(path.read_text("utf-8"))
    for role in plan.roles:
        peaks = measured_peaks(plan, role)
        assert peaks.v <= 1.0, (role, peaks)
        assert peaks.w <= 1.0, (role, peaks)
        assert peaks.a <= 1.02, (role, peaks)
        assert peaks.alpha <= 1.02, (role, peaks)
        assert peaks.backwards_m <= 1e-6, (role, peaks)


def test_the_formation_slows_in_a_curve_so_the_outer_robot_keeps_up() -> None:
    # docs/language.md §7.4: a row 1.2 m wide on `circle 3 90 0.2`: the outer slot would need
    # 0.72 m/s at the arc's 0.6 m/s, so the arc is driven at about 0.7/3.6 rad/s instead
    plan = plan_of("robots R1 R2\nrow R1,R2 0 1.2\nmove 2 0\ncircle -3 90 0.2\nmove 2 0\n")
    ts = np.linspace(0.0, plan.duration, 4001)
    outer, turn = plan.slot_twists("R1", ts).T
    inner = plan.slot_twists("R2", ts)[:, 0]
    # the leader and both slots on the arc: own-track slots (plan version 2) are 0.5 m behind
    # along their own circles, so the inner one reaches the arc's end a little later, and
    # where the leader has left it the inner slot already drives at the leader's speed
    samples = np.array(plan.to_dict()["leaders"][0]["samples"])
    leader_on_arc = np.abs(np.interp(ts, samples[:, 0], samples[:, 7])) >= 1 / 3 - 1e-6
    inner_turn = plan.slot_twists("R2", ts)[:, 1]
    on_arc = (np.abs(turn) >= np.abs(turn).max() * 0.999) & (
        np.abs(inner_turn) >= np.abs(turn).max() * 0.999
    )
    on_arc &= leader_on_arc
    assert on_arc.sum() > 100
    assert outer[on_arc] == pytest.approx(0.7, abs=4e-3)
    assert inner[on_arc] == pytest.approx(outer[on_arc] * 2.4 / 3.6, rel=0.02)
    assert np.abs(turn[on_arc]) == pytest.approx(0.7 / 3.6, rel=0.02)


def test_corners_are_rounded_so_that_the_inner_robot_keeps_driving_forward() -> None:
    plan = plan_of((EXAMPLES / "thesis-7.1.choreo").read_text("utf-8"))
    ts = np.linspace(0.0, plan.duration, 5001)
    for role in plan.roles:
        v = plan.slot_twists(role, ts)[:, 0]
        assert v.min() >= -1e-12
        moving = (ts > 0.5) & (ts < plan.duration - 0.5)
        assert v[moving].min() > 0.0  # never stops in a corner either


def test_cruise_speed_defaults_to_70_percent_of_the_slowest_robot() -> None:
    plan = plan_of("robots R1:husky R2:tradr\nrow R1,R2 0 1.6\nmove 5 0\n")
    ts = np.linspace(0.0, plan.duration, 2001)
    assert plan.slot_twists("R1", ts)[:, 0].max() == pytest.approx(0.35, abs=1e-6)


def test_speed_sets_the_cruise_speed_of_the_following_movements() -> None:
    plan = plan_of("robots R1 R2\nrow R1,R2 0 1.6\nspeed 0.3\nmove 3 0\nspeed 0.6\nmove 3 0\n")
    first, second = [e for e in plan.events if e.kind == "move"]

    def top(event: object) -> float:
        ts = np.linspace(event.t_s, event.t_end_s, 500)  # type: ignore[attr-defined]
        return float(plan.slot_twists("R1", ts)[:, 0].max())

    assert top(first) == pytest.approx(0.3, abs=1e-6)
    assert top(second) == pytest.approx(0.6, abs=1e-6)


def test_circle_halves_omega_until_it_fits_under_the_cruise_speed() -> None:
    # docs/language.md §7.2: circle 3 90 0.5 → 0.125 rad/s on the arc, 0.375 m/s
    plan = plan_of("robots R1\nrow R1 0 0\ncircle 3 90 0.5\n")
    ts = np.linspace(0.0, plan.duration, 4001)
    x, y, _ = plan.leader_poses("L0", ts).T
    v = plan.slot_twists("R1", ts)[:, 0]
    assert v.max() == pytest.approx(0.375, abs=2e-3)
    del x, y


# ---------------------------------------------------------------------------- newVL, splits, merges


def _segments(plan: object, role: str) -> list[object]:
    return list(plan.assignments[role])  # type: ignore[attr-defined]


def test_listing_63_split_costs_nothing() -> None:
    """docs/language.md §8: each column's new leader is 0.5 m ahead of its front robot, so R1
    keeps its place with offset (0.5, 0) and R3 with (1.7, 0): nobody moves."""
    plan = plan_of((EXAMPLES / "thesis-6.3.choreo").read_text("utf-8"))
    after_split = next(s for s in _segments(plan, "R1") if s.leader not in ("L0",))
    assert after_split.offset_from == pytest.approx((0.5, 0.0), abs=1e-6)
    assert after_split.offset_to == after_split.offset_from
    r3 = next(s for s in _segments(plan, "R3") if s.leader == after_split.leader)
    assert r3.offset_from == pytest.approx((1.7, 0.0), abs=1e-6)


def test_a_robot_the_last_turn_left_angled_turns_on_the_spot_at_newvl() -> None:
    """docs/language.md §8: R2, 2 m behind R1, still heads the way the path ran before the left
    corner when the column stops; at `newVL` it turns on the spot to the new heading, on an
    alignment leader of its own (a radius-1 m arc, its slot at the centre), while R1 stands;
    the new leader sets off when that turn is done."""
    text = (
        "robots R1 R2\ncolumn R1;R2 2 0\nmove 2 0\nmove 2 90\ncolumn R1;R2 2 0\nnewVL\nmove 2 0\n"
    )
    plan = plan_of(text)
    newvl = next(e for e in plan.events if e.kind == "newVL")
    t0, t1 = newvl.t_s, newvl.t_end_s
    turn = next(s for s in _segments(plan, "R2") if s.t0_s == pytest.approx(t0) and s.t1_s > t0)
    assert turn.t1_s == pytest.approx(t1)
    assert turn.offset_from == turn.offset_to == pytest.approx((0.0, 1.0))  # a left turn
    arc = np.array(plan.to_dict()["leaders"][plan.leader_ids.index(turn.leader)]["samples"])
    assert np.allclose(arc[:, 7], 1.0)
    poses = plan.slot_poses("R2", np.linspace(t0, t1, 50))
    assert np.allclose(poses[:, :2], poses[0, :2], atol=1e-6)  # it keeps its place
    assert poses[0, 2] == pytest.approx(0.0, abs=1e-6)
    assert poses[-1, 2] == pytest.approx(math.pi / 2, abs=1e-6)  # the whole corner
    assert np.allclose(plan.slot_poses("R1", np.linspace(t0, t1, 50)), plan.slot_pose("R1", t0))
    peaks = measured_peaks(plan, "R2")
    assert peaks.w <= 1.0 + 1e-3 and peaks.alpha <= 1.0 + 1e-3
    first_move = min(e.t_s for e in plan.events if e.kind == "move" and e.line == 7)
    assert first_move == pytest.approx(t1)


def test_a_split_without_newvl_turns_the_angled_robot_on_the_spot_too() -> None:
    text = (
        "robots R1 R2\ngroups\ng1 R1\ng2 R2\nstart\ncolumn R1;R2 2 0\nmove 2 0\nmove 2 90\n"
        "column R1 0 0\ncolumn R2 0 0\nmove 2 0 g1\nwait 3 g2\nmove 1 0 g2\n"
    )
    plan = plan_of(text)
    stop = next(e.t_end_s for e in plan.events if e.kind == "move" and e.line == 8)
    wait = next(e for e in plan.events if e.kind == "wait")
    assert wait.t_s > stop + 0.5  # g2 turns first
    before, after = plan.slot_pose("R2", stop), plan.slot_pose("R2", wait.t_s)
    assert after[:2] == pytest.approx(before[:2], abs=1e-6)
    assert (before[2], after[2]) == pytest.approx((0.0, math.pi / 2), abs=1e-6)


def _line(path: Path, text: str, after: int = 0) -> int:
    """The 1-based number of the first line after `after` that starts with `text`."""
    lines = path.read_text("utf-8").splitlines()
    return next(n for n, line in enumerate(lines, 1) if n > after and line.startswith(text))


def test_a_merge_waits_for_every_group() -> None:
    path = EXAMPLES / "six-split-merge.choreo"
    plan = plan_of(path.read_text("utf-8"))
    moves = {e.line: e for e in plan.events if e.kind == "move"}
    split = _line(path, "newVL")
    merge_line = _line(path, "newVL", split)
    merge = next(e for e in plan.events if e.kind == "newVL" and e.line == merge_line)
    groups_done = max(e.t_end_s for e in moves.values() if split < e.line < merge_line)
    assert merge.t_s == pytest.approx(groups_done, abs=1e-6)
    centre = moves[_line(path, "move 5.6 0 centre")]
    assert centre.t_end_s < groups_done - 1.0  # the centre column is done early and waits
    assert moves[_line(path, "move 3 0", merge_line)].t_s >= merge.t_s


def test_groups_start_together_at_the_split() -> None:
    plan = plan_of((EXAMPLES / "thesis-7.2.choreo").read_text("utf-8"))
    first = [e for e in plan.events if e.kind == "move" and e.group is not None]
    starts = {e.group: e.t_s for e in sorted(first, key=lambda e: -e.t_s)}
    assert starts["group1"] == pytest.approx(starts["group2"])


def test_a_split_without_newvl_copies_the_parent_leader() -> None:
    plan = plan_of(
        "robots R1 R2\ngroups\nleft R1\nright R2\nstart\nrow R1,R2 0 1.6\nmove 2 0\n"
        "row R1 0 0\nrow R2 0 0\nmove 3 20 left\nmove 3 -20 right\n"
    )
    split = next(e for e in plan.events if e.kind == "move" and e.group == "left").t_s
    left = plan.assignment_at("R1", split + 0.01)[0]
    right = plan.assignment_at("R2", split + 0.01)[0]
    assert left != right
    assert plan.leader_pose(left, 0.0) == pytest.approx(plan.leader_pose("L0", split))
    assert plan.leader_pose(right, 0.0) == pytest.approx(plan.leader_pose("L0", split))
    # each robot starts from where it stands and reaches its new slot over its first move
    assert plan.assignment_at("R1", split)[1:] == pytest.approx((0.5, 0.8))
    assert plan.assignment_at("R1", plan.duration)[1:] == pytest.approx((0.5, 0.0))


def test_robots_stopped_in_a_curve_turn_on_the_spot_to_the_new_heading() -> None:
    """The back row stopped in the arc; before its new leader moves it turns to the
    formation's heading where it stands — the slot does not move while it turns."""
    plan = plan_of(
        "robots R1 R2 R3 R4\ngroups\nfront R1 R2\nback R3 R4\nstart\n"
        "grid R1,R2;R3,R4 2.0 1.6\nmove 3 0\ncircle 3 90 0.15\n"
        "row R1,R2 0 1.6\nrow R3,R4 0 1.6\nnewVL\nmove 2 0 front\nmove 2 0 back\n"
    )
    split = next(e for e in plan.events if e.kind == "newVL" and "R3" in e.roles)
    assert split.t_end_s > split.t_s
    ts = np.linspace(split.t_s, split.t_end_s, 200)
    for role in ("R3", "R4"):
        poses = plan.slot_poses(role, ts)
        assert np.ptp(poses[:, 0]) < 1e-4 and np.ptp(poses[:, 1]) < 1e-4
        assert abs(poses[-1, 2] - poses[0, 2]) > math.radians(30)
        heading = plan.leader_pose(
            plan.assignment_at(role, split.t_end_s + 0.01)[0], split.t_end_s
        )[2]
        assert abs(math.remainder(poses[-1, 2] - heading, 2 * math.pi)) < 1e-3


def test_merging_formations_that_head_different_ways_is_an_error() -> None:
    text = (
        "robots R1 R2\ngroups\nleft R1\nright R2\nstart\nrow R1,R2 0 1.6\nmove 2 0\n"
        "row R1 0 0\nrow R2 0 0\nnewVL\nmove 2 20 left\nmove 2 -20 right\n"
        "row R1,R2 0 1.6\nnewVL\nmove 2 0\n"
    )
    result = compile_scenario(text)
    assert result.plan is None
    [d] = result.diagnostics
    assert d.code == "C403" and "40°" in d.message
    assert text[d.span.start : d.span.end] == "newVL"
    assert pytest.approx(math.radians(5)) == HEADING_TOLERANCE_RAD


def test_newvl_leader_is_ahead_of_the_front_row_in_its_middle() -> None:
    text = (
        "robots R1 R2 R3\ngroups\na R1 R2\nb R3\nstart\ngrid R1,R2,R3 0 1.0,2.0\nmove 2 0\n"
        "row R1,R2 0 1.0\nrow R3 0 0\nnewVL\nmove 1 0 a\nmove 1 0 b\n"
    )
    plan = plan_of(text)
    # R1, R2, R3 stand at d = +1.5, +0.5, -1.5 (a row 3 m wide centred on its extent), 0.5 m
    # behind the first leader, which stopped at (2, 0)
    leader_a = plan.assignment_at("R1", plan.duration)[0]
    x, y, theta = plan.leader_pose(leader_a, 0.0)
    assert (x, y, theta) == pytest.approx((2.0, 1.0, 0.0), abs=1e-9)
    leader_b = plan.assignment_at("R3", plan.duration)[0]
    assert plan.leader_pose(leader_b, 0.0) == pytest.approx((2.0, -1.5, 0.0), abs=1e-9)


# ---------------------------------------------------------------------------- formation changes


def test_a_formation_change_morphs_over_the_next_movement() -> None:
    plan = plan_of("robots R1 R2 R3\nrow R1,R2,R3 0 1.6\nmove 2 0\nrow R1,R2,R3 0 2.4\nmove 4 0\n")
    morphing = [s for s in _segments(plan, "R1") if s.morphs]
    [seg] = morphing
    assert seg.offset_from == pytest.approx((0.5, 1.6)) and seg.offset_to == pytest.approx(
        (0.5, 2.4)
    )
    move = [e for e in plan.events if e.kind == "move"][1]
    assert (seg.t0_s, seg.t1_s) == pytest.approx((move.t_s, move.t_end_s))


def test_a_formation_change_too_abrupt_for_its_movement_is_an_error() -> None:
    text = "robots R1 R2 R3\nrow R1,R2,R3 0 2\nmove 2 0\ncolumn R1;R2;R3 2 0\nmove 1 0\n"
    result = compile_scenario(text)
    assert result.plan is None
    [d] = result.diagnostics
    assert d.code == "C404"
    assert text[d.span.start : d.span.end].startswith("column")
    assert compile_scenario(text.replace("move 1 0", "move 9 0")).plan is not None


# ---------------------------------------------------------------------------- wait, spin, say


def test_wait_holds_the_formation_still() -> None:
    plan = plan_of("robots R1 R2\nrow R1,R2 0 1.6\nmove 2 0\nwait 3.5\nmove 2 0\n")
    wait = next(e for e in plan.events if e.kind == "wait")
    assert wait.t_end_s - wait.t_s == pytest.approx(3.5)
    ts = np.linspace(wait.t_s, wait.t_end_s, 50)
    assert np.ptp(plan.slot_poses("R1", ts), axis=0).max() == 0.0


def test_spin_turns_every_member_on_the_spot_and_back_before_the_next_movement() -> None:
    plan = plan_of("robots R1 R2\nrow R1,R2 0 1.6\nmove 2 0\nspin 90\nmove 2 0\n")
    spin = next(e for e in plan.events if e.kind == "spin")
    second = [e for e in plan.events if e.kind == "move"][1]
    for role in plan.roles:
        turns = plan.spins[role]
        assert [round(t.angle_rad, 9) for t in turns] == [round(math.pi / 2, 9), 0.0]
        assert turns[0].t0_s == pytest.approx(spin.t_s)
        assert turns[1].t0_s >= spin.t_end_s and turns[1].t1_s <= second.t_s + 1e-9 + (
            turns[1].t1_s - turns[1].t0_s
        )
        x0, y0, th0 = plan.slot_pose(role, spin.t_s)
        x1, y1, th1 = plan.slot_pose(role, spin.t_end_s)
        assert (x1, y1) == pytest.approx((x0, y0)) and th1 - th0 == pytest.approx(math.pi / 2)


def test_a_whole_spin_needs_no_turn_back() -> None:
    plan = plan_of("robots R1\nrow R1 0 0\nmove 2 0\nspin 360\nmove 2 0\n")
    assert [t.angle_rad for t in plan.spins["R1"]] == pytest.approx([2 * math.pi])


def test_say_is_an_event_at_the_point_of_the_show_where_it_stands() -> None:
    plan = plan_of('robots R1 R2\nrow R1,R2 0 1.6\nmove 2 0\nsay "hello" R2\nmove 2 0\n')
    [say] = [e for e in plan.events if e.kind == "say"]
    first = next(e for e in plan.events if e.kind == "move")
    assert say.roles == ("R2",) and say.text == "hello" and say.line == 4
    assert say.t_s == pytest.approx(first.t_end_s)


def test_events_carry_their_source_lines() -> None:
    plan = plan_of((EXAMPLES / "showcase.choreo").read_text("utf-8"))
    lines = (EXAMPLES / "showcase.choreo").read_text("utf-8").splitlines()
    for event in plan.events:
        assert event.source is not None and lines[event.line - 1].startswith(event.source)


# ---------------------------------------------------------------------------- deviations


def test_a_sharp_turn_of_a_wide_formation_is_a_warning() -> None:
    text = "robots R1 R2\nrow R1,R2 0 3\nmove 3 0\nmove 3 90\nmove 3 0\n"
    result = compile_scenario(text)
    assert result.plan is not None
    [d] = result.diagnostics
    assert d.code == "C401" and d.severity.value == "warning"
    assert text[d.span.start : d.span.end] == "90"
    assert compile_scenario(text.replace("3 90", "3 30")).diagnostics == ()


def test_a_turn_from_standstill_reaches_the_nominal_leg() -> None:
    plan = plan_of("robots R1\nrow R1 0 0\nmove 4 90\n")
    x, y, theta = plan.leader_pose("L0", plan.duration)
    assert (x, y) == pytest.approx((0.0, 4.0), abs=1e-6)
    assert theta == pytest.approx(math.pi / 2, abs=1e-9)
    ts = np.linspace(0.0, plan.duration, 2001)
    assert np.diff(plan.leader_poses("L0", ts)[:, 2]).min() < 0.0  # an S: it turns both ways


# ---------------------------------------------------------------------------- the thesis baseline


@pytest.mark.parametrize("path", COMPILABLE, ids=lambda p: p.stem)
def test_the_thesis_leader_compiles_every_example(path: Path) -> None:
    result = compile_scenario(path.read_text("utf-8"), leader="thesis")
    assert result.plan is not None, [d.message for d in result.diagnostics]
    assert result.plan["meta"] == {"leader": "thesis"}


def test_the_thesis_leader_is_the_thesis_controller() -> None:
    """Listing 7.1 with --leader thesis: commands held for 0.1 s, speed in [0.1, 0.7·v_max]
    (eq. 4.1a), turn rate within ±π/2 (4.1b), every waypoint passed within 0.3 m."""
    result = compile_scenario((EXAMPLES / "thesis-7.1.choreo").read_text("utf-8"), leader="thesis")
    assert result.plan is not None
    samples = np.array(result.plan["leaders"][0]["samples"])
    moving = samples[1:-1]
    assert np.allclose(np.diff(samples[:, 0]), 0.05)
    assert moving[:, 4].min() >= 0.1 - 1e-9 and moving[:, 4].max() <= 0.7 + 1e-9
    assert np.abs(moving[:, 5]).max() <= math.pi / 2 + 1e-9
    assert np.abs(moving[:, 5]).max() == pytest.approx(math.pi / 2)  # it saturates in the corners
    plan = load_plan(result.plan)
    for event, waypoint in zip(
        [e for e in plan.events if e.kind == "move"], [(2, 0), (2, -2), (6, -2)], strict=True
    ):
        x, y, _ = plan.leader_pose("L0", event.t_end_s)
        assert math.hypot(x - waypoint[0], y - waypoint[1]) < 0.3


def test_thesis_and_smooth_share_waypoints_but_not_paths() -> None:
    text = (EXAMPLES / "thesis-7.3.choreo").read_text("utf-8")
    smooth, thesis = plan_of(text), plan_of(text, "thesis")
    assert smooth.leader_pose("L0", smooth.duration) == pytest.approx(
        (1 + 2 * math.cos(math.pi / 6), -1.0, -math.pi / 6)
    )
    x, y, _ = thesis.leader_pose("L0", thesis.duration)
    assert math.hypot(x - 1 - 2 * math.cos(math.pi / 6), y + 1.0) < 0.3


# ---------------------------------------------------------------------------- the plan contract


def test_a_plan_with_one_number_changed_is_refused_naming_the_digest() -> None:
    result = compile_scenario((EXAMPLES / "thesis-7.1.choreo").read_text("utf-8"))
    assert result.plan is not None
    document = json.loads(canonical_bytes(result.plan))
    document["leaders"][0]["samples"][10][1] += 0.001
    with pytest.raises(PlanError, match="plan digest mismatch"):
        load_plan(json.dumps(document).encode())
    document = json.loads(canonical_bytes(result.plan))
    document["version"] = 7
    with pytest.raises(PlanError, match="plan version 7 is not supported"):
        load_plan(json.dumps(document).encode())


def test_every_robot_starts_on_its_slot_of_the_first_formation() -> None:
    result = compile_scenario("robots A B C\ntriangle A;B,C 2.0 1.6\nmove 2 0\n")
    assert result.plan is not None
    starts = {r: spec["start"] for r, spec in result.plan["robots"].items()}
    assert starts == {"A": [-0.5, 0.0, 0.0], "B": [-2.5, 0.8, 0.0], "C": [-2.5, -0.8, 0.0]}


def test_timeline_rows_per_formation() -> None:
    path = EXAMPLES / "thesis-6.3.choreo"
    result = compile_scenario(path.read_text("utf-8"))
    by_line = {row.line: row for row in result.timeline}
    first = _line(path, "move 1 45 group1")
    assert by_line[first].formation == "group1" and by_line[first + 1].formation == "group2"
    assert by_line[first].start_s == pytest.approx(by_line[first + 1].start_s)
    circle = _line(path, "circle")
    assert by_line[circle].start_s >= max(by_line[n].end_s for n in range(first, first + 8))
    assert by_line[circle].formation == "all robots"
    assert all(row.end_s >= row.start_s for row in result.timeline)


# ---------------------------------------------------------------------------- robustness


_CASES = sorted((ROOT / "tests" / "cases").rglob("*.choreo"))


@pytest.mark.parametrize("path", _CASES, ids=lambda p: str(p.relative_to(ROOT / "tests" / "cases")))
def test_never_a_traceback_on_programs_with_checker_errors(path: Path) -> None:
    """compile_text is the compiler on whatever parses: mistakes come back as diagnostics."""
    result = compile_text(path.name, path.read_text("utf-8"))
    assert (result.plan is None) == any(d.is_error for d in result.diagnostics)


@pytest.mark.parametrize("seed", range(12))
def test_random_scenarios_compile_within_limits_or_say_why(seed: int) -> None:
    """Whatever the checker accepts either compiles within every robot's limits, for both
    leaders, or comes back with a C4xx diagnostic on a line — never an exception."""
    text = random_scenario(random.Random(seed))
    checked = check_bytes("random.choreo", text.encode())
    if any(d.is_error and not d.code.startswith(("C4", "V")) for d in checked.diagnostics):
        return  # the checker's business
    for leader in ("smooth", "thesis"):
        result = compile_scenario(text, leader)  # type: ignore[arg-type]
        if result.plan is None:
            assert [d.code[:2] for d in result.diagnostics] == ["C4"], text
            continue
        if leader == "smooth":
            plan = load_plan(result.plan)
            for role in plan.roles:
                peaks = measured_peaks(plan, role)
                assert max(peaks.v, peaks.w) <= 1.0 and max(peaks.a, peaks.alpha) <= 1.02, (
                    text,
                    role,
                    peaks,
                )


@pytest.mark.parametrize("length_m", ["0.0001", "0.001", "0.0015", "0.01"])
def test_a_movement_shorter_than_a_grid_cell_compiles_and_ends_where_written(
    length_m: str,
) -> None:
    # It starts and ends at rest: with only its two end nodes the profile had an infinite
    # duration (an OverflowError, E001, before).
    plan = plan_of(f"robots R1 R2\nrow R1,R2 0 1.2\nmove {length_m} 0\n")
    assert math.isfinite(plan.duration) and plan.duration > 0.0
    start = plan.slot_states("R1", np.array([0.0]))[0]
    end = plan.slot_states("R1", np.array([plan.duration]))[0]
    assert end[0] - start[0] == pytest.approx(float(length_m), abs=1e-9)


def test_a_movement_of_ten_nanometres_is_a_diagnostic_not_a_crash() -> None:
    result = compile_text("t.choreo", "robots R1 R2\nrow R1,R2 0 1.2\nmove 0.00000001 0\n")
    assert result.diagnostics and "E001" not in {d.code for d in result.diagnostics}
