"""Disturbance observer: learns a disturbance torque with the Q-filter's bandwidth."""

from __future__ import annotations

import math

import pytest

from firmware_emulator.disturbance_observer import DisturbanceObserver, DisturbanceObserverConfig

T = 400e-6


def run(observer: DisturbanceObserver, inertia: float, torque, disturbance, steps: int) -> list[float]:
    """Exact discrete plant J(ω_k+1 − ω_k) = T(τ_k + d_k); the observer sees ω and the applied τ."""
    velocity, estimates, applied = 0.0, [], 0.0
    for k in range(steps):
        estimates.append(observer.update(applied, velocity))
        applied = torque(k)
        velocity += T / inertia * (applied + disturbance(k))
    return estimates


def test_constant_disturbance_is_estimated_exactly():
    obs = DisturbanceObserver(DisturbanceObserverConfig(nominal_inertia=0.1, cutoff_hz=40.0))
    est = run(obs, 0.1, lambda k: 5.0 * math.sin(0.01 * k), lambda k: -3.0, 2000)
    assert est[-1] == pytest.approx(-3.0, abs=1e-9)


def test_step_disturbance_is_learned_at_the_q_filter_bandwidth():
    cutoff = 20.0
    obs = DisturbanceObserver(DisturbanceObserverConfig(nominal_inertia=0.1, cutoff_hz=cutoff))
    est = run(obs, 0.1, lambda k: 0.0, lambda k: 2.0 if k >= 100 else 0.0, 1000)
    time_constant_steps = round(1 / (2 * math.pi * cutoff) / T)  # ≈ 20 samples
    assert est[100 + 1 + time_constant_steps] / 2.0 == pytest.approx(1 - math.exp(-1), abs=0.03)
    assert est[100] == 0.0  # causal: the step is seen one sample later


def test_inertia_error_appears_as_disturbance():
    """J_true = 1.2 J_n: the extra inertia's torque J_n·0.2·q̈ shows up in d̂ (what the loops then cancel)."""
    obs = DisturbanceObserver(DisturbanceObserverConfig(nominal_inertia=0.1, cutoff_hz=40.0))
    est = run(obs, 0.12, lambda k: 6.0, lambda k: 0.0, 2000)
    # q̈ = 6/0.12 = 50 rad/s²; nominal model expects 60 ⇒ d = 0.1·50 − 6 = −1
    assert est[-1] == pytest.approx(-1.0, abs=1e-9)


def test_estimate_is_clamped():
    obs = DisturbanceObserver(DisturbanceObserverConfig(nominal_inertia=0.1, limit=1.5))
    est = run(obs, 0.1, lambda k: 0.0, lambda k: 10.0, 2000)
    assert max(est) == 1.5
