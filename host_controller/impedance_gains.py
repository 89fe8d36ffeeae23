"""Gain design for the ankle impedance control of section III-E (eq. 15–17, Fig. 10).

Design model, one direction (sagittal: pitch, T_y; lateral: roll, T_x — decoupled after linearisation):
    J·φ̈_O = (k_g − C_F)·φ_O − C_F·φ_F                       eq. 15–16 (k_g = m·g·z, 0 in the paper)
    T = −C_F·(φ_O + φ_F)                                      eq. 15, ground torque on the foot, deviation part
    φ̈_F = K2·(φ_a − φ_F) − K1·φ̇_F                             joint PD on the board (inner loop of Fig. 10),
                                                              K2 = ω_j², K1 = 2ζ_j·ω_j of its position loop
    φ_a = P(s)·φ_c,  P = (1 − sT_d/2)/(1 + sT_d/2)            the command reaches the board after T_d (host
                                                              cycle, CAN): first-order Padé approximation
    τ_o·φ̇_m = φ_O − φ_m,  ω_m = φ̇_m                           orientation sensor as PT-1 (85 Hz), rate = its
                                                              filtered gyro signal
    τ_T·Ṫ_m = T − T_m                                         F/T sensor filter (250 Hz crossover)
    T_d = K4·φ_m + K5·ω_m    (limited by eq. 4 in operation)   outer loop, orientation → desired torque
    φ_c = K6·(T_d − T_m) + K7·∫(T_d − T_m) dt                 torque error → ankle position, integral K7
φ_O, φ_F are deviations of upper-body and foot inclination from the reference trajectory [rad]; φ_F > 0 and
φ_O > 0 both make the ground torque more negative (tests/host/test_impedance_signs.py checks it on the plant).

Closed-loop state (the order of STATE_NAMES): x = (φ̇_O, φ_O, φ̇_F, φ_F, φ_m, T_m, z, w), z = φ_c − K6·e, w the
Padé state (φ_a = w − φ_c); without a delay (T_d = 0) the last state is left out. Fig. 10 has four free gains
(K1, K2 belong to the board), so the design is a fixed-structure pole placement: K4…K7 are solved
(scipy.optimize.root on det(pI − A_cl) = 0) such that two pole pairs lie exactly at the desired places — the
posture pair (upper-body orientation) and the torque-loop pair, each given by natural frequency and damping
ratio. That system of equations has several roots; the design takes the one whose every gain acts in the
restoring direction (K4 < −k_g: a lean asks for a ground torque that rights the body, beyond gravity's toppling
moment; K5 ≤ 0: damping; K6 < 0, K7 < 0: an unmet torque demand turns the ankle the way that produces it, with a
loop gain C_F·|K6| < 1 on the stiff contact). The other poles (joint loop, sensor filters, delay) are not
placed; the design rejects gains that leave any of them slower than the placed ones or unstable.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
import scipy.optimize

from host_controller.lipm import GRAVITY

STATE_NAMES = (
    "phi_o_rate",
    "phi_o",
    "phi_f_rate",
    "phi_f",
    "phi_o_measured",
    "torque_measured",
    "integral",
    "delayed_command",
)


@dataclass(frozen=True)
class PendulumModel:
    """Linearised inverted pendulum on a compliant contact, eq. 15–16, one direction.

    inertia: J about the ankle [kg·m²] (≈ m·z_cog² + J_c); contact_stiffness: C_F [N·m/rad];
    gravity_stiffness: m·g·z_cog [N·m/rad], neglected in eq. 16 (0.0); a positive value adds gravity's
    toppling moment (needs C_F > m·g·z to be statically stable without control).
    """

    inertia: float
    contact_stiffness: float
    gravity_stiffness: float = 0.0

    @classmethod
    def from_mass(
        cls,
        mass: float,
        z_cog: float,
        contact_stiffness: float,
        inertia_about_cog: float = 0.0,
        include_gravity: bool = False,
    ) -> PendulumModel:
        """J = m·z_cog² + J_c; with include_gravity, k_g = m·g·z_cog."""
        k_g = mass * GRAVITY * z_cog if include_gravity else 0.0
        return cls(mass * z_cog**2 + inertia_about_cog, contact_stiffness, k_g)

    @property
    def contact_hz(self) -> float:
        """Natural frequency of the body rocking on the contact with the ankle held, sqrt((C_F − k_g)/J) [Hz]."""
        return math.sqrt((self.contact_stiffness - self.gravity_stiffness) / self.inertia) / (2 * math.pi)


@dataclass(frozen=True)
class SensorModel:
    """Sensor filters in the design model: orientation sensor PT-1 (85 Hz, Table I), F/T filter (250 Hz)."""

    orientation_bandwidth_hz: float = 85.0
    torque_bandwidth_hz: float = 250.0

    @property
    def orientation_time_constant(self) -> float:
        return 1.0 / (2 * math.pi * self.orientation_bandwidth_hz)

    @property
    def torque_time_constant(self) -> float:
        return 1.0 / (2 * math.pi * self.torque_bandwidth_hz)


@dataclass(frozen=True)
class JointLoop:
    """The board's ankle position loop as a second-order system: bandwidth [Hz] and damping ratio.

    Defaults: the boards' position loop (firmware_emulator.joint_controller.JointControlDesign, 12 Hz, ζ = 0.8,
    placed on the drive's nominal inertia); its friction observer (40 Hz) rejects the load torque, so the ankle
    tracks its setpoint like that second-order system even under the robot's weight.
    """

    bandwidth_hz: float = 12.0
    damping: float = 0.8

    @property
    def k1(self) -> float:
        """Derivative gain K1 = 2ζω [1/s] (per unit inertia)."""
        return 2 * self.damping * 2 * math.pi * self.bandwidth_hz

    @property
    def k2(self) -> float:
        """Proportional gain K2 = ω² [1/s²] (per unit inertia)."""
        return (2 * math.pi * self.bandwidth_hz) ** 2


@dataclass(frozen=True)
class LoopDelay:
    """Dead time T_d [s] from the sensors' sample to the board applying the adapted setpoint.

    Default 3 ms: half the 2 ms host cycle for the sample's age, a host cycle of computation and hold (the
    setpoint is sent at the end of the cycle that read the sensors), and the CAN transmission (dbc/README.md).
    """

    seconds: float = 0.003


@dataclass(frozen=True)
class DesiredPoles:
    """The two placed pole pairs: posture (upper-body orientation) and torque loop, in Hz and damping ratio.

    Defaults: posture 1.5 Hz, ζ = 0.7 (above the ≈0.6 Hz lateral sway of 2.4 km/h with 0.55 m steps, well below
    the contact mode, so a lean of about 0.5° already uses the eq. 4 torque); torque loop 12 Hz, ζ = 0.5 (faster
    than the posture loop it serves and near the body's rocking on the contact — 5 Hz lateral, 10 Hz sagittal —
    which it damps; slower would need K4 of the order of C_F, saturating eq. 4 at a fraction of a mrad).
    """

    posture_hz: float = 1.5
    posture_damping: float = 0.7
    torque_hz: float = 12.0
    torque_damping: float = 0.5

    def poles(self) -> tuple[complex, complex]:
        """The upper-half-plane member of each pair (posture, torque) [rad/s]."""
        return _pair(self.posture_hz, self.posture_damping), _pair(self.torque_hz, self.torque_damping)


def _pair(hz: float, zeta: float) -> complex:
    w = 2 * math.pi * hz
    return complex(-zeta * w, w * math.sqrt(1.0 - zeta**2))


@dataclass(frozen=True)
class CascadeGains:
    """Gains of Fig. 10 in the sign convention of the module docstring.

    k1 [1/s], k2 [1/s²]: board joint PD; k4 [N·m/rad], k5 [N·m·s/rad]: orientation → desired torque;
    k6 [rad/(N·m)]: torque error → ankle position; k7 [rad/(N·m·s)]: integral of the torque error.
    """

    k1: float
    k2: float
    k4: float
    k5: float
    k6: float
    k7: float


def closed_loop_matrix(
    model: PendulumModel, sensors: SensorModel, gains: CascadeGains, delay: LoopDelay | None = None
) -> np.ndarray:
    """A_cl of the unlimited cascade, state order STATE_NAMES (7×7 without a delay, 8×8 with one)."""
    J, cf, kg = model.inertia, model.contact_stiffness, model.gravity_stiffness
    to, tt = sensors.orientation_time_constant, sensors.torque_time_constant
    n = 8 if delay is not None and delay.seconds > 0 else 7
    A = np.zeros((n, n))
    A[0, 1], A[0, 3] = (kg - cf) / J, -cf / J
    A[1, 0] = 1.0
    A[3, 2] = 1.0
    A[4, 1], A[4, 4] = 1 / to, -1 / to
    A[5, 1], A[5, 3], A[5, 5] = -cf / tt, -cf / tt, -1 / tt
    error = np.zeros(n)  # e = K4·φ_m + K5·(φ_O − φ_m)/τ_o − T_m
    error[1], error[4], error[5] = gains.k5 / to, gains.k4 - gains.k5 / to, -1.0
    command = gains.k6 * error  # φ_c = K6·e + z
    command[6] += 1.0
    if n == 8:
        applied = -command  # φ_a = w − φ_c
        applied[7] += 1.0
        A[7] = (2.0 / delay.seconds) * (2.0 * command)  # ẇ = (2/T_d)·(2φ_c − w)
        A[7, 7] -= 2.0 / delay.seconds
    else:
        applied = command
    A[2] = gains.k2 * applied
    A[2, 2] -= gains.k1
    A[2, 3] -= gains.k2
    A[6] = gains.k7 * error
    return A


def restoring(model: PendulumModel, gains: CascadeGains) -> bool:
    """Every outer-loop gain acts in the restoring direction (module docstring)."""
    return (
        gains.k4 < -model.gravity_stiffness
        and gains.k6 < 0.0
        and gains.k7 < 0.0
        and model.contact_stiffness * abs(gains.k6) < 1.0
    )


def design_cascade_gains(
    model: PendulumModel,
    sensors: SensorModel | None = None,
    joint: JointLoop | None = None,
    desired: DesiredPoles | None = None,
    delay: LoopDelay | None = None,
) -> CascadeGains:
    """K4…K7 placing the posture and torque pole pairs of `desired` exactly (module docstring).

    delay None: the default LoopDelay; LoopDelay(0.0) leaves it out. Raises ValueError when no restoring
    solution leaves the unplaced poles stable and faster than the placed ones.
    """
    sensors = sensors or SensorModel()
    joint = joint or JointLoop()
    desired = desired or DesiredPoles()
    delay = LoopDelay() if delay is None else delay
    targets = desired.poles()
    slowest = max(p.real for p in targets)

    def gains_of(k: np.ndarray) -> CascadeGains:
        return CascadeGains(joint.k1, joint.k2, *(float(v) for v in k))

    def residual(k: np.ndarray) -> list[float]:
        A = closed_loop_matrix(model, sensors, gains_of(k), delay)
        out: list[float] = []
        for p in targets:
            d = np.linalg.det(p * np.eye(len(A)) - A) / abs(p) ** len(A)
            out += [d.real, d.imag]
        return out

    # Scales of the restoring root: K4 ~ −J·ω_posture², K5 ~ −J·ω_posture, K6 ~ −1/C_F, K7 ~ K6·ω_torque.
    k4_scale = model.inertia * abs(targets[0]) ** 2 + model.gravity_stiffness
    k5_scale = model.inertia * abs(targets[0])
    k6_scale = 1.0 / model.contact_stiffness
    k7_scale = k6_scale * abs(targets[1])
    # A deterministic multi-start over those scales (the restoring root is found from most of them).
    for a, b, c, d in itertools.product((1.0, 0.5, 2.0), (0.1, 1.0, 0.01), (0.5, 0.1, 0.9), (1.0, 0.1, 10.0)):
        start = -np.array([a * k4_scale, b * k5_scale, c * k6_scale, d * k7_scale])
        sol = scipy.optimize.root(residual, start, method="hybr")
        if not sol.success:
            continue
        gains = gains_of(sol.x)
        eig = np.linalg.eigvals(closed_loop_matrix(model, sensors, gains, delay))
        placed = all(np.min(np.abs(eig - p)) < 1e-6 * abs(p) for p in targets)
        if placed and restoring(model, gains) and np.all(eig.real <= slowest * (1 - 1e-6)):
            return gains
    raise ValueError("no stable restoring fixed-structure solution for the desired poles")
