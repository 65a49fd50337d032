"""The stream's summary: its JSON keys are a contract (docs/hil.md)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np


@dataclass
class Summary:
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
    warnings: list[str] = field(default_factory=list)
    cpu_s: float = 0.0
    wall_s: float = 0.0
    log: str | None = None
    log_error: str | None = None
    rejected_by: dict[str, int] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        return {k: (None if isinstance(v, float) and not np.isfinite(v) else v)
                for k, v in asdict(self).items()}
