"""The run-time distance planner (``msic-codegen --distance-range``, issue 13 item 1).

Python: the integer plans end on the target count, keep a_max / v_max exactly and leave the
modes at rest, checked against an independent discrete-time simulation (scipy's zero-order
hold, not the project's jump sums).  C: the host build of the harness plans and plays the
same 1004 distances bit for bit (the Cortex-M runs are in test_codegen_target.py), and
refuses what is out of range with no motion.
"""

from __future__ import annotations

import json
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from msic.grid.stages import choose_stages, stage_limits, stage_ticks
from msic_codegen.cli.main import main
from msic_codegen.header.reader import read_header
from msic_codegen.planner.stages import ERR_RANGE, plan_counts, play_counts, setpoint_hash
from msic_codegen.verify.planner_check import (
    PLANNER_RESIDUAL_LIMIT,
    check_planner,
    min_ticks_cases,
    planner_distances,
    reference_output,
)
from msic_codegen.verify.stop_check import STOP_CASES, stop_cases

RANGE = "0.005,1.5"


def gen(tmp_path: Path, *args: str, name: str = "p.h") -> tuple[Path, dict]:
    out = tmp_path / name
    r = CliRunner().invoke(main, ["--rate", "1000", "--units", "counts", *args, "-o", str(out),
                                  "--json"])
    assert r.exit_code == 0, r.output
    return out, json.loads(r.stdout)


def test_stages_cover_the_range_within_their_stated_loss(planner_header: Path) -> None:
    tab = read_header(planner_header)
    st = choose_stages(tab.design_modes(), 1000, tab.a_max, tab.v_max, 0.005, 1.5)
    # every stage length up to the long stage's, judged on distances the choice never saw
    d = np.random.default_rng(5).uniform(0.005, 1.5, 300)
    ns_all = np.arange(min(st.ns), max(st.ns) + 1)
    _, v_all = stage_limits(st.modes, ns_all, 1000, tab.a_max, tab.v_max)
    best = stage_ticks(ns_all, st.m, v_all, 1000, d).min(axis=1)
    kept = stage_ticks(np.asarray(st.ns), st.m, st.v_lim, 1000, d).min(axis=1)
    assert np.all(kept <= np.maximum(best * 1.02, best + 1) + 2)
    assert st.ns == tab.stages.ns


def test_integer_plans_end_on_target_within_limits_and_at_rest(planner_header: Path,
                                                               zoh_residual) -> None:
    tab = read_header(planner_header)
    st = tab.stages
    a_lim = Fraction(tab.a_max) * Fraction(tab.counts_per_m) / tab.rate**2
    v_lim = Fraction(tab.v_max) * Fraction(tab.counts_per_m) / tab.rate
    rng = np.random.default_rng(11)
    for d in [st.dist_min, -st.dist_max, *(int(x) for x in rng.integers(5000, 1_500_001, 6)
                                         * rng.choice([-1, 1], 6))]:
        p = plan_counts(st, d)
        pb = play_counts(p)
        assert pb.pos[-1] == d and pb.vi[-1] == 0 and pb.vf[-1] == 0
        v = [Fraction(int(a)) + Fraction(int(b), p.q) for a, b in zip(pb.vi, pb.vf, strict=True)]
        assert max(abs(x) for x in v) <= v_lim
        assert max(abs(Fraction(int(a), p.q)) for a in pb.acc) <= a_lim
        # N is the fewest: one tick fewer on the same stage would break a limit
        if p.N > st.m * p.n:
            assert Fraction(abs(d), p.N - 1) > Fraction(st.vlim[p.stage], 2**16)
        acc_si = pb.acc[:-1].astype(float) / p.q * tab.rate**2 / tab.counts_per_m
        v_move = abs(d) / p.N * tab.rate / tab.counts_per_m
        r = zoh_residual(acc_si, tab.rate, np.asarray(tab.freqs), np.asarray(tab.zetas), v_move)
        assert r <= PLANNER_RESIDUAL_LIMIT, (d, r)


def test_out_of_range_is_refused(planner_header: Path) -> None:
    st = read_header(planner_header).stages
    for d in (0, st.dist_min - 1, st.dist_max + 1, -(st.dist_max + 1)):
        with pytest.raises(Exception, match="distance"):
            plan_counts(st, d)


def test_the_checker_fails_what_is_wrong(planner_header: Path) -> None:
    tab = read_header(planner_header)
    good = reference_output(tab)
    assert check_planner(good, tab).ok
    i = next(k for k, ln in enumerate(good) if ln.startswith("pe "))
    bad_hash = good[:i] + [good[i][:-1] + ("0" if good[i][-1] != "0" else "1")] + good[i + 1:]
    assert "hash" in " ".join(check_planner(bad_hash, tab).reasons)
    bad_end = good[:i] + [good[i].replace("pe ", "pe 1", 1)] + good[i + 1:]
    assert "target count" in " ".join(check_planner(bad_end, tab).reasons)
    j = next(k for k, ln in enumerate(good) if ln.startswith("pa "))
    tok = good[j].split()
    doubled = f"pa {2 * int(tok[1], 16) & (2**64 - 1):016X} {tok[2]}"
    assert not check_planner(good[:j] + [doubled] + good[j + 1:], tab).ok
    moved = [ln.replace(f"px 0 {ERR_RANGE} 0", f"px 0 {ERR_RANGE} 3") for ln in good]
    assert "no motion" not in " ".join(check_planner(moved, tab).reasons)
    assert not check_planner(moved, tab).ok


def test_hash_covers_every_setpoint(planner_header: Path) -> None:
    st = read_header(planner_header).stages
    pb = play_counts(plan_counts(st, 123_457))
    h = setpoint_hash(pb)
    pb.vf[len(pb.vf) // 2] += 1
    assert setpoint_hash(pb) != h


def test_host_c_planner_is_bitwise_the_python_planner(planner_header: Path) -> None:
    r = CliRunner().invoke(main, ["validate", str(planner_header), "--compile", "--json"])
    assert r.exit_code == 0, r.output
    rep = json.loads(r.stdout)
    inside, outside = planner_distances(read_header(planner_header).stages)
    for where in ("planner", "compile"):
        fig = rep["design"]["planner"][where]
        assert fig["ok"] and fig["moves"] == len(inside) and fig["refused"] == len(outside)
        assert fig["worst_residual"] <= PLANNER_RESIDUAL_LIMIT
        assert fig["worst_accel_fraction"] <= 1 and fig["worst_velocity_fraction"] <= 1
        # issue 28: the shaped stops (200 seeded random ticks and every branch's edges), in C
        # bit for bit as the Python twin (tests/test_firmware_stop.py)
        assert fig["stops"] == len(stop_cases(read_header(planner_header).stages)) > STOP_CASES
    # and the table images the C loads or refuses (tests/test_codegen_image.py), and the
    # <p>_plan_min_ticks moves (test_plan_min_ticks_ends_axes_together)
    fig = rep["design"]["planner"]["compile"]
    assert fig["images"] == 7
    assert fig["min_ticks_moves"] == len(min_ticks_cases(read_header(planner_header).stages))


@pytest.mark.parametrize("robust", ["zvd", "ei"])
def test_robust_planners(tmp_path: Path, robust: str) -> None:
    header, summary = gen(tmp_path, "--robust", robust, "--distance-range", "0.02,1.5")
    assert summary["planner"]["stages"] >= 1
    r = CliRunner().invoke(main, ["validate", str(header), "--json"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["design"]["planner"]["planner"]["ok"]


def test_split_library_with_planner_compiles(tmp_path: Path) -> None:
    header, _ = gen(tmp_path, "--split", "--distance-range", RANGE, name="lib.h")
    r = CliRunner().invoke(main, ["validate", str(header), "--compile"])
    assert r.exit_code == 0, r.output


@pytest.mark.parametrize("args,needle", [
    (("--distance-range", "0,1"), "distance_range=0,1"),
    (("--distance-range", "1,0.5"), "MIN <= MAX"),
    (("--distance-range", "0.5"), "two distances"),
    (("--distance-range", "0.0001,1.5"), "half-count"),
    (("--distance-range", "0.01,3000"), "int32"),
    (("--units", "si", "--distance-range", RANGE), "int32"),
])
def test_bad_distance_range(tmp_path: Path, args: tuple[str, ...], needle: str) -> None:
    r = CliRunner().invoke(main, ["--rate", "1000", "--units", "counts", *args,
                                  "-o", str(tmp_path / "x.h")])
    assert r.exit_code == 2, r.output
    assert "distance_range" in r.output and needle in r.output, r.output
    assert not (tmp_path / "x.h").exists()


def test_plan_min_ticks_ends_axes_together(planner_header: Path) -> None:
    """Issue 28 item 6: ``<p>_plan_min_ticks(D, N)`` plans D in at least N ticks, the same
    shape with a longer, slower cruise: two axes of very different distances planned with
    N = the larger of their fewest end on the same tick, each on its target at rest, within
    the limits, every designed mode at rest (the closed-form modal state of the played
    accelerations, Eq. 3-4); a length no stage can take is refused.  The host C does the
    same, bit for bit (validate --compile's min_ticks_moves)."""
    from msic.core.modal import modal_state
    from msic.core.profile import Profile
    from msic.errors import InputError

    tab = read_header(planner_header)
    st = tab.stages
    d1, d2 = st.dist_min * 3, -(st.dist_max // 4)
    n = max(plan_counts(st, d1).ticks, plan_counts(st, d2).ticks) + 11
    w = np.asarray(tab.freqs)
    for d in (d1, d2):
        p = plan_counts(st, d, 0, n)
        assert p.ticks == n
        pb = play_counts(p)
        assert pb.pos[-1] == d and pb.vi[-1] == 0 and pb.vf[-1] == 0
        acc = pb.acc[:-1].astype(float) / p.q * tab.rate**2 / tab.counts_per_m   # m/s^2
        assert np.max(np.abs(acc)) <= tab.a_max * (1 + 1e-12)
        prof = Profile(np.arange(acc.size + 1) / tab.rate, acc)
        v = abs(d) / (p.N / tab.rate) / tab.counts_per_m
        assert np.max(modal_state(prof, w, np.asarray(tab.zetas)).amplitude * w / v) <= 1e-9
    with pytest.raises(InputError, match="n_min"):
        plan_counts(st, d1, 0, 2**32 - 1)
    # the host C's min-ticks moves: test_host_c_planner_is_bitwise_the_python_planner


def test_the_header_states_what_rounding_to_counts_does(planner_header: Path) -> None:
    """Issue 28 item 7: the header's rounding note, checked independently: the setpoints'
    second difference from the played integers, and the residual the rounding error leaves on
    the stated mode, through scipy's lsim of s^2 / (s^2 + w^2) with the input interpolated
    linearly between the setpoints (what a position loop that follows them does)."""
    from scipy import signal

    from msic_codegen.planner.rounding import rounding_effects

    tab = read_header(planner_header)
    text = planner_header.read_text(encoding="utf-8")
    r = rounding_effects(tab.stages, tab.freqs, tab.rate, tab.a_max, tab.counts_per_m)
    assert " ".join(ln.strip() for ln in r.lines()) in " ".join(
        ln.lstrip(" *").strip() for ln in text.splitlines())
    p = plan_counts(tab.stages, r.residual_distance)
    pb = play_counts(p)
    pos = np.asarray(pb.pos, dtype=np.int64)
    assert int(np.max(np.abs(np.diff(np.concatenate(([0], pos)), 2)))) <= r.second_diff_max
    # the exact position from the integers: x_k = sum of the held velocities and accelerations
    v = pb.vi.astype(object) * p.q + pb.vf.astype(object)
    x2 = np.concatenate(([0], np.cumsum(2 * v[:-1] + pb.acc[:-1].astype(object))))
    err = np.array([float(Fraction(2 * int(a) * p.q - int(b), 2 * p.q))
                    for a, b in zip(pos, x2, strict=True)])
    w = r.residual_freq
    extra = 50
    u = np.concatenate((err, np.zeros(extra)))
    t = np.arange(u.size) / tab.rate
    sys = signal.StateSpace([[0.0, 1.0], [-w**2, 0.0]], [[0.0], [1.0]], [[-w**2, 0.0]], [[1.0]])
    _, _, x = signal.lsim(sys, u, t, interp=True)
    # y = u - w^2 z for z'' + w^2 z = u: the mode q = u - w^2 z; after the move u = 0
    q, qd = -w**2 * x[-1, 0], -w**2 * x[-1, 1]
    v_move = abs(r.residual_distance) / p.N * tab.rate                 # count/s
    seen = float(np.hypot(q, qd / w) * w / v_move)
    assert seen == pytest.approx(r.residual_max, rel=1e-3)
