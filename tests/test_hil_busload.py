"""The frame-bit count behind the bus load: stuffing, CRC-15, known frames, a cycle's load."""

from __future__ import annotations

import os

import can
from hypothesis import given, settings
from hypothesis import strategies as st

from msic_hil.protocol.busload import bus_load, crc15, cycle_load, frame_bits, stuff_count


def _stuff_reference(bits: str) -> int:
    count, run, last = 0, 0, ""
    for b in bits:
        run = run + 1 if b == last else 1
        last = b
        if run == 5:
            count += 1
            last, run = ("1" if b == "0" else "0"), 1
    return count


@settings(max_examples=300, deadline=None)
@given(st.text(alphabet="01", min_size=1, max_size=140))
def test_stuff_count_matches_bit_by_bit_stuffing(bits: str) -> None:
    assert stuff_count(bits) == _stuff_reference(bits)


def _crc15_reference(bits: str) -> int:
    crc = 0
    for b in bits:
        nxt = int(b) ^ ((crc >> 14) & 1)
        crc = (crc << 1) & 0x7FFF
        if nxt:
            crc ^= 0x4599
    return crc


@settings(max_examples=200, deadline=None)
@given(st.text(alphabet="01", min_size=1, max_size=140))
def test_crc15_matches_the_bitwise_definition(bits: str) -> None:
    assert crc15(bits) == _crc15_reference(bits)


def test_frame_bits_known_frames() -> None:
    # all-zero standard frame, ID 0, DLC 8: SOF, ID, RTR, IDE, r0 (15 zeros), DLC 1000,
    # 64 data zeros, its CRC-15, then the 13-bit tail (delimiters, ACK, EOF, intermission)
    zero = can.Message(arbitration_id=0, data=bytes(8), is_extended_id=False)
    body = "0" * 15 + "1000" + "0" * 64
    stuffed = body + format(_crc15_reference(body), "015b")
    assert frame_bits(zero) == len(stuffed) + _stuff_reference(stuffed) + 13
    # an 8-byte frame never exceeds the classic worst case 8n + 44 + floor((34 + 8n - 1)/4) + 3
    for data in (bytes(8), b"\xff" * 8, bytes(range(8))):
        m = can.Message(arbitration_id=0x201, data=data, is_extended_id=False)
        assert 111 <= frame_bits(m) <= 64 + 44 + (34 + 64 - 1) // 4 + 3


def test_cycle_load_is_the_worst_case_of_its_frames() -> None:
    frames = [(0x80, 0), (0x201, 6), (0x181, 8), (0x281, 8), (0x381, 8)]
    worst = cycle_load(frames, 1000.0, 1e6)
    msgs = [can.Message(arbitration_id=c, data=bytes(range(1, n + 1)), is_extended_id=False)
            for c, n in frames]
    typical = bus_load(msgs * 1000, 1.0, 1e6)
    assert 0.45 < typical <= worst < 0.6
    assert cycle_load(frames, 1000.0, 5e5) == 2 * worst


def test_a_socketcan_socket_gets_a_receive_buffer_that_outlasts_a_busy_node():
    """Seen in the guest: the drive's 29 s table build overflowed the kernel's default
    receive queue and the master's next SDO request was dropped.  Any socket the bus holds
    is enlarged (root past rmem_max); a bus without one is left alone."""
    import socket

    from msic_hil.protocol.busopen import RECEIVE_BUFFER, _enlarge_receive_buffer

    class Fake:
        def __init__(self) -> None:
            self.socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

    bus = Fake()
    try:
        before = bus.socket.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)
        _enlarge_receive_buffer(bus)  # type: ignore[arg-type]
        after = bus.socket.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)
        assert after >= before
        if os.geteuid() == 0:         # SO_RCVBUFFORCE: the whole size (the kernel doubles it)
            assert after >= RECEIVE_BUFFER > before
    finally:
        bus.socket.close()
    _enlarge_receive_buffer(object())  # type: ignore[arg-type]  # no socket: nothing to do
