"""``msic-hil stream --mode resident``: the drive plays the move from its own loaded table.

Set-up as the CSP bridge (:class:`msic_hil.master.stream.bridge.Bridge`: boot, identity, PDOs, NMT
start), then the table image by SDO (0x2101 its CRC-32, 0x2100 the header,
segmented; :mod:`msic_hil.drive.resident`), the settle window (0x2105) and mode
of operation -1.  The CiA 402 walk by RPDO as in CSP; then the target position
(the start plus the distance) and controlword bit 4: the drive plans the move with
its firmware and plays it on its own tick, whatever SYNC does.  The bridge keeps
sending SYNC and RPDO (enable operation, the same target) for monitoring by TPDO
until the drive reports the move settled (0x2104 = 4), then reads the residual the
drive measured over its own settle window (0x2106, 0x2107) and disables it.

The summary has the CSP stream's keys: the prediction is the Python planner's
move (:mod:`msic_codegen.planner.stages`, the reference the firmware is tested against),
the residual the drive's own figure (every tick of the window, none lost on the
bus), ``ticks_streamed`` the ticks the drive played.
"""

from __future__ import annotations

import time
import zlib
from typing import Any

import can
import numpy as np
from canopen.sdo import SdoAbortedError, SdoCommunicationError

from msic_hil.master.commission.link import LinkError
from msic_hil.master.commission.table import StreamTable
from msic_hil.master.stream.bridge import Bridge
from msic_hil.master.stream.stops import StopReason, StreamStopped
from msic_hil.master.summary.report import Summary
from msic_hil.protocol import cia402
from msic_hil.protocol import od as O
from msic_hil.protocol.cia402 import State

__all__ = ["ResidentBridge", "resident_table"]

def resident_table(image: bytes, distance: int | None = None,
                   name: str = "image") -> tuple[StreamTable, int]:
    """The move the drive will make from ``image``: its setpoints by the Python planner.

    Parameters
    ----------
    image : bytes
        A generated header with a planner, or a binary table image of one
        (``msic-codegen --image``).
    distance : int, optional
        Counts [the header's own TARGET_COUNTS; an image's longest distance].
    name : str
        What an error names as the table (its file).

    Returns
    -------
    (StreamTable, int)
        The reference setpoints (from 0) and the distance.

    Raises
    ------
    TableError
        Not a table with a planner.
    InputError
        A distance outside the planner's range.
    """
    from msic.errors import TableError
    from msic_codegen.header.reader import parse_header
    from msic_codegen.planner.image import IMAGE_MAGIC, read_image
    from msic_codegen.planner.stages import plan_counts, play_counts

    if int.from_bytes(image[:4], "little") == IMAGE_MAGIC:
        img = read_image(image, name)
        d = img.stages.dist_max if distance is None else int(distance)
        pb = play_counts(plan_counts(img.stages, d))
        return StreamTable(float(img.rate), img.counts_per_m, pb.pos.astype("int64"), img.a_max,
                           img.v_max, img.freqs, f"resident move of {d} counts"), d
    tab, _, problems = parse_header(image.decode("utf-8", errors="replace"))
    if tab.stages is None or problems:
        raise TableError("table", name, "a header with a run-time planner (msic-codegen "
                         "--units counts --distance-range MIN,MAX)", "; ".join(problems))
    d = tab.target_counts if distance is None else int(distance)
    pb = play_counts(plan_counts(tab.stages, d))
    return StreamTable(float(tab.rate), tab.counts_per_m, pb.pos.astype("int64"), tab.a_max,
                       tab.v_max, tab.freqs, f"resident move of {d} counts"), d


class ResidentBridge(Bridge):
    """The bridge of a drive-resident move (see the module docstring)."""

    def __init__(self, bus: can.BusABC, image: bytes, distance: int | None = None,
                 *args: Any, **kwargs: Any) -> None:
        table, self.distance = resident_table(image, distance)
        self.image = bytes(image)
        self.drive_residual: tuple[float, float] | None = None
        self.drive_ticks: int | None = None
        self._ahead: np.ndarray | None = None
        super().__init__(bus, table, *args, **kwargs)

    def start(self) -> None:
        """The CSP set-up, then the table image, the settle window and mode -1 by SDO."""
        if not self.link.ours:         # 0x2100.. and mode -1 are the msic drive's alone
            raise LinkError(self.opt.node, f"drive {self.opt.node} is not the msic drive "
                            "(0x1018): resident moves need its table image (0x2100) and "
                            "mode -1", parameter="mode", value="resident")
        super().start()
        link = self.link
        sdo = link.node.sdo
        # the drive answers the image's last segment once it has built the table, and then
        # works off what queued meanwhile: the handshake's time (an emulated host compiles
        # slowly), not the SDO default, for these transfers
        before, sdo.RESPONSE_TIMEOUT = sdo.RESPONSE_TIMEOUT, max(sdo.RESPONSE_TIMEOUT,
                                                                 self.opt.handshake_timeout_s)
        try:
            with link.reading():
                self._load(link, sdo)
        except SdoAbortedError as exc:
            raise StreamStopped(f"drive {self.opt.node} refused the table or mode -1 (SDO "
                                f"abort 0x{exc.code:08X})") from None
        except SdoCommunicationError as exc:
            raise StreamStopped(f"drive {self.opt.node} did not answer the table download "
                                f"within {sdo.RESPONSE_TIMEOUT:g} s ({exc})") from None
        finally:
            sdo.RESPONSE_TIMEOUT = before

    def _load(self, link: Any, sdo: Any) -> None:
        sdo[O.TABLE_IMAGE_CRC].raw = zlib.crc32(self.image)
        sdo[O.TABLE_IMAGE].raw = self.image
        if link.read(O.TABLE_LOADED) != 1:
            raise StreamStopped(f"drive {self.opt.node} did not load the table")
        sdo[O.RESIDENT_SETTLE].raw = self.settle_ticks
        sdo[O.MODES].raw = cia402.MODE_RESIDENT
        if link.read(O.MODES_DISPLAY) != cia402.MODE_RESIDENT:
            raise StreamStopped(f"drive {self.opt.node} did not take mode -1 (0x6061 = "
                                f"{link.read(O.MODES_DISPLAY)})")

    def await_following(self) -> None:
        """Mode -1 plays the drive's own table: there is no target it could ignore."""

    def stream(self) -> None:
        """Command the move, monitor it until the drive has settled, read its residual."""
        target = self.hold_target() + self.distance
        self.offset = self.hold_target()
        self.stream_cycle0 = self.n
        self.open_window()
        for _ in range(2):
            self.cycle(cia402.ENABLE_OPERATION, target)
        K, S = self.table.ticks_total, self.settle_ticks
        started = time.monotonic()
        # the drive's own tick sets the pace: wait for it (an emulated host is slow), ask it
        # by SDO about twice a second once the feedback says it has arrived
        limit = (K + S) * self.table.period * 4 + 10.0 + self.opt.ramp_timeout_s
        every = max(1, round(0.5 / self.wall_period)) if self.wall_period > 0 else 100
        k = 0
        while True:
            self.check_nmt()
            if self.fb.state is not State.OPERATION_ENABLED:
                raise StreamStopped(f"drive left operation enabled ({self.fb.state}, reason "
                                    f"{self.fb.fault_label})", StopReason.LEFT_ENABLED)
            if self.on_cycle is not None:
                self.on_cycle(k)
            self.cycle(cia402.ENABLE_OPERATION | 0x10, target)
            self.last_tick_sent = self._tick_reached()   # where a stop now would say it was
            k += 1
            if k % every == 0 and self.fb.position == target and self._settled():
                break
            if time.monotonic() - started > limit:
                raise StreamStopped(f"the resident move did not settle in {limit:.3g} s")
        self.last_tick_sent = K
        self.close_window()
        self.counting = False

    def _tick_reached(self) -> int:
        """The move's tick the drive has reached, from the position it reports: the first
        planned setpoint at or past it (on the running maximum: the move need not be
        monotone)."""
        ref = self.table.position_counts
        if self.fb.position is None:
            return 0
        sign = 1 if ref[-1] >= ref[0] else -1
        if self._ahead is None:
            self._ahead = np.maximum.accumulate(sign * ref)
        k = int(np.searchsorted(self._ahead, sign * (self.fb.position - self.offset),
                                side="left"))
        return min(k, ref.size - 1)

    def _settled(self) -> bool:
        """The drive says the move and its settle window are done (reads its figures)."""
        link = self.link
        try:
            with link.reading():
                if link.read(O.RESIDENT_STATE) != 4:
                    return False
                sdo = link.node.sdo
                self.drive_residual = (float(sdo[O.RESIDENT_THETA].raw),
                                       float(sdo[O.RESIDENT_ETA].raw))
                self.drive_ticks = link.read(O.RESIDENT_TICKS)
        except (SdoAbortedError, SdoCommunicationError):
            return False
        return True

    def summary(self, stop_reason: str | None = None) -> Summary:
        s = super().summary(stop_reason)
        s.drive_mode = "resident"
        s.warnings = [w for w in s.warnings if not w.startswith("residual not measured")]
        if stop_reason is None and self.drive_residual is not None:
            s.residual_theta, s.residual_eta = self.drive_residual
            s.residual_samples = self.settle_ticks
            s.ticks_streamed = (self.drive_ticks or 0) + 1
        return s
