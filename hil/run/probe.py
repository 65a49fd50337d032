"""Commissioning a drive without moving it: boot it and read what it says.

:func:`probe_drive` resets the drive's communication (NMT addressed to its node, never to
the bus), waits for its boot-up (or an SDO answer from a drive that ignores the reset) and
reads :class:`~msic_hil.master.commission.facts.DriveFacts`; a table is judged on them by
:mod:`msic_hil.master.commission.verdict`.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from msic.errors import BusError
from msic_hil.master.commission.facts import DriveFacts, read_facts

__all__ = ["probe_bus", "probe_drive", "probe_network"]


# ---- the bus end ------------------------------------------------------------------------
@contextmanager
def probe_network(bus: Any, od: Any, node_id: int, timeout_s: float = 5.0) -> Iterator[Any]:
    """canopen's master for node ``node_id`` on ``bus`` (the caller's; left open).

    Parameters
    ----------
    bus : can.BusABC
        The bus.
    od : canopen.ObjectDictionary
        The drive's EDS.
    node_id : int
        Its node ID.
    timeout_s : float
        SDO response timeout, s.

    Yields
    ------
    canopen.RemoteNode
        The drive, its SDO client ready.
    """
    import can
    import canopen

    net = canopen.Network(bus)
    node = canopen.RemoteNode(node_id, od)
    node.sdo.RESPONSE_TIMEOUT = timeout_s
    net.add_node(node)
    # canopen's own notifier polls once a second: stopping it on a quiet bus would wait
    net.notifier = can.Notifier(bus, net.listeners, 0.02)
    try:
        yield node
    finally:
        net.notifier.stop(2.0)


def probe_drive(node: Any, boot_timeout_s: float = 5.0) -> tuple[DriveFacts, str]:
    """Reset the drive's communication, wait for it, read its facts.

    Parameters
    ----------
    node : canopen.RemoteNode
        From :func:`probe_network`.
    boot_timeout_s : float
        Seconds to wait for the boot-up frame.

    Returns
    -------
    (DriveFacts, str)
        What it said, and how it answered ("boot-up" or "SDO": booted before and ignoring
        the reset).

    Raises
    ------
    BusError
        No boot-up, heartbeat or SDO answer.
    SdoFailure
        A mandatory object aborted (:func:`~msic_hil.master.commission.facts.read_facts`).
    """
    from canopen.sdo import SdoAbortedError, SdoCommunicationError

    booted = threading.Event()
    node.nmt.add_heartbeat_callback(lambda state: booted.set() if state == 0 else None)
    node.nmt.send_command(0x82)       # reset communication, addressed: 000 82 NN
    how = "boot-up"
    if not booted.wait(boot_timeout_s):
        try:
            node.sdo.upload(0x1000, 0)
            how = "SDO"
        except (SdoAbortedError, SdoCommunicationError):
            raise BusError("node", node.id, "a drive that answers: no boot-up, heartbeat or "
                           f"SDO answer within {boot_timeout_s:g} s (check node ID, "
                           "bitrate, wiring and power)") from None
    return read_facts(node), how


def probe_bus(choice: Any, od: Any, node_id: int, timeout_s: float = 5.0,
              rate: float = 1000.0, counts_per_m: float = 1e6) -> tuple[DriveFacts, str]:
    """Probe the drive on the bus ``choice`` names, or the virtual drive in this process.

    Parameters
    ----------
    choice : BusChoice
        From :func:`msic_hil.protocol.busopen.choose_bus`.
    od : canopen.ObjectDictionary
        The drive's EDS.
    node_id : int
        Its node ID.
    timeout_s : float
        Boot and SDO timeout, s.
    rate, counts_per_m : float
        The in-process drive's cycle and scale (a table's, where one is judged).

    Returns
    -------
    (DriveFacts, str)
        As :func:`probe_drive`.
    """
    if choice.embedded:
        from msic_hil.drive.axis import DriveConfig
        from msic_hil.drive.embedded import EmbeddedDrive
        from msic_hil.sim.plant_config import PlantConfig

        cfg = DriveConfig(node=node_id, rate=rate, counts_per_m=counts_per_m)
        with EmbeddedDrive(cfg, PlantConfig().build(), channel=choice.channel) as bus, \
                probe_network(bus, od, node_id, timeout_s) as node:
            return probe_drive(node, timeout_s)
    bus = choice.open()
    try:
        with probe_network(bus, od, node_id, timeout_s) as node:
            return probe_drive(node, timeout_s)
    finally:
        bus.shutdown()
