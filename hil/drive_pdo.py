"""The drive's PDO tables and the CiA 301 codes it answers with.

A PDO is read off the dictionary (communication 0x14xx / 0x18xx, mapping
0x16xx / 0x1Axx) whenever one of those objects is written; a mapping is
checked when its count (sub 0) is written, as CiA 301 has it: every entry an
existing, mappable object of its full length and the right direction, 64
bits at most.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from canopen.objectdictionary import NUMBER_TYPES, ObjectDictionary, ODVariable
from canopen.sdo import SdoAbortedError

from . import od as O
from .axis import Reason
from .cia402 import QUICK_STOP_OPTIONS

# SDO abort codes (CiA 301 table 22)
ABORT_UNSUPPORTED = 0x06010000
ABORT_NOT_MAPPABLE = 0x06040041
ABORT_PDO_LENGTH = 0x06040042
ABORT_VALUE_RANGE = 0x06090030
ABORT_VALUE_HIGH = 0x06090031
ABORT_VALUE_LOW = 0x06090032
ABORT_DEVICE_STATE = 0x08000022

EMCY_CODES = {Reason.PDO_LENGTH: 0x8210, Reason.WATCHDOG: 0x8250, Reason.BUS_SILENT: 0x8100,
              Reason.HEARTBEAT: 0x8130, Reason.NMT_STOPPED: 0x8100,
              Reason.FOLLOWING_ERROR: 0x8611, Reason.V_MAX: 0xFF05, Reason.A_MAX: 0xFF06,
              Reason.MODE: 0xFF09}
"""EMCY error code of each fault (CiA 301 / 402; 0xFFxx: device specific)."""
EMCY_PDO_TOO_LONG = 0x8220
ERROR_REGISTER_BITS = {0x81: 0x11, 0x82: 0x11, 0x86: 0x21, 0xFF: 0x81}
"""Error register (0x1001) by the code's high byte: generic + communication / profile /
manufacturer."""

TRANS_TYPES = frozenset(range(241)) | {254, 255}
SYNCHRONOUS = range(241)

ABORT_NO_OBJECT = 0x06020000


@dataclass
class Pdo:
    number: int
    cob: int
    trans_type: int
    entries: list[ODVariable]
    length: int
    fmt: struct.Struct
    last: bytes | None = None
    cycle_at: int | None = None
    """Where 0x2007 (the SYNC this RPDO is for) sits among the entries, if mapped."""


def var_of(od: ObjectDictionary, index: int, sub: int) -> ODVariable:
    obj = od[index]
    return obj if isinstance(obj, ODVariable) else obj[sub]


def check_mapping(od: ObjectDictionary, value: Callable[[int, int], Any], index: int,
                  n: int) -> None:
    """Refuse ``n`` entries of mapping ``index`` with CiA 301's abort code."""
    rx = index < O.TPDO_MAP
    bits = 0
    for sub in range(1, n + 1):
        entry = value(index, sub)
        obj, osub, size = entry >> 16, (entry >> 8) & 0xFF, entry & 0xFF
        if obj not in od:
            raise SdoAbortedError(ABORT_NO_OBJECT)
        var = var_of(od, obj, osub)
        if not var.pdo_mappable or len(var) != size \
                or not (var.writable if rx else var.readable):
            raise SdoAbortedError(ABORT_NOT_MAPPABLE)
        bits += size
    if bits > 64:
        raise SdoAbortedError(ABORT_PDO_LENGTH)


def configured(od: ObjectDictionary, value: Callable[[int, int], Any], comm: int,
               mapping: int) -> list[Pdo]:
    """The valid PDOs of one direction, as the dictionary now says."""
    out = []
    for n in range(4):
        cob = value(comm + n, 1)
        if cob & 0x80000000:
            continue
        entries = []
        for sub in range(1, value(mapping + n, 0) + 1):
            e = value(mapping + n, sub)
            entries.append(var_of(od, e >> 16, (e >> 8) & 0xFF))
        fmt = struct.Struct("<" + "".join(v.STRUCT_TYPES[v.data_type].format[-1]
                                          for v in entries))
        at = [i for i, v in enumerate(entries) if v.index == O.TARGET_CYCLE]
        out.append(Pdo(n + 1, cob & 0x7FF, value(comm + n, 2), entries, fmt.size, fmt,
                       cycle_at=at[0] if at else None))
    return out


def check_write(od: ObjectDictionary, value: Callable[[int, int], Any], index: int,
                subindex: int, var: ODVariable, data: bytes, enabled: bool,
                a_max_counts: int) -> None:
    """Refuse a write the drive cannot take, with CiA 301's abort code (raises
    SdoAbortedError); ``enabled``: the axis is enabled; ``a_max_counts``: its own limit."""
    v = var.decode_raw(data) if var.data_type in NUMBER_TYPES else None
    if isinstance(v, (int, float)):
        if var.min is not None and v < var.min:
            raise SdoAbortedError(ABORT_VALUE_LOW)
        if var.max is not None and v > var.max:
            raise SdoAbortedError(ABORT_VALUE_HIGH)
    if index == O.MODES and v not in (0, 8):
        raise SdoAbortedError(ABORT_VALUE_RANGE)
    if index == O.QUICK_STOP_OPTION and v not in QUICK_STOP_OPTIONS:
        raise SdoAbortedError(ABORT_VALUE_RANGE)
    if index == O.ABORT_CONNECTION and v not in (1, 3):
        raise SdoAbortedError(ABORT_VALUE_RANGE)
    if index == O.QUICK_STOP_DECEL and v is not None and v > a_max_counts:
        raise SdoAbortedError(ABORT_VALUE_HIGH)
    if index == O.INTERPOLATION_PERIOD and enabled:
        raise SdoAbortedError(ABORT_DEVICE_STATE)
    if index == O.COB_ID_SYNC and v is not None and (v & 0x40000000 or v & 0x7FF == 0):
        raise SdoAbortedError(ABORT_VALUE_RANGE)   # this drive consumes SYNC only
    if (O.RPDO_COMM <= index < O.RPDO_COMM + 4 or O.TPDO_COMM <= index < O.TPDO_COMM + 4) \
            and subindex == 2 and v not in TRANS_TYPES:
        raise SdoAbortedError(ABORT_VALUE_RANGE)
    if (O.RPDO_MAP <= index < O.RPDO_MAP + 4 or O.TPDO_MAP <= index < O.TPDO_MAP + 4) \
            and subindex == 0 and v:
        check_mapping(od, value, index, int(v))
