"""A plant that is not the host's model : seeded changes of the MuJoCo model's parameters.

The host computes its inverse kinematics, inverse dynamics (feed-forward, eq. 8) and its cascade gains (eq.
15–17) from the nominal MJCF (host_controller/robot_model.py); no real controller has a perfect model. With a
perturbation the plant scales, each by its own factor drawn uniformly from [1 − share, 1 + share]:

* every body's mass and its inertia (the same factor: a denser segment);
* every body's centre of mass, moved by share × (its distance from the body's origin + 1 cm) in a random
  direction (the 1 cm keeps a COM on the joint axis from staying exactly there);
* every joint's gear friction, Coulomb and viscous (MuJoCo ``dof_frictionloss``, ``dof_damping``; section
  III-C);
* each sole's pad stiffness about x and y (the hinges of C_F, eq. 15).

The model's derived constants are then computed again for the new masses, as MuJoCo's compiler computes them
(``mj_setConst``: each subtree's mass, which divides the subtree's centre of mass, and the constraint solver's
inverse weights at qpos0); without it the plant's centre of mass came out scaled by the new total mass over the
nominal one (3.5 % for seed 1). The same seed gives the same plant. The sensors, the bus and the host are
untouched.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

SOLE_JOINTS = ("sole_roll_l", "sole_pitch_l", "sole_roll_r", "sole_pitch_r")


@dataclass(frozen=True)
class ModelPerturbation:
    """``share`` [-] (0.1: ±10 %) of every change, ``seed`` of the draws."""

    share: float
    seed: int = 0

    def __post_init__(self) -> None:
        if not 0.0 <= self.share < 1.0:
            raise ValueError(f"perturbation share {self.share} outside [0, 1)")

    def apply(self, model: mujoco.MjModel, joint_dofs: np.ndarray) -> dict[str, float]:
        """Change ``model`` in place; ``joint_dofs``: the dof addresses of the driven joints. Returns the total
        mass before and after [kg] (for the log)."""
        rng = np.random.default_rng(self.seed)
        s = self.share

        def factors(n: int) -> np.ndarray:
            return 1.0 + rng.uniform(-s, s, n)

        before = float(model.body_mass.sum())
        bodies = slice(1, model.nbody)  # not the world
        scale = factors(model.nbody - 1)
        model.body_mass[bodies] *= scale
        model.body_inertia[bodies] *= scale[:, None]
        direction = rng.normal(size=(model.nbody - 1, 3))
        direction /= np.linalg.norm(direction, axis=1, keepdims=True)
        reach = np.linalg.norm(model.body_ipos[bodies], axis=1, keepdims=True) + 0.01
        model.body_ipos[bodies] += s * reach * direction * rng.uniform(0.0, 1.0, (model.nbody - 1, 1))
        model.dof_frictionloss[joint_dofs] *= factors(len(joint_dofs))
        model.dof_damping[joint_dofs] *= factors(len(joint_dofs))
        for name in SOLE_JOINTS:
            model.jnt_stiffness[model.joint(name).id] *= factors(1)[0]
        mujoco.mj_setConst(model, mujoco.MjData(model))
        return {"mass_nominal_kg": before, "mass_kg": float(model.body_mass.sum())}
