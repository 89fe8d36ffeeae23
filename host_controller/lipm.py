"""Lumped-mass (linear inverted pendulum) model of the COG, section III-B, eq. 6–7.

With the COG at constant height z above the support foot, each horizontal direction obeys eq. 6,
ÿ = a²·(y − y_zmp), a = sqrt(g_z/z). For a ZMP that is constant or moves linearly in time (ÿ_zmp = 0),
ξ = y − y_zmp satisfies ξ̈ = a²ξ, hence eq. 7: ξ = c1·cosh(aτ) + c2·sinh(aτ), τ = t − t0.

Periodic lateral sway (ZMP fixed at signed offset d from the walking line, single support of length T_s,
double support of length T_d with constant COG velocity, eq. 7 conditions y(t0) = y(t1), ẏ(t0) = −ẏ(t1)):
    y(t0) = y(t1) gives c2 = −c1·tanh(aT_s/2); ẏ(t0) = −ẏ(t1) gives the same relation, so the sway is
    symmetric about mid-stance and one more condition is needed. It is the double support: the COG crosses
    from +y_b to −y_b at constant speed 2·y_b/T_d, which must equal ẏ(t0) = −a·c1·tanh(aT_s/2) with
    c1 = y_b − d. Solving,
        y_b = d · a·th·T_d / (a·th·T_d + 2),   th = tanh(aT_s/2),   c1 = y_b − d,   c2 = −c1·th.
    (T_d = 0 gives y_b = 0: the COG crosses the walking line at the instant of support exchange.)

Frontal direction (same principle): during single support the ZMP moves at constant rate from the rear
(−e) to the front (+e) of the support foot, e ≤ l_x/2. The periodic solution is odd about mid-stance,
ξ = b·sinh(a(τ − T_s/2)), i.e. c1 = −b·sinh(aT_s/2), c2 = b·cosh(aT_s/2): the COG is over the foot centre at
mid-stance and its velocity r + a·b·cosh(a(τ − T_s/2)), r = 2e/T_s, is equal at both ends. With the
double-support speed v_d = r + a·b·cosh(aT_s/2) and the COG covering one step length L per step,
    L = 2e + 2b·sinh(aT_s/2) + T_d·v_d   ⇒   b = (L − 2e − 2e·T_d/T_s) / (2·sinh(aT_s/2) + a·T_d·cosh(aT_s/2)).
b = 0 (exactly constant velocity) when the ZMP can move at the mean COG speed; for long steps it cannot,
and the velocity varies by the factor cosh(aT_s/2) between mid-stance and support exchange.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

GRAVITY = 9.81


def lipm_constant(z_cog: float, g: float = GRAVITY) -> float:
    """a = sqrt(g_z / z_cog) [1/s] of eq. 7."""
    return math.sqrt(g / z_cog)


@dataclass(frozen=True)
class LipmSegment:
    """One single-support phase of eq. 7 in one direction: y = zmp0 + zmp_rate·τ + c1·cosh(aτ) + c2·sinh(aτ).

    Coordinates are along one axis of the support foot's frame [m]; t0, duration in s.
    """

    t0: float
    duration: float
    a: float
    zmp0: float
    zmp_rate: float
    c1: float
    c2: float

    @classmethod
    def through(
        cls, t0: float, duration: float, a: float, y0: float, y1: float, zmp0: float, zmp1: float
    ) -> LipmSegment:
        """The solution of eq. 6 with y(t0) = y0, y(t1) = y1 and a ZMP moving linearly from zmp0 to zmp1."""
        aT = a * duration
        xi0 = y0 - zmp0
        xi1 = y1 - zmp1
        c2 = (xi1 - xi0 * math.cosh(aT)) / math.sinh(aT)
        return cls(t0, duration, a, zmp0, (zmp1 - zmp0) / duration, xi0, c2)

    @classmethod
    def from_rest(cls, t0: float, duration: float, a: float, y1: float, v1: float) -> LipmSegment:
        """First step: the COG starts at rest (ẏ(t0) = 0) and reaches the periodic gait's state y(t1) = y1,
        ẏ(t1) = v1, so that the following double support runs at the periodic constant velocity. The ZMP is
        held fixed; eq. 7 with ẏ(t0) = 0 gives c2 = 0, c1 = v1/(a·sinh(aT)), zmp = y1 − c1·cosh(aT)."""
        aT = a * duration
        c1 = v1 / (a * math.sinh(aT))
        return cls(t0, duration, a, y1 - c1 * math.cosh(aT), 0.0, c1, 0.0)

    @classmethod
    def to_rest(cls, t0: float, duration: float, a: float, y0: float, v0: float) -> LipmSegment:
        """Last step, the time reverse of `from_rest`: from the periodic state y(t0) = y0, ẏ(t0) = v0 to rest
        (ẏ(t1) = 0) about a fixed ZMP: ξ = c·cosh(a(t1 − t)), c = −v0/(a·sinh(aT)), zmp = y0 − c·cosh(aT)."""
        aT = a * duration
        ch, sh = math.cosh(aT), math.sinh(aT)
        c = -v0 / (a * sh)
        return cls(t0, duration, a, y0 - c * ch, 0.0, c * ch, -c * sh)

    def evaluate(self, t: float) -> tuple[float, float, float, float]:
        """Position, velocity, acceleration of the COG and the ZMP at time t (τ clamped to the phase)."""
        tau = min(max(t - self.t0, 0.0), self.duration)
        ch, sh = math.cosh(self.a * tau), math.sinh(self.a * tau)
        xi = self.c1 * ch + self.c2 * sh
        zmp = self.zmp0 + self.zmp_rate * tau
        pos = zmp + xi
        vel = self.zmp_rate + self.a * (self.c1 * sh + self.c2 * ch)
        acc = self.a**2 * xi
        return pos, vel, acc, zmp


def lateral_sway_boundary(d: float, a: float, t_single: float, t_double: float) -> float:
    """Lateral COG offset y_b from the walking line at both ends of single support (see module docstring).

    d: signed lateral ZMP offset of the support foot from the walking line [m] (middle of the foot: half
    the step width; inner edge: half the step width minus l_y/2).
    """
    th = math.tanh(0.5 * a * t_single)
    return d * a * th * t_double / (a * th * t_double + 2.0)


def lateral_sway_segment(t0: float, d: float, a: float, t_single: float, t_double: float) -> LipmSegment:
    """The periodic single-support lateral sway of eq. 7 about a ZMP fixed at d (walking-line coordinates)."""
    y_b = lateral_sway_boundary(d, a, t_single, t_double)
    c1 = y_b - d
    return LipmSegment(t0, t_single, a, d, 0.0, c1, -c1 * math.tanh(0.5 * a * t_single))


@dataclass(frozen=True)
class FrontalPeriodic:
    """Periodic frontal solution for step length L (module docstring): amplitude b [m], COG travel during
    single support `travel` [m] (symmetric about the support foot), and the double-support speed [m/s]."""

    b: float
    travel: float
    double_support_speed: float


def frontal_periodic(
    step_length: float, zmp_half_travel: float, a: float, t_single: float, t_double: float
) -> FrontalPeriodic:
    """Closed-form periodic frontal COG motion with the ZMP moving from −e to +e during single support."""
    e = zmp_half_travel
    half = 0.5 * a * t_single
    b = (step_length - 2 * e - 2 * e * t_double / t_single) / (2 * math.sinh(half) + a * t_double * math.cosh(half))
    v_d = 2 * e / t_single + a * b * math.cosh(half)
    return FrontalPeriodic(b, 2 * e + 2 * b * math.sinh(half), v_d)
