"""CAN 2.0 frame lengths on the wire: the worst case of Davis et al. 2007 and the exact length with stuffing.

Davis, Burns, Bril, Lukkien, "Controller Area Network (CAN) schedulability analysis: Refuted, revisited and
revised", Real-Time Systems 35 (2007), eq. (1) and (2): a frame with ``s`` data bytes takes at most

    C = (g + 8·s + 13 + ⌊(g + 8·s − 1) / 4⌋) · τ_bit

with ``g`` = 34 (11-bit identifier) or 54 (29-bit identifier) bits subject to stuffing, 13 bits not stuffed
(CRC delimiter, ACK slot and delimiter, 7 bits end of frame, 3 bits interframe space), and at most one stuff
bit per four bits after the first. An 8-byte 11-bit frame is 135 bits. The exact length counts the stuff bits
of the real bit stream; writing that bit stream (and its CRC-15) is done here by hand because no maintained
Python library exposes the CAN 2.0 bit layout.
"""

from __future__ import annotations

from functools import lru_cache

STUFFED_HEADER_BITS = {False: 34, True: 54}  # g of Davis et al., by is_extended_id
UNSTUFFED_TRAILER_BITS = 13
_CRC15_POLY = 0x4599


def worst_case_bits(dlc: int, extended: bool = False) -> int:
    """Worst-case frame length in bits (Davis et al. 2007, eq. 1), interframe space included."""
    if not 0 <= dlc <= 8:
        raise ValueError(f"classic CAN DLC must be 0..8, got {dlc}")
    g = STUFFED_HEADER_BITS[extended]
    return g + 8 * dlc + UNSTUFFED_TRAILER_BITS + (g + 8 * dlc - 1) // 4


def _bits(value: int, width: int) -> list[int]:
    return [(value >> (width - 1 - i)) & 1 for i in range(width)]


def _crc15(bits: list[int]) -> int:
    crc = 0
    for bit in bits:
        feedback = bit ^ ((crc >> 14) & 1)
        crc = (crc << 1) & 0x7FFF
        if feedback:
            crc ^= _CRC15_POLY
    return crc


def stuffed_region(arbitration_id: int, data: bytes, extended: bool = False) -> list[int]:
    """The bits from start-of-frame to the end of the CRC sequence, before stuffing (a data frame)."""
    dlc = len(data)
    if extended:
        head = [0, *_bits(arbitration_id >> 18, 11), 1, 1, *_bits(arbitration_id & 0x3FFFF, 18), 0, 0, 0]
    else:
        head = [0, *_bits(arbitration_id, 11), 0, 0, 0]
    body = head + _bits(dlc, 4) + [bit for byte in data for bit in _bits(byte, 8)]
    return body + _bits(_crc15(body), 15)


def stuff_bit_count(bits: list[int]) -> int:
    """Number of stuff bits the transmitter inserts: one after every five equal bits (stuff bits included)."""
    count, run, previous = 0, 0, None
    for bit in bits:
        if bit == previous:
            run += 1
        else:
            run, previous = 1, bit
        if run == 5:
            count += 1
            run, previous = 1, 1 - bit  # the stuff bit starts the next run
    return count


@lru_cache(maxsize=65536)
def exact_bits(arbitration_id: int, data: bytes, extended: bool = False) -> int:
    """Length in bits of this exact data frame on the wire, interframe space included.

    Cached: every node's bus model asks for every frame, and most frames repeat (the bench's profile found this
    the largest cost of a lockstep tick)."""
    region = stuffed_region(arbitration_id, data, extended)
    return len(region) + stuff_bit_count(region) + UNSTUFFED_TRAILER_BITS


def transmission_ns(bits: int, bitrate: int) -> int:
    """Time on the wire of ``bits`` bits at ``bitrate`` bit/s, in integer nanoseconds (rounded up)."""
    return -(-bits * 1_000_000_000 // bitrate)
