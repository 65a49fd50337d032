"""The virtual drive as a CANopen CiA 402 slave: canopen's ``LocalNode`` around the axis.

What canopen's ``LocalNode`` gives is used as it is: the SDO server (expedited
and segmented; block upload falls back to segmented, block download is
refused with an abort, as the library does), the NMT slave with boot-up and
heartbeat producer, the EMCY producer.  Around it the drive adds what a
CiA 301/402 drive does and the library leaves to the application, one idea a
module:

- :mod:`msic_hil.drive.nmt`: SDO is not served in stopped; PDOs only in
  operational; reset node and reset communication restore the EDS values and
  boot again; leaving operational while enabled is reacted to as 0x6007 says
  (1: fault, 3: quick stop); the master's heartbeat (0x1016, EMCY 0x8130).
- :mod:`msic_hil.drive.pdo` (tables, RPDOs at their SYNC, TPDOs) and
  :mod:`msic_hil.drive.sdo` (what a write may store, CiA 301 abort codes).
- :mod:`msic_hil.drive.emcy`: EMCY, error code 0x603F, register 0x1001, history 0x1003.
- Monitoring in the axis: ``watchdog_cycles`` SYNCs without a target while
  enabled (EMCY 0x8250); no SYNC at all while the axis may move (the drive
  runs on its own clock, :mod:`msic_hil.drive.loop`, and trips the watchdog); each
  ends in the fault reaction, the quick-stop ramp to rest.

The CiA 402 state machine is the drive's own, SYNC or not: it leaves not ready to
switch on by itself at boot; a controlword or mode written by SDO (or an event-driven
RPDO) is acted on at once, before the SDO server answers, so a master that commissions
the drive by SDO alone, with no SYNC and no PDO, reads each state back; the statusword
is computed when read.  Enabled at rest with no SYNC it holds where it is.

Time is virtual: each SYNC advances the axis and the crane by the
interpolation period (0x60C2), so the residual is exact whatever the host does;
SYNC clocks the motion (CSP), and a synchronous RPDO's controlword is taken at its SYNC.
Two things run on the drive's own tick instead (one period per tick, on
absolute deadlines): a resident move (mode -1), and every stop ramp (quick stop,
fault reaction), so no master can slow a stop by sending SYNC slowly, or stop
it by sending none; SYNC then only brings the RPDOs and the TPDOs.
The drive's limits (``DriveConfig``: a_max, v_max, watchdog, the minimum stop
deceleration) are its own configuration, read-only in the dictionary
(0x2010-0x2013); a master may set the quick-stop deceleration (0x6085) within
[0x2013, 0x2010] only, and 0x2014 says within what time any stop is at rest.
Its ``clock`` (monotonic seconds) only supervises: the SYNC timeout and the
master's heartbeat.

The drive is one object composed of its services, as ``LocalNode`` composes SDO, PDO, NMT
and EMCY: each service is given, when the drive makes it, what it needs (the axis, the
dictionary's accessors, canopen's NMT slave and EMCY producer, the clock, callables for
what the drive does) and is attached to the network with the drive; none of them imports
this module.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import can
import canopen
from canopen.objectdictionary import ODVariable

from msic_hil.drive.axis import Axis, DriveConfig
from msic_hil.drive.emcy import EMCY_SYNC_LENGTH, EmcyReporter
from msic_hil.drive.nmt import NmtSlave
from msic_hil.drive.pdo import PdoEngine
from msic_hil.drive.resident import ResidentMover
from msic_hil.drive.sdo import check_write
from msic_hil.drive.sensor_log import SensorLog
from msic_hil.drive.sensors import Sensors
from msic_hil.protocol import od as O
from msic_hil.protocol.cia402 import MODE_RESIDENT, State
from msic_hil.protocol.conet import BusNetwork
from msic_hil.protocol.reasons import Reason
from msic_hil.sim.plant_stepper import ModalPlant

__all__ = ["RX_OBJECTS", "CanopenDrive", "DriveStats"]

RX_OBJECTS = (O.CONTROLWORD, O.MODES, O.TARGET_POSITION, O.VELOCITY_OFFSET)
"""What an RPDO carries to the axis (also taken by SDO)."""


@dataclass
class DriveStats:
    """Frames the drive received, sent and rejected (by what), and the EMCYs it sent."""

    frames_received: int = 0
    frames_sent: int = 0
    rejected: int = 0
    rejected_by: dict[str, int] = field(default_factory=dict)
    emcy: list[tuple[int, int, int]] = field(default_factory=list)
    """(code, reason, cycle) of every EMCY sent."""

    def reject(self, key: str) -> None:
        """Count one rejected frame under ``key`` (e.g. ``"rpdo1:length"``)."""
        self.rejected += 1
        self.rejected_by[key] = self.rejected_by.get(key, 0) + 1


class _Node(canopen.LocalNode):
    """LocalNode with a hook after each stored write (PDO tables, SYNC COB-ID...)."""

    after_write: Any = None

    def set_data(self, index: int, subindex: int, data: bytes,
                 check_writable: bool = False) -> None:
        super().set_data(index, subindex, data, check_writable)
        if self.after_write is not None:
            self.after_write(index, subindex)


class CanopenDrive:
    """One virtual drive node; :func:`msic_hil.drive.loop.run_drive` serves it on a bus.

    Parameters
    ----------
    cfg : DriveConfig
        The drive's own configuration (node ID, rate, limits).
    plant : ModalPlant
        The crane its axis moves.
    eds : str, optional
        Another EDS to serve [hil/msic_drive.eds].
    clock : callable
        Monotonic seconds for supervision (SYNC timeout, consumer heartbeat) [time.monotonic].

    Raises
    ------
    BusError
        The EDS is missing or unreadable.
    """

    def __init__(self, cfg: DriveConfig, plant: ModalPlant, eds: str | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.cfg = cfg
        self.clock = clock
        self.axis = Axis(cfg, plant)
        self.od = O.load_od(cfg.node, eds)
        if O.QUICK_STOP_DECEL in self.od:    # the range the drive's configuration gives
            qs = O.var_of(self.od, O.QUICK_STOP_DECEL)
            qs.min, qs.max = cfg.stop_decel_min_counts, cfg.a_max_counts
        self.local = _Node(cfg.node, self.od)
        self.stats = DriveStats()
        self.network: BusNetwork | None = None
        self.sync_count = 0
        self.last_sync = clock()
        self.own_clock = False
        self.lock = threading.RLock()   # one frame at a time (the loop and a test may call)
        self.emcy = EmcyReporter(self.local.emcy, self.local.nmt, self.axis,
                                 lambda: self.sync_count, self.stats.emcy)
        self.nmt = NmtSlave(self.local.nmt, self.axis, self.emcy, self.value, clock, self.lock,
                            self.stats.reject, self.power_on, self._operational)
        self.pdos = PdoEngine(self.od, self.value, self.reader, self.local.data_store,
                              self._take, self.take_control, self.local.nmt, self.axis,
                              self.emcy, self.stats)
        self.resident = ResidentMover(self.emcy.send, self.nmt.refresh)
        self.sensors = Sensors(cfg, self.axis, lambda: self.sync_count)
        self.loggers: list[SensorLog] = []
        """External sensors' logs (:class:`~msic_hil.drive.sensor_log.SensorLog`), fed each
        cycle."""
        self.axis.on_fault.append(self.emcy.on_fault)
        self._rx: dict[int, float] = {}
        self._fresh: set[int] = set()
        self._sync_cob = 0x80
        self._live = {
            O.STATUSWORD: self.axis.statusword,
            O.POSITION_ACTUAL: lambda: round(self.axis.position),
            O.VELOCITY_ACTUAL: lambda: round(self.axis.velocity),
            O.FOLLOWING_ERROR: lambda: round(self.axis.following_error),
            O.SWING_ANGLE: lambda: self.sensors.read(0),
            O.WALL_ELEVATION: lambda: self.sensors.read(1),
            O.SYNC_COUNTER: lambda: self.sync_count & 0xFFFF,
            O.FAULT_REASON: lambda: int(self.axis.fault_reason),
            O.FAULT_CYCLE: lambda: 0xFFFFFFFF if self.axis.fault_cycle is None
            else self.axis.fault_cycle & 0xFFFFFFFF,
            O.MISSED_RPDOS: lambda: self.axis.missing_setpoints,
            O.REJECTED_FRAMES: lambda: self.stats.rejected,
            O.ACCEL_LIMIT: lambda: cfg.a_max_counts,
            O.VELOCITY_LIMIT: lambda: cfg.v_max_counts,
            O.WATCHDOG_CYCLES: lambda: cfg.watchdog_cycles,
            O.STOP_DECEL_MIN: lambda: cfg.stop_decel_min_counts,
            O.STOP_TIME_BOUND: lambda: min(math.ceil(self.stop_time_bound * 1e3 - 1e-9),
                                           0xFFFFFFFF),
            O.MODES_DISPLAY: lambda: int(self._rx.get(O.MODES, 0)),
            O.ERROR_CODE: lambda: self.emcy.error_code,
            O.ERROR_REGISTER: self.emcy.error_register,
            O.TABLE_LOADED: lambda: int(self.resident.firmware is not None),
            O.TABLE_CRC: lambda: 0 if self.resident.firmware is None
            else self.resident.firmware.crc,
            O.RESIDENT_STATE: lambda: int(self.resident.state),
            O.RESIDENT_THETA: lambda: self.resident.theta,
            O.RESIDENT_ETA: lambda: self.resident.eta,
            O.RESIDENT_TICKS: lambda: self.resident.ticks,
        }
        self.local.add_read_callback(self._read)
        self.local.add_write_callback(self._check_write)
        self.local.after_write = self._after_write
        self.power_on()

    # ---- dictionary -----------------------------------------------------------------
    def power_on(self, application: bool = True) -> None:
        """EDS values, and the drive's own configuration over them.

        Parameters
        ----------
        application : bool
            Also the application objects (0x2000 on: power-on, reset node); False:
            communication objects only (reset communication).
        """
        store = self.local.data_store
        for index in list(store):
            if index < 0x2000 or application:
                del store[index]
        if application:
            self.axis.quick_stop_option = 2
            self.axis.following_window = None
            self._rx = {i: 0.0 for i in RX_OBJECTS}
            v, i = O.interpolation_period(self.cfg.rate)
            self._raw(O.INTERPOLATION_PERIOD, 1, v)
            self._raw(O.INTERPOLATION_PERIOD, 2, i)
            self._raw(O.QUICK_STOP_DECEL, 0, self.cfg.a_max_counts)
            self.axis.set_quick_stop_decel(self.cfg.a_max_counts)   # the axis as its object
            self._raw(O.TARGET_POSITION, 0, self.cfg.start_counts)
            self._rx[O.TARGET_POSITION] = float(self.cfg.start_counts)
            self.axis.following_window = float(self.od[O.FOLLOWING_WINDOW].default)
        self._sync_cob = 0x80
        self.nmt.reset_consumer()
        self.pdos.rebuild()

    def _raw(self, index: int, sub: int, value: int | float) -> None:
        var = O.var_of(self.od, index, sub)
        self.local.data_store.setdefault(index, {})[sub] = var.encode_raw(value)

    def value(self, index: int, sub: int = 0) -> Any:
        """An object's present value (live objects computed, the rest stored).

        Parameters
        ----------
        index, sub : int
            The object.

        Returns
        -------
        Any
            The decoded value.
        """
        live = self._live.get(index)
        if live is not None:
            return live()
        return O.var_of(self.od, index, sub).decode_raw(self.local.get_data(index, sub))

    def reader(self, entries: Sequence[ODVariable]) -> Callable[[], list[Any]]:
        """One function reading the present values of ``entries`` (a TPDO's mapping).

        Each entry is looked up once, here: the function computes the live objects and
        decodes the stored ones, as :meth:`value` would, entry by entry.

        Parameters
        ----------
        entries : sequence of ODVariable
            The objects, in order.

        Returns
        -------
        callable
            ``read()``: their values now.
        """
        gets = [self._getter(v.index, v.subindex) for v in entries]
        return lambda: [get() for get in gets]

    def _getter(self, index: int, sub: int) -> Callable[[], Any]:
        live = self._live.get(index)
        if live is not None:
            return live
        var, get_data = O.var_of(self.od, index, sub), self.local.get_data
        return lambda: var.decode_raw(get_data(index, sub))

    def take_rx(self, index: int, value: float) -> None:
        """An object the axis takes at the next cycle was written (RPDO or SDO)."""
        if index in RX_OBJECTS:
            self._rx[index] = float(value)
            self._fresh.add(index)

    def _take(self, pairs: Iterable[tuple[int, Any]]) -> None:
        """What an RPDO brought: each (index, value) as :meth:`take_rx`."""
        rx, fresh = self._rx, self._fresh
        for index, value in pairs:
            if index in RX_OBJECTS:
                rx[index] = float(value)
                fresh.add(index)

    def _read(self, index: int, subindex: int, od: ODVariable) -> Any:
        if index == O.ERROR_FIELD:
            return self.emcy.error_field(subindex)
        live = self._live.get(index)
        return None if live is None else live()

    def _check_write(self, index: int, subindex: int, od: ODVariable, data: bytes) -> None:
        """Refuse a write the drive cannot take, with CiA 301's abort code."""
        if index == O.ERROR_FIELD:
            self.emcy.history.clear()          # writing 0 to sub 0 clears the history
        if index == O.TABLE_IMAGE:             # the whole image, at the end of the transfer
            self.resident.load(bytes(data), int(self.value(O.TABLE_IMAGE_CRC)))
            return
        check_write(self.od, self.value, index, subindex, od, data, self.axis.enabled(),
                    self.cfg.a_max_counts, self.cfg.stop_decel_min_counts)

    def _after_write(self, index: int, subindex: int) -> None:
        v = self.value(index, subindex)
        if index in RX_OBJECTS:
            self.take_rx(index, v)
            if index in (O.CONTROLWORD, O.MODES):
                self.take_control()            # before the SDO server answers
        elif index == O.QUICK_STOP_OPTION:
            self.axis.quick_stop_option = int(v)
        elif index == O.QUICK_STOP_DECEL:
            self.axis.set_quick_stop_decel(float(v))
        elif index == O.FOLLOWING_WINDOW:
            self.axis.following_window = None if v == 0xFFFFFFFF else float(v)
        elif index == O.INTERPOLATION_PERIOD:
            self.axis.set_period(O.period_of(self.value(index, 1), self.value(index, 2)),
                                 float(self.value(O.QUICK_STOP_DECEL)))
        elif index == O.COB_ID_SYNC:
            self._subscribe_sync(int(v) & 0x7FF)
        elif index == O.COB_ID_EMCY:
            self.local.emcy.cob_id = int(v) & 0x7FF
        elif index == O.CONSUMER_HEARTBEAT and subindex == 1:
            self.nmt.set_consumer(int(v))
        elif 0x1400 <= index < 0x1C00:
            self.pdos.rebuild()

    # ---- network --------------------------------------------------------------------
    def attach(self, bus: can.BusABC) -> BusNetwork:
        """The drive's node on ``bus`` (its SDO server, NMT, SYNC and PDO subscriptions).

        Parameters
        ----------
        bus : can.BusABC
            The bus the caller reads (frames come in by :meth:`receive`).

        Returns
        -------
        BusNetwork
            The network the node is on.
        """
        net = BusNetwork(bus, on_send=self._count_sent)
        self.network = net
        net[self.cfg.node] = self.local
        net.unsubscribe(self.local.sdo.rx_cobid, self.local.sdo.on_request)
        net.subscribe(self.local.sdo.rx_cobid, self._on_sdo)
        self.emcy.attach(net)
        self.nmt.attach(net)                       # after LocalNode's own NMT handler
        self._subscribe_sync(self._sync_cob)
        self.pdos.attach(net)                      # the tables again, the RPDOs subscribed
        return net

    def _subscribe_sync(self, cob: int) -> None:
        net = self.network
        if net is not None:
            if self._sync_cob in net.subscribers and self._on_sync in \
                    net.subscribers[self._sync_cob]:
                net.unsubscribe(self._sync_cob, self._on_sync)
            net.subscribe(cob, self._on_sync)
        self._sync_cob = cob

    def _operational(self) -> None:
        """NMT entered operational: the SYNC count and the PDOs start afresh."""
        self.sync_count = 0
        self.pdos.restart()

    def _count_sent(self, msg: can.Message) -> None:
        self.stats.frames_sent += 1

    def boot(self) -> None:
        """The state machine's power-on step (not ready to switch on -> switch on disabled,
        by itself), the boot-up message, then pre-operational with the heartbeat producer
        (0x1017)."""
        self.take_control()
        self.nmt.boot()

    def take_control(self) -> None:
        """The state machine takes the controlword and mode now, between cycles (SDO, an
        event-driven RPDO, boot): no motion, the crane not stepped."""
        with self.lock:
            before = self.axis.state
            self.axis.control(int(self._rx[O.CONTROLWORD]), int(self._rx[O.MODES]))
            if before is State.FAULT and self.axis.state is not State.FAULT:
                self.emcy.reset()

    @property
    def nmt_state(self) -> str:
        """canopen's name of the NMT state (``"OPERATIONAL"``, ...)."""
        return self.local.nmt.state

    def receive(self, msg: can.Message) -> None:
        """One frame from the bus, to the node's services."""
        if msg.arbitration_id == 0x700 + self.cfg.node:
            return      # our own heartbeat: SocketCAN loops broadcast-manager frames back
        with self.lock:
            self.stats.frames_received += 1
            assert self.network is not None
            self.network.feed(msg)

    def poll(self, now: float) -> None:
        """Time-based monitoring (the master's heartbeat) at ``now`` (the drive's clock)."""
        self.nmt.poll(now)

    def _on_sdo(self, can_id: int, data: bytearray, ts: float) -> None:
        if self.nmt_state != "STOPPED":
            self.local.sdo.on_request(can_id, data, ts)

    # ---- SYNC -----------------------------------------------------------------------
    def _on_sync(self, can_id: int, data: bytearray, ts: float) -> None:
        if len(data) > 1:
            self.stats.reject("sync:length")
            self.emcy.send(EMCY_SYNC_LENGTH, Reason.NONE)      # unexpected SYNC data length
            return
        self.last_sync = self.clock()
        if self.own_clocked():
            # a resident move and a stop run on the drive's own tick: SYNC only brings the
            # RPDOs due and sends the TPDOs (monitoring), whatever it is late or missing
            self.sync_count += 1
            self.pdos.apply_due(self.sync_count)
            if self.nmt_state == "OPERATIONAL":
                self.pdos.send_tpdos(self.sync_count)
            return
        self.own_clock = False
        self.run_cycle()

    def resident_clock(self) -> bool:
        """True in mode -1 (the drive's own table): cycles come from the drive's own tick."""
        return int(self._rx[O.MODES]) == MODE_RESIDENT

    def own_clocked(self) -> bool:
        """True while the drive's own tick, not SYNC, runs the axis: a resident move, a stop."""
        return self.resident_clock() or self.axis.stopping

    @property
    def stop_time_bound(self) -> float:
        """Seconds within which any stop is at rest at the present 0x6085 and period (0x2014),
        counted from the last cycle the axis followed its master; at most the bound at the
        drive's minimum stop deceleration, whatever a master writes."""
        return self.axis.stop_cycles_bound() * self.axis.period

    def own_tick(self) -> None:
        """One period of the drive's own tick (mode -1, a stop): the axis cycle, no SYNC."""
        with self.lock:
            self.own_clock = False
            self._axis_cycle()

    def own_cycle(self) -> None:
        """A period on the drive's own clock (no SYNC came in time while moving)."""
        with self.lock:
            self.own_clock = True
            self.run_cycle()

    def run_cycle(self) -> None:
        """One drive period: the RPDOs due, one axis cycle, the TPDOs due."""
        self.sync_count += 1
        self.pdos.apply_due(self.sync_count)
        self._axis_cycle()
        if self.nmt_state == "OPERATIONAL":
            self.pdos.send_tpdos(self.sync_count)

    def _axis_cycle(self) -> None:
        fresh, self._fresh = self._fresh, set()
        rx = self._rx
        before = self.axis.state
        target = rx[O.TARGET_POSITION] if O.TARGET_POSITION in fresh else None
        if int(rx[O.MODES]) == MODE_RESIDENT:      # the drive's own move, not the master's
            target = self.resident.setpoint(int(rx[O.CONTROLWORD]), rx[O.TARGET_POSITION],
                                            self.axis.demand,
                                            self.axis.state is State.OPERATION_ENABLED,
                                            int(self.value(O.RESIDENT_SETTLE)))
        self.axis.cycle(self.sync_count, int(rx[O.CONTROLWORD]), int(rx[O.MODES]),
                        target, rx[O.VELOCITY_OFFSET], self.own_clock)
        if int(rx[O.MODES]) == MODE_RESIDENT:
            self.resident.observe(*self.axis.outputs())
        for log in self.loggers:
            log.observe(self.axis.cycles, self.axis.period, self.axis.outputs())
        if before is State.FAULT and self.axis.state is not State.FAULT:
            self.emcy.reset()

    def summary(self) -> dict[str, object]:
        """The drive's end state for ``msic-drive --json`` (keys are a contract)."""
        theta, eta = self.axis.outputs()
        a = self.axis
        return {"state": a.state.value, "nmt_state": self.nmt_state, "cycles": a.cycles,
                "position_counts": a.position, "fault_reason": a.fault_reason.name,
                "fault_cycle": a.fault_cycle, "frames_received": self.stats.frames_received,
                "frames_sent": self.stats.frames_sent, "frames_rejected": self.stats.rejected,
                "frames_lost": a.missing_setpoints, "rejected_by": dict(self.stats.rejected_by),
                "emcy": [f"0x{c:04X}" for c, _, _ in self.stats.emcy],
                "theta": theta, "eta": eta,
                "velocity_counts_s": a.velocity,
                "stop_decel_counts_s2": a.stop_decel,
                "stop_decel_min_counts_s2": self.cfg.stop_decel_min_counts,
                "stop_cycles_bound": a.stop_cycles_bound(),
                "stop_time_bound_s": self.stop_time_bound,
                "stop_time_bound_worst_s": a.stop_cycles_bound(
                    self.cfg.stop_decel_min_counts) * a.period}
