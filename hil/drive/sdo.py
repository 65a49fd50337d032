"""What the drive's SDO server refuses to store, with CiA 301's abort codes.

Every write (SDO download) is checked before canopen's ``LocalNode`` stores
it: the EDS's value range, the options this drive supports (0x6060 modes of
operation: 0 or 8 (CSP); 0x605A quick stop option code: 2 or 6; 0x6007 abort
connection option code: 1 or 3), the quick stop deceleration (0x6085) within
the drive's own range: never below its minimum stop deceleration (0x2013,
abort 0x06090032) nor above its a_max (0x2010, 0x06090031), so no master can
make a stop coast; no interpolation period (0x60C2) change
while enabled, SYNC consumed only (0x1005), PDO transmission types, and a
PDO mapping when its count (sub 0) is written: every entry an existing,
mappable object of its full length and the right direction, 64 bits at most.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from canopen.objectdictionary import NUMBER_TYPES, ObjectDictionary, ODVariable
from canopen.sdo import SdoAbortedError

from msic_hil.protocol import od as O
from msic_hil.protocol.cia402 import MODE_CSP, MODE_RESIDENT, QUICK_STOP_OPTIONS

__all__ = ["ABORT_DEVICE_STATE", "ABORT_NOT_MAPPABLE", "ABORT_NO_OBJECT", "ABORT_PDO_LENGTH",
           "ABORT_CONNECTION_OPTIONS", "ABORT_VALUE_HIGH", "ABORT_VALUE_LOW", "ABORT_VALUE_RANGE",
           "TRANS_TYPES",
           "check_mapping", "check_write"]

# SDO abort codes (CiA 301 table 22)
ABORT_NO_OBJECT = 0x06020000
ABORT_NOT_MAPPABLE = 0x06040041
ABORT_PDO_LENGTH = 0x06040042
ABORT_VALUE_RANGE = 0x06090030
ABORT_VALUE_HIGH = 0x06090031
ABORT_VALUE_LOW = 0x06090032
ABORT_DEVICE_STATE = 0x08000022

TRANS_TYPES = frozenset(range(241)) | {254, 255}
"""PDO transmission types this drive takes: synchronous 0..240, event-driven 254 / 255."""
ABORT_CONNECTION_OPTIONS = (1, 3)
"""0x6007 values taken (1: fault, 3: quick stop); 0 and 2 would let the load coast."""


def check_mapping(od: ObjectDictionary, value: Callable[[int, int], Any], index: int,
                  n: int) -> None:
    """Refuse ``n`` entries of mapping ``index`` with CiA 301's abort code.

    Parameters
    ----------
    od : ObjectDictionary
        The drive's dictionary.
    value : callable
        ``value(index, sub)``: an object's present value.
    index : int
        The mapping object (0x16xx RPDO, 0x1Axx TPDO).
    n : int
        Entries to be mapped (the count written to sub 0).

    Raises
    ------
    SdoAbortedError
        No such object, not mappable (or of another length or direction), over 64 bits.
    """
    rx = index < O.TPDO_MAP
    bits = 0
    for sub in range(1, n + 1):
        entry = value(index, sub)
        obj, osub, size = entry >> 16, (entry >> 8) & 0xFF, entry & 0xFF
        if obj not in od:
            raise SdoAbortedError(ABORT_NO_OBJECT)
        var = O.var_of(od, obj, osub)
        if not var.pdo_mappable or len(var) != size \
                or not (var.writable if rx else var.readable):
            raise SdoAbortedError(ABORT_NOT_MAPPABLE)
        bits += size
    if bits > 64:
        raise SdoAbortedError(ABORT_PDO_LENGTH)


def check_write(od: ObjectDictionary, value: Callable[[int, int], Any], index: int,
                subindex: int, var: ODVariable, data: bytes, enabled: bool,
                a_max_counts: int, decel_min_counts: int = 1) -> None:
    """Refuse a write the drive cannot take, with CiA 301's abort code.

    Parameters
    ----------
    od : ObjectDictionary
        The drive's dictionary.
    value : callable
        ``value(index, sub)``: an object's present value.
    index, subindex : int
        The object written.
    var : ODVariable
        Its entry in ``od``.
    data : bytes
        The raw value written.
    enabled : bool
        The axis is enabled (ready to switch on or further).
    a_max_counts : int
        The drive's own acceleration limit, counts/s^2 (0x2010): 0x6085's ceiling.
    decel_min_counts : int
        The drive's own minimum stop deceleration, counts/s^2 (0x2013): 0x6085's floor.

    Raises
    ------
    SdoAbortedError
        With the abort code of the first check failed.
    """
    v = var.decode_raw(data) if var.data_type in NUMBER_TYPES else None
    if isinstance(v, (int, float)):
        if var.min is not None and v < var.min:
            raise SdoAbortedError(ABORT_VALUE_LOW)
        if var.max is not None and v > var.max:
            raise SdoAbortedError(ABORT_VALUE_HIGH)
    if index == O.MODES and v not in (0, MODE_CSP, MODE_RESIDENT):
        raise SdoAbortedError(ABORT_VALUE_RANGE)
    if index == O.QUICK_STOP_OPTION and v not in QUICK_STOP_OPTIONS:
        raise SdoAbortedError(ABORT_VALUE_RANGE)
    if index == O.ABORT_CONNECTION and v not in ABORT_CONNECTION_OPTIONS:
        raise SdoAbortedError(ABORT_VALUE_RANGE)
    if index == O.QUICK_STOP_DECEL and v is not None:
        if v < decel_min_counts:
            raise SdoAbortedError(ABORT_VALUE_LOW)
        if v > a_max_counts:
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
