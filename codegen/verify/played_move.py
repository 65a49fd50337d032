"""A planner move as a harness printed it, judged on its own: what every planner check shares.

The harness prints a played move as its acceleration runs (``<tag>a ACC COUNT``, the
accelerations in 1/Q count/tick^2 and how many setpoints held each) and its end
(``<tag>e POS SETPOINTS HASH``).  :func:`judge_move` checks those against the limits
(exact rationals) and the designed modes' residual after the move (the closed-form modal
state of the printed accelerations, :data:`PLANNER_RESIDUAL_LIMIT`);
:func:`played_lines` prints a Python playback the same way.

Pure functions; nothing here does I/O.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import numpy as np

from msic.core.modal import modal_state
from msic.core.profile import Profile
from msic_codegen.planner.stages import setpoint_hash
from msic_codegen.spec.table import DriveTable

__all__ = ["PLANNER_RESIDUAL_LIMIT", "PlannerCheck", "hex64", "judge_move", "played_lines",
           "run_lines", "signed_hex"]

PLANNER_RESIDUAL_LIMIT = 1e-9
"""Largest residual (amplitude * w / v) a planned move may leave, any designed mode."""


@dataclass
class PlannerCheck:
    """The planner's moves, judged; figures are the worst over the moves."""

    ok: bool = False
    reasons: list[str] = field(default_factory=list)
    moves: int = 0
    refused: int = 0
    ticks: int = 0
    worst_residual: float = 0.0
    worst_accel: float = 0.0
    """Largest |acceleration| / a_max."""
    worst_velocity: float = 0.0
    """Largest |velocity| / v_max."""
    longest_move_ticks: int = 0
    min_ticks_moves: int = 0
    """``<p>_plan_min_ticks`` moves checked (``min_ticks_cases``, refusals included)."""
    stops: int = 0
    """Shaped stops checked (``msic_codegen.verify.stop_check.stop_cases``)."""
    stop_wait_ticks: int = 0
    """The most ticks a stop in the acceleration waited for its start (a step boundary that
    keeps the limits)."""
    stop_ticks_saved: int = 0
    """The most ticks a stop took off its move."""
    images: int = 0
    """Table images the C loaded or refused as the Python planner expects (0: not run)."""

    def figures(self) -> dict[str, Any]:
        """The JSON the validator reports under ``planner``."""
        return {"ok": self.ok, "moves": self.moves, "refused": self.refused,
                "setpoints": self.ticks, "worst_residual": self.worst_residual,
                "worst_accel_fraction": self.worst_accel,
                "worst_velocity_fraction": self.worst_velocity,
                "longest_move_ticks": self.longest_move_ticks,
                "min_ticks_moves": self.min_ticks_moves, "stops": self.stops,
                "stop_wait_ticks": self.stop_wait_ticks,
                "stop_ticks_saved": self.stop_ticks_saved, "images": self.images}


def signed_hex(tok: str) -> int:
    """A printed 64-bit hex word as a signed integer.

    Parameters
    ----------
    tok : str
        Up to 16 hex digits, two's complement.

    Returns
    -------
    int
    """
    v = int(tok, 16)
    return v - (1 << 64) if v >= 1 << 63 else v


def judge_move(tab: DriveTable, d: int, q: int, v_move: Fraction, runs: list[tuple[int, int]],
           chk: PlannerCheck, a_lim: Fraction, v_lim: Fraction, w: np.ndarray,
           z: np.ndarray) -> str | None:
    """The move's own checks from what was printed: limits and the residual of modes ``w``, ``z``
    (``v_move``: D / N count/tick); None, or what is wrong (``chk``'s worst figures updated).

    Parameters
    ----------
    tab : DriveTable
        The table (rate, counts per metre).
    d, q : int
        The planned distance (counts) and the move's unit Q.
    v_move : Fraction
        The move's cruise velocity, count/tick (the residual's scale).
    runs : list of (int, int)
        The accelerations played, 1/Q count/tick^2, and how many setpoints held each (the
        last setpoint's included).
    chk : PlannerCheck
        Its worst figures are updated.
    a_lim, v_lim : Fraction
        a_max and v_max in count/tick^2 and count/tick.
    w, z : ndarray
        The designed modes (rad/s) and damping ratios.

    Returns
    -------
    str or None
    """
    acc = np.array([a for a, _ in runs], dtype=object)
    cnt = np.array([c for _, c in runs], dtype=np.int64)
    peak_a = max(abs(int(a)) for a in acc)
    vel = np.cumsum(acc * cnt.astype(object))                  # at the end of each run, 1/Q
    peak_v = max(abs(int(v)) for v in vel)
    chk.worst_accel = max(chk.worst_accel, float(Fraction(peak_a, q) / a_lim))
    chk.worst_velocity = max(chk.worst_velocity, float(Fraction(peak_v, q) / v_lim))
    if Fraction(peak_a, q) > a_lim or Fraction(peak_v, q) > v_lim:
        return f"D={d}: exceeds a_max or v_max"
    if vel[-1] != 0:
        return f"D={d}: does not end at rest"
    rate, c = tab.rate, tab.counts_per_m
    held = cnt.copy()
    held[-1] -= 1                     # the last setpoint is the rest after the move
    keep = held > 0
    si = np.array([float(Fraction(int(a), q)) for a in acc[keep]]) * (rate**2 / c)   # m/s^2
    edges = np.concatenate(([0], np.cumsum(held[keep]))) / rate
    amp = modal_state(Profile(edges, si), w, z).amplitude
    res = float(np.max(amp * w / (float(v_move) * rate / c)))
    chk.worst_residual = max(chk.worst_residual, res)
    if res > PLANNER_RESIDUAL_LIMIT:
        return f"D={d}: residual {res:.3g} of v/w (limit {PLANNER_RESIDUAL_LIMIT:g})"
    return None


def hex64(v: int) -> str:
    """A 64-bit word as the harness prints it (16 hex digits, two's complement).

    Parameters
    ----------
    v : int
        A signed 64-bit value.

    Returns
    -------
    str
    """
    return f"{v & (2**64 - 1):016X}"


def run_lines(tag: str, acc: np.ndarray) -> list[str]:
    """Accelerations as the harness prints them, run by run (``<tag>a ACC COUNT``).

    Parameters
    ----------
    tag : str
        The lines' first letter.
    acc : ndarray
        One acceleration per setpoint, 1/Q count/tick^2.

    Returns
    -------
    list of str
    """
    if acc.size == 0:
        return []
    cut = np.flatnonzero(np.diff(acc) != 0) + 1
    starts, ends = np.concatenate(([0], cut)), np.concatenate((cut, [acc.size]))
    return [f"{tag}a {hex64(int(acc[a]))} {b - a}" for a, b in zip(starts, ends, strict=True)]


def played_lines(tag: str, pb: Any, ticks: int) -> list[str]:
    """A played move as the harness prints it: its acceleration runs (``<tag>a``) and its end
    (``<tag>e``: last position, setpoints, hash).

    Parameters
    ----------
    tag : str
        The lines' first letter.
    pb : PlanPlayback
        The setpoints.
    ticks : int
        The move's last setpoint's tick.

    Returns
    -------
    list of str
    """
    return [*run_lines(tag, pb.acc), f"{tag}e {pb.pos[-1]} {ticks + 1} {setpoint_hash(pb):08X}"]
