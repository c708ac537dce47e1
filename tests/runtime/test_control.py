"""Follower controllers: the thesis equations to the letter, and the tracking law converging."""

from __future__ import annotations

import math

import pytest
from choreo_runtime.control import (
    STOP,
    LagPredictor,
    Limits,
    Reference,
    ThesisFollower,
    TrackingController,
    VelocityCommand,
    make_controller,
    thesis_command,
)
from choreo_runtime.geometry import compose, relative

from tests.runtime.fakes import Unicycle

SIM2D = Limits(v_max_m_s=1.0, w_max_rad_s=math.pi, a_max_m_s2=1.0, alpha_max_rad_s2=2.0)


# --- equations 4.4 --------------------------------------------------------------------------


def test_thesis_equations_target_ahead_left_and_too_far():
    # G = (1.0, 0.5): α = atan(0.5) = 0.463648 rad; d_act - d_req = 0.2.
    # linear = +1 · 0.7 · 1.0 · |1 + 0.6| = 1.12; angular = 3 · sgn(0.5) · 0.463648 = 1.390943
    cmd = thesis_command(1.0, 0.5, d_act_m=1.2, d_req_m=1.0, v_max_m_s=1.0)
    assert cmd.v_m_s == pytest.approx(1.12)
    assert cmd.omega_rad_s == pytest.approx(1.390943, abs=1e-6)


def test_thesis_equations_target_behind_left_reverses_turning_right():
    # G = (-0.6, 0.2): α = atan(0.2 / 0.6) = 0.3217506; Gx·Gy < 0, so the robot reverses and
    # turns clockwise. d_act - d_req = -0.1: linear = -0.7 · 0.5 · |1 - 0.3| = -0.245.
    cmd = thesis_command(-0.6, 0.2, d_act_m=0.4, d_req_m=0.5, v_max_m_s=0.5)
    assert cmd.v_m_s == pytest.approx(-0.245)
    assert cmd.omega_rad_s == pytest.approx(-3 * 0.3217506, abs=1e-6)


def test_thesis_equations_absolute_value_when_much_too_close():
    # d_act - d_req = -0.5: |1 - 1.5| = 0.5, so the robot still drives forward at 0.35 m/s.
    cmd = thesis_command(0.3, 0.0, d_act_m=0.5, d_req_m=1.0, v_max_m_s=1.0)
    assert cmd.v_m_s == pytest.approx(0.35)
    assert cmd.omega_rad_s == 0.0  # sgn(Gx · 0) = 0


def test_thesis_equations_virtual_force_term():
    # F = (-0.5, -0.2) (an obstacle ahead-left pushes back-right): |F| = 0.5385165,
    # α2 = atan2(-0.2, -0.5) = -2.7610863, sgn(Fx) = -1:
    # -2 · (-1) · (-2.7610863) · 0.5385165 = -2.9737809, plus 3 · α for G = (1, 0.1):
    # α = 0.0996687.
    cmd = thesis_command(1.0, 0.1, 1.0, 1.0, 1.0, force_xy=(-0.5, -0.2))
    assert cmd.omega_rad_s == pytest.approx(3 * 0.0996687 - 2.9737806, abs=1e-6)
    assert cmd.v_m_s == pytest.approx(0.7)


# --- the thesis follower's queue ------------------------------------------------------------


def reference(x: float, y: float, theta: float, v: float = 0.7, w: float = 0.0) -> Reference:
    return Reference((x, y, theta), v, w)


def test_thesis_follower_follows_its_leader_half_a_metre_ahead_of_the_slot():
    follower = ThesisFollower(SIM2D)
    # Robot on its slot at the origin heading +x; the slot drives at 0.7 m/s: the leader is
    # at (0.5, 0), d_act = d_req, so linear = 0.7 · (0.7 / 0.7) · 1 = 0.7 and no turn.
    cmd = follower.command(0.0, (0.0, 0.0, 0.0), reference(0.0, 0.0, 0.0), STOP)
    assert list(follower.queue) == [(0.5, 0.0)]
    assert cmd.v_m_s == pytest.approx(0.7)
    assert cmd.omega_rad_s == pytest.approx(0.0)


def test_thesis_follower_fills_at_10_hz_and_pops_within_30_cm():
    follower = ThesisFollower(SIM2D)
    # Called at 20 Hz while the slot drives along +x: only every other call adds a point.
    for k in range(6):
        t = 0.05 * k
        follower.command(t, (0.15, 0.0, 0.0), reference(0.1 * k, 0.0, 0.0), STOP)
    assert len(follower.queue) == 3
    assert [p[0] for p in follower.queue] == pytest.approx([0.5, 0.7, 0.9])
    # The robot reaches the head (closer than 0.3 m): it is popped, the next is the target.
    follower.command(0.3, (0.25, 0.0, 0.0), reference(0.5, 0.0, 0.0), STOP)
    assert follower.last_target is not None
    assert follower.last_target[0] == pytest.approx(0.7)
    assert [p[0] for p in follower.queue] == pytest.approx([0.7, 0.9, 1.0])


def test_thesis_follower_pops_every_point_within_30_cm_of_a_resting_leader():
    follower = ThesisFollower(SIM2D)
    # The slot rests for a second: ten copies of the same leader position, 0.5 m ahead.
    for k in range(10):
        follower.command(0.1 * k, (0.0, 0.0, 0.0), reference(0.0, 0.0, 0.0, v=0.0), STOP)
    assert len(follower.queue) == 10
    # The robot gets within 0.3 m of them: all go at once and the robot aims past them at the
    # leader, instead of at a point it has already reached (which would make it reverse).
    follower.command(1.0, (0.25, 0.0, 0.0), reference(0.0, 0.0, 0.0, v=0.3), STOP)
    assert len(follower.queue) == 0
    assert follower.last_target == pytest.approx((0.5, 0.0))


def test_thesis_follower_clears_queue_when_leader_twice_as_far_and_heads_for_it():
    follower = ThesisFollower(SIM2D)
    for k in range(5):
        follower.command(0.1 * k, (0.0, 0.0, 0.0), reference(0.0, 0.2 * k, 0.0), STOP)
    assert len(follower.queue) > 1
    # Leader at (0.5, 1.0) + slot shift: d_act = |(1.5, 1.0)| > 2 · 0.5 -> queue cleared, the
    # target is the leader itself: G = (1.5, 1.0) from the robot at the origin.
    cmd = follower.command(0.5, (0.0, 0.0, 0.0), reference(1.0, 1.0, 0.0, v=0.7), STOP)
    assert len(follower.queue) == 0
    assert follower.last_target == pytest.approx((1.5, 1.0))
    d_act = math.hypot(1.5, 1.0)
    expected = thesis_command(1.5, 1.0, d_act, 0.5, 1.0)
    assert cmd.v_m_s == pytest.approx(min(expected.v_m_s, SIM2D.v_max_m_s))
    assert cmd.omega_rad_s == pytest.approx(min(expected.omega_rad_s, SIM2D.w_max_rad_s))


def test_thesis_follower_stands_still_when_its_slot_does():
    follower = ThesisFollower(SIM2D)
    cmd = follower.command(0.0, (0.0, 0.0, 0.0), reference(0.0, 0.0, 0.0, v=0.0), STOP)
    assert cmd == VelocityCommand(0.0, 0.0)


# --- the tracking controller ----------------------------------------------------------------


def closed_loop(ref_at, start, steps=200, dt=0.1, limits=SIM2D):
    """Run the tracking controller against an exact unicycle; return errors and commands."""
    controller = TrackingController(limits)
    robot = Unicycle(*start)
    previous = STOP
    errors, commands = [], []
    for k in range(steps):
        t = k * dt
        pose_ref = ref_at(t)[0]
        cmd = controller.command(
            t, robot.pose, Reference(pose_ref, *ref_at(t + dt / 2)[1:]), previous
        )
        ex, ey, eth = relative(robot.pose, pose_ref)
        errors.append((math.hypot(ex, ey), abs(eth)))
        commands.append(cmd)
        robot.drive(cmd.v_m_s, cmd.omega_rad_s, dt)
        previous = cmd
    return errors, commands


def straight_ref(v=0.7):
    return lambda t: ((v * t, 0.0, 0.0), v, 0.0)


def arc_ref(radius=3.0, v=0.7):
    w = v / radius

    def ref(t):
        th = w * t
        return ((radius * math.sin(th), radius * (1 - math.cos(th)), th), v, w)

    return ref


def initial_error(ref_at):
    """The reference start pose displaced 0.5 m (0.3 behind, 0.4 to the right) and turned 20°."""
    return compose(ref_at(0.0)[0], (-0.3, -0.4, math.radians(20.0)))


@pytest.mark.parametrize("name,ref_at", [("straight", straight_ref()), ("arc", arc_ref())])
def test_tracking_converges_from_half_a_metre_and_twenty_degrees(name, ref_at):
    start = initial_error(ref_at)
    errors, commands = closed_loop(ref_at, start)
    assert errors[0][0] == pytest.approx(0.5)
    assert errors[0][1] == pytest.approx(math.radians(20.0))
    # Converged: within 1 cm and 0.5° after 12 s, and it stays there.
    late = errors[120:]
    assert max(e for e, _ in late) < 0.01, name
    assert max(h for _, h in late) < math.radians(0.5), name
    # And it got there without leaving the model's limits.
    for prev, cmd in zip([STOP, *commands], commands, strict=False):
        assert abs(cmd.v_m_s) <= SIM2D.v_max_m_s + 1e-12
        assert abs(cmd.omega_rad_s) <= SIM2D.w_max_rad_s + 1e-12
        assert abs(cmd.v_m_s - prev.v_m_s) <= SIM2D.a_max_m_s2 * 0.1 + 1e-9
        assert abs(cmd.omega_rad_s - prev.omega_rad_s) <= SIM2D.alpha_max_rad_s2 * 0.1 + 1e-9


def test_tracking_error_shrinks_without_oscillating_at_10_hz():
    errors, _ = closed_loop(straight_ref(), initial_error(straight_ref()), steps=150)
    # Sampled once a second the position error never grows again once it has started to fall
    # (a loop too stiff for 10 Hz would ring).
    per_second = [errors[k][0] for k in range(0, 150, 10)]
    peak = per_second.index(max(per_second))
    for a, b in zip(per_second[peak:], per_second[peak + 1 :], strict=False):
        assert b <= a + 1e-3


def test_tracking_turns_on_the_spot_with_a_spinning_slot():
    # A spin: the slot stands still and turns at 1 rad/s; the robot starts 15° behind.
    def spin(t):
        return ((0.0, 0.0, min(t, 3.0) * 1.0), 0.0, 1.0 if t < 3.0 else 0.0)

    errors, commands = closed_loop(spin, (0.0, 0.0, math.radians(-15.0)), steps=60)
    assert errors[-1][1] < math.radians(0.5)
    assert errors[-1][0] < 1e-6  # no forward motion is invented for a standing slot
    assert max(abs(c.v_m_s) for c in commands) < 1e-9


def test_tracking_saturates_a_far_slot_at_v_max():
    controller = TrackingController(SIM2D)
    previous = VelocityCommand(1.0, 0.0)
    cmd = controller.command(0.0, (0.0, 0.0, 0.0), Reference((5.0, 0.0, 0.0), 0.7, 0.0), previous)
    assert cmd.v_m_s == pytest.approx(1.0)


def test_make_controller_rejects_an_unknown_name():
    with pytest.raises(ValueError, match="unknown controller 'pid'"):
        make_controller("pid", SIM2D)


# --- actuator lag ---------------------------------------------------------------------------


def test_without_a_lag_the_prediction_is_the_pose_itself():
    lag = LagPredictor(0.0)
    lag.sent(0.0, VelocityCommand(0.7, 0.3))
    assert lag.predict((1.0, 2.0, 0.5)) == (1.0, 2.0, 0.5)
    assert lag.advance(0.1) == VelocityCommand(0.7, 0.3)


def test_the_lag_model_relaxes_towards_the_command_sent():
    lag = LagPredictor(0.3)
    lag.sent(0.0, VelocityCommand(1.0, -2.0))
    executed = lag.advance(0.3)  # one time constant later: 1 − 1/e of the way
    assert executed.v_m_s == pytest.approx(1.0 - math.exp(-1.0))
    assert executed.omega_rad_s == pytest.approx(-2.0 * (1.0 - math.exp(-1.0)))


def test_a_robot_at_rest_just_told_to_go_is_predicted_tau_over_e_ahead():
    # ∫₀^τ (1 − e^(−s/τ)) ds = τ/e: 0.110 m at 1 m/s and τ = 0.3 s, straight ahead.
    lag = LagPredictor(0.3)
    lag.sent(0.0, VelocityCommand(1.0, 0.0))
    x, y, theta = lag.predict((1.0, 0.0, math.pi / 2))
    assert (x, y, theta) == pytest.approx((1.0, 0.3 / math.e, math.pi / 2))


def test_at_steady_speed_on_an_arc_the_prediction_is_the_arc_driven_in_tau():
    lag = LagPredictor(0.3)
    lag.sent(0.0, VelocityCommand(0.5, 0.5))
    lag.sent(100.0, VelocityCommand(0.5, 0.5))  # long enough: executed = commanded
    x, y, theta = lag.predict((0.0, 0.0, 0.0))
    turn = 0.5 * 0.3
    assert theta == pytest.approx(turn)
    assert (x, y) == pytest.approx((math.sin(turn), 1.0 - math.cos(turn)))  # radius 1 m


def test_a_negative_or_non_finite_lag_is_refused():
    for bad in (-0.1, math.nan, math.inf):
        with pytest.raises(ValueError, match="actuator lag must be"):
            LagPredictor(bad)
