import mujoco
import pytest

from bench.plant.plant import Plant, PlantConfig
from bench.plant.sensors import SensorConfig
from bench.plant.terrain import TerrainBox, staircase


def test_robot_stands_on_a_box_at_its_height() -> None:
    plant = Plant(PlantConfig(sensors=SensorConfig.ideal(), terrain=staircase([0.5, 1.0], [0.02, 0.05])))
    flat = Plant(PlantConfig(sensors=SensorConfig.ideal()))
    hold = plant.reset_standing(0.9)
    flat_hold = flat.reset_standing(0.9)
    plant.data.qpos[0] = 1.3
    plant.data.qpos[2] += 0.05
    mujoco.mj_forward(plant.model, plant.data)
    plant.run(500, hold)
    flat.run(500, flat_hold)
    gt, ref = plant.ground_truth(), flat.ground_truth()
    assert gt.base_position[2] - ref.base_position[2] == pytest.approx(0.05, abs=0.002)
    total = gt.feet["l"].force[2] + gt.feet["r"].force[2]
    assert total == pytest.approx(plant.total_mass() * 9.81, rel=0.02)


def test_terrain_is_validated() -> None:
    with pytest.raises(ValueError):
        TerrainBox(1.0, 0.5, 0.02)
    with pytest.raises(ValueError):
        staircase([0.5, 1.0], [0.04, 0.02])
