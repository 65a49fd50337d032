"""Why the msic drive stopped, as it says so on the bus: object 0x2003 and the first
manufacturer byte of its EMCY.  The drive sets it, the master reads it (only from a drive
whose 0x1018 is the msic drive's: another vendor's byte is its own)."""

from __future__ import annotations

from enum import IntEnum

__all__ = ["Reason"]


class Reason(IntEnum):
    """Why the drive stopped (object 0x2003; the EMCY's first manufacturer byte)."""

    NONE = 0
    PDO_LENGTH = 4
    V_MAX = 5
    A_MAX = 6
    WATCHDOG = 7
    QUICK_STOP = 8
    MODE = 9
    BUS_SILENT = 10
    HEARTBEAT = 11
    NMT_STOPPED = 12
    FOLLOWING_ERROR = 13
    TABLE = 14
    MOVE_REFUSED = 15
