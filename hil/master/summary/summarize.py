"""The summary of a bridge run: counts, timing, end state, residual against the prediction."""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from msic_hil.master.commission.link import DriveLink
from msic_hil.master.commission.table import StreamTable
from msic_hil.master.stream.feedback import Feedback
from msic_hil.master.stream.stopping import StopLimits
from msic_hil.master.stream.stops import StopReason
from msic_hil.master.summary.report import Summary
from msic_hil.protocol import od as O
from msic_hil.sim.plant_stepper import ModalPlant
from msic_hil.sim.residual import Residual, predict_residual, profile_residual, settle_window

__all__ = ["Run", "summarize"]


class Run(Protocol):
    """What the summary is made of: a master after its run (the bridge is one)."""

    fb: Feedback
    link: DriveLink
    table: StreamTable
    plant: ModalPlant | None
    opt: Any
    """Its options: ``bitrate``, ``sync``, ``missed_fraction``."""
    settle_ticks: int
    offset: int
    n: int
    frames_sent: int
    frames_received: int
    figures: dict[int, int | None]
    last_tick_sent: int | None
    stream_cycle0: int | None
    stop_limits: StopLimits
    peak_velocity: float
    refused: bool
    stop_failure: str | None
    stop_kind: StopReason | None
    log_error: str | None
    wall_period: float
    periods_skipped: int

    def period_samples(self) -> tuple[np.ndarray, np.ndarray]:
        """The stream's period samples and each cycle's lateness."""

    def window_load(self) -> float:
        """Bus load of the stream's frames."""


def _delta(bridge: Run, index: int) -> int:
    end, start = bridge.figures.get(index), bridge.figures.get(-index)
    return 0 if end is None else end - (start or 0)


def summarize(bridge: Run, stop_reason: str | None) -> Summary:
    """The run's summary: frames, timing, end state, residual beside the prediction.

    Parameters
    ----------
    bridge : Run
        The bridge after its run (its ``stop_kind`` the kind of ``stop_reason``).
    stop_reason : str, optional
        Why the stream stopped early (None: it ran to the end).

    Returns
    -------
    Summary
        Every field of the JSON contract.
    """
    fb, tab = bridge.fb, bridge.table
    K, S = tab.ticks_total, bridge.settle_ticks
    target = int(tab.position_counts[-1]) + bridge.offset
    s = Summary(bitrate=bridge.opt.bitrate, rate_hz=tab.rate, ticks_total=K, settle_ticks=S,
                target_position_counts=target, sync_source=bridge.opt.sync)
    s.frames_sent, s.frames_received = bridge.frames_sent, bridge.frames_received
    s.bridge_rejected, s.bridge_lost = fb.rejected, fb.lost
    s.drive_rejected = _delta(bridge, O.REJECTED_FRAMES)
    s.drive_lost = _delta(bridge, O.MISSED_RPDOS)
    s.rejected_by = dict(fb.rejected_by)
    s.frames_rejected = fb.rejected + s.drive_rejected
    answered = not fb.left_operational
    missing = max(bridge.n - 1 - fb.last_cycle, 0) if answered else 0   # never answered
    s.frames_lost = fb.lost + s.drive_lost + missing
    _timing(bridge, s)
    s.ticks_streamed = 0 if bridge.last_tick_sent is None else bridge.last_tick_sent + 1
    s.final_position_counts = fb.position
    if fb.position is not None:
        s.final_position_error_counts = target - fb.position
    s.final_following_error_counts = bridge.figures.get(O.FOLLOWING_ERROR)
    st = fb.state
    s.drive_state = st.value if st else None
    s.drive_nmt_state = fb.nmt_name
    s.drive_mode = bridge.link.mode
    s.emcy = [f"0x{c:04X}" for c, _, _ in fb.emcy]
    s.emcy_manufacturer = [b.hex(" ") for b in fb.emcy_bytes]
    if fb.fault_reason:
        s.drive_fault_reason = fb.fault_reason.name.lower()
    if fb.fault_reason or not fb.ours:     # another drive's fault: its tick, no reason
        if fb.fault_cycle is not None and bridge.stream_cycle0 is not None:
            s.drive_fault_tick = fb.fault_cycle - bridge.stream_cycle0
    v = bridge.figures.get(O.VELOCITY_ACTUAL)      # the drive's own, read last
    s.drive_velocity_counts_per_s = float(v) if v is not None else fb.velocity(tab.rate)
    s.stop_budget_s = bridge.stop_limits.seconds(bridge.peak_velocity)
    s.refused = bridge.refused
    if bridge.stop_failure is not None:
        s.stop_failed = True
        stop_reason = f"{stop_reason or 'stopped'}; {bridge.stop_failure}"
    s.stop_reason = stop_reason
    s.stop_kind = None if stop_reason is None else bridge.stop_kind or StopReason.STOPPED
    s.log_error = bridge.log_error
    if stop_reason is not None:
        s.stopped_at_tick = bridge.last_tick_sent if bridge.last_tick_sent is not None else -1
    if bridge.plant is not None:
        pr = predict_residual(bridge.plant, tab.position_counts, tab.counts_per_m, tab.rate, S)
        s.predicted_residual_theta, s.predicted_residual_eta = pr.theta, pr.eta
        if tab.profile is not None:
            tr = profile_residual(bridge.plant, tab.profile, tab.rate, K, S)
            s.table_residual_theta, s.table_residual_eta = tr.theta, tr.eta
    if stop_reason is None and bridge.stream_cycle0 is not None:
        ticks = settle_window(K, S) + bridge.stream_cycle0
        both = [c for c in ticks if c in fb.swing and c in fb.slosh]
        m = Residual.of([fb.swing[c] for c in both], [fb.slosh[c] for c in both])
        s.residual_samples = m.samples
        if m.samples == S:
            s.residual_theta, s.residual_eta = m.theta, m.eta
        elif fb.counter:      # a maximum over a window with holes is not the residual
            s.warnings.append(f"residual not measured: {S - m.samples} of the {S} settle "
                              "samples were lost")
    return s


def _timing(bridge: Run, s: Summary) -> None:
    t, late = bridge.period_samples()
    if t.size >= 2:
        jit = np.abs(np.diff(t) - bridge.wall_period)
        s.jitter_p50_s = float(np.percentile(jit, 50))
        s.jitter_p99_s = float(np.percentile(jit, 99))
        s.jitter_max_s = float(jit.max())
    if late.size:
        s.lateness_max_s = float(late.max())
        s.missed_deadlines = int(np.sum(late > bridge.opt.missed_fraction * bridge.wall_period))
    s.bus_load = bridge.window_load()
    s.sync_periods_skipped = bridge.periods_skipped
