"""The host's floating-base estimate (for computed torque): from the joint angles, the gyros and the planned
soles it gives back the configuration and velocity of a known state of its own model."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from canbus.matrix import CommunicationMatrix
from host_controller.computed_torque import load_share
from host_controller.floating_base import FloatingBaseEstimate
from host_controller.gait_parameters import GaitParameters
from host_controller.inverse_kinematics import InverseKinematics
from host_controller.joint_disturbance_observer import JointDisturbanceObserver
from host_controller.reference_trajectory import ReferenceGenerator, SupportPhase
from host_controller.robot_model import RobotModel
from host_controller.robot_state import RobotState

DT = 0.002


def _walking_state(support: SupportPhase):
    """A state of the reference walk in ``support`` (qpos, qvel from the IK) and its reference."""
    gait = GaitParameters(n_steps=4)
    gen, ik = ReferenceGenerator(gait), InverseKinematics()
    ik.stand(gait)
    for t in np.arange(0.0, 3.0, DT):
        ref = gen.sample(t)
        sol = ik.solve_reference(ref, dt=DT)
        if t > 0.5 and ref.support is support and ref.phase_time > 0.1:
            return ik.robot, sol.qpos, sol.qvel, ref
    raise AssertionError(support)


def _measured(robot: RobotModel, qpos: np.ndarray, qvel: np.ndarray) -> RobotState:
    """What the CAN frames would say of this state: joint angles and rates, the torso's body rates."""
    state = RobotState(CommunicationMatrix.load())
    state.q[:] = qpos[robot.qpos_adr]
    state.qd[:] = qvel[robot.dof_adr]
    d = mujoco.MjData(robot.model)
    d.qpos[:], d.qvel[:] = qpos, qvel
    mujoco.mj_forward(robot.model, d)
    omega = np.zeros(6)
    mujoco.mj_objectVelocity(robot.model, d, mujoco.mjtObj.mjOBJ_BODY, robot.torso_body, omega, 1)  # local frame
    state.rate[:] = omega[:3]
    return state


@pytest.mark.parametrize("support", [SupportPhase.LEFT, SupportPhase.DOUBLE])
def test_estimate_reproduces_the_models_state(support):
    robot, qpos, qvel, ref = _walking_state(support)
    feet = (0,) if support is SupportPhase.LEFT else (0, 1)
    soles = {k: ((ref.left_foot, ref.right_foot)[k].position, (ref.left_foot, ref.right_foot)[k].yaw) for k in feet}
    est_qpos, est_qvel = FloatingBaseEstimate(robot).estimate(_measured(robot, qpos, qvel), soles)
    b = robot.base_qpos_adr
    np.testing.assert_allclose(est_qpos[b : b + 3], qpos[b : b + 3], atol=2e-3)  # the IK's soles are within mm
    assert abs(abs(float(np.dot(est_qpos[b + 3 : b + 7], qpos[b + 3 : b + 7]))) - 1.0) < 1e-5
    np.testing.assert_allclose(est_qvel, qvel, atol=0.02 * (1 + np.abs(qvel).max()))


def test_load_share_follows_the_zmp_between_the_soles():
    left, right = np.array([0.0, 0.09, 0.0]), np.array([0.2, -0.09, 0.0])
    assert load_share(left[:2], left, right) == 1.0
    assert load_share(right[:2], left, right) == 0.0
    assert load_share(0.25 * left[:2] + 0.75 * right[:2], left, right) == pytest.approx(0.25)
    assert load_share(np.array([-1.0, 0.0]), left, right) == 1.0  # clipped


def test_joint_disturbance_observer_finds_a_constant_friction_torque_within_its_bound():
    robot = RobotModel()
    dob = JointDisturbanceObserver(robot, DT, cutoff_hz=5.0, limit_share=0.05)
    qpos, nv = robot.neutral_qpos(), robot.model.nv
    d = mujoco.MjData(robot.model)
    d.qpos[:] = qpos
    mujoco.mj_forward(robot.model, d)
    mass = np.zeros((nv, nv))
    mujoco.mj_fullM(robot.model, d, mass)
    inertia = mass[robot.dof_adr, robot.dof_adr]
    friction = -0.5 * dob.limit  # joint i: M_ii q̈ = τ − d̂ + friction, the model predicted q̈ = 0
    friction[0] = -3.0 * dob.limit[0]  # beyond the bound: held at it
    qvel, estimate = np.zeros(nv), np.zeros(17)
    for _ in range(500):
        qvel[robot.dof_adr] += (friction - estimate) / inertia * DT
        estimate = dob.update(qvel, np.zeros(nv), inertia)
    np.testing.assert_allclose(estimate[1:], friction[1:], rtol=1e-3)
    assert estimate[0] == pytest.approx(-dob.limit[0])
