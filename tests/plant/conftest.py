"""Fixtures of the plant tests: a plant standing under the joint PD hold (noise-free unless asked)."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest

from bench.plant.plant import Plant, PlantConfig
from bench.plant.sensors import SensorConfig

GYRO_BIAS = (0.01, -0.02, 0.005)  # rad/s


@pytest.fixture(scope="module")
def settled_plant() -> Plant:
    """Ideal sensors with a known gyro bias, standing 1 s under the PD hold."""
    plant = Plant(PlantConfig(sensors=SensorConfig.ideal(GYRO_BIAS)))
    hold = plant.reset_standing()
    plant.run(2500, hold)
    plant.hold = hold  # type: ignore[attr-defined]
    return plant
