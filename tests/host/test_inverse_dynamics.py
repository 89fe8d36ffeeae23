import mujoco
import numpy as np
import pytest

from host_controller.gait_parameters import GaitParameters
from host_controller.inverse_dynamics import InverseDynamics
from host_controller.inverse_kinematics import InverseKinematics
from host_controller.robot_model import JOINT_NAMES, RobotModel

KNEE = JOINT_NAMES.index("knee_l")


@pytest.fixture(scope="module")
def dynamics() -> InverseDynamics:
    return InverseDynamics()


@pytest.fixture(scope="module")
def stand_qpos() -> np.ndarray:
    return InverseKinematics().stand(GaitParameters()).qpos


def _forward_acceleration(dyn: InverseDynamics, qpos, qvel, tau, wrenches, feet, inverse) -> np.ndarray:
    """Forward dynamics of the same model (contacts off) with τ on the joints and the sole wrenches applied:
    an independent check that the feed-forward produces the motion it was computed for. The passive sole
    hinges (held at rest by the inverse dynamics) get what holds them there (the deflected contact springs)."""
    m = dyn.model
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = qpos, qvel
    mujoco.mj_forward(m, d)
    applied = np.zeros(m.nv)
    applied[dyn.robot.dof_adr] = tau
    for k in feet:
        site = dyn.robot.sole_sites[k]
        jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        mujoco.mj_jacSite(m, d, jp, jr, site)
        applied += jp.T @ wrenches[k, :3] + jr.T @ wrenches[k, 3:]
    robot = dyn.robot
    driven = np.concatenate((np.arange(robot.base_dof_adr, robot.base_dof_adr + 6), robot.dof_adr))
    hinges = np.setdiff1d(np.arange(m.nv), driven)
    applied[hinges] = inverse[hinges]
    d.qfrc_applied[:] = applied
    mujoco.mj_forward(m, d)
    return d.qacc.copy()


def test_standing_weight_is_shared_and_knees_extend(dynamics: InverseDynamics, stand_qpos: np.ndarray) -> None:
    nv = dynamics.model.nv
    tau = dynamics.torques(stand_qpos, np.zeros(nv), np.zeros(nv), True, True)
    weight = dynamics.robot.mass * 9.81
    np.testing.assert_allclose(dynamics.sole_wrenches[:, 2], [weight / 2, weight / 2], rtol=1e-6)
    # Flexion is positive knee (docs/conventions.md): gravity flexes the bent knees, the drives extend them.
    assert tau[KNEE] < -10.0
    np.testing.assert_allclose(tau[KNEE], tau[JOINT_NAMES.index("knee_r")], rtol=1e-6)


@pytest.mark.parametrize("feet", [(0,), (1,), (0, 1)])
def test_torques_reproduce_the_acceleration(dynamics: InverseDynamics, stand_qpos: np.ndarray, feet) -> None:
    rng = np.random.default_rng(len(feet) + feet[0])
    robot: RobotModel = dynamics.robot
    qpos = stand_qpos.copy()
    qpos[robot.qpos_adr] += rng.uniform(-0.1, 0.1, len(JOINT_NAMES))
    nv = dynamics.model.nv
    qvel, qacc = np.zeros(nv), np.zeros(nv)
    moving = np.concatenate((np.arange(robot.base_dof_adr, robot.base_dof_adr + 6), robot.dof_adr))
    qvel[moving] = rng.uniform(-0.5, 0.5, moving.size)
    qacc[moving] = rng.uniform(-2.0, 2.0, moving.size)
    tau = dynamics.torques(qpos, qvel, qacc, 0 in feet, 1 in feet)
    hinges = dynamics.data.qfrc_inverse.copy()
    result = _forward_acceleration(dynamics, qpos, qvel, tau, dynamics.sole_wrenches.copy(), feet, hinges)
    np.testing.assert_allclose(result[moving], qacc[moving], atol=1e-6)
