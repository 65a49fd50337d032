"""The virtual drive in this process, on its own end of a python-can ``virtual`` bus.

The drive thread steps on each SYNC it receives, so the run is deterministic:
the bridge's timing changes when frames go out, never what the drive computes.
A stop ramp (and a resident move) runs on the drive's own tick instead, one
period per tick: its trajectory is the same, only no master can slow it.
``sync_bus()`` opens one more end of the same bus, for a periodic SYNC task
(python-can's thread-based ``send_periodic``) whose frames the bridge sees.
"""

from __future__ import annotations

import threading
import time
import uuid
from collections.abc import Callable
from types import TracebackType

import can

from msic_hil.drive.axis import DriveConfig
from msic_hil.drive.loop import run_drive
from msic_hil.drive.node import CanopenDrive
from msic_hil.sim.plant_stepper import ModalPlant

__all__ = ["EmbeddedDrive"]


class EmbeddedDrive:
    """Context manager: ``with EmbeddedDrive(cfg, plant) as bus:`` gives the bridge's bus end.

    Parameters
    ----------
    cfg : DriveConfig
        The drive's own configuration.
    plant : ModalPlant
        The crane it moves.
    channel : str, optional
        The virtual bus' channel [a fresh name].
    wrap_drive_bus : callable, optional
        Wraps the drive's end of the bus (fault injection).
    sync_timeout : float
        Seconds without SYNC after which a moving drive runs on its own clock.
    eds : str, optional
        Another EDS for the drive to serve.
    clock : callable
        The drive's supervision clock (:class:`~msic_hil.drive.node.CanopenDrive`) [time.monotonic].

    Raises
    ------
    RuntimeError
        On leaving the block, if the drive's thread failed.
    """

    def __init__(self, cfg: DriveConfig, plant: ModalPlant, channel: str | None = None,
                 wrap_drive_bus: Callable[[can.BusABC], can.BusABC] | None = None,
                 sync_timeout: float = 0.5, eds: str | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        # no trailing digits: log writers read those as a channel number (BLF: < 65536)
        self.channel = channel or f"msic-hil-{uuid.uuid4().hex[:8]}-virtual"
        self.drive = CanopenDrive(cfg, plant, eds, clock)
        self._wrap = wrap_drive_bus
        self._stop = threading.Event()
        self._sync_timeout = sync_timeout
        self._thread: threading.Thread | None = None
        self.error: BaseException | None = None
        self.drive_bus: can.BusABC | None = None
        self.bridge_bus: can.BusABC | None = None
        self._extra: list[can.BusABC] = []

    def __enter__(self) -> can.BusABC:
        drive_bus: can.BusABC = can.Bus(interface="virtual", channel=self.channel)
        self.drive_bus = self._wrap(drive_bus) if self._wrap else drive_bus
        self.bridge_bus = can.Bus(interface="virtual", channel=self.channel)
        self._thread = threading.Thread(target=self._serve, name="msic-drive", daemon=True)
        self._thread.start()
        return self.bridge_bus

    def _serve(self) -> None:
        assert self.drive_bus is not None
        try:
            run_drive(self.drive_bus, self.drive, self._stop, self._sync_timeout)
        except BaseException as exc:  # surfaced by __exit__
            self.error = exc

    def sync_bus(self) -> can.BusABC:
        """One more end of the bus (a periodic SYNC task's), closed with the others."""
        bus = can.Bus(interface="virtual", channel=self.channel)
        self._extra.append(bus)
        return bus

    def __exit__(self, et: type[BaseException] | None, ev: BaseException | None,
                 tb: TracebackType | None) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
        for bus in (self.bridge_bus, self.drive_bus, *self._extra):
            if bus is not None:
                bus.shutdown()
        if self.error is not None and et is None:
            raise RuntimeError(f"virtual drive failed: {self.error!r}") from self.error
