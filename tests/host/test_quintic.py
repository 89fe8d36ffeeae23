import numpy as np
import pytest

from host_controller.quintic import BoundaryState, Quintic


@pytest.mark.parametrize("duration", [0.05, 0.7, 3.0])
def test_quintic_meets_boundary_values(duration: float) -> None:
    start = BoundaryState(np.array([0.3, -1.0]), np.array([-1.2, 0.0]), np.array([4.0, 1.0]))
    end = BoundaryState(np.array([1.0, 2.0]), np.array([0.5, -0.3]), np.array([-2.0, 0.0]))
    q = Quintic(1.0, duration, start, end)
    for t, ref in ((1.0, start), (1.0 + duration, end)):
        pos, vel, acc = q.evaluate(t)
        np.testing.assert_allclose(pos, ref.pos, atol=1e-9)
        np.testing.assert_allclose(vel, ref.vel, atol=1e-8)
        np.testing.assert_allclose(acc, ref.acc, atol=1e-6 / duration)


def test_quintic_derivatives_are_consistent() -> None:
    q = Quintic(0.0, 1.0, BoundaryState(0.0, 1.0, 0.0), BoundaryState(2.0, 0.0, -3.0))
    h = 1e-5
    for t in np.linspace(0.1, 0.9, 9):
        p_minus, v_minus, _ = q.evaluate(t - h)
        p_plus, v_plus, _ = q.evaluate(t + h)
        _, vel, acc = q.evaluate(t)
        assert (p_plus - p_minus) / (2 * h) == pytest.approx(vel, abs=1e-6)
        assert (v_plus - v_minus) / (2 * h) == pytest.approx(acc, abs=1e-5)


def test_quintic_holds_end_state_outside_phase() -> None:
    q = Quintic(0.0, 1.0, BoundaryState(0.0), BoundaryState(1.0, 0.5))
    pos, vel, acc = q.evaluate(2.0)
    assert pos == pytest.approx(1.5)
    assert vel == pytest.approx(0.5)
    assert acc == 0.0


def test_a_vector_quintic_is_the_scalar_quintic_of_each_element_bit_for_bit() -> None:
    """The reference evaluates its vector quintics (feet, arms, COG blends) element by element in Python floats:
    the same numbers as a scalar quintic per element, also for a (2, 3) one and outside the phase."""
    rng = np.random.default_rng(3)
    for shape in ((2,), (4,), (2, 3)):
        ends = [rng.normal(size=shape) for _ in range(6)]
        vector = Quintic(0.3, 0.7, BoundaryState(*ends[:3]), BoundaryState(*ends[3:]))
        for t in (0.1, 0.3, 0.55, 1.0, 1.2):
            got = vector.evaluate(t)
            for index in np.ndindex(shape):
                start, end = (BoundaryState(*(float(e[index]) for e in ends[k : k + 3])) for k in (0, 3))
                expected = Quintic(0.3, 0.7, start, end).evaluate(t)
                assert [float(g[index]) for g in got] == [float(e) for e in expected], (shape, index, t)
                assert all(np.shape(g) == shape for g in got)
