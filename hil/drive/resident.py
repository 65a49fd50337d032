"""Drive-resident moves: a table downloaded by SDO, moves planned and played by the drive itself.

The master downloads a generated header with a planner (``msic-codegen --units counts
--distance-range ...``), or a binary table image of one (``--image``: its stages, loaded
by the firmware's own C ``<p>_load_image`` into the firmware the drive runs, its factory
firmware if none was downloaded: nothing is compiled), into 0x2100 (a DOMAIN, segmented
SDO), having written its CRC-32 (zlib, of the bytes) to 0x2101.  At the end of a
header's transfer the drive checks that CRC, then that the header is byte for byte what
msic-codegen writes for the values it holds (:mod:`msic_codegen.design.regenerate`:
nothing the generator did not write is compiled, whatever its CRCs), and builds it into
its firmware (:class:`msic_hil.drive.firmware.Firmware`: the C that msic-codegen wrote,
compiled on the host, called through ctypes), which
checks the table's own CRC (``<PREFIX>_CRC32``).  A bad image is refused with SDO
abort 0x08000020 and EMCY 0x6300, and the drive keeps the table it had.

In mode of operation -1 (manufacturer-specific, ``cia402.MODE_RESIDENT``), a rising edge of
controlword bit 4 (new set-point, as in profile position mode) starts a move to the
target position 0x607A: the firmware plans ``D = target - position`` and each drive
cycle takes the next setpoint of ``<p>_move_next``.  No table, or a distance the
planner refuses, is EMCY 0xFF10 and no motion.  Every setpoint still passes the
drive's own limits (its a_max guard, v_max, following error): the table is not trusted.
Controlword bit 8 (halt) during a move stops it shaped: the firmware's ``<p>_move_stop``
(a negated copy of the move's own stage, :mod:`msic_codegen.planner.stop`) brings the axis
to rest within a_max with every designed mode at rest, and the move is then done where it
rests (0x607A is not reached; 0x2108 becomes the stopped move's length); while halt is set
no move starts.  The drive's own quick stop stays what it was: its ramp, then disabled.
0x2104 tells the move's state (0 idle, 1 moving, 2 done, 3 refused, 4 settled).  The
drive itself measures the residual over its own settle window, the 0x2105 ticks after
the move's last setpoint (0x2106 swing, 0x2107 sloshing: max |.|), so the figure is
exact whatever the bus lost; 0x2108 is the plan's length in ticks.

A service of the drive (:mod:`msic_hil.drive.node` composes it): it is given where its
EMCYs go and what to tell when a build kept the drive busy, as callables; never the drive.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable
from enum import IntEnum
from typing import TYPE_CHECKING

from canopen.sdo.exceptions import SdoAbortedError

from msic_hil.protocol.reasons import Reason

if TYPE_CHECKING:
    from msic_hil.drive.firmware import Firmware

__all__ = ["ABORT_STATE", "ABORT_STORE", "CW_HALT", "CW_NEW_SETPOINT", "EMCY_MOVE_REFUSED",
           "EMCY_TABLE", "ResidentMover", "ResidentState"]

ABORT_STORE = 0x08000020
"""CiA 301: data cannot be transferred or stored to the application."""
ABORT_STATE = 0x08000022
"""CiA 301: ... because of the present device state (a resident move is playing)."""
EMCY_TABLE = 0x6300
"""CiA 301 EMCY: software, data set (a table image refused)."""
EMCY_MOVE_REFUSED = 0xFF10
"""Manufacturer EMCY: a resident move refused (no table, or a distance out of its range)."""
CW_NEW_SETPOINT = 0x10
"""Controlword bit 4: a rising edge starts a move (profile position's new set-point)."""
IMAGE_MAGIC = b"MSTB"
"""The first bytes of a binary table image (``msic-codegen --image``), not a header's."""
CW_HALT = 0x100
"""Controlword bit 8: halt, a playing move stopped shaped (``<p>_move_stop``)."""


class ResidentState(IntEnum):
    """0x2104."""

    IDLE = 0
    MOVING = 1
    DONE = 2
    REFUSED = 3
    SETTLED = 4
    """Done, and the settle window (0x2105 ticks) measured: 0x2106 / 0x2107."""


def _generated(image: bytes) -> bool:
    """The image is byte for byte what msic-codegen writes for its own values.

    Checked before anything is compiled: the header is C the drive builds and runs, and a
    CRC covers only the table data, so only the generator's own text is ever built
    (:mod:`msic_codegen.design.regenerate`).
    """
    from msic_codegen.design.regenerate import regenerated_problem

    try:
        text = image.decode("utf-8")
    except UnicodeDecodeError:
        return False
    return regenerated_problem(text, header_name="0x2100") is None


class ResidentMover:
    """The drive's loaded firmware and its one move.

    Parameters
    ----------
    send_emcy : callable
        ``send_emcy(code, reason)``: an EMCY (a table refused, a move refused).
    on_built : callable
        A table was built (the drive was busy, the master not silent: its heartbeat timed
        afresh).
    """

    def __init__(self, send_emcy: Callable[[int, Reason], None],
                 on_built: Callable[[], None]) -> None:
        self.send_emcy = send_emcy
        self.on_built = on_built
        self.firmware: Firmware | None = None
        self.state = ResidentState.IDLE
        self.start = 0
        self.target = 0
        self.loads = self.refusals = 0
        self.ticks = 0
        self.settle = 0
        self.theta = self.eta = 0.0
        self._settled = 0
        self._prev_cw = 0
        self.halts = 0
        self.halted = False

    def load(self, image: bytes, declared: int) -> None:
        """Check and build an image; on any problem EMCY 0x6300 and an SDO abort.

        Parameters
        ----------
        image : bytes
            The downloaded 0x2100.
        declared : int
            0x2101, the image's CRC-32 as the master computed it.

        Raises
        ------
        SdoAbortedError
            0x08000020, the old table kept; 0x08000022 while a move is playing.
        """
        from msic.errors import MsicError
        from msic_hil.drive.firmware import Firmware

        if self.state is ResidentState.MOVING:     # never swap the firmware under a move
            raise SdoAbortedError(ABORT_STATE)
        if image[:4] == IMAGE_MAGIC:
            self._load_image(image, declared)
            return
        fw = None
        if zlib.crc32(image) == declared and _generated(image):  # else a byte changed on
            try:                                                 # the way, or not ours
                fw = Firmware(image)
            except MsicError:                    # not a table with a planner
                fw = None
            if fw is not None and not fw.crc_ok:  # the table edited after generation
                fw.close()
                fw = None
        if fw is None:
            self.refusals += 1
            self.send_emcy(EMCY_TABLE, Reason.TABLE)
            raise SdoAbortedError(ABORT_STORE)
        old, self.firmware = self.firmware, fw
        self.loads += 1
        self.on_built()                          # busy building, not a silent master
        self.state = ResidentState.IDLE
        if old is not None:
            old.close()

    def _load_image(self, image: bytes, declared: int) -> None:
        """A binary table image into the firmware the drive runs (its own factory firmware
        first if none was downloaded): the C loader checks every field; refused, the drive
        keeps the table it had."""
        from msic.errors import MsicError
        from msic_hil.drive.firmware import Firmware, factory_header

        fw, built = self.firmware, False
        if fw is None and zlib.crc32(image) == declared:
            try:
                fw, built = Firmware(factory_header().encode("utf-8")), True
            except MsicError:                    # no compiler for the factory firmware
                fw = None
        if fw is None or zlib.crc32(image) != declared or not fw.load_image(image):
            if built and fw is not None:
                fw.close()
            self.refusals += 1
            self.send_emcy(EMCY_TABLE, Reason.TABLE)
            raise SdoAbortedError(ABORT_STORE)
        self.firmware = fw
        self.loads += 1
        self.on_built()
        self.state = ResidentState.IDLE

    def observe(self, theta: float, eta: float) -> None:
        """After each cycle: the crane's outputs, for the settle window after a move.

        Parameters
        ----------
        theta, eta : float
            Swing angle (rad) and wall elevation (m) at the end of the cycle.
        """
        if self.state is ResidentState.DONE:
            self.theta, self.eta = max(self.theta, abs(theta)), max(self.eta, abs(eta))
            self._settled += 1
            if self._settled >= self.settle:
                self.state = ResidentState.SETTLED

    def setpoint(self, controlword: int, target: float, demand: float,
                 enabled: bool, settle: int = 1000) -> float:
        """The axis's setpoint for this cycle in mode -1 (the demand held when not moving).

        Parameters
        ----------
        controlword : int
            0x6040 this cycle.
        target : float
            0x607A, counts.
        demand : float
            Where the axis's demand is now, counts.
        enabled : bool
            Operation enabled.
        settle : int
            0x2105: ticks after the move the drive measures the residual over.

        Returns
        -------
        float
        """
        rising = bool(controlword & CW_NEW_SETPOINT) and not self._prev_cw & CW_NEW_SETPOINT
        self._prev_cw = controlword
        if not enabled:
            if self.state is ResidentState.MOVING:
                self.state = ResidentState.IDLE      # the axis ramps down on its own
            return float(round(demand))
        if rising and self.state is not ResidentState.MOVING and not controlword & CW_HALT:
            self.settle = max(int(settle), 1)
            self._start(round(target) - round(demand), round(demand))
        if self.state is ResidentState.MOVING:
            assert self.firmware is not None
            if controlword & CW_HALT and not self.halted:
                stop = self.firmware.stop()
                if stop is not None:             # (a sealed move: always, while it plays)
                    self.target = self.start + stop[2]
                    self.ticks = stop[1]
                    self.halted = True
                    self.halts += 1
            p = self.firmware.next()
            if p is not None:
                return float(self.start + p)
            self.state = ResidentState.DONE
        done = self.state in (ResidentState.DONE, ResidentState.SETTLED)
        return float(self.target if done else round(demand))

    def _start(self, distance: int, start: int) -> None:
        fw = self.firmware
        if fw is None or fw.plan(distance) != 0:
            self.state = ResidentState.REFUSED
            self.refusals += 1
            self.send_emcy(EMCY_MOVE_REFUSED, Reason.MOVE_REFUSED)
            return
        self.start, self.target = start, start + distance
        self.ticks = fw.ticks
        self.theta = self.eta = 0.0
        self._settled = 0
        self.halted = False
        self.state = ResidentState.MOVING
