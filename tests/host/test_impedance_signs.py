"""The sign conventions of the ankle impedance design (impedance_gains: T = −C_F·(φ_O + φ_F), ground torque on
the foot about the sole centre) checked against the plant, and the cascade's response in that convention."""

import numpy as np
import pytest

from bench.plant.plant import JOINT_INDEX, Plant, PlantConfig
from bench.plant.sensors import SensorConfig
from host_controller.ankle_impedance import AnkleImpedanceController
from host_controller.gait_parameters import GaitParameters
from host_controller.impedance_walk import ImpedanceWalkController

KNEE = 0.98
AXES = {"pitch": 1, "roll": 0}  # torque component: T_y for the sagittal, T_x for the lateral direction


def _sole_torques(plant: Plant) -> np.ndarray:
    """(T_x, T_y) of each foot [2 × 2], ground on foot about the sole centre (feet level: world = sole axes)."""
    feet = plant.ground_truth().feet
    return np.array([feet[s].torque[:2] for s in ("l", "r")])


@pytest.fixture(scope="module")
def standing() -> tuple[Plant, np.ndarray]:
    plant = Plant(PlantConfig(sensors=SensorConfig.ideal()))
    hold = plant.reset_standing(KNEE)
    plant.run(1000, hold)
    return plant, plant.state()


@pytest.mark.parametrize("axis", ["pitch", "roll"])
def test_ankle_adaptation_and_lean_load_the_sole_as_the_design_assumes(standing, axis: str) -> None:
    """φ_F > 0 (toe down / positive ankle roll) and φ_O > 0 (upper body leaning forward / to the right) both
    make the ground torque more negative (the plant's ankle yields to its joint PD, so only the sign is fixed)."""
    plant, (_, qpos, qvel) = standing
    plant.set_state(qpos, qvel, 0)
    hold = plant.reset_standing(KNEE)
    plant.set_state(qpos, qvel, 0)
    before = _sole_torques(plant)[:, AXES[axis]]
    delta = 0.002
    for side in ("l", "r"):
        hold.q_ref[JOINT_INDEX[f"ankle_{axis}_{side}"]] += delta
    plant.run(250, hold)
    after = _sole_torques(plant)[:, AXES[axis]]
    change = (after - before).sum()
    assert change < -0.5

    plant.set_state(qpos, qvel, 0)
    hold = plant.reset_standing(KNEE)
    plant.set_state(qpos, qvel, 0)
    force = (40.0, 0.0, 0.0) if axis == "pitch" else (0.0, -40.0, 0.0)  # forward / to the right (+roll)
    plant.push("torso", force, 150_000_000)
    plant.run(250, hold)
    lean = _sole_torques(plant)[:, AXES[axis]].sum() - before.sum()
    assert lean < -5.0


@pytest.mark.parametrize("axis", ["pitch", "roll"])
def test_cascade_answers_a_lean_with_a_restoring_torque_and_foot_angle(axis: str) -> None:
    """A forward / rightward lean (φ_m > 0) asks for a more negative ground torque (ZMP toward the lean), and
    the ankle adaptation that follows from the unmet demand is toe-down / positive roll (φ_c > 0), the direction
    that produces it on the plant (previous test) — from the first cycle on (K6 < 0), growing with the
    integral (K7 < 0)."""
    gains = ImpedanceWalkController(GaitParameters(n_steps=2)).gains[axis]
    controller = AnkleImpedanceController(gains, 0.24 if axis == "pitch" else 0.12)
    first = controller.update(1e-3, 0.0, 0.0, 400.0, 0.002)
    assert first > 0.0
    phi = first
    for _ in range(100):  # 0.2 s of a constant lean below the eq. 4 limit, the foot torque not following
        phi = controller.update(1e-3, 0.0, 0.0, 400.0, 0.002)
    assert controller.desired_torque < 0.0 and not controller.torque_limited
    assert controller.integral > 0.0
    assert phi > first
