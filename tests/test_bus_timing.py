"""The virtual-time CAN model: arbitration by identifier, no preemption, delivery at the end of transmission."""

from __future__ import annotations

import random

from hypothesis import given
from hypothesis import strategies as st

from canbus.bus_timing import BusTimingModel
from canbus.frame import Frame
from tests.can_reference import frame_bits

US = 1_000


def _frame(frame_id: int, data: bytes = bytes(8)) -> Frame:
    return Frame("can0", frame_id, data)


def _bits_ns(frame: Frame) -> int:
    return frame_bits(frame.arbitration_id, frame.data) * US  # 1 Mbit/s: 1 µs per bit (independent reference)


def test_a_lone_frame_is_delivered_after_its_exact_length():
    model = BusTimingModel(1_000_000)
    frame = _frame(0x180)
    model.enqueue(frame, 100 * US)
    (delivery,) = model.advance(400 * US)
    assert delivery.start_ns == 100 * US
    assert delivery.end_ns == delivery.frame.timestamp_ns == 100 * US + _bits_ns(frame)


def test_frames_queued_together_go_in_identifier_order_back_to_back():
    model = BusTimingModel(1_000_000)
    frames = [_frame(i) for i in (0x183, 0x080, 0x181)]
    for frame in frames:
        model.enqueue(frame, 0)
    out = model.advance(10_000 * US)
    assert [d.frame.arbitration_id for d in out] == [0x080, 0x181, 0x183]
    assert out[1].start_ns == out[0].end_ns and out[2].start_ns == out[1].end_ns


def test_a_higher_priority_frame_waits_for_the_frame_on_the_wire_then_wins():
    model = BusTimingModel(1_000_000)
    model.enqueue(_frame(0x700), 0)
    model.enqueue(_frame(0x600), 0)
    model.enqueue(_frame(0x080), 10 * US)  # arrives while 0x600 is on the wire
    out = model.advance(10_000 * US)
    assert [d.frame.arbitration_id for d in out] == [0x600, 0x080, 0x700]
    assert out[1].start_ns == out[0].end_ns  # no preemption


def test_arbitration_at_the_horizon_is_deferred_until_later_frames_are_known():
    model = BusTimingModel(1_000_000)
    model.enqueue(_frame(0x700), 400 * US)
    assert model.advance(400 * US) == []  # may still lose against a frame queued at 400 µs
    model.enqueue(_frame(0x100), 400 * US)
    out = model.advance(800 * US)
    assert [d.frame.arbitration_id for d in out] == [0x100, 0x700]


def test_transmissions_that_end_after_the_horizon_are_delivered_later():
    model = BusTimingModel(1_000_000)
    frames = [_frame(0x180 + i, b"\x55" * 8) for i in range(5)]
    for frame in frames:
        model.enqueue(frame, 0)
    ends = [sum(_bits_ns(f) for f in frames[: i + 1]) for i in range(5)]
    first = model.advance(400 * US)
    rest = model.advance(800 * US)
    assert len(first) == sum(end <= 400 * US for end in ends) < 5  # ~5 × 130 µs do not fit in 400 µs
    assert [d.end_ns for d in first + rest] == ends
    assert all(d.end_ns <= 400 * US for d in first) and all(400 * US < d.end_ns <= 800 * US for d in rest)
    assert model.pending == 0


@given(st.lists(st.tuples(st.integers(0, 0x7FF), st.integers(0, 3)), min_size=1, max_size=30), st.randoms())
def test_enqueue_order_within_an_instant_does_not_change_the_outcome(items, rnd):
    frames = [(_frame(frame_id, bytes([frame_id & 0xFF]) * 4), tick * 400 * US) for frame_id, tick in items]
    shuffled = frames[:]
    random.Random(rnd.random()).shuffle(shuffled)

    def run(order):
        model = BusTimingModel(1_000_000)
        out = []
        for tick in range(4):
            for frame, queued in order:
                if queued == tick * 400 * US:
                    model.enqueue(frame, queued)
            out += model.advance((tick + 1) * 400 * US)
        out += model.advance(10**12)
        return [(d.frame.arbitration_id, d.start_ns, d.end_ns) for d in out]

    assert run(frames) == run(shuffled)
    starts = [s for _, s, _ in run(frames)]
    assert starts == sorted(starts)


def test_frames_with_one_identifier_leave_in_the_order_they_were_queued():
    model = BusTimingModel(1_000_000)
    for command in (4, 1, 2):  # SET_MODE, ENABLE, DISABLE as a node queued them
        model.enqueue(_frame(0x000, bytes([command, 0, 0])), 0)
    assert [d.frame.data[0] for d in model.advance(10_000 * US)] == [4, 1, 2]


def _reference_schedule(items: list[tuple[Frame, int]]) -> list[tuple[int, bytes, int, int, int]]:
    """The bus by its definition, frame by frame: when it is idle, of every frame queued by the earliest instant it
    can start, the one of the lowest (identifier, queue order) goes; it takes its exact length (independent bit
    count). (id, data, queued, start, end) in the order of transmission."""
    waiting = [(queued, (f.arbitration_id, seq), f) for seq, (f, queued) in enumerate(items)]
    idle, out = 0, []
    while waiting:
        start = max(idle, min(queued for queued, _, _ in waiting))
        winner = min((w for w in waiting if w[0] <= start), key=lambda w: w[1])
        waiting.remove(winner)
        queued, _, f = winner
        idle = start + _bits_ns(f)
        out.append((f.arbitration_id, f.data, queued, start, idle))
    return out


@given(
    st.lists(st.tuples(st.integers(0, 0x7FF), st.integers(0, 2000), st.binary(max_size=8)), min_size=1, max_size=60),
    st.lists(st.integers(1, 2100), max_size=12),
)
def test_the_model_fed_as_in_lockstep_gives_the_buss_schedule_by_its_definition(items, horizons):
    """Frames queued at any µs, each known to the model before it advances past its queue time (as the lockstep
    feeds it), and advanced in steps: the deliveries are the definition's, whatever the steps."""
    frames = sorted(((_frame(i, data), t * US) for i, t, data in items), key=lambda item: item[1])
    model, out, fed = BusTimingModel(1_000_000), [], 0
    for horizon in [*sorted(h * US for h in horizons), 10**12]:
        while fed < len(frames) and frames[fed][1] < horizon:
            model.enqueue(*frames[fed])
            fed += 1
        out += model.advance(horizon)
    assert model.pending == 0
    got = [(d.frame.arbitration_id, d.frame.data, d.queued_ns, d.start_ns, d.end_ns) for d in out]
    assert got == _reference_schedule(frames)
