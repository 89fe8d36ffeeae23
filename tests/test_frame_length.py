"""Frame lengths: Davis et al. 2007 worst case and exact stuffing."""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from canbus.frame_length import (
    exact_bits,
    stuff_bit_count,
    stuffed_region,
    transmission_ns,
    worst_case_bits,
)


def test_worst_case_matches_davis_2007():
    assert worst_case_bits(8) == 135  # the brief's figure
    assert worst_case_bits(8, extended=True) == 160
    assert worst_case_bits(0) == 34 + 13 + 33 // 4
    assert transmission_ns(135, 1_000_000) == 135_000
    assert transmission_ns(135, 500_000) == 270_000


def test_stuffing_rule():
    assert stuff_bit_count([0] * 5) == 1
    assert stuff_bit_count([0] * 4 + [1] * 4) == 0
    # the stuff bit after five zeros is a one and starts the next run: 00000(1)1111 -> a second stuff bit
    assert stuff_bit_count([0] * 5 + [1] * 4) == 2
    assert stuff_bit_count([0, 1] * 20) == 0


def test_region_length_is_g_plus_data_bits():
    assert len(stuffed_region(0x123, bytes(8))) == 34 + 64
    assert len(stuffed_region(0x1ABCDEF0 & 0x1FFFFFFF, bytes(3), extended=True)) == 54 + 24


@given(st.integers(0, 0x7FF), st.binary(min_size=0, max_size=8))
def test_exact_length_is_within_the_worst_case(frame_id, data):
    bits = exact_bits(frame_id, data)
    assert 34 + 8 * len(data) + 13 <= bits <= worst_case_bits(len(data))


@given(st.integers(0, 0x1FFFFFFF), st.binary(min_size=0, max_size=8))
def test_exact_length_is_within_the_worst_case_extended(frame_id, data):
    bits = exact_bits(frame_id, data, extended=True)
    assert 54 + 8 * len(data) + 13 <= bits <= worst_case_bits(len(data), extended=True)
