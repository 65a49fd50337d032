"""The bridge: a CANopen master that streams a table's targets to a CiA 402 drive in CSP
(or interpolated position mode, IP, on a drive that lacks CSP or when asked).

Set-up (:mod:`msic_hil.master.commission.link`, canopen's client): boot, identity, PDOs, CSP, NMT
start.  Then every cycle n one RPDO (controlword, target) goes out before
SYNC n, which the drive applies (CiA 301 synchronous RPDO), and the drive's
TPDOs of that SYNC come back (:mod:`msic_hil.master.stream.feedback`).  Where SYNC comes from is
a choice (``SYNC_SOURCES``):

- ``bridge``: the bridge sends SYNC n right after RPDO n at the absolute
  deadline ``t0 + n T`` (no drift; a cycle late by up to half a period goes out
  at once and is counted; one later waits for the next slot, the periods between
  skipped and counted: never SYNCs back to back).  Any bus; with ``speedup``
  inf, as fast as flow control allows (tests: the drive steps in virtual time).
- ``kernel``: SYNC is a periodic task of the bus (python-can
  ``send_periodic``: on SocketCAN the kernel's broadcast manager), so its
  period does not depend on this process; the bridge sends RPDO n once it has
  seen SYNC n-1 and the drive's TPDO answering it, counts an RPDO sent after
  SYNC n was due as a missed deadline, and skips a target whose SYNC has
  already gone by (the drive bridges that cycle): a target is never applied
  a cycle late.

Stream: the drive to operation enabled (and following its target: statusword bit 12,
waited for within the handshake timeout; in IP controlword bit 4, enable ip mode, is set
first and bit 12 is ip mode active), ticks 0..K of the table, the final
target held for the settle window (S ticks) in which the residual is measured,
(IP: bit 4 cleared) disable.  On a drive fault, a heartbeat or NMT change, a signal (SIGINT,
SIGTERM, SIGHUP: :mod:`msic_hil.master.stream.stopping`) or an exception it quick-stops the
drive until it is at rest, disables it and reports the last tick streamed; a
stop that does not reach rest within the time the drive's own limits give
(0x6085, 0x2010, 0x2014, read before it moves) is escalated (disable voltage)
and named (``stop_failed``); the caller closes the log.  A run stopped before
operation was enabled is ``refused``: nothing moved.
"""

from __future__ import annotations

import gc
import threading
import time
from collections.abc import Callable
from contextlib import ExitStack

import can
import numpy as np
from canopen.sdo.exceptions import SdoError

from msic.errors import check_choice
from msic_hil.master.commission.link import DriveLink, LinkError, LinkOptions, eds_mode
from msic_hil.master.commission.options import SYNC_SOURCES, BridgeOptions
from msic_hil.master.commission.table import StreamTable
from msic_hil.master.stream.cyclic import Cyclic
from msic_hil.master.stream.stopping import (
    StopLimits,
    StopNotFinished,
    confirm_rest_by_sdo,
    escalate,
    read_stop_limits,
    stop_to_rest,
)
from msic_hil.master.stream.stops import (
    Interrupt,
    Refused,
    StopReason,
    StreamStopped,
    describe_signal,
    stop_signals,
)
from msic_hil.master.summary.report import Summary
from msic_hil.master.summary.summarize import summarize
from msic_hil.protocol import cia402
from msic_hil.protocol import od as O
from msic_hil.protocol.cia402 import State
from msic_hil.sim.plant_stepper import ModalPlant

CW_ENABLE_IP = 1 << 4
"""Controlword bit 4 in interpolated position mode: enable ip mode (CiA 402)."""


class Bridge(Cyclic):
    """Streams ``table`` over ``bus`` to the drive ``options.node`` described by ``od``."""

    def __init__(self, bus: can.BusABC, table: StreamTable, plant: ModalPlant | None = None,
                 options: BridgeOptions | None = None,
                 logger: can.Listener | None = None,
                 on_cycle: Callable[[int], None] | None = None,
                 clock: Callable[[], float] = time.perf_counter,
                 interrupt: threading.Event | None = None,
                 od: object | None = None, sync_bus: can.BusABC | None = None) -> None:
        self.opt = opt = options or BridgeOptions()
        check_choice("sync", opt.sync, SYNC_SOURCES, shown=repr(opt.sync))
        self.table, self.plant = table, plant
        self.od = od if od is not None else O.load_od(opt.node)
        eds_mode(self.od, opt.drive_mode)   # type: ignore[arg-type]
        O.check_objects(self.od)   # type: ignore[arg-type]
        self.link = DriveLink(bus, self.od, LinkOptions(  # type: ignore[arg-type]
            node=opt.node, master_id=opt.master_id, heartbeat_timeout_s=opt.heartbeat_timeout_s,
            response_timeout_s=opt.handshake_timeout_s, velocity_ff=opt.velocity_ff,
            sensor_objects=opt.sensor_objects, drive_mode=opt.drive_mode),
            on_frame=lambda msg, sent: self.take_frame(msg, sent))
        self._own_interrupt = interrupt is None
        Cyclic.__init__(self, bus, self.link, opt, table.period, logger, clock, interrupt)
        self.on_cycle = on_cycle
        self.sync_bus = sync_bus or bus
        self._sync_task: can.broadcastmanager.CyclicSendTaskABC | None = None
        self._started = False
        self.stream_cycle0: int | None = None
        self.offset = 0
        self.settle_ticks = self._settle_ticks()
        self.last_tick_sent: int | None = None
        self.figures: dict[int, int | None] = {}
        rate = table.rate
        c = table.position_counts
        self.peak_velocity = float(np.abs(np.diff(c)).max(initial=0)) * rate
        """The table's peak velocity, counts/s: a stop is budgeted from at least this."""
        self.stop_limits = StopLimits(
            max(float(np.abs(np.diff(c, 2)).max(initial=0)) * rate * rate, 1.0),
            "the table's peak acceleration (not read from the drive yet)", rate)
        self.stop_failure: str | None = None
        self.stop_kind: StopReason | None = None
        """What ended the run early (None: it ran to the end, or has not run)."""
        """Why the stop did not reach rest (None: it did, or no stop was needed)."""
        self.refused = False
        self.refusal: tuple[str, object] = ("node", opt.node)
        """What a refusal names: its parameter and value (``table``, ``eds``: the CLI's)."""
        self._enabling = False

    @property
    def running_cw(self) -> int:
        """The controlword while streaming: enable operation (IP: and enable ip mode)."""
        return cia402.ENABLE_OPERATION | (CW_ENABLE_IP if self.link.mode == "ip" else 0)

    # ---- phases --------------------------------------------------------------------
    def _settle_ticks(self) -> int:
        s = self.opt.settle_s
        if s is None:
            w = self.plant.freqs.min() if self.plant is not None else None
            s = 2 * np.pi / w if w else 1.0
        return max(int(np.ceil(s * self.table.rate)), 1)

    def start(self) -> None:
        """Boot and configure the drive by SDO, start it (NMT) and the SYNC."""
        link = self.link
        link.check_mappings()           # the EDS's word, before a frame is sent
        with link.reading():
            link.boot()
            link.check_identity()
            self.fb.ours = link.ours
            link.check_table(self.table, self.opt.counts_per_m, self.opt.feed)
            self.stop_limits = read_stop_limits(link, self.table.position_counts,
                                                self.table.rate)
            self._check_stop_limits()
            link.configure(self.table.rate, self.wall_period if np.isfinite(self.wall_period)
                           else self.period)
            for index in (O.MISSED_RPDOS, O.REJECTED_FRAMES):
                self.figures[-index] = link.read_optional(index)
            link.start()
        # what the drive said of its NMT state before this start (even a previous run's
        # heartbeat still queued) is not a change of it
        self.fb.operational, self.fb.nmt_state = False, None
        self._started = True
        if self.opt.sync == "kernel":
            self._sync_task = self.sync_bus.send_periodic(link.sync_message(),
                                                          self.wall_period)

    def _check_stop_limits(self) -> None:
        """Refuse a drive whose stop from the table's peak velocity would take longer than
        ``max_stop_s``: another master may have lowered 0x6085, and it survives a reset."""
        lim, v = self.stop_limits, self.peak_velocity
        ramp = v / lim.decel if lim.decel > 0 else float("inf")
        node = self.opt.node
        if ramp > self.opt.max_stop_s:
            raise LinkError(node, f"drive {node}'s quick stop ({lim.source}) would take "
                            f"{ramp:.3g} s from the table's peak velocity {v:.0f} counts/s; "
                            f"the bridge streams only to a drive that stops within "
                            f"{self.opt.max_stop_s:g} s (set 0x6085 back with the vendor's "
                            "tool)", parameter="node", value=node)
        if lim.bound_s is not None and lim.bound_s > self.opt.max_stop_s:
            raise LinkError(node, f"drive {node} says a stop may take {lim.bound_s:.3g} s "
                            f"(0x2014); the bridge streams only to a drive that stops within "
                            f"{self.opt.max_stop_s:g} s", parameter="node", value=node)

    def enable(self) -> None:
        """Take the drive to operation enabled, from wherever it is."""
        self.until(tuple(State), cia402.DISABLE_VOLTAGE, "any state (no feedback)")
        if self.fb.state in (State.FAULT, State.FAULT_REACTION_ACTIVE):
            reason = self.fb.fault_label
            if not self.opt.reset_fault:
                raise Refused(f"drive {self.opt.node} is in fault ({reason}); it refuses "
                              "to stream until reset (--reset-fault)", "node", self.opt.node)
            self.until((State.FAULT,), cia402.DISABLE_VOLTAGE, "fault (end of reaction)")
            self.until((State.SWITCH_ON_DISABLED,), cia402.FAULT_RESET, "switch on disabled")
        elif self.fb.state is not State.SWITCH_ON_DISABLED:
            self.until((State.SWITCH_ON_DISABLED,), cia402.DISABLE_VOLTAGE,
                        "switch on disabled")
        start = int(self.table.position_counts[0])
        here = self.hold_target()
        if self.opt.relative:
            self.offset = here - start
        elif here != start:
            raise Refused(f"drive {self.opt.node} is at {here} counts, the table starts "
                          f"at {start} (move it there, or use --relative)", "node",
                          self.opt.node)
        self.until((State.READY_TO_SWITCH_ON,), cia402.SHUTDOWN, "ready to switch on")
        self.until((State.SWITCHED_ON,), cia402.SWITCH_ON, "switched on")
        self._enabling = True           # from here on the drive may move
        self.until((State.OPERATION_ENABLED,), cia402.ENABLE_OPERATION, "operation enabled")
        self.await_following()

    def end_ip(self) -> None:
        """IP: clear controlword bit 4 (the drive stops interpolating and holds) before the
        drive is disabled; bit 12 dropping is waited for, bounded, not required."""
        if self.link.mode != "ip":
            return
        end = time.monotonic() + self.opt.handshake_timeout_s
        self.cycle(cia402.ENABLE_OPERATION, self.hold_target())
        while (self.fb.statusword or 0) & cia402.SW_FOLLOWS_COMMAND \
                and time.monotonic() < end and self.fb.state is State.OPERATION_ENABLED:
            self.check_nmt()
            self.cycle(cia402.ENABLE_OPERATION, self.hold_target())

    def await_following(self) -> None:
        """Hold the position until statusword bit 12 says the drive follows its targets
        (CSP: 0 = target position ignored; a drive may take a while after enabling), within
        the handshake timeout: a target it ignored would be a step once it follows.  In IP
        the hold goes out with bit 4 set (enable ip mode) and bit 12 is ip mode active.

        Raises
        ------
        StreamStopped
            Not set in time (the stop path then runs: the drive is enabled).
        """
        end = time.monotonic() + self.opt.handshake_timeout_s
        while not (self.fb.statusword or 0) & cia402.SW_FOLLOWS_COMMAND:
            self.check_enabled()
            if time.monotonic() > end:
                raise StreamStopped(f"drive {self.opt.node} still ignores its target "
                                    f"(statusword bit 12 clear) {self.opt.handshake_timeout_s:g}"
                                    " s after operation enabled", StopReason.TIMEOUT)
            self.cycle(self.running_cw, self.hold_target())

    def stream(self) -> None:
        counts = self.table.position_counts + self.offset
        K, S = self.table.ticks_total, self.settle_ticks
        ff = np.diff(counts, prepend=counts[0]) * self.table.rate if self.opt.velocity_ff \
            else None
        self.stream_cycle0 = self.n
        self.open_window()
        for k in range(K + S + 1):
            if self.on_cycle is not None:
                self.on_cycle(k)
            self.check_enabled()
            i = min(k, K)
            self.cycle(self.running_cw, int(counts[i]),
                       None if ff is None else float(ff[i]) if k <= K else 0.0)
            self.last_tick_sent = k
        self.close_window()
        self.wait_feedback(self.n - 1, self.opt.feedback_timeout_s)
        self.counting = False

    def check_enabled(self) -> None:
        """StreamStopped unless the drive is still NMT operational and operation enabled."""
        self.check_nmt()
        st = self.fb.state
        if st is not State.OPERATION_ENABLED:
            reason = self.fb.fault_label
            raise StreamStopped(f"drive left operation enabled ({st.value if st else '?'}, "
                                f"reason {reason})", StopReason.LEFT_ENABLED)

    def stop_drive(self, faulted: bool) -> None:
        """Quick stop to rest, then disable (a faulted drive stays in fault).

        Raises
        ------
        StopNotFinished
            Not at rest within the drive cycles its limits give.
        """
        self.counting = False
        if self.fb.left_operational:
            confirm_rest_by_sdo(self)     # no PDOs: SYNC and SDO only
            return
        if faulted or self.fb.state in (State.FAULT_REACTION_ACTIVE, State.FAULT):
            stop_to_rest(self, cia402.QUICK_STOP, (State.FAULT, State.SWITCH_ON_DISABLED),
                         "rest after the fault reaction")
            return
        stop_to_rest(self, cia402.QUICK_STOP, (State.SWITCH_ON_DISABLED, State.FAULT),
                     "rest after quick stop")
        self.disable()

    def disable(self) -> None:
        """Disable voltage (at least one cycle, so the command is on the bus and in the log)."""
        self.until((State.SWITCH_ON_DISABLED, State.FAULT), cia402.DISABLE_VOLTAGE,
                    "switch on disabled", min_cycles=1)

    # ---- the whole run -------------------------------------------------------------
    def run(self) -> Summary:
        cpu0, wall0 = time.thread_time(), time.perf_counter()
        stop_reason: str | None = None
        # a cyclic-GC pass over the run's many frames stalls the schedule by tens of ms;
        # frames make no reference cycles, so collection waits until the end
        gc_on = gc.isenabled()
        gc.disable()
        signals = ExitStack()
        if self._own_interrupt and isinstance(self.interrupt, Interrupt):
            signals.enter_context(stop_signals(self.interrupt))   # the caller's, if it gave one
        try:
            self.start()
            self.enable()
            self.stream()
            self.end_ip()
            self.disable()
        except (KeyboardInterrupt, StreamStopped, LinkError, can.CanError, OSError,
                SdoError) as exc:
            stop_reason, self.stop_kind = self._describe(exc), stop_kind(exc)
            if not self._enabling and not isinstance(exc, KeyboardInterrupt):
                self.refused = True
                self.refusal = (getattr(exc, "parameter", "node"),
                                getattr(exc, "value", self.opt.node))
            if self._started:
                self._safe_stop(stop_kind(exc) is StopReason.LEFT_ENABLED)
        except BaseException as exc:
            stop_reason, self.stop_kind = self._describe(exc), stop_kind(exc)
            if self._started:
                self._safe_stop(False)
            raise
        finally:
            self.counting = False
            signals.close()
            if gc_on:
                gc.enable()
        cpu, wall = time.thread_time() - cpu0, time.perf_counter() - wall0
        self._finish()
        s = self.summary(stop_reason)     # post-processing (bus load, prediction) not counted
        s.cpu_s, s.wall_s = cpu, wall
        return s

    def _safe_stop(self, faulted: bool) -> None:
        """Every stop path: repeated until the drive is at rest, whatever else fails; a stop
        past the drive's own time, or never confirmed, is escalated and kept in
        ``stop_failure``.  No signal cuts it short."""
        self.stopping = True
        self.interrupt.clear()
        if self.counting:
            self.close_window()     # the bus load of the part streamed
        why = "no attempt"
        try:
            for _ in range(3):
                try:
                    self.stop_drive(faulted)
                    return
                except StopNotFinished as exc:
                    self.stop_failure = exc.reason if self.fb.left_operational \
                        else f"{exc.reason}; {escalate(self)}"
                    return
                except (StreamStopped, LinkError, can.CanError, OSError, SdoError) as exc:
                    why = self._describe(exc)
                    faulted = faulted or self.fb.state in (State.FAULT_REACTION_ACTIVE,
                                                           State.FAULT)
            self.stop_failure = f"drive {self.opt.node}'s rest was never confirmed ({why}); " \
                + escalate(self)
        finally:
            self.stopping = False

    def _finish(self) -> None:
        """Collect late feedback, read the drive's counters, release the bus tasks."""
        try:
            if self.n > 0 and not self.fb.left_operational:
                self.wait_feedback(self.n - 1, self.opt.feedback_timeout_s)
        except (StreamStopped, can.CanError, OSError, KeyboardInterrupt):
            pass
        if self._sync_task is not None:
            self._sync_task.stop()
        if self._started:
            try:
                with self.link.reading():
                    for index in (O.MISSED_RPDOS, O.REJECTED_FRAMES, O.FOLLOWING_ERROR,
                                  O.VELOCITY_ACTUAL):
                        self.figures[index] = self.link.read_optional(index)
                    self.link.stop_monitoring()
            except (can.CanError, OSError):
                pass
        self.link.close()

    def summary(self, stop_reason: str | None = None) -> Summary:
        """The run's summary (:func:`~msic_hil.master.summary.summarize.summarize`).

        Parameters
        ----------
        stop_reason : str, optional
            Why the stream stopped early (None: it ran to the end).

        Returns
        -------
        Summary
            Every field of the JSON contract, and ``stop_kind``.
        """
        return summarize(self, stop_reason)

    def _describe(self, exc: BaseException) -> str:
        if isinstance(exc, KeyboardInterrupt):
            return f"interrupted ({describe_signal(getattr(self.interrupt, 'signum', None))})"
        if isinstance(exc, StreamStopped):
            return exc.reason
        if isinstance(exc, LinkError):
            return str(exc)
        if isinstance(exc, SdoError):
            return f"drive {self.opt.node}: SDO {type(exc).__name__}: {exc}"
        return f"{type(exc).__name__}: {exc}"


def stop_kind(exc: BaseException) -> StopReason:
    """What kind of stop an exception that ended a run is.

    Parameters
    ----------
    exc : BaseException
        What :meth:`Bridge.run` caught.

    Returns
    -------
    StopReason
        A :class:`StreamStopped`'s own kind; else by the exception's type.
    """
    if isinstance(exc, KeyboardInterrupt):
        return StopReason.INTERRUPTED
    if isinstance(exc, StreamStopped):
        return exc.kind
    if isinstance(exc, LinkError):
        return StopReason.LINK
    if isinstance(exc, SdoError):
        return StopReason.SDO
    if isinstance(exc, (can.CanError, OSError)):
        return StopReason.BUS
    return StopReason.ERROR


__all__ = ["CW_ENABLE_IP", "Bridge", "stop_kind"]
