import dataclasses

import numpy as np
import pytest

from host_controller.gait_parameters import GaitParameters
from host_controller.inverse_kinematics import (
    IkConfig,
    InverseKinematics,
    TaskTarget,
    euler_rate_to_angular_velocity,
    standing_target,
)
from host_controller.reference_trajectory import ReferenceGenerator
from host_controller.robot_model import JOINT_NAMES, RobotModel

DT = 0.002


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel()


def _random_target(rng: np.random.Generator, gait: GaitParameters) -> TaskTarget:
    """A target near the standing pose: feet moved, turned and lifted, COG shifted, torso tilted, pelvis
    joint and arms anywhere in a good part of their range."""
    base = standing_target(gait)
    return dataclasses.replace(
        base,
        cog=base.cog + rng.uniform([-0.05, -0.05, -0.04], [0.05, 0.05, 0.0]),
        torso_rpy=rng.uniform(-0.15, 0.15, 3),
        sole_position=base.sole_position + rng.uniform([-0.15, -0.03, 0.0], [0.15, 0.03, 0.05], (2, 3)),
        sole_yaw=rng.uniform(-0.2, 0.2, 2),
        direct=rng.uniform([-0.3, -0.5, 0.0, -0.5, -0.8], [0.3, 0.5, 0.8, 0.5, 0.0]),
    )


def test_round_trip_against_forward_kinematics(robot: RobotModel) -> None:
    """Joints solved for a random target → forward kinematics → IK from a perturbed start: the task is met
    and (the task is square: 18 equations, 18 unknowns) the joints come back."""
    rng = np.random.default_rng(5)
    gait = GaitParameters()
    ik = InverseKinematics(robot, IkConfig(tolerance=1e-10, max_iterations=50))
    lo, hi = robot.joint_limits()
    for _ in range(15):
        ik.reset(ik.initial_guess())
        first = ik.solve(_random_target(rng, gait))
        assert first.residual < 1e-9 and not first.clamped
        assert np.all(first.q >= lo) and np.all(first.q <= hi)
        qpos = ik.data.qpos.copy()
        truth = ik.task_values(qpos)
        start = qpos.copy()
        start[robot.qpos_adr[:12]] += rng.normal(0.0, 0.05, 12)
        start[robot.base_qpos_adr : robot.base_qpos_adr + 3] += rng.normal(0.0, 0.02, 3)
        ik.reset(start)
        again = ik.solve(truth)
        assert again.residual < 1e-4
        np.testing.assert_allclose(again.q, first.q, atol=1e-6)
        np.testing.assert_allclose(again.base_qpos, first.base_qpos, atol=1e-6)
        # Independent check of the result on the forward kinematics.
        met = ik.task_values(ik.data.qpos.copy())
        np.testing.assert_allclose(met.cog, truth.cog, atol=1e-4)
        np.testing.assert_allclose(met.sole_position, truth.sole_position, atol=1e-4)
        np.testing.assert_allclose(met.sole_yaw, truth.sole_yaw, atol=1e-4)
        np.testing.assert_allclose(met.torso_rpy, truth.torso_rpy, atol=1e-4)


def test_cog_is_the_whole_body_cog_not_the_pelvis(robot: RobotModel) -> None:
    """Raising the arms forward moves the whole-body COG forward; the IK keeps the COG and moves the pelvis
    back instead."""
    gait = GaitParameters()
    ik = InverseKinematics(robot)
    down = ik.stand(gait)
    target = dataclasses.replace(standing_target(gait), direct=np.array([0.0, -1.2, 0.0, -1.2, 0.0]))
    up = ik.solve(target)
    assert up.residual < 1e-6
    assert up.base_qpos[0] < down.base_qpos[0] - 0.01
    np.testing.assert_allclose(ik.task_values(ik.data.qpos.copy()).cog, target.cog, atol=1e-6)


def test_standing_pose_bends_the_knees(robot: RobotModel) -> None:
    gait = GaitParameters()
    sol = InverseKinematics(robot).stand(gait)
    q = sol.positions_by_name()
    assert sol.residual < 1e-6 and not sol.clamped
    for side in ("l", "r"):
        assert np.radians(20) < q[f"knee_{side}"] < np.radians(90)
        # Torso upright, feet flat: hip and ankle pitch share the knee bend.
        assert q[f"hip_pitch_{side}"] + q[f"knee_{side}"] + q[f"ankle_pitch_{side}"] == pytest.approx(0.0, abs=1e-6)
    assert q["knee_l"] == pytest.approx(q["knee_r"], abs=1e-9)
    assert list(sol.velocities_by_name()) == list(JOINT_NAMES)


def test_clamps_at_joint_limits_and_reports(robot: RobotModel) -> None:
    gait = GaitParameters()
    ik = InverseKinematics(robot)
    ik.stand(gait)
    low = dataclasses.replace(standing_target(gait), cog=np.array([0.0, 0.0, 0.45]))
    sol = ik.solve(low)
    lo, hi = robot.joint_limits()
    assert {"knee_l", "knee_r"} & set(sol.clamped)
    assert np.all(sol.q >= lo - 1e-12) and np.all(sol.q <= hi + 1e-12)
    assert sol.residual > 1e-3


def test_euler_rates_to_world_angular_velocity() -> None:
    from scipy.spatial.transform import Rotation

    rpy, rate, h = np.array([0.2, -0.3, 1.1]), np.array([0.5, -0.7, 0.9]), 1e-6
    r0 = Rotation.from_euler("ZYX", rpy[::-1])
    r1 = Rotation.from_euler("ZYX", (rpy + h * rate)[::-1])
    numeric = (r1 * r0.inv()).as_rotvec() / h
    np.testing.assert_allclose(euler_rate_to_angular_velocity(rpy, rate), numeric, atol=1e-5)


@pytest.mark.parametrize(
    "gait",
    [
        GaitParameters(n_steps=4),
        GaitParameters(n_steps=4, speed=1.2 / 3.6, step_length=0.35, z_cog=0.97, double_support_share=0.2),
    ],
    ids=["2.4kmh-0.55m", "1.2kmh-0.35m"],
)
def test_walking_reference_solves_every_cycle(robot: RobotModel, gait: GaitParameters) -> None:
    """The whole walk (start, steps, stop) at the 2 ms host cycle, warm-started: task met, no joint limit
    touched, joint velocities agree with the finite differences of the joint positions."""
    gen = ReferenceGenerator(gait)
    ik = InverseKinematics(robot)
    ik.stand(gait)
    lo, hi = robot.joint_limits()
    qs, qds, iterations = [], [], []
    for t in np.arange(0.0, gen.end_time, DT):
        sol = ik.solve_reference(gen.sample(t), dt=DT)
        assert sol.residual < 1e-6, t
        assert not sol.clamped, (t, sol.clamped)
        qs.append(sol.q)
        qds.append(sol.qd)
        iterations.append(sol.iterations)
    q, qd = np.array(qs), np.array(qds)
    assert np.all(q >= lo) and np.all(q <= hi)
    assert max(iterations) <= 3
    central = (q[2:] - q[:-2]) / (2 * DT)
    scale = np.max(np.abs(qd))
    assert scale > 1.0  # the legs really move
    np.testing.assert_allclose(qd[1:-1], central, atol=0.01 * scale)
