"""A stream of moves planned while it runs: one enable, segments back to back, hold between.

The calibration (:mod:`msic_hil.calibrate.session`) must move the drive, measure, compute
and move again without the load's clock stopping: a real crane keeps swinging
while the master identifies it, and the virtual drive's crane advances one
period per SYNC.  So the whole session is one CSP stream, cycle by cycle as the
:class:`~msic_hil.master.stream.bridge.Bridge` does it, whose targets come from segments that a
planner thread adds while it runs: a segment starts at a cycle the planner
names (relative to the stream's first cycle) and, between segments, the last
target is held.  Every target sent is kept by cycle, so the axis' history (what
a cancelling move must know) and the sensor samples share one time base.

Safety is the drive's as in every stream: each target still goes through its
own a_max / v_max / following-error guard; a segment that would start in the
past (the planner too slow) is refused, never played late; on any stop the
bridge's quick stop takes the drive to rest.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

import can
import numpy as np

from msic_hil.master.commission.table import StreamTable
from msic_hil.master.stream.bridge import Bridge
from msic_hil.master.stream.stops import StreamStopped

__all__ = ["IDLE_S", "SegmentBridge", "SegmentLate"]

IDLE_S = 5e-4
"""A stream in virtual time (no deadlines) sleeps this long per cycle while it only holds, so
the planner's computing is not a race against cycles nobody needs."""


class SegmentLate(Exception):
    """A segment was added for a cycle already streamed."""


class SegmentBridge(Bridge):
    """Streams ``first`` from cycle 0, then whatever ``planner(self)`` adds, until it is done.

    ``planner`` runs in a thread of its own once the drive is enabled; it calls
    :meth:`add` and :meth:`wait_tick`, and returns when the session is over (the
    stream then stops after the last segment).  An exception in it stops the stream
    (quick stop to rest) and is kept in :attr:`planner_error` for the caller.
    """

    def __init__(self, bus: can.BusABC, first: StreamTable,
                 planner: Callable[[SegmentBridge], None], *args: Any, **kwargs: Any) -> None:
        super().__init__(bus, first, None, *args, **kwargs)
        self.planner = planner
        self._segments: list[tuple[int, np.ndarray]] = []
        self._lock = threading.Lock()
        self._tick_cv = threading.Condition()
        self.tick = -1
        """The last stream tick sent (0 = the first target of ``first``)."""
        self.targets: list[int] = []
        """Every target sent, by stream tick, relative to the stream's start position."""
        self._done = threading.Event()
        self.planner_error: BaseException | None = None
        self.add(0, first.position_counts - first.position_counts[0])

    # ---- the planner's side --------------------------------------------------------
    def add(self, start_tick: int, counts: np.ndarray) -> None:
        """Targets ``counts`` (relative to the stream's start) from stream tick ``start_tick``.

        Raises
        ------
        SegmentLate
            ``start_tick`` already streamed.
        """
        with self._lock:
            if start_tick <= self.tick:
                raise SegmentLate(f"segment for tick {start_tick}, tick {self.tick} streamed")
            self._segments.append((start_tick, np.asarray(counts, dtype=np.int64)))

    def wait_tick(self, tick: int, timeout: float = 600.0) -> None:
        """Until stream tick ``tick`` has been sent (its feedback may follow a cycle later).

        Raises
        ------
        StreamStopped
            The stream stopped first, or the wait timed out.
        """
        with self._tick_cv:
            if not self._tick_cv.wait_for(lambda: self.tick >= tick or self._done.is_set(),
                                          timeout):
                raise StreamStopped(f"tick {tick} not reached within {timeout:g} s")
        if self.tick < tick:
            raise StreamStopped(f"the stream stopped before tick {tick}")

    @property
    def stopped(self) -> bool:
        """The stream has ended (done, or stopped early)."""
        return self._done.is_set()

    def sensor(self, which: str, ticks: np.ndarray) -> np.ndarray:
        """Sensor samples (``swing`` or ``slosh``) at stream ticks; NaN where lost."""
        into = self.fb.swing if which == "swing" else self.fb.slosh
        c0 = self.stream_cycle0 or 0
        return np.array([into.get(int(k) + c0, np.nan) for k in ticks])

    def actual(self, ticks: np.ndarray) -> np.ndarray:
        """Position actual (0x6064, counts) at stream ticks; NaN where its TPDO1 was lost."""
        c0 = self.stream_cycle0 or 0
        got = self.fb.positions
        return np.array([got.get(int(k) + c0, np.nan) for k in ticks], dtype=float)

    # ---- the stream ----------------------------------------------------------------
    def _target(self, tick: int) -> int:
        with self._lock:
            segs = self._segments
            while len(segs) > 1 and segs[1][0] <= tick:
                segs.pop(0)
            start, counts = segs[0]
        return int(counts[min(tick - start, counts.size - 1)]) if tick >= start else \
            (self.targets[-1] if self.targets else 0)

    def _idle(self) -> bool:
        with self._lock:
            start, counts = self._segments[-1]
        return len(self._segments) == 1 and self.tick >= start + counts.size - 1

    def stream(self) -> None:
        self.stream_cycle0 = self.n
        self.open_window()
        worker = threading.Thread(target=self._plan, name="msic-calibrate-planner",
                                  daemon=True)
        worker.start()
        virtual = not np.isfinite(self.wall_period) or self.wall_period == 0
        try:
            while True:
                self.check_enabled()
                if self.planner_error is not None:
                    raise StreamStopped(f"the planner stopped: {self.planner_error}")
                if self._done.is_set() and self._idle():
                    break
                tick = self.n - self.stream_cycle0
                target = self._target(tick)
                # the velocity feed-forward (0x60B1): the target's last difference, so that a
                # drive's position loop does not lag the move
                ff = (target - self.targets[-1]) * self.table.rate \
                    if self.opt.velocity_ff and self.targets else 0.0 if self.opt.velocity_ff \
                    else None
                self.cycle(self.running_cw, target + self.offset, ff)   # IP: bit 4 kept
                # a kernel-SYNC cycle skipped inside cycle() is held by the drive
                while len(self.targets) < self.n - self.stream_cycle0:
                    self.targets.append(target)
                with self._tick_cv:
                    self.tick = len(self.targets) - 1
                    self.last_tick_sent = self.tick
                    self._tick_cv.notify_all()
                if virtual and self._idle():
                    time.sleep(IDLE_S)      # holding in virtual time: leave the CPU to planning
        finally:
            self._done.set()
            with self._tick_cv:
                self._tick_cv.notify_all()
            worker.join(timeout=5.0)
        self.close_window()
        self.wait_feedback(self.n - 1, self.opt.feedback_timeout_s)
        self.counting = False

    def _plan(self) -> None:
        try:
            self.planner(self)
        except BaseException as exc:     # re-raised from run(): the stream stops to rest first
            self.planner_error = exc
        finally:
            self._done.set()

    def summary(self, stop_reason: str | None = None) -> Any:
        """The stream's summary, its target and ticks those of the whole session (the first
        segment's alone would say nothing of where the drive should be)."""
        s = super().summary(stop_reason)
        if self.targets:
            s.ticks_total = len(self.targets) - 1
            s.target_position_counts = int(self.targets[-1]) + self.offset
            if self.fb.position is not None:
                s.final_position_error_counts = s.target_position_counts - self.fb.position
        return s
