"""What ``msic-hil calibrate`` records: the crane's sensor objects, or any object named by index.

TPDO2 carries the first signal, TPDO3 the second
(:class:`msic_hil.master.commission.link.LinkOptions` ``sensor_objects``); each is decoded
by its EDS data type.
"""

from __future__ import annotations

from typing import Any

from msic.errors import BusError, InputError
from msic_hil.protocol import od as O

__all__ = ["SIGNALS", "check_signals", "signal_objects"]

SIGNALS = {"theta": (O.SWING_ANGLE, "swing angle 0x2000, rad"),
           "eta": (O.WALL_ELEVATION, "wall elevation 0x2001, m")}
"""The crane's sensor objects ``--signal`` names; any other numeric, PDO-mappable object of
the drive's EDS is named by its index (``0x6077``, say a vendor's analog input)."""

def signal_objects(signals: tuple[str, ...]) -> tuple[int, ...]:
    """The object index of each ``--signal`` (a name of :data:`SIGNALS` or ``0xIIII``).

    Parameters
    ----------
    signals : tuple of str

    Returns
    -------
    tuple of int

    Raises
    ------
    InputError
        A name that is neither, none, or more than two (TPDO2 and TPDO3 carry them).
    """
    if not 1 <= len(signals) <= 2 or len(set(signals)) != len(signals):
        raise InputError("signal", ",".join(signals) or "none",
                         "one or two different signals (TPDO2 and TPDO3 carry them)")
    out = []
    for n in signals:
        if n in SIGNALS:
            out.append(SIGNALS[n][0])
            continue
        try:
            index = int(n, 16) if n.lower().startswith("0x") else None
        except ValueError:
            index = None
        if index is None or not 0x1000 <= index <= 0xFFFF:
            raise InputError("signal", n, "one of " + ", ".join(
                f"{k} ({v[1]})" for k, v in SIGNALS.items()) + ", or an object index 0xIIII "
                "of the drive's EDS")
        out.append(index)
    return tuple(out)


def check_signals(signals: tuple[str, ...], od: Any) -> tuple[int, ...]:
    """Refuse, before any motion, a session that could not measure what it needs.

    Parameters
    ----------
    signals : tuple of str
        The ``--signal`` names.
    od : ObjectDictionary
        The drive's EDS.

    Returns
    -------
    tuple of int
        The objects the stream maps (TPDO2, TPDO3).

    Raises
    ------
    InputError
        A signal that is not a name or an index.
    BusError
        The crane's sensor objects asked (the default) of a drive that has none, or an
        object the EDS lacks or cannot map.
    """
    objs = signal_objects(signals)
    crane = all(n in SIGNALS for n in signals)
    if crane and not O.has_sensors(od):
        raise BusError("signal", ",".join(signals),
                       "a drive with the sensor objects 0x2000 (swing angle) and 0x2001 (wall "
                       "elevation) and the SYNC counter 0x2002; this drive's EDS has none",
                       "name an object of the drive that carries the load's motion "
                       "(--signal 0xIIII, e.g. an analog input with an inclinometer)")
    for index in objs:
        O.decoder(od, index)           # in the EDS, numeric, PDO-mappable
    return objs
