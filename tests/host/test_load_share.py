"""Foot force difference control (host_controller.load_share): in the double support the leg that carries less
than the reference ZMP asks of it is lengthened, in a single support the soles go back to the reference."""

from __future__ import annotations

import numpy as np
import pytest

from canbus.matrix import CommunicationMatrix
from host_controller.gait_parameters import GaitParameters
from host_controller.impedance_walk import ImpedanceWalkController
from host_controller.load_share import MAX_OFFSET, FootForceDifference, left_share
from host_controller.reference_trajectory import ReferenceGenerator, ReferenceState, SupportPhase
from host_controller.robot_state import RobotState

CYCLE_S = 0.002
WEIGHT = 392.0  # [N], the robot's


@pytest.fixture(scope="module")
def reference() -> ReferenceGenerator:
    return ReferenceGenerator(GaitParameters(n_steps=4))


def _sample(reference: ReferenceGenerator, support: SupportPhase) -> ReferenceState:
    """The reference in the middle of the first phase of ``support`` after the start shift."""
    t = reference.single_support_end(0) + 0.5 * GaitParameters().double_support_time
    if support is not SupportPhase.DOUBLE:
        t = 0.5 * (reference.single_support_start(1) + reference.single_support_end(1))
    ref = reference.sample(t)
    assert ref.support is support if support is SupportPhase.DOUBLE else ref.support is not SupportPhase.DOUBLE
    return ref


def _asked_of_left(ref: ReferenceState) -> float:
    return left_share(ref.zmp, ref.left_foot.position[:2], ref.right_foot.position[:2]) * WEIGHT


def test_the_share_is_the_zmp_s_place_between_the_soles():
    left, right = np.array([0.3, 0.09]), np.array([0.0, -0.09])
    assert left_share(left, left, right) == 1.0
    assert left_share(right, left, right) == 0.0
    assert left_share(np.array([0.15, 0.0]), left, right) == pytest.approx(0.5)
    assert left_share(np.array([0.15 - 0.018, 0.03]), left, right) == pytest.approx(0.5)  # off the line: projected
    assert left_share(np.array([0.075, -0.045]), left, right) == pytest.approx(0.25)
    assert left_share(np.array([1.0, 1.0]), left, right) == 1.0  # beyond the left sole: all of it
    assert left_share(left, left, left) == 0.5  # no line between the soles


def test_the_leg_that_carries_less_than_asked_is_lengthened_and_the_other_shortened(reference):
    ref = _sample(reference, SupportPhase.DOUBLE)
    asked = _asked_of_left(ref)
    control = FootForceDifference(CYCLE_S)
    out = control.apply(ref, asked - 50.0, WEIGHT - asked + 50.0)  # the left foot carries 50 N too little
    d = control.offset
    assert d == pytest.approx(CYCLE_S * control.gain * 100.0)
    assert out.left_foot.position[2] == pytest.approx(ref.left_foot.position[2] - 0.5 * d)
    assert out.right_foot.position[2] == pytest.approx(ref.right_foot.position[2] + 0.5 * d)
    assert np.array_equal(out.left_foot.position[:2], ref.left_foot.position[:2])
    control.apply(ref, asked + 50.0, WEIGHT - asked - 50.0)  # now 50 N too much: back towards the other way
    assert control.offset < d


def test_the_offset_stays_where_the_forces_follow_the_reference(reference):
    ref = _sample(reference, SupportPhase.DOUBLE)
    asked = _asked_of_left(ref)
    control = FootForceDifference(CYCLE_S)
    for _ in range(100):
        out = control.apply(ref, asked, WEIGHT - asked)
    assert abs(control.offset) < 1e-15
    assert out.left_foot.position[2] == pytest.approx(ref.left_foot.position[2], abs=1e-15)


def test_the_offset_is_bounded_and_goes_back_to_zero_in_single_support(reference):
    double, single = _sample(reference, SupportPhase.DOUBLE), _sample(reference, SupportPhase.LEFT)
    control = FootForceDifference(CYCLE_S)
    for _ in range(2000):  # 4 s of a left foot off the ground
        control.apply(double, 0.0, WEIGHT)
    assert control.offset == MAX_OFFSET
    for _ in range(round(5 * control.single_support_s / CYCLE_S)):  # five time constants
        control.apply(single, WEIGHT, 0.0)
    assert 0.0 < control.offset < 0.01 * MAX_OFFSET
    for _ in range(round(20 * control.single_support_s / CYCLE_S)):
        out = control.apply(single, WEIGHT, 0.0)
    assert control.offset == 0.0
    assert out is single


def test_no_load_on_either_foot_drives_nothing(reference):
    control = FootForceDifference(CYCLE_S)
    control.apply(_sample(reference, SupportPhase.DOUBLE), 10.0, 20.0)
    assert control.offset == 0.0


@pytest.mark.parametrize("adjustment", [True, False])
def test_the_walk_controller_balances_the_load_with_the_step_adjustment_only(reference, adjustment):
    controller = ImpedanceWalkController(GaitParameters(n_steps=4, step_adjustment=adjustment))
    state = RobotState(CommunicationMatrix.load())
    controller.start(0, state)
    t = _sample(reference, SupportPhase.DOUBLE).t
    state.feet["r"].force[2] = WEIGHT  # all of it on the right foot
    for k in range(10):
        controller.setpoints(round((controller.settle_s + t) * 1e9) + k * 2_000_000, state)
    if adjustment:
        assert controller.load_share.offset > 0.0  # the left sole lowered, the right one raised
        ref = controller.last_reference
        planned = controller.reference.sample(ref.t)
        assert ref.left_foot.position[2] < planned.left_foot.position[2]
    else:
        assert controller.load_share.offset == 0.0
