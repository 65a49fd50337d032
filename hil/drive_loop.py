"""The virtual drive's bus loop: frames in, the drive's clock when SYNC stops."""

from __future__ import annotations

import threading
import time

import can

from .drive import CanopenDrive


def run_drive(bus: can.BusABC, drive: CanopenDrive, stop: threading.Event,
              sync_timeout: float = 0.1) -> None:
    """Boot ``drive`` on ``bus`` and serve it until ``stop`` is set.

    SYNC clocks the drive.  If none arrives for ``sync_timeout`` s while the axis
    may move, the drive runs on its own clock at its period, so a silent bus
    still trips the watchdog and the ramp reaches rest.
    """
    if drive.network is None:
        drive.attach(bus)
    drive.boot()
    try:
        while not stop.is_set():
            now = time.monotonic()
            own = drive.axis.needs_clock() and now - drive.last_sync > sync_timeout
            frame = bus.recv(timeout=drive.axis.period if own else min(sync_timeout, 0.05))
            if frame is not None:
                drive.receive(frame)
            elif own:
                drive.own_cycle()
            drive.poll(time.monotonic())
    finally:
        drive.local.nmt.stop_heartbeat()
