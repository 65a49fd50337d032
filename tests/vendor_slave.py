"""A vendor-like CiA 402 test slave built from a published EDS (test support, not product code).

Not ``msic-drive``: nothing of :mod:`msic_hil`'s drive is reused, so a bridge tested
against it cannot lean on a shared mistake.  It is canopen's ``LocalNode`` serving the
EDS as published (``tests/eds/``, unedited), with the behaviours real servo drives have
and our own drive does not:

- no RTR on its TPDOs: each TPDO COB-ID reads with bit 30 set (the EDS's default with
  bit 30 set where the EDS leaves it clear); a write that clears it is aborted 0x06090030,
  and a remote frame is never answered;
- the EDS's own quick-stop option (0x605A's default; a drive without 0x605A stops on its
  quick-stop ramp and ends in switch on disabled, option 2), every option 0-8 handled;
- statusword bit 12 low for ``bit12_cycles`` SYNCs after operation is enabled in CSP or
  IP, and the target ignored meanwhile;
- a following lag (first-order position loop of ``bandwidth``), a following error
  (0x6065) that faults with EMCY 0x8611 and manufacturer-specific bytes;
- no 0x1006, 0x2000-0x2FFF of ours or anything else the EDS does not hold.

A minimal CiA 402 state machine follows every controlword at once (SYNC or not); CSP (8)
and IP (7, 0x60C1:1 each SYNC) follow on SYNC where 0x6502 offers them; stop ramps run on
the slave's own clock.  Objects the EDS leaves without a value the slave answers as its
firmware would (:class:`SlaveConfig`).
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import can
import canopen
from canopen.objectdictionary import ODVariable
from canopen.sdo import SdoAbortedError

__all__ = ["EDS_DIR", "REFUSED", "SHELF", "ShelfEds", "SlaveConfig", "VendorSlave",
           "supported_modes"]

EDS_DIR = Path(__file__).parent / "eds"
RTR_NOT_ALLOWED = 0x40000000
PDO_INVALID = 0x80000000
EMCY_FOLLOWING = 0x8611
ABORT_RANGE = 0x06090030
ABORT_NOT_MAPPABLE = 0x06040041
ABORT_LENGTH = 0x06040042
MODE_IP, MODE_CSP = 7, 8
CSP_BIT, IP_BIT = 1 << 7, 1 << 6


@dataclass(frozen=True)
class ShelfEds:
    """One published EDS on the shelf and what it says (checked against the file)."""

    file: str
    vendor: str
    modes: int
    """0x6502's default: bit 7 CSP, bit 6 IP."""
    quick_stop_option: int | None
    """0x605A's default; None: the EDS has no 0x605A."""
    has_1006: bool

    @property
    def path(self) -> Path:
        return EDS_DIR / self.file


SHELF = (
    ShelfEds("ros-industrial_cia402_slave.eds", "ROS-Industrial", 0xA5, 2, False),
    ShelfEds("technosoft_ipos.eds", "Technosoft", 0x1F0065, 2, True),
    ShelfEds("pilz_prbt_0_1.dcf", "Pilz GmbH & Co. KG", 0x43, None, False),
)
"""Drives a CSP or IP master can run (see tests/eds/SOURCES.md)."""
REFUSED = (ShelfEds("refused/faulhaber_605.3150.68-B-EK-2-60.eds", "Faulhaber", 0x25, None,
                    False),)
"""Neither CSP nor IP (0x6502): a master must refuse them, naming 0x6502."""


@dataclass(frozen=True)
class SlaveConfig:
    """The slave's firmware: what it does where the EDS is silent."""

    node: int = 3
    bit12_cycles: int = 20
    """SYNCs after enabling with statusword bit 12 low (target ignored)."""
    bandwidth: float = 80.0
    """Position loop, rad/s (first order)."""
    following_window: int = 200_000
    """0x6065 where the EDS gives no default, counts."""
    decel: float = 2.0e6
    """Stop ramp where 0x6084 / 0x6085 hold no value, counts/s^2."""
    serial: int = 0x00C0FFEE
    emcy_bytes: bytes = b"\x05\x00\x00\x00\x00"
    """Manufacturer-specific EMCY bytes (3-7) sent with every EMCY."""
    quick_stop_option: int | None = None
    """0x605A at power-on [the EDS's default]."""
    refuse: tuple[tuple[int, int, int], ...] = ()
    """(index, subindex, abort code) of SDO writes this firmware aborts."""


def supported_modes(od: canopen.ObjectDictionary) -> int:
    """0x6502's default in ``od``.

    Parameters
    ----------
    od : canopen.ObjectDictionary
        A drive's dictionary as its EDS gives it.

    Returns
    -------
    int
        The supported drive modes (0 if the EDS has no value).
    """
    return int(od[0x6502].default or 0) if 0x6502 in od else 0


class _Node(canopen.LocalNode):
    # the same hook as msic_hil.drive.node's, written again on purpose: the vendor slave shares no
    # code with the drive it is meant to check the bridge against
    after_write: Any = None

    def set_data(self, index: int, subindex: int, data: bytes,
                 check_writable: bool = False) -> None:
        super().set_data(index, subindex, data, check_writable)
        if self.after_write is not None:
            self.after_write(index, subindex)


class VendorSlave:
    """The slave on ``bus``: ``boot()`` it, ``close()`` it (its own clock is a thread).

    Parameters
    ----------
    eds : path
        A shelf EDS.
    bus : can.BusABC
        The slave's end of the bus.
    cfg : SlaveConfig
        Its firmware's choices.
    """

    def __init__(self, eds: Path | str, bus: can.BusABC, cfg: SlaveConfig = SlaveConfig()
                 ) -> None:
        self.cfg = cfg
        self.od = canopen.import_od(str(eds), cfg.node)
        self.modes = supported_modes(self.od)
        self.local = _Node(cfg.node, self.od)
        self.lock = threading.RLock()
        self.history: list[str] = []
        """Every state the slave has been in, in order."""
        self.state = "not ready to switch on"
        self.held = False
        self.cw = 0
        self.d = [0.0, 0.0]        # demand, this cycle and the last (counts)
        self.p = [0.0, 0.0]        # actual position
        self.since_enable = 0
        self.syncs = 0
        self.emcys: list[tuple[int, bytes]] = []
        self._decel = cfg.decel
        self._pending: dict[int, bytes] = {}
        self._rpdos: dict[int, list[ODVariable]] = {}
        self._tpdos: list[tuple[int, int, list[ODVariable], list[bytes | None]]] = []
        self._power_on()
        self.net = canopen.Network(bus)
        self.net.connect()
        self.net.add_node(self.local)
        self.net.subscribe(int(self._get(0x1005)) & 0x7FF if 0x1005 in self.od else 0x80,
                           self._on_sync)
        self.net.subscribe(0, self._on_nmt)       # after LocalNode's own NMT handler
        self.local.add_read_callback(self._read)
        self.local.add_write_callback(self._check)
        self.local.after_write = self._after
        self._rebuild()
        self._stop = threading.Event()
        self._clock = threading.Thread(target=self._own_clock, daemon=True, name="slave")
        self._clock.start()

    @property
    def state(self) -> str:
        """The CiA 402 state (its name)."""
        return self._state

    @state.setter
    def state(self, value: str) -> None:
        if not self.history or self.history[-1] != value:
            self.history.append(value)
        self._state = value

    # ---- dictionary -----------------------------------------------------------------
    def _var(self, index: int, sub: int = 0) -> ODVariable:
        obj = self.od[index]
        return obj if isinstance(obj, ODVariable) else obj[sub]

    def _get(self, index: int, sub: int = 0) -> Any:
        return self._var(index, sub).decode_raw(self.local.get_data(index, sub))

    def _put(self, index: int, sub: int, value: int) -> None:
        self.local.data_store.setdefault(index, {})[sub] = self._var(index, sub).encode_raw(value)

    def _firmware(self, index: int, sub: int, value: int) -> None:
        """``value`` where the EDS has none."""
        if index in self.od and (sub == 0 or sub in self.od[index]):
            if self._var(index, sub).default is None:
                self._put(index, sub, value)

    def _power_on(self) -> None:
        info = self.od.device_information
        for sub, value in ((1, info.vendor_number), (2, info.product_number),
                           (3, info.revision_number), (4, self.cfg.serial)):
            self._firmware(0x1018, sub, int(value or 0))
        for index, value in ((0x1000, 0x00020192), (0x6060, 0), (0x607A, 0),
                             (0x6065, self.cfg.following_window),
                             (0x6085, int(self.cfg.decel)), (0x6084, int(self.cfg.decel))):
            self._firmware(index, 0, value)
        self._firmware(0x60C2, 1, 1)
        self._firmware(0x60C2, 2, -3)
        self._firmware(0x60C1, 1, 0)
        for n in range(8):                     # no RTR: bit 30 set, as such drives report
            if 0x1800 + n in self.od:
                cob = int(self.od[0x1800 + n][1].default or 0)
                self._put(0x1800 + n, 1, cob | RTR_NOT_ALLOWED)
        if self.cfg.quick_stop_option is not None and 0x605A in self.od:
            self._put(0x605A, 0, self.cfg.quick_stop_option)

    @property
    def period(self) -> float:
        if 0x60C2 not in self.od:
            return 1e-3
        return float(self._get(0x60C2, 1)) * 10.0 ** int(self._get(0x60C2, 2))

    @property
    def quick_stop_option(self) -> int:
        return int(self._get(0x605A)) if 0x605A in self.od else 2

    def statusword(self) -> int:
        bits = {"not ready to switch on": 0x00, "switch on disabled": 0x40,
                "ready to switch on": 0x21, "switched on": 0x23, "operation enabled": 0x27,
                "quick stop active": 0x07, "fault reaction active": 0x0F, "fault": 0x08}
        sw = bits[self.state] | 0x10 | 0x200        # voltage enabled, remote
        # bit 12: CSP target followed; IP ip mode active, only with controlword bit 4
        if self.state == "operation enabled" and self.since_enable >= self.cfg.bit12_cycles \
                and (int(self._get(0x6060)) != MODE_IP or self.cw & 0x10):
            sw |= 1 << 12
        if self.d[0] == self.d[1] and abs(self.p[0] - self.d[0]) < 1.0:
            sw |= 1 << 10
        return sw

    def _read(self, index: int, subindex: int, od: ODVariable) -> Any:
        with self.lock:
            live = {0x6041: self.statusword, 0x6064: lambda: round(self.p[0]),
                    0x606C: lambda: round((self.p[0] - self.p[1]) / self.period),
                    0x6061: lambda: int(self._get(0x6060)),
                    0x60F4: lambda: round(self.d[0] - self.p[0]),
                    0x1001: lambda: 0x21 if self.state.startswith("fault") else 0}
            f = live.get(index)
            return None if f is None else f()

    def _check(self, index: int, subindex: int, od: ODVariable, data: bytes) -> None:
        v = od.decode_raw(data) if od.data_type in canopen.objectdictionary.NUMBER_TYPES \
            else None
        for r_index, r_sub, code in self.cfg.refuse:
            if (index, subindex) == (r_index, r_sub):
                raise SdoAbortedError(code)
        if 0x1800 <= index < 0x1808 and subindex == 1 and not int(v) & RTR_NOT_ALLOWED:
            raise SdoAbortedError(ABORT_RANGE)         # this drive serves no RTR
        if index == 0x6060 and v not in (0, MODE_IP, MODE_CSP, 1, 3, 6) or \
                index == 0x6060 and v in (MODE_IP, MODE_CSP) and \
                not self.modes & (IP_BIT if v == MODE_IP else CSP_BIT):
            raise SdoAbortedError(ABORT_RANGE)
        if index == 0x605A and not 0 <= int(v) <= 8:
            raise SdoAbortedError(ABORT_RANGE)
        if (0x1600 <= index < 0x1608 or 0x1A00 <= index < 0x1A08) and subindex == 0 and v:
            bits = 0
            for sub in range(1, int(v) + 1):
                e = int(self._get(index, sub))
                obj, osub, size = e >> 16, (e >> 8) & 0xFF, e & 0xFF
                if obj not in self.od:
                    raise SdoAbortedError(0x06020000)
                var = self._var(obj, osub)
                if not var.pdo_mappable or len(var) != size:
                    raise SdoAbortedError(ABORT_NOT_MAPPABLE)
                bits += size
            if bits > 64:
                raise SdoAbortedError(ABORT_LENGTH)

    def _after(self, index: int, subindex: int) -> None:
        with self.lock:
            if index == 0x6040:
                self._control(int(self._get(0x6040)))
            elif 0x1400 <= index < 0x1C00:
                self._rebuild()

    # ---- PDOs -----------------------------------------------------------------------
    def _entries(self, mapping: int) -> list[ODVariable] | None:
        """The mapped objects (None: a mapping half written, as a master rewrites it)."""
        out = []
        try:
            for sub in range(1, int(self._get(mapping, 0)) + 1):
                e = int(self._get(mapping, sub))
                out.append(self._var(e >> 16, (e >> 8) & 0xFF))
        except (KeyError, SdoAbortedError):
            return None
        return out

    def _rebuild(self) -> None:
        for cob in self._rpdos:
            self.net.unsubscribe(cob, self._on_rpdo)
        self._rpdos, self._tpdos, self._pending = {}, [], {}
        for n in range(8):
            if 0x1400 + n in self.od and 0x1600 + n in self.od:
                cob, rx = int(self._get(0x1400 + n, 1)), self._entries(0x1600 + n)
                if not cob & PDO_INVALID and rx is not None:
                    self._rpdos[cob & 0x7FF] = rx
            if 0x1800 + n in self.od and 0x1A00 + n in self.od:
                cob, tx = int(self._get(0x1800 + n, 1)), self._entries(0x1A00 + n)
                if not cob & PDO_INVALID and tx is not None:
                    self._tpdos.append((cob & 0x7FF, int(self._get(0x1800 + n, 2)), tx,
                                        [None]))
        for cob in self._rpdos:
            self.net.subscribe(cob, self._on_rpdo)

    def _on_rpdo(self, can_id: int, data: bytearray, ts: float) -> None:
        if self.local.nmt.state != "OPERATIONAL":
            return
        with self.lock:
            n = next(i for i in range(8) if 0x1400 + i in self.od
                     and int(self._get(0x1400 + i, 1)) & 0x7FF == can_id)
            if int(self._get(0x1400 + n, 2)) <= 240:
                self._pending[can_id] = bytes(data)     # synchronous: at the next SYNC
            else:
                self._apply(can_id, bytes(data))

    def _apply(self, cob: int, data: bytes) -> None:
        entries = self._rpdos[cob]
        if len(data) != sum(len(v) for v in entries) // 8:
            return
        off = 0
        for var in entries:
            size = len(var) // 8
            self.local.data_store.setdefault(var.index, {})[var.subindex] = data[off:off + size]
            off += size
        if any(v.index == 0x6040 for v in entries):
            self._control(int(self._get(0x6040)))

    def _send_tpdos(self) -> None:
        for cob, tt, entries, last in self._tpdos:
            if 1 <= tt <= 240 and self.syncs % tt:
                continue
            data = b"".join(self.local.get_data(v.index, v.subindex) for v in entries)
            if (tt == 0 or tt >= 254) and data == last[0]:
                continue
            last[0] = data
            self.net.send_message(cob, data)

    # ---- CiA 402 --------------------------------------------------------------------
    def _control(self, cw: int) -> None:
        """The state machine takes ``cw`` (CiA 402 table 31)."""
        prev, self.cw = self.cw, cw
        s = self.state
        cmd = ("disable voltage" if not cw & 2 else "quick stop" if not cw & 4 else
               "shutdown" if not cw & 1 else "switch on" if not cw & 8 else "enable")
        if s == "fault":
            if cw & 0x80 and not prev & 0x80:
                self.state = "switch on disabled"
            return
        if s == "fault reaction active" or (s == "quick stop active" and not self.held):
            return
        if s == "quick stop active":                 # held at rest (options 5-8)
            self.state = {"enable": "operation enabled", "disable voltage":
                          "switch on disabled"}.get(cmd, s)
            self.held = self.state == s
            self.since_enable = 0
            return
        nxt = {("switch on disabled", "shutdown"): "ready to switch on",
               ("ready to switch on", "switch on"): "switched on",
               ("ready to switch on", "enable"): "operation enabled",
               ("switched on", "enable"): "operation enabled",
               ("switched on", "shutdown"): "ready to switch on",
               ("operation enabled", "shutdown"): "ready to switch on",
               ("operation enabled", "switch on"): "switched on",
               ("operation enabled", "quick stop"): "quick stop active"}.get((s, cmd))
        if cmd in ("disable voltage", "quick stop") and s in ("ready to switch on",
                                                                "switched on"):
            nxt = "switch on disabled"
        if s == "operation enabled" and cmd == "disable voltage":
            nxt = "switch on disabled"               # the motor coasts; here: braked
            self.d = [self.p[0], self.p[0]]
        if nxt == "quick stop active":
            self._start_stop(self.quick_stop_option)
        elif nxt is not None:
            self.state = nxt
            if nxt == "operation enabled":
                self.since_enable = 0
                self.d = [self.p[0], self.p[0]]

    def _start_stop(self, option: int) -> None:
        if option == 0:
            self.state, self.d = "switch on disabled", [self.p[0], self.p[0]]
            return
        ramp = {1: 0x6084, 5: 0x6084, 2: 0x6085, 6: 0x6085}.get(option)
        decel = float(self._get(ramp)) if ramp in self.od else self.cfg.decel
        self._decel = decel if option in (1, 2, 5, 6) else 4.0 * self.cfg.decel
        self.state, self.held = "quick stop active", False
        self.d = list(self.p)                  # the ramp starts from the actual motion

    def fault(self, code: int = EMCY_FOLLOWING) -> None:
        """The fault reaction (0x605E: the quick-stop ramp), EMCY ``code`` with the
        manufacturer bytes."""
        if self.state in ("fault", "fault reaction active"):
            return
        self.state, self._decel = "fault reaction active", self.cfg.decel
        self.d = list(self.p)
        self.emcys.append((code, self.cfg.emcy_bytes))
        self.local.emcy.send(code, 0x21, self.cfg.emcy_bytes)

    def _ramping(self) -> bool:
        return self.state == "fault reaction active" or \
            (self.state == "quick stop active" and not self.held)

    def _step(self, demand: float) -> None:
        T = self.period
        alpha = -math.expm1(-self.cfg.bandwidth * T)
        p = self.p[0] + alpha * (demand - self.p[0])
        self.d, self.p = [demand, self.d[0]], [p, self.p[0]]
        if self.state == "operation enabled" and 0x6065 in self.od \
                and abs(demand - p) > float(self._get(0x6065)):
            self.fault()

    def _ramp_tick(self) -> None:
        v = self.d[0] - self.d[1]
        dv = self._decel * self.period ** 2
        v = math.copysign(max(abs(v) - dv, 0.0), v)
        self._step(self.d[0] + v)
        if v == 0.0 and abs(self.p[0] - self.p[1]) < 0.5 and abs(self.p[0] - self.d[0]) < 1:
            self.d = self.p = [self.p[0], self.p[0]]      # at rest: the loop holds here
            if self.state == "fault reaction active":
                self.state = "fault"
            elif self.quick_stop_option in (5, 6, 7, 8):
                self.held = True                      # quick stop active, at rest
            else:
                self.state = "switch on disabled"

    def _on_sync(self, can_id: int, data: bytearray, ts: float) -> None:
        with self.lock:
            self.syncs += 1
            for cob, frame in list(self._pending.items()):
                self._apply(cob, frame)
            self._pending.clear()
            if not self._ramping():
                mode = int(self._get(0x6060))
                demand = self.d[0]
                if self.state == "operation enabled":
                    ready = self.since_enable >= self.cfg.bit12_cycles
                    if mode == MODE_CSP and ready:
                        demand = float(self._get(0x607A))
                    elif mode == MODE_IP and ready and self.cw & 0x10:
                        demand = float(self._get(0x60C1, 1))
                    self.since_enable += 1
                self._step(demand)
            if self.local.nmt.state == "OPERATIONAL":
                self._send_tpdos()

    def _own_clock(self) -> None:
        next_t = time.monotonic()
        while not self._stop.is_set():
            with self.lock:
                ramping = self._ramping()
                if ramping:
                    self._ramp_tick()
            if not ramping:
                self._stop.wait(0.01)
                next_t = time.monotonic()
                continue
            next_t += self.period
            self._stop.wait(max(0.0, next_t - time.monotonic()))

    # ---- life -----------------------------------------------------------------------
    def _on_nmt(self, can_id: int, data: bytearray, ts: float) -> None:
        """Reset node (0x81) / communication (0x82) addressed to it or to all: the EDS's
        values again (application objects too for reset node), then boot-up."""
        if len(data) != 2 or data[0] not in (0x81, 0x82) or data[1] not in (0, self.cfg.node):
            return
        with self.lock:
            store = self.local.data_store
            for index in list(store):
                if index < 0x2000 or data[0] == 0x81:
                    del store[index]
            self._power_on()
            self._rebuild()
            if data[0] == 0x81:
                self.cw, self.d = 0, [self.p[0], self.p[0]]
                self.state = "not ready to switch on"
        self.boot()

    def boot(self) -> None:
        """Power-on: not ready to switch on -> switch on disabled by itself, boot-up frame,
        pre-operational (heartbeat producer from 0x1017)."""
        with self.lock:
            self.state = "switch on disabled"
        self.local.nmt.send_command(0x81)
        self.local.nmt.state = "PRE-OPERATIONAL"

    def close(self) -> None:
        self._stop.set()
        self._clock.join(timeout=2)
        self.local.nmt.stop_heartbeat()
        self.net.disconnect()

