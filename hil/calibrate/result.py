"""What a calibration session chose and measured: its options and its result (the JSON)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from msic.studies.calibration import CALIBRATE_RULE, DesignChoice, Prediction
from msic.studies.still import STILL_FRACTION

if TYPE_CHECKING:
    from msic.plant.identification.identify import Identification

__all__ = ["MIN_REDUCTION", "REST_WARN", "CalibrateOptions", "Calibration"]

REST_WARN = 0.15
"""A rest window above this fraction of the excitation's residual is reported."""
MIN_REDUCTION = 0.5
"""A session whose shaped move leaves more than half the excitation's residual (the
identified modes' part, ``_fit_rms``) is not verified: the command says so and exits 1."""


@dataclass(frozen=True)
class CalibrateOptions:
    """What the session does (defaults: the paper's nominal move)."""

    rate: float = 1000.0
    counts_per_m: float = 1e6
    a_max: float = 1.0
    v_max: float = 0.4
    distance: float = 1.5
    excitation: str = "trapezoid"
    record_s: float = 8.0
    window_s: float | None = None
    """Residual windows after each move, s [two periods of the slowest designed mode]."""
    signals: tuple[str, ...] = ("theta", "eta")
    fmin: float = 2.0
    """Lowest mode looked for, rad/s (a 2.5 m pendulum); the record holds two periods of it."""
    fmax: float = 60.0
    robust: str | None = None
    tol: float = 0.05
    max_modes: int | None = None
    """Most modes designed for [None: as many as the rule asks for]."""
    min_share: float = 0.02
    table: str = "drive_table.h"
    min_reduction: float = MIN_REDUCTION
    margin_s: float = 0.5
    """Lead of a computed move's first tick over the stream when it is added."""


@dataclass
class Calibration:
    """What the session measured and chose; ``to_json`` keys are the command's contract."""

    options: CalibrateOptions
    excitation_ticks: int = 0
    record: tuple[np.ndarray, np.ndarray] | None = None
    identification: Identification | None = None
    designed: np.ndarray | None = None
    choice: DesignChoice | None = None
    table_summary: dict[str, Any] = field(default_factory=dict)
    cancel_ticks: int = 0
    observed_at: int = 0
    """The stream tick at which the load's state for the way back was measured."""
    windows: dict[str, tuple[int, int]] = field(default_factory=dict)
    """Stream ticks (first, last) of each measured window: before, rest, after."""
    measured: dict[str, dict[str, float]] = field(default_factory=dict)
    traces: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    """Each window's (times from its first tick, s; signals (S, n))."""
    compute_s: float = 0.0
    refined: bool = False
    """The modes are the output-error fit's (the excitation known), not the free response's."""
    source: Any = None
    """Where the signals were read (:mod:`msic_hil.calibrate.sources`)."""
    ignored: np.ndarray | None = None
    """Identified modes not credible (:func:`msic.studies.calibration.credible_modes`): left
    out of the design and the cancelling move."""
    predicted: Prediction | None = None
    """What the design predicts it leaves of the identified modes, per signal."""
    history: str | None = None
    """What the fits took as the axis' motion: ``position actual 0x6064`` or ``targets``."""
    worker_output: list[str] = field(default_factory=list)
    """What the design worker printed (a native library's messages), shown as warnings."""

    @property
    def _win(self) -> int:
        """Samples in the window after the shaped move (an external log's own count)."""
        if "after" in self.traces:
            return int(self.traces["after"][1].shape[1])
        a, b = self.windows.get("after", (0, 0))
        return b - a + 1

    def verified(self, reduction: dict[str, float | None] | None) -> bool:
        """Whether every signal's identified part fell by at least ``options.min_reduction``."""
        if not reduction:
            return False
        return all((reduction.get(f"{n}_fit_rms") or 0.0) >= self.options.min_reduction
                   for n in self.options.signals)

    def warnings(self) -> list[str]:
        """What a reader of the figures should know: a load not at rest before the shaped
        move, a residual at the sensors' noise floor."""
        out: list[str] = [f"the design worker printed: {w}" for w in self.worker_output]
        b, r, a = (self.measured.get(k) for k in ("before", "rest", "after"))
        ident = self.identification
        if ident is not None and self.ignored is not None:
            from msic.plant.identification.identify import U90

            for i in self.ignored:
                out.append(f"mode {ident.freqs[i]:.4g} rad/s (zeta {ident.zetas[i]:.2g}, +-"
                           f"{U90 * ident.freqs_std[i] / ident.freqs[i]:.0%}) is not credible: "
                           "left out of the design and the cancelling move")
        for n in self.options.signals:
            floor = 0.0 if ident is None else float(ident.residual_rms[
                self.options.signals.index(n)]) * (np.sqrt(2 * np.log(max(self._win, 2))) + 0.5)
            if b and r and r[n] > max(REST_WARN * b[n], floor):
                out.append(f"{n}: the load was not at rest before the shaped move "
                           f"({r[n]:.3g} against {b[n]:.3g} after the excitation): the "
                           "residual after it includes what was left")
            if a and ident is not None and a[n] <= floor:
                out.append(f"{n}: the residual after the shaped move ({a[n]:.3g}) is at the "
                           f"sensors' noise floor (the largest of {self._win} noise samples, "
                           f"~{floor:.3g}): {n}_fit_rms, the identified modes' part, is the "
                           "figure to compare")
        return out

    def _predicted_json(self) -> dict[str, Any]:
        """The design's prediction: per signal the reduction, the residual left, the TORB
        reference and what the rule allows, and each left-out mode's share."""
        p, sig = self.predicted, self.options.signals
        if p is None:
            return {"predicted_reduction": None}

        def per(a: np.ndarray) -> dict[str, float]:
            return dict(zip(sig, np.asarray(a, dtype=float).tolist(), strict=True))

        at = {int(m): k for k, m in enumerate(np.asarray(p.modes))}
        ident = self.identification
        left = [{"mode": i, "freq": None if ident is None else float(ident.freqs[i]),
                 "predicted_residual": per(p.per_mode[:, at[i]])}
                for i in p.left_out(self.designed if self.designed is not None else [])]
        return {"predicted_reduction": per(p.reduction), "predicted_residual": per(p.residual),
                "reference_residual": per(p.reference), "allowed_residual": per(p.allowed),
                "mode_rule": CALIBRATE_RULE.format(pct=100 * STILL_FRACTION),
                "mode_rule_met": p.met, "left_out": left}

    def to_json(self) -> dict[str, Any]:
        o = self.options
        ident, ch = self.identification, self.choice
        out: dict[str, Any] = {
            "excitation": {"name": o.excitation, "ticks": self.excitation_ticks,
                           "distance_m": o.distance, "a_max": o.a_max, "v_max": o.v_max},
            "record": {"seconds": o.record_s, "rate_hz": o.rate, "signals": list(o.signals),
                       "history": self.history},
            "modes": None, "uncertainty": None, "design": None,
            "table": o.table if self.table_summary else None,
            "residual_before": self.measured.get("before"),
            "residual_after": self.measured.get("after"),
            "rest_before_shaped": self.measured.get("rest"),
            "reduction": None,
            "noise_rms": None,
            "compute_s": self.compute_s,
            "warnings": self.warnings(),
            "signal_source": None if self.source is None else self.source.to_json(),
        }
        if ident is not None:
            out["modes"] = ident.to_json()
            if self.refined:
                out["modes"]["method"] += ("; refined by an output-error fit on the excitation "
                                           "and the record, the axis' motion known")
            out["noise_rms"] = dict(zip(o.signals, ident.residual_rms.tolist(), strict=True))
            from msic.plant.identification.identify import U90

            u = U90 * ident.freqs_std
            out["uncertainty"] = {"freqs_90_rad_s": _finite(u),
                                  "relative_90": _finite(u / ident.freqs), "k": U90,
                                  "fit": "output-error" if self.refined else "free-response"}
        if ch is not None and self.designed is not None:
            out["design"] = {"robust": ch.robust, "band": list(ch.band),
                             "freqs": ch.freqs.tolist(), "zeta": ch.zetas.tolist(),
                             "modes_used": self.designed.tolist(),
                             "tau_a": ch.move.tau_a, "T": ch.move.T, "reason": ch.reason,
                             "insensitive_ranges": {k: [list(r) for r in v]
                                                    for k, v in ch.ranges.items()},
                             "times": ch.times, "cancel_ticks": self.cancel_ticks,
                             **self._predicted_json(),
                             "state_observed_at_tick": self.observed_at}
        b, a = self.measured.get("before"), self.measured.get("after")
        if b and a:
            out["reduction"] = {k: (1 - a[k] / b[k]) if b[k] > 0 else None for k in b}
        out["verified"] = self.verified(out["reduction"])
        return out


def _finite(a: np.ndarray) -> list[float | None]:
    return [float(x) if np.isfinite(x) else None for x in np.asarray(a, dtype=float)]
