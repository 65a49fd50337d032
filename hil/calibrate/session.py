"""``msic-hil calibrate``: from an unknown load to a still one, through the drive, in one stream.

One CSP stream (:class:`~msic_hil.master.stream.segments.SegmentBridge`, the load's clock never
stops), planned while it runs:

1. **excite**: the excitation move (:data:`msic.studies.excitation.EXCITATIONS`,
   default the rigid-body trapezoid over ``distance``), then a hold of
   ``record_s`` in which the drive's sensor objects (swing angle 0x2000, wall
   elevation 0x2001), or an external sensor's live log on its own clock
   (:mod:`msic_hil.calibrate.sources`), record the free response;
2. **identify** (in the design worker, :mod:`msic_hil.calibrate.design`; a log's
   clock found from the data first) the modes and their uncertainty on that record
   (:func:`msic.plant.identification.identify.identify`), refined with the excitation known
   (:func:`msic.plant.identification.modal_input_fit.refine_identification`: one gain a mode
   instead of an amplitude and a phase, 2-5x tighter where the noise leaves room;
   kept only if it fits to the noise), keep those worth designing for and
   **choose** the robust variant whose insensitive range covers their
   uncertainty (:func:`msic.studies.calibration.choose_design`);
3. **write** the drive table with the code generator (``msic_codegen.design.service``),
   atomically, as ``msic-codegen`` would;
4. **bring the load to rest**: a move back to the start computed from the
   identified modes and the axis' own history (:func:`msic.core.cancel.cancel_move`:
   the MSIC steps with the load's motion on the right-hand side), then a hold in
   which the rest is measured;
5. **verify**: the written table played from the start, the same distance as the
   excitation; the residual after it against the excitation's, both measured
   by the same sensors over windows of the same length.

Nothing here reads the crane's parameters: the drive is the plant.  The drive's
limits guard every target as in any stream; any failure quick-stops it to rest.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from msic.core.cancel import cancel_move
from msic.io.atomic import atomic_write_text
from msic.studies.excitation import excitation
from msic_hil.calibrate.result import CalibrateOptions, Calibration
from msic_hil.calibrate.signals import signal_objects
from msic_hil.calibrate.sources import BusSource
from msic_hil.calibrate.worker import DesignWorker, WorkerAborted
from msic_hil.master.commission.table import (
    StreamTable,
    load_table,
    table_from_profile,
    table_from_ticks,
)
from msic_hil.master.stream.segments import SegmentBridge, SegmentLate
from msic_hil.master.stream.stops import StreamStopped
from msic_hil.sim.residual import axis_profile

if TYPE_CHECKING:
    from msic.plant.identification.identify import Identification

__all__ = ["calibrate_planner", "excitation_table", "run_session"]


def excitation_table(o: CalibrateOptions) -> StreamTable:
    """The excitation move as targets at the drive's rate (counts from 0).

    Parameters
    ----------
    o : CalibrateOptions

    Returns
    -------
    StreamTable
    """
    prof = excitation(o.excitation, o.a_max, o.v_max, o.distance, o.rate)
    return table_from_profile(prof, o.rate, o.counts_per_m, o.a_max, o.v_max,
                              f"excitation {o.excitation}")


def _wait_feedback(br: SegmentBridge, tick: int, timeout: float = 60.0) -> None:
    """Until the drive's TPDOs of stream tick ``tick`` are in (or the stream stopped): those
    of the tick after it, whose TPDO1 follows the sensor TPDOs of ``tick`` on the bus."""
    br.wait_tick(tick + 1)
    deadline = time.monotonic() + timeout
    while br.fb.last_cycle < (br.stream_cycle0 or 0) + tick + 1:
        if br.stopped and br.tick < tick:
            raise StreamStopped(f"the stream stopped before tick {tick}")
        if time.monotonic() > deadline:
            raise StreamStopped(f"no feedback for tick {tick} within {timeout:g} s")
        time.sleep(0.002)


def _figures(t: np.ndarray, y: np.ndarray, names: tuple[str, ...], what: str,
             ident: Identification) -> dict[str, float]:
    """Over a window, per signal: max |y|, its rms, and the rms of the identified modes' part
    (a least-squares fit at their frequencies: what is left of the noise is ~sigma sqrt(2F/n),
    so it measures a residual below the noise floor).  A window with a lost sample is refused.
    """
    from msic.plant.identification.modal_fit import basis

    out: dict[str, float] = {}
    for n, row in zip(names, y, strict=True):
        if not np.all(np.isfinite(row)):
            raise StreamStopped(f"{int(np.sum(~np.isfinite(row)))} of {row.size} {n} samples "
                                f"of the {what} window were lost: its residual is not measured")
        if row.size < 4:
            raise StreamStopped(f"{row.size} {n} samples in the {what} window: its residual "
                                "is not measured")
        out[n] = float(np.max(np.abs(row)))
        out[f"{n}_rms"] = float(np.sqrt(np.mean(row**2)))
        wn = ident.freqs
        c, s = basis(t - t[0], ident.zetas * wn,
                     wn * np.sqrt(1 - np.minimum(ident.zetas**2, 0.99)))
        B = np.hstack([c, s])
        coef, *_ = np.linalg.lstsq(np.hstack([B, np.ones((row.size, 1))]), row, rcond=None)
        out[f"{n}_fit_rms"] = float(np.sqrt(np.mean((B @ coef[:-1]) ** 2)))
    return out


HISTORY_MIN_SHARE = 0.9
"""Position actual stands for the axis' motion when at least this share of the ticks have
it (lost TPDO1 frames interpolated); else the targets do."""


def _history(br: SegmentBridge, o: CalibrateOptions) -> tuple[Any, str]:
    """The axis' motion from stream tick 0 as the drive reported it (0x6064 in TPDO1, through
    the last tick it has reported), or as commanded where it reported too little.

    A drive's position loop lags its targets (following error): the load moves with the
    axis, so the fits that take the motion as known take it from the drive.
    """
    cmd = np.asarray(br.targets[:], dtype=float)
    act = br.actual(np.arange(cmd.size))
    known = np.flatnonzero(np.isfinite(act))
    if known.size >= HISTORY_MIN_SHARE * cmd.size and known.size >= 2:
        last = int(known[-1])
        filled = np.interp(np.arange(last + 1), known, act[known])
        return axis_profile(filled, o.counts_per_m, o.rate), "position actual 0x6064"
    return axis_profile(cmd, o.counts_per_m, o.rate), "targets"


def _add_when_ready(br: SegmentBridge, o: CalibrateOptions, build: Any) -> tuple[int, Any]:
    """Add the segment ``build(start_tick)`` returns, at a start tick still ahead of the stream."""
    lead = max(int(o.margin_s * o.rate), 1)
    for _ in range(8):
        start = br.tick + lead
        counts, extra = build(start)
        try:
            br.add(start, counts)
            return start, extra
        except SegmentLate:
            lead *= 2                  # the host was slower than the margin: plan further ahead
    raise StreamStopped("could not plan a move ahead of the stream (host too slow)")


def calibrate_planner(o: CalibrateOptions, result: Calibration, first: StreamTable,
                      br_pool: Any, progress: Callable[[str], None] | None = None,
                      source: Callable[[SegmentBridge], Any] | None = None) -> Any:
    """The planner thread of the session (see the module docstring), filling ``result``.

    Parameters
    ----------
    o : CalibrateOptions
    result : Calibration
        Filled as the session goes.
    first : StreamTable
        The excitation (the stream's first segment).
    br_pool : DesignWorker
        Where :func:`msic_hil.calibrate.design.design_from_record` runs.
    progress : callable, optional
        Told each phase as it ends (one line).
    source : callable, optional
        ``source(bridge)``: where the signals are read
        (:mod:`msic_hil.calibrate.sources`) [the drive's sensor objects].

    Returns
    -------
    callable
        ``planner(bridge)`` for :class:`~msic_hil.master.stream.segments.SegmentBridge`.
    """
    say = progress or (lambda _: None)
    if source is None:
        def source(br: SegmentBridge) -> BusSource:
            return BusSource(br, o.signals, o.rate, _wait_feedback)

    def planner(br: SegmentBridge) -> None:
        from msic.plant.identification.modal_observer import observe_state, sensor_gains

        rate = o.rate
        K = first.ticks_total
        result.excitation_ticks = K
        n_rec = int(round(o.record_s * rate))
        _wait_feedback(br, K + n_rec)
        src = source(br)
        result.source = src
        say(f"excitation played ({K} ticks), free response recorded ({o.record_s:g} s)")
        t0 = time.perf_counter()
        fr = src.free_record(K, n_rec)
        result.record = (fr.t, fr.y)
        # the axis' motion so far: on the stream's clock the span ends at K + n_rec, a log's
        # may run on (the axis held still since)
        history, result.history = _history(br, o)
        # the heavy part in another process: in this one it would hold the interpreter from
        # the stream thread for seconds (the drive's watchdog counts SYNCs without a target)
        br.designing = True                 # (a stream in virtual time holds slower)
        try:
            ident, keep, choice, text, summary, result.refined, clock, result.predicted = \
                br_pool.run(fr.t, fr.y, o, (fr.span_t, fr.span_y, history), fr.delay_range,
                            fr.noise_gain, abort=lambda: br.stopped)
        except WorkerAborted:
            raise StreamStopped("the stream stopped during the identification") from None
        finally:
            br.designing = False
            result.worker_output += br_pool.take_output()
        span_t = fr.span_t
        if clock is not None:
            src.aligned(*clock)
            span_t = src.stream_time(fr.span_t)
        result.identification, result.designed, result.choice = ident, keep, choice
        atomic_write_text(o.table, text, "table")
        result.table_summary = summary
        shaped = load_table(o.table)
        w = choice.freqs
        result.compute_s = time.perf_counter() - t0
        say(f"identified {ident.freqs.size} modes, designed {choice.robust} on {w.size}, "
            f"table {o.table} written ({result.compute_s:.1f} s)")
        win = max(int(np.ceil((o.window_s or 2 * 2 * np.pi / w.min()) * rate)), 1)
        result.windows["before"] = (K + 1, K + win)
        here = int(br.targets[K])

        # the way back cancels every mode found (not only those the table is designed for:
        # its length is no concern, the load's rest before the shaped move is), from their
        # state measured just before it (msic.plant.identification.modal_observer): a state
        # predicted from
        # the excitation alone would carry the frequency error as a phase error growing with
        # the time spent computing
        # (the credible ones: an artefact's state, +-256 % and zeta 0.99, made a move that
        # left the load swinging: seen)
        from msic.plant.identification.identify import U90
        from msic.studies.calibration import credible_modes

        real = credible_modes(ident.zetas, U90 * ident.freqs_std / ident.freqs)
        real[keep] = True
        result.ignored = np.flatnonzero(~real)
        w_all, z_all = ident.freqs[real], np.clip(ident.zetas[real], 0.0, 0.99)
        gains = sensor_gains(span_t, fr.span_y, history, w_all, z_all)
        weights = 1.0 / np.maximum(ident.residual_rms, 1e-300)      # (per signal)

        def back(start: int) -> tuple[np.ndarray, int]:
            seen = src.latest_tick()
            ts, y = src.window(max(seen - n_rec, K) + 1, seen)
            ok = np.all(np.isfinite(y), axis=0)          # a lost frame: its sample left out
            st = observe_state(ts[ok], y[:, ok], gains, w_all, z_all, weights)
            # in place: a move back to the start would excite the modes as much as the
            # excitation did, and leave that times the frequency error
            mv = cancel_move(st, w_all, z_all, start / rate, rate, o.a_max, o.v_max,
                             min_duration=2 * 2 * np.pi / w_all.min())
            n = int(round(mv.profile.duration * rate))
            acc = mv.profile.accel(mv.profile.t[0] + (np.arange(n) + 0.5) / rate)
            tab = table_from_ticks(acc, rate, o.counts_per_m)   # each tick's as solved
            result.observed_at = seen
            return here + tab.position_counts, tab.ticks_total

        start_c, n_c = _add_when_ready(br, o, back)
        result.cancel_ticks = n_c
        say(f"cancelling move planned ({n_c} ticks), then the rest window and the table")
        rest = (start_c + n_c + 1, start_c + n_c + win)
        result.windows["rest"] = rest
        start_s = rest[1] + 1
        br.add(start_s, here + shaped.position_counts - shaped.position_counts[0])
        K_s = shaped.ticks_total
        result.windows["after"] = (start_s + K_s + 1, start_s + K_s + win)
        hold = getattr(br, "hold_after", None)
        if hold is not None:            # both moves planned: on to the last window's end
            # (and a log's latency past it: its samples there come after)
            hold(start_s + K_s + win + int(np.ceil(getattr(src, "lag_s", 0.0) * rate)) + 1)
        for name, (a, b) in result.windows.items():
            ts, y = src.window(a, b)
            result.traces[name] = (ts - a / rate, y)
            result.measured[name] = _figures(ts, y, o.signals, name, ident)

    return planner


PRE_ROLL_S = 1.0
"""Drive seconds a session in virtual time holds the drive disabled before its walk."""
DESIGN_POLL_S = 0.01
"""Wall seconds between two looks at the design worker while a stream in virtual time
waits for it (and at an interrupt)."""


class _SessionBridge(SegmentBridge):
    """The session's stream; in virtual time its start-up walks the drive in lock step.

    The CiA 402 walk sends cycles until the drive's feedback shows the state wanted; as
    fast as the drive answers, how many cycles went out before that feedback came in is
    the host's scheduling (seen: 158 to 299 at 100 Hz, idle against loaded), and with it
    where the move starts on the drive's clock, on a sensor log's, and against the
    sensors' per-cycle noise.  Waiting for each cycle's feedback before the next makes the
    start-up a fixed count of cycles, so a session in virtual time is the same on an idle
    and a loaded host; it begins with :data:`PRE_ROLL_S` of the drive held disabled (a
    sensor log then holds the load at rest before the move, as a logger started before
    the session does).  A stream in real time has its deadlines and is left alone.
    """

    def enable(self) -> None:
        if self.wall_period == 0:
            from msic_hil.protocol import cia402

            for _ in range(int(round(PRE_ROLL_S * self.table.rate))):
                self.cycle(cia402.DISABLE_VOLTAGE, self.hold_target())
        super().enable()

    designing = False
    """The planner waits for the design worker: a stream in virtual time then sends no
    cycle until it is done (or interrupted).  The drive's time stands still with it (the
    in-process drive, enabled at rest, holds without SYNC), so the load's phase after the
    design does not depend on how long the design took on this host: seen, a mode left out
    of the design (``--fmin`` above the swing) left 35 % or 60 % of the swing by the host's
    load; and the worker has the CPU (a 5 s design took 200 s beside a stream cycling)."""

    gate: int | None = None
    """In virtual time the stream sends no tick past this one while the planner works (then
    :meth:`hold_after` moves it on, or the planner ends): the planner's work between the
    record and the cancelling move (the design, the state observed, the move planned ahead
    of the stream) then starts from the same stream tick whatever the host's speed (before
    it, a loaded host saw the state at tick 13943 where an idle one saw 13172, and the
    figures moved with it), and the session ends on the same tick."""

    def hold_after(self, tick: int) -> None:
        """Move :attr:`gate` on to ``tick`` (the planner's next point of work)."""
        self.gate = tick

    def _gated(self) -> bool:
        assert self.stream_cycle0 is not None
        return self.gate is not None and self.n - self.stream_cycle0 > self.gate

    def _held(self) -> bool:
        return not self.interrupt.is_set() and self.planner_error is None

    def _idle(self) -> bool:
        # in virtual time the stream runs on to the gate once the planner is done
        return super()._idle() and not (self.wall_period == 0 and self.gate is not None
                                        and self.n - (self.stream_cycle0 or 0) <= self.gate)

    def cycle(self, controlword: int, target: int, ff: float | None = None) -> None:
        virtual = self.wall_period == 0
        if virtual and self.stream_cycle0 is not None and self._gated():
            self.wait_feedback(self.n - 1, self.opt.feedback_timeout_s)
            while self._gated() and self._held() and not self.stopped:
                time.sleep(DESIGN_POLL_S)
        super().cycle(controlword, target, ff)
        if virtual:
            if self.stream_cycle0 is None:
                self.wait_feedback(self.n - 1, self.opt.feedback_timeout_s)
                return
            while self.designing and self._held():
                time.sleep(DESIGN_POLL_S)


def run_session(bus: Any, o: CalibrateOptions, bridge_options: Any, od: Any = None,
                progress: Callable[[str], None] | None = None,
                source: Callable[[SegmentBridge], Any] | None = None,
                **kwargs: Any) -> tuple[Calibration, Any, SegmentBridge]:
    """The whole session on ``bus``: the stream, then what it measured.

    Parameters
    ----------
    bus : can.BusABC
        The bus the drive is on.
    o : CalibrateOptions
    bridge_options : BridgeOptions
        The stream's (``relative`` is forced on: the session starts wherever the drive is).
    od : ObjectDictionary, optional
        The drive's EDS [the virtual drive's].
    progress : callable, optional
        Told each phase as it ends.
    source : callable, optional
        As :func:`calibrate_planner` (an external log: ``CsvSource``).
    **kwargs
        Passed to :class:`~msic_hil.master.stream.segments.SegmentBridge` (logger,
        interrupt, sync_bus).

    Returns
    -------
    (Calibration, Summary, SegmentBridge)
        The result (complete when the summary has no ``stop_reason``), the stream's
        summary and the bridge (for a plot).
    """
    import sys
    from dataclasses import replace

    # what the planner thread needs is imported now: an import under the stream holds the
    # interpreter long enough (scipy: seconds on a slow host) for the drive's watchdog to
    # see the targets stop
    import msic.plant.identification.identify  # noqa: F401
    import msic.plant.identification.modal_observer  # noqa: F401
    import msic_codegen.header.reader  # noqa: F401

    first = excitation_table(o)
    result = Calibration(o)
    opts = replace(bridge_options, relative=True,
                   sensor_objects=() if source is not None else signal_objects(o.signals))
    interrupt = kwargs.get("interrupt")
    with DesignWorker(background=bool(np.isfinite(opts.speedup))) as pool:
        try:
            pool.ready(abort=None if interrupt is None else interrupt.is_set)
        except WorkerAborted:
            raise KeyboardInterrupt from None        # before anything moved
        finally:
            result.worker_output += pool.take_output()
        br = _SessionBridge(bus, first,
                            calibrate_planner(o, result, first, pool, progress, source), opts,
                            od=od, **kwargs)
        br.gate = first.ticks_total + int(round(o.record_s * o.rate)) + 1
        # the stream thread takes the interpreter back within 1 ms of the planner's work
        interval = sys.getswitchinterval()
        sys.setswitchinterval(min(interval, 0.001))
        try:
            summary = br.run()
        finally:
            sys.setswitchinterval(interval)
    return result, summary, br
