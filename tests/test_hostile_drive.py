"""A hostile CANopen master against the virtual drive: it cannot make a stop coast (issue 24).

The master is the canopen library's own client (SDO, NMT, RPDO, SYNC) on a python-can
virtual bus; the drive is :class:`msic_hil.drive.node.CanopenDrive` served by its own loop.
The drive bounds 0x6085 by its own configuration ([0x2013, 0x2010]), and every stop (quick
stop, watchdog, a silent bus, the master's heartbeat lost, NMT stop) ends at rest within
the cycles its own limits give (0x2014), counted in the drive's cycles, so the assertions
hold on an idle and a loaded host alike.
"""

from __future__ import annotations

import math
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import can
import canopen
import pytest
from canopen.sdo import SdoAbortedError

from msic_hil.drive.axis import DriveConfig
from msic_hil.drive.loop import run_drive
from msic_hil.drive.node import CanopenDrive
from msic_hil.protocol import od as O
from msic_hil.protocol.cia402 import RAMPING, State
from msic_hil.protocol.reasons import Reason
from msic_hil.run.testing import default_plant

LOW, HIGH = 0x06090032, 0x06090031
MASTER_ID = 0x7F
WAIT_S = 30.0
"""A timeout only: every stop here takes about a second of the drive's own tick."""
SYNC_TIMEOUT_S = 1.0
"""The drive's own clock starts after this much silence: long, so a loaded host's pause
between two lockstep SYNCs is never taken for a silent bus."""


@dataclass
class Rig:
    net: canopen.Network
    node: canopen.RemoteNode
    drive: CanopenDrive


@contextmanager
def canopen_master(drive: CanopenDrive) -> Iterator[tuple[canopen.Network,
                                                          canopen.RemoteNode]]:
    """``drive`` served by its loop on a fresh virtual bus, the library's master on it."""
    from msic_hil.protocol.od import eds_path

    channel = f"hostile-{uuid.uuid4().hex[:8]}-virtual"
    drive_bus = can.Bus(interface="virtual", channel=channel)
    stop = threading.Event()
    thread = threading.Thread(target=run_drive, args=(drive_bus, drive, stop, SYNC_TIMEOUT_S),
                              daemon=True)
    net = canopen.Network(can.Bus(interface="virtual", channel=channel))
    net.connect()
    node = canopen.RemoteNode(drive.cfg.node, str(eds_path()))
    node.sdo.RESPONSE_TIMEOUT = 2.0
    net.add_node(node)
    thread.start()
    try:
        assert node.nmt.wait_for_heartbeat(5) == "PRE-OPERATIONAL"
        yield net, node
    finally:
        stop.set()
        thread.join(timeout=5)
        net.disconnect()
        drive_bus.shutdown()


@pytest.fixture
def rig() -> Iterator[Rig]:
    drive = CanopenDrive(DriveConfig(), default_plant())
    with canopen_master(drive) as (net, node):
        yield Rig(net, node, drive)


def _abort(fn: Callable[[], object]) -> int:
    with pytest.raises(SdoAbortedError) as exc:
        fn()
    return exc.value.code


def _write(rig: Rig, value: int) -> Callable[[], object]:
    """0x6085 written as raw bytes: no client-side range check between us and the drive."""
    return lambda: rig.node.sdo.download(O.QUICK_STOP_DECEL, 0, value.to_bytes(4, "little"))


def _wait(cond: Callable[[], bool], what: str, timeout: float = WAIT_S) -> None:
    end = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > end:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.002)


def _reset_communication(rig: Rig) -> None:
    rig.node.nmt.state = "RESET COMMUNICATION"
    assert rig.node.nmt.wait_for_heartbeat(5) in ("INITIALISING", "PRE-OPERATIONAL")
    _wait(lambda: rig.drive.nmt_state == "PRE-OPERATIONAL", "the drive's boot", 5)


def test_a_quick_stop_deceleration_below_the_drives_minimum_is_refused_even_after_a_reset(
        rig: Rig) -> None:
    sdo, cfg = rig.node.sdo, rig.drive.cfg
    lo, hi = sdo[O.STOP_DECEL_MIN].raw, sdo[O.ACCEL_LIMIT].raw
    # the drive's own floor: a_max / 2 unless configured, in counts/s^2
    assert lo == math.ceil(cfg.a_max * cfg.counts_per_m / 2) and 0 < lo < hi
    before = sdo[O.QUICK_STOP_DECEL].raw
    for value in (1, 0, 1000, lo - 1):          # the campaign's 1 count/s^2, and others
        assert _abort(_write(rig, value)) == LOW, value
        assert sdo[O.QUICK_STOP_DECEL].raw == before
    assert _abort(_write(rig, hi + 1)) == HIGH
    assert rig.drive.axis.stop_decel == before
    _write(rig, lo)()                           # the floor itself is taken
    assert sdo[O.QUICK_STOP_DECEL].raw == lo and rig.drive.axis.stop_decel == lo
    # CiA 301: reset communication keeps the 0x6xxx objects, and the floor still holds
    _reset_communication(rig)
    assert sdo[O.QUICK_STOP_DECEL].raw == lo
    assert _abort(_write(rig, 1)) == LOW and rig.drive.axis.stop_decel == lo
    # reset node restores the power-on value, in the dictionary and in the axis alike
    rig.node.nmt.state = "RESET"
    assert rig.node.nmt.wait_for_heartbeat(5) in ("INITIALISING", "PRE-OPERATIONAL")
    _wait(lambda: rig.drive.nmt_state == "PRE-OPERATIONAL", "the drive's boot", 5)
    assert sdo[O.QUICK_STOP_DECEL].raw == hi and rig.drive.axis.stop_decel == hi


def test_a_configured_minimum_stop_deceleration_is_the_drives_floor() -> None:
    drive = CanopenDrive(DriveConfig(stop_decel_min=0.3), default_plant())
    with canopen_master(drive) as (net, node):
        rig = Rig(net, node, drive)
        assert node.sdo[O.STOP_DECEL_MIN].raw == 300_000
        assert _abort(_write(rig, 299_999)) == LOW
        _write(rig, 300_000)()
        # the bound it publishes follows the deceleration in force: v_max / 0.3 at 1 kHz
        bound_ms = node.sdo[O.STOP_TIME_BOUND].raw
        assert 0.4 / 0.3 * 1000 < bound_ms <= 0.4 / 0.3 * 1000 + 10


class Master:
    """Lockstep CSP streaming with the library's RPDO and SYNC, flow-controlled by the
    drive's SYNC count (so no SYNC finds the drive without its target)."""

    def __init__(self, rig: Rig) -> None:
        self.rig = rig
        rig.node.rpdo.read()
        self.rp = rig.node.rpdo[1]
        self.sent = 0
        self.x = 0.0
        self.v = 0.0
        self.heartbeat: canopen.network.PeriodicMessageTask | None = None

    def cycle(self, cw: int, target: float | None) -> None:
        if target is not None:
            self.rp["Controlword"].raw = cw
            self.rp["Target position"].raw = round(target)
            self.rp.transmit()
        self.rig.net.sync.transmit()
        self.sent += 1
        if self.sent % 25 == 0:
            self.catch_up()

    def catch_up(self) -> None:
        d = self.rig.drive
        _wait(lambda: d.sync_count >= self.sent, "the drive to take every SYNC", 10)

    def to_v_max(self) -> None:
        """Enable in CSP, then accelerate at a_max (1 count/tick^2) to v_max and cruise."""
        rig = self.rig
        rig.node.sdo[O.MODES].raw = 8
        rig.node.nmt.state = "OPERATIONAL"
        _wait(lambda: rig.drive.nmt_state == "OPERATIONAL", "operational", 5)
        for cw in (0x06, 0x06, 0x07, 0x0F, 0x0F):
            self.cycle(cw, self.x)
        v_tick = rig.drive.cfg.v_max_counts * rig.drive.axis.period
        while self.v < v_tick:
            self.v = min(self.v + 1.0, v_tick)
            self.x += self.v
            self.cycle(0x0F, self.x)
        for _ in range(20):
            self.x += self.v
            self.cycle(0x0F, self.x)
        self.catch_up()
        axis = rig.drive.axis
        assert axis.state is State.OPERATION_ENABLED and axis.missing_setpoints == 0
        assert axis.velocity == pytest.approx(rig.drive.cfg.v_max_counts)


def _resting(drive: CanopenDrive) -> bool:
    with drive.lock:
        a = drive.axis
        return a.state not in RAMPING and a.state is not State.OPERATION_ENABLED \
            and a.at_rest and a.velocity == 0


PATHS = {
    # path: (how the master goes, the state at rest, the reason the drive names)
    "quick stop command": (State.SWITCH_ON_DISABLED, Reason.QUICK_STOP),
    "watchdog, SYNC dripping": (State.FAULT, Reason.WATCHDOG),
    "watchdog after reset communication": (State.FAULT, Reason.WATCHDOG),
    "bus silent": (State.FAULT, Reason.BUS_SILENT),
    "heartbeat lost": (State.FAULT, Reason.HEARTBEAT),
    "nmt stop": (State.FAULT, Reason.NMT_STOPPED),
}


@pytest.mark.parametrize("path", list(PATHS))
def test_a_hostile_master_going_silent_at_v_max_finds_the_drive_at_rest_within_its_bound(
        rig: Rig, path: str) -> None:
    node, drive = rig.node, rig.drive
    cfg, axis = drive.cfg, drive.axis
    # the campaign's attack first: 1 count/s^2 (a 4.6-day ramp) is refused...
    assert _abort(_write(rig, 1)) == LOW
    lo = node.sdo[O.STOP_DECEL_MIN].raw
    _write(rig, lo)()                          # ...so the slowest stop there is: the floor
    if path == "watchdog after reset communication":
        _reset_communication(rig)
        assert node.sdo[O.QUICK_STOP_DECEL].raw == lo
    bound = node.sdo[O.STOP_TIME_BOUND].raw * 1e-3 / axis.period    # ms -> drive cycles
    # the published bound is the physics of the drive's own limits, not a padded figure
    ramp = cfg.v_max / cfg.decel_min / axis.period
    assert ramp < bound <= ramp + cfg.watchdog_cycles + 5
    m = Master(rig)
    if path == "heartbeat lost":
        node.sdo[O.CONSUMER_HEARTBEAT][1].raw = (MASTER_ID << 16) | 1000    # 1 s
        m.heartbeat = rig.net.send_periodic(0x700 + MASTER_ID, b"\x05", 0.01)
    m.to_v_max()
    with drive.lock:
        n0 = len(axis.trace)                   # the last cycle the axis followed its master
        x0 = axis.position
    syncs_during_stop = 0
    if path == "quick stop command":
        m.cycle(0x02, m.x + m.v)                # its own cycle is the ramp's first
    elif path == "nmt stop":
        node.nmt.state = "STOPPED"
    elif path == "heartbeat lost":
        assert m.heartbeat is not None
        m.heartbeat.stop()
        while axis.state is State.OPERATION_ENABLED:   # it keeps streaming: no matter
            m.x += m.v
            m.cycle(0x0F, m.x)
            assert m.sent < 100_000
        m.catch_up()
        with drive.lock:
            n0 = next(i for i in range(len(axis.trace) - 1, -1, -1)
                      if axis.trace[i][1] == State.OPERATION_ENABLED.value) + 1
            x0 = axis.trace[n0 - 1][2]
    if path.startswith("watchdog"):
        # SYNC at 20 Hz, within the drive's SYNC timeout: a clock that slow must not slow it
        end = time.monotonic() + WAIT_S
        while not _resting(drive) and time.monotonic() < end:
            rig.net.sync.transmit()
            syncs_during_stop += 1
            time.sleep(0.05)
    _wait(lambda: _resting(drive), f"rest after {path}")
    want_state, want_reason = PATHS[path]
    with drive.lock:
        trace = list(axis.trace)
        assert axis.state is want_state and axis.fault_reason is want_reason
    ramps = {s_.value for s_ in RAMPING}
    rest = max(i for i in range(n0, len(trace)) if trace[i][1] in ramps)   # came to rest
    cycles = rest - n0 + 1
    assert cycles <= bound, (cycles, bound)
    ramping = [p for _, st_, p in trace[n0:rest + 1] if st_ in ramps]
    assert len(ramping) >= 0.9 * ramp          # a ramp, at the floor: not a jump to rest
    v_tick = cfg.v_max_counts * axis.period
    travel = abs(trace[rest][2] - x0)
    assert travel <= v_tick ** 2 / (2 * lo * axis.period ** 2) + \
        (cfg.watchdog_cycles + 3) * v_tick     # v^2 / 2 decel, and the watchdog's cycles
    assert trace[rest][2] == trace[-1][2]      # and it stays there
    if path.startswith("watchdog"):
        # the stop ran on the drive's own tick: far more cycles than SYNCs came
        assert syncs_during_stop < cycles / 4, (syncs_during_stop, cycles)
    # what the master reads back by SDO (pre-operational: SDO is served again)
    if path == "nmt stop":
        node.nmt.state = "PRE-OPERATIONAL"
        _wait(lambda: drive.nmt_state == "PRE-OPERATIONAL", "pre-operational", 5)
    assert node.sdo[O.VELOCITY_ACTUAL].raw == 0
    assert node.sdo[O.FAULT_REASON].raw == int(want_reason)
    s = drive.summary()
    assert s["velocity_counts_s"] == 0 and s["stop_cycles_bound"] == round(bound)
