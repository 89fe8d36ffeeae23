"""Ground contact: the wrench per foot, and the rotational contact stiffness C_F of eq. 15."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from bench.plant.plant import Plant

L_X, L_Y, K_A = 0.24, 0.12, 1e9  # sole plate [m] and Winkler modulus [N/m^3] of johnnie.xml's header


def _foot_tilt(plant: Plant, side: str) -> np.ndarray:
    """Small-angle roll and pitch of the foot (the body holding the F/T sensor) in the world [rad]."""
    r = plant.data.xmat[plant.model.body(f"foot_{side}").id].reshape(3, 3)
    return np.array([np.arctan2(r[2, 1], r[2, 2]), -np.arcsin(r[2, 0])])


def test_contact_wrench_is_the_sum_of_mujocos_contact_forces(settled_plant: Plant) -> None:
    m, d = settled_plant.model, settled_plant.data
    mujoco.mj_forward(m, d)
    feet = settled_plant.contacts.feet(d)
    for side in "lr":
        g = m.geom(f"sole_{side}").id
        force, torque, buf = np.zeros(3), np.zeros(3), np.zeros(6)
        centre = d.site_xpos[m.site(f"sole_{side}").id]
        for i in range(d.ncon):
            c = d.contact[i]
            if g not in (c.geom1, c.geom2):
                continue
            mujoco.mj_contactForce(m, d, i, buf)
            sign = 1.0 if c.geom2 == g else -1.0
            f = sign * c.frame.reshape(3, 3).T @ buf[:3]
            force += f
            torque += sign * c.frame.reshape(3, 3).T @ buf[3:] + np.cross(c.pos - centre, f)
        assert feet[side].points == 4
        assert feet[side].force == pytest.approx(force, abs=1e-6)
        assert feet[side].torque == pytest.approx(torque, abs=1e-6)


@pytest.mark.parametrize(
    ("axis", "formula"),
    [(0, K_A * L_X * L_Y**3 / 12), (1, K_A * L_Y * L_X**3 / 12)],
    ids=["C_F,x", "C_F,y"],
)
def test_rotational_contact_stiffness_matches_the_header(settled_plant: Plant, axis: int, formula: float) -> None:
    """Tilt the standing robot with a torque on the pelvis and measure T = -C_F phi at each foot (eq. 15)."""
    plant = settled_plant
    before = {s: (plant.ground_truth().feet[s].torque[axis], _foot_tilt(plant, s)[axis]) for s in "lr"}
    t_ns, qpos, qvel = plant.state()
    torque = np.zeros(3)
    torque[axis] = 20.0
    plant.push("pelvis", (0, 0, 0), duration_ns=10**9, torque=torque)
    plant.run(1250, plant.hold)  # 0.5 s: settled again
    after = {s: (plant.ground_truth().feet[s].torque[axis], _foot_tilt(plant, s)[axis]) for s in "lr"}
    plant.pushes.clear()
    plant.set_state(qpos, qvel, t_ns // 400_000)
    joint = plant.model.joint(f"sole_{'roll' if axis == 0 else 'pitch'}_l")
    assert joint.stiffness[0] == pytest.approx(formula)
    for s in "lr":
        d_torque = after[s][0] - before[s][0]
        d_tilt = after[s][1] - before[s][1]
        assert abs(d_torque) > 1.0  # the foot really carries part of the applied torque
        assert -d_torque / d_tilt == pytest.approx(formula, rel=0.05)
