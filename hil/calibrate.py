"""``msic-hil calibrate``: from an unknown load to a still one, through the drive, in one stream.

One CSP stream (:class:`~msic_hil.segments.SegmentBridge`, the load's clock never
stops), planned while it runs:

1. **excite**: the excitation move (:data:`msic.studies.excitation.EXCITATIONS`,
   default the rigid-body trapezoid over ``distance``), then a hold of
   ``record_s`` in which the drive's sensor objects (swing angle 0x2000, wall
   elevation 0x2001) record the free response;
2. **identify** the modes and their uncertainty on that record
   (:func:`msic.plant.identify.identify`), refined with the excitation known
   (:func:`msic.plant.modal_input_fit.refine_identification`: one gain a mode
   instead of an amplitude and a phase, 2-5x tighter where the noise leaves room;
   kept only if it fits to the noise), keep those worth designing for and
   **choose** the robust variant whose insensitive range covers their
   uncertainty (:func:`msic.studies.calibration.choose_design`);
3. **write** the drive table with the code generator (``msic_codegen.service``),
   atomically, as ``msic-codegen`` would;
4. **bring the load to rest**: a move back to the start computed from the
   identified modes and the axis' own history (:func:`msic.core.cancel.cancel_move`:
   the MSIC steps with the load's motion on the right-hand side), then a hold in
   which the rest is measured;
5. **verify**: the written table played from the start, the same distance as the
   excitation; the residual after it against the excitation's, both measured
   by the drive's sensors over windows of the same length.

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
from msic.studies.calibration import choose_design, select_modes
from msic.studies.excitation import excitation

from .calibrate_result import CalibrateOptions, Calibration
from .calibrate_signals import signal_objects
from .cyclic import StreamStopped
from .residual import axis_profile
from .segments import SegmentBridge, SegmentLate
from .table import StreamTable, load_table, table_from_profile, table_from_ticks

if TYPE_CHECKING:
    from msic.plant.identify import Identification

__all__ = ["calibrate_planner", "design_from_record", "excitation_table", "run_session",
           "warm_up"]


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


def _window(br: SegmentBridge, first: int, last: int, names: tuple[str, ...]) -> dict[str, Any]:
    """The signals' samples at stream ticks first..last (TPDO2 the first, TPDO3 the second)."""
    ticks = np.arange(first, last + 1)
    return {n: br.sensor(("swing", "slosh")[i], ticks) for i, n in enumerate(names)}


def _figures(trace: dict[str, np.ndarray], what: str, rate: float,
             ident: Identification) -> dict[str, float]:
    """Over a window, per signal: max |y|, its rms, and the rms of the identified modes' part
    (a least-squares fit at their frequencies: what is left of the noise is ~sigma sqrt(2F/n),
    so it measures a residual below the noise floor).  A window with a lost sample is refused.
    """
    from msic.plant.modal_fit import basis

    out: dict[str, float] = {}
    for n, y in trace.items():
        if not np.all(np.isfinite(y)):
            raise StreamStopped(f"{int(np.sum(~np.isfinite(y)))} of {y.size} {n} samples of "
                                f"the {what} window were lost: its residual is not measured")
        out[n] = float(np.max(np.abs(y)))
        out[f"{n}_rms"] = float(np.sqrt(np.mean(y**2)))
        t = np.arange(y.size) / rate
        wn = ident.freqs
        c, s = basis(t, ident.zetas * wn, wn * np.sqrt(1 - np.minimum(ident.zetas**2, 0.99)))
        B = np.hstack([c, s])
        coef, *_ = np.linalg.lstsq(np.hstack([B, np.ones((y.size, 1))]), y, rcond=None)
        out[f"{n}_fit_rms"] = float(np.sqrt(np.mean((B @ coef[:-1]) ** 2)))
    return out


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


def design_from_record(t: np.ndarray, y: np.ndarray, o: CalibrateOptions,
                       span: tuple[np.ndarray, np.ndarray, Any] | None = None
                       ) -> tuple[Any, ...]:
    """Identify, choose and generate from a record (a worker process runs it).

    Parameters
    ----------
    t : ndarray
        Sample times of the free response, s.
    y : ndarray
        Its signals, (S, n), named ``o.signals``.
    o : CalibrateOptions
    span : (ndarray, ndarray, Profile) or None
        The whole record from rest (times on the axis' clock, signals) and the axis'
        history: the free-response modes are refined on it with the input known
        (:func:`msic.plant.modal_input_fit.refine_identification`).

    Returns
    -------
    (Identification, ndarray, DesignChoice, str, dict, bool)
        The modes, the indices designed for, the choice, the header's text and summary,
        and whether the output-error fit refined the modes.

    Raises
    ------
    MsicError
        A record the identification refuses, or modes no design serves.
    """
    from msic.plant.identify import U90, identify, make_record
    from msic_codegen.service import TableSpec, generate

    record = make_record(t, y, o.signals)
    ident = identify(record, fmin=o.fmin, fmax=min(o.fmax, 0.8 * np.pi * o.rate))
    refined = False
    if span is not None:
        from msic.plant.modal_input_fit import refine_identification

        ident, refined = refine_identification(ident, *span)
    keep = select_modes(ident.amplitudes, o.min_share, o.max_modes)
    w = ident.freqs[keep]
    z = np.clip(ident.zetas[keep], 0.0, 0.99)     # an undamped mode fits zeta ~ +-1e-9
    u = U90 * ident.freqs_std[keep] / w
    u = np.where(np.isfinite(u), u, 0.5)           # no estimate: assume it poorly known
    choice = choose_design(w, z, u, o.a_max, o.v_max, o.distance, o.tol, o.robust)
    gen = generate(TableSpec(rate=int(o.rate), freqs=tuple(w), zetas=tuple(z),
                             a_max=o.a_max, v_max=o.v_max, distance=o.distance,
                             robust=choice.robust, band=choice.band,
                             counts_per_m=o.counts_per_m))
    return ident, keep, choice, gen.text, gen.summary, refined


def warm_up() -> None:
    """One design from a synthetic record: every lazy import and first-call cost of the
    design step paid before a stream runs."""
    from msic.core.profile import Profile
    from msic.plant.simulate import modal_response

    kick = Profile(np.array([0.0, 0.15, 0.3]), np.array([1.0, -1.0]))
    ts = np.arange(1, 431) / 100.0
    q, _ = modal_response(kick, [4.0, 9.0], [0.02, 0.05], [1.0, 1.0], ts)
    y = (q[0] + 0.5 * q[1])[None, :]
    o = CalibrateOptions(rate=100.0, signals=("theta",), table="")
    design_from_record(ts[30:] - ts[30], y[:, 30:], o, (ts, y, kick))


def calibrate_planner(o: CalibrateOptions, result: Calibration, first: StreamTable,
                      br_pool: Any, progress: Callable[[str], None] | None = None) -> Any:
    """The planner thread of the session (see the module docstring), filling ``result``.

    Parameters
    ----------
    o : CalibrateOptions
    result : Calibration
        Filled as the session goes.
    first : StreamTable
        The excitation (the stream's first segment).
    br_pool : DesignWorker
        Where :func:`design_from_record` runs.
    progress : callable, optional
        Told each phase as it ends (one line).

    Returns
    -------
    callable
        ``planner(bridge)`` for :class:`~msic_hil.segments.SegmentBridge`.
    """
    say = progress or (lambda _: None)

    def planner(br: SegmentBridge) -> None:
        from msic.plant.modal_observer import observe_state, sensor_gains

        rate = o.rate
        K = first.ticks_total
        result.excitation_ticks = K
        n_rec = int(round(o.record_s * rate))
        _wait_feedback(br, K + n_rec)
        say(f"excitation played ({K} ticks), free response recorded ({o.record_s:g} s)")
        t0 = time.perf_counter()
        rec = _window(br, K + 1, K + n_rec, o.signals)
        for n, y in rec.items():
            if not np.all(np.isfinite(y)):
                raise StreamStopped(f"{int(np.sum(~np.isfinite(y)))} {n} samples of the record "
                                    "were lost (bus errors): record again")
        t = np.arange(n_rec) / rate
        y_rec = np.vstack([rec[n] for n in o.signals])
        result.record = (t, y_rec)
        span = np.arange(1, K + n_rec + 1)          # the move and its free response
        trace = _window(br, 1, K + n_rec, o.signals)
        y_span = np.vstack([trace[n] for n in o.signals])
        ok = np.all(np.isfinite(y_span), axis=0)
        history = axis_profile(np.asarray(br.targets[:K + n_rec + 1]), o.counts_per_m, rate)
        # the heavy part in another process: in this one it would hold the interpreter from
        # the stream thread for seconds (the drive's watchdog counts SYNCs without a target)
        ident, keep, choice, text, summary, result.refined = br_pool.run(
            t, y_rec, o, (span[ok] / rate, y_span[:, ok], history))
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
        # state measured just before it (msic.plant.modal_observer): a state predicted from
        # the excitation alone would carry the frequency error as a phase error growing with
        # the time spent computing
        w_all, z_all = ident.freqs, np.clip(ident.zetas, 0.0, 0.99)
        gains = sensor_gains(span[ok] / rate, y_span[:, ok], history, w_all, z_all)
        weights = 1.0 / np.maximum(ident.residual_rms, 1e-300)

        def back(start: int) -> tuple[np.ndarray, int]:
            seen = min(br.fb.last_cycle - (br.stream_cycle0 or 0), br.tick)
            ticks = np.arange(max(seen - n_rec, K) + 1, seen + 1)
            trace = _window(br, int(ticks[0]), int(ticks[-1]), o.signals)
            y = np.vstack([trace[n] for n in o.signals])
            ok = np.all(np.isfinite(y), axis=0)          # a lost frame: its sample left out
            st = observe_state(ticks[ok] / rate, y[:, ok], gains, w_all, z_all, weights)
            # in place: a move back to the start would excite the modes as much as the
            # excitation did, and leave that times the frequency error
            mv = cancel_move(st, w_all, z_all, start / rate, rate, o.a_max, o.v_max,
                             min_duration=2 * 2 * np.pi / w_all.min())
            n = int(round(mv.profile.duration * rate))
            acc = mv.profile.accel(mv.profile.t[0] + (np.arange(n) + 0.5) / rate)
            tab = table_from_ticks(acc, rate, o.counts_per_m)   # each tick's as solved
            result.observed_at = int(ticks[-1])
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
        _wait_feedback(br, start_s + K_s + win)
        for name, (a, b) in result.windows.items():
            trace = _window(br, a, b, o.signals)
            result.traces[name] = np.vstack([trace[n] for n in o.signals])
            result.measured[name] = _figures(trace, name, rate, ident)

    return planner


def run_session(bus: Any, o: CalibrateOptions, bridge_options: Any, od: Any = None,
                progress: Callable[[str], None] | None = None,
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
    **kwargs
        Passed to :class:`~msic_hil.segments.SegmentBridge` (logger, interrupt, sync_bus).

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
    import msic.plant.identify  # noqa: F401
    import msic.plant.modal_observer  # noqa: F401
    import msic_codegen.reader  # noqa: F401

    from .calibrate_worker import DesignWorker

    first = excitation_table(o)
    result = Calibration(o)
    opts = replace(bridge_options, relative=True,
                   sensor_objects=signal_objects(o.signals))
    with DesignWorker(background=bool(np.isfinite(opts.speedup))) as pool:
        pool.ready()
        br = SegmentBridge(bus, first, calibrate_planner(o, result, first, pool, progress), opts,
                           od=od,
                           **kwargs)
        # the stream thread takes the interpreter back within 1 ms of the planner's work
        interval = sys.getswitchinterval()
        sys.setswitchinterval(min(interval, 0.001))
        try:
            summary = br.run()
        finally:
            sys.setswitchinterval(interval)
    return result, summary, br
