"""An external push changes the robot's momentum by its impulse."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from bench.plant.plant import STEP_NS, Plant, PlantConfig
from bench.plant.sensors import SensorConfig


def _momentum(plant: Plant) -> np.ndarray:
    mujoco.mj_forward(plant.model, plant.data)
    mujoco.mj_subtreeVel(plant.model, plant.data)
    return plant.total_mass() * plant.data.subtree_linvel[plant.model.body("pelvis").id]


def test_push_in_flight_changes_momentum_by_its_impulse() -> None:
    plant = Plant(PlantConfig(sensors=SensorConfig.ideal()))
    plant.reset_standing()
    plant.data.qpos[2] += 1.0  # 1 m above the floor: only gravity and the push act
    force = np.array([30.0, -20.0, 10.0])
    duration_ns = 100 * STEP_NS  # 20 ms
    p0 = _momentum(plant)
    plant.push("torso", force, duration_ns)
    ticks = 75  # 30 ms: the push acts for the first 20 ms
    plant.run(ticks)
    elapsed = ticks * 2 * STEP_NS * 1e-9
    gravity = plant.total_mass() * plant.model.opt.gravity
    expected = force * duration_ns * 1e-9 + gravity * elapsed
    assert _momentum(plant) - p0 == pytest.approx(expected, rel=1e-6, abs=1e-6)
    assert plant.pushes == []  # over after its duration
