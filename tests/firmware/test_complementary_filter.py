"""Complementary filter (section II-C, Fig. 3): identity for the true angle, bias and acceleration rejection,
frequency response of both paths against τs/(τs+1) and 1/(τs+1)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from firmware_emulator.complementary_filter import ComplementaryFilter, ComplementaryFilterConfig

G = 9.81
T = 400e-6


def tilted_gravity(roll: float, pitch: float) -> tuple[float, float, float]:
    """Specific force at rest in the torso frame for Z-Y-X angles (yaw irrelevant)."""
    return (-G * math.sin(pitch), G * math.sin(roll) * math.cos(pitch), G * math.cos(roll) * math.cos(pitch))


def run(filt: ComplementaryFilter, gyro, accel, steps: int) -> np.ndarray:
    out = np.empty((steps, 3))
    for k in range(steps):
        out[k] = filt.update(gyro(k * T), accel(k * T))
    return out


def test_true_motion_is_reproduced_exactly():
    """Gyro = true body rates, accelerometer = true gravity direction ⇒ the estimate is the true angle."""
    filt = ComplementaryFilter(ComplementaryFilterConfig(time_constant=0.5))

    def angles(t):
        return 0.3 * math.sin(2 * math.pi * 0.7 * t), 0.2 * math.sin(2 * math.pi * 1.3 * t + 0.5)

    def rates(t):
        roll, _ = angles(t)
        roll_rate = 0.3 * 2 * math.pi * 0.7 * math.cos(2 * math.pi * 0.7 * t)
        pitch_rate = 0.2 * 2 * math.pi * 1.3 * math.cos(2 * math.pi * 1.3 * t + 0.5)
        # body rates for zero yaw rate: p = φ̇, q = θ̇ cosφ, r = −θ̇ sinφ
        return roll_rate, pitch_rate * math.cos(roll), -pitch_rate * math.sin(roll)

    steps = round(3.0 / T)
    out = run(filt, rates, lambda t: tilted_gravity(*angles(t)), steps)
    truth = np.array([angles(k * T) for k in range(steps)])
    assert np.max(np.abs(out[:, :2] - truth)) < 2e-5
    assert np.max(np.abs(out[:, 2])) < 2e-3  # no yaw from pure tilting


@pytest.mark.parametrize("tau", [0.25, 1.0])
def test_constant_gyro_bias_gives_bounded_error_bias_times_tau(tau):
    bias = math.radians(0.5)
    filt = ComplementaryFilter(ComplementaryFilterConfig(time_constant=tau))
    out = run(filt, lambda t: (bias, -bias, 0.0), lambda t: (0.0, 0.0, G), round(10 * tau / T))
    expected = bias * tau  # final value of b·τs/(τs+1)·1/s
    assert out[-1, 0] == pytest.approx(expected, rel=1e-3)
    assert out[-1, 1] == pytest.approx(-expected, rel=1e-3)
    assert np.max(np.abs(out[:, 0])) <= expected * 1.0001  # first-order approach: never beyond b·τ


def test_yaw_is_the_integrated_gyro_and_drifts_with_bias():
    """Documented: no reference for yaw, so a z bias drifts without bound (unlike roll and pitch)."""
    bias = math.radians(0.5)
    filt = ComplementaryFilter(ComplementaryFilterConfig(time_constant=0.25))
    out = run(filt, lambda t: (0.0, 0.0, bias), lambda t: (0.0, 0.0, G), round(4.0 / T))
    assert out[-1, 2] == pytest.approx(bias * (len(out) - 1) * T, rel=1e-6)
    filt.reset_yaw()
    assert filt.yaw == 0.0


def test_linear_acceleration_pulse_is_low_passed():
    """A forward acceleration a for d seconds tilts the accelerometer angle by −atan(a/g); the estimate sees
    at most atan(a/g)·(1 − e^(−d/τ)) of it and then returns to zero."""
    tau, a, d = 0.5, 3.0, 0.1
    filt = ComplementaryFilter(ComplementaryFilterConfig(time_constant=tau))

    def accel(t):
        return (a if 0.5 <= t < 0.5 + d else 0.0, 0.0, G)

    out = run(filt, lambda t: (0.0, 0.0, 0.0), accel, round((0.5 + d + 5 * tau) / T))
    bound = math.atan(a / G) * (1 - math.exp(-d / tau))
    peak = -np.min(out[:, 1])
    assert bound * 0.98 < peak <= bound * 1.001
    assert peak < 0.2 * math.atan(a / G)  # the raw accelerometer angle would be 5x larger
    assert abs(out[-1, 1]) < 0.01 * bound
    assert np.max(np.abs(out[:, 0])) < 1e-12  # no roll from a forward acceleration


def measured_response(filt: ComplementaryFilter, freq: float, path: str, tau: float) -> complex:
    """Complex response roll_estimate / input angle at ``freq``, fitted over whole periods after the transient."""
    amp, w = 0.05, 2 * math.pi * freq
    if path == "gyro":
        gyro = lambda t: (amp * w * math.cos(w * t), 0.0, 0.0)  # noqa: E731
        accel = lambda t: (0.0, 0.0, G)  # noqa: E731
    else:
        gyro = lambda t: (0.0, 0.0, 0.0)  # noqa: E731
        accel = lambda t: tilted_gravity(amp * math.sin(w * t), 0.0)  # noqa: E731
    settle = 10 * tau
    periods = max(2, math.ceil(1.0 * freq))
    steps = round((settle + periods / freq) / T)
    out = run(filt, gyro, accel, steps)[:, 0]
    t = np.arange(steps) * T
    m = t >= steps * T - periods / freq
    basis = np.column_stack([np.sin(w * t[m]), np.cos(w * t[m])])
    (s, c), *_ = np.linalg.lstsq(basis, out[m], rcond=None)
    return complex(s, c) / amp  # input is amp·sin(ωt) ↔ 1 + 0j


@pytest.mark.parametrize("freq", [0.1, 0.64, 2.0, 10.0])
def test_frequency_response_matches_high_and_low_pass(freq):
    tau = 0.25  # corner 1/(2πτ) = 0.64 Hz
    s = 2j * math.pi * freq
    for path, analytic in (("gyro", tau * s / (tau * s + 1)), ("acc", 1 / (tau * s + 1))):
        measured = measured_response(ComplementaryFilter(ComplementaryFilterConfig(time_constant=tau)), freq, path, tau)
        assert abs(measured) == pytest.approx(abs(analytic), rel=5e-3), path
        assert np.angle(measured) == pytest.approx(np.angle(analytic), abs=5e-3), path


def test_a_sample_in_free_fall_does_not_initialise_the_tilt():
    f = ComplementaryFilter(ComplementaryFilterConfig(time_constant=1.0, sample_period=4e-4))
    assert f.update((0.0, 0.0, 0.0), (0.0, 0.3, 0.1)) == (0.0, 0.0, 0.0)  # |f| ≈ 0: robot not yet on the ground
    tilt = 0.1
    roll, _, _ = f.update((0.0, 0.0, 0.0), (0.0, 9.81 * math.sin(tilt), 9.81 * math.cos(tilt)))
    assert roll == pytest.approx(tilt, abs=1e-6)  # aligned by the first plausible gravity vector
