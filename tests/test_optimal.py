"""The optimal digital command: sample-exact, shortest on its grid, and its options."""

import time

import numpy as np
import pytest

from msic.baselines.torb import torb
from msic.baselines.tozv import tozv_stage
from msic.core.fastest import fastest_tau_a
from msic.core.modal import jump_state, normalized_residual, residual_amplitude
from msic.core.move import plan_move
from msic.core.nominal import NOMINAL_FREQS
from msic.core.robust import insensitive_range, sensitivity_curve
from msic.errors import MsicError
from msic.grid import optimal, optimal_lp, optimal_search
from msic.grid.optimal import (
    OptimalOptions,
    SolverTimeLimitError,
    optimal_move,
    optimal_stage,
    tick_profile,
)
from msic.grid.optimal_lp import build_lp, solve_lp
from msic.grid.optimal_search import TickSearch
from msic.grid.playback import sampled_profile
from msic.studies.comparators import CompareSpec
from msic.studies.compare import spec_band

W3 = np.asarray(NOMINAL_FREQS)


@pytest.fixture(scope="module")
def nominal():
    return optimal_stage(W3, 1.0, 0.4, 1000.0)


def test_sample_exact_at_1khz(nominal):
    cmd = nominal
    prof = cmd.profile
    played = sampled_profile(prof, 1000.0)
    assert played.duration == pytest.approx(prof.duration, abs=1e-12)
    np.testing.assert_allclose(played.a, prof.a, atol=1e-12)
    # residual after playback at 1 kHz below 1e-9 of v_f / w_i, every mode
    assert np.max(normalized_residual(played, W3, None, 0.4)) <= 1e-9
    assert prof.v_end == pytest.approx(0.4, abs=1e-12)
    assert np.max(np.abs(cmd.a)) <= 1.0 + 1e-12
    v = prof.velocity(prof.t)
    # within [v_f - v_max, v_max] = [0, 0.4]: the negated stage (the deceleration) keeps it too
    assert np.max(v) <= 0.4 * (1 + 1e-9) and np.min(v) >= -1e-9


def test_fewest_ticks(nominal):
    """n - 1 ticks are infeasible (the LP says so), n are: the bisection's answer is the edge."""
    n = nominal.n
    assert nominal.n_lo == n - 1
    s = TickSearch(W3, np.zeros(3), 1.0, 0.4, 0.4, 1000.0, OptimalOptions())
    assert s.feasible(n) is not None
    assert s.feasible(n - 1) is None


def test_shorter_than_fastest_msic_and_bounded_by_tozv(nominal):
    msic = fastest_tau_a(W3, 1.0, 0.4).tau_a
    assert nominal.duration <= 0.95 * msic              # >= 5 % shorter than the fastest MSIC
    # no digital command beats the continuous time-optimal bang-bang stage
    tz = tozv_stage(W3, 1.0, 0.4, starts=16, seed_profile=nominal.profile)
    assert tz.tau_a <= nominal.duration + 1e-12
    assert nominal.duration <= np.ceil(tz.tau_a * 1000.0 - 1e-9) / 1000.0 + 1e-12


def test_rest_rows_are_the_closed_form(nominal):
    """Independent check: Duhamel's sum over every tick's jump, not the LP's rows."""
    prof = nominal.profile
    t, c = prof.jumps()
    q, qd = jump_state(t, c, W3, np.zeros(3), float(prof.t[-1]))
    assert np.max(residual_amplitude(q, qd, W3, np.zeros(3)) * W3 / 0.4) <= 1e-9


def test_damped_modes():
    z = np.array([0.05, 0.02, 0.1])
    cmd = optimal_stage(W3, 1.0, 0.4, 500.0, z)
    assert np.max(cmd.residual()) <= 1e-9
    assert np.max(normalized_residual(cmd.profile, W3, z, 0.4)) <= 1e-9


def test_move_is_on_the_grid_and_exact():
    mv = optimal_move(W3, 1.0, 0.4, 1.5, 1000.0)
    prof = mv.profile
    assert mv.n == round(mv.T * 1000.0)
    assert prof.x_end == pytest.approx(1.5, abs=1e-12)
    assert abs(prof.v_end) < 1e-12
    assert mv.v_cruise <= 0.4
    assert np.max(np.abs(prof.velocity(prof.t))) <= 0.4 * (1 + 1e-9)
    played = sampled_profile(prof, 1000.0)
    assert np.max(normalized_residual(played, W3, None, 0.4)) <= 1e-9
    assert mv.T <= plan_move(W3, 1.0, 0.4, 1.5).T


def test_jerk_limit():
    rate = 500.0
    j = 8.0
    cmd = optimal_stage(W3, 1.0, 0.4, rate, options=OptimalOptions(j_max=j))
    a = np.concatenate(([0.0], cmd.a, [0.0]))
    assert np.max(np.abs(np.diff(a))) <= j / rate * (1 + 1e-9)
    assert np.max(cmd.residual()) <= 1e-9
    assert cmd.n >= optimal_stage(W3, 1.0, 0.4, rate).n


def test_robustness_band():
    rate = 250.0
    band = (-0.1, 0.1)
    cmd = optimal_stage(W3, 1.0, 0.4, rate, options=OptimalOptions(band=band))
    assert np.max(cmd.residual()) <= 1e-9
    ratios = 1 + np.linspace(*band, 201)
    curve = sensitivity_curve(cmd.profile, W3, ratios, None, 0.4)
    assert np.max(curve.residual) <= 0.05 * (1 + 1e-6)
    for w in W3:
        r = insensitive_range(cmd.profile, w, 0.05)
        assert r.lo <= band[0] + 1e-9 and r.hi >= band[1] - 1e-9


def test_zvd_rows_flatten_the_residual():
    cmd = optimal_stage(W3, 1.0, 0.4, 200.0, options=OptimalOptions(zvd=True))
    h = 1e-5
    for w in W3:
        curve = sensitivity_curve(cmd.profile, [w], [1 - h, 1 + h], None, 0.4).residual[0]
        assert np.max(curve) < 1e-6          # zero value and zero slope: second order in h


def test_zvd_with_msic_zvd_band_is_at_least_as_robust_and_not_longer():
    rate = 200.0
    spec = CompareSpec(tuple(W3))
    band = spec_band(spec)
    msic_zvd = plan_move(W3, 1.0, 0.4, 1.5, zvd_modes="all")
    cmd = optimal_stage(W3, 1.0, 0.4, rate, options=OptimalOptions(zvd=True, band=band))
    assert cmd.duration <= msic_zvd.tau_a
    v = cmd.profile.velocity(cmd.profile.t)
    assert np.max(v) <= 0.4 * (1 + 1e-9) and np.min(v) >= -1e-9
    for w, (lo, hi) in zip(W3, band, strict=True):
        mine = insensitive_range(cmd.profile, w, 0.05)
        ref = insensitive_range(msic_zvd.stage.profile, w, 0.05)
        assert (lo, hi) == pytest.approx((ref.lo, ref.hi))
        assert mine.lo <= ref.lo + 1e-9 and mine.hi >= ref.hi - 1e-9


def test_whole_move_variant():
    rate = 200.0
    mv = optimal_move(W3, 1.0, 0.4, 1.5, rate, whole=True)
    prof = mv.profile
    assert prof.x_end == pytest.approx(1.5, abs=1e-9)
    assert abs(prof.v_end) <= 1e-9
    assert np.max(np.abs(prof.velocity(prof.t))) <= 0.4 * (1 + 1e-9)
    assert np.max(np.abs(prof.a)) <= 1.0 + 1e-12
    assert np.max(normalized_residual(prof, W3, None, 0.4)) <= 1e-9
    stage_variant = optimal_move(W3, 1.0, 0.4, 1.5, rate)
    assert torb(1.0, 0.4, 1.5).T <= mv.T <= stage_variant.T


def test_time_limit_is_reported(monkeypatch):
    # a feasible 30 000-tick LP (3 s at 10 kHz) that HiGHS cannot finish in 0.1 ms
    lp = build_lp(W3, np.zeros(3), 30000, 1e-4, 1.0, 0.4, 0.4, OptimalOptions(zvd=True))
    # the solver's clock held still, so the 0.1 ms are HiGHS's own limit however long this
    # host takes to get there (with the real clock a loaded host spent them before the LP
    # started, and the other message came)
    import types

    with monkeypatch.context() as m:
        m.setattr(optimal_lp, "time", types.SimpleNamespace(perf_counter=lambda: 100.0))
        with pytest.raises(SolverTimeLimitError, match="HiGHS stopped at 30000 ticks"):
            solve_lp(lp, 100.0 + 1e-4)
    # the bisection's budget spent before the next LP
    with pytest.raises(SolverTimeLimitError, match="ran out before the LP at 30000 ticks"):
        solve_lp(lp, time.perf_counter() - 1.0)
    # whatever the machine's speed: HiGHS's time-limit status is always reported
    class Stopped:
        status = 1
        message = "Time limit reached."

    monkeypatch.setattr(optimal_lp, "linprog", lambda *a, **k: Stopped())
    with pytest.raises(SolverTimeLimitError, match="Time limit reached"):
        solve_lp(lp, time.perf_counter() + 10.0, 10.0)
    monkeypatch.undo()
    # and through the public function
    with pytest.raises(SolverTimeLimitError):
        optimal_stage(W3, 1.0, 0.4, 20000.0, options=OptimalOptions(zvd=True, time_limit=1e-3))


def test_distance_too_short_for_the_stage():
    with pytest.raises(MsicError, match="distance"):
        optimal_move(W3, 1.0, 1.4, 1.0, 1000.0)


@pytest.mark.parametrize("kw", [dict(band=(0.1, 0.2)), dict(band=(-0.1, 0.1), band_samples=1),
                                dict(j_max=-1.0), dict(time_limit=0.0), dict(v_max=0.0),
                                dict(band=((-0.1, 0.1),) * 2)])
def test_bad_options(kw):
    with pytest.raises(MsicError):
        optimal_stage(W3, 1.0, 0.4, 100.0, options=OptimalOptions(**kw))


def test_bad_limits():
    with pytest.raises(MsicError, match="a_max"):
        optimal_stage(W3, 0.0, 0.4)
    with pytest.raises(MsicError, match="rate"):
        optimal_stage(W3, 1.0, 0.4, rate=-5.0)


def test_tick_profile_lengths_are_exact():
    p = tick_profile(np.ones(1000), 1000.0)
    assert p.v_end == 1.0
    assert p.duration == pytest.approx(1.0, abs=1e-15)



def test_whole_move_from_half_rate_is_the_bisections_answer(monkeypatch):
    """Bracketed by the 100 Hz move (each tick played twice), the 200 Hz whole move has the
    tick count of the bisection from TORB to the stage variant, one tick fewer fails, and
    it takes far fewer LPs at 200 Hz (the costly ones at a high rate)."""
    rate = 200.0
    sizes: list[int] = []
    solve = optimal_search.solve_lp

    def counted(lp, *args):
        sizes.append(lp.n_a)
        return solve(lp, *args)

    monkeypatch.setattr(optimal_search, "solve_lp", counted)
    mv = optimal_move(W3, 1.0, 0.4, 1.5, rate, whole=True)
    top = sum(n > 0.8 * mv.n for n in sizes)          # LPs at 200 Hz (100 Hz ones: ~mv.n / 2)
    s = TickSearch(W3, np.zeros(3), 1.0, 0.4, 0.4, rate, OptimalOptions(), 1.5)
    assert s.feasible(mv.n - 1) is None
    assert mv.n <= 2 * optimal_move(W3, 1.0, 0.4, 1.5, rate / 2, whole=True).n
    sizes.clear()
    monkeypatch.setattr(optimal, "COARSE_TICKS", 10**9)        # the plain bisection
    plain = optimal_move(W3, 1.0, 0.4, 1.5, rate, whole=True)
    assert plain.n == mv.n
    assert top <= 2 < sum(n > 0.8 * mv.n for n in sizes)
