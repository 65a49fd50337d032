"""The virtual drive as a CANopen CiA 402 slave: canopen's ``LocalNode`` around the axis.

What canopen's ``LocalNode`` gives is used as it is: the SDO server (expedited
and segmented; block upload falls back to segmented, block download is
refused with an abort, as the library does), the NMT slave with boot-up and
heartbeat producer, the EMCY producer.  Around it this module adds what a
CiA 301/402 drive does and the library leaves to the application:

- NMT: SDO is not served in stopped; PDOs only in operational; reset node and
  reset communication restore the EDS values and boot again; leaving
  operational while enabled is reacted to as 0x6007 says (1: fault, 3: quick
  stop; 0 and 2 would let the load coast and are refused).
- PDOs: mappings and transmission types from 0x1400-0x1A03, checked when
  written (abort codes of CiA 301); synchronous RPDOs are applied at the next
  SYNC, TPDOs with transmission type 1..240 sent every n-th SYNC, 0/254/255
  when their data change; a wrong RPDO length is EMCY 0x8210/0x8220.
- Monitoring: ``watchdog_cycles`` SYNCs without a target while enabled (EMCY
  0x8250), the master's heartbeat (0x1016, EMCY 0x8130), no SYNC at all
  while the axis may move (the drive runs on its own clock and trips the
  watchdog); each ends in the fault reaction, the quick-stop ramp to rest.

Time is virtual: each SYNC advances the axis and the crane by the
interpolation period (0x60C2), so the residual is exact whatever the host does.
The drive's limits (``DriveConfig``: a_max, v_max, watchdog) are its own
configuration, read-only in the dictionary (0x2010-0x2012); a master can
lower the quick-stop deceleration (0x6085), never raise it past a_max.
"""

from __future__ import annotations

import struct
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import can
import canopen
from canopen.objectdictionary import ODVariable

from . import od as O
from .axis import Axis, DriveConfig, Reason
from .cia402 import State
from .conet import BusNetwork
from .drive_pdo import (
    EMCY_CODES,
    EMCY_PDO_TOO_LONG,
    ERROR_REGISTER_BITS,
    SYNCHRONOUS,
    Pdo,
    check_write,
    configured,
)
from .plant_stepper import ModalPlant

AHEAD_MAX = 64
"""RPDOs held for a later SYNC (0x2007), at most."""
RX_OBJECTS = (O.CONTROLWORD, O.MODES, O.TARGET_POSITION, O.VELOCITY_OFFSET)
"""What an RPDO carries to the axis (also taken by SDO)."""


@dataclass
class DriveStats:
    frames_received: int = 0
    frames_sent: int = 0
    rejected: int = 0
    rejected_by: dict[str, int] = field(default_factory=dict)
    emcy: list[tuple[int, int, int]] = field(default_factory=list)
    """(code, reason, cycle) of every EMCY sent."""

    def reject(self, key: str) -> None:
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
    """One virtual drive node; :func:`run_drive` serves it on a bus."""

    def __init__(self, cfg: DriveConfig, plant: ModalPlant, eds: str | None = None) -> None:
        self.cfg = cfg
        self.axis = Axis(cfg, plant)
        self.axis.on_fault.append(self._on_fault)
        self.od = O.load_od(cfg.node, eds)
        self.local = _Node(cfg.node, self.od)
        self.stats = DriveStats()
        self.network: BusNetwork | None = None
        self.sync_count = 0
        self.last_sync = time.monotonic()
        self.own_clock = False
        self._lock = threading.RLock()   # one frame at a time (the loop and a test may call)
        self._rx: dict[int, float] = {}
        self._fresh: set[int] = set()
        self._pending: dict[int, bytes] = {}
        self._ahead: dict[tuple[int, int], bytes] = {}
        self._rpdos: dict[int, Pdo] = {}
        self._tpdos: list[Pdo] = []
        self._sync_cob = 0x80
        self._hb: tuple[int, float] | None = None       # (master node, timeout s)
        self._hb_seen: float | None = None
        self._hb_lost = False
        self._errors: list[int] = []
        self._length_code = EMCY_CODES[Reason.PDO_LENGTH]   # short (0x8210) or long (0x8220)
        self._error_code = 0
        self._nmt_prev = "INITIALISING"
        self._live = {
            O.STATUSWORD: self.axis.statusword,
            O.POSITION_ACTUAL: lambda: round(self.axis.position),
            O.VELOCITY_ACTUAL: lambda: round(self.axis.velocity),
            O.FOLLOWING_ERROR: lambda: round(self.axis.following_error),
            O.SWING_ANGLE: lambda: self.axis.outputs()[0],
            O.WALL_ELEVATION: lambda: self.axis.outputs()[1],
            O.SYNC_COUNTER: lambda: self.sync_count & 0xFFFF,
            O.FAULT_REASON: lambda: int(self.axis.fault_reason),
            O.FAULT_CYCLE: lambda: 0xFFFFFFFF if self.axis.fault_cycle is None
            else self.axis.fault_cycle & 0xFFFFFFFF,
            O.MISSED_RPDOS: lambda: self.axis.missing_setpoints,
            O.REJECTED_FRAMES: lambda: self.stats.rejected,
            O.ACCEL_LIMIT: lambda: cfg.a_max_counts,
            O.VELOCITY_LIMIT: lambda: cfg.v_max_counts,
            O.WATCHDOG_CYCLES: lambda: cfg.watchdog_cycles,
            O.MODES_DISPLAY: lambda: int(self._rx.get(O.MODES, 0)),
            O.ERROR_CODE: lambda: self._error_code,
            O.ERROR_REGISTER: self._error_register,
        }
        self.local.add_read_callback(self._read)
        self.local.add_write_callback(self._check_write)
        self.local.after_write = self._after_write
        self._power_on()

    # ---- dictionary -----------------------------------------------------------------
    def _power_on(self, application: bool = True) -> None:
        """EDS values, and the drive's own configuration over them."""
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
            self._raw(O.TARGET_POSITION, 0, self.cfg.start_counts)
            self._rx[O.TARGET_POSITION] = float(self.cfg.start_counts)
            self.axis.following_window = float(self.od[O.FOLLOWING_WINDOW].default)
        self._sync_cob = 0x80
        self._hb, self._hb_seen, self._hb_lost = None, None, False
        self._rebuild_pdos()

    def _raw(self, index: int, sub: int, value: int | float) -> None:
        var = self._var(index, sub)
        self.local.data_store.setdefault(index, {})[sub] = var.encode_raw(value)

    def _var(self, index: int, sub: int) -> ODVariable:
        obj = self.od[index]
        return obj if isinstance(obj, ODVariable) else obj[sub]

    def value(self, index: int, sub: int = 0) -> Any:
        """An object's present value (live objects computed, the rest stored)."""
        live = self._live.get(index)
        if live is not None:
            return live()
        return self._var(index, sub).decode_raw(self.local.get_data(index, sub))

    def _read(self, index: int, subindex: int, od: ODVariable) -> Any:
        if index == O.ERROR_FIELD:
            if subindex == 0:
                return len(self._errors)
            return self._errors[subindex - 1] if subindex <= len(self._errors) else 0
        live = self._live.get(index)
        return None if live is None else live()

    def _error_register(self) -> int:
        return ERROR_REGISTER_BITS.get(self._error_code >> 8, 0x01) if self._error_code else 0

    def _check_write(self, index: int, subindex: int, od: ODVariable, data: bytes) -> None:
        """Refuse a write the drive cannot take, with CiA 301's abort code."""
        if index == O.ERROR_FIELD:
            self._errors.clear()          # writing 0 to sub 0 clears the history
        check_write(self.od, self.value, index, subindex, od, data, self.axis.enabled(),
                    self.cfg.a_max_counts)

    def _after_write(self, index: int, subindex: int) -> None:
        v = self.value(index, subindex)
        if index in RX_OBJECTS:
            self._rx[index] = float(v)
            self._fresh.add(index)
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
            node, ms = (int(v) >> 16) & 0x7F, int(v) & 0xFFFF
            self._hb = (node, ms / 1000.0) if node and ms else None
            self._hb_seen, self._hb_lost = None, False
            if self.network is not None and node:
                self.network.subscribe(0x700 + node, self._on_heartbeat)
        elif 0x1400 <= index < 0x1C00:
            self._rebuild_pdos()

    # ---- PDO tables -----------------------------------------------------------------
    def _rebuild_pdos(self) -> None:
        net = self.network
        for cob in self._rpdos:
            if net is not None and cob in net.subscribers:
                net.unsubscribe(cob, self._on_rpdo)
        self._rpdos = {p.cob: p for p in configured(self.od, self.value, O.RPDO_COMM,
                                                    O.RPDO_MAP)}
        self._tpdos = configured(self.od, self.value, O.TPDO_COMM, O.TPDO_MAP)
        self._pending.clear()
        self._ahead.clear()
        if net is not None:
            for cob in self._rpdos:
                net.subscribe(cob, self._on_rpdo)

    # ---- network --------------------------------------------------------------------
    def attach(self, bus: can.BusABC) -> BusNetwork:
        net = BusNetwork(bus, on_send=self._count_sent)
        self.network = net
        net[self.cfg.node] = self.local
        net.unsubscribe(self.local.sdo.rx_cobid, self.local.sdo.on_request)
        net.subscribe(self.local.sdo.rx_cobid, self._on_sdo)
        net.subscribe(0, self._on_nmt)          # after LocalNode's own NMT handler
        self._subscribe_sync(self._sync_cob)
        self._rebuild_pdos()
        return net

    def _subscribe_sync(self, cob: int) -> None:
        net = self.network
        if net is not None:
            if self._sync_cob in net.subscribers and self._on_sync in \
                    net.subscribers[self._sync_cob]:
                net.unsubscribe(self._sync_cob, self._on_sync)
            net.subscribe(cob, self._on_sync)
        self._sync_cob = cob

    def _count_sent(self, msg: can.Message) -> None:
        self.stats.frames_sent += 1

    def boot(self) -> None:
        """Boot-up message, then pre-operational with the heartbeat producer (0x1017)."""
        self.local.nmt.send_command(0x81)        # INITIALISING: sends the boot-up frame
        self.local.nmt.state = "PRE-OPERATIONAL"
        self._nmt_prev = "PRE-OPERATIONAL"

    @property
    def nmt_state(self) -> str:
        return self.local.nmt.state

    def receive(self, msg: can.Message) -> None:
        if msg.arbitration_id == 0x700 + self.cfg.node:
            return      # our own heartbeat: SocketCAN loops broadcast-manager frames back
        with self._lock:
            self.stats.frames_received += 1
            assert self.network is not None
            self.network.feed(msg)

    def _on_sdo(self, can_id: int, data: bytearray, ts: float) -> None:
        if self.nmt_state != "STOPPED":
            self.local.sdo.on_request(can_id, data, ts)

    def _on_nmt(self, can_id: int, data: bytearray, ts: float) -> None:
        if len(data) != 2:
            self.stats.reject("nmt:length")
            return
        state, prev = self.nmt_state, self._nmt_prev
        self._nmt_prev = state
        if state == "INITIALISING":              # reset node (0x81) / communication (0x82)
            self._abort_connection()
            self._power_on(application=data[0] == 0x81)
            self.boot()
        elif state == "OPERATIONAL" and prev != state:
            self.sync_count = 0
            self._pending.clear()
            self._ahead.clear()
            for p in self._tpdos:
                p.last = None
        elif prev == "OPERATIONAL" and state != prev:
            self._abort_connection()

    def _abort_connection(self) -> None:
        """Communication lost while enabled: 0x6007 (1 fault, 3 quick stop)."""
        if self.axis.state is State.OPERATION_ENABLED or self.axis.state is State.SWITCHED_ON:
            quick = self.value(O.ABORT_CONNECTION) == 3
            self.axis.fault(Reason.NMT_STOPPED, quick_stop=quick)

    def _on_heartbeat(self, can_id: int, data: bytearray, ts: float) -> None:
        if self._hb is not None and can_id == 0x700 + self._hb[0]:
            self._hb_seen = time.monotonic()
            self._hb_lost = False

    def poll(self, now: float) -> None:
        """Time-based monitoring (the master's heartbeat), between frames."""
        hb = self._hb
        if hb is None or self._hb_seen is None or self._hb_lost:
            return
        if now - self._hb_seen > hb[1]:
            self._hb_lost = True
            with self._lock:
                if self.axis.state is State.OPERATION_ENABLED:
                    self.axis.fault(Reason.HEARTBEAT,
                                    quick_stop=self.value(O.ABORT_CONNECTION) == 3)
                else:
                    self._emcy(0x8130, Reason.HEARTBEAT)

    # ---- PDOs and SYNC --------------------------------------------------------------
    def _on_rpdo(self, can_id: int, data: bytearray, ts: float) -> None:
        if self.nmt_state != "OPERATIONAL":
            return
        pdo = self._rpdos[can_id]
        if len(data) != pdo.length:
            self.stats.reject(f"rpdo{pdo.number}:length")
            code = EMCY_PDO_TOO_LONG if len(data) > pdo.length else EMCY_CODES[Reason.PDO_LENGTH]
            self._length_code = code
            if self.axis.state is State.OPERATION_ENABLED:
                self.axis.fault(Reason.PDO_LENGTH)
            else:
                self._emcy(code, Reason.PDO_LENGTH)
            return
        if pdo.cycle_at is not None:            # 0x2007 mapped: for the SYNC it names
            cyc = pdo.fmt.unpack(data)[pdo.cycle_at]
            self._ahead[(cyc, can_id)] = bytes(data)
            while len(self._ahead) > AHEAD_MAX:
                del self._ahead[next(iter(self._ahead))]
        elif pdo.trans_type in SYNCHRONOUS:
            self._pending[can_id] = bytes(data)
        else:
            self._apply(pdo, bytes(data))

    def _apply(self, pdo: Pdo, data: bytes) -> None:
        store = self.local.data_store
        for var, value in zip(pdo.entries, pdo.fmt.unpack(data), strict=True):
            store.setdefault(var.index, {})[var.subindex] = var.encode_raw(value)
            if var.index in RX_OBJECTS:
                self._rx[var.index] = float(value)
                self._fresh.add(var.index)

    def _apply_ahead(self, cycle: int) -> None:
        """RPDOs naming their SYNC (0x2007): this one's applied, late ones dropped (a target
        is never applied at a later SYNC than meant), early ones kept for theirs."""
        for key in list(self._ahead):
            age = (cycle - key[0]) & 0xFFFF
            if age == 0:
                self._apply(self._rpdos[key[1]], self._ahead.pop(key))
            elif age < 0x8000:
                del self._ahead[key]
                name = f"rpdo{self._rpdos[key[1]].number}:late" if key[1] in self._rpdos \
                    else "rpdo:late"
                self.stats.rejected_by[name] = self.stats.rejected_by.get(name, 0) + 1

    def _on_sync(self, can_id: int, data: bytearray, ts: float) -> None:
        if len(data) > 1:
            self.stats.reject("sync:length")
            self._emcy(0x8240, Reason.NONE)      # unexpected SYNC data length
            return
        self.last_sync = time.monotonic()
        self.own_clock = False
        self.run_cycle()

    def own_cycle(self) -> None:
        """A period on the drive's own clock (no SYNC came in time while moving)."""
        with self._lock:
            self.own_clock = True
            self.run_cycle()

    def run_cycle(self) -> None:
        self.sync_count += 1
        for cob, data in self._pending.items():
            self._apply(self._rpdos[cob], data)
        self._pending.clear()
        if self._ahead:
            self._apply_ahead(self.sync_count & 0xFFFF)
        fresh, self._fresh = self._fresh, set()
        rx = self._rx
        before = self.axis.state
        self.axis.cycle(self.sync_count, int(rx[O.CONTROLWORD]), int(rx[O.MODES]),
                        rx[O.TARGET_POSITION] if O.TARGET_POSITION in fresh else None,
                        rx[O.VELOCITY_OFFSET], self.own_clock)
        if before is State.FAULT and self.axis.state is not State.FAULT:
            self._error_code = 0
            self._emcy(0, Reason.NONE)           # error reset
        if self.nmt_state == "OPERATIONAL":
            self._send_tpdos()

    def _send_tpdos(self) -> None:
        net = self.network
        assert net is not None
        for p in self._tpdos:
            tt = p.trans_type
            if 1 <= tt <= 240 and self.sync_count % tt:
                continue
            data = p.fmt.pack(*(self._pdo_value(v) for v in p.entries))
            if (tt == 0 or tt >= 254) and data == p.last:
                continue
            p.last = data
            net.send_message(p.cob, data)

    def _pdo_value(self, var: ODVariable) -> Any:
        live = self._live.get(var.index)
        if live is not None:
            return live()
        return var.decode_raw(self.local.get_data(var.index, var.subindex))

    # ---- EMCY -----------------------------------------------------------------------
    def _on_fault(self, reason: Reason) -> None:
        code = EMCY_CODES.get(reason, 0x1000)
        if reason is Reason.PDO_LENGTH:
            code = self._length_code
        self._emcy(code, reason)

    def _emcy(self, code: int, reason: Reason) -> None:
        cycle = self.sync_count
        if code:
            self._error_code = code if self.axis.state in (State.FAULT_REACTION_ACTIVE,
                                                           State.FAULT) else self._error_code
            self._errors.insert(0, code)
            del self._errors[8:]
        if self.nmt_state in ("PRE-OPERATIONAL", "OPERATIONAL") and self.network is not None:
            reg = ERROR_REGISTER_BITS.get(code >> 8, 0x01) if code else 0
            self.local.emcy.send(code, reg, struct.pack("<BI", int(reason), cycle))
            self.stats.emcy.append((code, int(reason), cycle))

    def summary(self) -> dict[str, object]:
        theta, eta = self.axis.outputs()
        a = self.axis
        return {"state": a.state.value, "nmt_state": self.nmt_state, "cycles": a.cycles,
                "position_counts": a.position, "fault_reason": a.fault_reason.name,
                "fault_cycle": a.fault_cycle, "frames_received": self.stats.frames_received,
                "frames_sent": self.stats.frames_sent, "frames_rejected": self.stats.rejected,
                "frames_lost": a.missing_setpoints, "rejected_by": dict(self.stats.rejected_by),
                "emcy": [f"0x{c:04X}" for c, _, _ in self.stats.emcy],
                "theta": theta, "eta": eta}
