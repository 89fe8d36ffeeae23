"""CAN 2.0 frame lengths on the wire: the worst case of Davis et al. 2007 and the exact length with stuffing.

Davis, Burns, Bril, Lukkien, "Controller Area Network (CAN) schedulability analysis: Refuted, revisited and
revised", Real-Time Systems 35 (2007), eq. (1) and (2): a frame with ``s`` data bytes takes at most

    C = (g + 8·s + 13 + ⌊(g + 8·s − 1) / 4⌋) · τ_bit

with ``g`` = 34 (11-bit identifier) or 54 (29-bit identifier) bits subject to stuffing, 13 bits not stuffed
(CRC delimiter, ACK slot and delimiter, 7 bits end of frame, 3 bits interframe space), and at most one stuff
bit per four bits after the first. An 8-byte 11-bit frame is 135 bits. The exact length counts the stuff bits
of the real bit stream. Writing that bit stream (and its CRC-15) is done here by hand because no maintained
Python library exposes the CAN 2.0 bit layout: both the CRC-15 and the stuffing counter run bit by bit through
a message's head once, then a byte at a time from tables through each frame's data and CRC (a lockstep tick
asks for the length of every frame on every bus, most of them with new payloads).
"""

from __future__ import annotations

from functools import lru_cache

STUFFED_HEADER_BITS = {False: 34, True: 54}  # g of Davis et al., by is_extended_id
UNSTUFFED_TRAILER_BITS = 13
_CRC15_POLY = 0x4599
_CRC_BITS = 15


def worst_case_bits(dlc: int, extended: bool = False) -> int:
    """Worst-case frame length in bits (Davis et al. 2007, eq. 1), interframe space included."""
    if not 0 <= dlc <= 8:
        raise ValueError(f"classic CAN DLC must be 0..8, got {dlc}")
    g = STUFFED_HEADER_BITS[extended]
    return g + 8 * dlc + UNSTUFFED_TRAILER_BITS + (g + 8 * dlc - 1) // 4


def _crc_bit(crc: int, bit: int) -> int:
    """One step of the CAN CRC-15 shift register (ISO 11898-1, 10.4.2.6)."""
    feedback = bit ^ ((crc >> 14) & 1)
    crc = (crc << 1) & 0x7FFF
    return crc ^ _CRC15_POLY if feedback else crc


def _crc_byte_table() -> list[int]:
    table = []
    for byte in range(256):
        crc = 0
        for i in range(8):
            crc = _crc_bit(crc, (byte >> (7 - i)) & 1)
        table.append(crc)
    return table


_CRC_TABLE = _crc_byte_table()

# The stuffing counter's state: 0 before the first bit, else 2 * run + bit for a run of ``run`` (1..4) equal
# bits of value ``bit`` (a run of five is never a state: the stuff bit ends it and starts a run of one).
_STATES = 10


def _stuff_step(state: int, bit: int) -> tuple[int, int]:
    """The next state after ``bit`` and whether a stuff bit follows it: after five equal bits the transmitter
    inserts one of the opposite value, which starts the next run (stuff bits count towards runs)."""
    run, value = divmod(state, 2)
    run = run + 1 if run and value == bit else 1
    if run == 5:
        return 2 * 1 + (1 - bit), 1
    return 2 * run + bit, 0


def _stuff_byte_table() -> list[tuple[int, int]]:
    """(state, byte) → (next state, stuff bits in that byte), indexed ``state * 256 + byte``."""
    table = []
    for state in range(_STATES):
        for byte in range(256):
            s, stuffed = state, 0
            for i in range(8):
                s, extra = _stuff_step(s, (byte >> (7 - i)) & 1)
                stuffed += extra
            table.append((s, stuffed))
    return table


_STUFF_TABLE = _stuff_byte_table()


def _head(arbitration_id: int, dlc: int, extended: bool) -> tuple[int, int]:
    """Start-of-frame to the DLC as (value, width): SOF, identifier, RTR/SRR, IDE, reserved bits, DLC."""
    if extended:  # SOF, 11-bit base, SRR = 1, IDE = 1, 18-bit extension, RTR, r1, r0, DLC
        value = ((arbitration_id >> 18) << 27) | (0b11 << 25) | ((arbitration_id & 0x3FFFF) << 7) | dlc
        return value, 39
    return (arbitration_id << 7) | dlc, 19  # SOF, 11-bit identifier, RTR, IDE, r0, DLC


@lru_cache(maxsize=4096)
def _after_head(arbitration_id: int, dlc: int, extended: bool) -> tuple[int, int, int, int]:
    """The CRC-15 register, the stuffing counter's state and the stuff bits after start-of-frame to the DLC,
    and their width: the same for every frame of one message, so computed bit by bit once per message."""
    head, width = _head(arbitration_id, dlc, extended)
    crc, state, stuffed = 0, 0, 0
    for i in range(width - 1, -1, -1):
        bit = (head >> i) & 1
        crc = _crc_bit(crc, bit)
        state, extra = _stuff_step(state, bit)
        stuffed += extra
    return crc, state, stuffed, width


@lru_cache(maxsize=65536)
def exact_bits(arbitration_id: int, data: bytes, extended: bool = False) -> int:
    """Length in bits of this exact data frame on the wire, interframe space included (cached: most frames
    repeat).

    From the message's head on, the CRC-15 and the stuffing counter run through the data a byte at a time; the
    CRC follows with one padding bit opposite to its last one (it can complete no run, so it adds no stuff bit)."""
    crc, state, stuffed, head_bits = _after_head(arbitration_id, len(data), extended)
    crc_table, stuff_table = _CRC_TABLE, _STUFF_TABLE
    for byte in data:
        crc = ((crc << 8) & 0x7FFF) ^ crc_table[((crc >> 7) ^ byte) & 0xFF]
        state, extra = stuff_table[state * 256 + byte]
        stuffed += extra
    tail = (crc << 1) | (~crc & 1)
    state, extra = stuff_table[state * 256 + (tail >> 8)]
    stuffed += extra + stuff_table[state * 256 + (tail & 0xFF)][1]
    return head_bits + 8 * len(data) + _CRC_BITS + stuffed + UNSTUFFED_TRAILER_BITS


def transmission_ns(bits: int, bitrate: int) -> int:
    """Time on the wire of ``bits`` bits at ``bitrate`` bit/s, in integer nanoseconds (rounded up)."""
    return -(-bits * 1_000_000_000 // bitrate)
