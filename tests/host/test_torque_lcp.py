"""Box LCP of the foot-torque limits (eq. 4, 13–14): complementarity on random cases, and equality with the
brute-force enumeration of all active sets on small ones."""

from __future__ import annotations

import itertools

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from host_controller.torque_lcp import FREE, LOWER, UPPER, foot_torque_limits, solve_box_lcp

TOL = 1e-8


def _problem(seed: int, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    g = rng.normal(size=(n, n)) + 0.3 * np.eye(n)
    a = g.T @ g + 1e-3 * np.eye(n)
    b = rng.normal(scale=20.0, size=n)
    fz = rng.uniform(0.0, 400.0, size=n // 2)
    lo, hi = foot_torque_limits(fz, 0.24, 0.12)
    return a, b, lo, hi


def _brute_force(a, b, lo, hi) -> np.ndarray:
    """Every assignment free / lower / upper; the one that satisfies all conditions."""
    n = b.size
    found = []
    for states in itertools.product((FREE, LOWER, UPPER), repeat=n):
        s = np.array(states)
        t = np.where(s == UPPER, hi, lo).astype(float)
        f = s == FREE
        if f.any():
            t[f] = np.linalg.solve(a[np.ix_(f, f)], -(b[f] + a[np.ix_(f, ~f)] @ t[~f]))
        r = a @ t + b
        ok = np.all(t >= lo - TOL) and np.all(t <= hi + TOL)
        ok &= np.all(np.abs(r[f]) < 1e-9 * (1 + np.abs(b).max()))
        ok &= np.all(r[s == LOWER] >= -TOL) and np.all(r[s == UPPER] <= TOL)
        if ok:
            found.append(t)
    assert found, "brute force found no solution"
    return found[0]


def _check_complementarity(t, r, lo, hi) -> None:
    assert np.all(t >= lo - TOL) and np.all(t <= hi + TOL)  # eq. 4
    interior = (t > lo + 1e-9) & (t < hi - 1e-9)
    assert np.all(np.abs(r[interior]) < 1e-7)
    at_lo = np.isclose(t, lo, atol=1e-9) & ~np.isclose(lo, hi)
    at_hi = np.isclose(t, hi, atol=1e-9) & ~np.isclose(lo, hi)
    assert np.all(r[at_lo & ~at_hi] >= -1e-7)
    assert np.all(r[at_hi & ~at_lo] <= 1e-7)


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.sampled_from([2, 4]))
def test_solution_satisfies_complementarity_and_eq4(seed: int, n: int) -> None:
    a, b, lo, hi = _problem(seed, n)
    sol = solve_box_lcp(a, b, lo, hi)
    np.testing.assert_allclose(sol.r, a @ sol.t + b)
    _check_complementarity(sol.t, sol.r, lo, hi)


@settings(max_examples=100, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.sampled_from([2, 4]))
def test_equals_brute_force_enumeration(seed: int, n: int) -> None:
    a, b, lo, hi = _problem(seed, n)
    np.testing.assert_allclose(solve_box_lcp(a, b, lo, hi).t, _brute_force(a, b, lo, hi), atol=1e-7)


def test_unconstrained_minimum_inside_the_box_is_returned_unchanged() -> None:
    a = np.array([[2.0, 0.3], [0.3, 1.0]])
    t_star = np.array([0.5, -1.0])
    sol = solve_box_lcp(a, -a @ t_star, np.full(2, -5.0), np.full(2, 5.0))
    np.testing.assert_allclose(sol.t, t_star)
    assert list(sol.state) == [FREE, FREE] and sol.pivots == 0


def test_unloaded_foot_gets_zero_torque() -> None:
    lo, hi = foot_torque_limits(np.array([300.0, 0.0]), 0.24, 0.12)
    np.testing.assert_allclose(hi, [18.0, 36.0, 0.0, 0.0])
    sol = solve_box_lcp(np.eye(4), np.array([1.0, -1.0, 50.0, -50.0]), lo, hi)
    np.testing.assert_allclose(sol.t, [-1.0, 1.0, 0.0, 0.0])
