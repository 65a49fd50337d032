"""What rounding the planner's setpoints to whole counts does (issue 28 item 7).

The planner's move is exact in 1/Q count (Q = N B_j: ``msic_codegen.planner.stages``); the
setpoint a drive receives is the nearest whole count, ``floor((x2 + Q) / (2 Q))``.  The
rounding error ``e_k = pos_k - x_k`` (at most half a count) is what a position loop that
follows the setpoints adds to the designed move.  Two figures, over a deterministic set of
distances (log-spaced over the planner's range):

- the **second difference** of the setpoints, ``pos_(k+1) - 2 pos_k + pos_(k-1)``
  (count/tick^2): the designed acceleration plus ``e``'s; where a_max is about one
  count/tick^2 it reaches 2 counts/tick^2, twice the limit, on some ticks of a move (a drive
  that differentiates its setpoints twice sees it);
- the **residual** the rounding leaves on the designed modes: a position loop that follows
  the setpoints linearly between ticks sees ``e``'s velocity steps ``Delta^2 e_k`` at the tick
  edges, which leave mode ``w`` with ``|sum_k Delta^2 e_k exp(-i w k T_s)| / v`` of an unshaped
  move's residual (``v`` the cruise velocity, count/tick; undamped: the bound for damped
  modes).

Pure: the Python twin's integers (:func:`msic_codegen.planner.stages.play_counts`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from msic_codegen.planner.stages import StageTables, plan_counts, play_counts

__all__ = ["ROUNDING_MOVES", "RoundingEffects", "rounding_effects"]

ROUNDING_MOVES = 24
"""Distances the figures are taken over (log-spaced over the planner's range)."""


@dataclass(frozen=True)
class RoundingEffects:
    """The worst of the sampled moves."""

    moves: int
    second_diff_max: int
    """Largest |second difference| of the setpoints, count/tick^2."""
    a_max_counts: float
    """a_max in count/tick^2."""
    ticks_over: int
    """Most ticks of one move whose |second difference| is above ``a_max_counts``."""
    residual_max: float
    """Largest residual the rounding alone leaves on a designed mode, of v/w."""
    residual_freq: float
    """Its mode, rad/s."""
    residual_distance: int
    """Its move's distance, counts."""

    def lines(self) -> list[str]:
        """The header's note on them (wrapped comment lines)."""
        import textwrap

        text = (f"rounding to whole counts (the setpoints of {self.moves} moves over the "
                f"range): second difference up to {self.second_diff_max} count/tick^2 "
                f"({self.second_diff_max / self.a_max_counts:.3g} x a_max) on up to "
                f"{self.ticks_over} ticks a move; the rounding alone leaves up to "
                f"{self.residual_max:.2g} of v/w at {self.residual_freq:.4g} rad/s (D = "
                f"{self.residual_distance} counts) on a position loop that follows the "
                "setpoints (the move itself is exact in 1/q)")
        return textwrap.wrap(text, 92, initial_indent="  ", subsequent_indent="  ")


def rounding_effects(st: StageTables, freqs: Any, rate: float, a_max: float,
                     counts_per_m: float, point: int = 0,
                     count: int = ROUNDING_MOVES) -> RoundingEffects:
    """The rounding's figures over ``count`` distances (module docstring).

    Parameters
    ----------
    st : StageTables
        The stored stages.
    freqs : array_like
        The designed modes at ``point``, rad/s.
    rate : float
        Ticks per second.
    a_max : float
        m/s^2.
    counts_per_m : float
        Drive counts per metre.
    point : int
        The operating point (a schedule's; 0 without one).
    count : int
        Distances.

    Returns
    -------
    RoundingEffects
    """
    w = np.asarray(freqs, dtype=float)
    a_c = a_max * counts_per_m / rate**2
    ds = np.unique(np.round(np.geomspace(st.dist_min, st.dist_max, count)).astype(np.int64))
    worst = (0, 0, 0.0, 0.0, 0)
    for d in (int(x) for x in ds):
        p = plan_counts(st, d, point)
        pb = play_counts(p)
        pos = np.asarray(pb.pos, dtype=np.int64)
        d2 = np.diff(np.concatenate(([0], pos)), 2)
        # the rounding error in 1/(2 Q) count, exactly (|e| <= Q: int64), then in counts
        num = 2 * p.q * pb.pos.astype(object) - _x2(pb, p.q)
        err = num.astype(np.int64) / (2.0 * p.q)
        de = np.diff(np.concatenate(([0.0], err, [0.0])), 2)
        k = np.arange(de.size)
        v = abs(d) / p.N
        res = np.abs(np.exp(-1j * np.outer(w / rate, k)) @ de) / v
        i = int(np.argmax(res))
        over = int(np.count_nonzero(np.abs(d2) > a_c * (1 + 1e-12)))
        worst = (max(worst[0], int(np.max(np.abs(d2)))), max(worst[1], over),
                 *((float(res[i]), float(w[i]), d) if res[i] > worst[2] else worst[2:]))
    return RoundingEffects(int(ds.size), worst[0], a_c, worst[1], worst[2], worst[3], worst[4])


def _x2(pb: Any, q: int) -> Any:
    """The exact doubled position x2 (1/(2 Q) count) per setpoint, from the velocity and
    acceleration the playback carries (``x2_(k+1) = x2_k + 2 v_k + a_k``)."""
    v = pb.vi.astype(object) * q + pb.vf.astype(object)
    a = pb.acc.astype(object)
    out = np.empty(v.size, dtype=object)
    out[0] = 0
    out[1:] = np.cumsum(2 * v[:-1] + a[:-1])
    return out
