"""Joint controller: documented step rise time, zero steady-state error thanks to the friction observer,
velocity and torque modes, clamping to eq. 1-3 with the JointStatus bits."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from canbus.protocol import ControlMode, JointStatus
from firmware_emulator.encoder import EncoderConfig, EncoderEvaluator
from firmware_emulator.joint_config import joint_config_table
from firmware_emulator.joint_controller import JointControlDesign, JointController, step_rise_time

from .simulated_joint import SimulatedJoint

T = 400e-6
HOST_STEPS = 5  # host cycle 2 ms = 5 board periods
KNEE = joint_config_table()["knee_l"]


def plant_for(joint=KNEE, **kwargs) -> SimulatedJoint:
    """The joint with 20 % more inertia than nominal (link), gear friction and a gravity load."""
    defaults = dict(inertia=joint.reflected_inertia * 1.2, coulomb=4.0, viscous=2.0)
    return SimulatedJoint(**(defaults | kwargs))


def run_position_step(design: JointControlDesign, plant: SimulatedJoint, step: float, duration: float = 0.6):
    """Hold 0 for 0.1 s, then a position step at the host rate; returns (time after step, positions)."""
    ctrl = JointController(KNEE, design)
    enc = EncoderEvaluator(EncoderConfig(KNEE.gear_ratio))
    ctrl.set_mode(ControlMode.POSITION, 0.0)
    n0, n = round(0.1 / T), round(duration / T)
    positions = np.empty(n)
    for k in range(n):
        if k % HOST_STEPS == 0:
            ctrl.set_setpoint(step if k >= n0 else 0.0)
        q, qd = enc.update(plant.encoder_count(KNEE.radians_per_count))
        plant.advance(ctrl.update(q, qd), T)
        positions[k] = plant.position
    return (np.arange(n) - n0) * T, positions


def rise_time(t: np.ndarray, y: np.ndarray, final: float) -> float:
    after = t >= 0
    t, y = t[after], y[after] / final
    return float(t[np.argmax(y >= 0.9)] - t[np.argmax(y >= 0.1)])


def test_position_step_has_the_documented_rise_time_and_no_steady_state_error():
    design = JointControlDesign()
    step = 0.02
    t, q = run_position_step(design, plant_for(load=-15.0), step)
    documented = step_rise_time(design)
    assert documented == pytest.approx(0.0327, abs=5e-4)  # 12 Hz, ζ = 0.8 (module docstring)
    assert rise_time(t, q, step) == pytest.approx(documented, rel=0.15)
    assert (q.max() - step) / step < 0.1  # ζ = 0.8 ⇒ 1.5 % nominal
    assert abs(q[-1] - step) <= 2 * KNEE.radians_per_count


def test_without_friction_observer_friction_leaves_an_error():
    step = 0.02
    with_obs = run_position_step(JointControlDesign(), plant_for(), step)[1]
    without = run_position_step(JointControlDesign(friction_observer=False), plant_for(), step)[1]
    coulomb_band = plant_for().coulomb / JointController(KNEE).gains.kp  # PD stops where |K_p e| ≤ F_c
    assert abs(with_obs[-1] - step) <= 2 * KNEE.radians_per_count
    assert abs(without[-1] - step) > 0.25 * coulomb_band  # measured 0.30 band = 20 counts
    assert abs(without[-1] - step) > 5 * abs(with_obs[-1] - step)


def test_velocity_mode_tracks_the_setpoint_despite_friction():
    ctrl = JointController(KNEE)
    plant = plant_for(load=-10.0)
    enc = EncoderEvaluator(EncoderConfig(KNEE.gear_ratio))
    ctrl.set_mode(ControlMode.VELOCITY, 0.0)
    ctrl.set_setpoint(velocity=1.0)
    speeds = []
    for _ in range(round(0.4 / T)):
        q, qd = enc.update(plant.encoder_count(KNEE.radians_per_count))
        plant.advance(ctrl.update(q, qd), T)
        speeds.append(plant.velocity)
    assert np.mean(speeds[-250:]) == pytest.approx(1.0, rel=0.01)


def test_position_setpoint_is_clamped_to_eq_1():
    ctrl = JointController(KNEE)
    ctrl.set_mode(ControlMode.POSITION, 0.0)
    flags = ctrl.set_setpoint(position=math.radians(150.0))
    assert flags == JointStatus.POSITION_LIMIT
    assert ctrl.target_position == KNEE.position_max
    ctrl.update(0.0, 0.0)
    assert ctrl.status & JointStatus.POSITION_LIMIT
    assert not ctrl.set_setpoint(position=0.1)
    ctrl.update(0.0, 0.0)
    assert not ctrl.status & JointStatus.POSITION_LIMIT


def test_velocity_is_limited_to_the_rotor_speed_limit():
    """Eq. 2: q̇_r clamped, and a large step becomes a ramp at 12000 rpm / N that the joint follows."""
    ctrl = JointController(KNEE)
    assert ctrl.set_setpoint(velocity=50.0) == JointStatus.VELOCITY_LIMIT
    assert ctrl.target_velocity == pytest.approx(12000 * 2 * math.pi / 60 / 100)

    ctrl = JointController(KNEE, replace(JointControlDesign(), bandwidth_hz=5.0))
    plant = plant_for(coulomb=0.5, viscous=0.0)
    enc = EncoderEvaluator(EncoderConfig(KNEE.gear_ratio))
    ctrl.set_mode(ControlMode.POSITION, 0.0)
    ctrl.set_setpoint(position=1.5)
    seen, speeds = JointStatus(0), []
    for k in range(round(0.6 / T)):
        if k % HOST_STEPS == 0:
            ctrl.set_setpoint(position=1.5)
        q, qd = enc.update(plant.encoder_count(KNEE.radians_per_count))
        plant.advance(ctrl.update(q, qd), T)
        seen |= ctrl.status
        speeds.append(plant.velocity)
    assert seen & JointStatus.VELOCITY_LIMIT
    assert max(speeds) <= KNEE.velocity_max * 1.02
    assert ctrl.reference == pytest.approx(1.5)


def test_torque_is_clamped_to_eq_3_and_scaled_by_the_ramp():
    ctrl = JointController(KNEE)
    ctrl.set_mode(ControlMode.TORQUE, 0.0)
    ctrl.set_setpoint(torque=500.0)
    assert ctrl.update(0.0, 0.0) == KNEE.torque_max
    assert ctrl.status == JointStatus.TORQUE_LIMIT
    ctrl.set_setpoint(torque=-50.0)
    assert ctrl.update(0.0, 0.0, torque_scale=0.25) == pytest.approx(-12.5)
    assert ctrl.status == JointStatus(0)
    # eq. 3 depends on speed: no driving torque at the speed limit, braking torque always
    assert ctrl.update(0.0, -KNEE.velocity_max) == 0.0
    assert ctrl.update(0.0, KNEE.velocity_max) == -50.0
    assert ctrl.update(0.0, 0.0, derating=0.5) == -50.0
    ctrl.set_setpoint(torque=-100.0)
    assert ctrl.update(0.0, 0.0, derating=0.5) == -60.0


def test_torque_mode_adds_the_nominal_friction_model():
    design = JointControlDesign(coulomb_friction=3.0, viscous_friction=1.0)
    ctrl = JointController(KNEE, design)
    ctrl.set_mode(ControlMode.TORQUE, 0.0)
    ctrl.set_setpoint(torque=10.0)
    assert ctrl.update(0.0, 2.0) == pytest.approx(10.0 + 3.0 + 2.0)
    assert ctrl.update(0.0, -2.0) == pytest.approx(10.0 - 3.0 - 2.0)


def test_reference_is_extrapolated_for_one_host_cycle_then_stale():
    ctrl = JointController(KNEE)
    ctrl.set_mode(ControlMode.POSITION, 0.1)
    ctrl.set_setpoint(position=0.1, velocity=1.0)
    references = []
    for _ in range(10):
        ctrl.update(0.1, 0.0)
        references.append(ctrl.reference)
    # 0.1 at the setpoint, + 1 rad/s · 0.4 ms per period, for at most 2 ms
    assert references[:6] == pytest.approx([0.1 + 1.0 * T * i for i in range(6)])
    assert references[-1] == pytest.approx(0.1 + 2e-3)
    assert ctrl.status & JointStatus.SETPOINT_STALE


def test_hold_captures_the_position_and_mode_off_gives_no_torque():
    ctrl = JointController(KNEE)
    ctrl.set_mode(ControlMode.VELOCITY, 0.3)
    ctrl.hold(0.3)
    assert ctrl.mode == ControlMode.POSITION
    assert ctrl.update(0.3, 0.0) == pytest.approx(0.0, abs=1e-12)
    assert ctrl.update(0.31, 0.0) < 0.0
    ctrl.set_mode(ControlMode.OFF, 0.31)
    assert ctrl.update(0.5, 1.0) == 0.0
