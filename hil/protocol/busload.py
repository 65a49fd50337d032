"""Bits a classic CAN frame occupies on the wire, stuff bits included.

The frame is built bit by bit (SOF, arbitration, control, data, CRC-15), the
stuff bits counted exactly (after five equal bits the transmitter inserts the
complement, which counts towards the next run), then the fixed-form tail:
CRC delimiter, ACK slot and delimiter, 7 EOF bits and the 3-bit intermission.
"""

from __future__ import annotations

import re
from collections.abc import Iterable

import can

__all__ = ["CRC15_POLY", "TAIL_BITS", "bus_load", "crc15", "cycle_load", "frame_bits",
           "stuff_count"]

TAIL_BITS = 1 + 1 + 1 + 7 + 3
CRC15_POLY = 0x4599


def _bits(value: int, n: int) -> str:
    return format(value, f"0{n}b")


def _crc_table() -> list[int]:
    table = []
    for byte in range(256):
        crc = byte << 7
        for _ in range(8):
            crc = ((crc << 1) ^ CRC15_POLY) if crc & 0x4000 else crc << 1
            crc &= 0x7FFF
        table.append(crc)
    return table


_CRC_TABLE = _crc_table()


def crc15(bits: str) -> int:
    """CAN's CRC-15 of a bit string (init 0, so leading zero padding changes nothing).

    Parameters
    ----------
    bits : str
        ``"0"`` / ``"1"`` characters, SOF to the end of the data field.

    Returns
    -------
    int
        The 15-bit CRC.
    """
    padded = "0" * (-len(bits) % 8) + bits
    crc = 0
    for i in range(0, len(padded), 8):
        crc = ((crc << 8) & 0x7FFF) ^ _CRC_TABLE[((crc >> 7) ^ int(padded[i:i + 8], 2)) & 0xFF]
    return crc


_RUNS = re.compile(r"0+|1+")


def stuff_count(bits: str) -> int:
    """Stuff bits a transmitter inserts into ``bits``.

    In a run of equal bits one goes in after every 5; when a run ends exactly on
    a stuff bit, that (complement) bit starts the next run, which is one longer.

    Parameters
    ----------
    bits : str
        The stuffed part of the frame (SOF to the CRC), unstuffed.

    Returns
    -------
    int
        The number of stuff bits.
    """
    count, carry = 0, 0
    for m in _RUNS.finditer(bits):
        eff = m.end() - m.start() + carry
        count += eff // 5
        carry = 1 if eff % 5 == 0 else 0
    return count


def frame_bits(msg: can.Message) -> int:
    """Wire bits of ``msg`` (classic CAN, data or remote), intermission included.

    Parameters
    ----------
    msg : can.Message
        A classic CAN frame, standard or extended ID.

    Returns
    -------
    int
        Its bits on the wire, stuff bits included.

    Raises
    ------
    ValueError
        A CAN FD frame.
    """
    if msg.is_fd:
        raise ValueError("CAN FD frames are not modelled")
    dlc = msg.dlc
    data = b"" if msg.is_remote_frame else bytes(msg.data)[:dlc]
    rtr = 1 if msg.is_remote_frame else 0
    if msg.is_extended_id:
        aid = msg.arbitration_id
        head = "0" + _bits(aid >> 18, 11) + "11" + _bits(aid & 0x3FFFF, 18) + f"{rtr}00"
    else:
        head = "0" + _bits(msg.arbitration_id, 11) + f"{rtr}00"
    body = head + _bits(dlc, 4) + "".join(_bits(byte, 8) for byte in data)
    stuffed = body + _bits(crc15(body), 15)
    return len(stuffed) + stuff_count(stuffed) + TAIL_BITS


def bus_load(frames: Iterable[can.Message], duration_s: float, bitrate: float) -> float:
    """Fraction of ``duration_s`` at ``bitrate`` the frames occupy.

    Parameters
    ----------
    frames : iterable of can.Message
        The frames on the bus in the window.
    duration_s : float
        The window, s.
    bitrate : float
        Bit/s.

    Returns
    -------
    float
        The bus load (NaN for an empty window).
    """
    total = sum(frame_bits(m) for m in frames)
    return total / (duration_s * bitrate) if duration_s > 0 else float("nan")


def cycle_load(frames: Iterable[tuple[int, int]], rate: float, bitrate: float) -> float:
    """Bus load of one (COB-ID, data bytes) set of frames per cycle at ``rate``, with the
    stuffing of all-zero data (the most stuff bits a frame of that length can carry).

    Parameters
    ----------
    frames : iterable of (int, int)
        (COB-ID, data length) of each frame of one cycle.
    rate : float
        Cycles per second.
    bitrate : float
        Bit/s.

    Returns
    -------
    float
        The bus load.
    """
    bits = sum(frame_bits(can.Message(arbitration_id=cob, data=bytes(n), is_extended_id=False))
               for cob, n in frames)
    return bits * rate / bitrate
