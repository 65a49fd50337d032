"""The drive's object dictionary: the EDS, the objects the bridge needs, their codes.

``hil/msic_drive.eds`` (CiA 306) is the one definition of the virtual drive's
objects; the drive serves it (``canopen.LocalNode``) and the bridge reads it,
or a vendor's EDS, to address a real drive.  Indices are named here once
(CiA 301 communication objects 0x1000-0x1FFF, the drive's own 0x2000-0x2FFF,
CiA 402 0x6000-0x6FFF).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING

from msic.errors import BusError

if TYPE_CHECKING:   # canopen is imported by the functions that need it (--help stays light)
    from canopen.objectdictionary import ObjectDictionary, ODVariable

__all__ = ["AHEAD_OBJECTS", "BRIDGE_OBJECTS", "LINK_OPTIONAL", "NAMES", "OPTIONAL_OBJECTS",
           "SENSOR_OBJECTS", "check_objects", "decoder", "eds_identity", "eds_path",
           "has_sensors", "interpolation_period", "is_msic", "load_od", "msic_identity",
           "period_of", "var_of"]

DEVICE_TYPE = 0x1000
ERROR_REGISTER = 0x1001
ERROR_FIELD = 0x1003
COB_ID_SYNC = 0x1005
CYCLE_PERIOD = 0x1006
COB_ID_EMCY = 0x1014
CONSUMER_HEARTBEAT = 0x1016
PRODUCER_HEARTBEAT = 0x1017
IDENTITY = 0x1018
RPDO_COMM, RPDO_MAP, TPDO_COMM, TPDO_MAP = 0x1400, 0x1600, 0x1800, 0x1A00

SWING_ANGLE = 0x2000
WALL_ELEVATION = 0x2001
SYNC_COUNTER = 0x2002
FAULT_REASON = 0x2003
FAULT_CYCLE = 0x2004
MISSED_RPDOS = 0x2005
REJECTED_FRAMES = 0x2006
TARGET_CYCLE = 0x2007
ACCEL_LIMIT = 0x2010
VELOCITY_LIMIT = 0x2011
WATCHDOG_CYCLES = 0x2012
STOP_DECEL_MIN = 0x2013
STOP_TIME_BOUND = 0x2014
TABLE_IMAGE = 0x2100
TABLE_IMAGE_CRC = 0x2101
TABLE_LOADED = 0x2102
TABLE_CRC = 0x2103
RESIDENT_STATE = 0x2104
RESIDENT_SETTLE = 0x2105
RESIDENT_THETA = 0x2106
RESIDENT_ETA = 0x2107
RESIDENT_TICKS = 0x2108

ABORT_CONNECTION = 0x6007
ERROR_CODE = 0x603F
CONTROLWORD = 0x6040
STATUSWORD = 0x6041
QUICK_STOP_OPTION = 0x605A
MODES = 0x6060
MODES_DISPLAY = 0x6061
POSITION_ACTUAL = 0x6064
FOLLOWING_WINDOW = 0x6065
VELOCITY_ACTUAL = 0x606C
TARGET_POSITION = 0x607A
QUICK_STOP_DECEL = 0x6085
VELOCITY_OFFSET = 0x60B1
INTERPOLATION_PERIOD = 0x60C2
FOLLOWING_ERROR = 0x60F4
SUPPORTED_MODES = 0x6502

DEVICE_TYPE_SERVO = 0x00020192
"""CiA 402 (0x192) servo drive (type 0x02)."""
SUPPORTED_CSP = 1 << 7

BRIDGE_OBJECTS = (DEVICE_TYPE, IDENTITY, COB_ID_SYNC,
                  PRODUCER_HEARTBEAT, RPDO_COMM, RPDO_MAP, TPDO_COMM, TPDO_MAP,
                  TPDO_COMM + 1, TPDO_MAP + 1, CONTROLWORD, STATUSWORD, MODES, MODES_DISPLAY,
                  POSITION_ACTUAL, TARGET_POSITION, INTERPOLATION_PERIOD, SUPPORTED_MODES)
"""Every object the bridge reads, writes or maps on any drive: its EDS must have them."""
LINK_OPTIONAL = (CYCLE_PERIOD, CONSUMER_HEARTBEAT)
"""Written where the EDS has them: optional in CiA 301 (without 0x1006 the SYNC period is
the bridge's alone; without 0x1016 the drive does not watch the master's heartbeat)."""
SENSOR_OBJECTS = (SWING_ANGLE, WALL_ELEVATION, SYNC_COUNTER)
"""Mapped when the drive has them (this one does): the crane's sensors and the cycle."""
AHEAD_OBJECTS = (TARGET_CYCLE, SYNC_COUNTER)
"""With these the bridge sends each target ahead, naming its SYNC (kernel SYNC)."""
OPTIONAL_OBJECTS = (*LINK_OPTIONAL, FOLLOWING_ERROR, VELOCITY_OFFSET, QUICK_STOP_DECEL,
                    FAULT_REASON, FAULT_CYCLE, MISSED_RPDOS, REJECTED_FRAMES, TARGET_CYCLE,
                    ACCEL_LIMIT, VELOCITY_LIMIT, STOP_DECEL_MIN, STOP_TIME_BOUND,
                    TPDO_COMM + 2, TPDO_MAP + 2, ERROR_CODE)
"""Read when present (figures for the summary), never required.  0x2013 is the drive's
minimum stop deceleration (counts/s^2, the floor of 0x6085); 0x2014 the time (ms, at the
present 0x6085 and 0x60C2) within which any stop of this drive is at rest, counted from the
last cycle it followed its master: what a master waits for a stop before it names one
that did not finish."""

NAMES = {v: k.lower() for k, v in globals().items()
         if k.isupper() and isinstance(v, int) and 0x1000 <= v <= 0x6FFF}


def eds_path() -> Path:
    """The virtual drive's EDS, ``hil/msic_drive.eds`` (package data of ``msic_hil``).

    Returns
    -------
    Path
    """
    return Path(__file__).parent.parent / "msic_drive.eds"


def load_od(node: int, eds: str | Path | None = None) -> ObjectDictionary:
    """The object dictionary of ``eds`` (ours by default) for node ``node``.

    Parameters
    ----------
    node : int
        CANopen node ID (COB-IDs with ``$NODEID`` resolve to it).
    eds : str or Path, optional
        A CiA 306 EDS [:func:`eds_path`].

    Returns
    -------
    ObjectDictionary
        canopen's dictionary of the EDS.

    Raises
    ------
    BusError
        The file is missing or canopen cannot read it.
    """
    import canopen

    path = Path(eds) if eds is not None else eds_path()
    if not path.is_file():
        raise BusError("eds", str(path), "an existing CiA 306 EDS file")
    try:
        return canopen.import_od(str(path), node)
    except Exception as exc:   # configparser / canopen parse errors: say which file
        raise BusError("eds", str(path), "an EDS canopen.import_od can read",
                          f"{type(exc).__name__}: {exc}") from None


def check_objects(od: ObjectDictionary, required: tuple[int, ...] = BRIDGE_OBJECTS,
                  source: str = "eds") -> None:
    """Refuse an EDS missing any object the bridge needs, naming the first one missing.

    Parameters
    ----------
    od : ObjectDictionary
        The drive's dictionary.
    required : tuple of int
        The indices it must have [:data:`BRIDGE_OBJECTS`].
    source : str
        The parameter named in the error.

    Raises
    ------
    BusError
        An object is missing.
    """
    for index in required:
        if index not in od:
            raise BusError(source, f"0x{index:04X} missing",
                              f"an EDS with object 0x{index:04X} "
                              f"({NAMES.get(index, 'required').replace('_', ' ')})")


def decoder(od: ObjectDictionary, index: int) -> tuple[int, Callable[[bytes], float]]:
    """(bytes, decode) of a numeric object as a TPDO carries it (its EDS data type).

    Parameters
    ----------
    od : ObjectDictionary
    index : int

    Returns
    -------
    (int, callable)
        Its length in bytes and ``bytes -> float``.

    Raises
    ------
    BusError
        No such object, not PDO-mappable, or not a number.
    """
    from canopen.objectdictionary import DOMAIN, OCTET_STRING, VISIBLE_STRING, ODVariable

    if index not in od:
        raise BusError("signal", f"0x{index:04X}", "an object in the drive's EDS")
    var = var_of(od, index)
    st = ODVariable.STRUCT_TYPES.get(var.data_type)
    if st is None or var.data_type in (VISIBLE_STRING, OCTET_STRING, DOMAIN):
        raise BusError("signal", f"0x{index:04X}", "a numeric object (INTEGERn, UNSIGNEDn, "
                       "REAL32, REAL64)")
    if not var.pdo_mappable:
        raise BusError("signal", f"0x{index:04X}", "an object the EDS marks PDO-mappable "
                       "(PDOMapping=1): it is read every cycle")
    return st.size, lambda data: float(var.decode_raw(data))


def has_sensors(od: ObjectDictionary) -> bool:
    """Whether ``od`` has the crane's sensor objects and the SYNC counter.

    Parameters
    ----------
    od : ObjectDictionary

    Returns
    -------
    bool
    """
    return all(i in od for i in SENSOR_OBJECTS)


def interpolation_period(rate: float, prefer_ms: bool = False) -> tuple[int, int]:
    """0x60C2 (value, index): period = value * 10**index s, exact for the drive's rate.

    Parameters
    ----------
    rate : float
        Cycle rate, Hz.
    prefer_ms : bool
        Index -3 (10^-3 s) wherever the period is whole milliseconds 1..255: what a
        master writes, as drives that take only index -3 refuse others [the coarsest
        index that holds it].

    Returns
    -------
    tuple of int
        (value 1..255, index -6..-1).

    Raises
    ------
    BusError
        No such pair gives 1 / rate exactly (the object cannot hold the period).
    """
    period = 1.0 / rate
    for index in ((-3,) if prefer_ms else ()) + tuple(range(-1, -7, -1)):
        value = round(period / 10.0**index)
        if 1 <= value <= 255 and math.isclose(value * 10.0**index, period, rel_tol=1e-12):
            return value, index
    raise BusError("rate", rate, "a rate whose period is v * 10^i s with v 1..255, "
                      "i -6..-1 (CiA 402 object 0x60C2), e.g. 100, 250, 500, 1000, 2000 Hz")


def period_of(value: int, index: int) -> float:
    """The period (s) 0x60C2's value and index say.

    Parameters
    ----------
    value, index : int
        0x60C2 sub 1 and sub 2: period = value * 10**index s.

    Returns
    -------
    float
        The period, s.
    """
    return value * 10.0**index


def var_of(od: ObjectDictionary, index: int, sub: int = 0) -> ODVariable:
    """The dictionary entry of ``index`` / ``sub`` (a variable, or a record's member).

    Parameters
    ----------
    od : ObjectDictionary
        The dictionary.
    index, sub : int
        The object.

    Returns
    -------
    ODVariable
        Its entry (``sub`` ignored for a plain variable).
    """
    from canopen.objectdictionary import ODVariable

    obj = od[index]
    return obj if isinstance(obj, ODVariable) else obj[sub]


def eds_identity(od: ObjectDictionary) -> tuple[int | None, int | None]:
    """(vendor ID, product code) an EDS states: [DeviceInfo], else 0x1018's defaults.

    Parameters
    ----------
    od : ObjectDictionary

    Returns
    -------
    tuple
        Each None where the EDS states none.
    """
    info = od.device_information
    out: list[int | None] = []
    for sub, given in ((1, info.vendor_number), (2, info.product_number)):
        if given is None and IDENTITY in od and sub in od[IDENTITY]:
            given = od[IDENTITY][sub].default
        out.append(None if given is None else int(given))
    return out[0], out[1]


@lru_cache(maxsize=1)
def msic_identity() -> tuple[int | None, int | None]:
    """The msic drive's 0x1018 vendor and product, as ``hil/msic_drive.eds`` states them.

    Returns
    -------
    tuple
        (vendor ID, product code).
    """
    return eds_identity(load_od(1))


def is_msic(vendor: int | None, product: int | None) -> bool:
    """Whether a 0x1018 vendor and product (an EDS's or a drive's answer) name the msic
    drive: only then are 0x2000-0x2FFF the project's objects.

    Parameters
    ----------
    vendor, product : int or None
        0x1018:1 and :2.

    Returns
    -------
    bool
    """
    return vendor is not None and (vendor, product) == msic_identity()
