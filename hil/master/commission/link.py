"""The CANopen master's side of one drive: boot, check, configure by SDO, start.

Everything here is canopen's own client code (``RemoteNode``: SDO client,
NMT master, PDO maps saved by SDO, EMCY consumer, heartbeat consumer) run on a
:class:`~msic_hil.protocol.conet.BusNetwork`; the bridge (:mod:`msic_hil.master.stream.bridge`) only
adds the
cyclic part: one RPDO per SYNC, and the TPDOs read back.

The start-up sequence (docs/hil.md shows it as ``candump`` prints it):
NMT reset communication (addressed to the drive) -> boot-up -> SDO reads of 0x1000 /
0x1018 -> each PDO's COB-ID read, then mapping and transmission type by SDO (bits 29
and 30 as the drive has them) -> 0x6060 = 8 (CSP; or 7, IP, and 0x60C0 = 0), 0x60C2 (in
10^-3 s where it fits), 0x1006 and 0x1016 where the EDS has them, 0x1017 -> the master's
heartbeat -> NMT start -> SYNC.

The mode is CSP where 0x6502 offers it, else interpolated position (IP: the target goes
in 0x60C1:1, the interpolation data record, instead of 0x607A), unless the user forces
one (:attr:`LinkOptions.drive_mode`).

Any drive is run from its own EDS: the mappings are checked against it before a frame
is sent, and the project's manufacturer objects (0x2000-0x2FFF: sensors, counters,
limits, the table image) are used only when 0x1018 identifies the msic drive
(:func:`msic_hil.protocol.od.is_msic`); a vendor's objects there are left alone.  Before anything
moves the drive's units and limits are read and the table judged against them
(:meth:`DriveLink.check_table`).  An SDO abort or timeout is named
(:class:`~msic_hil.protocol.sdo_abort.SdoFailure`): drive, object, value, abort code and its CiA 301
text.
"""

from __future__ import annotations

import struct
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import can
import canopen
from canopen.objectdictionary import ObjectDictionary
from canopen.sdo import SdoAbortedError, SdoCommunicationError

from msic.errors import BusError, InputError, MsicError, TableError
from msic_hil.master.commission.facts import mode_names, read_facts
from msic_hil.master.commission.pdo_setup import MANUFACTURER, Plan, check_mappings, configure_pdo
from msic_hil.master.commission.table import StreamTable
from msic_hil.master.commission.verdict import PROBE_MODES, check_table_against_drive, judge_table
from msic_hil.protocol import od as O
from msic_hil.protocol.conet import BusNetwork
from msic_hil.protocol.sdo_abort import ABORT_TIMEOUT, LinkError, SdoFailure, abort_code

__all__ = ["DRIVE_MODES", "IP_DATA", "IP_SUBMODE", "Cobs", "DriveLink", "LinkError",
           "LinkOptions", "SdoFailure", "eds_mode"]

DRIVE_MODES = {"csp": 8, "ip": 7}
"""CiA 402 modes of operation (0x6060) the bridge streams in; 0x6502 bits in
:data:`msic_hil.master.commission.verdict.PROBE_MODES`."""
IP_DATA = (0x60C1, 1)
"""IP's target: the interpolation data record's first entry (INTEGER32 position)."""
IP_SUBMODE = 0x60C0
"""Interpolation sub-mode select: 0 linear, written where the drive has it."""


@dataclass(frozen=True)
class LinkOptions:
    node: int = 1
    master_id: int = 0x7F
    """Node ID of the master's own heartbeat (0x700 + id), which the drive monitors."""
    heartbeat_period_s: float = 0.1
    heartbeat_timeout_s: float = 1.0
    """The drive's consumer time for the master's heartbeat (0x1016)."""
    drive_heartbeat_ms: int = 100
    response_timeout_s: float = 5.0
    velocity_ff: bool = False
    sensors: bool = True
    """Map the crane's swing angle and wall elevation when the EDS has them."""
    sensor_objects: tuple[int, ...] | None = None
    """Other objects to map as the two sensor signals (TPDO2, TPDO3; one or two), e.g. a
    vendor drive's analog input carrying an inclinometer; None: the crane's, as above."""
    drive_mode: str | None = None
    """"csp" or "ip" (:data:`DRIVE_MODES`); None: CSP where 0x6502 offers it, else IP."""


@dataclass(frozen=True)
class Cobs:
    """The COB-IDs of the configured link."""

    sync: int
    rpdo: int
    rpdo_ff: int
    tpdo_status: int
    tpdo_swing: int | None
    tpdo_slosh: int | None
    emcy: int
    heartbeat: int
    master_heartbeat: int


class DriveLink:
    """One drive, addressed through its EDS (ours or a vendor's)."""

    def __init__(self, bus: can.BusABC, od: ObjectDictionary, opts: LinkOptions,
                 on_frame: Callable[[can.Message, bool], None] | None = None) -> None:
        self.bus = bus
        self.od = od
        self.opt = opts
        self.on_frame = on_frame
        self.network = BusNetwork(bus, on_send=self._sent)
        self.node = canopen.RemoteNode(opts.node, od)
        self.network.add_node(self.node)
        self.node.sdo.RESPONSE_TIMEOUT = min(max(opts.response_timeout_s / 4, 0.3), 5.0)
        self.node.sdo.MAX_RETRIES = 1
        self.ours = O.is_msic(*O.eds_identity(od))
        """0x1018 (the EDS's, confirmed by the drive's) is the msic drive's: the project's
        objects 0x2000-0x2FFF are used; on any other drive they are left alone."""
        crane = opts.sensors and self.ours and O.has_sensors(od)
        self.sensor_objects: tuple[int, ...] = (
            tuple(opts.sensor_objects) if opts.sensor_objects is not None
            else (O.SWING_ANGLE, O.WALL_ELEVATION) if crane else ())
        self.sensors = bool(self.sensor_objects)
        self.counter = self.sensors and self.ours and O.SYNC_COUNTER in od
        """TPDO1 carries the drive's SYNC counter (0x2002): feedback paired by cycle."""
        self.decoders = {0x280 + opts.node + 0x100 * k: O.decoder(od, index)
                         for k, index in enumerate(self.sensor_objects)}
        """Sensor TPDO COB-ID: (length, bytes -> float) of the object it carries."""
        self.ahead = crane and all(i in od for i in O.AHEAD_OBJECTS)
        """RPDO1 names its SYNC (0x2007): targets may go out ahead (kernel SYNC)."""
        n = opts.node
        k = len(self.sensor_objects)
        self.cobs = Cobs(0x80, 0x200 + n, 0x300 + n, 0x180 + n,
                         0x280 + n if k >= 1 else None,
                         0x380 + n if k >= 2 else None, 0x80 + n, 0x700 + n,
                         0x700 + opts.master_id)
        self._rpdo = struct.Struct("<HiH" if self.ahead else "<Hi")
        self._tasks: list[can.broadcastmanager.CyclicSendTaskABC] = []
        self._booted = threading.Event()
        self.node.nmt.add_heartbeat_callback(self._on_heartbeat)
        self.nmt_state: int | None = None
        self.mode = eds_mode(od, opts.drive_mode)
        """"csp" or "ip": the EDS's 0x6502 until the drive's own is read (check_table)."""

    # ---- frames ---------------------------------------------------------------------
    def _sent(self, msg: can.Message) -> None:
        if self.on_frame is not None:
            self.on_frame(msg, True)

    def _on_heartbeat(self, state: int) -> None:
        self.nmt_state = state
        if state == 0:
            self._booted.set()

    def feed(self, msg: can.Message) -> None:
        self.network.feed(msg)

    @contextmanager
    def reading(self) -> Iterator[None]:
        """A reader thread for the blocking SDO client (set-up and the final reads)."""
        listener = _Feed(self)
        notifier = can.Notifier(self.bus, [listener], timeout=0.02)
        try:
            yield
        finally:
            notifier.stop(timeout=2.0)

    def rpdo(self, controlword: int, target: int, cycle: int) -> can.Message:
        """RPDO1 for master cycle ``cycle`` (the drive's SYNC count ``cycle + 1``)."""
        values = (controlword & 0xFFFF, target, (cycle + 1) & 0xFFFF)
        return can.Message(arbitration_id=self.cobs.rpdo, is_extended_id=False,
                           data=self._rpdo.pack(*values[:3 if self.ahead else 2]))

    def rpdo_ff(self, velocity: float) -> can.Message:
        return can.Message(arbitration_id=self.cobs.rpdo_ff, is_extended_id=False,
                           data=struct.pack("<i", round(velocity)))

    def sync_message(self) -> can.Message:
        return can.Message(arbitration_id=self.cobs.sync, is_extended_id=False, data=b"")

    # ---- start-up (inside reading()) ------------------------------------------------
    def boot(self) -> None:
        """Reset the drive's communication and wait for its boot-up, within the timeout.

        Raises
        ------
        LinkError
            No boot-up, heartbeat or SDO answer.
        """
        self._booted.clear()
        self.node.nmt.send_command(0x82)   # reset communication, this node only: boot again
        if self._booted.wait(self.opt.response_timeout_s):
            return
        try:                                      # booted before and ignores NMT? ask once
            self.node.sdo.upload(O.DEVICE_TYPE, 0)
        except (SdoCommunicationError, SdoAbortedError):
            raise LinkError(self.opt.node,
                            f"drive node {self.opt.node} did not boot: no boot-up, "
                            f"heartbeat or SDO answer within {self.opt.response_timeout_s:g} s "
                            "(check node ID, bitrate, wiring and power)") from None

    def check_identity(self) -> None:
        """0x1000 must name a CiA 402 drive; 0x1018 must match the EDS's device info.

        Raises
        ------
        LinkError
            Not a CiA 402 drive, or another vendor or product.
        """
        dtype = self.read(O.DEVICE_TYPE)
        if dtype & 0xFFFF != 402:
            raise LinkError(self.opt.node,
                            f"drive node {self.opt.node}: device type 0x{dtype:08X} is not a "
                            "CiA 402 drive (0x1000 low word 402)")
        info = self.od.device_information
        for sub, want, what in ((1, info.vendor_number, "vendor ID"),
                                (2, info.product_number, "product code")):
            if want:
                got = self.read(O.IDENTITY, sub)
                if got != want:
                    raise LinkError(self.opt.node,
                                    f"drive node {self.opt.node}: {what} 0x{got:08X} in 0x1018 "
                                    f"is not the EDS's 0x{want:08X} (wrong EDS or node ID?)",
                                    parameter="eds", value="eds")
        if self.ours and not O.is_msic(self.read(O.IDENTITY, 1), self.read(O.IDENTITY, 2)):
            self.ours = False          # the EDS is ours, the drive is not: touch nothing

    def check_table(self, table: StreamTable, counts_per_m: float | None = None,
                    feed: float | None = None) -> None:
        """Read the drive's units and limits (0x608F-0x6093, 0x607D, 0x607F, 0x60C5,
        0x60C6, 0x6065, 0x607E; 0x2010 / 0x2011 on the msic drive) and refuse, before it
        moves, a table it cannot run (:mod:`msic_hil.master.commission.verdict`), and choose
        the mode from the drive's 0x6502 (CSP, else IP; or the one forced), kept in
        ``mode``.  Run once at start-up: the PDO scan and communication settings of
        ``msic-hil probe`` are left out.

        Parameters
        ----------
        table : StreamTable
            The table to stream.
        counts_per_m, feed : float, optional
            The user's scale (``--counts-per-m``) and metres per motor revolution
            (``--feed``), checked against the factor group.

        Raises
        ------
        LinkError
            The refusal: its parameter and value are the check's (``0x6502``, ``table``,
            ``counts-per-m``, ``feed``), the message names the object and both values.
        SdoFailure
            A mandatory object aborted or unanswered.
        """
        facts = read_facts(self.node, self.od, full=False)
        try:
            verdict = judge_table(facts, table, counts_per_m, feed, self.opt.drive_mode)
            check_table_against_drive(verdict, self.opt.node)
        except TableError as exc:       # the CLI names the table file; the line its values
            rest = exc.allowed.removeprefix("at most ")
            raise LinkError(self.opt.node, f"the table's {exc.value} exceeds {rest}"
                            if rest != exc.allowed else f"the table's {exc.value}: "
                            f"{exc.allowed}", parameter="table", value="table") from None
        except MsicError as exc:
            raise LinkError(self.opt.node, exc.allowed, parameter=exc.parameter,
                            value=exc.value) from None
        if verdict.mode != self.mode:     # the drive's 0x6502 is not its EDS's
            self.mode = str(verdict.mode)
            self.check_mappings()

    def _plan(self) -> Plan:
        """(name, PDO number - 1 + comm index, COB-ID, objects; None: disabled) of every
        PDO the bridge configures."""
        n = self.opt.node
        target: int | tuple[int, int] = O.TARGET_POSITION if self.mode == "csp" else IP_DATA
        rpdo1 = (O.CONTROLWORD, target) + ((O.TARGET_CYCLE,) if self.ahead else ())
        tpdo1 = (O.STATUSWORD, O.POSITION_ACTUAL) + ((O.SYNC_COUNTER,) if self.counter else ())
        return [("RPDO1", O.RPDO_COMM, self.cobs.rpdo, rpdo1),
                ("RPDO2", O.RPDO_COMM + 1, self.cobs.rpdo_ff,
                 (O.VELOCITY_OFFSET,) if self.opt.velocity_ff else None),
                ("RPDO3", O.RPDO_COMM + 2, 0x400 + n, None),
                ("RPDO4", O.RPDO_COMM + 3, 0x500 + n, None),
                ("TPDO1", O.TPDO_COMM, self.cobs.tpdo_status, tpdo1),
                ("TPDO2", O.TPDO_COMM + 1, 0x280 + n, self.sensor_objects[0:1] or None),
                ("TPDO3", O.TPDO_COMM + 2, 0x380 + n, self.sensor_objects[1:2] or None),
                ("TPDO4", O.TPDO_COMM + 3, 0x480 + n, None)]

    def check_mappings(self) -> None:
        """Every mapping the bridge will write, against the EDS, before a frame is sent
        (:func:`msic_hil.master.commission.pdo_setup.check_mappings`)."""
        check_mappings(self.od, self.opt.node, self._plan())

    def configure(self, rate: float, sync_period_s: float) -> None:
        """PDO mappings and transmission types, the mode (CSP or IP), interpolation
        period, heartbeats.

        Parameters
        ----------
        rate : float
            The table's rate (0x60C2).
        sync_period_s : float
            Wall seconds between SYNCs (0x1006, where the drive has it).

        Raises
        ------
        LinkError
            The drive did not take the mode (0x6061).
        SdoFailure
            An SDO transfer aborted or unanswered (named).
        BusError
            A rate 0x60C2 cannot hold.
        """
        value, index = O.interpolation_period(rate, prefer_ms=True)
        self.check_mappings()
        for _, comm, cob, objects in self._plan():
            configure_pdo(self, comm, cob, objects)
        number = DRIVE_MODES[self.mode]
        self.write(O.MODES, 0, number)
        if (shown := self.read(O.MODES_DISPLAY)) != number:
            raise LinkError(self.opt.node,
                            f"drive node {self.opt.node} did not take mode {number} "
                            f"({self.mode.upper()}): 0x6061 = {shown}")
        if self.mode == "ip" and IP_SUBMODE in self.od:
            self.write(IP_SUBMODE, 0, 0)          # linear interpolation between targets
        self.write(O.INTERPOLATION_PERIOD, 1, value)
        self.write(O.INTERPOLATION_PERIOD, 2, index)
        if O.CYCLE_PERIOD in self.od:
            self.write(O.CYCLE_PERIOD, 0, max(round(sync_period_s * 1e6), 1))
        self.write(O.PRODUCER_HEARTBEAT, 0, self.opt.drive_heartbeat_ms)
        if O.CONSUMER_HEARTBEAT in self.od:
            hb_ms = max(round(self.opt.heartbeat_timeout_s * 1000), 1)
            self.write(O.CONSUMER_HEARTBEAT, 1, (self.opt.master_id << 16) | min(hb_ms, 0xFFFF))

    def read(self, index: int, sub: int = 0) -> int:
        """An object's value by SDO upload, decoded with the EDS.

        Raises
        ------
        SdoFailure
            Aborted or unanswered (named).
        """
        try:
            data = self.node.sdo.upload(index, sub)
        except (SdoAbortedError, SdoCommunicationError) as exc:
            raise self._failure(index, sub, exc) from None
        return int(O.var_of(self.od, index, sub).decode_raw(data))

    def write(self, index: int, sub: int, value: int) -> None:
        """``value`` to an object by SDO download, encoded with the EDS.

        Raises
        ------
        SdoFailure
            Aborted or unanswered (named).
        """
        data = O.var_of(self.od, index, sub).encode_raw(value)
        try:
            self.node.sdo.download(index, sub, data)
        except (SdoAbortedError, SdoCommunicationError) as exc:
            raise self._failure(index, sub, exc, value) from None

    def _failure(self, index: int, sub: int, exc: Exception,
                 value: object = None) -> SdoFailure:
        code = abort_code(exc)
        return SdoFailure(self.opt.node, index, sub, ABORT_TIMEOUT if code is None else code,
                          value, self.node.sdo.RESPONSE_TIMEOUT)

    def read_optional(self, index: int) -> int | None:
        """An object's value, None where the EDS has no such object, the drive refuses, or
        it is a manufacturer object of a drive that is not ours."""
        if index not in self.od or (index in MANUFACTURER and not self.ours):
            return None
        try:
            return self.read(index)
        except (SdoFailure, KeyError):
            return None

    def start(self) -> None:
        """The master's heartbeat, then NMT start."""
        hb = can.Message(arbitration_id=self.cobs.master_heartbeat, is_extended_id=False,
                         data=b"\x05")
        self._tasks.append(self.bus.send_periodic(hb, self.opt.heartbeat_period_s))
        self.node.nmt.send_command(0x01)
        # an SDO answer after the start command: the drive took it (SDO and NMT go out on one
        # socket, in order), so the first SYNC the master counts is the drive's first too
        self.read(O.STATUSWORD)

    def stop_monitoring(self) -> None:
        """Before the master goes quiet: the drive stops watching its heartbeat."""
        if O.CONSUMER_HEARTBEAT not in self.od:
            return
        try:
            self.write(O.CONSUMER_HEARTBEAT, 1, 0)
        except (SdoFailure, can.CanError, OSError):
            pass

    def close(self) -> None:
        for t in self._tasks:
            try:
                t.stop()
            except (can.CanError, OSError):
                pass
        self._tasks.clear()


def eds_mode(od: ObjectDictionary, forced: str | None = None) -> str:
    """The mode the EDS's 0x6502 gives (CSP, else IP; CSP without a value): the mappings
    are checked for it before a frame is sent, the drive's own 0x6502 decides later.

    Parameters
    ----------
    od : ObjectDictionary
        The drive's EDS.
    forced : str, optional
        ``--drive-mode`` (:data:`DRIVE_MODES`).

    Returns
    -------
    str
        "csp" or "ip".

    Raises
    ------
    InputError
        ``forced`` not a drive mode.
    BusError
        The EDS's 0x6502 offers neither CSP nor IP (or not ``forced``): named before any
        object is asked for (a drive of neither mode lacks them too).
    """
    if forced is not None and forced not in DRIVE_MODES:
        raise InputError("drive-mode", forced, "one of " + ", ".join(DRIVE_MODES))
    stated = O.SUPPORTED_MODES in od and od[O.SUPPORTED_MODES].default is not None
    modes = int(od[O.SUPPORTED_MODES].default) if stated else 0
    offers = {m: bool(modes >> bit & 1) for m, bit in PROBE_MODES.items()}
    if stated and not (offers[forced] if forced else offers["csp"] or offers["ip"]):
        want = f"bit {PROBE_MODES[forced]} ({forced})" if forced else \
            "bit 7 (csp) or bit 6 (ip)"
        raise BusError("0x6502", f"0x{modes:08X} ({', '.join(mode_names(modes)) or 'none'})",
                       f"an EDS offering {want}: cyclic synchronous or interpolated position")
    if forced is not None:
        return forced
    return "ip" if offers["ip"] and not offers["csp"] else "csp"


class _Feed(can.Listener):
    def __init__(self, link: DriveLink) -> None:
        self.link = link

    def on_message_received(self, msg: can.Message) -> None:
        if self.link.on_frame is not None:
            self.link.on_frame(msg, False)
        self.link.feed(msg)
