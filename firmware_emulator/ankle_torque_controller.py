"""Foot torque control on the ankle board (section III-C, Fig. 6): track T_x, T_y with the ankle joints.

The ankle board evaluates the foot's F/T sensor (filtered at 250 Hz, :mod:`firmware_emulator.crossover_filter`)
and closes the torque loop at 0.4 ms. The tracked torques are the ground's torques on the foot about the sole
centre (docs/conventions.md, eq. 4), from the sensor wrench at the sensor origin a height h above the sole:
T_x = T_x,s − h·F_y, T_y = T_y,s + h·F_x.

Mapping to the joints, the same for both feet: T_x ↔ ``ankle_roll`` (axis x), T_y ↔ ``ankle_pitch`` (axis y).
With the foot on the ground the ground's torque acts on the joint with the same sign, J q̈ = τ + T, so holding a
foot torque T takes the joint torque τ = −T (e.g. toe-down, positive ankle pitch torque, gives negative T_y).

Per axis, with K_T the torque-error gain, B a joint damping and d̂ a
:class:`~firmware_emulator.disturbance_observer.DisturbanceObserver` estimate (known torque: the applied joint
torque plus the measured T):

    τ = −(1 + K_T)·T_ref + K_T·T − B·q̇ − d̂.

The observer cancels gear friction, the lever of the horizontal forces about the joint and inertia errors, so
the drive acts as the nominal inertia J_n; against a contact of stiffness C_F (T = −C_F q) the closed loop is

    T/T_ref = ω_T² / (s² + 2ζ_T ω_T s + ω_T²),   ω_T = √(C_F(1 + K_T)/J_n),   B = 2ζ_T √(J_n C_F (1 + K_T)),

with unit DC gain (zero steady-state error without an integrator). B is designed per axis for a nominal C_F
(``contact_stiffness``: about x for roll, about y for pitch); the real stiffness varies with the foot's load,
which moves ω_T by √(C_F/C_F,nominal) and ζ_T by its inverse. :func:`nominal_step_response` gives the documented
rise time and overshoot.

Choosing K_T: on a soft contact (C_F of the order 10³ N·m/rad, the default) K_T = 1 doubles the loop's
stiffness and speeds it up. On a stiff sole the passive mode √(C_F/J_n) is already fast (C_F = 1.4·10⁵ N·m/rad
and J_n = 0.33 kg·m² give 100 Hz) and, behind the 250 Hz filter and one sample of delay, K_T > 0 destabilizes it
when C_F doubles; there use K_T = 0: feed-forward −T_ref, damping B and the observer, which still closes the loop
on the measured torque and leaves no steady-state error. tests/firmware/test_ankle_torque_controller.py checks
both settings against a ×2 stiffness error.

Before tracking, T_ref is clamped to the contact limits of eq. 4 with the measured normal force
(|T_x| ≤ 0.5 F_z l_y, |T_y| ≤ 0.5 F_z l_x, F_z ≥ 0), so a foot in the air is commanded zero torque.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from firmware_emulator.disturbance_observer import DisturbanceObserver, DisturbanceObserverConfig
from firmware_emulator.joint_config import JointConfig
from firmware_emulator.step_response import second_order_overshoot, second_order_rise_time


@dataclass(frozen=True)
class AnkleTorqueDesign:
    """Design of the foot torque loop (both axes alike).

    ``torque_gain``: K_T; ``damping``: ζ_T at ``contact_stiffness`` (C_F about x, C_F about y; N·m/rad);
    ``observer_cutoff_hz``: Q; ``damping_highpass_hz``: corner of a first-order high-pass on the q̇ of the damping
    term (0: none). With the foot on the ground the contact mode is fast (≈ 100 Hz on a stiff sole) while the
    body sways slowly over the foot; undamped by the high-pass, B·q̇ of a sway at constant q̇ is a steady torque
    error (B = 300 N·m·s/rad on the stiff sole: 0.01 rad/s of sway costs 3 N·m). A corner of a few Hz keeps the
    damping of the contact mode (1° of phase at 100 Hz for 2 Hz) and lets the sway through without error;
    ``foot_length``/``foot_width``: l_x, l_y of eq. 4 (m); ``sensor_height``: F/T origin above the sole (m).
    """

    torque_gain: float = 1.0
    damping: float = 0.7
    contact_stiffness: tuple[float, float] = (2000.0, 2000.0)
    observer_cutoff_hz: float = 40.0
    damping_highpass_hz: float = 0.0
    sample_period: float = 400e-6
    foot_length: float = 0.24
    foot_width: float = 0.12
    sensor_height: float = 0.0


def sole_torques(wrench: Sequence[float], sensor_height: float) -> tuple[float, float]:
    """(T_x, T_y) about the sole centre, N·m, from the sensor wrench (F_x, F_y, F_z, T_x, T_y, T_z)."""
    fx, fy, _, tx, ty, _ = wrench
    return tx - sensor_height * fy, ty + sensor_height * fx


def nominal_step_response(inertia: float, design: AnkleTorqueDesign, axis: int = 0) -> tuple[float, float, float]:
    """(ω_T rad/s, 10–90 % rise time s, overshoot fraction) at the nominal C_F of ``axis`` (0: x/roll, 1: y/pitch)."""
    omega = math.sqrt(design.contact_stiffness[axis] * (1.0 + design.torque_gain) / inertia)
    return omega, second_order_rise_time(omega, design.damping), second_order_overshoot(design.damping)


class FootTorqueAxis:
    """The torque loop of one ankle joint (roll ↔ T_x or pitch ↔ T_y)."""

    def __init__(self, joint: JointConfig, design: AnkleTorqueDesign, contact_stiffness: float) -> None:
        self.joint = joint
        self.design = design
        inertia = joint.reflected_inertia
        self.damping_gain = 2.0 * design.damping * math.sqrt(inertia * contact_stiffness * (1.0 + design.torque_gain))
        self.observer = DisturbanceObserver(
            DisturbanceObserverConfig(
                nominal_inertia=inertia,
                cutoff_hz=design.observer_cutoff_hz,
                sample_period=design.sample_period,
                limit=joint.torque_max,
            )
        )
        self.torque = 0.0  # last joint torque command, N·m
        self._slow_velocity: float | None = None  # low-passed q̇ removed from the damping term, rad/s
        corner = design.damping_highpass_hz
        self._highpass_beta = 1.0 - math.exp(-2.0 * math.pi * corner * design.sample_period) if corner > 0 else 0.0

    def reset(self) -> None:
        """Forget the observer's history (mode switch, amplifiers were off)."""
        self.observer.reset()
        self.torque = 0.0
        self._slow_velocity = None

    def update(self, reference: float, measured: float, velocity: float, applied: float | None = None) -> float:
        """Joint torque command (N·m) tracking the foot torque ``reference`` (N·m).

        ``measured``: filtered foot torque of this axis, N·m; ``velocity``: joint velocity, rad/s; ``applied``:
        the joint torque that actually acted over the last period (after the joint's limits), default the last
        command.
        """
        last = self.torque if applied is None else applied
        disturbance = self.observer.update(last + measured, velocity)
        gain = self.design.torque_gain
        damped = velocity
        if self._highpass_beta:
            slow = velocity if self._slow_velocity is None else self._slow_velocity
            self._slow_velocity = slow = slow + self._highpass_beta * (velocity - slow)
            damped = velocity - slow
        self.torque = -(1.0 + gain) * reference + gain * measured - self.damping_gain * damped - disturbance
        return self.torque


class AnkleTorqueController:
    """Both axes of one foot: (T_x, T_y) references → (ankle roll, ankle pitch) joint torque commands."""

    def __init__(self, roll: JointConfig, pitch: JointConfig, design: AnkleTorqueDesign | None = None) -> None:
        self.design = design or AnkleTorqueDesign()
        self.roll = FootTorqueAxis(roll, self.design, self.design.contact_stiffness[0])
        self.pitch = FootTorqueAxis(pitch, self.design, self.design.contact_stiffness[1])
        self.reference_limited = False
        self.reference = (0.0, 0.0)  # (T_x, T_y) after the eq. 4 clamp
        self.measured = (0.0, 0.0)  # (T_x, T_y) about the sole centre

    def reset(self) -> None:
        self.roll.reset()
        self.pitch.reset()

    def update(
        self,
        wrench: Sequence[float],
        tx_ref: float,
        ty_ref: float,
        roll_velocity: float,
        pitch_velocity: float,
        applied: tuple[float, float] | None = None,
    ) -> tuple[float, float]:
        """One 0.4 ms period; returns (ankle roll, ankle pitch) joint torque commands, N·m.

        ``wrench``: filtered F/T (F_x, F_y, F_z, T_x, T_y, T_z) in the sensor frame (ground on foot);
        ``applied``: (roll, pitch) torques that acted over the last period, default the last commands.
        """
        fz = max(0.0, wrench[2])
        tx_max = 0.5 * fz * self.design.foot_width
        ty_max = 0.5 * fz * self.design.foot_length
        tx_lim = min(max(tx_ref, -tx_max), tx_max)
        ty_lim = min(max(ty_ref, -ty_max), ty_max)
        self.reference_limited = tx_lim != tx_ref or ty_lim != ty_ref
        self.reference = (tx_lim, ty_lim)
        tx, ty = sole_torques(wrench, self.design.sensor_height)
        self.measured = (tx, ty)
        roll_applied, pitch_applied = applied if applied is not None else (None, None)
        return (
            self.roll.update(tx_lim, tx, roll_velocity, roll_applied),
            self.pitch.update(ty_lim, ty, pitch_velocity, pitch_applied),
        )
