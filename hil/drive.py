"""The virtual drive: a CiA 402 CSP node whose axis moves the simulated crane.

:class:`DriveNode` is pure: frames in, frames out.  It runs one drive period
per SYNC (virtual time: the crane is stepped by exactly one period whatever
the host's timing), using the SETPOINT received since the previous SYNC.
:func:`run_drive` is the thin bus loop around it.

Faults (bad CRC, unexpected counter, wrong length, a target beyond the
drive's v_max/a_max, or ``watchdog_cycles`` cycles without a valid setpoint)
start the fault reaction: the quick-stop ramp at ``a_max`` from the axis'
present velocity to rest, then the fault state, with the reason in every
FEEDBACK and DIAG frame.  Target checks allow for the counts' rounding
(1 count of velocity, 2 of second difference).
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field
from enum import IntEnum

import can

from msic.errors import DesignError, check_positive

from . import cia402
from .cia402 import RAMPING, State
from .frames import DIAG, FEEDBACK, SETPOINT, SETPOINT_FF, SLOSH, SWING, SYNC, Check, Codec
from .plant_stepper import ModalPlant, PlantStepper


class Reason(IntEnum):
    NONE = 0
    BAD_CRC = 1
    LOST_FRAME = 2
    REPLAYED_FRAME = 3
    WRONG_LENGTH = 4
    V_MAX = 5
    A_MAX = 6
    WATCHDOG = 7
    QUICK_STOP = 8
    MODE = 9
    BUS_SILENT = 10


_CHECK_REASON = {Check.CRC: Reason.BAD_CRC, Check.LOST: Reason.LOST_FRAME,
                 Check.REPLAYED: Reason.REPLAYED_FRAME, Check.LENGTH: Reason.WRONG_LENGTH}
_ACTIVE = (State.READY_TO_SWITCH_ON, State.SWITCHED_ON, State.OPERATION_ENABLED)


@dataclass(frozen=True)
class DriveConfig:
    node: int = 1
    rate: float = 1000.0
    """Drive cycle rate (Hz): one SYNC is one period 1/rate of virtual time."""
    counts_per_m: float = 1e6
    a_max: float = 1.0
    v_max: float = 0.4
    watchdog_cycles: int = 3
    bandwidth: float | None = None
    """Position-loop bandwidth (rad/s); None: ideal following."""
    start_counts: int = 0

    def __post_init__(self) -> None:
        for name in ("rate", "counts_per_m", "a_max", "v_max"):
            check_positive(name, getattr(self, name))
        if self.bandwidth is not None:
            check_positive("bandwidth", self.bandwidth, "rad/s")
        if not isinstance(self.watchdog_cycles, int) or self.watchdog_cycles < 1:
            raise DesignError("watchdog_cycles", self.watchdog_cycles, "an integer >= 1")

    @property
    def period(self) -> float:
        return 1.0 / self.rate


@dataclass
class DriveStats:
    frames_received: int = 0
    frames_sent: int = 0
    rejected: int = 0
    lost: int = 0
    rejected_by: dict[str, int] = field(default_factory=dict)
    cycles: int = 0
    missing_setpoints: int = 0


class DriveNode:
    """One drive: state machine, axis, crane; ``receive(frame)`` returns the frames to send."""

    def __init__(self, cfg: DriveConfig, plant: ModalPlant) -> None:
        self.cfg = cfg
        self.codec = Codec(cfg.node)
        self.stepper = PlantStepper(plant, cfg.period)
        self.state = State.NOT_READY_TO_SWITCH_ON
        self.stats = DriveStats()
        self.cw = 0
        self._prev_cw = 0
        self.mode = 0
        self._setpoint: dict[str, int] | None = None
        self._ff: float | None = None
        x0 = float(cfg.start_counts)
        self._d = [x0, x0]       # demand at the last two cycles (counts)
        self._p = [x0, x0]       # actual position at the last two cycles (counts)
        self._missing = 0
        self._pending_fault = Reason.NONE
        self.fault_reason = Reason.NONE
        self.fault_cycle: int | None = None
        self.cycle = -1
        self._own_clock = False
        self._diag_sent: tuple[int, int, int] | None = None
        self.trace: list[tuple[int, str, float]] = []
        """(cycle, state, actual position in counts) of every cycle run."""
        cpm, T = cfg.counts_per_m, cfg.period
        self._dv_max = cfg.v_max * T * cpm + 1.0
        self._d2_max = cfg.a_max * T * T * cpm + 2.0
        self._ramp_dv = cfg.a_max * T * T * cpm
        self._alpha = 1.0 if cfg.bandwidth is None else -math.expm1(-cfg.bandwidth * T)

    # ---- receiving ------------------------------------------------------------------
    @property
    def position(self) -> float:
        return self._p[0]

    def receive(self, frame: can.Message) -> list[can.Message]:
        rec = self.codec.decode(frame)
        if rec is None or rec.name not in (SYNC, SETPOINT, SETPOINT_FF):
            return []
        self.stats.frames_received += 1
        if rec.check != Check.OK:
            self._reject(rec.name, rec.check, rec.lost)
            if not (rec.name == SYNC and rec.check == Check.LOST):
                return self._diag() if self._diag_changed() else []
        if rec.name == SETPOINT:
            self._setpoint = rec.values
        elif rec.name == SETPOINT_FF:
            self._ff = float(rec.values["VelocityOffset"])
        else:
            self._own_clock = False
            return self.run_cycle(int(rec.values["Cycle"]))
        return []

    def _reject(self, name: str, check: Check, lost: int) -> None:
        """Count a bad frame and fault if active.  A counter gap counts the frames lost;
        the frame after the gap is itself sound, so it is not counted as rejected."""
        self.stats.lost += lost
        key = f"{name}:{check.name.lower()}"
        self.stats.rejected_by[key] = self.stats.rejected_by.get(key, 0) + (lost or 1)
        if check != Check.LOST:
            self.stats.rejected += 1
        if self.state in _ACTIVE or self.state in RAMPING:
            if self._pending_fault == Reason.NONE:
                self._pending_fault = _CHECK_REASON[check]
        elif check in (Check.LOST, Check.REPLAYED):
            self.codec.reset_rx(name)   # disabled: take the new stream's counter

    # ---- one period -----------------------------------------------------------------
    def needs_clock(self) -> bool:
        """True while the axis may move: a silent bus must not freeze it."""
        return self.state is State.OPERATION_ENABLED or self.state in RAMPING

    def own_cycle(self) -> list[can.Message]:
        """A period run on the drive's own clock (no SYNC arrived in time)."""
        self._own_clock = True
        return self.run_cycle((self.cycle + 1) & 0xFFFF)

    def run_cycle(self, cycle: int) -> list[can.Message]:
        self.cycle = cycle
        self.stats.cycles += 1
        sp, self._setpoint = self._setpoint, None
        if sp is not None:
            self._prev_cw, self.cw, self.mode = self.cw, int(sp["ControlWord"]), \
                int(sp["ModesOfOperation"])
        self._transition()
        if self._pending_fault != Reason.NONE:
            self._fault(self._pending_fault)
        demand = self._demand(sp)
        self._move(demand)
        return self._outputs()

    def _transition(self) -> None:
        before = self.state
        after = cia402.transition(before, self.cw, self._prev_cw, self.mode)
        self._prev_cw = self.cw
        if before is State.OPERATION_ENABLED and after is not before and self._moving():
            after = State.QUICK_STOP_ACTIVE      # leaving motion: ramp down first, never jump
        if after is State.OPERATION_ENABLED and before is not after:
            self._d = [self._p[0], self._p[0]]   # enable where the axis is
            self._missing = 0
        if before is State.FAULT and after is State.SWITCH_ON_DISABLED:
            self.fault_reason = Reason.NONE
            self.fault_cycle = None
            self.codec.reset_rx()
        if after is State.QUICK_STOP_ACTIVE and before is not after \
                and self.fault_reason == Reason.NONE:
            self.fault_reason = Reason.QUICK_STOP
            self.fault_cycle = self.cycle
        if after is State.SWITCH_ON_DISABLED and before is not after:
            self.codec.reset_rx()
        self.state = after
        if before is State.SWITCHED_ON and self.cw == cia402.ENABLE_OPERATION \
                and self.mode != cia402.MODE_CSP and after is State.SWITCHED_ON:
            self._fault(Reason.MODE)

    def _fault(self, reason: Reason) -> None:
        self._pending_fault = Reason.NONE
        if self.state in (State.FAULT_REACTION_ACTIVE, State.FAULT):
            return
        self.state = State.FAULT_REACTION_ACTIVE
        self.fault_reason = reason
        self.fault_cycle = self.cycle

    def _moving(self) -> bool:
        return abs(self._d[0] - self._d[1]) > 0 or abs(self._p[0] - self._p[1]) > 1e-9

    def _demand(self, sp: dict[str, int] | None) -> float:
        d1, d2 = self._d
        if self.state is State.OPERATION_ENABLED:
            if sp is not None:
                self._missing = 0
                x = float(sp["TargetPosition"])
                if abs(x - d1) > self._dv_max:
                    self._fault(Reason.V_MAX)
                elif abs(x - 2 * d1 + d2) > self._d2_max:
                    self._fault(Reason.A_MAX)
                else:
                    return x
            else:
                self._missing += 1
                self.stats.missing_setpoints += 1
                if self._missing >= self.cfg.watchdog_cycles:
                    self._fault(Reason.BUS_SILENT if self._own_clock else Reason.WATCHDOG)
                else:
                    return 2 * d1 - d2            # keep the velocity until the next setpoint
        if self.state in RAMPING:
            v = d1 - d2
            v_new = math.copysign(max(abs(v) - self._ramp_dv, 0.0), v)
            return d1 + v_new
        return d1

    def _move(self, demand: float) -> None:
        p1, p2 = self._p
        if self._alpha == 1.0:
            p = demand
        else:
            ff = self._ff if (self._ff is not None and self.state is State.OPERATION_ENABLED) \
                else 0.0
            p = p1 + self._alpha * (demand - p1) + (1.0 - self._alpha) * ff * self.cfg.period
        cpm, T = self.cfg.counts_per_m, self.cfg.period
        self.stepper.step((p - 2 * p1 + p2) / (T * T * cpm))
        self._d = [demand, self._d[0]]
        self._p = [p, p1]
        self.trace.append((self.cycle, self.state.value, p))
        if self.state in RAMPING and demand == self._d[1] and abs(p - demand) < 0.5 \
                and abs(p - p1) < 1e-6:
            self.state = cia402.ramp_done(self.state)

    # ---- frames out -----------------------------------------------------------------
    def _outputs(self) -> list[can.Message]:
        c = self.codec
        fe = self._d[0] - self._p[0]
        at_rest = self._d[0] == self._d[1] and abs(fe) < 0.5
        sw = cia402.statusword(self.state, target_reached=at_rest,
                               following=self.state is State.OPERATION_ENABLED)
        theta, eta = self.stepper.outputs()
        out = [c.encode(FEEDBACK, StatusWord=sw, PositionActual=round(self._p[0]),
                        FaultReason=int(self.fault_reason)),
               c.encode(SWING, Cycle=self.cycle & 0xFFFF, SwingAngle=theta),
               c.encode(SLOSH, FollowingError=round(fe), WallElevation=eta)]
        if self._diag_changed():
            out += self._diag()
        self.stats.frames_sent += len(out)
        return out

    def _diag_key(self) -> tuple[int, int, int]:
        return (min(self.stats.rejected, 0xFFFF), min(self.stats.lost, 0xFFFF),
                int(self.fault_reason))

    def _diag_changed(self) -> bool:
        return self._diag_key() != self._diag_sent

    def _diag(self) -> list[can.Message]:
        self._diag_sent = key = self._diag_key()
        fc = self.fault_cycle if self.fault_cycle is not None else 0xFFFF
        return [self.codec.encode(DIAG, Rejected=key[0], Lost=key[1], FaultReason=key[2],
                                  FaultCycle=fc & 0xFFFF)]

    def summary(self) -> dict[str, object]:
        theta, eta = self.stepper.outputs()
        return {"state": self.state.value, "cycles": self.stats.cycles,
                "position_counts": self.position, "fault_reason": self.fault_reason.name,
                "fault_cycle": self.fault_cycle, "frames_received": self.stats.frames_received,
                "frames_sent": self.stats.frames_sent, "frames_rejected": self.stats.rejected,
                "frames_lost": self.stats.lost, "rejected_by": dict(self.stats.rejected_by),
                "theta": theta, "eta": eta}


def run_drive(bus: can.BusABC, node: DriveNode, stop: threading.Event,
              sync_timeout: float = 0.1) -> None:
    """Serve ``node`` on ``bus`` until ``stop`` is set.

    SYNC clocks the drive.  If none arrives for ``sync_timeout`` s while the axis
    may move, the drive runs on its own clock at its period, so a silent bus
    still trips the watchdog and the ramp reaches rest.
    """
    period = node.cfg.period
    last_sync = time.monotonic()
    while not stop.is_set():
        own = node.needs_clock() and time.monotonic() - last_sync > sync_timeout
        frame = bus.recv(timeout=period if own else min(sync_timeout, 0.05))
        out: list[can.Message] = []
        if frame is not None:
            before = node.stats.cycles
            out = node.receive(frame)
            if node.stats.cycles != before and not node._own_clock:
                last_sync = time.monotonic()
        elif own:
            out = node.own_cycle()
        for m in out:
            send_retrying(bus, m)


def send_retrying(bus: can.BusABC, msg: can.Message, attempts: int = 50) -> None:
    """Send, retrying briefly when the interface's transmit queue is full (ENOBUFS)."""
    for i in range(attempts):
        try:
            bus.send(msg)
            return
        except can.CanOperationError:
            if i == attempts - 1:
                raise
            time.sleep(0.0005)
