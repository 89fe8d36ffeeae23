"""Frame lengths: Davis et al. 2007 worst case and exact stuffing, the latter against a bit-by-bit reference."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from canbus.frame_length import exact_bits, transmission_ns, worst_case_bits
from tests.can_reference import crc15, stuffed, unstuffed
from tests.can_reference import frame_bits as reference_bits


def test_worst_case_matches_davis_2007():
    assert worst_case_bits(8) == 135  # the brief's figure
    assert worst_case_bits(8, extended=True) == 160
    assert worst_case_bits(0) == 34 + 13 + 33 // 4
    assert transmission_ns(135, 1_000_000) == 135_000
    assert transmission_ns(135, 500_000) == 270_000


def test_the_reference_stuffing_rule():
    def stuff_bits(bits: list[int]) -> int:
        return len(stuffed(bits)) - len(bits)

    assert stuff_bits([0] * 5) == 1
    assert stuff_bits([0] * 4 + [1] * 4) == 0
    # the stuff bit after five zeros is a one and starts the next run: 00000(1)1111 -> a second stuff bit
    assert stuff_bits([0] * 5 + [1] * 4) == 2
    assert stuff_bits([0, 1] * 20) == 0


def test_the_reference_stuffed_region_is_g_plus_data_bits():
    assert len(unstuffed(0x123, bytes(8))) == 34 + 64
    assert len(unstuffed(0x1ABCDEF0 & 0x1FFFFFFF, bytes(3), extended=True)) == 54 + 24


@given(st.integers(0, 0x7FF), st.binary(min_size=0, max_size=8))
def test_exact_length_is_within_the_worst_case(frame_id, data):
    bits = exact_bits(frame_id, data)
    assert 34 + 8 * len(data) + 13 <= bits <= worst_case_bits(len(data))


@given(st.integers(0, 0x1FFFFFFF), st.binary(min_size=0, max_size=8))
def test_exact_length_is_within_the_worst_case_extended(frame_id, data):
    bits = exact_bits(frame_id, data, extended=True)
    assert 54 + 8 * len(data) + 13 <= bits <= worst_case_bits(len(data), extended=True)


# --- against an independent reference (tests/can_reference.py: the frame written out bit by bit) ---------------
def test_the_reference_crc_is_the_catalogued_crc_15_can():
    bits = [(byte >> (7 - i)) & 1 for byte in b"123456789" for i in range(8)]
    assert crc15(bits) == 0x059E  # CRC-15/CAN check value (Williams' catalogue of parametrised CRCs)


def test_an_all_zero_frame_by_hand():
    """Id 0, no data: SOF, 11 identifier bits, RTR, IDE, r0 and the DLC are 19 zeros and their CRC-15 is 0, so
    34 zeros, a stuff bit after every fifth (6), then 13 unstuffed bits: 53 (the worst case is 55)."""
    assert reference_bits(0, b"") == 53
    assert exact_bits(0, b"") == 53 and worst_case_bits(0) == 55


@given(st.integers(0, 0x7FF), st.binary(min_size=0, max_size=8))
def test_exact_length_equals_the_bit_by_bit_reference(frame_id, data):
    assert exact_bits(frame_id, data) == reference_bits(frame_id, data)


RUNS = st.sampled_from([0x00, 0xFF, 0x0F, 0xF0, 0x07, 0xF8, 0x80, 0x01]) | st.integers(0, 255)  # long runs of bits


@settings(max_examples=500)
@given(
    st.booleans(), st.sampled_from([0, 0x7FF, 0x400, 0x3FF]) | st.integers(0, 0x1FFFFFFF), st.lists(RUNS, max_size=8)
)
def test_exact_length_equals_the_reference_where_runs_are_long(extended, frame_id, data):
    """Stuff bits everywhere, also in and right after the CRC (where the frame's last stuffed bit is)."""
    frame_id &= 0x1FFFFFFF if extended else 0x7FF
    assert exact_bits(frame_id, bytes(data), extended) == reference_bits(frame_id, bytes(data), extended=extended)


@given(st.integers(0, 0x1FFFFFFF), st.binary(min_size=0, max_size=8))
def test_exact_length_equals_the_bit_by_bit_reference_extended(frame_id, data):
    assert exact_bits(frame_id, data, extended=True) == reference_bits(frame_id, data, extended=True)
