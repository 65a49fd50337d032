"""The drive's axis: CiA 402 state machine, cyclic synchronous position motion, the crane.

:class:`Axis` is pure: one call of :meth:`Axis.cycle` is one drive period
(virtual time: the crane is stepped by exactly one period whatever the host's
timing), with the controlword, mode and target the communication layer
(:mod:`msic_hil.drive.node`, CANopen) applied at that SYNC.  It knows nothing of frames.

Faults (a target beyond the drive's v_max / a_max, ``watchdog_cycles`` cycles
without a setpoint, a communication fault the drive reports with
:meth:`Axis.fault`) start the fault reaction: the quick-stop ramp at the quick
stop deceleration (0x6085) from the axis' present velocity to rest, then the
fault state.  Target checks allow for the counts' rounding and no more: 1
count of velocity, and the windowed second differences of
:mod:`msic_hil.protocol.accel_guard` for the acceleration.

The state machine does not need a cycle: :meth:`Axis.control` takes a controlword
between cycles (no motion, the crane not stepped), and an axis enabled at rest holds
without a clock (:meth:`Axis.needs_clock`).

Every stop (quick stop, fault reaction) decelerates within the drive's own
``[stop_decel_min, a_max]``, whatever a master wrote: a stop from any velocity
the axis takes ends within :meth:`Axis.stop_cycles_bound` cycles (v_max /
stop_decel_min, the watchdog's cycles and the position loop's settling).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from msic.errors import BusError, InputError, check_positive
from msic_hil.protocol import cia402
from msic_hil.protocol.accel_guard import AccelGuard
from msic_hil.protocol.cia402 import RAMPING, State
from msic_hil.protocol.reasons import Reason
from msic_hil.sim.plant_stepper import ModalPlant, PlantStepper

__all__ = ["REST_STEP", "STOP_DECEL_FRACTION", "STOP_MARGIN_CYCLES", "Axis", "DriveConfig"]

STOP_DECEL_FRACTION = 0.5
"""The default minimum stop deceleration, a fraction of a_max: a stop from v_max takes at most
2 v_max / a_max (0.8 s at the defaults, 0.16 m)."""
STOP_MARGIN_CYCLES = 2
"""Cycles a stop's bound adds to the ramp: the one that sees the axis at rest, and one spare."""
REST_STEP = 1e-6
"""Counts per cycle under which the actual position is taken as still (the end of a ramp)."""


@dataclass(frozen=True)
class DriveConfig:
    """The drive's own configuration: its limits are never taken from a table or a master.

    Raises
    ------
    InputError
        A rate, scale, limit or bandwidth not positive, or watchdog cycles not 1..255.
    BusError
        A node ID not 1..127.
    """

    node: int = 1
    rate: float = 1000.0
    """Drive cycle rate (Hz) at power-on (0x60C2): one SYNC is one period of virtual time."""
    counts_per_m: float = 1e6
    a_max: float = 1.0
    v_max: float = 0.4
    watchdog_cycles: int = 3
    bandwidth: float | None = None
    """Position-loop bandwidth (rad/s); None: ideal following."""
    start_counts: int = 0
    sensor_noise: tuple[float, float] = (0.0, 0.0)
    """Std of the swing-angle (rad) and wall-elevation (m) sensors' white noise."""
    noise_seed: int = 0
    stop_decel_min: float | None = None
    """The drive's minimum stop deceleration, m/s^2 (0x2013: the floor of 0x6085 and of every
    stop ramp); None: ``a_max * STOP_DECEL_FRACTION``."""

    def __post_init__(self) -> None:
        for name in ("rate", "counts_per_m", "a_max", "v_max"):
            check_positive(name, getattr(self, name))
        if self.stop_decel_min is not None:
            check_positive("stop_decel_min", self.stop_decel_min, "m/s^2")
            if self.stop_decel_min > self.a_max:
                raise InputError("stop_decel_min", self.stop_decel_min,
                                 f"m/s^2 in (0, a_max = {self.a_max:g}]: the quick-stop "
                                 "deceleration's floor, at most its ceiling")
        noise = tuple(self.sensor_noise)
        if len(noise) != 2 or not all(math.isfinite(x) and x >= 0 for x in noise):
            raise InputError("sensor_noise", list(noise), "two standard deviations >= 0: "
                             "swing angle (rad), wall elevation (m)")
        if self.bandwidth is not None:
            check_positive("bandwidth", self.bandwidth, "rad/s")
        if not isinstance(self.watchdog_cycles, int) or not 1 <= self.watchdog_cycles <= 255:
            raise InputError("watchdog_cycles", self.watchdog_cycles, "an integer 1..255")
        if not isinstance(self.node, int) or not 1 <= self.node <= 127:
            raise BusError("node", self.node, "a CANopen node ID 1..127")

    @property
    def period(self) -> float:
        return 1.0 / self.rate

    @property
    def a_max_counts(self) -> int:
        """a_max in counts/s^2 (0x2010, the ceiling of 0x6085)."""
        return int(math.floor(self.a_max * self.counts_per_m))

    @property
    def v_max_counts(self) -> int:
        return int(math.floor(self.v_max * self.counts_per_m))

    @property
    def decel_min(self) -> float:
        """The minimum stop deceleration in force, m/s^2."""
        return self.a_max * STOP_DECEL_FRACTION if self.stop_decel_min is None \
            else float(self.stop_decel_min)

    @property
    def stop_decel_min_counts(self) -> int:
        """decel_min in whole counts/s^2, rounded up (0x2013, the floor of 0x6085)."""
        x = self.decel_min * self.counts_per_m
        n = round(x) if abs(x - round(x)) < 1e-6 else math.ceil(x)   # 0.3 * 1e6 is 300000
        return max(1, min(int(n), self.a_max_counts))


class Axis:
    """One axis: ``cycle(cw, mode, target)`` per SYNC; ``trace`` records every cycle run."""

    def __init__(self, cfg: DriveConfig, plant: ModalPlant) -> None:
        self.cfg = cfg
        self.plant = plant
        self.state = State.NOT_READY_TO_SWITCH_ON
        self.cw = 0
        self._prev_cw = 0
        self.mode = 0
        x0 = float(cfg.start_counts)
        self._d = [x0, x0]       # demand at the last two cycles (counts)
        self._p = [x0, x0]       # actual position at the last two cycles (counts)
        self._missing = 0
        self.missing_setpoints = 0
        self._pending_fault = Reason.NONE
        self._pending_quick = False
        self.fault_reason = Reason.NONE
        self.fault_cycle: int | None = None
        self.cycles = 0
        self._cycle = -1
        self._held = False
        self.quick_stop_option = 2
        self.following_window: float | None = None
        self.trace: list[tuple[int, str, float]] = []
        """(cycle, state, actual position in counts) of every cycle run."""
        self.on_fault: list[Callable[[Reason], None]] = []
        """Called with the Reason when a fault reaction starts (the EMCY producer)."""
        self.set_period(cfg.period, cfg.a_max * cfg.counts_per_m)

    def set_period(self, period: float, quick_stop_decel: float) -> None:
        """The interpolation period (0x60C2) and the quick-stop ramp (0x6085, counts/s^2)."""
        cpm, T = self.cfg.counts_per_m, period
        self.period = T
        self.stepper = PlantStepper(self.plant, T)
        self._dv_max = self.cfg.v_max * T * cpm + 1.0
        self._guard = AccelGuard(self.cfg.a_max * T * T * cpm)
        self._guard.reset(self._d[0])
        self.set_quick_stop_decel(quick_stop_decel)
        self._alpha = 1.0 if self.cfg.bandwidth is None else \
            -math.expm1(-self.cfg.bandwidth * T)

    def set_quick_stop_decel(self, counts_per_s2: float) -> None:
        """The stop ramps' deceleration (0x6085, counts/s^2), within the drive's own range.

        The SDO server refuses a value outside it; this bound holds for any caller.
        """
        self.stop_decel = self._decel_within(counts_per_s2)
        self._ramp_dv = self.stop_decel * self.period * self.period

    def _decel_within(self, counts_per_s2: float) -> float:
        lo, hi = self.cfg.stop_decel_min_counts, self.cfg.a_max * self.cfg.counts_per_m
        return min(max(float(counts_per_s2), float(lo)), hi)

    def stop_cycles_bound(self, decel: float | None = None) -> int:
        """Cycles within which any stop ends at rest, counted from the last cycle the axis
        followed its master (the watchdog's cycles included).

        From the fastest demand the axis takes (v_max plus a count a cycle) the ramp needs
        ``ceil(v / (decel T^2))`` cycles; a position loop of finite bandwidth then settles
        until its step is under :data:`REST_STEP` (its lag is at most ``2 v / alpha``), and
        :data:`STOP_MARGIN_CYCLES` are added.

        Parameters
        ----------
        decel : float, optional
            Deceleration, counts/s^2 (taken within the drive's range) [the present 0x6085;
            the drive's minimum gives the bound whatever a master writes].

        Returns
        -------
        int
            Drive cycles (SYNC periods, or periods of the drive's own tick).
        """
        d = self.stop_decel if decel is None else self._decel_within(decel)
        v = self._dv_max
        ramp = math.ceil(v / (d * self.period * self.period) - 1e-9)
        settle = 0
        if self._alpha < 1.0:
            lag = 2.0 * v / self._alpha
            settle = math.ceil(math.log(max(self._alpha * lag / REST_STEP, 2.0 * lag))
                               / -math.log1p(-self._alpha))
        return self.cfg.watchdog_cycles + ramp + settle + STOP_MARGIN_CYCLES

    # ---- state ----------------------------------------------------------------------
    @property
    def position(self) -> float:
        return self._p[0]

    @property
    def velocity(self) -> float:
        """Counts per second over the last period."""
        return (self._p[0] - self._p[1]) / self.period

    @property
    def following_error(self) -> float:
        return self._d[0] - self._p[0]

    @property
    def demand(self) -> float:
        """The position demand of the last cycle, counts."""
        return self._d[0]

    @property
    def at_rest(self) -> bool:
        return self._d[0] == self._d[1] and abs(self.following_error) < 0.5

    @property
    def holding(self) -> bool:
        """In quick stop active at rest under option 6: left by enable operation
        (transition 16) or disable voltage."""
        return self.state is State.QUICK_STOP_ACTIVE and self._held

    def statusword(self) -> int:
        return cia402.statusword(self.state, target_reached=self.at_rest,
                                 following=self.state is State.OPERATION_ENABLED)

    def outputs(self) -> tuple[float, float]:
        """Swing angle (rad) and wall elevation (m) now."""
        return self.stepper.outputs()

    def needs_clock(self) -> bool:
        """True while the axis moves, ramps or has a fault to react to: a silent bus must
        not freeze it.  Enabled at rest it holds where it is without a clock (a master that
        commissions by SDO alone sends no SYNC), and the first SYNC takes it on."""
        return self._pending_fault != Reason.NONE or self.state in RAMPING or \
            (self.state is State.OPERATION_ENABLED and self._moving())

    @property
    def stopping(self) -> bool:
        """On a stop ramp (quick stop or fault reaction, not yet at rest)."""
        return self.state is State.FAULT_REACTION_ACTIVE or \
            (self.state is State.QUICK_STOP_ACTIVE and not self._held)

    def enabled(self) -> bool:
        return self.state in (State.READY_TO_SWITCH_ON, State.SWITCHED_ON,
                              State.OPERATION_ENABLED) or self.state in RAMPING

    def fault(self, reason: Reason, quick_stop: bool = False) -> None:
        """A fault seen outside the cycle (communication): reacted to at the next cycle,
        by the fault reaction, or by a quick stop (0x6007 = 3)."""
        if self._pending_fault == Reason.NONE:
            self._pending_fault = reason
            self._pending_quick = quick_stop

    # ---- one period -----------------------------------------------------------------
    def cycle(self, cycle: int, controlword: int, mode: int, target: float | None,
              velocity_offset: float | None = None, own_clock: bool = False) -> None:
        """One period: apply ``controlword``/``mode``; follow ``target`` (None: no setpoint
        arrived for this cycle)."""
        self.cycles += 1
        self._cycle = cycle
        self._prev_cw, self.cw, self.mode = self.cw, int(controlword), int(mode)
        self._transition()
        self._react()
        demand = self._demand(target, own_clock)
        self._move(demand, velocity_offset)

    def control(self, controlword: int, mode: int) -> None:
        """The state machine alone, between cycles: no motion, the crane not stepped.

        The drive runs it when a controlword or mode is taken outside a SYNC (an SDO write,
        before the server answers; an event-driven RPDO) and at boot, so it answers a
        master that sends no SYNC at all; the next cycle finds the transition made (the
        same controlword makes none twice, the fault-reset edge is seen once).

        Parameters
        ----------
        controlword : int
            0x6040 as taken now.
        mode : int
            0x6060 as taken now.
        """
        self._prev_cw, self.cw, self.mode = self.cw, int(controlword), int(mode)
        self._transition()
        self._react()

    def _react(self) -> None:
        """A fault seen outside the cycle: the fault reaction, or a quick stop (0x6007 = 3)."""
        if self._pending_fault != Reason.NONE and self.enabled():
            if self._pending_quick and self.state is State.OPERATION_ENABLED:
                self.state = State.QUICK_STOP_ACTIVE
                self.fault_reason, self.fault_cycle = self._pending_fault, self._cycle
                for f in self.on_fault:
                    f(self._pending_fault)
            else:
                self._fault(self._pending_fault)
        self._pending_fault = Reason.NONE

    def _transition(self) -> None:
        before = self.state
        holding = before is State.QUICK_STOP_ACTIVE and self._held
        after = cia402.transition(before, self.cw, self._prev_cw, self.mode, holding)
        self._held = holding and after is before
        if before is State.OPERATION_ENABLED and after is not before and self._moving():
            after = State.QUICK_STOP_ACTIVE      # leaving motion: ramp down first, never jump
        if after is State.OPERATION_ENABLED and before is not after:
            self._d = [self._p[0], self._p[0]]   # enable where the axis is
            self._guard.reset(self._p[0])
            self._missing = 0
        if before is State.FAULT and after is State.SWITCH_ON_DISABLED:
            self.fault_reason = Reason.NONE
            self.fault_cycle = None
        if after is State.QUICK_STOP_ACTIVE and before is not after \
                and self.fault_reason == Reason.NONE:
            self.fault_reason = Reason.QUICK_STOP
            self.fault_cycle = self._cycle
        if after is State.OPERATION_ENABLED and before is State.QUICK_STOP_ACTIVE:
            self.fault_reason = Reason.NONE
            self.fault_cycle = None
        self.state = after
        if before is State.SWITCHED_ON and cia402.command_of(self.cw) == "enable operation" \
                and self.mode not in cia402.MOTION_MODES and after is State.SWITCHED_ON:
            self._fault(Reason.MODE)

    def _fault(self, reason: Reason) -> None:
        if self.state in (State.FAULT_REACTION_ACTIVE, State.FAULT):
            return
        self.state = State.FAULT_REACTION_ACTIVE
        self.fault_reason = reason
        self.fault_cycle = self._cycle
        for f in self.on_fault:
            f(reason)

    def _moving(self) -> bool:
        return abs(self._d[0] - self._d[1]) > 0 or abs(self._p[0] - self._p[1]) > 1e-9

    def _demand(self, target: float | None, own_clock: bool) -> float:
        d1, d2 = self._d
        if self.state is State.OPERATION_ENABLED:
            if target is not None:
                self._missing = 0
                x = float(target)
                if abs(x - d1) > self._dv_max:
                    self._fault(Reason.V_MAX)
                elif not self._guard.admits(x):
                    self._fault(Reason.A_MAX)
                else:
                    self._guard.push(x)
                    return x
            else:
                self._missing += 1
                self.missing_setpoints += 1
                if self._missing >= self.cfg.watchdog_cycles:
                    self._fault(Reason.BUS_SILENT if own_clock else Reason.WATCHDOG)
                else:
                    self._guard.push(2 * d1 - d2)
                    return 2 * d1 - d2            # keep the velocity until the next setpoint
        if self.state in RAMPING:
            v = d1 - d2
            v_new = math.copysign(max(abs(v) - self._ramp_dv, 0.0), v)
            return d1 + v_new
        return d1

    def _move(self, demand: float, velocity_offset: float | None) -> None:
        p1, p2 = self._p
        if self._alpha == 1.0:
            p = demand
        else:
            ff = velocity_offset if (velocity_offset is not None
                                     and self.state is State.OPERATION_ENABLED) else 0.0
            if abs(ff) * self.period > self._dv_max:   # beyond v_max: no demand's
                self._fault(Reason.V_MAX)
                ff = 0.0
            p = p1 + self._alpha * (demand - p1) + (1.0 - self._alpha) * ff * self.period
        cpm, T = self.cfg.counts_per_m, self.period
        self.stepper.step((p - 2 * p1 + p2) / (T * T * cpm))
        self._d = [demand, self._d[0]]
        self._p = [p, p1]
        self.trace.append((self._cycle, self.state.value, p))
        if self.state is State.OPERATION_ENABLED and self.following_window is not None \
                and abs(demand - p) > self.following_window:
            self._fault(Reason.FOLLOWING_ERROR)
        if self.state in RAMPING and demand == self._d[1] and abs(p - demand) < 0.5 \
                and abs(p - p1) < REST_STEP:
            self.state = cia402.ramp_done(self.state, self.quick_stop_option)
            self._held = self.state is State.QUICK_STOP_ACTIVE
