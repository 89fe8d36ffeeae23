"""The multibody correction of the COG reference (host_controller/multibody_zmp.py) and the swing leg held against
the stance leg's deviation (InverseKinematics.hold_swing_sole)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from host_controller.gait_parameters import GaitParameters
from host_controller.inverse_kinematics import InverseKinematics
from host_controller.multibody_zmp import MultibodyCogCorrection, cog_correction, planned_zmp_offset
from host_controller.reference_trajectory import ReferenceGenerator, SupportPhase

DT = 0.002


def test_the_correction_solves_its_boundary_problem():
    """δx − δẍ/a² = −Δp on the grid (central differences), δx = 0 at both ends; a constant Δp far from the ends
    is met by δx = −Δp (the lumped-mass ZMP of a body held still is the body)."""
    a, n = 3.25, 3000
    rng = np.random.default_rng(1)
    offset = np.column_stack([np.full(n, 0.05), rng.uniform(-0.02, 0.02, n)])
    dx = cog_correction(offset, a, DT)
    assert np.all(dx[[0, -1]] == 0.0)
    acc = (dx[2:] - 2 * dx[1:-1] + dx[:-2]) / DT**2
    np.testing.assert_allclose(dx[1:-1] - acc / a**2, -offset[1:-1], atol=1e-9)
    assert dx[n // 2, 0] == pytest.approx(-0.05, abs=1e-5)  # e^{−a·3 s} from either end


@pytest.fixture(scope="module")
def fast() -> tuple[GaitParameters, ReferenceGenerator, MultibodyCogCorrection]:
    gait = GaitParameters(speed=1.0, step_length=0.55, n_steps=3, multibody_zmp=True)
    reference = ReferenceGenerator(gait)
    return gait, reference, MultibodyCogCorrection(reference, gait, DT)


def _single_support_range(reference: ReferenceGenerator, times: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """Largest |Δp| (x, y) in the middle 80 % of the regular single supports (not the first, not the last)."""
    i = 1
    t0, t1 = reference.single_support_start(i), reference.single_support_end(i)
    inside = (times > t0 + 0.1 * (t1 - t0)) & (times < t1 - 0.1 * (t1 - t0))
    return np.abs(offset[inside]).max(axis=0)


def test_at_one_metre_per_second_the_legs_move_the_zmp_past_the_sole_and_the_correction_takes_it_back(fast):
    """The planned motion's ZMP on the host's model leaves the lumped-mass ZMP of eq. 6–7 by more than the
    sole's half length could hold (0.12 m) in a single support at 1.0 m/s; after the correction by less than a
    third of that, with the body moving by about a centimetre."""
    gait, reference, correction = fast
    before = _single_support_range(reference, correction.times, correction.offset - correction.residual)
    assert before[0] > 0.12, before

    class Corrected:
        end_time = reference.end_time

        def sample(self, t):
            return correction.apply(reference.sample(t))

    times, after = planned_zmp_offset(Corrected(), gait, DT)
    left = _single_support_range(reference, times, after)
    assert left[0] < 0.04, left
    assert 0.005 < np.abs(correction.delta[:, 0]).max() < 0.02
    # the reference's ZMP (the ankles' planned torque) is unchanged; the COG moved, continuously
    t = reference.single_support_start(1) + 0.1
    raw, moved = reference.sample(t), correction.apply(reference.sample(t))
    assert np.array_equal(raw.zmp, moved.zmp)
    assert raw.support is moved.support is not SupportPhase.DOUBLE
    assert 0.0 < np.linalg.norm(moved.cog_position[:2] - raw.cog_position[:2]) < 0.02
    assert np.abs(np.diff(correction.delta, axis=0)).max() < 1e-3


def test_multibody_zmp_needs_a_fixed_footstep_plan():
    with pytest.raises(ValueError, match="fixed footstep plan"):
        GaitParameters(multibody_zmp=True, step_adjustment=True)


def test_the_swing_leg_cancels_a_turned_stance_joint():
    """A stance joint turned by δ on top of an IK solution moves the swing sole relative to the stance sole;
    with the swing leg's correction added the move is second order (δ = 1°: under 0.1 mm, 0.01°, against 6 mm
    uncorrected)."""
    gait = GaitParameters(speed=1.0, step_length=0.55)
    ik = InverseKinematics()
    ik.stand(gait)
    reference = ReferenceGenerator(gait)
    t = reference.single_support_start(2) + 0.3  # right foot on the ground, the left swinging ahead
    for k in np.arange(0.0, t, DT):
        solution = ik.solve_reference(reference.sample(float(k)), dt=DT)
    assert reference.sample(t).support is SupportPhase.RIGHT
    robot = ik.robot
    model, data = robot.model, mujoco.MjData(robot.model)
    stance, swing = robot.sole_sites[1], robot.sole_sites[0]

    def relative(qpos):
        data.qpos[:] = qpos
        mujoco.mj_kinematics(model, data)
        rs = data.site_xmat[stance].reshape(3, 3)
        return rs.T @ (data.site_xpos[swing] - data.site_xpos[stance]), rs.T @ data.site_xmat[swing].reshape(3, 3)

    p0, r0 = relative(solution.qpos)
    for joint in (10, 11, 8, 7):  # ankle pitch, ankle roll, hip pitch, hip roll of the right leg
        delta = np.radians(1.0)
        turned = solution.qpos.copy()
        turned[robot.qpos_adr[joint]] += delta
        p1, _ = relative(turned)
        assert np.linalg.norm(p1 - p0) > 0.003
        turned[robot.qpos_adr[:6]] += ik.hold_swing_sole(1, [(joint, delta)])
        p2, r2 = relative(turned)
        assert np.linalg.norm(p2 - p0) < 1e-4, joint
        angle = np.degrees(np.arccos(np.clip((np.trace(r0.T @ r2) - 1) / 2, -1, 1)))
        assert angle < 0.01, joint
