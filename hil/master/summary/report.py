"""The stream's summary: its JSON keys are a contract (docs/hil.md); its text form.

Residual names as in the paper: theta the swing angle (rad), eta the wall
elevation of the sloshing liquid (m).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from msic_hil.master.stream.stops import StopReason

__all__ = ["Summary", "summary_text"]


@dataclass
class Summary:
    """Counts, timing, end state and residual of one stream (keys: docs/hil.md)."""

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
    bus_load_estimate: float = float("nan")
    bitrate: float = 1e6
    rate_hz: float = 0.0
    sync_source: str = "bridge"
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
    drive_nmt_state: str | None = None
    drive_fault_reason: str | None = None
    drive_fault_tick: int | None = None
    drive_rejected: int = 0
    drive_lost: int = 0
    bridge_rejected: int = 0
    bridge_lost: int = 0
    emcy: list[str] = field(default_factory=list)
    """EMCY codes received, in order ("0x8250", ...; "0x0000" is an error reset)."""
    sync_periods_skipped: int = 0
    """Bridge SYNC: periods left out because the host was late past half a period (never
    made up by SYNCs back to back)."""
    emcy_manufacturer: list[str] = field(default_factory=list)
    """Bytes 3-7 of each EMCY in ``emcy``, raw hex ("05 00 00 00 00"): on a drive that is
    not the msic drive its manufacturer's field, never read as our fault reason."""
    warnings: list[str] = field(default_factory=list)
    cpu_s: float = 0.0
    wall_s: float = 0.0
    log: str | None = None
    log_error: str | None = None
    rejected_by: dict[str, int] = field(default_factory=dict)
    refused: bool = False
    """Stopped before operation was enabled: nothing moved (the CLI's exit 2)."""
    stop_failed: bool = False
    """The drive was not at rest within the time its own limits give (``stop_reason`` says
    where it was and what the escalation did; the CLI's exit 3)."""
    drive_velocity_counts_per_s: float | None = None
    """The axis' velocity when the run ended (position actual over its last two cycles)."""
    stop_budget_s: float | None = None
    """Drive time a stop from the table's peak velocity may take at the drive's own quick
    stop deceleration (0x6085, capped by 0x2010), margins included."""
    drive_mode: str | None = None
    """The mode the drive was run in: "csp" (8) or "ip" (7), from its 0x6502 (the EDS's until
    the drive's own is read) or forced by ``--drive-mode``; "resident": its own move (-1)."""
    plant: dict[str, Any] | None = None
    """The crane the in-process drive simulated and the prediction is for: ``h_over_w``,
    ``l_over_h`` (null for bare ``--freqs``) and ``source``: ``table`` (the header's
    PLANT_H_OVER_W / PLANT_L_OVER_H), ``options`` (its recorded ``--h-over-w`` /
    ``--l-over-h``), ``default`` (Table 1: none recorded, or a drive not in this process),
    ``given`` (``--crane`` / ``--freqs``).  None: not a stream of ``msic-hil stream``."""
    stop_kind: StopReason | None = field(default=None, compare=False)
    """What ended the stream early (None: it ran to the end): the field code decides on,
    beside ``stop_reason``'s text.  Not in the JSON."""

    def to_json(self) -> dict[str, Any]:
        """The JSON object (docs/hil.md): every field but ``stop_kind``, NaN as null.

        Returns
        -------
        dict
            Key to value, in the fields' order.
        """
        return {k: (None if isinstance(v, float) and not np.isfinite(v) else v)
                for k, v in asdict(self).items() if k not in _NOT_JSON}


_NOT_JSON = frozenset({"stop_kind"})


def summary_text(s: Summary) -> str:
    """The summary as ``msic-hil stream`` prints it without ``--json``.

    Parameters
    ----------
    s : Summary
        A run's summary.

    Returns
    -------
    str
        One line per aspect (frames, timing, bus load, final, residual, drive, the table's
        crane where it is not the default, stop, log).
    """
    lines = [
        f"frames       sent {s.frames_sent}, received {s.frames_received}, lost "
        f"{s.frames_lost}, rejected {s.frames_rejected}",
        f"timing       jitter p50 {_us(s.jitter_p50_s)}, p99 {_us(s.jitter_p99_s)}, max "
        f"{_us(s.jitter_max_s)}; missed deadlines {s.missed_deadlines}"
        + (f", SYNC periods skipped {s.sync_periods_skipped}" if s.sync_periods_skipped
           else ""),
        f"bus load     {_pct(s.bus_load)} at {s.bitrate / 1e3:g} kbit/s",
        f"final        position {s.final_position_counts} counts (target "
        f"{s.target_position_counts}, error {s.final_position_error_counts}), following "
        f"error {s.final_following_error_counts}",
        f"residual     swing {_g(s.residual_theta)} rad (predicted "
        f"{_g(s.predicted_residual_theta)}), sloshing {_g(s.residual_eta)} m (predicted "
        f"{_g(s.predicted_residual_eta)}) over {s.residual_samples} samples",
        f"drive        {s.drive_state}, NMT {s.drive_nmt_state}"
        + (f", mode {s.drive_mode}" if s.drive_mode else "")
        + (f", EMCY {' '.join(_emcys(s))}" if s.emcy else "")
        + (f", fault: {s.drive_fault_reason or 'EMCY ' + s.emcy[-1]}"
           + (f" at tick {s.drive_fault_tick}" if s.drive_fault_tick is not None else "")
           if s.drive_fault_reason or s.drive_fault_tick is not None and s.emcy else ""),
    ]
    if s.plant and s.plant.get("source") in ("table", "options"):
        lines.append(f"plant        the table's crane, h/W {_g(s.plant['h_over_w'])}, l/H "
                     f"{_g(s.plant['l_over_h'])} (from its "
                     + ("PLANT_ macros)" if s.plant["source"] == "table" else
                        "recorded options)"))
    if s.stop_reason is not None:
        lines.append(f"STOPPED      at tick {s.stopped_at_tick}: {s.stop_reason}")
    if s.stop_failed:
        v = s.drive_velocity_counts_per_s
        lines.append(f"STOP FAILED  the drive is {s.drive_state} at "
                     f"{'an unknown velocity' if v is None else f'{v:.0f} counts/s'} "
                     f"(its limits give a stop {_g(s.stop_budget_s)} s)")
    if s.log:
        lines.append(f"log          {s.log}" + (f" (FAILED: {s.log_error}; the part "
                                                 "written is readable)" if s.log_error else ""))
    return "\n".join(lines)


def _emcys(s: Summary) -> list[str]:
    """Each EMCY's code, with the manufacturer bytes raw where the drive is not ours (its
    fault reason is then unset)."""
    raw = s.emcy_manufacturer if s.drive_fault_reason is None else []
    return [c + (f" [{raw[i]}]" if i < len(raw) else "") for i, c in enumerate(s.emcy)]


def _pct(x: float) -> str:
    return "n/a" if not np.isfinite(x) else f"{x * 100:.1f} %"


def _us(x: float) -> str:
    return "n/a" if x != x else f"{x * 1e6:.0f} us"


def _g(x: float | None) -> str:
    return "n/a" if x is None else f"{x:.6g}"
