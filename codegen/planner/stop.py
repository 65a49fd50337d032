"""The shaped stop of a planned move (issue 28 item 2): ``<p>_move_stop`` and its twin.

A move on stage j (``m`` steps ``b_k`` of ``n`` ticks: accelerate, cruise at ``D / N``,
the mirrored decelerate; :mod:`msic_codegen.planner.stages`) asked to stop at tick
``k_s`` (the next setpoint's) is stopped by *superposing* a negated copy of its own
acceleration stage, started at a tick ``s >= k_s``, on the move as if it cruised for
ever after accelerating.  Both parts are complete zero-vibration stages (the paper's
Eq. 6-7: each leaves every designed mode at rest), the system is linear, so their sum
leaves every designed mode at rest too, exactly in the integers the player plays; its
velocity is ``D / N - D / N = 0`` from tick ``s + m n`` on, where it rests at
``D s / N`` counts.  No modal state is tracked or solved for: the cancelling move of
:mod:`msic.core.cancel` from the state the move leaves at ``s`` *is* this copy.

The start ``s``:

- in the cruise: ``s = k_s`` (the copy is the move's own deceleration, begun early);
- in the deceleration: nothing changes (the move's own end is the shortest shaped
  stop from there);
- in the acceleration: the first step boundary ``s = J n >= k_s`` at which the sum's
  steps ``c_i = b_i [i < m] - b_(i - J)`` and velocities stay within the move's own
  peaks (``max |b|`` and ``max |V|``, ``V_i`` the stage's velocity at its step
  boundaries): then the sum keeps ``a_max`` and ``v_max`` as the move does.  A stage
  whose steps change sign (multi-mode stages do) can exceed them for some ``J``;
  ``J = m`` (the cruise's first tick) always qualifies.

The stop is bounded: the starts that keep the peaks are found at the plan (``m^2`` step
comparisons, a 64-bit mask in the move: a stage of more than 64 steps waits for the cruise
past its 63rd), so ``<p>_move_stop`` looks up at most ``m`` bits and makes two 64-bit
divisions, none per tick; a table loaded after the plan changes nothing.

Vocabulary: ``k_s`` the tick the stop is asked at, ``s`` (``start``) the tick the copy
starts, ``ticks`` the stopped move's last setpoint, ``end`` its rest position (counts,
relative to the move's start).  Pure functions and frozen dataclasses.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from msic.errors import InputError
from msic_codegen.planner.stages import CountsPlan, PlanPlayback, tick_accel

__all__ = ["StopPlan", "play_stop", "stop_counts", "stop_fits"]


@dataclass(frozen=True)
class StopPlan:
    """A planned move stopped at tick ``at`` (the C's ``<p>_stop_t`` and the setpoints)."""

    plan: CountsPlan
    at: int
    """The tick the stop was asked at (the next setpoint's k)."""
    start: int
    """The tick the negated stage starts (``ticks - m n``; the deceleration's own start where
    the stop came in it)."""
    ticks: int
    """The stopped move's last setpoint: at rest on ``end`` from there."""
    end: int
    """Rest position, counts relative to the move's start (round half up of ``D s / N``)."""
    accel: np.ndarray
    """Acceleration over each tick ``0..ticks`` (the last: 0), 1/Q count/tick^2 (object);
    empty for a stop before the first setpoint (the move then plays nothing)."""


def stop_fits(shape: tuple[int, ...], j: int) -> bool:
    """Whether the negated stage started ``j`` steps into the acceleration keeps the move's
    own peaks (the module docstring; ``j >= m``: no overlap, always).

    Parameters
    ----------
    shape : tuple of int
        The stage's ``m`` steps ``b``.
    j : int
        Steps of the acceleration played when the copy starts (1..m).

    Returns
    -------
    bool
    """
    b = [int(x) for x in shape]
    m = len(b)
    if j >= m:
        return True
    if j >= 64:                         # the C's mask has 64 bits: past them, the cruise
        return False
    b_peak = max(abs(x) for x in b)
    v = np.cumsum([0, *b]).tolist()
    v_peak = max(abs(x) for x in v)
    w = v[j]
    for i in range(j, j + m):
        c = (b[i] if i < m else 0) - b[i - j]
        w += c
        if abs(c) > b_peak or abs(w) > v_peak:
            return False
    return True


def stop_counts(plan: CountsPlan, at: int) -> StopPlan:
    """The move the C's ``<p>_move_stop`` makes of ``plan`` asked to stop at tick ``at``.

    Parameters
    ----------
    plan : CountsPlan
        The planned move (:func:`msic_codegen.planner.stages.plan_counts`).
    at : int
        The next setpoint's tick, ``0 <= at <= plan.ticks``.

    Returns
    -------
    StopPlan

    Raises
    ------
    InputError
        ``at`` outside the move.
    """
    m, n, N, d = len(plan.accel), plan.n, plan.N, plan.distance
    if not 0 <= at <= plan.ticks:
        raise InputError("at", at, f"a tick of the move, 0..{plan.ticks}")
    own = np.concatenate((tick_accel(plan), np.zeros(1, np.int64))).astype(object)
    if at == 0:                        # nothing played: nothing plays (no setpoint at all)
        return StopPlan(plan, 0, 0, 0, 0, np.zeros(0, dtype=object))
    if at >= N:                        # decelerating (or at the end): its own end
        return StopPlan(plan, at, N, plan.ticks, d, own)
    if at >= m * n:                    # cruising
        s = at
    else:
        j = at // n + (at % n != 0)
        while not stop_fits(plan.accel if d > 0 else tuple(-x for x in plan.accel), j):
            j += 1
        s = j * n
    ticks = s + m * n
    acc = np.zeros(ticks + 1, dtype=object)
    stage = np.repeat(np.asarray(plan.accel, dtype=object), n)
    acc[:m * n] += stage
    acc[s:s + m * n] -= stage
    end = (2 * d * s + N) // (2 * N)
    return StopPlan(plan, at, s, ticks, end, acc)


def play_stop(stop: StopPlan) -> PlanPlayback:
    """Every setpoint ``0..ticks`` of the stopped move, exact (as :func:`play_counts`).

    Parameters
    ----------
    stop : StopPlan

    Returns
    -------
    PlanPlayback
    """
    ao = stop.accel
    if ao.size == 0:
        e = np.zeros(0, dtype=object)
        return PlanPlayback(e, e, e, np.zeros(0, np.int64), stop.plan.q)
    v = np.concatenate(([0], np.cumsum(ao[:-1]))).astype(object)
    x2 = np.concatenate(([0], np.cumsum(2 * v[:-1] + ao[:-1]))).astype(object)
    q = stop.plan.q
    return PlanPlayback((x2 + q) // (2 * q), v // q, v % q, ao.astype(np.int64), q)
