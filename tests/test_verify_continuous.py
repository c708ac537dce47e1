"""The continuous check against brute force: randomized plans, sampled 2,500 times a second.

For every pair of robots the verifier's verdict must agree with the closest distance found by
sampling every 0.4 ms and measuring with shapely (an independent implementation of polygon
distance). Its guarantee is exact up to the tolerance, so the test needs no band of doubt:

* a pair reported in conflict came closer than the margin, so the sampled minimum is below
  margin + (what can hide between two 0.4 ms samples);
* a pair reported clean stayed at least margin − 1 mm apart, so the sampled minimum is too.

The plans include fast crossings (up to 15 m/s each, 20 m/s in the examples) that sampling
at 10 Hz alone would miss, and fast spins on the spot.
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from choreo_runtime import load_plan, seal_plan
from hypothesis import HealthCheck, event, example, given, settings
from hypothesis import strategies as st

from choreolang.models import CATALOGUE
from choreolang.verify import DEFAULT_MARGIN_M, TOLERANCE_M, verify_plan
from choreolang.verify.footprint import box_corners
from tests.runtime.plan_fixtures import ExactPath, constant_speed, sample_leader, segment
from tests.verify_plans import robot

DURATION_S = 3.0
REFERENCE_STEP_S = 4e-4
MODELS = sorted(CATALOGUE)


@st.composite
def shows(draw: st.DrawFn) -> dict:
    """Parameters of a random show: R1 (and maybe R3) on L0 along +x, R2 on L1 crossing."""
    spinner = draw(st.booleans())
    v0 = 0.0 if spinner else draw(st.floats(0.0, 15.0))
    params = {
        "models": [draw(st.sampled_from(MODELS)) for _ in range(3)],
        "v0": v0,
        "delay0": draw(st.floats(0.0, 0.5)),
        "offset1": (draw(st.floats(-1.0, 1.0)), draw(st.floats(-0.5, 0.5))),
        "third": draw(st.booleans()),
        "v1": draw(st.floats(0.5, 15.0)),
        "delay1": draw(st.floats(0.0, 0.5)),
        "t_cross": draw(st.floats(0.6, 2.4)),
        "heading1": draw(st.floats(0.2, math.pi - 0.2)) * draw(st.sampled_from([1, -1])),
        "miss": draw(st.floats(-1.6, 1.6)),
        "spin": None,
    }
    if spinner:
        t0 = draw(st.floats(0.0, 1.5))
        params["spin"] = (t0, t0 + draw(st.floats(0.4, 1.5)), draw(st.floats(-6.3, 6.3)))
    return params


def build(params: dict) -> object:
    """The plan for `params` (see `shows`)."""
    v0, d0 = params["v0"], params["delay0"]
    ds1, d1 = params["offset1"]
    # Where R1 will be at t_cross: the crossing point, missed by `miss` across L1's heading.
    t_c = params["t_cross"]
    s0 = v0 * max(t_c - d0, 0.0)
    heading = params["heading1"]
    ux, uy = math.cos(heading), math.sin(heading)
    px, py = s0 - ds1 - params["miss"] * uy, d1 + params["miss"] * ux
    travel = params["v1"] * max(t_c - params["delay1"], 0.0)
    start1 = (px - travel * ux, py - travel * uy, heading)
    l0 = sample_leader(ExactPath([], tail_m=60.0, step_m=0.01), constant_speed(v0, d0), DURATION_S)
    l1 = sample_leader(
        ExactPath([], start1, tail_m=60.0, step_m=0.01),
        constant_speed(params["v1"], params["delay1"]),
        DURATION_S,
    )
    assignments = {
        "R1": [segment(0.0, DURATION_S, (ds1, d1))],
        "R2": [segment(0.0, DURATION_S, (0.0, 0.0), leader="L1")],
    }
    if params["third"]:
        assignments["R3"] = [segment(0.0, DURATION_S, (ds1 + 1.1, -d1))]
    content = {
        "duration": DURATION_S,
        "robots": {
            role: robot(model)
            for role, model in zip(("R1", "R2", "R3"), params["models"], strict=False)
            if role in assignments
        },
        "leaders": [{"id": "L0", "samples": l0}, {"id": "L1", "samples": l1}],
        "assignments": assignments,
        "events": [],
    }
    if params["spin"] is not None:
        t0, t1, angle = params["spin"]
        content["spins"] = {"R1": [{"t0": t0, "t1": t1, "angle": angle}]}
    return load_plan(seal_plan(content))


def _footprints(plan, role: str, times: np.ndarray) -> np.ndarray:
    poses = plan.slot_poses(role, times)
    spec = plan.robots[role]
    n = len(times)
    corners = box_corners(
        poses[:, 0],
        poses[:, 1],
        np.cos(poses[:, 2]),
        np.sin(poses[:, 2]),
        np.full(n, spec.length_m / 2),
        np.full(n, spec.width_m / 2),
    )
    return shapely.polygons(corners)


def _max_rate(plan, a: str, b: str, times: np.ndarray) -> float:
    """The fastest the pair's distance changes (relative speed plus both rotations)."""
    total = np.zeros(len(times))
    velocity = []
    for role in (a, b):
        states = plan.slot_states(role, times)
        spec = plan.robots[role]
        radius = math.hypot(spec.length_m, spec.width_m) / 2
        velocity.append(
            states[:, 3, None] * np.stack([np.cos(states[:, 2]), np.sin(states[:, 2])], 1)
        )
        total += np.abs(states[:, 4]) * radius
    total += np.hypot(*(velocity[1] - velocity[0]).T)
    return float(total.max())


@settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(shows())
@example(  # a fast crossing between two 10 Hz samples: both at 20 m/s, through each other
    {
        "models": ["sim2d"] * 3,
        "v0": 20.0,
        "delay0": 0.0,
        "offset1": (0.0, 0.0),
        "third": False,
        "v1": 20.0,
        "delay1": 0.0,
        "t_cross": 1.05,
        "heading1": math.pi / 2,
        "miss": 0.0,
        "spin": None,
    }
)
@example(  # a fast near miss: 0.3 m apart in passing
    {
        "models": ["tradr", "husky", "sim2d"],
        "v0": 12.0,
        "delay0": 0.2,
        "offset1": (0.3, 0.2),
        "third": True,
        "v1": 9.0,
        "delay1": 0.1,
        "t_cross": 1.33,
        "heading1": -2.0,
        "miss": 1.25,
        "spin": None,
    }
)
@example(  # a fast spin beside a crossing robot
    {
        "models": ["sim2d", "sim2d", "husky"],
        "v0": 0.0,
        "delay0": 0.0,
        "offset1": (0.0, 0.3),
        "third": True,
        "v1": 6.0,
        "delay1": 0.0,
        "t_cross": 1.2,
        "heading1": 1.2,
        "miss": 0.9,
        "spin": (0.8, 1.3, 6.2),
    }
)
def test_continuous_check_agrees_with_brute_force(params: dict) -> None:
    plan = build(params)
    result = verify_plan(plan)
    margin = DEFAULT_MARGIN_M
    fine = np.arange(0.0, DURATION_S + REFERENCE_STEP_S / 2, REFERENCE_STEP_S)
    ten_hz = np.arange(0.0, DURATION_S + 0.05, 0.1)
    boxes = {role: _footprints(plan, role, fine) for role in plan.roles}
    reported = {(c.robot_a, c.robot_b): c for c in result.conflicts}
    roles = plan.roles
    for i, a in enumerate(roles):
        for b in roles[i + 1 :]:
            distance = shapely.distance(boxes[a], boxes[b])
            sampled_min = float(distance.min())
            hidden = 0.5 * _max_rate(plan, a, b, fine) * REFERENCE_STEP_S
            coarse = shapely.distance(_footprints(plan, a, ten_hz), _footprints(plan, b, ten_hz))
            if sampled_min < margin - hidden and coarse.min() >= margin:
                event("10 Hz sampling alone would miss this conflict")
            if (a, b) in reported:
                conflict = reported[(a, b)]
                assert sampled_min < margin + hidden
                # Its closest distance is the brute force's, to the tolerance and what hides
                # between the brute force's samples.
                closest = max(conflict.closest_m, 0.0)
                assert sampled_min - hidden - TOLERANCE_M <= closest <= sampled_min + TOLERANCE_M
                # Every sample well inside the margin lies within a reported window.
                windows = [c for c in result.conflicts if (c.robot_a, c.robot_b) == (a, b)]
                inside = fine[distance < margin - hidden - TOLERANCE_M]
                for t in inside:
                    assert any(c.t_start_s - 2e-3 <= t <= c.t_end_s + 2e-3 for c in windows)
            else:
                assert sampled_min >= margin - TOLERANCE_M - 1e-9


def test_clearance_series_is_the_closest_pair_at_every_sample() -> None:
    params = {
        "models": ["sim2d", "husky", "tradr"],
        "v0": 3.0,
        "delay0": 0.1,
        "offset1": (0.2, 0.1),
        "third": True,
        "v1": 2.5,
        "delay1": 0.0,
        "t_cross": 1.5,
        "heading1": 2.2,
        "miss": 1.1,
        "spin": None,
    }
    plan = build(params)
    series = verify_plan(plan).clearance_series
    boxes = {role: _footprints(plan, role, series.t_s) for role in plan.roles}
    roles = plan.roles
    closest = np.min(
        [shapely.distance(boxes[a], boxes[b]) for i, a in enumerate(roles) for b in roles[i + 1 :]],
        axis=0,
    )
    exact = series.closest_m <= series.exact_up_to_m
    assert exact.sum() > 10
    assert np.allclose(np.maximum(series.closest_m[exact], 0.0), closest[exact], atol=1e-9)
    assert (closest[~exact] >= series.exact_up_to_m - 1e-9).all()
