"""The virtual drive's bus loop: frames in, the drive's own clock when SYNC stops.

The state machine needs no clock (a controlword is taken when written, power-on at boot:
:mod:`msic_hil.drive.node`).  SYNC clocks the axis in CSP, but the drive's own tick runs a
resident move (mode -1) and every stop ramp: a stop from v_max then ends within the
drive's stop bound (0x2014) of wall time when the host keeps up (slower, never faster,
when it cannot: each tick is one period of the crane), whatever SYNCs the master sends or
does not.  With no SYNC at all while the axis moves (or a fault waits for its reaction),
the drive's own clock starts after ``sync_timeout``; enabled at rest, it holds without one.
"""

from __future__ import annotations

import threading

import can

from msic_hil.drive.node import CanopenDrive

__all__ = ["MAX_CATCH_UP", "MAX_DRAIN", "MAX_LAG_S", "run_drive"]

MAX_CATCH_UP = 20
"""Own ticks run between two looks at the bus, at most."""
MAX_DRAIN = 100
"""Frames taken at once before the ticks due."""
MAX_LAG_S = 0.1
"""Further behind its schedule than this, the own tick runs on from now (slower than real
time, still exact: the crane steps one period per tick)."""


def run_drive(bus: can.BusABC, drive: CanopenDrive, stop: threading.Event,
              sync_timeout: float = 0.1) -> None:
    """Boot ``drive`` on ``bus`` and serve it until ``stop`` is set.

    SYNC clocks the drive, but in mode -1 (a resident move) and on a stop ramp the drive's
    own tick does.  If no SYNC arrives for ``sync_timeout`` s (of the drive's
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
    next_tick: float | None = None
    try:
        while not stop.is_set():
            now = clock()
            if drive.own_clocked():
                # mode -1, a stop: the drive's own tick at its period, on absolute deadlines.
                # Frames first (all that wait: SDO, RPDO, heartbeats must not queue behind ticks),
                # then the ticks due, a few at a time; a host that cannot keep up runs
                # slower than real time (each tick is one period of the crane, so the move
                # is exact whatever the host or the bus do)
                next_tick = now if next_tick is None else next_tick
                frame = bus.recv(timeout=max(0.0, min(next_tick - now, 0.05)))
                drained = 0
                while frame is not None:
                    drive.receive(frame)
                    drive.poll(clock())
                    drained += 1
                    frame = bus.recv(timeout=0.0) if drained < MAX_DRAIN else None
                for _ in range(MAX_CATCH_UP):
                    if next_tick > clock():
                        break
                    drive.own_tick()
                    next_tick += drive.axis.period
                if clock() - next_tick > MAX_LAG_S:
                    next_tick = clock()        # behind for good: run on from now
                drive.poll(clock())
                continue
            next_tick = None
            own = drive.axis.needs_clock() and now - drive.last_sync > sync_timeout
            frame = bus.recv(timeout=drive.axis.period if own else min(sync_timeout, 0.05))
            if frame is not None:
                drive.receive(frame)
            elif own:
                drive.own_cycle()
            drive.poll(clock())
    finally:
        drive.local.nmt.stop_heartbeat()
