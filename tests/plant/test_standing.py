"""Standing under the joint PD hold: the base stays put, each foot carries half the weight, the IMU reads rest."""

from __future__ import annotations

import numpy as np
import pytest

from bench.plant.plant import Plant, PlantConfig
from bench.plant.sensors import G, SensorConfig
from tests.plant.conftest import GYRO_BIAS


def test_standing_five_seconds_under_pd_hold() -> None:
    plant = Plant(PlantConfig(sensors=SensorConfig.ideal(GYRO_BIAS)))
    hold = plant.reset_standing()
    z0 = plant.data.qpos[2]
    heights = []
    for _ in range(50):
        plant.run(250, hold)  # 0.1 s
        heights.append(plant.data.qpos[2])
    assert plant.t_ns == 5_000_000_000
    assert np.max(np.abs(np.array(heights) - z0)) < 0.01
    weight = plant.total_mass() * G
    readings = plant.sample_sensors()
    for side in "lr":
        fx, fy, fz = readings.foot_wrench[side][:3]
        assert fz == pytest.approx(weight / 2, rel=0.03)
        assert abs(fx) < 0.02 * weight and abs(fy) < 0.02 * weight
    truth = plant.ground_truth()
    assert truth.zmp == pytest.approx(truth.com[:2], abs=1e-3)  # static: ZMP under the centre of mass
    assert np.linalg.norm(truth.base_linear_velocity) < 1e-4


def test_accelerometer_reads_gravity_and_gyro_its_bias_at_rest(settled_plant: Plant) -> None:
    readings = settled_plant.sample_sensors()
    rot = settled_plant.data.site_xmat[settled_plant.model.site("imu").id].reshape(3, 3)
    assert readings.accel == pytest.approx(rot.T @ np.array([0.0, 0.0, G]), abs=1e-3)
    assert readings.accel[2] == pytest.approx(G, abs=0.01)
    assert readings.gyro == pytest.approx(GYRO_BIAS, abs=2e-4)  # the residual sway is below 0.01 deg/s


def test_noisy_sensors_average_to_the_truth() -> None:
    plant = Plant(PlantConfig(seed=3))
    hold = plant.reset_standing()
    plant.run(1000, hold)
    gyro, accel, fz = [], [], []
    for _ in range(2000):
        r = plant.sample_sensors()
        gyro.append(r.gyro)
        accel.append(r.accel)
        fz.append(r.foot_wrench["l"][2])
        plant.run(1, hold)
    gyro, accel = np.array(gyro), np.array(accel)
    assert np.std(gyro, axis=0).min() > 1e-4  # noise is there
    assert np.mean(gyro, axis=0) == pytest.approx(plant.gyro.bias, abs=2e-3)  # and averages to the bias
    assert np.mean(accel[:, 2]) == pytest.approx(G, abs=0.02)
    assert np.mean(fz) == pytest.approx(plant.total_mass() * G / 2, rel=0.03)
