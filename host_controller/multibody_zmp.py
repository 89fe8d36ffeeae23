"""The COG reference corrected for what the lumped-mass model of eq. 6 leaves out: the legs' own dynamics.

Eq. 6–7 plan the COG as one point mass at constant height, whose ZMP is p = x − ẍ/a² (a² = g/z_c). The robot's
ZMP differs from it by the rate of its angular momentum about the COG, which in a fast gait is mostly the swing
leg's: the leg is accelerated forward in the first half of the single support and braked in the second. On the
host's own model (inverse kinematics of the reference, then the free base's wrench from MuJoCo's inverse
dynamics, contacts off) the planned motion's ZMP leaves the lumped-mass one by

    +0.10 / −0.07 m at 0.667 m/s,   +0.17 / −0.12 m at 0.9 m/s,   +0.20 / −0.15 m at 1.0 m/s

(in the sole's frame, 0.55 m steps): at 1.0 m/s it reaches past the toe and the heel (the sole is ±0.12 m,
eq. 4), and the stance foot rolls on its edge early and late in every single support.

The correction (the idea of the multibody correction of Kajita et al. 2003, "Biped walking pattern generation
by using preview control of zero-moment point", here solved once for the whole plan): with Δp(t) the planned
motion's ZMP less the lumped-mass one, the COG reference moves by δx so that the lumped-mass ZMP of the change
cancels Δp, δx − δẍ/a² = −Δp, i.e.

    δẍ = a²·(δx + Δp),   δx = 0 at the start and the end of the gait (standing),

a two-point boundary problem, solved on the host cycle's grid by finite differences (one tridiagonal system per
axis). The swing leg's push is met by a small counter-motion of the body (±1 cm at 1.0 m/s) instead of by the
ankles. The reference's ZMP (the ankles' planned torque, Fig. 10) is unchanged: it is what the corrected motion's
ZMP now follows. Δp is taken from the uncorrected plan: the correction changes it only in the second order
(the body moves by a centimetre; the legs' motion relative to the feet is the same).

Computed once when the controller is made, in two passes (the second adds the corrected motion's own offset; a
third changes δx by 0.1 %): one inverse-kinematics solution and one inverse dynamics per host cycle of the plan
and pass, 4.7 s of CPU for fast_walk's 20 steps on this machine, before the run. The footstep plan must stay
fixed (it does not combine with the step adjustment).
"""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np
from scipy.linalg import solve_banded

from host_controller.gait_parameters import GaitParameters
from host_controller.inverse_kinematics import InverseKinematics
from host_controller.lipm import lipm_constant
from host_controller.reference_trajectory import ReferenceGenerator, ReferenceState
from host_controller.robot_model import RobotModel


def planned_zmp_offset(
    reference: ReferenceGenerator, gait: GaitParameters, dt: float, robot: RobotModel | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(t [s], Δp [m] (n × 2, world x, y)): the ZMP of the reference's motion on the host's model less the
    reference's lumped-mass ZMP, sampled every dt over the whole plan."""
    robot = robot if robot is not None else RobotModel()
    m = robot.model
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    d = mujoco.MjData(m)
    ik = InverseKinematics(robot)
    ik.stand(gait)
    n = int(np.floor(reference.end_time / dt)) + 1
    times = np.arange(n) * dt
    qpos, qvel, zmp = [], [], np.empty((n, 2))
    for k, t in enumerate(times):
        ref = reference.sample(float(t))
        solution = ik.solve_reference(ref, dt=dt if k else 0.0)
        qpos.append(solution.qpos)
        qvel.append(solution.qvel)
        zmp[k] = ref.zmp
    offset = np.zeros((n, 2))
    root = robot.root_body
    for k in range(1, n - 1):
        d.qpos[:], d.qvel[:] = qpos[k], qvel[k]
        d.qacc[:] = (qvel[k + 1] - qvel[k - 1]) / (2.0 * dt)
        mujoco.mj_inverse(m, d)
        force = d.qfrc_inverse[0:3]
        torque = d.xmat[root].reshape(3, 3) @ d.qfrc_inverse[3:6]  # the free joint's rotation is in the body frame
        origin = d.qpos[0:3]
        # the ground's wrench (force, torque about the base origin) has no horizontal moment about the ZMP (z = 0)
        px = origin[0] - (torque[1] + origin[2] * force[0]) / force[2]
        py = origin[1] + (torque[0] - origin[2] * force[1]) / force[2]
        offset[k] = (px - zmp[k, 0], py - zmp[k, 1])
    return times, offset


def cog_correction(offset: np.ndarray, a: float, dt: float) -> np.ndarray:
    """δx (n × axes) with δẍ = a²·(δx + Δp), δx = 0 at both ends, by central differences (a banded solve)."""
    n = len(offset)
    h2a2 = (a * dt) ** 2
    out = np.zeros_like(offset)
    if n < 3:
        return out
    # rows k = 1 … n − 2: δx[k−1] − (2 + h²a²)·δx[k] + δx[k+1] = h²a²·Δp[k]
    bands = np.empty((3, n - 2))
    bands[0], bands[1], bands[2] = 1.0, -(2.0 + h2a2), 1.0
    out[1:-1] = solve_banded((1, 1), bands, h2a2 * offset[1:-1])
    return out


class MultibodyCogCorrection:
    """δx, δẋ, δẍ of the COG reference over the plan of ``reference`` (module docstring); `apply` adds them."""

    def __init__(self, reference: ReferenceGenerator, gait: GaitParameters, dt: float, passes: int = 2) -> None:
        self.dt = dt
        self.a = lipm_constant(gait.z_cog)
        self.reference = reference
        self.times, self.offset = planned_zmp_offset(reference, gait, dt)
        self.residual = self.offset
        self._solve()
        for _ in range(passes - 1):  # the corrected motion's own offset, added until it stops changing
            _, self.residual = planned_zmp_offset(_Corrected(reference, self), gait, dt)
            self.offset = self.offset + self.residual
            self._solve()

    def _solve(self) -> None:
        self.delta = cog_correction(self.offset, self.a, self.dt)
        self.rate = np.gradient(self.delta, self.dt, axis=0)
        self.acceleration = self.a**2 * (self.delta + self.offset)
        self.acceleration[[0, -1]] = 0.0

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(δx, δẋ, δẍ) [m, m/s, m/s²] (x, y) at gait time t, linear between the grid's samples."""
        s = min(max(t / self.dt, 0.0), len(self.times) - 1.0)
        k = min(int(s), len(self.times) - 2)
        w = s - k
        lerp = lambda v: (1.0 - w) * v[k] + w * v[k + 1]  # noqa: E731
        return lerp(self.delta), lerp(self.rate), lerp(self.acceleration)

    def apply(self, ref: ReferenceState) -> ReferenceState:
        """The reference with its COG moved by the correction (the ZMP it plans stays)."""
        dx, dv, da = self.at(ref.t)
        pos, vel, acc = ref.cog_position.copy(), ref.cog_velocity.copy(), ref.cog_acceleration.copy()
        pos[:2] += dx
        vel[:2] += dv
        acc[:2] += da
        return replace(ref, cog_position=pos, cog_velocity=vel, cog_acceleration=acc)


class _Corrected:
    """A reference generator's samples with a correction applied (for the correction's next pass)."""

    def __init__(self, reference: ReferenceGenerator, correction: MultibodyCogCorrection) -> None:
        self.reference, self.correction = reference, correction
        self.end_time = reference.end_time

    def sample(self, t: float) -> ReferenceState:
        return self.correction.apply(self.reference.sample(t))
