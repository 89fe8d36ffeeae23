"""Sensor physics: encoder quantization, reference mark, gyro range/bandwidth, seeded noise."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from bench.plant.plant import JOINT_INDEX, Plant, PlantConfig
from bench.plant.sensors import (
    COUNTS_PER_MOTOR_REV,
    DEG,
    Gyro,
    SensorConfig,
    encoder_counts,
    reference_mark,
)


@given(count=st.integers(-400_000, 400_000), frac=st.floats(0.001, 0.999), ratio=st.sampled_from([100, 160]))
def test_encoder_counts_are_exactly_quantized(count: int, frac: float, ratio: int) -> None:
    q = (count + frac) * 2 * np.pi / (ratio * COUNTS_PER_MOTOR_REV)  # strictly inside count's cell
    assert encoder_counts(np.array([q]), np.array([ratio]))[0] == count


def test_plant_encoder_reads_the_joint_angle_in_counts() -> None:
    plant = Plant(PlantConfig(sensors=SensorConfig.ideal()))
    plant.reset_standing(knee=0.4)
    counts = plant.sample_sensors().encoder_counts
    assert counts.dtype == np.int64
    knee = JOINT_INDEX["knee_l"]
    assert counts[knee] == int(np.floor(0.4 * 100 * 2000 / (2 * np.pi)))  # 12732 counts at 0.4 rad
    assert counts[JOINT_INDEX["hip_pitch_l"]] == int(np.floor(-0.2 * 100 * 2000 / (2 * np.pi)))


def test_reference_mark_spans_one_motor_revolution_around_zero() -> None:
    counts = np.array([-1001, -1000, 0, 999, 1000])
    assert list(reference_mark(counts)) == [False, True, True, True, False]


def test_gyro_saturates_and_has_85_hz_bandwidth() -> None:
    gyro = Gyro(SensorConfig.ideal(), np.random.default_rng(0))
    dt = 1e-4
    tau = 1 / (2 * np.pi * 85.0)
    t, out = 0.0, 0.0
    while t < tau - 1e-12:
        out = gyro.update(np.array([1.0, 0.0, 0.0]), dt)[0]
        t += dt
    assert out == pytest.approx(1 - np.exp(-t / tau), rel=1e-9)  # first-order step response
    for _ in range(200):
        out = gyro.update(np.array([5.0, -5.0, 0.0]), dt)
    assert out[:2] == pytest.approx([150 * DEG, -150 * DEG])


def _noisy_samples(seed: int) -> np.ndarray:
    plant = Plant(PlantConfig(seed=seed))
    plant.reset_standing()
    samples = []
    for _ in range(20):
        r = plant.sample_sensors()
        samples.append(np.concatenate([r.gyro, r.accel, r.foot_wrench["l"], r.motor_current]))
        plant.advance_tick()
    return np.array(samples)


def test_noise_is_seeded() -> None:
    a, b, c = _noisy_samples(1), _noisy_samples(1), _noisy_samples(2)
    assert np.array_equal(a, b)
    assert not np.allclose(a, c)
