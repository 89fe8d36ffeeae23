"""Worst-case response times of CAN messages: the revised analysis of Davis, Burns, Bril & Lukkien (2007).

For message m (priority by identifier; C its worst-case length, T its period or minimum inter-arrival time, J its
queuing jitter, D its deadline; τ the bit time), section 3 of the paper:

* blocking (eq. 10): B_m = max C_k over the lower-priority messages k (a frame on the wire is not preempted);
* level-m busy period (eq. 12): t_m = B_m + Σ_{k ∈ hep(m)} ⌈(t_m + J_k)/T_k⌉·C_k, hep = higher or equal priority;
* instances in it (eq. 13): Q_m = ⌈(t_m + J_m)/T_m⌉;
* for every instance q = 0 … Q_m − 1 the queuing delay (eq. 14):
  w_m(q) = B_m + q·C_m + Σ_{k ∈ hp(m)} ⌈(w_m(q) + J_k + τ)/T_k⌉·C_k,
  and its response time (eq. 15): R_m(q) = J_m + w_m(q) − q·T_m + C_m;  R_m = max_q R_m(q).

Tindell's original analysis looked at q = 0 only, which is optimistic when the busy period holds more than one
instance of m (Davis et al. section 3 show a message it calls schedulable that misses its deadline); both are
here so that tests and users can compare. Every quantity is an integer number of nanoseconds; the fixed-point
iterations are written by hand because no maintained Python library implements this analysis.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class CanMessage:
    """One message for the analysis. Lower ``priority`` value = higher priority (the CAN identifier)."""

    name: str
    priority: int
    transmission_ns: int  # C: worst-case time on the wire
    period_ns: int  # T
    deadline_ns: int  # D
    jitter_ns: int = 0  # J


@dataclass(frozen=True)
class ResponseTime:
    name: str
    blocking_ns: int
    busy_period_ns: int | None  # None: the busy period does not end (utilisation ≥ 1)
    instances: int
    response_ns: int | None  # None: unbounded
    deadline_ns: int

    @property
    def schedulable(self) -> bool:
        return self.response_ns is not None and self.response_ns <= self.deadline_ns


def _ceil_div(a: int, b: int) -> int:
    return -(-a // b)


def _fixed_point(start: int, step, limit: int) -> int | None:
    """Iterate x = step(x) from ``start`` until it stops changing; None once it exceeds ``limit``."""
    x = start
    while True:
        nxt = step(x)
        if nxt == x:
            return x
        if nxt > limit:
            return None
        x = nxt


def utilisation(messages: list[CanMessage]) -> float:
    return sum(m.transmission_ns / m.period_ns for m in messages)


def analyse(messages: list[CanMessage], bit_ns: int, original: bool = False) -> list[ResponseTime]:
    """Worst-case response time of every message (``original=True``: Tindell's q = 0 analysis only)."""
    ordered = sorted(messages, key=lambda m: m.priority)
    limit = 1000 * max(m.period_ns for m in ordered)
    out = []
    for i, m in enumerate(ordered):
        higher, lower = ordered[:i], ordered[i + 1 :]
        blocking = max((k.transmission_ns for k in lower), default=0)
        out.append(_analyse_one(m, higher, blocking, bit_ns, limit, original))
    return out


def _analyse_one(
    m: CanMessage, higher: list[CanMessage], blocking: int, bit_ns: int, limit: int, original: bool
) -> ResponseTime:
    hep = [*higher, m]
    busy = _fixed_point(
        m.transmission_ns,
        lambda t: blocking + sum(_ceil_div(t + k.jitter_ns, k.period_ns) * k.transmission_ns for k in hep),
        limit,
    )
    if busy is None:
        return ResponseTime(m.name, blocking, None, 0, None, m.deadline_ns)
    instances = 1 if original else _ceil_div(busy + m.jitter_ns, m.period_ns)
    worst = 0
    for q in range(instances):

        def queuing(w: int, q: int = q) -> int:
            interference = sum(_ceil_div(w + k.jitter_ns + bit_ns, k.period_ns) * k.transmission_ns for k in higher)
            return blocking + q * m.transmission_ns + interference

        w = _fixed_point(blocking + q * m.transmission_ns, queuing, limit)
        if w is None:
            return ResponseTime(m.name, blocking, busy, instances, None, m.deadline_ns)
        worst = max(worst, m.jitter_ns + w - q * m.period_ns + m.transmission_ns)
    return ResponseTime(m.name, blocking, busy, instances, worst, m.deadline_ns)
