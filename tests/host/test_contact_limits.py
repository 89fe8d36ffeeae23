import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from host_controller.contact_limits import FootContact, zmp_of_feet, zmp_of_foot

FOOT = FootContact()
finite = st.floats(-500, 500, allow_nan=False)


@given(finite, finite, st.floats(-100, 800, allow_nan=False))
def test_clamped_torque_obeys_eq4(tx: float, ty: float, fz: float) -> None:
    cx, cy = FOOT.clamp_torque(tx, ty, fz)
    assert abs(cx) <= 0.5 * max(fz, 0) * FOOT.width_y + 1e-12
    assert abs(cy) <= 0.5 * max(fz, 0) * FOOT.length_x + 1e-12
    # Within the limits the torque is left untouched.
    if abs(tx) <= 0.5 * max(fz, 0) * FOOT.width_y:
        assert cx == tx
    if abs(ty) <= 0.5 * max(fz, 0) * FOOT.length_x:
        assert cy == ty


def test_limit_values_for_standing_robot() -> None:
    tx_max, ty_max = FOOT.torque_limits(200.0)
    assert tx_max == pytest.approx(0.5 * 200 * 0.12)
    assert ty_max == pytest.approx(0.5 * 200 * 0.24)
    assert FOOT.torque_limits(-5.0) == (0.0, 0.0)


def test_violations_per_condition() -> None:
    ok = np.array([10.0, 0.0, 200.0, 5.0, -10.0, 1.0])
    assert FOOT.within_limits(ok)
    assert FOOT.violations(np.array([0, 0, 200.0, 13.0, 0, 0]))["tilt_x"]
    assert FOOT.violations(np.array([0, 0, 200.0, 0, -25.0, 0]))["tilt_y"]
    assert FOOT.violations(np.array([120.0, 120.0, 200.0, 0, 0, 0]))["slip"]
    assert FOOT.violations(np.array([0, 0, 200.0, 0, 0, 4.5]))["spin"]
    assert FOOT.violations(np.array([0, 0, -1.0, 0, 0, 0]))["normal"]


def test_zmp_at_edge_exactly_when_torque_at_eq4_limit() -> None:
    fz = 300.0
    _, ty_max = FOOT.torque_limits(fz)
    p = zmp_of_foot(np.array([0, 0, fz, 0.0, -ty_max, 0]))
    assert p is not None
    np.testing.assert_allclose(p, [FOOT.length_x / 2, 0.0])
    assert zmp_of_foot(np.array([0, 0, 0.1, 1.0, 1.0, 0])) is None


def test_zmp_of_two_feet_is_force_weighted() -> None:
    left = np.array([0, 0, 100.0, 2.0, 0.0, 0])  # ZMP 0.02 m left of the left sole centre
    right = np.array([0, 0, 300.0, 0.0, 0.0, 0])
    p = zmp_of_feet([left, right], [np.array([0.1, 0.1, 0]), np.array([0.0, -0.1, 0])])
    assert p is not None
    np.testing.assert_allclose(p, [(0.1 * 100) / 400, (100 * 0.12 - 300 * 0.1) / 400])
