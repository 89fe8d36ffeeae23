"""Inverse kinematics from the controlled variables x_ref (section III-B) to the 17 joint setpoints.

x_ref = (x_cog, φ_U, x_Fs, φ_Fs, q_p, q_a): the whole-body COG in world (not the pelvis), the upper-body
(torso) orientation, the sole poses, the pelvis joint and the arm joints. Here both feet are tasks (the
support foot's pose is held), so the task is square: 3 (COG) + 3 (torso) + 2 × 6 (soles) = 18 equations for
the 6 floating-base coordinates of the pelvis and the 12 leg joints; q_p and q_a are set directly.

Solved on the host's own model (`robot_model`) with MuJoCo's kinematics and Jacobians (mj_kinematics,
mj_comPos, mj_jacSubtreeCom of the root body for the COG, mj_jacBody, mj_jacSite) by damped least-squares
Newton steps, warm-started from the previous solution advanced by its joint velocities, so that one or two
steps per host cycle suffice. Joint positions are clamped to eq. 1 and the clamped joints reported. Joint
velocities follow from the same Jacobian and the reference velocities, q̇ = J⁻¹ (ẋ_ref − J_direct q̇_direct).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from host_controller import fast_linalg
from host_controller.angle_memo import AngleMemo
from host_controller.gait_parameters import GaitParameters
from host_controller.reference_trajectory import ReferenceState
from host_controller.robot_model import JOINT_NAMES, RobotModel

N_TASK = 18


@dataclass(frozen=True)
class IkConfig:
    """tolerance: largest task error [m or rad] at which the Newton iteration stops; max_iterations per
    call; damping: λ of the damped least-squares step (J Jᵀ + λ² I), small: it only matters near a
    stretched knee; max_step: largest change of one coordinate per step [m or rad], so an unreachable
    target (leg too short) ends in a stretched leg with a residual instead of a diverging iteration."""

    tolerance: float = 1e-7
    max_iterations: int = 20
    damping: float = 1e-4
    max_step: float = 0.2


@dataclass(frozen=True)
class TaskTarget:
    """Desired task values and their rates, world frame, SI.

    cog: COG position [m]; torso_rpy: torso (roll, pitch, yaw), ZYX Euler angles [rad]; sole_position
    (2 × 3, left then right): sole centres [m]; sole_yaw (2,) [rad] (soles level: roll = pitch = 0);
    direct: (pelvis_yaw, shoulder_pitch_l, shoulder_roll_l, shoulder_pitch_r, shoulder_roll_r) [rad];
    the *_rate fields are the time derivatives (torso_rpy_rate: Euler-angle rates).
    """

    cog: np.ndarray
    torso_rpy: np.ndarray
    sole_position: np.ndarray
    sole_yaw: np.ndarray
    direct: np.ndarray
    cog_rate: np.ndarray = field(default_factory=lambda: np.zeros(3))
    torso_rpy_rate: np.ndarray = field(default_factory=lambda: np.zeros(3))
    sole_velocity: np.ndarray = field(default_factory=lambda: np.zeros((2, 3)))
    sole_yaw_rate: np.ndarray = field(default_factory=lambda: np.zeros(2))
    direct_rate: np.ndarray = field(default_factory=lambda: np.zeros(5))

    @classmethod
    def from_reference(cls, ref: ReferenceState) -> TaskTarget:
        lf, rf = ref.left_foot, ref.right_foot
        return cls(
            cog=ref.cog_position,
            torso_rpy=ref.upper_body_rotation,
            sole_position=np.array([lf.position, rf.position]),
            sole_yaw=np.array([lf.yaw, rf.yaw]),
            direct=np.concatenate(([ref.pelvis_yaw], ref.arms)),
            cog_rate=ref.cog_velocity,
            torso_rpy_rate=ref.upper_body_rate,
            sole_velocity=np.array([lf.velocity, rf.velocity]),
            sole_yaw_rate=np.array([lf.yaw_rate, rf.yaw_rate]),
            direct_rate=np.concatenate(([ref.pelvis_yaw_rate], ref.arms_rate)),
        )


@dataclass(frozen=True)
class IkSolution:
    """q, qd: the 17 joint positions [rad] and velocities [rad/s] in the paper's order (JOINT_NAMES);
    base_qpos: pelvis position (3) and quaternion (4, w first) in world; residual: largest task error
    left [m or rad]; iterations: Newton steps taken; clamped: joints the last step held at an eq. 1 limit;
    qpos, qvel: the host model's full configuration and velocity (for inverse dynamics)."""

    q: np.ndarray
    qd: np.ndarray
    base_qpos: np.ndarray
    residual: float
    iterations: int
    clamped: tuple[str, ...]
    qpos: np.ndarray | None = None
    qvel: np.ndarray | None = None

    def positions_by_name(self) -> dict[str, float]:
        return dict(zip(JOINT_NAMES, self.q.tolist(), strict=True))

    def velocities_by_name(self) -> dict[str, float]:
        return dict(zip(JOINT_NAMES, self.qd.tolist(), strict=True))


def standing_target(gait: GaitParameters) -> TaskTarget:
    """The standing reference the gait starts from (and ends in): soles at (0, ±step_width/2, 0), yaw 0, COG
    over the middle of the feet at z_cog, torso upright, pelvis joint and arms at zero."""
    half = 0.5 * gait.step_width
    return TaskTarget(
        cog=np.array([0.0, 0.0, gait.z_cog]),
        torso_rpy=np.zeros(3),
        sole_position=np.array([[0.0, half, 0.0], [0.0, -half, 0.0]]),
        sole_yaw=np.zeros(2),
        direct=np.zeros(5),
    )


def euler_rate_to_angular_velocity(rpy: np.ndarray, rpy_rate: np.ndarray) -> np.ndarray:
    """World-frame angular velocity of R = Rz(ψ)·Ry(θ)·Rx(φ) for Euler rates (φ̇, θ̇, ψ̇) [rad/s]."""
    return _euler_rate_matrix(rpy) @ np.asarray(rpy_rate, dtype=float)


def _euler_rates_to_world(rpy: np.ndarray) -> np.ndarray:
    """The 3 × 3 matrix that takes the Euler rates of R = Rz(ψ)·Ry(θ)·Rx(φ) to its world angular velocity."""
    _, pitch, yaw = rpy
    cy, sy, cp, sp = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch)
    return np.array([[cy * cp, -sy, 0.0], [sy * cp, cy, 0.0], [-sp, 0.0, 1.0]])


_euler_rate_matrix = AngleMemo(_euler_rates_to_world)  # the torso's few orientations of a gait


def _euler_quat(angles: np.ndarray) -> np.ndarray:
    """Unit quaternion (w first) of R = Rz(ψ)·Ry(θ)·Rx(φ)."""
    q = np.empty(4)
    mujoco.mju_euler2Quat(q, angles, "XYZ")  # extrinsic x, y, z = Rz·Ry·Rx
    return q


def _sole_quats(yaw: np.ndarray) -> np.ndarray:
    """Both level soles' unit quaternions (2 × 4, w first) for their yaw (left, right) [rad]."""
    return np.array([_euler_quat(np.array([0.0, 0.0, yaw[0]])), _euler_quat(np.array([0.0, 0.0, yaw[1]]))])


# The few distinct targets of a gait (the soles' and the torso's yaw change in turns).
_quat_zyx = AngleMemo(_euler_quat)
_sole_quat_pair = AngleMemo(_sole_quats)


class InverseKinematics:
    """Whole-body inverse kinematics on the host's own MjModel/MjData (never the plant's).

    Keeps the last solution as the warm start of the next call. `reset` puts the model back into a given
    configuration (e.g. the standing pose) for a cold start.
    """

    def __init__(self, robot: RobotModel | None = None, config: IkConfig | None = None) -> None:
        self.robot = robot if robot is not None else RobotModel()
        self.config = config if config is not None else IkConfig()
        m = self.robot.model
        self.data = mujoco.MjData(m)
        r = self.robot
        base = r.base_dof_adr
        self._unknown_dofs = np.concatenate((np.arange(base, base + 6), r.dof_adr[:12]))
        self._direct_dofs = r.dof_adr[12:]
        self._leg_qpos = r.qpos_adr[:12]
        self._direct_qpos = r.qpos_adr[12:]
        self._jac = np.zeros((N_TASK, m.nv))
        self._qpos = m.qpos0.copy()
        self._qdot = np.zeros(m.nv)
        self._err = np.zeros(N_TASK)
        self._step = np.zeros(m.nv)
        self._scratch = (np.zeros(4), np.zeros(4), np.zeros(4))
        self._direct_min, self._direct_max = r.q_min[12:], r.q_max[12:]
        self._leg_min, self._leg_max = r.q_min[:12], r.q_max[:12]
        self._base_qpos = slice(r.base_qpos_adr, r.base_qpos_adr + 7)
        # Views into MjData and the task arrays, made once: their buffers live as long as self.data.
        d, j, e = self.data, self._jac, self._err
        self._com = d.subtree_com[r.root_body]
        self._torso_quat = d.xquat[r.torso_body]
        self._sole_xpos = tuple(d.site_xpos[s] for s in r.sole_sites)
        self._sole_xmat = tuple(d.site_xmat[s] for s in r.sole_sites)
        self._measured: mujoco.MjData | None = None  # for `sole_offset`
        self._joint_of_dof = m.dof_jntid[r.dof_adr].tolist()  # per joint in JOINT_NAMES order: its MuJoCo joint
        self._err_rows = tuple(e[o : o + 3] for o in range(0, N_TASK, 3))
        self._jac_rows = tuple(j[o : o + 3] for o in range(0, N_TASK, 3))
        self.reset(self.initial_guess())

    # --- public -------------------------------------------------------------------------------------------

    def initial_guess(self, knee: float = 0.5) -> np.ndarray:
        """qpos with knees bent by `knee` [rad], hips and ankles pitched to keep torso upright and soles flat,
        pelvis lowered so the soles touch z = 0: a cold start away from the stretched-knee singularity."""
        r = self.robot
        qpos = self.robot.neutral_qpos()
        for side in (0, 6):
            qpos[r.qpos_adr[side + 2]] = -0.5 * knee
            qpos[r.qpos_adr[side + 3]] = knee
            qpos[r.qpos_adr[side + 4]] = -0.5 * knee
        self.data.qpos[:] = qpos
        mujoco.mj_kinematics(r.model, self.data)
        qpos[r.base_qpos_adr + 2] -= self.data.site_xpos[r.sole_sites[0], 2]
        return qpos

    def reset(self, qpos: np.ndarray) -> None:
        """Next warm start: this full qpos, at rest."""
        self._qpos = np.array(qpos, dtype=float)
        self._qdot[:] = 0.0

    def stand(self, gait: GaitParameters) -> IkSolution:
        """Cold start into the standing pose of `standing_target(gait)`; it stays the warm start."""
        self.reset(self.initial_guess())
        return self.solve(standing_target(gait))

    def solve_reference(self, ref: ReferenceState, dt: float = 0.0) -> IkSolution:
        return self.solve(TaskTarget.from_reference(ref), dt)

    def solve(self, target: TaskTarget, dt: float = 0.0) -> IkSolution:
        """Joint setpoints for `target`; dt [s]: time since the previous call (warm start advanced by the
        previous joint velocities over dt, a first-order predictor)."""
        r, m, cfg = self.robot, self.robot.model, self.config
        qpos, step, unknown = self._qpos, self._step, self._unknown_dofs
        if dt > 0.0:
            mujoco.mj_integratePos(m, qpos, self._qdot, dt)
        qpos[self._direct_qpos] = np.clip(target.direct, self._direct_min, self._direct_max)
        goal = _Goal.of(target)
        iterations = 0
        clamped: tuple[str, ...] = ()
        while True:
            self._forward(qpos)
            residual = self._task_error(goal)
            if residual <= cfg.tolerance or iterations >= cfg.max_iterations:
                break
            self._jacobian()
            du = _dls(self._jac[:, unknown], self._err, cfg.damping)
            step[unknown] = du * min(1.0, cfg.max_step / max(float(np.abs(du).max()), 1e-300))
            mujoco.mj_integratePos(m, qpos, step, 1.0)
            clamped = self._clamp_legs(qpos)
            iterations += 1
        self._jacobian()
        qdot = self._velocities(target)
        self._qdot = qdot
        q, qd, base = qpos[r.qpos_adr], qdot[r.dof_adr], qpos[self._base_qpos].copy()
        return IkSolution(q, qd, base, residual, iterations, clamped, qpos.copy(), qdot.copy())

    def hold_swing_sole(self, stance: int, rotations: list[tuple[int, float]]) -> np.ndarray:
        """Changes of the swing leg's six joints [rad] that keep the swing sole where the last `solve` put it
        relative to the stance sole, when the stance leg's joints ``rotations`` ((index in JOINT_NAMES, angle
        [rad]), e.g. the ankle adaptation of Fig. 10) are turned on top of that solution.

        With the stance sole on the ground a stance joint turned by δ (its child turned by δ about the joint's axis
        a, world, through its anchor o) turns everything above it, the swing sole too, by −δ about a through o. The
        swing leg cancels that to first order, J_swing·Δq = (δ·a × (p_sole − o), δ·a), with J_swing the swing
        sole's 6×6 Jacobian of its leg joints at the last solution (``stance``: 0 left, 1 right)."""
        r, d = self.robot, self.data
        swing = 1 - stance
        sx, sy, sz = d.site_xpos[r.sole_sites[swing]].tolist()
        # Python floats: the IEEE operations of np.cross and of adding its products to a zero twist, in that order,
        # without numpy's cost per call on 3-vectors (np.cross: ~20 µs a call, six per single-support cycle).
        vx = vy = vz = wx = wy = wz = 0.0
        for index, angle in rotations:
            joint = self._joint_of_dof[index]
            (ax, ay, az), (ox, oy, oz) = d.xaxis[joint].tolist(), d.xanchor[joint].tolist()
            px, py, pz = sx - ox, sy - oy, sz - oz
            vx += angle * (ay * pz - az * py)
            vy += angle * (az * px - ax * pz)
            vz += angle * (ax * py - ay * px)
            wx, wy, wz = wx + angle * ax, wy + angle * ay, wz + angle * az
        twist = np.array([vx, vy, vz, wx, wy, wz])
        rows = slice(6 + 6 * swing, 12 + 6 * swing)
        cols = r.dof_adr[6 * swing : 6 * swing + 6]
        return _dls(self._jac[rows][:, cols], twist, self.config.damping)

    def sole_offset(self, q: np.ndarray, tilt: tuple[float, float], yaw: float, stance: int) -> np.ndarray:
        """Where the other sole's centre is from the ``stance`` sole's (0 left, 1 right) [m, world x, y, z] with the
        joints at ``q`` (encoders, JOINT_NAMES order) and the pelvis at roll and pitch ``tilt`` [rad] (the
        orientation sensor's; the torso turns on the pelvis about the vertical only) and heading ``yaw`` [rad].
        Forward kinematics on MjData of its own: the inverse kinematics' warm start stays as it is."""
        r = self.robot
        if self._measured is None:
            self._measured = mujoco.MjData(r.model)
        d = self._measured
        d.qpos[:] = r.model.qpos0
        d.qpos[r.qpos_adr] = q
        d.qpos[r.base_qpos_adr + 3 : r.base_qpos_adr + 7] = _euler_quat(np.array([tilt[0], tilt[1], yaw]))
        mujoco.mj_kinematics(r.model, d)
        sites = r.sole_sites
        return d.site_xpos[sites[1 - stance]] - d.site_xpos[sites[stance]]

    def task_values(self, qpos: np.ndarray) -> TaskTarget:
        """Forward kinematics: the task variables of a full qpos (torso and sole yaw from the rotation
        matrices; soles are assumed level). For tests and for the start pose."""
        r, d = self.robot, self.data
        self._forward(np.asarray(qpos, dtype=float))
        torso = d.xmat[r.torso_body].reshape(3, 3)
        rpy = np.array([np.arctan2(torso[2, 1], torso[2, 2]), -np.arcsin(np.clip(torso[2, 0], -1, 1)),
                        np.arctan2(torso[1, 0], torso[0, 0])])  # fmt: skip
        soles = [d.site_xmat[s].reshape(3, 3) for s in r.sole_sites]
        return TaskTarget(
            cog=d.subtree_com[r.root_body].copy(),
            torso_rpy=rpy,
            sole_position=np.array([d.site_xpos[s] for s in r.sole_sites]),
            sole_yaw=np.array([np.arctan2(s[1, 0], s[0, 0]) for s in soles]),
            direct=np.asarray(qpos)[r.qpos_adr[12:]].copy(),
        )

    # --- internals ----------------------------------------------------------------------------------------

    def _forward(self, qpos: np.ndarray) -> None:
        self.data.qpos[:] = qpos
        mujoco.mj_kinematics(self.robot.model, self.data)
        mujoco.mj_comPos(self.robot.model, self.data)

    def _task_error(self, goal: _Goal) -> float:
        """Fills self._err (goal − current; rotations as world-frame rotation vectors); returns its max norm."""
        rows, cur = self._err_rows, self._scratch[0]
        np.subtract(goal.cog, self._com, out=rows[0])
        self._rotation_error(rows[1], goal.torso_quat, self._torso_quat)
        for k in range(2):
            np.subtract(goal.sole_position[k], self._sole_xpos[k], out=rows[2 + 2 * k])
            mujoco.mju_mat2Quat(cur, self._sole_xmat[k])
            self._rotation_error(rows[3 + 2 * k], goal.sole_quat[k], cur)
        return float(np.abs(self._err).max())

    def _rotation_error(self, out: np.ndarray, goal: np.ndarray, current: np.ndarray) -> None:
        """out = the world-frame rotation vector that takes `current` to `goal` (unit quaternions)."""
        _, neg, diff = self._scratch
        mujoco.mju_negQuat(neg, current)
        mujoco.mju_mulQuat(diff, goal, neg)
        mujoco.mju_quat2Vel(out, diff, 1.0)

    def _jacobian(self) -> None:
        """Rows: COG (mj_jacSubtreeCom of the root body: whole-body COG), torso rotation, each sole's
        translation and rotation; world frame, all nv columns."""
        r, m, d, rows = self.robot, self.robot.model, self.data, self._jac_rows
        mujoco.mj_jacSubtreeCom(m, d, rows[0], r.root_body)
        mujoco.mj_jacBody(m, d, None, rows[1], r.torso_body)
        for k, site in enumerate(r.sole_sites):
            mujoco.mj_jacSite(m, d, rows[2 + 2 * k], rows[3 + 2 * k], site)

    def _velocities(self, target: TaskTarget) -> np.ndarray:
        """q̇ = J_u⁻¹ (ẋ_ref − J_direct q̇_direct) at the current configuration (full nv vector)."""
        xdot = np.empty(N_TASK)
        xdot[0:3] = target.cog_rate
        xdot[3:6] = euler_rate_to_angular_velocity(target.torso_rpy, target.torso_rpy_rate)
        soles = xdot[6:].reshape(2, 6)  # per sole: translation, then rotation (level: yaw rate only)
        soles[:, :3] = target.sole_velocity
        soles[:, 3:5] = 0.0
        soles[:, 5] = target.sole_yaw_rate
        direct_rate = np.array(target.direct_rate, dtype=float)  # a contiguous copy, as qdot[direct] gave
        xdot -= self._jac[:, self._direct_dofs] @ direct_rate
        qdot = np.zeros(self.robot.model.nv)
        qdot[self._direct_dofs] = direct_rate
        qdot[self._unknown_dofs] = _dls(self._jac[:, self._unknown_dofs], xdot, self.config.damping)
        return qdot

    def _clamp_legs(self, qpos: np.ndarray) -> tuple[str, ...]:
        legs = qpos[self._leg_qpos]
        lo, hi = self._leg_min, self._leg_max
        out = (legs < lo) | (legs > hi)
        if not out.any():
            return ()
        qpos[self._leg_qpos] = np.clip(legs, lo, hi)
        return tuple(n for n, o in zip(JOINT_NAMES[:12], out, strict=True) if o)


@dataclass(frozen=True)
class _Goal:
    cog: np.ndarray
    torso_quat: np.ndarray
    sole_position: np.ndarray
    sole_quat: np.ndarray  # 2 × 4: left, right

    @classmethod
    def of(cls, t: TaskTarget) -> _Goal:
        cog = np.asarray(t.cog, dtype=float)
        return cls(cog, _quat_zyx(t.torso_rpy), np.asarray(t.sole_position), _sole_quat_pair(t.sole_yaw))


def _dls(jac: np.ndarray, rhs: np.ndarray, damping: float) -> np.ndarray:
    """Damped least squares Jᵀ (J Jᵀ + λ² I)⁻¹ rhs, the Newton step and the joint rates of the inverse kinematics
    of section III-B (LAPACK gesv as np.linalg.solve, without its checks)."""
    jjt = jac @ jac.T
    jjt.flat[:: len(jjt) + 1] += damping**2  # the diagonal
    return jac.T @ fast_linalg.solve(jjt, rhs)
