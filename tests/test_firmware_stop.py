"""The shaped stop of the firmware planner (issue 28 item 2): ``<p>_move_stop``, ``<p>_stop``.

Python: the twin's stopped moves (:mod:`msic_codegen.planner.stop`) keep a_max and v_max
exactly, rest where the stop says, and leave every designed mode at rest, checked by
scipy's zero-order hold (not the project's modal sums).  C: the host build plays the
harness's stops bit for bit (``test_codegen_planner.py``; the Cortex-M runs in
``test_codegen_target.py``); the axis-level stop drops a pending commit and the axis rests
where it says; a checker fed a wrong stop fails.
"""

from __future__ import annotations

import math
import subprocess
from fractions import Fraction
from pathlib import Path

import numpy as np

from msic_codegen.header.reader import read_header
from msic_codegen.planner.stages import plan_counts
from msic_codegen.planner.stop import play_stop, stop_counts, stop_fits
from msic_codegen.verify.played_move import PlannerCheck
from msic_codegen.verify.stop_check import (
    STOP_CASES,
    check_stops,
    stop_cases,
    stop_reference_lines,
)


def test_a_stop_from_any_tick_rests_within_the_limits_with_the_modes_at_rest(
        planner_header: Path, zoh_residual) -> None:
    """Stops in every branch (each step of the acceleration, the cruise, the deceleration, the
    first and last tick) of a long and a short move: at rest on ``end`` (D s / N rounded),
    |a| <= a_max and |v| <= v_max exactly, every designed mode at rest (scipy's ZOH, residual
    of the move's cruise velocity); never longer than the move, and where the stage's first
    steps would pass the limits the stop waits for a step boundary that keeps them."""
    tab = read_header(planner_header)
    st = tab.stages
    a_lim = Fraction(tab.a_max) * Fraction(tab.counts_per_m) / tab.rate**2
    v_lim = Fraction(tab.v_max) * Fraction(tab.counts_per_m) / tab.rate
    w, z = np.asarray(tab.freqs), np.asarray(tab.zetas)
    waited = 0
    for d in (st.dist_max, -3 * st.dist_min):
        p = plan_counts(st, d)
        m, n = len(p.accel), p.n
        for at in sorted({1, n // 2, *(j * n + 3 for j in range(m)), m * n, p.N - 1, p.N,
                          p.ticks}):
            sp = stop_counts(p, at)
            pb = play_stop(sp)
            assert pb.pos.size == sp.ticks + 1 and sp.ticks <= p.ticks
            assert pb.pos[-1] == sp.end and pb.vi[-1] == 0 and pb.vf[-1] == 0
            assert sp.end == math.floor(Fraction(d * sp.start, p.N) + Fraction(1, 2))
            assert sp.ticks == sp.start + m * n
            assert sp.start >= at if at < p.N else sp.start == p.N   # decelerating: its own
            waited = max(waited, sp.start - at if at < m * n else 0)
            v = [Fraction(int(a)) + Fraction(int(b), p.q) for a, b in zip(pb.vi, pb.vf,
                                                                         strict=True)]
            assert max(abs(x) for x in v) <= v_lim
            assert max(abs(Fraction(int(a), p.q)) for a in pb.acc) <= a_lim
            acc_si = pb.acc[:-1].astype(float) / p.q * tab.rate**2 / tab.counts_per_m
            v_move = abs(d) / p.N * tab.rate / tab.counts_per_m
            assert zoh_residual(acc_si, tab.rate, w, z, v_move) <= 1e-9, (d, at)
    # this table's stages change sign: the first steps' stops wait (and say so)
    assert not all(stop_fits(st.shape(j), k) for j in range(len(st.ns)) for k in range(1, st.m))
    assert waited > 0


def test_the_negated_stage_alone_would_pass_a_max_where_the_stop_waits(
        planner_header: Path) -> None:
    """Why the stop waits: started where ``stop_fits`` refuses, the sum's steps pass the
    move's own peak (so a_max on the fastest move)."""
    st = read_header(planner_header).stages
    b = st.shape(0)
    j = next(k for k in range(1, st.m) if not stop_fits(b, k))
    c = [(b[i] if i < st.m else 0) - b[i - j] for i in range(j, j + st.m)]
    v = np.cumsum([0, *b])
    w = v[j] + np.cumsum(c)
    assert max(abs(x) for x in c) > max(abs(x) for x in b) or \
        max(abs(x) for x in w) > max(abs(x) for x in v)


def test_a_wrong_stop_fails_the_checker(planner_header: Path) -> None:
    """The stop lines as the harness prints them (the twin's: the host C's are checked equal
    to them by validate --compile, ``test_codegen_planner.py``, and on both boards,
    ``test_codegen_target.py``) pass the checker, every case counted; one stop's rest moved
    by a count, or one acceleration run changed, fails it."""
    tab = read_header(planner_header)
    a_lim = Fraction(tab.a_max) * Fraction(tab.counts_per_m) / tab.rate**2
    v_lim = Fraction(tab.v_max) * Fraction(tab.counts_per_m) / tab.rate

    def check(lines: list[str]) -> PlannerCheck:
        chk = PlannerCheck()
        check_stops(lines, tab, chk, a_lim, v_lim)
        return chk

    good = stop_reference_lines(tab.stages)
    chk = check(good)
    assert not chk.reasons and chk.stops == len(stop_cases(tab.stages)) > STOP_CASES
    assert chk.worst_accel <= 1 and chk.worst_velocity <= 1 and chk.stop_wait_ticks > 0
    i = next(k for k, ln in enumerate(good) if ln.startswith("qs ") and ln.split()[4] != "0")
    qs = good[i].split()
    moved = [*good[:i], " ".join([*qs[:4], str(int(qs[4]) + 1)]), *good[i + 1:]]
    assert "differ" in " ".join(check(moved).reasons)
    j = next(k for k in range(i, len(good)) if good[k].startswith("qa "))
    qa = good[j].split()
    bent = [*good[:j], f"qa {int(qa[1], 16) ^ 1:016X} {qa[2]}", *good[j + 1:]]
    assert check(bent).reasons


AXIS_C = r"""
#include <stdio.h>
#include <string.h>
#include "p.h"
static msic_axis_t ax;
static msic_axis_t junk;
int main(void)
{
    msic_move_sp_t sp;
    msic_stop_t info = {0u, 0u, 0u, 0};
    int32_t last = 0;
    unsigned k, n = 0u;
    int rc = msic_plan_spare(&ax, D1) | msic_commit(&ax);
    for (k = 0u; k < K1; ++k) {
        if (msic_tick(&ax, &sp) > 0) { last = sp.pos; }
    }
    rc |= msic_plan_spare(&ax, D2) | msic_commit(&ax);      /* pending: D1 still plays */
    for (k = 0u; k < K2; ++k) {
        if (msic_tick(&ax, &sp) > 0) { last = sp.pos; }
    }
    rc |= msic_stop(&ax, &info);
    printf("stop %d %u %u %u %d %u\n", rc, info.at, info.start, info.ticks, info.end,
           ax.dropped);
    while (msic_tick(&ax, &sp) > 0) { last = sp.pos; ++n; }
    printf("rest %d %u %d\n", last, n, msic_tick(&ax, &sp));
    rc = msic_plan_spare(&ax, D3) | msic_commit(&ax);
    printf("next %d %d %d\n", rc, msic_tick(&ax, &sp), sp.pos);
    memset(&junk, 0xA5, sizeof junk);                          /* random bytes: refused */
    sp.pos = 12345;
    rc = msic_stop(&junk, &info);
    printf("junk %d %d %d\n", rc, msic_tick(&junk, &sp), sp.pos);
    return 0;
}
"""


def test_an_axis_stop_drops_the_pending_move_and_rests_where_it_says(planner_header: Path,
                                                                     tmp_path: Path) -> None:
    """The drive's calls: a move playing, the next one committed, a stop in the tick's
    context: the committed move is dropped (``dropped`` 1), the axis comes to rest at the
    stop's ``end`` on its ``ticks``-th setpoint (the twin's figures), stays there, and the
    next move starts from there; an axis of random bytes refuses the stop and plays nothing."""
    st = read_header(planner_header).stages
    d1, d2, d3 = st.dist_max // 2, -st.dist_max // 3, 4 * st.dist_min
    p = plan_counts(st, d1)
    k1, k2 = 200, len(p.accel) * p.n + 777 - 200           # in the cruise
    src = tmp_path / "axis.c"
    src.write_text(f"#define D1 {d1}\n#define D2 ({d2})\n#define D3 {d3}\n#define K1 {k1}u\n"
                   f"#define K2 {k2}u\n" + AXIS_C.replace('"p.h"', f'"{planner_header.name}"'))
    exe = tmp_path / "axis"
    subprocess.run(["gcc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-O1", "-I",
                    str(planner_header.parent), str(src), "-o", str(exe)], check=True)
    out = {ln.split()[0]: [int(x) for x in ln.split()[1:]] for ln in subprocess.run(
        [str(exe)], check=True, capture_output=True, text=True).stdout.splitlines()}
    sp = stop_counts(p, k1 + k2)
    assert out["stop"] == [0, k1 + k2, sp.start, sp.ticks, sp.end, 1]
    assert out["rest"] == [sp.end, sp.ticks + 1 - (k1 + k2), 0]
    assert out["next"] == [0, 1, sp.end]            # D3 from the rest, not D2's
    assert out["junk"] == [3, -3, 12345]            # ERR_INVALID; -ERR_INVALID, not written
