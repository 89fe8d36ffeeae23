"""Ankle torque loop (section III-C, Fig. 6): a rectangular foot-torque reference tracked at 0.4 ms against an
ankle drive (reflected inertia, gear friction) on a compliant contact C_F, through the 250 Hz F/T filter."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

from firmware_emulator.ankle_torque_controller import (
    AnkleTorqueController,
    AnkleTorqueDesign,
    nominal_step_response,
    sole_torques,
)
from firmware_emulator.crossover_filter import CrossoverFilter
from firmware_emulator.encoder import EncoderConfig, EncoderEvaluator
from firmware_emulator.joint_config import joint_config_table

from .simulated_joint import SimulatedJoint

T = 400e-6
JOINTS = joint_config_table()
ROLL, PITCH = JOINTS["ankle_roll_l"], JOINTS["ankle_pitch_l"]
FZ = 200.0  # N, standing on one foot

RISE_TIME_BOUND = 0.025  # s, 10-90 %, for C_F in 1500-3000 N·m/rad (nominal design: 10.6 ms at 2000)
OVERSHOOT_BOUND = 0.10


def reference(t: float) -> tuple[float, float]:
    """Rectangular references like Fig. 6: T_y 0 → +10 → −10 N·m, T_x 0 → −5 N·m (ankle_roll)."""
    ty = 0.0 if t < 0.1 else (10.0 if t < 0.4 else -10.0)
    tx = -5.0 if t >= 0.25 else 0.0
    return tx, ty


def simulate(
    stiffness: float, design: AnkleTorqueDesign, lever: float = 0.0, duration: float = 0.7, coulomb: float = 3.0
):
    """Both ankle axes on the contact; returns time, references (n, 2), measured sole torques (n, 2), torques."""
    rng = random.Random(7)
    ctrl = AnkleTorqueController(ROLL, PITCH, design)
    ft_filter = CrossoverFilter()
    axes = [ROLL, PITCH]
    plants = [
        SimulatedJoint(
            inertia=j.reflected_inertia * 1.1 + 0.003,
            coulomb=coulomb,
            viscous=1.5,
            load=lever,
            stiffness=stiffness,
            contact_damping=5.0,
        )
        for j in axes
    ]
    encoders = [EncoderEvaluator(EncoderConfig(j.radians_per_count)) for j in axes]
    n = round(duration / T)
    refs, measured, torques = np.empty((n, 2)), np.empty((n, 2)), np.empty((n, 2))
    for k in range(n):
        tx_ref, ty_ref = reference(k * T)
        tx, ty = (p.contact_torque() for p in plants)
        wrench = [0.0, 0.0, FZ + rng.gauss(0, 1.0), tx + rng.gauss(0, 0.1), ty + rng.gauss(0, 0.1), 0.0]
        velocities = [
            e.update(p.encoder_count(j.radians_per_count))[1] for e, p, j in zip(encoders, plants, axes, strict=True)
        ]
        command = ctrl.update(ft_filter.update(wrench), tx_ref, ty_ref, *velocities)
        for plant, torque in zip(plants, command, strict=True):
            plant.advance(torque, T)
        refs[k], measured[k], torques[k] = (tx_ref, ty_ref), (tx, ty), command
    return np.arange(n) * T, refs, measured, torques


def step_figures(t, y, t0, t1, y0, y1) -> tuple[float, float, float]:
    """(10-90 % rise time, overshoot fraction, final error fraction) of the segment [t0, t1)."""
    m = (t >= t0) & (t < t1)
    ts, ys = t[m] - t0, (y[m] - y0) / (y1 - y0)
    rise = ts[np.argmax(ys >= 0.9)] - ts[np.argmax(ys >= 0.1)]
    return float(rise), float(ys.max() - 1.0), float(np.mean(ys[-100:]) - 1.0)


def test_nominal_design_figures():
    omega, rise, overshoot = nominal_step_response(PITCH.reflected_inertia, AnkleTorqueDesign())
    assert omega == pytest.approx(200.0)  # √(2000·2/0.1)
    assert rise == pytest.approx(0.0106, abs=2e-4)
    assert overshoot == pytest.approx(0.046, abs=1e-3)


@pytest.mark.parametrize("stiffness", [1500.0, 3000.0])
def test_rectangular_reference_is_tracked(stiffness):
    t, _, measured, _ = simulate(stiffness, AnkleTorqueDesign())
    for t0, t1, y0, y1 in ((0.1, 0.4, 0.0, 10.0), (0.4, 0.7, 10.0, -10.0)):
        rise, overshoot, final = step_figures(t, measured[:, 1], t0, t1, y0, y1)
        assert 0.0 < rise < RISE_TIME_BOUND
        assert overshoot < OVERSHOOT_BOUND
        assert abs(final) < 0.01
    rise, overshoot, final = step_figures(t, measured[:, 0], 0.25, 0.7, 0.0, -5.0)
    assert 0.0 < rise < RISE_TIME_BOUND
    assert overshoot < OVERSHOOT_BOUND
    assert abs(final) < 0.02


def test_observer_removes_a_constant_disturbance():
    """A constant torque on the ankle (e.g. the horizontal force's lever about the joint): zero error with the
    observer; without it (Q bandwidth ≈ 0) the P loop leaves d/(1 + K_T)."""
    lever = 4.0
    with_obs = simulate(2000.0, AnkleTorqueDesign(), lever=lever, duration=0.4)
    without = simulate(2000.0, AnkleTorqueDesign(observer_cutoff_hz=1e-9), lever=lever, duration=0.4)
    error_with = abs(np.mean(with_obs[2][-100:, 1]) - 10.0)
    error_without = abs(np.mean(without[2][-100:, 1]) - 10.0)
    assert error_with < 0.05
    assert error_without > 0.5 * lever / 2


def test_joint_torque_holds_the_opposite_of_the_foot_torque():
    """Documented mapping: T_x ↔ ankle_roll, T_y ↔ ankle_pitch, joint torque ≈ −T at steady state."""
    _, _, _, torques = simulate(2000.0, AnkleTorqueDesign(), duration=0.4, coulomb=0.0)
    assert np.mean(torques[-100:, 1]) == pytest.approx(-10.0, abs=0.05)
    assert np.mean(torques[-100:, 0]) == pytest.approx(5.0, abs=0.05)


def test_references_are_clamped_to_the_contact_limits_of_eq_4():
    ctrl = AnkleTorqueController(ROLL, PITCH)
    ctrl.update([0.0, 0.0, 100.0, 0.0, 0.0, 0.0], 20.0, -20.0, 0.0, 0.0)
    assert ctrl.reference == pytest.approx((0.5 * 100 * 0.12, -0.5 * 100 * 0.24))
    assert ctrl.reference_limited
    ctrl.update([0.0, 0.0, -5.0, 0.0, 0.0, 0.0], 3.0, 3.0, 0.0, 0.0)  # foot in the air
    assert ctrl.reference == (0.0, 0.0)
    ctrl.update([0.0, 0.0, 100.0, 0.0, 0.0, 0.0], 1.0, 1.0, 0.0, 0.0)
    assert not ctrl.reference_limited


def test_sole_torques_include_the_sensor_height_lever():
    fx, fy, h = 30.0, -20.0, 0.05
    tx, ty = sole_torques([fx, fy, 200.0, 1.0, 2.0, 0.1], sensor_height=h)
    # T_sole = T_sensor + (r_sensor − r_sole) × F with r_sensor − r_sole = (0, 0, h)
    expected = np.array([1.0, 2.0, 0.1]) + np.cross([0.0, 0.0, h], [fx, fy, 200.0])
    assert (tx, ty) == pytest.approx(tuple(expected[:2]))
    assert math.isclose(tx, 2.0)
