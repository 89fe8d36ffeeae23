"""The heading hold (host_controller.heading, ``gait.heading_hold``): the gyro bias from the standing phase, the
slip of the heading against the reference, the footsteps turned about a landing, and the walk controller turning
them at the start of a single support by what the robot has lost."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bench.runner import scenario as scenarios
from canbus.matrix import CommunicationMatrix
from host_controller.footstep_plan import plan_footsteps
from host_controller.gait_parameters import GaitParameters
from host_controller.heading import SLIP_TIME_CONSTANT_S, HeadingEstimate, wrapped
from host_controller.impedance_walk import HEADING_DEADBAND, HEADING_MAX_TURN, ImpedanceWalkController
from host_controller.reference_trajectory import ReferenceGenerator
from host_controller.robot_state import RobotState

CYCLE_S = 0.002
BIAS = math.radians(-0.4)  # rad/s


def test_the_bias_is_the_slope_of_the_yaw_while_standing_also_across_pi():
    estimate = HeadingEstimate(CYCLE_S)
    start = math.pi - 0.005  # the measured yaw wraps from +π to −π while standing (at t = 0.5 s)
    for k in range(500):
        t = 0.2 + k * CYCLE_S
        estimate.stand(t, wrapped(start + 0.01 * t))
    estimate.start_walking()
    assert estimate.bias == pytest.approx(0.01, rel=1e-9)


def test_the_slip_is_the_measured_yaw_less_the_bias_drift_and_the_reference():
    estimate = HeadingEstimate(CYCLE_S)
    for k in range(500):
        estimate.stand(k * CYCLE_S, BIAS * k * CYCLE_S)
    slip, reference = math.radians(2.0), 0.3
    for k in range(500, 500 + round(5 * SLIP_TIME_CONSTANT_S / CYCLE_S)):
        t = k * CYCLE_S
        estimate.walk(t, BIAS * t + reference + slip, reference)
    assert estimate.bias == pytest.approx(BIAS, rel=1e-9)
    assert estimate.slip == pytest.approx(slip, rel=0.01)  # five time constants of the low-pass


def test_turned_footsteps_keep_their_place_about_the_pivot_and_turn_their_yaw():
    plan = plan_footsteps(GaitParameters(n_steps=4))
    pivot, angle = plan.footsteps[2].position, math.radians(3.0)
    turned = plan.turned(3, pivot, angle)
    for before, after in zip(plan.footsteps[:3], turned.footsteps[:3], strict=True):
        assert after is before
    c, s = math.cos(angle), math.sin(angle)
    for before, after in zip(plan.footsteps[3:], turned.footsteps[3:], strict=True):
        d = before.position[:2] - pivot[:2]
        rotated = np.array([c * d[0] - s * d[1], s * d[0] + c * d[1]])
        np.testing.assert_allclose(after.position[:2], pivot[:2] + rotated)
        assert after.position[2] == before.position[2]
        assert after.yaw == pytest.approx(before.yaw + angle)


@pytest.mark.parametrize("defer", [False, True], ids=["at-once", "deferred"])
def test_turn_remaining_keeps_this_single_support_and_re_plans_the_walk_after_it(defer: bool):
    gait = GaitParameters(n_steps=6)
    turned, straight = ReferenceGenerator(gait), ReferenceGenerator(gait)
    i = 1
    t = turned.single_support_start(i) + 0.01
    turned.turn_remaining(t, math.radians(5.0), defer=defer)
    end = turned.single_support_end(i)
    for tt in np.arange(0.0, end, 0.01):  # up to the landing: the reference as it was
        assert turned.sample(tt).cog_position.tobytes() == straight.sample(tt).cog_position.tobytes()
    later = turned.sample(turned.single_support_start(i + 1) + 0.2)
    swing = later.left_foot if turned.plan.footsteps[i + 3].side == "left" else later.right_foot
    assert 0.0 < swing.yaw < math.radians(5.0)  # the next swing foot turns towards the new heading
    previous, worst = None, 0.0
    for tt in np.arange(0.0, turned.end_time, 0.002):
        cog = turned.sample(tt).cog_position
        if previous is not None:
            worst = max(worst, float(np.abs(cog - previous).max()))
        previous = cog
    assert worst < 0.003  # no jump
    final = turned.sample(turned.end_time).cog_position[:2] - turned.plan.footsteps[i + 2].position[:2]
    unturned = straight.sample(straight.end_time).cog_position[:2] - straight.plan.footsteps[i + 2].position[:2]
    assert math.atan2(final[1], final[0]) - math.atan2(unturned[1], unturned[0]) == pytest.approx(
        math.radians(5.0), abs=math.radians(0.2)
    )


def _walk_with_slip(slip: float) -> ImpedanceWalkController:
    """A controller fed a yaw that drifts by BIAS while it stands (the blend into the standing pose, the start
    shift) and is off the reference by ``slip`` [rad] from the first single support on, until shortly after the
    second single support begins."""
    controller = ImpedanceWalkController(GaitParameters(n_steps=4, step_adjustment=True, heading_hold=True))
    state = RobotState(CommunicationMatrix.load())
    controller.start(0, state)
    walking = controller.settle_s + controller.reference.single_support_start(0)
    end = controller.settle_s + controller.reference.single_support_start(1) + 0.01
    for k in range(round(end / CYCLE_S)):
        t = k * CYCLE_S
        state.orientation[2] = BIAS * t + (slip if t >= walking else 0.0)
        controller.setpoints(k * round(CYCLE_S * 1e9), state)
    return controller


def test_the_walk_controller_turns_the_later_footsteps_against_the_slip_by_at_most_its_limit():
    controller = _walk_with_slip(math.radians(3.0))
    assert controller.heading.bias == pytest.approx(BIAS, rel=1e-6)
    assert controller.heading_turned == -HEADING_MAX_TURN
    steps, nominal = controller.reference.plan.footsteps, plan_footsteps(controller.gait).footsteps
    # at the first single support the robot had not slipped yet; at the second, the footsteps after its landing
    assert [s.yaw for s in steps[:4]] == [s.yaw for s in nominal[:4]]
    assert all(s.yaw == pytest.approx(-HEADING_MAX_TURN) for s in steps[4:])
    assert controller.nominal_plan.footsteps[4].yaw == pytest.approx(-HEADING_MAX_TURN)


def test_a_slip_inside_the_deadband_turns_nothing():
    controller = _walk_with_slip(0.5 * HEADING_DEADBAND)
    assert controller.heading_turned == 0.0
    assert all(s.yaw == 0.0 for s in controller.reference.plan.footsteps)


def test_the_heading_hold_needs_the_step_adjustment(tmp_path):
    with pytest.raises(ValueError, match="heading_hold"):
        GaitParameters(heading_hold=True)
    path = tmp_path / "hold.toml"
    path.write_text('name = "hold"\nduration = 1.0\n[gait]\nheading_hold = true\n')
    with pytest.raises(scenarios.ScenarioError, match=r"hold.toml: gait.heading_hold: true needs gait.step_adjustment"):
        scenarios.load(str(path))
