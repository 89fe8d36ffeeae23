"""The capture-point step planner alone (host_controller/capture_point.py): the capture point
and the landing against the closed-form linear inverted pendulum (eq. 6–7), the reach limits, no crossing of the
legs, determinism; the reach limits against the host's inverse kinematics; and the reference re-planned from a
moved landing (continuous, the same as a fresh plan from the new footsteps)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from host_controller.capture_point import (
    LATERAL_SHARE,
    CapturePointStepper,
    StepLimits,
    TiltCapturePointEstimate,
    capture_point,
    capture_point_after,
)
from host_controller.footstep_plan import Footstep
from host_controller.gait_parameters import GaitParameters
from host_controller.lipm import GRAVITY
from host_controller.reference_trajectory import ReferenceGenerator

GAIT = GaitParameters()
OMEGA = math.sqrt(GRAVITY / GAIT.z_cog)
NO_ANKLE = StepLimits(min_forward=-1.0, max_forward=2.0, min_width=0.01, max_width=2.0, ankle_capacity=(0.0, 0.0))


def lipm(x0: np.ndarray, v0: np.ndarray, zmp: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
    """Closed form of eq. 6 about a fixed ZMP (eq. 7 with c1 = x0 − p, c2 = v0/ω)."""
    c1, c2 = x0 - zmp, v0 / OMEGA
    ch, sh = math.cosh(OMEGA * t), math.sinh(OMEGA * t)
    return zmp + c1 * ch + c2 * sh, OMEGA * (c1 * sh + c2 * ch)


def test_capture_point_follows_the_pendulum_and_is_where_it_comes_to_rest():
    x0, v0, zmp = np.array([0.02, -0.01]), np.array([0.4, 0.15]), np.array([0.0, 0.0])
    xi0 = capture_point(x0, v0, OMEGA)
    for t in (0.1, 0.3, 0.6):
        x, v = lipm(x0, v0, zmp, t)
        np.testing.assert_allclose(capture_point(x, v, OMEGA), capture_point_after(xi0, zmp, OMEGA, t), atol=1e-12)
    # a ZMP on the capture point stops the COG over it: the pendulum's velocity decays as e^{−ωt}
    x, v = lipm(x0, v0, xi0, 3.0)
    np.testing.assert_allclose(x, xi0, atol=1e-4)
    np.testing.assert_allclose(v, 0.0, atol=1e-4)


def straight(side: str, x: float, y: float) -> Footstep:
    return Footstep(side, np.array([x, y, 0.0]), 0.0)


def test_the_landing_moves_by_the_capture_point_error_the_pendulum_has_at_touch_down():
    """Two pendulums over the same stance ZMP, the measured one pushed (Δẋ = 0.1 m/s ahead, 0.05 m/s left): the
    landing moves by the difference of their capture points at the touch-down, from the closed form."""
    stepper = CapturePointStepper(GAIT, NO_ANKLE, lateral_share=1.0)
    stance, nominal = straight("right", 0.0, -0.09), straight("left", 0.55, 0.09)
    zmp, t_left = stance.position[:2], 0.4
    x0, v_ref = np.array([-0.05, -0.03]), np.array([0.6, 0.1])
    v_meas = v_ref + np.array([0.1, 0.05])
    error = capture_point(x0, v_meas, OMEGA) - capture_point(x0, v_ref, OMEGA)
    adjustment = stepper.adjust(stance, nominal, error, t_left)
    x_m, v_m = lipm(x0, v_meas, zmp, t_left)
    x_r, v_r = lipm(x0, v_ref, zmp, t_left)
    expected = capture_point(x_m, v_m, OMEGA) - capture_point(x_r, v_r, OMEGA)
    np.testing.assert_allclose(adjustment.offset, expected, atol=1e-12)
    np.testing.assert_allclose(adjustment.landing, nominal.position[:2] + expected, atol=1e-12)
    assert adjustment.clamped == ()


def test_an_error_within_the_ankles_capacity_moves_no_foot_and_one_beyond_grows_from_the_soles_edge():
    limits = StepLimits(min_forward=-1.0, max_forward=2.0, min_width=0.01, max_width=2.0, ankle_capacity=(0.05, 0.03))
    stepper = CapturePointStepper(GAIT, limits, lateral_share=1.0)
    stance, nominal = straight("right", 0.0, -0.09), straight("left", 0.55, 0.09)
    held = stepper.adjust(stance, nominal, np.array([0.049, 0.029]), 0.5)
    np.testing.assert_allclose(held.offset, 0.0)
    beyond = stepper.adjust(stance, nominal, np.array([0.06, 0.04]), 0.5)
    growth = math.exp(OMEGA * 0.5)
    np.testing.assert_allclose(beyond.offset, [0.05 + 0.01 * growth, 0.03 + 0.01 * growth], atol=1e-12)


@pytest.mark.parametrize("stance_side", ["left", "right"])
def test_a_landing_answers_the_lateral_share_of_the_error_across_the_sole_and_all_of_it_along(stance_side):
    """The default answers half the error across the stance sole (the ankles' capacity and the growth then apply
    to that half) and all of it along the sole; a share of 1 answers the whole error, and one outside [0, 1] is
    refused."""
    s = 1.0 if stance_side == "left" else -1.0
    stance = straight(stance_side, 0.0, s * 0.09)
    nominal = straight("right" if stance_side == "left" else "left", 0.55, -s * 0.09)
    reach = StepLimits(min_forward=-1.0, max_forward=2.0, min_width=0.01, max_width=2.0)  # the default capacity
    error, t_left = np.array([0.2, -s * 0.2]), 0.3  # ahead and away from the stance side
    growth = math.exp(OMEGA * t_left)
    forward_c, lateral_c = reach.ankle_capacity
    default = CapturePointStepper(GAIT, reach).adjust(stance, nominal, error, t_left)
    assert default.clamped == ()
    assert CapturePointStepper(GAIT).lateral_share == LATERAL_SHARE == 0.5
    np.testing.assert_allclose(
        default.offset,
        [forward_c + (0.2 - forward_c) * growth, -s * (lateral_c + (LATERAL_SHARE * 0.2 - lateral_c) * growth)],
        atol=1e-12,
    )
    whole = CapturePointStepper(GAIT, reach, lateral_share=1.0).adjust(stance, nominal, error, t_left)
    assert whole.offset[0] == default.offset[0]
    assert -s * whole.offset[1] == pytest.approx(lateral_c + (0.2 - lateral_c) * growth)
    with pytest.raises(ValueError, match="lateral_share"):
        CapturePointStepper(GAIT, lateral_share=1.5)


def test_reach_limits_clamp_and_name_the_limit():
    limits = StepLimits.for_gait(GAIT)
    stepper = CapturePointStepper(GAIT, limits)
    stance, nominal = straight("right", 1.0, -0.09), straight("left", 1.55, 0.09)
    far = stepper.adjust(stance, nominal, np.array([0.5, 0.5]), 0.3)  # ahead and out to the left
    assert set(far.clamped) == {"max_forward", "max_width"}
    np.testing.assert_allclose(far.landing, [1.0 + limits.max_forward, -0.09 + limits.max_width])
    back = stepper.adjust(stance, nominal, np.array([-0.9, 0.0]), 0.3)
    assert back.clamped == ("min_forward",)
    assert back.landing[0] == pytest.approx(1.0 + limits.min_forward)


@pytest.mark.parametrize("stance_side", ["left", "right"])
def test_a_push_towards_the_stance_side_never_crosses_the_legs(stance_side):
    """Pushed towards the stance foot, the swing foot would have to land beyond it: it lands at the gait's width
    (the legs clear of each other), on its own side; the step after takes the rest."""
    s = 1.0 if stance_side == "left" else -1.0
    stance = straight(stance_side, 0.0, s * 0.09)
    nominal = straight("right" if stance_side == "left" else "left", 0.55, -s * 0.09)
    stepper = CapturePointStepper(GAIT)
    push = np.array([0.0, s * 0.4])  # towards the stance side
    adjustment = stepper.adjust(stance, nominal, push, 0.5)
    assert adjustment.clamped == ("min_width",)
    assert -s * (adjustment.landing[1] - stance.position[1]) == pytest.approx(GAIT.step_width)
    away = stepper.adjust(stance, nominal, -push, 0.5)
    assert -s * (away.landing[1] - stance.position[1]) > GAIT.step_width + 0.05  # the other way it steps out


def test_limits_in_the_stance_soles_frame_on_a_turned_stance():
    yaw = 0.5
    stance = Footstep("left", np.array([0.0, 0.0, 0.0]), yaw)
    heading, lateral = stance.heading_axis(), stance.lateral_axis()
    nominal = Footstep("right", np.r_[0.5 * heading - 0.18 * lateral, 0.0], yaw)
    adjustment = CapturePointStepper(GAIT).adjust(stance, nominal, 0.6 * lateral, 0.5)  # towards the stance side
    rel = adjustment.landing - stance.position[:2]
    assert float(-lateral @ rel) == pytest.approx(GAIT.step_width)
    assert float(heading @ rel) == pytest.approx(0.5)


def test_the_same_inputs_give_the_same_landing():
    stance, nominal = straight("right", 0.0, -0.09), straight("left", 0.55, 0.09)
    error = np.array([0.07, -0.05])
    a = CapturePointStepper(GAIT).adjust(stance, nominal, error, 0.37)
    b = CapturePointStepper(GAIT).adjust(stance, nominal, error.copy(), 0.37)
    assert a.landing.tobytes() == b.landing.tobytes() and a.clamped == b.clamped


def test_the_reach_limits_are_reachable_for_the_inverse_kinematics():
    """The longest step and the widest stance of StepLimits.for_gait, walked as a gait, need no joint clamped
    (joint limits, eq. 1) and leave no task residual."""
    from host_controller.inverse_kinematics import InverseKinematics

    limits = StepLimits.for_gait(GAIT)
    ik = InverseKinematics()
    for length, width in ((limits.max_forward, GAIT.step_width), (GAIT.step_length, limits.max_width)):
        gait = GaitParameters(step_length=length, speed=length / GAIT.step_duration, step_width=width, n_steps=2)
        gen = ReferenceGenerator(gait)
        ik.stand(gait)
        for t in np.arange(0.0, gen.end_time, 0.01):
            solution = ik.solve_reference(gen.sample(t), dt=0.01)
            assert not solution.clamped and solution.residual < 1e-4, (length, width, t, solution.clamped)


def test_a_moved_landing_replans_a_continuous_reference_equal_to_a_fresh_plan_after_it():
    """move_landing in the middle of a swing: the reference (COG, both soles) stays continuous over the whole walk,
    the swing foot lands on the new footstep, and once the next single support (which starts where the kept COG
    of this one arrives) is over, the COG is the one a fresh generator plans from the new footsteps (eq. 6–7)."""
    gait = GaitParameters(n_steps=6)
    gen = ReferenceGenerator(gait)
    i = 2
    t = gen.single_support_start(i) + 0.2
    landing = gen.plan.footsteps[i + 2].position[:2] + np.array([-0.05, 0.08])
    gen.move_landing(t, landing)
    previous, worst = None, 0.0
    for tt in np.arange(0.0, gen.end_time, 0.002):
        r = gen.sample(tt)
        now = np.concatenate([r.cog_position, r.left_foot.position, r.right_foot.position])
        if previous is not None:
            worst = max(worst, float(np.abs(now - previous).max()))
        previous = now
    assert worst < 0.006  # the undisturbed walk's largest change per 2 ms is 5.6 mm
    touch_down = gen.sample(gen.single_support_end(i))
    foot = touch_down.left_foot if gen.plan.footsteps[i + 2].side == "left" else touch_down.right_foot
    np.testing.assert_allclose(foot.position[:2], landing, atol=1e-9)
    fresh = ReferenceGenerator(gait, plan=gen.plan)
    for tt in np.arange(gen.single_support_end(i + 1), gen.end_time, 0.01):
        np.testing.assert_allclose(gen.sample(tt).cog_position, fresh.sample(tt).cog_position, atol=1e-3)


def test_the_tilt_estimate_sees_a_lean_and_a_tilting_rate_but_not_a_constant_sensor_offset():
    est = TiltCapturePointEstimate(GAIT.z_cog, 0.002, bias_time_s=2.0)
    for _ in range(3000):  # 6 s at a constant 0.05 rad offset of the filter: learnt as bias
        est.update(np.array([0.05, -0.05, 0.0]), np.zeros(3))
    np.testing.assert_allclose(est.error, 0.0, atol=2e-3)
    error = est.update(np.array([0.05, -0.05 + 0.02, 0.0]), np.array([0.0, 0.3, 0.0]))  # pitched forward, tilting on
    assert error[0] == pytest.approx(GAIT.z_cog * (0.02 + 0.3 / OMEGA), rel=0.05)
    assert abs(error[1]) < 0.005
    left = TiltCapturePointEstimate(GAIT.z_cog, 0.002)
    left.update(np.zeros(3), np.zeros(3))
    assert left.update(np.array([-0.02, 0.0, 0.0]), np.array([-0.2, 0.0, 0.0]))[1] > 0.0  # rolled left: +y


def test_the_region_holds_the_nominal_landing_of_a_closing_step():
    """The last step closes the feet side by side (length 0 < min_forward): unpushed it stays where it is."""
    stance, closing = straight("right", 3.3, -0.09), straight("left", 3.3, 0.09)
    adjustment = CapturePointStepper(GAIT).adjust(stance, closing, np.zeros(2), 0.4)
    np.testing.assert_allclose(adjustment.offset, 0.0)
    assert adjustment.clamped == ()


def test_the_closing_step_answers_the_error_across_the_sole_and_not_along_it():
    """Pushed ahead and to the swing side beyond both capacities: the closing landing moves across as any landing
    does, but not along the walking direction; the same error moves an ordinary landing along it too."""
    stance, closing = straight("right", 3.3, -0.09), straight("left", 3.3, 0.09)
    stepper, error, t_left = CapturePointStepper(GAIT), np.array([0.15, 0.2]), 0.3
    closed = stepper.adjust(stance, closing, error, t_left, closing=True)
    moved = stepper.adjust(stance, closing, error, t_left)
    assert closed.offset[0] == 0.0 and closed.error_at_landing[0] == 0.0
    assert closed.offset[1] == moved.offset[1] > 0.0
    assert moved.offset[0] > 0.0


def test_a_lean_towards_the_swing_side_lowers_the_swing_foot_and_the_other_way_does_not():
    est = TiltCapturePointEstimate(GAIT.z_cog, 0.002)
    est.update(np.zeros(3), np.zeros(3))
    est.update(np.array([-0.03, 0.0, 0.0]), np.zeros(3))  # rolled to the left (+y), 0.03 rad
    stance = straight("right", 0.0, -0.09)
    assert est.swing_drop(stance, np.array([0.2, 0.09])) == pytest.approx(0.03 * 0.18, rel=0.01)  # left swing foot
    assert est.swing_drop(straight("left", 0.0, 0.09), np.array([0.2, -0.09])) < 0.0  # the right one is lifted


def test_a_deferred_re_plan_gives_the_same_reference_one_single_support_per_step():
    """move_landing(defer=True) then replan_step once per host cycle: each step re-plans one single support, and the
    reference is bit for bit the one of the re-plan done at once; sampling past the moved single support finishes
    what is left first."""
    gait = GaitParameters(n_steps=8)
    now, later, lazy = ReferenceGenerator(gait), ReferenceGenerator(gait), ReferenceGenerator(gait)
    i = 3
    t = now.single_support_start(i) + 0.25
    landing = now.plan.footsteps[i + 2].position[:2] + np.array([-0.04, 0.06])
    now.move_landing(t, landing)
    later.move_landing(t, landing, defer=True)
    lazy.move_landing(t, landing, defer=True)
    steps = 0
    while later.replan_step():
        steps += 1
    assert 2 <= steps <= 5  # until the change has died out, not all the remaining single supports
    for tt in np.arange(0.0, now.end_time, 0.01):
        a, b, c = now.sample(tt), later.sample(tt), lazy.sample(tt)
        for r in (b, c):
            assert r.cog_position.tobytes() == a.cog_position.tobytes()
            assert r.left_foot.position.tobytes() == a.left_foot.position.tobytes()
            assert r.right_foot.position.tobytes() == a.right_foot.position.tobytes()


@pytest.mark.parametrize("defer", [False, True], ids=["at-once", "deferred"])
def test_an_early_touch_down_lands_where_the_foot_is_and_every_later_phase_keeps_its_time(defer: bool):
    """touch_down late in a swing: the swing foot comes to rest on the measured spot within the settle time; every
    later footstep moves by the same offset; the single support ends then and the double support after it is
    longer by the time saved, so every later phase and the end keep their times; the COG stays continuous, and
    the next single support starts where that longer double support arrives (eq. 7 re-planned from it)."""
    gait = GaitParameters(n_steps=6)
    gen, nominal = ReferenceGenerator(gait), ReferenceGenerator(gait)
    i = 2
    t = gen.single_support_end(i) - 0.2
    planned = gen.plan.footsteps[i + 2].position
    spot = planned[:2] + np.array([-0.25, 0.03])  # 0.25 m short, 3 cm out
    offset = gen.touch_down(t, spot, 0.01, defer=defer)
    np.testing.assert_allclose(offset, [-0.25, 0.03], atol=1e-12)
    assert gen.single_support_end(i) == pytest.approx(t + 0.01, abs=1e-12)
    foot = (
        gen.sample(t + 0.01).left_foot if gen.plan.footsteps[i + 2].side == "left" else gen.sample(t + 0.01).right_foot
    )
    np.testing.assert_allclose(foot.position, [*spot, planned[2]], atol=1e-12)
    np.testing.assert_allclose(foot.velocity, 0.0, atol=1e-9)
    for j, (moved, before) in enumerate(zip(gen.plan.footsteps, nominal.plan.footsteps, strict=True)):
        np.testing.assert_allclose(
            moved.position[:2] - before.position[:2], [-0.25, 0.03] if j >= i + 2 else 0.0, atol=1e-12
        )
    assert gen.end_time == nominal.end_time
    for j in range(i + 1, len(gen.plan) - 2):
        assert gen.single_support_start(j) == nominal.single_support_start(j)
    k = gen.sample(t + 0.02)
    assert k.support.name == "DOUBLE" and k.phase_duration == pytest.approx(gait.double_support_time + 0.19)
    previous, worst = None, 0.0
    for tt in np.arange(0.0, gen.end_time, 0.002):
        r = gen.sample(tt)
        if tt < t:  # up to the touch-down: the plan as it was
            assert r.cog_position.tobytes() == nominal.sample(tt).cog_position.tobytes()
        if previous is not None:
            worst = max(worst, float(np.abs(r.cog_position - previous).max()))
        previous = r.cog_position
    assert worst < 0.003  # 2 ms at up to 1.5 m/s: no jump
    end, start = gen.sample(t + 0.01), gen.sample(gen.single_support_start(i + 1))
    arrival = end.cog_position[:2] + 0.5 * (gait.double_support_time + 0.19) * (
        end.cog_velocity[:2] + start.cog_velocity[:2]
    )
    np.testing.assert_allclose(start.cog_position[:2], arrival, rtol=0, atol=1e-12)


def test_a_touch_down_is_refused_outside_a_single_support_or_after_the_planned_one():
    gen = ReferenceGenerator(GaitParameters(n_steps=4))
    with pytest.raises(ValueError, match="no single support"):
        gen.touch_down(gen.single_support_start(1) - 0.01, (0.0, 0.0), 0.01)
    with pytest.raises(ValueError, match="not before the planned one"):
        gen.touch_down(gen.single_support_end(1) - 0.005, (0.0, 0.0), 0.01)
