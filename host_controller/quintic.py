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
            self._shape: tuple[int, ...] = ()
            return
        p0, v0, a0, p1, v1, a1 = (np.asarray(x, dtype=float) for x in values)
        self._c = c = np.empty((6, *np.broadcast_shapes(p0.shape, v0.shape, a0.shape, p1.shape, v1.shape, a1.shape)))
        for k, coefficient in enumerate(_coefficients(p0, v0, a0, p1, v1, a1, T)):
            c[k] = coefficient
        self._shape = c.shape[1:]
        self._floats = tuple(float(x) for x in c) if c.ndim == 1 else None
        if self._floats is not None:
            return
        # Horner's scheme per variable (see `evaluate`): position, velocity and acceleration stacked into one
        # (3, ...) array per step, the same operations per element as the scalar path.
        column = (3,) + (1,) * (c.ndim - 1)
        self._factors = np.array([1.0, 5.0, 20.0]).reshape(column)
        self._rows = (c[4] * np.array([1.0, 4.0, 12.0]).reshape(column),
                      c[3] * np.array([1.0, 3.0, 6.0]).reshape(column),
                      c[2] * np.array([1.0, 2.0, 2.0]).reshape(column), c[1])  # fmt: skip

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
            c = self._floats
            pos = c[0] + tau * (c[1] + tau * (c[2] + tau * (c[3] + tau * (c[4] + tau * c[5]))))
            vel = c[1] + tau * (2 * c[2] + tau * (3 * c[3] + tau * (4 * c[4] + tau * 5 * c[5])))
            acc = 2 * c[2] + tau * (6 * c[3] + tau * (12 * c[4] + tau * 20 * c[5]))
            return pos, vel, acc
        # Rows p, ṗ, p̈: c4 + τ·c5, 4·c4 + (τ·5)·c5, 12·c4 + (τ·20)·c5; then c3, 3·c3, 6·c3 + τ·(…); and so on.
        r4, r3, r2, r1 = self._rows
        s = r2 + tau * (r3 + tau * (r4 + (tau * self._factors) * self._c[5]))
        s1 = r1 + tau * s[:2]
        return self._c[0] + tau * s1[0], s1[1], s[2]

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
