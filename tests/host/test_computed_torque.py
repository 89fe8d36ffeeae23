"""Computed torque (eq. 8–14) on the host's model: without an active limit the torques produce the commanded
task acceleration; with one, the foot torque sits at its eq. 4 limit and that COG coordinate is given up."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from host_controller.computed_torque import ComputedTorque, reference_task_acceleration, support_feet
from host_controller.gait_parameters import GaitParameters
from host_controller.inverse_kinematics import InverseKinematics
from host_controller.reference_trajectory import ReferenceGenerator, SupportPhase

DT = 0.002


@pytest.fixture(scope="module")
def states() -> dict[SupportPhase, tuple]:
    """One walking state (qpos, qvel, reference) per support phase, from the reference and the IK."""
    gait = GaitParameters(n_steps=4)
    gen, ik = ReferenceGenerator(gait), InverseKinematics()
    ik.stand(gait)
    found: dict[SupportPhase, tuple] = {}
    for t in np.arange(0.0, 2.2, DT):
        ref = gen.sample(t)
        sol = ik.solve_reference(ref, dt=DT)
        if t > 0.3 and ref.phase_time > 0.05 and ref.support not in found:
            found[ref.support] = (sol.qpos, sol.qvel, ref)
    return found


@pytest.fixture(scope="module")
def controller() -> ComputedTorque:
    return ComputedTorque()


def _second_difference(ct: ComputedTorque, qpos, qvel, qacc, h: float = 1e-4) -> np.ndarray:
    """COG and both sole positions' acceleration by a central difference of the motion q(±h) (independent of
    the Jacobians the controller used): rows COG (3), sole_l (3), sole_r (3)."""
    m, d, r = ct.model, mujoco.MjData(ct.model), ct.robot
    out = []
    for sign in (1.0, 0.0, -1.0):
        d.qpos[:] = qpos
        mujoco.mj_integratePos(m, d.qpos, sign * h * qvel + 0.5 * (sign * h) ** 2 * qacc, 1.0)
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        out.append(np.concatenate((d.subtree_com[r.root_body], *(d.site_xpos[s] for s in r.sole_sites))))
    return (out[0] - 2 * out[1] + out[2]) / (h * h)


@pytest.mark.parametrize("support", [SupportPhase.LEFT, SupportPhase.RIGHT, SupportPhase.DOUBLE])
def test_torques_reproduce_commanded_task_acceleration(states, controller, support) -> None:
    qpos, qvel, ref = states[support]
    acc = reference_task_acceleration(ref)
    acc[:3] += (0.2, -0.1, 0.3)  # a correction of eq. 9 on the COG
    res = controller.solve(qpos, qvel, support, acc)
    assert not res.limited.any()
    np.testing.assert_allclose(res.task_acceleration, acc, atol=1e-6)

    # The same model's inverse dynamics: the torques and support wrenches generate exactly this q̈.
    ct, m = controller, controller.model
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:], d.qacc[:] = qpos, qvel, res.qacc
    mujoco.mj_inverse(m, d)
    applied = np.zeros(m.nv)
    applied[ct.robot.dof_adr] = res.joint_torques
    for k in support_feet(support):
        jac = np.zeros((6, m.nv))
        mujoco.mj_jacSite(m, d, jac[:3], jac[3:], ct.robot.sole_sites[k])
        rot = d.site_xmat[ct.robot.sole_sites[k]].reshape(3, 3)
        applied += jac.T @ np.concatenate((rot @ res.sole_wrenches[k, :3], rot @ res.sole_wrenches[k, 3:]))
    free = np.setdiff1d(np.arange(m.nv), ct.hinge_dofs)
    np.testing.assert_allclose(d.qfrc_inverse[free], applied[free], atol=1e-6 * (1 + np.abs(applied).max()))
    np.testing.assert_allclose(res.qacc[ct.hinge_dofs], 0.0, atol=1e-9)

    # And the motion: COG acceleration as commanded, supporting soles at rest.
    fd = _second_difference(ct, qpos, qvel, res.qacc)
    np.testing.assert_allclose(fd[:3], acc[:3], atol=2e-3)
    for k in support_feet(support):
        np.testing.assert_allclose(fd[3 + 3 * k : 6 + 3 * k], 0.0, atol=2e-3)
    if support is not SupportPhase.DOUBLE:
        np.testing.assert_array_equal(res.sole_wrenches[1 - support_feet(support)[0]], 0.0)  # swing foot


@pytest.mark.parametrize(("axis", "torque"), [(1, 0), (0, 1)])
def test_limit_holds_foot_torque_and_gives_up_that_cog_coordinate(states, controller, axis, torque) -> None:
    """A lateral (axis y) COG acceleration needs T_x, a frontal one (axis x) T_y; asked far beyond eq. 4,
    the torque sits at ±0.5·F_z·l and only that COG coordinate misses its command."""
    qpos, qvel, ref = states[SupportPhase.LEFT]
    acc = reference_task_acceleration(ref)
    acc[axis] += 30.0
    res = controller.solve(qpos, qvel, SupportPhase.LEFT, acc)
    fz = res.sole_wrenches[0, 2]
    limit = 0.5 * fz * (controller.contact.width_y if torque == 0 else controller.contact.length_x)
    assert res.limited[0, torque] and not res.limited[0, 1 - torque]
    assert abs(res.foot_torques[0, torque]) == pytest.approx(limit, rel=1e-6)
    assert abs(res.task_acceleration[axis] - acc[axis]) > 5.0
    others = np.setdiff1d(np.arange(acc.size), [0, 1])
    np.testing.assert_allclose(res.task_acceleration[others], acc[others], atol=1e-6)
