"""The C planner's moves, as a harness printed them, checked against the limits and the modes.

The harness (``templates/harness.c.j2``, the planner part) plans every distance
of :func:`planner_distances` with ``<p>_plan`` and plays it with
``<p>_move_next``; per move it prints the plan (``pm D stage n ticks Q``), the
accelerations the player emitted run by run (``pa ACC COUNT``), every setpoint
for the first :data:`FULL_MOVES` moves (``ps POS VI VF ACC``) and the end
(``pe POS SETPOINTS HASH``, the hash over every setpoint of the move); a refused
distance prints ``px D CODE SETPOINTS``.

:func:`check_planner` judges that text two ways.  From the printed data alone:
the last setpoint is D, every acceleration within ``a_max`` and every velocity
within ``v_max`` (exact rationals), and every designed mode at rest after the
move (residual amplitude * w / v from the printed accelerations,
<= :data:`PLANNER_RESIDUAL_LIMIT`).  Against the Python planner
(:mod:`msic_codegen.planner.stages`): the same plan, the same runs, and every setpoint
bit for bit (the hash, and the full dumps).  The ``<p>_plan_min_ticks`` moves and the
shaped stops (:mod:`msic_codegen.verify.stop_check`) are judged the same way.

Pure functions; nothing here does I/O.
"""

from __future__ import annotations

from fractions import Fraction
from typing import TYPE_CHECKING, Any

import numpy as np

from msic.errors import InputError
from msic_codegen.encoding.counts import INT32_MAX
from msic_codegen.planner.schedule import ScheduleTables
from msic_codegen.planner.stages import (
    ERR_POINT,
    ERR_RANGE,
    StageTables,
    plan_counts,
    play_counts,
    setpoint_hash,
)
from msic_codegen.spec.table import DriveTable
from msic_codegen.verify.played_move import (
    PLANNER_RESIDUAL_LIMIT,
    PlannerCheck,
    hex64,
    judge_move,
    played_lines,
    signed_hex,
)
from msic_codegen.verify.stop_check import check_stops, stop_reference_lines

if TYPE_CHECKING:
    from msic_codegen.verify.report import ValidationReport

__all__ = ["FULL_MOVES", "PLANNER_MOVES", "PLANNER_RESIDUAL_LIMIT", "PlannerCheck",
           "check_planner", "min_ticks_cases", "planner_checks", "planner_distances",
           "reference_output", "report_planner", "schedule_probes"]

PLANNER_MOVES = 1000
"""In-range distances each check plans (plus the range's ends and refusals)."""
FULL_MOVES = 4
"""Moves whose every setpoint the harness prints (the rest: runs and a hash)."""


def planner_distances(st: StageTables, count: int = PLANNER_MOVES,
                      seed: int = 13) -> tuple[list[int], list[int]]:
    """The distances a harness plans: (in range, out of range).

    In range: both ends with both signs, then ``count`` drawn (seeded) half
    uniformly and half log-uniformly over ``dist_min..dist_max``, random signs.
    Out of range: 0, one count short of the range and one past it, both signs,
    and the int32 extremes.

    Parameters
    ----------
    st : StageTables
        The planner's stages.
    count : int
        Random distances.
    seed : int
        The generator's seed.

    Returns
    -------
    (list of int, list of int)
    """
    rng = np.random.default_rng(seed)
    lo, hi = st.dist_min, st.dist_max
    half = count // 2
    mags = np.concatenate((rng.integers(lo, hi + 1, half),
                           np.round(np.exp(rng.uniform(np.log(lo), np.log(hi), count - half)))))
    mags = np.clip(mags, lo, hi).astype(np.int64)
    signs = rng.choice(np.array([-1, 1]), count)
    inside = [lo, -lo, hi, -hi, *(int(x) for x in mags * signs)]
    outside = [0, lo - 1, -(lo - 1), hi + 1, -(hi + 1), INT32_MAX, -INT32_MAX - 1]
    return inside, [d for d in outside if not lo <= abs(d) <= hi]


def min_ticks_cases(st: StageTables) -> list[tuple[int, int, int]]:
    """``(D, n_min, point)`` the harness plans with ``<p>_plan_min_ticks``: for distances at
    both ends of the range and between, on every operating point in turn, ``n_min`` of 0,
    one below, at and one above the fewest ticks, 37 above, three times it, and one no stage
    can be stretched to (2^32 - 1: refused).

    Parameters
    ----------
    st : StageTables
        The stages.

    Returns
    -------
    list of (int, int, int)
    """
    lo, hi = st.dist_min, st.dist_max
    mid = int(round(np.sqrt(float(lo) * float(hi))))
    out = []
    for i, d in enumerate((lo, -hi, mid, -(lo + hi) // 2)):
        point = i % st.points
        fewest = plan_counts(st, d, point).ticks
        for n_min in (0, fewest - 1, fewest, fewest + 1, fewest + 37, 3 * fewest, 2**32 - 1):
            out.append((d, max(n_min, 0), point))
    return out


def _check_min_ticks(lines: list[str], tab: DriveTable, chk: PlannerCheck,
                     a_lim: Fraction, v_lim: Fraction) -> None:
    """The ``<p>_plan_min_ticks`` moves: each the Python plan's integers and setpoints, at
    least ``max(n_min, the fewest)`` ticks, within the limits, at rest on the target with
    every designed mode at rest (:func:`~msic_codegen.verify.played_move.judge_move`); a
    length no stage can take refused with ``ERR_RANGE`` and nothing played."""
    st = tab.stages
    assert st is not None
    sc = tab.schedule
    cases = min_ticks_cases(st)
    moves: list[dict[str, Any]] = []
    for ln in lines:
        tok = ln.split()
        if tok and tok[0] in ("tm", "tx"):
            moves.append({"head": tok, "runs": [], "end": None})
        elif tok and tok[0] == "ta" and moves:
            moves[-1]["runs"].append((signed_hex(tok[1]), int(tok[2])))
        elif tok and tok[0] == "te" and moves:
            moves[-1]["end"] = tok
    if len(moves) != len(cases):
        chk.reasons.append(f"the harness planned {len(moves)} moves with a fewest tick count, "
                           f"expected {len(cases)}")
        return
    for (d, n_min, point), mv in zip(cases, moves, strict=True):
        try:
            ref = plan_counts(st, d, point, n_min)
        except InputError:
            ref = None
        head = mv["head"]
        if ref is None:
            if head[0] != "tx" or int(head[3]) != ERR_RANGE or int(head[4]) != 0:
                chk.reasons.append(f"D={d} in at least {n_min} ticks: expected ERR_RANGE and "
                                   f"no motion, got {' '.join(head)}")
                return
            chk.min_ticks_moves += 1
            continue
        fewest = plan_counts(st, d, point).ticks
        if head[0] != "tm":
            chk.reasons.append(f"D={d} in at least {n_min} ticks: refused ({' '.join(head)})")
            return
        _, dd, nn, stage, n, ticks, qhex = head
        got = (int(dd), int(nn), int(stage), int(n), int(ticks), int(qhex, 16))
        if got != (d, n_min, ref.stage, ref.n, ref.ticks, ref.q):
            chk.reasons.append(f"D={d} in at least {n_min} ticks: the C plan {got} differs from "
                               "the Python plan")
            return
        if ref.ticks < max(n_min, fewest):
            chk.reasons.append(f"D={d} in at least {n_min} ticks: {ref.ticks} ticks, fewer "
                               f"than max(n_min, {fewest})")
            return
        end = mv["end"]
        pb = play_counts(ref)
        w, z = sc.modes(point) if sc is not None else (np.asarray(tab.freqs),
                                                       np.asarray(tab.zetas))
        v_move = Fraction(abs(d), ref.N)
        problem = judge_move(tab, d, ref.q, v_move, mv["runs"], chk, a_lim, v_lim, w, z)
        if problem is None and (end is None or int(end[1]) != d
                                or int(end[2]) != ref.ticks + 1
                                or int(end[3], 16) != setpoint_hash(pb)):
            problem = f"D={d} in at least {n_min} ticks: the setpoints differ from the Python's"
        if problem is not None:
            chk.reasons.append(problem)
            return
        chk.min_ticks_moves += 1


def schedule_probes(sc: ScheduleTables) -> list[tuple[int, int]]:
    """Measured (h/W, l/H) in 1/65536 the harness selects a point for: every grid value,
    every edge between two and one either side of it, and beyond both ends.

    Parameters
    ----------
    sc : ScheduleTables
        The schedule.

    Returns
    -------
    list of (int, int)
    """
    def around(q: tuple[int, ...]) -> list[int]:
        out = [q[0] - 6554, q[-1] + 6554, *q]
        for a, b in zip(q[:-1], q[1:], strict=True):
            mid = (a + b) // 2
            out += [mid - 1, mid, mid + 1, (a + b + 1) // 2]
        return sorted(set(out))

    hs, ls = around(sc.h_q16), around(sc.l_q16)
    return [(h, ls[i % len(ls)]) for i, h in enumerate(hs)] + [(hs[0], x) for x in ls]


def _point(sc: ScheduleTables | None, h: int, lq: int) -> int:
    """The point the C selects (nearest per axis, the lower on a tie), in integers; the
    number of points (no such point) outside the grid on either axis."""
    if sc is None:
        return 0
    if not (sc.h_q16[0] <= h <= sc.h_q16[-1] and sc.l_q16[0] <= lq <= sc.l_q16[-1]):
        return len(sc.h_q16) * len(sc.l_q16)
    def near(axis: tuple[int, ...], x: int) -> int:
        return min(range(len(axis)), key=lambda i: (abs(x - axis[i]), i))
    return near(sc.h_q16, h) * len(sc.l_q16) + near(sc.l_q16, lq)


def _check_selection(lines: list[str], sc: ScheduleTables, chk: PlannerCheck) -> None:
    """The C's point for each probe, and its refusal of a point that does not exist."""
    probes = schedule_probes(sc)
    got = [tuple(int(x) for x in ln.split()[1:]) for ln in lines if ln.startswith("ph ")]
    want = [(h, lq, _point(sc, h, lq)) for h, lq in probes]
    if got != want:
        bad = next((g, w) for g, w in zip(got + [()] * len(want), want, strict=False) if g != w)
        chk.reasons.append(f"the C selects operating point {bad[0]} where the grid's nearest "
                           f"is {bad[1]} (h_q16, l_q16, point)")
    pp = [ln.split() for ln in lines if ln.startswith("pp ")]
    if pp != [["pp", str(ERR_POINT), "0"]]:
        chk.reasons.append(f"a plan at a point that does not exist gave {pp}, expected error "
                           f"{ERR_POINT} and no motion")


def check_planner(lines: list[str], tab: DriveTable) -> PlannerCheck:
    """Judge the planner part of a harness's output (see the module docstring).

    Parameters
    ----------
    lines : list of str
        The harness's output lines.
    tab : DriveTable
        The table (with ``stages``).

    Returns
    -------
    PlannerCheck
    """
    st = tab.stages
    chk = PlannerCheck()
    if st is None:
        chk.reasons.append("the table has no planner")
        return chk
    inside, outside = planner_distances(st)
    a_lim = Fraction(tab.a_max) * Fraction(tab.counts_per_m) / tab.rate**2
    v_lim = Fraction(tab.v_max) * Fraction(tab.counts_per_m) / tab.rate
    sc = tab.schedule
    points = st.points
    body = [ln[1:].split() for ln in lines if ln[:3] in ("pm ", "pa ", "ps ", "pe ", "px ")]
    if sc is not None:
        _check_selection(lines, sc, chk)
    moves: list[dict[str, Any]] = []
    for tok in body:
        if tok[0] in ("m", "x"):
            moves.append({"head": tok, "runs": [], "full": [], "end": None})
        elif not moves:
            continue
        elif tok[0] == "a":
            moves[-1]["runs"].append((signed_hex(tok[1]), int(tok[2])))
        elif tok[0] == "s":
            moves[-1]["full"].append(tok[1:])
        else:
            moves[-1]["end"] = tok
    planned = [mv for mv in moves if mv["head"][0] == "m"]
    refused = [mv for mv in moves if mv["head"][0] == "x"]
    if len(planned) != len(inside) or len(refused) != len(outside):
        chk.reasons.append(f"the harness planned {len(planned)} and refused {len(refused)} "
                           f"distances, expected {len(inside)} and {len(outside)}")
        return chk
    for d, mv in zip(outside, refused, strict=True):
        _, dd, code, n = mv["head"]
        if int(dd) != d or int(code) != ERR_RANGE or int(n) != 0:
            chk.reasons.append(f"D={d} out of range: the C planner returned {code} and played "
                               f"{n} setpoints (expected {ERR_RANGE} and none)")
    chk.refused = len(refused)
    for i, (d, mv) in enumerate(zip(inside, planned, strict=True)):
        point = i % points
        ref = plan_counts(st, d, point)
        _, dd, stage, n, ticks, qhex = mv["head"]
        end = mv.get("end")
        q = int(qhex, 16)
        got = (int(dd), int(stage), int(n), int(ticks), q)
        if got != (d, ref.stage, ref.n, ref.ticks, ref.q):
            chk.reasons.append(f"D={d}: the C plan {got} differs from the Python plan")
            break
        if end is None or int(end[1]) != d:
            chk.reasons.append(f"D={d}: the move ends at {None if end is None else end[1]}, "
                               "not on the target count")
            break
        v_move = Fraction(abs(d), int(ticks) - st.m * int(n))
        w, z = sc.modes(point) if sc is not None else (np.asarray(tab.freqs),
                                                        np.asarray(tab.zetas))
        problem = judge_move(tab, d, q, v_move, mv["runs"], chk, a_lim, v_lim, w, z) \
            if mv["runs"] else f"D={d}: no setpoints printed"
        pb = play_counts(ref)
        if problem is None and int(end[2]) != ref.ticks + 1:
            problem = f"D={d}: {end[2]} setpoints, expected {ref.ticks + 1}"
        if problem is None and int(end[3], 16) != setpoint_hash(pb):
            problem = f"D={d}: the setpoints differ from the Python playback (hash)"
        if problem is None and i < FULL_MOVES:
            full = np.array([[int(r[0]), int(r[1]), int(r[2], 16), signed_hex(r[3])]
                             for r in mv["full"]], dtype=object)
            refa = np.column_stack((pb.pos, pb.vi, pb.vf, pb.acc.astype(object)))
            if full.shape != refa.shape or np.any(full != refa):
                problem = f"D={d}: a printed setpoint differs from the Python playback"
        if problem is not None:
            chk.reasons.append(problem)
            break
        chk.moves += 1
        chk.ticks += ref.ticks + 1
        chk.longest_move_ticks = max(chk.longest_move_ticks, ref.ticks)
    if not chk.reasons:
        _check_min_ticks(lines, tab, chk, a_lim, v_lim)
    if not chk.reasons:
        check_stops(lines, tab, chk, a_lim, v_lim)
    chk.ok = not chk.reasons
    return chk


def reference_output(tab: DriveTable) -> list[str]:
    """The planner lines the harness would print, from the Python planner (same format).

    Parameters
    ----------
    tab : DriveTable
        The table (with ``stages``).

    Returns
    -------
    list of str
        What :func:`check_planner` reads.
    """
    assert tab.stages is not None
    inside, outside = planner_distances(tab.stages)
    out: list[str] = []
    points = tab.stages.points
    for i, d in enumerate(inside):
        p = plan_counts(tab.stages, d, i % points)
        pb = play_counts(p)
        out.append(f"pm {d} {p.stage} {p.n} {p.ticks} {hex64(p.q)}")
        if i < FULL_MOVES:
            out += [f"ps {a} {b} {hex64(int(c))} {hex64(int(e))}"
                    for a, b, c, e in zip(pb.pos, pb.vi, pb.vf, pb.acc, strict=True)]
        out += played_lines("p", pb, p.ticks)
    out += [f"px {d} {ERR_RANGE} 0" for d in outside]
    for d, n_min, point in min_ticks_cases(tab.stages):
        try:
            p = plan_counts(tab.stages, d, point, n_min)
        except InputError:
            out.append(f"tx {d} {n_min} {ERR_RANGE} 0")
            continue
        pb = play_counts(p)
        out.append(f"tm {d} {n_min} {p.stage} {p.n} {p.ticks} {hex64(p.q)}")
        out += played_lines("t", pb, p.ticks)
    out += stop_reference_lines(tab.stages)
    sc = tab.schedule
    if sc is not None:
        out.append(f"pp {ERR_POINT} 0")
        out += [f"ph {h} {lq} {_point(sc, h, lq)}" for h, lq in schedule_probes(sc)]
    return out


def report_planner(rep: ValidationReport, name: str, pc: PlannerCheck, where: str) -> None:
    """One planner check in a validation report, its figures under ``design['planner']``.

    Parameters
    ----------
    rep : ValidationReport
        The report.
    name : str
        The check's name (``planner``, ``planner[cortex-m4]``...).
    pc : PlannerCheck
        The judged moves.
    where : str
        Who played them (the Python planner, a compiler, a board).
    """
    rep.add(name, pc.ok, pc.worst_residual, PLANNER_RESIDUAL_LIMIT, "; ".join(pc.reasons) or (
        f"{pc.moves} planned moves ({where}) end on their target count, |a| <= "
        f"{pc.worst_accel:.9f} a_max, |v| <= {pc.worst_velocity:.9f} v_max, worst residual "
        f"{pc.worst_residual:.2e} of v/w; {pc.refused} distances out of range refused "
        f"with no motion; {pc.stops} shaped stops at rest within the limits, every designed "
        f"mode at rest (the longest wait for a step boundary {pc.stop_wait_ticks} ticks)"))
    rep.design.setdefault("planner", {})[name] = pc.figures()


def planner_checks(rep: ValidationReport, tab: DriveTable) -> None:
    """The validator's planner checks without a compiler: the Python planner's moves and, with
    a schedule, its residual bound between grid points computed again.

    Parameters
    ----------
    rep : ValidationReport
        The report.
    tab : DriveTable
        The table (with ``stages``).
    """
    report_planner(rep, "planner", check_planner(reference_output(tab), tab),
                   "the Python planner")
    sc = tab.schedule
    if sc is None or tab.stages is None:
        return
    from msic_codegen.design.schedule import recheck_residual
    from msic_codegen.planner.schedule import RECHECK_SAMPLES

    worst, (h, lv) = recheck_residual(tab.stages, sc, tab.rate)
    rep.add("schedule", worst <= sc.residual, worst, sc.residual,
            f"worst residual of any planned move between the {sc.points} grid points (crane "
            f"model, {RECHECK_SAMPLES} samples per interval, from the header's integer stages) "
            f"at h/W={h:.4g}, l/H={lv:.4g}; the header states {sc.residual:g}")
    rep.design["schedule"] = {"points": sc.points, "residual_stated": sc.residual,
                              "residual_recomputed": worst, "worst_at": [h, lv]}
