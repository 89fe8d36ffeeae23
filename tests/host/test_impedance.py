import math

import numpy as np
import pytest
import scipy.linalg

from host_controller.ankle_impedance import AnkleImpedanceController
from host_controller.impedance_gains import (
    JointLoop,
    LoopDelay,
    PendulumModel,
    SensorModel,
    closed_loop_matrix,
    design_cascade_gains,
    restoring,
)
from host_controller.impedance_walk import CONTACT_STIFFNESS, DESIRED_POLES

MASS, Z_COG = 40.0, 0.93
SENSORS = SensorModel()
TAU_O = 1 / (2 * math.pi * 85.0)
TAU_T = 1 / (2 * math.pi * 250.0)
DELAY = 0.003


def _open_loop(model: PendulumModel, k1: float, k2: float) -> tuple[np.ndarray, np.ndarray]:
    """Plant + board joint loop + sensor filters, written out from eq. 15–16 independently of the module.

    State (φ̇_O, φ_O, φ̇_F, φ_F, φ_m, T_m), input: ankle position φ_a as the board receives it.
    """
    J, cf, kg = model.inertia, model.contact_stiffness, model.gravity_stiffness
    A = np.array(
        [
            [0, (kg - cf) / J, 0, -cf / J, 0, 0],
            [1, 0, 0, 0, 0, 0],
            [0, 0, -k1, -k2, 0, 0],
            [0, 0, 1, 0, 0, 0],
            [0, 1 / TAU_O, 0, 0, -1 / TAU_O, 0],
            [0, -cf / TAU_T, 0, -cf / TAU_T, 0, -1 / TAU_T],
        ]
    )
    B = np.array([0, 0, k2, 0, 0, 0.0])
    return A, B


def _measurements(x: np.ndarray) -> tuple[float, float, float]:
    phi_m = x[4]
    return phi_m, (x[1] - phi_m) / TAU_O, x[5]


def _hand_built_closed_loop(model: PendulumModel, g) -> np.ndarray:
    """φ_c = K6·e + z, ż = K7·e, e = K4·φ_m + K5·ω_m − T_m; φ_a = P(s)·φ_c with the Padé delay P (state w,
    φ_a = w − φ_c, ẇ = (2/T)(2φ_c − w))."""
    A6, B6 = _open_loop(model, g.k1, g.k2)
    e_row = np.array([0, g.k5 / TAU_O, 0, 0, g.k4 - g.k5 / TAU_O, -1.0])
    c_row = np.concatenate([g.k6 * e_row, [1.0, 0.0]])  # φ_c over (x, z, w)
    a_row = -c_row + np.eye(8)[7]  # φ_a
    A = np.zeros((8, 8))
    A[:6, :6] = A6
    A[:6] += np.outer(B6, a_row)
    A[6, :6] = g.k7 * e_row
    A[7] = (2 / DELAY) * (2 * c_row - np.eye(8)[7])
    return A


@pytest.mark.parametrize("axis", ["roll", "pitch"])
@pytest.mark.parametrize("gravity", [False, True])
def test_closed_loop_poles_are_where_documented(axis: str, gravity: bool) -> None:
    """The walking controller's design (the plant's C_F, DESIRED_POLES, the boards' 12 Hz / ζ 0.8 joint loop,
    a 3 ms delay): both pole pairs exactly placed, the others faster, every gain restoring."""
    model = PendulumModel.from_mass(MASS, Z_COG, CONTACT_STIFFNESS[axis], 2.0, include_gravity=gravity)
    desired = DESIRED_POLES[axis]
    g = design_cascade_gains(model, SENSORS, JointLoop(12.0, 0.8), desired, LoopDelay(DELAY))
    assert g.k2 == pytest.approx((2 * math.pi * 12) ** 2)
    assert g.k1 == pytest.approx(2 * 0.8 * 2 * math.pi * 12)
    A = _hand_built_closed_loop(model, g)
    np.testing.assert_allclose(A, closed_loop_matrix(model, SENSORS, g, LoopDelay(DELAY)), rtol=1e-12, atol=1e-9)
    eig = np.linalg.eigvals(A)
    for hz, zeta in ((desired.posture_hz, desired.posture_damping), (desired.torque_hz, desired.torque_damping)):
        w = 2 * math.pi * hz
        p = complex(-zeta * w, w * math.sqrt(1 - zeta**2))
        assert np.min(np.abs(eig - p)) < 1e-6 * w
        assert np.min(np.abs(eig - p.conjugate())) < 1e-6 * w
    # The unplaced poles are faster than the posture pair.
    assert np.all(eig.real <= -desired.posture_damping * 2 * math.pi * desired.posture_hz + 1e-6)
    # A lean asks for a righting torque beyond gravity's; an unmet demand turns the ankle to produce it.
    assert restoring(model, g)
    assert g.k4 < -model.gravity_stiffness and g.k6 < 0.0 and g.k7 < 0.0


@pytest.mark.parametrize("scale", [0.5, 2.0])
def test_design_stays_stable_when_the_contact_is_softer_or_stiffer(scale: float) -> None:
    """Double support doubles C_F, a soft floor lowers it: the gains designed for one foot stay stable."""
    for axis, cf in CONTACT_STIFFNESS.items():
        model = PendulumModel.from_mass(MASS, Z_COG, cf, 2.0, include_gravity=True)
        g = design_cascade_gains(model, desired=DESIRED_POLES[axis])
        other = PendulumModel(model.inertia, scale * cf, model.gravity_stiffness)
        assert np.max(np.linalg.eigvals(closed_loop_matrix(other, SENSORS, g, LoopDelay())).real) < -1.0


def test_uncontrolled_model_is_marginally_stable() -> None:
    """Eq. 16 with φ_F = 0: the contact spring alone gives an undamped oscillation at sqrt(C_F/J)."""
    model = PendulumModel.from_mass(MASS, Z_COG, 3000.0, 2.0)
    A6, _ = _open_loop(model, 150.0, 8000.0)
    eig = np.linalg.eigvals(A6[:2, :2])
    w = math.sqrt(3000 / model.inertia)
    np.testing.assert_allclose(sorted(eig.imag), [-w, w])
    assert model.contact_hz == pytest.approx(w / (2 * math.pi))
    assert np.allclose(eig.real, 0.0)


def _walking_gains(axis: str = "pitch"):
    model = PendulumModel.from_mass(MASS, Z_COG, CONTACT_STIFFNESS[axis], 2.0, include_gravity=True)
    return model, design_cascade_gains(model, desired=DESIRED_POLES[axis])


def _simulate(
    phi0: float, steps: int, fz: float, dt: float = 0.002
) -> tuple[np.ndarray, list[float], list[bool], float]:
    """The sampled controller on the exact zero-order-hold discretisation of the continuous plant, its command
    applied one host cycle late (the CAN transport)."""
    model, g = _walking_gains()
    A6, B6 = _open_loop(model, g.k1, g.k2)
    M = scipy.linalg.expm(np.block([[A6, B6[:, None]], [np.zeros((1, 7))]]) * dt)
    Ad, Bd = M[:6, :6], M[:6, 6]
    ctrl = AnkleImpedanceController(g, foot_length=0.24)
    x = np.zeros(6)
    x[1] = x[4] = phi0
    x[5] = -model.contact_stiffness * phi0
    traj, torques, limited, pending = [], [], [], 0.0
    for _ in range(steps):
        phi_m, rate, torque = _measurements(x)
        u = ctrl.update(phi_m, rate, torque, fz, dt)
        torques.append(ctrl.desired_torque)
        limited.append(ctrl.torque_limited)
        x = Ad @ x + Bd * pending
        pending = u
        traj.append(x.copy())
    return np.array(traj), torques, limited, ctrl.torque_limit(fz)


def test_discrete_controller_stabilises_linear_model_within_torque_limit() -> None:
    traj, torques, limited, limit = _simulate(phi0=0.03, steps=2000, fz=MASS * 9.81)
    assert any(limited), "the disturbance is meant to saturate the torque demand"
    assert max(abs(t) for t in torques) <= limit + 1e-9
    tail = traj[-250:]
    assert np.max(np.abs(tail[:, 1])) < 1e-4  # upper-body deviation decayed
    assert np.max(np.abs(tail[:, 0])) < 1e-3


def test_no_contact_means_no_torque_demand() -> None:
    _, g = _walking_gains("roll")
    ctrl = AnkleImpedanceController(g, foot_length=0.12)
    for _ in range(10):
        ctrl.update(0.1, 1.0, 0.0, normal_force=0.0, dt=0.002)
        assert ctrl.desired_torque == 0.0
    assert ctrl.torque_limited


def test_integral_held_while_torque_cannot_follow() -> None:
    """Foot already tilting: the measured torque stays at the limit while more is demanded."""
    _, g = _walking_gains()
    ctrl = AnkleImpedanceController(g, foot_length=0.24)
    fz = 200.0
    limit = ctrl.torque_limit(fz)
    for _ in range(500):
        ctrl.update(0.2, 0.0, measured_torque=-0.5 * limit, normal_force=fz, dt=0.002)
    assert ctrl.torque_limited
    assert ctrl.integral == 0.0
