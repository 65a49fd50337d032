"""The bridge's cycle: one RPDO per SYNC, on the bridge's schedule or the bus's SYNC.

Every frame the bridge sends or sees goes through :meth:`Cyclic.take_frame`
(counted, logged, decoded into :class:`~msic_hil.master.stream.feedback.Feedback`).  Cycle n
is RPDO n, applied by the drive at SYNC n (see :mod:`msic_hil.master.stream.bridge` for the two
SYNC sources).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from typing import Any

import can
import numpy as np

from msic_hil.master.commission.link import DriveLink
from msic_hil.master.stream.feedback import Feedback
from msic_hil.master.stream.stops import Interrupt, StopReason, StreamStopped
from msic_hil.protocol.busload import bus_load
from msic_hil.protocol.cia402 import State
from msic_hil.protocol.conet import send_retrying

__all__ = ["Cyclic", "KERNEL_LEAD", "SPIN_S", "SYNC_SKIP"]

KERNEL_LEAD = 4
"""Kernel SYNC with a drive that buffers by cycle (0x2007): RPDOs go out up to this many
SYNCs ahead, so a master held up for as long still meets every SYNC."""
SYNC_SKIP = 0.5
"""Bridge SYNC: a slot missed by more than this fraction of a period is skipped, and no two
SYNCs go out closer than it."""
SPIN_S = 3e-4
"""The last part of each wait is polled, not slept: about 30 % of a core at 1 kHz buys a
p99 jitter several times lower than a blocking wait's on a loaded host."""


class Cyclic:
    """Bus I/O and the cycle schedule of a master streaming to one drive."""

    def __init__(self, bus: can.BusABC, link: DriveLink, opt: Any, period: float,
                 logger: can.Listener | None, clock: Callable[[], float],
                 interrupt: threading.Event | None) -> None:
        self.bus, self.link, self.opt = bus, link, opt
        self.fb = Feedback(link.cobs, link.counter, link.decoders, ours=link.ours)
        self.logger, self.clock = logger, clock
        self.period = period
        self.wall_period = period / opt.speedup
        self.n = 0                      # next cycle to send
        self._t0: float | None = None
        self._send_times: list[float] = []
        self._lateness: list[float] = []
        self.sync_times: list[float] = []
        self._window_frames: list[can.Message] = []   # bus load: bits counted afterwards
        self.interrupt = interrupt if interrupt is not None else Interrupt()
        self._bits_window = (0, 0)
        self.counting = False
        self._io = threading.Lock()
        self.frames_sent = 0
        self.frames_received = 0
        self.skipped: list[int] = []
        """Kernel SYNC: cycles whose RPDO was not sent because their SYNC had gone by."""
        self.log_error: str | None = None
        self._log_failed = False
        self._jitter_from: tuple[int, int, int] | None = None
        self.stopping = False
        """In the stop sequence: an interrupt or a failed log no longer stops it."""
        self.periods_skipped = 0
        """Bridge SYNC: periods left out because their slot had gone by (a stalled host)."""
        self._last_sync = float("-inf")

    # ---- bus I/O -------------------------------------------------------------------
    def take_frame(self, msg: can.Message, sent: bool) -> None:
        """Every frame the bridge sends or sees: count, log, decode (any thread)."""
        with self._io:
            # SocketCAN loops the broadcast manager's frames (SYNC, our heartbeat) back to us
            own_sync = not sent and msg.arbitration_id == self.link.cobs.sync \
                and self.opt.sync == "kernel"
            own = own_sync or (not sent and msg.arbitration_id
                               == self.link.cobs.master_heartbeat)
            if sent or own:
                self.frames_sent += 1
                msg.is_rx = False                  # the log marks the bridge's own frames
            else:
                self.frames_received += 1
            if self.counting:
                self._window_frames.append(msg)
            self._log(msg)
            if own_sync:
                self.sync_times.append(msg.timestamp)
            elif not (sent or own):
                # the drive's 16-bit cycle counter is unwrapped against a cycle surely ahead of
                # it: with kernel SYNC the drive runs on while the bridge is held up
                self.fb.take(msg, max(self.n, len(self.sync_times)) + 64)

    def _log(self, msg: can.Message) -> None:
        if self.logger is None:
            return
        try:
            self.logger(msg)
        except (OSError, ValueError) as exc:   # a full disk must not stop the stop
            self.log_error = f"{type(exc).__name__}: {exc}"
            self._log_failed = True            # the stream stops at its next clean point
            self.logger = None

    def _send(self, msg: can.Message) -> None:
        msg.timestamp = time.time()
        send_retrying(self.bus, msg)
        self.take_frame(msg, True)

    def _check_interrupt(self) -> None:
        """Raise a deferred Ctrl-C here, between frames, never inside a count-and-log."""
        if self.stopping:              # a stop is never cut short by a second signal
            self.interrupt.clear()
            self._log_failed = False
            return
        if self.interrupt.is_set():
            self.interrupt.clear()
            raise KeyboardInterrupt
        if self._log_failed:
            self._log_failed = False           # once: the stop sequence runs without a log
            raise StreamStopped(f"the log failed ({self.log_error}); stopped so no frame "
                                "goes unlogged", StopReason.LOG_FAILED)

    def _poll(self, timeout: float) -> None:
        frame = self.bus.recv(timeout=timeout)
        if frame is not None:
            self.take_frame(frame, False)

    def _receive_until(self, deadline: float) -> None:
        # block in recv until SPIN_S before the deadline, then poll: a blocking wait's wake-up
        # is late by the host's scheduler jitter, a short poll is not
        while True:
            self._check_interrupt()
            rem = deadline - self.clock()
            if rem <= SPIN_S:
                break
            self._poll(rem - SPIN_S)
        while True:
            frame = self.bus.recv(timeout=0.0)
            if frame is not None:
                self.take_frame(frame, False)
            elif self.clock() >= deadline:
                return
            else:
                time.sleep(0)        # let the drive thread (same process) have the GIL

    def _wait(self, done: Callable[[], bool], timeout: float, what: str) -> None:
        end = time.monotonic() + timeout
        while not done():
            self._check_interrupt()
            self.check_nmt()
            if time.monotonic() > end:
                raise StreamStopped(f"no {what} from drive {self.opt.node} for {timeout:g} s "
                                    f"(cycle {self.n - 1})", StopReason.TIMEOUT)
            self._poll(0.01)

    def wait_feedback(self, cycle: int, timeout: float) -> None:
        """Until the drive's feedback of ``cycle`` is in (StreamStopped after ``timeout``)."""
        self._wait(lambda: self.fb.last_cycle >= cycle, timeout, "feedback")

    def cycle(self, controlword: int, target: int, ff: float | None = None) -> None:
        """One cycle: RPDO (+ velocity offset) for SYNC n, and SYNC n where the bridge
        makes it."""
        self._check_interrupt()
        kernel = self.opt.sync == "kernel"
        if kernel:
            if self.n > 0 and self._kernel_wait():
                return
        else:
            if self.n - self.fb.last_cycle > self.opt.max_lead and self.fb.last_cycle >= 0:
                self.wait_feedback(self.n - self.opt.max_lead, self.opt.feedback_timeout_s)
            if self._t0 is None:
                self._t0 = self.clock()
            deadline, late = self._sync_slot()
            self._send_times.append(self.clock())
            self._lateness.append(late)
        if ff is not None:
            self._send(self.link.rpdo_ff(ff))
        self._send(self.link.rpdo(controlword, target, self.n))
        if not kernel:
            self._send(self.link.sync_message())
            self._last_sync = self.clock()
        self.n += 1

    def _sync_slot(self) -> tuple[float, float]:
        """Bridge SYNC: wait for cycle n's slot; a slot missed by more than half a period
        is skipped (counted in ``periods_skipped``), never caught up by SYNCs back to back:
        a drive's interpolator expects a steady period.  Returns (slot, lateness)."""
        wp = self.wall_period
        deadline = self._t0 + (self.n + self.periods_skipped) * wp   # type: ignore[operator]
        self._receive_until(deadline)
        late = self.clock() - deadline
        if not 0 < wp < float("inf"):
            return deadline, late
        while (behind := self.clock() - deadline) > SYNC_SKIP * wp:
            k = math.ceil(behind / wp)
            self.periods_skipped += k
            deadline += k * wp
            self._receive_until(deadline)
        # and at least half a period after the last SYNC went out, whatever the host did
        self._receive_until(self._last_sync + SYNC_SKIP * wp)
        return deadline, late

    def _kernel_wait(self) -> bool:
        """Kernel SYNC: wait until RPDO n may go; True if its SYNC has gone by (skipped)."""
        n, lead = self.n, KERNEL_LEAD if self.link.ahead else 0
        while (frame := self.bus.recv(timeout=0.0)) is not None:
            self.take_frame(frame, False)            # what came while we were away: SYNCs too
        if lead:
            # RPDO n names its SYNC: it may go as soon as SYNC n-1-lead has been seen
            self._wait(lambda: len(self.sync_times) >= n - lead,
                       self.opt.feedback_timeout_s, "SYNC")
        else:
            # after the drive's TPDO of SYNC n-1, not just SYNC n-1 itself: on a host whose
            # SocketCAN delivers one frame to two sockets at different times (an emulated
            # SMP guest), RPDO n could otherwise reach the drive before SYNC n-1 does
            self._wait(lambda: len(self.sync_times) >= n and self.fb.last_cycle >= n - 1,
                       self.opt.feedback_timeout_s, "SYNC and feedback")
        seen = len(self.sync_times)
        # late once SYNC n is due, one wall period after SYNC n-1 (early: negative)
        late = time.time() - self.sync_times[n - 1] if seen >= n else -self.wall_period
        self._lateness.append(late - self.wall_period * (1 - self.opt.missed_fraction))
        if seen > n:
            # SYNC n has gone by: this target is stale; the drive bridges the cycle (and
            # counts it), the next RPDO is for the next SYNC, never one behind
            self._lateness[-1] = max(self._lateness[-1], self.wall_period)
            self.skipped.append(n)
            self.n += 1
            return True
        return False

    def hold_target(self) -> int:
        """The target that keeps the drive where it is (its last position reported)."""
        return self.fb.position if self.fb.position is not None else 0

    def check_nmt(self) -> None:
        """StreamStopped if the drive has left NMT operational."""
        if self.fb.left_operational:
            raise StreamStopped(f"drive {self.opt.node} left NMT operational "
                                f"({self.fb.nmt_name})", StopReason.LEFT_OPERATIONAL)

    def until(self, want: tuple[State, ...], controlword: int, what: str,
               timeout: float | None = None, min_cycles: int = 0) -> None:
        """Cycle with ``controlword`` until the drive reports one of ``want``.

        Parameters
        ----------
        want : tuple of State
            The states that end the wait.
        controlword : int
            Sent every cycle, with :meth:`hold_target`.
        what : str
            Named in the error.
        timeout : float, optional
            Seconds [the handshake timeout].
        min_cycles : int
            Cycles sent whatever the state.

        Raises
        ------
        StreamStopped
            Not reached in time, or the drive left NMT operational.
        """
        end = time.monotonic() + (timeout or self.opt.handshake_timeout_s)
        for _ in range(min_cycles):
            self.cycle(controlword, self.hold_target())
        while self.fb.state not in want:
            self.check_nmt()
            if time.monotonic() > end:
                got = self.fb.state.value if self.fb.state else "no feedback"
                raise StreamStopped(f"drive {self.opt.node} did not reach {what} ({got})",
                                    StopReason.TIMEOUT)
            self.cycle(controlword, self.hold_target())

    def open_window(self) -> None:
        """The stream starts at cycle ``n``: its frames (bus load) and periods (jitter)
        are counted from here."""
        self.counting = True
        self._bits_window = (self.n, self.n)
        self._jitter_from = (len(self._send_times), len(self.sync_times), len(self._lateness))

    def close_window(self) -> None:
        """The stream's last cycle has gone out: the bus-load window ends here."""
        self._bits_window = (self._bits_window[0], self.n)

    def period_samples(self) -> tuple[np.ndarray, np.ndarray]:
        """The stream's period samples (send or SYNC times) and each cycle's lateness."""
        c0 = self._jitter_from
        if c0 is None:
            return np.empty(0), np.empty(0)
        late = np.asarray(self._lateness[c0[2]:])
        if self.opt.sync == "kernel":
            return np.asarray(self.sync_times[c0[1]:]), late
        return np.asarray(self._send_times[c0[0]:]), late

    def window_load(self) -> float:
        """Bus load of the frames of the stream, over its cycles at the wall period."""
        a, b = self._bits_window
        if b <= a:
            return float("nan")
        per = self.wall_period if np.isfinite(self.wall_period) else self.period
        return bus_load(self._window_frames, (b - a) * per, self.opt.bitrate)
