"""Encoder evaluation: counts → joint angle, counter wrap, velocity, reference mark."""

from __future__ import annotations

import math

import pytest

from firmware_emulator.encoder import EncoderConfig, EncoderEvaluator
from firmware_emulator.joint_config import joint_config_table

HIP_ROLL = joint_config_table()["hip_roll_l"]  # N = 160: 320000 counts per joint revolution


def test_one_joint_revolution_is_2000_n_counts():
    enc = EncoderEvaluator(EncoderConfig(HIP_ROLL.radians_per_count, counter_bits=None))
    assert enc.update(2000 * 160)[0] == pytest.approx(2 * math.pi)
    assert enc.update(-1)[0] == pytest.approx(-2 * math.pi / 320000)


def test_16_bit_counter_wrap_is_unwrapped():
    wrapped = EncoderEvaluator(EncoderConfig(HIP_ROLL.radians_per_count, counter_bits=16))
    plain = EncoderEvaluator(EncoderConfig(HIP_ROLL.radians_per_count, counter_bits=None))
    count = -1000
    for _ in range(2000):  # 150 counts per sample, ≈ 4.6 wraps forward then back
        count += 150 if _ < 1000 else -150
        assert wrapped.update(count & 0xFFFF) == pytest.approx(plain.update(count))
    assert wrapped.position == pytest.approx(-1000 * HIP_ROLL.radians_per_count)


def test_velocity_estimate_converges_to_the_true_speed():
    speed = 0.5  # rad/s at the joint, ≈ 0.6 counts per sample at N = 100
    knee = joint_config_table()["knee_l"]
    enc = EncoderEvaluator(EncoderConfig(knee.radians_per_count, velocity_cutoff_hz=50.0))
    samples = 2500
    velocities = []
    for k in range(samples):
        q = speed * k * 400e-6
        velocities.append(enc.update(math.floor(q / knee.radians_per_count))[1])
    tail = velocities[samples // 2 :]
    assert sum(tail) / len(tail) == pytest.approx(speed, rel=0.01)
    assert max(abs(v - speed) for v in tail) < 0.05  # quantization (0.079 rad/s per count) averaged


def test_reference_mark_sets_the_offset():
    k = HIP_ROLL.radians_per_count
    enc = EncoderEvaluator(EncoderConfig(k, reference_angle=math.radians(10.0)))
    enc.update(5000)
    assert not enc.referenced
    position, _ = enc.update(5100, reference_count=5040)  # mark passed at count 5040
    assert enc.referenced
    assert position == pytest.approx(math.radians(10.0) + 60 * k)
    assert enc.update(5040)[0] == pytest.approx(math.radians(10.0))


def test_reference_mark_across_a_counter_wrap():
    k = HIP_ROLL.radians_per_count
    enc = EncoderEvaluator(EncoderConfig(k, reference_angle=0.0))
    enc.update(65500)
    position, _ = enc.update(30, reference_count=65530)  # wrapped between mark and sample
    assert position == pytest.approx(36 * k)
