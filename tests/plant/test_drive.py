"""The drive model: eq. 2-3 limits, thermal derating, time-variant gear friction."""

from __future__ import annotations

import numpy as np
import pytest

from bench.plant.drive import RE40, DriveConfig, Drives, GearFriction
from bench.plant.plant import JOINT_INDEX, Plant, PlantConfig
from bench.plant.sensors import SensorConfig
from firmware_emulator.wiring import JOINT_NAMES


def test_torque_limit_is_the_peak_at_rest_and_the_speed_torque_line_when_fast() -> None:
    drives = Drives(JOINT_NAMES)
    knee = JOINT_INDEX["knee_l"]
    lower, upper = drives.torque_limits(np.zeros(17))
    assert upper[knee] == pytest.approx(120.0 / 100) and lower[knee] == pytest.approx(-1.2)
    omega = 7000 * 2 * np.pi / 60  # near no-load speed: the supply voltage limits the torque
    lower, upper = drives.torque_limits(np.full(17, omega))
    k, r = RE40.torque_constant, RE40.terminal_resistance
    assert upper[knee] == pytest.approx(k * (48.0 - k * omega) / r)
    assert lower[knee] == -1.2  # braking is still limited by the peak torque


def test_rotor_speed_limit_blocks_further_acceleration() -> None:
    drives = Drives(JOINT_NAMES, DriveConfig(supply_voltage=200.0))  # a supply that could overspeed the rotor
    limit = 12000 * 2 * np.pi / 60
    speed = np.full(17, 1.01 * limit / drives.ratio)  # joint speed just above eq. 2
    torque = drives.motor_torque(np.full(17, 10.0), np.ones(17, bool), speed)
    assert np.all(torque <= 0.0) and np.all(drives.state.speed_limited)
    braking = drives.motor_torque(np.full(17, -10.0), np.ones(17, bool), speed)
    assert np.all(braking < 0.0)


def test_amplifier_disable_gives_no_torque() -> None:
    drives = Drives(JOINT_NAMES)
    enable = np.ones(17, bool)
    enable[3] = False
    torque = drives.motor_torque(np.full(17, 5.0), enable, np.zeros(17))
    assert torque[3] == 0.0 and torque[0] == pytest.approx(5.0 / 100)


def test_winding_heats_at_peak_current_and_derates_the_torque() -> None:
    drives = Drives(JOINT_NAMES)
    cmd, on, rest = np.full(17, 1000.0), np.ones(17, bool), np.zeros(17)
    for _ in range(2000):  # 20 s at peak torque
        drives.motor_torque(cmd, on, rest)
        drives.advance_thermal(0.01)
    knee = JOINT_INDEX["knee_l"]
    assert drives.state.winding_temperature[knee] > DriveConfig().derating_start
    assert drives.state.motor_torque[knee] < 1.2 * 0.9
    assert drives.state.torque_limited[knee]


def test_gear_friction_changes_at_run_time_from_a_schedule() -> None:
    plant = Plant(PlantConfig(sensors=SensorConfig.ideal()))
    hold = plant.reset_standing()
    sticky = GearFriction(coulomb=50.0, viscous=5.0)
    plant.friction_schedule = lambda t_ns: {"knee_l": sticky} if t_ns >= 4_000_000 else {}
    plant.run(5, hold)
    assert plant.gear_friction("knee_l").coulomb == pytest.approx(3.6)  # the model's initial value
    plant.run(10, hold)
    assert plant.gear_friction("knee_l") == sticky
    dof = plant.dof_index[JOINT_INDEX["knee_l"]]
    assert plant.model.dof_frictionloss[dof] == 50.0
