"""The table's CRC-32: the bytes of its items, little-endian, in the order the header lists them.

Pure functions; nothing here does I/O.
"""

from __future__ import annotations

import struct
import zlib
from typing import Any

import numpy as np

__all__ = ["crc_of_items"]


def crc_of_items(items: list[tuple[str, str, Any]]) -> int:
    """CRC-32 (zlib's) of the items' little-endian bytes, in order.

    Parameters
    ----------
    items : list of (kind, name, value)
        As :meth:`DriveTable.crc_items` lists them.

    Returns
    -------
    int
        The CRC-32.
    """
    crc = 0
    for kind, _name, value in items:
        if kind == "str":
            b = value.encode("ascii")
            crc = zlib.crc32(struct.pack("<q", len(b)) + b, crc)
        elif kind == "i64":
            crc = zlib.crc32(struct.pack("<q", int(value)), crc)
        elif kind == "f64":
            crc = zlib.crc32(struct.pack("<d", float(value)), crc)
        elif kind in ("a_i32", "a_i64"):
            dt = "<i4" if kind == "a_i32" else "<i8"
            crc = zlib.crc32(np.asarray(value, dtype=dt).tobytes(), crc)
        elif kind == "a_f64":
            crc = zlib.crc32(np.asarray(value, dtype="<f8").tobytes(), crc)
        else:  # pragma: no cover - a programming error, not an input
            raise ValueError(kind)
    return crc
