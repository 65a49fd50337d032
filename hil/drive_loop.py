"""The virtual drive's bus loop: frames in, the drive's own clock when SYNC stops."""

from __future__ import annotations

import threading

import can

from .drive import CanopenDrive

__all__ = ["run_drive"]


def run_drive(bus: can.BusABC, drive: CanopenDrive, stop: threading.Event,
              sync_timeout: float = 0.1) -> None:
    """Boot ``drive`` on ``bus`` and serve it until ``stop`` is set.

    SYNC clocks the drive.  If none arrives for ``sync_timeout`` s (of the drive's
    ``clock``) while the axis may move, the drive runs on its own clock at its period,
    so a silent bus still trips the watchdog and the ramp reaches rest.

    Parameters
    ----------
    bus : can.BusABC
        The drive's end of the bus (attached here if the drive is not yet).
    drive : CanopenDrive
        The node served.
    stop : threading.Event
        Set to end the loop (the heartbeat producer stops with it).
    sync_timeout : float
        Seconds without SYNC after which a moving drive runs on its own clock.
    """
    if drive.network is None:
        drive.attach(bus)
    drive.boot()
    clock = drive.clock
    try:
        while not stop.is_set():
            now = clock()
            own = drive.axis.needs_clock() and now - drive.last_sync > sync_timeout
            frame = bus.recv(timeout=drive.axis.period if own else min(sync_timeout, 0.05))
            if frame is not None:
                drive.receive(frame)
            elif own:
                drive.own_cycle()
            drive.poll(clock())
    finally:
        drive.local.nmt.stop_heartbeat()
