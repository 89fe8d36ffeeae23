"""The impedance walk takes a swing foot that meets the ground early (impedance_walk._take_early_touch_down): with
the foot's F/T sensor loaded after the swing's apex and well before the planned touch-down, the foot lands where
the encoders say it is, and not otherwise."""

from __future__ import annotations

import numpy as np
import pytest

from canbus.matrix import CommunicationMatrix
from host_controller.gait_parameters import GaitParameters
from host_controller.impedance_walk import (
    TOUCH_DOWN_EARLY_S,
    TOUCH_DOWN_FZ,
    TOUCH_DOWN_SETTLE_S,
    ImpedanceWalkController,
)
from host_controller.robot_state import RobotState

SINGLE = 1  # the second single support: stance on footsteps[2], the swing foot lands on footsteps[3]
CYCLE_NS = 2_000_000


@pytest.fixture(scope="module")
def matrix() -> CommunicationMatrix:
    return CommunicationMatrix.load()


def _walking(matrix: CommunicationMatrix, share: float) -> tuple[ImpedanceWalkController, RobotState, int]:
    """A controller ``share`` into single support SINGLE, with encoders where its last setpoints put the joints,
    both F/T sensors unloaded but the stance foot's; and the next cycle's time [ns]."""
    controller = ImpedanceWalkController(GaitParameters(n_steps=4, step_adjustment=True))
    state = RobotState(matrix)
    controller.start(0, state)
    ref = controller.reference
    t0, t1 = ref.single_support_start(SINGLE), ref.single_support_end(SINGLE)
    t_ns = round((controller.settle_s + t0 + share * (t1 - t0)) * 1e9 / CYCLE_NS) * CYCLE_NS
    stance = "l" if ref.plan.footsteps[SINGLE + 1].side == "left" else "r"
    state.feet[stance].force[2] = 392.0
    state.q[:] = controller.setpoints(t_ns, state).position
    return controller, state, t_ns + CYCLE_NS


def _swing(controller: ImpedanceWalkController) -> str:
    return "l" if controller.reference.plan.footsteps[SINGLE + 2].side == "left" else "r"


def test_a_loaded_swing_foot_late_in_the_swing_lands_where_the_encoders_put_it(matrix):
    controller, state, t_ns = _walking(matrix, 0.75)
    ref = controller.reference
    planned_end = ref.single_support_end(SINGLE)
    before = [s.position.copy() for s in ref.plan.footsteps]
    nominal_before = [s.position.copy() for s in controller.nominal_plan.footsteps]
    where = ref.sample((t_ns - CYCLE_NS) / 1e9 - controller.settle_s)  # the reference the encoders followed
    foot = where.left_foot if _swing(controller) == "l" else where.right_foot
    state.feet[_swing(controller)].force[2] = TOUCH_DOWN_FZ + 50.0
    controller.setpoints(t_ns, state)
    assert controller.early_touch_downs == 1
    t = t_ns / 1e9 - controller.settle_s
    assert ref.single_support_end(SINGLE) == pytest.approx(t + TOUCH_DOWN_SETTLE_S, abs=1e-9)
    assert ref.single_support_end(SINGLE) < planned_end - 0.1
    landing = ref.plan.footsteps[SINGLE + 2].position
    np.testing.assert_allclose(landing[:2], foot.position[:2], atol=2e-3)  # the IK's own solution, to its tolerance
    offset = landing[:2] - before[SINGLE + 2][:2]
    assert np.linalg.norm(offset) > 0.05  # short of the planned landing
    for j, step in enumerate(ref.plan.footsteps):  # the later footsteps move with it, the earlier stay
        np.testing.assert_allclose(step.position[:2] - before[j][:2], offset if j >= SINGLE + 2 else 0.0, atol=1e-12)
    for j, step in enumerate(controller.nominal_plan.footsteps):
        np.testing.assert_allclose(step.position[:2] - nominal_before[j][:2], offset if j > SINGLE + 2 else 0.0)


@pytest.mark.parametrize(
    ("share", "fz", "why"),
    [
        (0.75, TOUCH_DOWN_FZ - 10.0, "a load below the threshold"),
        (0.4, TOUCH_DOWN_FZ + 50.0, "before the apex: the foot leaving the ground"),
        (None, TOUCH_DOWN_FZ + 50.0, "within TOUCH_DOWN_EARLY_S of the planned touch-down"),
    ],
)
def test_no_touch_down_is_taken_for(matrix, share, fz, why):
    if share is None:  # just inside the last TOUCH_DOWN_EARLY_S
        ref = ImpedanceWalkController(GaitParameters(n_steps=4)).reference
        t0, t1 = ref.single_support_start(SINGLE), ref.single_support_end(SINGLE)
        share = 1.0 - (TOUCH_DOWN_EARLY_S - 0.004) / (t1 - t0)
    controller, state, t_ns = _walking(matrix, share)
    planned_end = controller.reference.single_support_end(SINGLE)
    state.feet[_swing(controller)].force[2] = fz
    controller.setpoints(t_ns, state)
    assert controller.early_touch_downs == 0, why
    assert controller.reference.single_support_end(SINGLE) == planned_end
