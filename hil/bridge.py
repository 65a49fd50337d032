"""The bridge: enable a CiA 402 drive, stream a table's targets one per tick, summarize.

Every cycle n the bridge sends SETPOINT (controlword, target) then SYNC(n) at
the absolute deadline ``t0 + n T`` (no drift; a late cycle is sent at once
and counted, never skipped), and collects the drive's FEEDBACK / SWING /
SLOSH / DIAG frames while it waits for the next deadline.  It never runs more
than ``max_lead`` cycles ahead of the feedback (a slow drive or host slows the
stream instead of overflowing receive queues).

Stream: ticks 0..K of the table, then the final target held for the settle
window (S ticks) in which the residual is measured.  On a drive fault,
Ctrl-C or an exception it sends quick stop until the drive is at rest,
disables it and reports the last tick streamed; the caller closes the log.
"""

from __future__ import annotations

import gc
import signal
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import can
import numpy as np

from . import cia402
from .busload import bus_load
from .cia402 import State
from .drive import Reason, send_retrying
from .frames import DIAG, FEEDBACK, SETPOINT, SETPOINT_FF, SLOSH, SWING, SYNC, Check, Codec
from .plant_stepper import ModalPlant
from .residual import Residual, predict_residual, profile_residual, settle_window
from .table import StreamTable


class StreamStopped(Exception):
    """The stream ended early; ``reason`` says why."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


@dataclass
class Summary:
    """The run's figures; ``to_json()`` keys are a contract (see docs/hil.md)."""

    frames_sent: int = 0
    frames_received: int = 0
    frames_lost: int = 0
    frames_rejected: int = 0
    jitter_p50_s: float = float("nan")
    jitter_p99_s: float = float("nan")
    jitter_max_s: float = float("nan")
    lateness_max_s: float = float("nan")
    missed_deadlines: int = 0
    bus_load: float = float("nan")
    bitrate: float = 1e6
    rate_hz: float = 0.0
    ticks_total: int = 0
    settle_ticks: int = 0
    ticks_streamed: int = 0
    target_position_counts: int = 0
    final_position_counts: int | None = None
    final_position_error_counts: int | None = None
    final_following_error_counts: int | None = None
    residual_theta: float | None = None
    residual_eta: float | None = None
    predicted_residual_theta: float | None = None
    predicted_residual_eta: float | None = None
    table_residual_theta: float | None = None
    table_residual_eta: float | None = None
    residual_samples: int = 0
    stopped_at_tick: int | None = None
    stop_reason: str | None = None
    drive_state: str | None = None
    drive_fault_reason: str | None = None
    drive_fault_tick: int | None = None
    drive_rejected: int = 0
    drive_lost: int = 0
    bridge_rejected: int = 0
    bridge_lost: int = 0
    cpu_s: float = 0.0
    wall_s: float = 0.0
    log: str | None = None
    rejected_by: dict[str, int] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        return {k: (None if isinstance(v, float) and not np.isfinite(v) else v)
                for k, v in asdict(self).items()}


SPIN_S = 3e-4
"""The last part of each wait is polled, not slept: about 30 % of a core at 1 kHz buys a
p99 jitter several times lower than a blocking wait's on a loaded host."""


@dataclass(frozen=True)
class BridgeOptions:
    node: int = 1
    settle_s: float | None = None
    """Settle window after the move (s); default one period of the slowest mode."""
    bitrate: float = 1e6
    velocity_ff: bool = False
    max_lead: int = 50
    handshake_timeout_s: float = 5.0
    feedback_timeout_s: float = 2.0
    reset_fault: bool = False
    relative: bool = False
    missed_fraction: float = 0.5
    """A cycle sent later than this fraction of a period after its deadline is missed."""
    speedup: float = 1.0
    """Cycles go out every period / speedup of wall time (inf: as fast as flow control
    allows).  The drive runs in virtual time, so this changes timing figures only."""
    ramp_timeout_s: float = 30.0


class _Feedback:
    """What the bridge knows of the drive, from its frames."""

    def __init__(self) -> None:
        self.statusword: int | None = None
        self.position: int | None = None
        self.fault_reason = 0
        self.following_error: int | None = None
        self.last_cycle = -1
        self.swing: dict[int, float] = {}
        self.slosh: dict[int, float] = {}
        self._cycle_of_counter: dict[int, int] = {}
        self.drive_rejected = 0
        self.drive_lost = 0
        self.drive_fault_cycle: int | None = None
        self.rejected = 0
        self.lost = 0
        self.rejected_by: dict[str, int] = {}

    @property
    def state(self) -> State | None:
        return None if self.statusword is None else cia402.state_of(self.statusword)

    def take(self, codec: Codec, frame: can.Message, sent_cycle: int) -> None:
        rec = codec.decode(frame)
        if rec is None or rec.name not in (FEEDBACK, SWING, SLOSH, DIAG):
            return
        if rec.check not in (Check.OK, Check.LOST):
            self.rejected += 1
            key = f"{rec.name}:{rec.check.name.lower()}"
            self.rejected_by[key] = self.rejected_by.get(key, 0) + 1
            return
        self.lost += rec.lost
        v, ctr = rec.values, int(rec.values["Counter"])
        if rec.name == FEEDBACK:
            self.statusword = int(v["StatusWord"])
            self.position = int(v["PositionActual"])
            self.fault_reason = int(v["FaultReason"])
        elif rec.name == SWING:
            # the 16-bit cycle, unwrapped against the last cycle sent
            cyc = sent_cycle - ((sent_cycle - int(v["Cycle"])) & 0xFFFF)
            self.last_cycle = max(self.last_cycle, cyc)
            self.swing[cyc] = float(v["SwingAngle"])
            self._cycle_of_counter[ctr] = cyc
        elif rec.name == SLOSH:
            # FEEDBACK, SWING and SLOSH of one cycle carry the same counter
            cyc_s = self._cycle_of_counter.pop(ctr, None)
            if cyc_s is not None:
                self.slosh[cyc_s] = float(v["WallElevation"])
            self.following_error = int(v["FollowingError"])
        else:
            self.drive_rejected = int(v["Rejected"])
            self.drive_lost = int(v["Lost"])
            fc = int(v["FaultCycle"])
            self.drive_fault_cycle = None if fc == 0xFFFF else \
                sent_cycle - ((sent_cycle - fc) & 0xFFFF)


class Bridge:
    """Streams ``table`` over ``bus`` to the drive ``options.node``."""

    def __init__(self, bus: can.BusABC, table: StreamTable, plant: ModalPlant | None = None,
                 options: BridgeOptions | None = None,
                 logger: can.Listener | None = None,
                 on_cycle: Callable[[int], None] | None = None,
                 clock: Callable[[], float] = time.perf_counter,
                 interrupt: threading.Event | None = None) -> None:
        self.bus = bus
        self.table = table
        self.plant = plant
        self.opt = options or BridgeOptions()
        self.codec = Codec(self.opt.node)
        self.logger = logger
        self.on_cycle = on_cycle
        self.clock = clock
        self.fb = _Feedback()
        self.period = table.period
        self.wall_period = table.period / self.opt.speedup
        self.n = 0                      # next cycle to send
        self._t0: float | None = None
        self._send_times: list[float] = []
        self._lateness: list[float] = []
        self._window_frames: list[can.Message] = []   # bus load: bits counted afterwards
        # a Ctrl-C waiting for a clean point (see run); the CLI passes its own, set by a
        # SIGINT handler it installs before the stream starts
        self._own_interrupt = interrupt is None
        self.interrupt = interrupt or threading.Event()
        self._bits_window = (0, 0)      # the cycles they span
        self._counting = False
        self.frames_sent = 0
        self.frames_received = 0
        self._stream_cycle0: int | None = None
        self.offset = 0
        self.settle_ticks = self._settle_ticks()
        self.last_tick_sent: int | None = None

    # ---- bus I/O -------------------------------------------------------------------
    def _send(self, msg: can.Message) -> None:
        msg.timestamp = time.time()
        send_retrying(self.bus, msg)
        self.frames_sent += 1
        if self._counting:
            self._window_frames.append(msg)
        if self.logger is not None:
            self.logger(msg)

    def _take(self, frame: can.Message) -> None:
        self.frames_received += 1
        if self._counting:
            self._window_frames.append(frame)
        if self.logger is not None:
            self.logger(frame)
        self.fb.take(self.codec, frame, self.n - 1)

    def _check_interrupt(self) -> None:
        """Raise a deferred Ctrl-C here, between frames, never inside a count-and-log."""
        if self.interrupt.is_set():
            self.interrupt.clear()
            raise KeyboardInterrupt

    def _receive_until(self, deadline: float) -> None:
        # block in recv until SPIN_S before the deadline, then poll: a blocking wait's wake-up
        # is late by the host's scheduler jitter, a short poll is not
        while True:
            self._check_interrupt()
            rem = deadline - self.clock()
            if rem <= SPIN_S:
                break
            frame = self.bus.recv(timeout=rem - SPIN_S)
            if frame is not None:
                self._take(frame)
        while True:
            frame = self.bus.recv(timeout=0.0)
            if frame is not None:
                self._take(frame)
            elif self.clock() >= deadline:
                return               # past the deadline with nothing pending
            else:
                time.sleep(0)        # let the drive thread (same process) have the GIL

    def _wait_feedback(self, cycle: int, timeout: float) -> None:
        """Block until feedback of ``cycle`` arrived (flow control / end of stream)."""
        end = time.monotonic() + timeout
        while self.fb.last_cycle < cycle:
            self._check_interrupt()
            if time.monotonic() > end:
                raise StreamStopped(f"no feedback from drive {self.opt.node} for "
                                    f"{timeout:g} s (cycle {cycle})")
            frame = self.bus.recv(timeout=0.01)
            if frame is not None:
                self._take(frame)

    def cycle(self, controlword: int, target: int, ff: float | None = None) -> None:
        """One cycle at its absolute deadline: SETPOINT (+FF), then SYNC."""
        self._check_interrupt()
        if self.n - self.fb.last_cycle > self.opt.max_lead and self.fb.last_cycle >= 0:
            self._wait_feedback(self.n - self.opt.max_lead, self.opt.feedback_timeout_s)
        if self._t0 is None:
            self._t0 = self.clock()
        deadline = self._t0 + self.n * self.wall_period
        self._receive_until(deadline)
        now = self.clock()
        self._send_times.append(now)
        self._lateness.append(now - deadline)
        if ff is not None:
            self._send(self.codec.encode(SETPOINT_FF, VelocityOffset=round(ff)))
        self._send(self.codec.encode(SETPOINT, ControlWord=controlword, TargetPosition=target,
                                     ModesOfOperation=cia402.MODE_CSP))
        self._send(self.codec.encode(SYNC, Cycle=self.n & 0xFFFF))
        self.n += 1

    def _hold_target(self) -> int:
        return self.fb.position if self.fb.position is not None else 0

    def _until(self, want: tuple[State, ...], controlword: int, what: str,
               timeout: float | None = None, min_cycles: int = 0) -> None:
        """Cycle with ``controlword`` until the drive reports one of ``want``."""
        end = time.monotonic() + (timeout or self.opt.handshake_timeout_s)
        for _ in range(min_cycles):
            self.cycle(controlword, self._hold_target())
        while self.fb.state not in want:
            if time.monotonic() > end:
                got = self.fb.state.value if self.fb.state else "no feedback"
                raise StreamStopped(f"drive {self.opt.node} did not reach {what} ({got})")
            self.cycle(controlword, self._hold_target())

    # ---- phases --------------------------------------------------------------------
    def _settle_ticks(self) -> int:
        s = self.opt.settle_s
        if s is None:
            w = self.plant.omegas.min() if self.plant is not None else None
            s = 2 * np.pi / w if w else 1.0
        return max(int(np.ceil(s * self.table.rate)), 1)

    def enable(self) -> None:
        """Take the drive to operation enabled, from wherever it is."""
        self._until(tuple(State), cia402.DISABLE_VOLTAGE, "any state (no feedback)")
        if self.fb.state in (State.FAULT, State.FAULT_REACTION_ACTIVE):
            reason = Reason(self.fb.fault_reason).name.lower()
            if not self.opt.reset_fault:
                raise StreamStopped(f"drive {self.opt.node} is in fault ({reason}); it refuses "
                                    "to stream until reset (--reset-fault)")
            self._until((State.FAULT,), cia402.DISABLE_VOLTAGE, "fault (end of reaction)")
            self._until((State.SWITCH_ON_DISABLED,), cia402.FAULT_RESET, "switch on disabled")
        elif self.fb.state is not State.SWITCH_ON_DISABLED:
            self._until((State.SWITCH_ON_DISABLED,), cia402.DISABLE_VOLTAGE,
                        "switch on disabled")
        start = int(self.table.position_counts[0])
        here = self._hold_target()
        if self.opt.relative:
            self.offset = here - start
        elif here != start:
            raise StreamStopped(f"drive {self.opt.node} is at {here} counts, the table starts "
                                f"at {start} (move it there, or use --relative)")
        self._until((State.READY_TO_SWITCH_ON,), cia402.SHUTDOWN, "ready to switch on")
        self._until((State.SWITCHED_ON,), cia402.SWITCH_ON, "switched on")
        self._until((State.OPERATION_ENABLED,), cia402.ENABLE_OPERATION, "operation enabled")

    def stream(self) -> None:
        counts = self.table.position_counts + self.offset
        K, S = self.table.ticks_total, self.settle_ticks
        ff = np.diff(counts, prepend=counts[0]) * self.table.rate if self.opt.velocity_ff \
            else None
        self._stream_cycle0 = self.n
        self._counting = True
        self._bits_window = (self.n, self.n)
        self._jitter_from = len(self._send_times)
        for k in range(K + S + 1):
            if self.on_cycle is not None:
                self.on_cycle(k)
            st = self.fb.state
            if st is not State.OPERATION_ENABLED:
                reason = Reason(self.fb.fault_reason).name.lower()
                raise StreamStopped(f"drive left operation enabled ({st.value if st else '?'}, "
                                    f"reason {reason})")
            i = min(k, K)
            self.cycle(cia402.ENABLE_OPERATION, int(counts[i]),
                       None if ff is None else float(ff[i]) if k <= K else 0.0)
            self.last_tick_sent = k
        self._bits_window = (self._bits_window[0], self.n)
        self._wait_feedback(self.n - 1, self.opt.feedback_timeout_s)
        self._counting = False

    def stop_drive(self, faulted: bool) -> None:
        """Quick stop to rest, then disable (a faulted drive stays in fault)."""
        self._counting = False
        if faulted or self.fb.state in (State.FAULT_REACTION_ACTIVE, State.FAULT):
            self._until((State.FAULT, State.SWITCH_ON_DISABLED), cia402.QUICK_STOP,
                        "rest after the fault reaction", self.opt.ramp_timeout_s)
            return
        self._until((State.SWITCH_ON_DISABLED, State.FAULT), cia402.QUICK_STOP,
                    "rest after quick stop", self.opt.ramp_timeout_s)
        self.disable()

    def disable(self) -> None:
        """Disable voltage (at least one cycle, so the command is on the bus and in the log)."""
        self._until((State.SWITCH_ON_DISABLED, State.FAULT), cia402.DISABLE_VOLTAGE,
                    "switch on disabled", min_cycles=1)

    # ---- the whole run -------------------------------------------------------------
    def run(self) -> Summary:
        cpu0, wall0 = time.thread_time(), time.perf_counter()
        stop_reason: str | None = None
        # a cyclic-GC pass over the run's many frames stalls the schedule by tens of ms;
        # frames make no reference cycles, so collection waits until the end
        gc_on = gc.isenabled()
        gc.disable()
        # Ctrl-C sets a flag that the stream raises at its next clean point, so every frame
        # counted is also logged (a KeyboardInterrupt between the two would lose one)
        previous = None
        if self._own_interrupt and threading.current_thread() is threading.main_thread():
            previous = signal.signal(signal.SIGINT, lambda *_: self.interrupt.set())
        try:
            self.enable()
            self.stream()
            self.disable()
        except (KeyboardInterrupt, StreamStopped, can.CanError, OSError) as exc:
            stop_reason = _describe(exc)
            self._safe_stop(stop_reason, isinstance(exc, StreamStopped)
                            and "left operation enabled" in exc.reason)
        except BaseException as exc:
            stop_reason = _describe(exc)
            self._safe_stop(stop_reason, False)
            raise
        finally:
            self._counting = False
            if previous is not None:
                signal.signal(signal.SIGINT, previous)
            if gc_on:
                gc.enable()
        self._drain()
        cpu, wall = time.thread_time() - cpu0, time.perf_counter() - wall0
        s = self.summary(stop_reason)     # post-processing (bus load, prediction) not counted
        s.cpu_s, s.wall_s = cpu, wall
        return s

    def _drain(self) -> None:
        """Collect the feedback still owed for the cycles sent (it is not lost, only late)."""
        try:
            if self.n > 0:
                self._wait_feedback(self.n - 1, self.opt.feedback_timeout_s)
        except (StreamStopped, can.CanError, OSError):
            pass

    def _safe_stop(self, reason: str, faulted: bool) -> None:
        try:
            self.interrupt.clear()
            self.stop_drive(faulted)
        except (StreamStopped, can.CanError, OSError, KeyboardInterrupt):
            pass   # the summary still says where the stream stopped

    def summary(self, stop_reason: str | None = None) -> Summary:
        fb, tab = self.fb, self.table
        K, S = tab.ticks_total, self.settle_ticks
        target = int(tab.position_counts[-1]) + self.offset
        s = Summary(bitrate=self.opt.bitrate, rate_hz=tab.rate, ticks_total=K, settle_ticks=S,
                    target_position_counts=target)
        s.frames_sent, s.frames_received = self.frames_sent, self.frames_received
        s.bridge_rejected, s.bridge_lost = fb.rejected, fb.lost
        s.drive_rejected, s.drive_lost = fb.drive_rejected, fb.drive_lost
        s.rejected_by = dict(fb.rejected_by)
        s.frames_rejected = fb.rejected + fb.drive_rejected
        missing = max(self.n - 1 - fb.last_cycle, 0)   # cycles never answered
        s.frames_lost = fb.lost + fb.drive_lost + missing
        self._timing(s)
        s.ticks_streamed = 0 if self.last_tick_sent is None else self.last_tick_sent + 1
        s.final_position_counts = fb.position
        if fb.position is not None:
            s.final_position_error_counts = target - fb.position
        s.final_following_error_counts = fb.following_error
        st = fb.state
        s.drive_state = st.value if st else None
        s.drive_fault_reason = Reason(fb.fault_reason).name.lower() if fb.fault_reason else None
        if fb.drive_fault_cycle is not None and self._stream_cycle0 is not None:
            s.drive_fault_tick = fb.drive_fault_cycle - self._stream_cycle0
        s.stop_reason = stop_reason
        if stop_reason is not None:
            s.stopped_at_tick = self.last_tick_sent if self.last_tick_sent is not None else -1
        if self.plant is not None:
            pr = predict_residual(self.plant, tab.position_counts, tab.counts_per_m, tab.rate, S)
            s.predicted_residual_theta, s.predicted_residual_eta = pr.theta, pr.eta
            if tab.profile is not None:
                tr = profile_residual(self.plant, tab.profile, tab.rate, K, S)
                s.table_residual_theta, s.table_residual_eta = tr.theta, tr.eta
        if stop_reason is None and self._stream_cycle0 is not None:
            ticks = settle_window(K, S) + self._stream_cycle0
            th = [fb.swing[c] for c in ticks if c in fb.swing and c in fb.slosh]
            et = [fb.slosh[c] for c in ticks if c in fb.swing and c in fb.slosh]
            m = Residual.of(th, et)
            s.residual_theta = m.theta if m.samples else None
            s.residual_eta = m.eta if m.samples else None
            s.residual_samples = m.samples
        return s

    def _timing(self, s: Summary) -> None:
        c0 = getattr(self, "_jitter_from", None)
        if c0 is None:
            return
        t = np.asarray(self._send_times[c0:])
        late = np.asarray(self._lateness[c0:])
        if t.size >= 2:
            jit = np.abs(np.diff(t) - self.wall_period)
            s.jitter_p50_s = float(np.percentile(jit, 50))
            s.jitter_p99_s = float(np.percentile(jit, 99))
            s.jitter_max_s = float(jit.max())
        if late.size:
            s.lateness_max_s = float(late.max())
            s.missed_deadlines = int(np.sum(late > self.opt.missed_fraction * self.wall_period))
        a, b = self._bits_window
        if b > a:
            s.bus_load = bus_load(self._window_frames, (b - a) * self.period, self.opt.bitrate)


def _describe(exc: BaseException) -> str:
    if isinstance(exc, KeyboardInterrupt):
        return "interrupted (Ctrl-C)"
    if isinstance(exc, StreamStopped):
        return exc.reason
    return f"{type(exc).__name__}: {exc}"
