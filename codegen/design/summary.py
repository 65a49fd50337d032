"""The design summary :func:`msic_codegen.design.service.generate` hands back, typed.

:class:`TableSummary` holds what ``msic-codegen --json`` prints (less ``output``,
``bytes`` and a split library's ``source``, ``source_bytes``, which the command line adds
when it writes the files); :meth:`TableSummary.to_json` gives that dict, its keys in the
order printed.  It reads as that dict too (a read-only mapping: ``summary["rate"]``,
``dict(summary)``), so callers of the dict it replaces keep working.

Units: m, m/s, m/s^2, m/s^3, s, rad/s, Hz; residuals per mode normalized as amplitude *
w / v_cruise (0: at rest; 1: an unshaped velocity step).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from functools import cached_property
from typing import Any

__all__ = ["RESIDUAL_NOTE", "ContinuousSummary", "CountsSummary", "ScheduleSummary",
           "TableSummary"]


@dataclass(frozen=True)
class ContinuousSummary:
    """The continuous MSIC of the same inputs (``continuous``)."""

    tau_a: float
    T: float
    v_cruise: float

    def to_json(self) -> dict[str, Any]:
        """The ``continuous`` object of ``--json``.

        Returns
        -------
        dict
        """
        return {"tau_a": self.tau_a, "T": self.T, "v_cruise": self.v_cruise}


@dataclass(frozen=True)
class CountsSummary:
    """An int32 table's integer steps (``accel_q`` in 1/``q_scale`` count/tick^2)."""

    accel_q: list[int]
    q_scale: int
    target_counts: int
    accel_resolution: float
    """One unit of the binding step, relative to it."""

    def to_json(self) -> dict[str, Any]:
        """Its keys of ``--json``, in order.

        Returns
        -------
        dict
        """
        return {"accel_q": self.accel_q, "q_scale": self.q_scale,
                "target_counts": self.target_counts, "accel_resolution": self.accel_resolution}


@dataclass(frozen=True)
class ScheduleSummary:
    """The planner's operating points (``--schedule``): its grid and what it leaves."""

    h_over_w: list[float]
    l_over_h: list[float]
    points: int
    residual_bound: float
    """The largest residual between grid points it leaves."""
    bound_asked: float
    default_point: int
    stages: list[int]
    """Stages per point."""

    def to_json(self) -> dict[str, Any]:
        """The ``schedule`` object of ``--json``.

        Returns
        -------
        dict
        """
        return {"h_over_w": self.h_over_w, "l_over_h": self.l_over_h, "points": self.points,
                "residual_bound": self.residual_bound, "bound_asked": self.bound_asked,
                "default_point": self.default_point, "stages": self.stages}


RESIDUAL_NOTE = ("per mode: amplitude * w / v_cruise (fraction of an unshaped velocity step's); "
                 "residual_abs_m: amplitude per unit participation, m")
"""What ``residual`` and ``residual_abs_m`` are (the summary's ``residual_note``)."""


@dataclass(frozen=True)
class TableSummary(Mapping[str, Any]):
    """The table written and its design, as ``msic-codegen --json`` prints it.

    Field names follow the keys but for ``dtype`` (``type``), ``fmt`` (``format``) and
    ``alt`` / ``residual_alt`` (``residual_<alt>``: the residuals of the other
    quantization, ``round`` for an exact table, else ``exact``).  ``counts``,
    ``count_resolution``, ``planner``, ``schedule`` and ``mode_choice`` are printed only when
    set.
    """

    rate: int
    freqs: list[float]
    zeta: list[float]
    virtual_freqs: list[float]
    robust: str
    quantize: str
    units: str
    dtype: str
    fmt: str
    prefix: str
    m: int
    step_ticks: int
    step_lengths: list[int]
    accel: list[float]
    ticks_accel: int
    ticks_cruise: int
    ticks_total: int
    tau_a: float
    T: float
    v_cruise: float
    distance: float
    distance_played: float
    a_max: float
    v_max: float
    j_max: float | None
    jerk_peak: float
    eta_max: float | None
    theta_max: float | None
    limited_by: str
    residual: list[float]
    residual_abs_m: list[float]
    alt: str
    residual_alt: list[float]
    continuous: ContinuousSummary
    cost_ticks: float
    cost_bound_ticks: float
    counts_per_m: float
    crc32: str
    """``0x`` and eight hex digits."""
    warnings: list[str]
    counts: CountsSummary | None = None
    count_resolution: float | None = None
    """Half a count over the smallest unshaped residual v/w (``--units counts``)."""
    planner: dict[str, Any] | None = None
    """:func:`msic_codegen.planner.stages.planner_summary` (``--distance-range``)."""
    schedule: ScheduleSummary | None = None
    mode_choice: dict[str, Any] | None = None
    """:meth:`msic.studies.still.ModeChoice.to_json` (``--plant-modes auto``)."""

    def to_json(self) -> dict[str, Any]:
        """The summary as ``--json`` prints it (less ``output``, ``bytes``), keys in order.

        Returns
        -------
        dict of str to Any
            A new dict each call.
        """
        out: dict[str, Any] = {
            "rate": self.rate, "freqs": self.freqs, "zeta": self.zeta,
            "virtual_freqs": self.virtual_freqs, "robust": self.robust,
            "quantize": self.quantize, "units": self.units, "type": self.dtype,
            "format": self.fmt, "prefix": self.prefix, "m": self.m,
            "step_ticks": self.step_ticks, "step_lengths": self.step_lengths,
            "accel": self.accel, "ticks_accel": self.ticks_accel,
            "ticks_cruise": self.ticks_cruise, "ticks_total": self.ticks_total,
            "tau_a": self.tau_a, "T": self.T, "v_cruise": self.v_cruise,
            "distance": self.distance, "distance_played": self.distance_played,
            "a_max": self.a_max, "v_max": self.v_max, "j_max": self.j_max,
            "jerk_peak": self.jerk_peak, "eta_max": self.eta_max, "theta_max": self.theta_max,
            "limited_by": self.limited_by, "residual": self.residual,
            "residual_abs_m": self.residual_abs_m, "residual_note": RESIDUAL_NOTE,
            f"residual_{self.alt}": self.residual_alt,
            "continuous": self.continuous.to_json(), "cost_ticks": self.cost_ticks,
            "cost_bound_ticks": self.cost_bound_ticks, "counts_per_m": self.counts_per_m,
            "crc32": self.crc32, "warnings": self.warnings,
        }
        if self.counts is not None:
            out.update(self.counts.to_json())
        if self.count_resolution is not None:
            out["count_resolution"] = self.count_resolution
        if self.planner is not None:
            out["planner"] = self.planner
        if self.schedule is not None:
            out["schedule"] = self.schedule.to_json()
        if self.mode_choice is not None:
            out["mode_choice"] = self.mode_choice
        return out

    @cached_property
    def _json(self) -> dict[str, Any]:
        return self.to_json()

    def __getitem__(self, key: str) -> Any:
        return self._json[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._json)

    def __len__(self) -> int:
        return len(self._json)
