"""Gain design for the ankle impedance control of section III-E (eq. 15–17, Fig. 10).

Design model, one direction (sagittal: pitch, T_y; lateral: roll, T_x — decoupled after linearisation):
    J·φ̈_O = (k_g − C_F)·φ_O − C_F·φ_F                       eq. 15–16 (k_g = m·g·z, 0 in the paper)
    T = −C_F·(φ_O + φ_F)                                      eq. 15, ground torque on the foot, deviation part
    φ̈_F = K2·(φ_c − φ_F) − K1·φ̇_F                             joint PD on the board (inner loop of Fig. 10),
                                                              K2 = ω_j², K1 = 2ζ_j·ω_j of its position loop
    τ_o·φ̇_m = φ_O − φ_m,  ω_m = φ̇_m                           orientation sensor as PT-1 (85 Hz), rate = its
                                                              filtered gyro signal
    τ_T·Ṫ_m = T − T_m                                         F/T sensor filter (250 Hz crossover)
    T_d = K4·φ_m + K5·ω_m    (limited by eq. 4 in operation)   outer loop, orientation → desired torque
    φ_c = K6·(T_d − T_m) + K7·∫(T_d − T_m) dt                 torque error → ankle position, integral K7
φ_O, φ_F are deviations of upper-body and foot inclination from the reference trajectory [rad].

Closed-loop state (the order of `closed_loop_matrix`): x = (φ̇_O, φ_O, φ̇_F, φ_F, φ_m, T_m, z), z = φ_c − K6·e.
It has seven poles but Fig. 10 has four free gains (K1, K2 belong to the board), so the design is a
fixed-structure pole placement: K4…K7 are solved (scipy.optimize.root on det(pI − A_cl) = 0) such that two
pole pairs lie exactly at the desired places — the posture pair (upper-body orientation) and the torque-loop
pair, each given by natural frequency and damping ratio. The other three poles (joint loop, sensor filters)
are not placed; the design rejects gains that leave any of them slower than the desired ones or unstable.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
import scipy.optimize

from host_controller.lipm import GRAVITY

STATE_NAMES = ("phi_o_rate", "phi_o", "phi_f_rate", "phi_f", "phi_o_measured", "torque_measured", "integral")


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
    """The board's ankle position loop as a second-order system: bandwidth [Hz] and damping ratio."""

    bandwidth_hz: float = 15.0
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
class DesiredPoles:
    """The two placed pole pairs: posture (upper-body orientation) and torque loop, in Hz and damping ratio.

    Defaults: posture 2.5 Hz, ζ = 0.7 (well damped, above the ≈1.2 Hz step frequency of 2.4 km/h with 0.55 m
    steps); torque loop 6 Hz, ζ = 0.7 (deliberately slow: the paper needs robustness, not fast torque
    tracking, and the host runs it at 2 ms behind an 85 Hz sensor).
    """

    posture_hz: float = 2.5
    posture_damping: float = 0.7
    torque_hz: float = 6.0
    torque_damping: float = 0.7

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


def closed_loop_matrix(model: PendulumModel, sensors: SensorModel, gains: CascadeGains) -> np.ndarray:
    """A_cl (7×7) of the unlimited cascade, state order STATE_NAMES."""
    J, cf, kg = model.inertia, model.contact_stiffness, model.gravity_stiffness
    to, tt = sensors.orientation_time_constant, sensors.torque_time_constant
    A = np.zeros((7, 7))
    A[0, 1], A[0, 3] = (kg - cf) / J, -cf / J
    A[1, 0] = 1.0
    A[3, 2] = 1.0
    A[4, 1], A[4, 4] = 1 / to, -1 / to
    A[5, 1], A[5, 3], A[5, 5] = -cf / tt, -cf / tt, -1 / tt
    error = np.zeros(7)  # e = K4·φ_m + K5·(φ_O − φ_m)/τ_o − T_m
    error[1], error[4], error[5] = gains.k5 / to, gains.k4 - gains.k5 / to, -1.0
    command = gains.k6 * error
    command[6] += 1.0
    A[2] = gains.k2 * command
    A[2, 2] -= gains.k1
    A[2, 3] -= gains.k2
    A[6] = gains.k7 * error
    return A


def design_cascade_gains(
    model: PendulumModel,
    sensors: SensorModel | None = None,
    joint: JointLoop | None = None,
    desired: DesiredPoles | None = None,
) -> CascadeGains:
    """K4…K7 placing the posture and torque pole pairs of `desired` exactly (module docstring).

    Raises ValueError when no solution leaves the unplaced poles stable and faster than the placed ones.
    """
    sensors = sensors or SensorModel()
    joint = joint or JointLoop()
    desired = desired or DesiredPoles()
    targets = desired.poles()
    slowest = max(p.real for p in targets)

    def gains_of(k: np.ndarray) -> CascadeGains:
        return CascadeGains(joint.k1, joint.k2, *(float(v) for v in k))

    def residual(k: np.ndarray) -> list[float]:
        A = closed_loop_matrix(model, sensors, gains_of(k))
        out: list[float] = []
        for p in targets:
            d = np.linalg.det(p * np.eye(7) - A) / abs(p) ** 7
            out += [d.real, d.imag]
        return out

    cf = model.contact_stiffness
    # A deterministic multi-start over the gains' natural scales (K4 ~ C_F, K6 ~ 1/C_F); the root is
    # usually unique and found from most of these starts.
    for k4_rel, k6_rel, k7_rel in itertools.product((-1.0, -3.0, -0.3), (-1.0, -0.3, -3.0), (-30.0, -3.0)):
        start = np.array([k4_rel * cf, 0.1 * k4_rel * cf, k6_rel / cf, k7_rel / cf])
        sol = scipy.optimize.root(residual, start, method="hybr")
        if not sol.success:
            continue
        gains = gains_of(sol.x)
        eig = np.linalg.eigvals(closed_loop_matrix(model, sensors, gains))
        placed = all(np.min(np.abs(eig - p)) < 1e-6 * abs(p) for p in targets)
        if placed and np.all(eig.real <= slowest * (1 - 1e-6)):
            return gains
    raise ValueError("no stable fixed-structure solution for the desired poles")
