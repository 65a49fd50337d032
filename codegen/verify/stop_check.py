"""The C planner's shaped stops, as a harness printed them, checked (issue 28 item 2).

The harness (``templates/harness.c.j2``) plans each case of :func:`stop_cases`, plays it
to the stop's tick ``at``, calls ``<p>_move_stop`` and plays the rest; per case it prints
``qm D AT``, the accelerations played before the stop run by run (``qa ACC COUNT``), the
stop (``qs CODE START TICKS END``: the return code and the ``<p>_stop_t`` it filled in),
the accelerations after it, and the end (``qe POS SETPOINTS HASH``, over every setpoint).

:func:`check_stops` judges those lines two ways.  From the printed data alone
(:func:`~msic_codegen.verify.played_move.judge_move`): within ``a_max`` and ``v_max``
(exact), at rest at the end, every designed mode at rest (closed-form modal state of the
printed accelerations, residual * w / v of the move's cruise velocity at most
:data:`~msic_codegen.verify.played_move.PLANNER_RESIDUAL_LIMIT`), resting where the
stop said.  Against the Python twin (:mod:`msic_codegen.planner.stop`): the same start,
end tick and rest position, and every setpoint bit for bit (the hash).

Pure functions; nothing here does I/O.
"""

from __future__ import annotations

from fractions import Fraction
from typing import Any

import numpy as np

from msic_codegen.planner.stages import HASH_SEED, StageTables, plan_counts, setpoint_hash
from msic_codegen.planner.stop import play_stop, stop_counts
from msic_codegen.spec.table import DriveTable
from msic_codegen.verify.played_move import PlannerCheck, judge_move, run_lines, signed_hex

__all__ = ["STOP_CASES", "check_stops", "stop_cases", "stop_reference_lines"]

STOP_CASES = 200
"""Seeded random (distance, tick) stops each check plays, beside the special ticks."""


def stop_cases(st: StageTables, count: int = STOP_CASES,
               seed: int = 2802) -> list[tuple[int, int, int]]:
    """``(D, at, point)`` the harness stops: ``count`` seeded random distances (log-uniform
    over the range, either sign, the operating points in turn), each at a random tick of its
    move; then, on the longest and the shortest move, the ticks where the stop changes
    branch (0, 1, each step's boundary and the tick either side, the cruise's first and
    last, the deceleration's first, the last setpoint).

    Parameters
    ----------
    st : StageTables
        The stages.
    count : int
        Random cases.
    seed : int
        Their generator's seed.

    Returns
    -------
    list of (int, int, int)
    """
    rng = np.random.default_rng(seed)
    lo, hi = np.log(st.dist_min), np.log(st.dist_max)
    out: list[tuple[int, int, int]] = []
    for i in range(count):
        d = int(np.clip(round(float(np.exp(rng.uniform(lo, hi)))), st.dist_min, st.dist_max))
        d = -d if rng.random() < 0.5 else d
        point = i % st.points
        out.append((d, int(rng.integers(0, plan_counts(st, d, point).ticks + 1)), point))
    for d in (st.dist_max, -st.dist_min):
        p = plan_counts(st, d)
        m, n = len(p.accel), p.n
        ticks = {0, 1, m * n - 1, m * n, p.N - 1, p.N, p.ticks}
        ticks |= {k for j in range(1, m) for k in (j * n - 1, j * n, j * n + 1)}
        out += [(d, k, 0) for k in sorted(t for t in ticks if 0 <= t <= p.ticks)]
    return out


def stop_reference_lines(st: StageTables) -> list[str]:
    """The stop lines the harness would print, from the Python twin (same format).

    Parameters
    ----------
    st : StageTables
        The stages.

    Returns
    -------
    list of str
    """
    out: list[str] = []
    for d, at, point in stop_cases(st):
        sp = stop_counts(plan_counts(st, d, point), at)
        pb = play_stop(sp)
        out += [f"qm {d} {at}", *run_lines("q", pb.acc[:at]),
                f"qs 0 {sp.start} {sp.ticks} {sp.end}", *run_lines("q", pb.acc[at:])]
        out.append(f"qe {pb.pos[-1]} {sp.ticks + 1} {setpoint_hash(pb):08X}" if pb.pos.size
                   else f"qe 0 0 {HASH_SEED:08X}")
    return out


def _groups(lines: list[str]) -> list[dict[str, Any]]:
    groups: list[dict[str, Any]] = []
    for ln in lines:
        tok = ln.split()
        if tok and tok[0] == "qm":
            groups.append({"head": tok, "runs": [], "end": None, "stop": None})
        elif tok and tok[0] == "qs" and groups:
            groups[-1]["stop"] = tok
        elif tok and tok[0] == "qa" and groups:
            groups[-1]["runs"].append((signed_hex(tok[1]), int(tok[2])))
        elif tok and tok[0] == "qe" and groups:
            groups[-1]["end"] = tok
    return groups


def check_stops(lines: list[str], tab: DriveTable, chk: PlannerCheck, a_lim: Fraction,
                v_lim: Fraction) -> None:
    """Judge the harness's stop lines (the module docstring) into ``chk``.

    Parameters
    ----------
    lines : list of str
        The harness's output lines.
    tab : DriveTable
        The table (with ``stages``).
    chk : PlannerCheck
        Its reasons, stop counts and worst figures are updated.
    a_lim, v_lim : Fraction
        a_max and v_max in count/tick^2 and count/tick.
    """
    st = tab.stages
    assert st is not None
    sc = tab.schedule
    cases = stop_cases(st)
    groups = _groups(lines)
    if len(groups) != len(cases):
        chk.reasons.append(f"the harness stopped {len(groups)} moves, expected {len(cases)}")
        return
    for (d, at, point), g in zip(cases, groups, strict=True):
        plan = plan_counts(st, d, point)
        sp = stop_counts(plan, at)
        head, stop, end = g["head"], g["stop"], g["end"]
        want = [0, sp.start, sp.ticks, sp.end]
        if [int(x) for x in head[1:]] != [d, at] or stop is None \
                or [int(x) for x in stop[1:]] != want:
            chk.reasons.append(f"D={d} stopped at tick {at}: the C's (code, start, ticks, end) "
                               f"{None if stop is None else stop[1:]} differ from the "
                               f"Python's {want}")
            return
        pb = play_stop(sp)
        count = pb.pos.size
        if end is None or [int(end[1]), int(end[2])] != [sp.end if count else 0, count] \
                or int(end[3], 16) != (setpoint_hash(pb) if count else HASH_SEED):
            chk.reasons.append(f"D={d} stopped at tick {at}: the setpoints differ from the "
                               f"Python's ({None if end is None else end[1:]})")
            return
        if count:
            w, z = sc.modes(point) if sc is not None else (np.asarray(tab.freqs),
                                                            np.asarray(tab.zetas))
            problem = judge_move(tab, d, plan.q, Fraction(abs(d), plan.N), g["runs"], chk,
                                 a_lim, v_lim, w, z)
            if problem is not None:
                chk.reasons.append(f"stopped at tick {at}: {problem}")
                return
        chk.stops += 1
        chk.stop_wait_ticks = max(chk.stop_wait_ticks, max(sp.start - at, 0))
        chk.stop_ticks_saved = max(chk.stop_ticks_saved, plan.ticks - sp.ticks)

