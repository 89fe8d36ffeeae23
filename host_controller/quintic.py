"""Fifth-order polynomials between two boundary states (section III-B).

Except for the horizontal COG, every controlled variable of x_ref (swing-foot pose, COG height, upper-body
rotation, pelvis joint, arms) is a fifth-order polynomial per gait phase; its six coefficients are fixed by
position, velocity and acceleration at the start and the end of the phase.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class BoundaryState:
    """Position, velocity, acceleration of one variable (any shape, SI units)."""

    pos: np.ndarray | float
    vel: np.ndarray | float = 0.0
    acc: np.ndarray | float = 0.0


class Quintic:
    """p(τ) = Σ c_k τ^k, k = 0..5, τ = t − t0 ∈ [0, T], meeting `start` at τ = 0 and `end` at τ = T.

    Works on scalars and on arrays (each element independently). Outside [0, T] the boundary state is held
    (constant position, zero velocity and acceleration unless the boundary velocity is non-zero, in which case
    the position is extrapolated linearly so that a phase sequence stays continuous).
    """

    def __init__(self, t0: float, duration: float, start: BoundaryState, end: BoundaryState) -> None:
        if duration <= 0.0:
            raise ValueError("duration must be positive")
        self.t0 = float(t0)
        self.duration = float(duration)
        self.start = start
        self.end = end
        T = self.duration
        values = (start.pos, start.vel, start.acc, end.pos, end.vel, end.acc)
        if all(isinstance(x, (float, int)) for x in values):  # a scalar: Python floats, the same IEEE arithmetic
            self._floats = _coefficients(*(float(x) for x in values), T)
            self._columns: list[tuple[float, ...]] = []
            self._shape: tuple[int, ...] = ()
            return
        p0, v0, a0, p1, v1, a1 = (np.asarray(x, dtype=float) for x in values)
        c = np.empty((6, *np.broadcast_shapes(p0.shape, v0.shape, a0.shape, p1.shape, v1.shape, a1.shape)))
        for k, coefficient in enumerate(_coefficients(p0, v0, a0, p1, v1, a1, T)):
            c[k] = coefficient
        self._shape = c.shape[1:]
        # Horner's scheme in Python floats (`_horner`): one scalar, or each element of a vector (as numpy would do
        # it element by element: the same IEEE operations, without numpy's per-operation cost on a few elements).
        self._floats = tuple(c.tolist()) if c.ndim == 1 else None
        self._columns = [tuple(column) for column in c.reshape(6, -1).T.tolist()]

    @property
    def t1(self) -> float:
        return self.t0 + self.duration

    def evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity and acceleration at time t [s]."""
        tau = t - self.t0
        eps = 1e-12 * (1.0 + self.duration)
        if tau < -eps:
            return self._held(self.start, tau)
        if tau > self.duration + eps:
            return self._held(self.end, tau - self.duration)
        if self._floats is not None:
            return _horner(self._floats, tau)
        pos, vel, acc = zip(*(_horner(column, tau) for column in self._columns), strict=True)
        if len(self._shape) == 1:
            return np.array(pos), np.array(vel), np.array(acc)
        return tuple(np.array(x).reshape(self._shape) for x in (pos, vel, acc))

    def _held(self, state: BoundaryState, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        shape = self._shape
        vel = np.broadcast_to(np.asarray(state.vel, dtype=float), shape)
        pos = np.broadcast_to(np.asarray(state.pos, dtype=float), shape) + vel * dt
        return pos, vel.copy(), np.zeros(shape)


def _coefficients(p0, v0, a0, p1, v1, a1, T: float) -> tuple:
    """c0..c5 of the quintic from its boundary states (floats or arrays) over duration T: the closed-form
    solution of the three end conditions for c3..c5 (standard minimum-jerk-type Hermite basis)."""
    h = p1 - p0 - v0 * T - 0.5 * a0 * T**2
    dv = v1 - v0 - a0 * T
    da = a1 - a0
    c3 = (10.0 * h - 4.0 * dv * T + 0.5 * da * T**2) / T**3
    c4 = (-15.0 * h + 7.0 * dv * T - da * T**2) / T**4
    c5 = (6.0 * h - 3.0 * dv * T + 0.5 * da * T**2) / T**5
    return p0, v0, 0.5 * a0, c3, c4, c5


def _horner(c: tuple[float, ...], tau: float) -> tuple[float, float, float]:
    """Position, velocity, acceleration of Σ c_k τ^k at τ (Horner's scheme)."""
    c0, c1, c2, c3, c4, c5 = c
    pos = c0 + tau * (c1 + tau * (c2 + tau * (c3 + tau * (c4 + tau * c5))))
    vel = c1 + tau * (2 * c2 + tau * (3 * c3 + tau * (4 * c4 + tau * 5 * c5)))
    acc = 2 * c2 + tau * (6 * c3 + tau * (12 * c4 + tau * 20 * c5))
    return pos, vel, acc
