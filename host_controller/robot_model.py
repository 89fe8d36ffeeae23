"""The host's own kinematic model of the robot: its copy of the MJCF file, loaded into its own MjModel.

The host never sees the plant's state (BRIEF: it knows the robot through CAN frames and its own model); it
loads the model file by path (default: the bench's `bench/plant/johnnie.xml`, found by file location, not by
import) and uses MuJoCo only for kinematics. Joint names, order and limits (eq. 1) follow
docs/conventions.md; the passive sole-compliance hinges of the plant (eq. 15) are held at zero here.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from dbc import joint_drives

#: The 17 joints in the paper's order (dbc/joints.toml).
JOINT_NAMES: tuple[str, ...] = tuple(joint_drives())
#: Leg joints (unknowns of the inverse kinematics) and the directly commanded ones (pelvis joint q_p, arms q_a).
LEG_JOINTS = JOINT_NAMES[:12]
DIRECT_JOINTS = JOINT_NAMES[12:]

ROOT_BODY = "pelvis"
TORSO_BODY = "torso"
SOLE_SITES = ("sole_l", "sole_r")


def default_model_path() -> Path:
    """The bench's MJCF model, located relative to this package (host_controller does not import bench)."""
    return Path(__file__).resolve().parents[1] / "bench" / "plant" / "johnnie.xml"


class RobotModel:
    """MjModel plus the indices the host needs: per joint (paper order) its qpos/dof address and limits,
    the floating base (free joint of the pelvis), the torso body, the sole-centre sites (centre of the
    sole's bottom face, the point of eq. 4) and the total mass."""

    def __init__(self, path: str | Path | None = None) -> None:
        self.path = Path(path) if path is not None else default_model_path()
        self.model = mujoco.MjModel.from_xml_path(str(self.path))
        m = self.model
        ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in JOINT_NAMES]
        if min(ids) < 0:
            missing = [n for n, i in zip(JOINT_NAMES, ids, strict=True) if i < 0]
            raise ValueError(f"{self.path}: joints missing: {missing}")
        self.qpos_adr = np.array([m.jnt_qposadr[i] for i in ids])
        self.dof_adr = np.array([m.jnt_dofadr[i] for i in ids])
        self.q_min = np.array([m.jnt_range[i][0] for i in ids])
        self.q_max = np.array([m.jnt_range[i][1] for i in ids])
        self.root_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, ROOT_BODY)
        self.torso_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, TORSO_BODY)
        self.sole_sites = tuple(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, n) for n in SOLE_SITES)
        if min(self.root_body, self.torso_body, *self.sole_sites) < 0:
            raise ValueError(f"{self.path}: needs bodies {ROOT_BODY}, {TORSO_BODY} and sites {SOLE_SITES}")
        free = m.body_jntadr[self.root_body]
        if free < 0 or m.jnt_type[free] != mujoco.mjtJoint.mjJNT_FREE:
            raise ValueError(f"{self.path}: body {ROOT_BODY} needs a free joint")
        self.base_qpos_adr = int(m.jnt_qposadr[free])
        self.base_dof_adr = int(m.jnt_dofadr[free])
        self.mass = float(m.body_subtreemass[self.root_body])

    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """(q_min, q_max) of eq. 1 in the paper's joint order [rad]."""
        return self.q_min.copy(), self.q_max.copy()

    def neutral_qpos(self) -> np.ndarray:
        """The model's reference configuration (robot straight, feet on the ground), every joint zero."""
        return self.model.qpos0.copy()
