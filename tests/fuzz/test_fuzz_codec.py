"""Fuzz the frame decoder: any id (11/29-bit), any length 0–64, any bytes — it never raises; it drops and counts
bad frames, and what it returns lies within the DBC range (± one LSB)."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from canbus.codec import BusCodec
from canbus.frame import Frame
from canbus.matrix import CommunicationMatrix

MATRIX = CommunicationMatrix.load()
CODECS = {name: BusCodec(bus) for name, bus in MATRIX.buses.items()}


@st.composite
def frames(draw) -> Frame:
    bus = draw(st.sampled_from(sorted(CODECS)))
    message = draw(st.sampled_from(MATRIX.buses[bus].db.messages))
    if draw(st.booleans()):  # one of the bus's own messages: reaches the DLC and range checks
        frame_id, extended = message.frame_id, draw(st.sampled_from((message.is_extended_frame, True)))
    else:
        extended = draw(st.booleans())
        frame_id = draw(st.integers(0, 2**29 - 1 if extended else 2**11 - 1))
    length = message.length if draw(st.booleans()) else draw(st.integers(0, 64))
    data = draw(st.binary(min_size=length, max_size=length))
    return Frame(bus, frame_id, data, is_extended_id=extended, is_fd=length > 8)


@settings(max_examples=400, deadline=None)
@given(frame=frames())
def test_decode_never_raises_and_counts_every_dropped_frame(frame):
    codec = CODECS[frame.bus]
    before = (codec.stats.unknown_id, codec.stats.wrong_dlc, codec.stats.out_of_range)
    decoded = codec.decode(frame)
    after = (codec.stats.unknown_id, codec.stats.wrong_dlc, codec.stats.out_of_range)
    if decoded is None:
        assert sum(after) == sum(before) + 1  # exactly one reason counted
        return
    assert after == before
    message = codec.message(decoded.name)
    assert message.frame_id == frame.arbitration_id and message.length == len(frame.data)
    for signal in message.signals:
        value = decoded.signals[signal.name]
        if signal.minimum is not None:
            assert value >= signal.minimum - signal.scale
        if signal.maximum is not None:
            assert value <= signal.maximum + signal.scale
