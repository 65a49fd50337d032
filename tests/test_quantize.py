"""Tick-exact quantization (msic.grid.quantize) and the counts encoding
(msic_codegen.encoding.counts)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from msic.core.design import amplitudes_batch, design_modes
from msic.core.modal import modal_state
from msic.core.move import plan_move
from msic.core.nominal import NOMINAL_FREQS
from msic.errors import MsicError
from msic.grid.quantize import quantize_exact, quantize_optimal, quantize_round
from msic.grid.tick_timing import check_nyquist, check_rate
from msic_codegen.encoding.count_rounding import round_to_weighted_sum
from msic_codegen.encoding.counts import check_resolution, encode_counts, target_counts
from msic_codegen.spec.table import build_table

NOMINAL = NOMINAL_FREQS


def residual(profile, w, z, v):
    w = np.asarray(w, float)
    return modal_state(profile, w, z).amplitude * w / v


def infeasible_below(dm, rate, n, a_max, v):
    """True if n - 1 ticks per step cannot keep |A_k| <= a_max (or is singular)."""
    if n == 1:
        return True
    g = np.max(np.abs(amplitudes_batch(dm, [dm.m * (n - 1) / rate], v)))
    return not (np.isfinite(g) and g <= a_max)


@pytest.mark.parametrize("rate", [1000, 100])
def test_nominal_exact_design(rate):
    dm = design_modes(NOMINAL)
    ref = plan_move(dm, 1.0, 0.4, 1.5)
    qd = quantize_exact(dm, rate, 1.0, 0.4, 1.5, reference=ref)
    assert qd.step_ticks >= 1 and set(qd.step_lengths) == {qd.step_ticks}
    assert np.max(np.abs(qd.amplitudes)) <= 1.0
    assert infeasible_below(dm, rate, qd.step_ticks, 1.0, qd.v_cruise)
    assert qd.v_cruise <= 0.4
    # the move covers d exactly: d = v (tau_a + tau_c) with whole ticks
    n_move = qd.ticks_accel + qd.ticks_cruise
    assert qd.v_cruise * n_move / rate == pytest.approx(1.5, rel=1e-13)
    prof = qd.profile
    assert np.allclose(prof.t * rate, np.rint(prof.t * rate), rtol=0, atol=1e-9)
    assert prof.x_end == pytest.approx(1.5, rel=1e-12)
    assert abs(prof.v_end) < 1e-14
    r = residual(prof, dm.freqs, dm.zetas, qd.v_cruise)
    assert np.all(r <= 1e-9)
    # the nominal cruise is already whole ticks (d / v_max = 3.75 s), so the grid costs < m ticks
    assert 0 <= qd.cost_ticks <= qd.m
    rd = quantize_round(ref, rate, 1.0)
    rr = residual(rd.profile, dm.freqs, dm.zetas, rd.v_cruise)
    assert np.all(rr > 1e3 * np.maximum(r, 1e-15))
    assert np.max(rr) > 1e-4


def test_cost_bound_is_the_step_rounding_plus_the_cruise_rounding():
    dm = design_modes(NOMINAL)
    qd = quantize_exact(dm, 1000, 1.0, 0.4, 1.4567)    # d / v_max not whole ticks
    assert qd.ticks_total <= math.ceil(qd.T_continuous * 1000) + qd.m
    assert qd.v_cruise < 0.4
    assert qd.profile.x_end == pytest.approx(1.4567, rel=1e-12)


def test_short_move_is_distance_limited_and_still_exact():
    dm = design_modes(NOMINAL)
    qd = quantize_exact(dm, 500, 1.0, 0.4, 0.05)
    assert qd.limited_by == "distance"
    assert qd.v_cruise < 0.4 and np.max(np.abs(qd.amplitudes)) <= 1.0
    assert qd.profile.x_end == pytest.approx(0.05, rel=1e-12)
    assert np.all(residual(qd.profile, dm.freqs, dm.zetas, qd.v_cruise) <= 1e-9)
    assert qd.ticks_total <= math.ceil(qd.T_continuous * 500) + 2 * qd.m == qd.cost_bound_ticks


def test_round_mode_rounds_the_continuous_step_times():
    dm = design_modes(NOMINAL)
    ref = plan_move(dm)
    rd = quantize_round(ref, 100, 1.0)
    edges = np.concatenate(([0], np.cumsum(rd.step_lengths)))
    assert np.array_equal(edges, np.rint(np.arange(8) * ref.stage.dtau * 100))
    assert np.array_equal(rd.amplitudes, ref.stage.amplitudes)
    assert rd.step_ticks == 0           # unequal steps


@pytest.mark.parametrize("bad", [0, -5, 1.5, "abc", "10.5", True, 2_000_000, float("nan"), None])
def test_rate_must_be_a_positive_whole_number(bad):
    with pytest.raises(MsicError, match="rate=.*positive whole number"):
        check_rate(bad)


def test_rate_accepts_whole_numbers_given_as_text_or_float():
    assert check_rate("1000") == 1000 and check_rate(100.0) == 100


def test_nyquist_refusal_names_the_frequency_and_the_rate_needed():
    w = np.array(NOMINAL)
    with pytest.raises(MsicError) as exc:
        check_nyquist(3, w)
    msg = str(exc.value)
    assert "rate=3" in msg and "at least 4 Hz" in msg and "10.98" in msg and "Nyquist" in msg
    check_nyquist(4, w)


def test_counts_encoding_ends_exactly_on_the_target_count():
    dm = design_modes(NOMINAL)
    c = 2e5
    p = target_counts(1.5, c)
    qd = quantize_exact(dm, 1000, 1.0, 0.4, p / c)
    enc = encode_counts(qd, c)
    n_move = qd.ticks_accel + qd.ticks_cruise
    # n sum(alpha) = P Q / N: the identity the exact end rests on
    assert qd.step_ticks * sum(enc.accel_q) * n_move == p * enc.q_scale
    assert max(abs(a) for a in enc.accel_q) < 2**31 - 1
    assert np.all(np.abs(enc.accel_si(1000)) <= 1.0)
    assert np.allclose(enc.accel_si(1000), qd.amplitudes, rtol=0, atol=1e-8)
    tab = build_table(qd, units="counts", dtype="int32", encoding=enc, counts_per_m=c)
    pb = tab.playback()
    assert pb.position_counts.dtype == np.int64
    assert pb.position_counts[-1] == p and pb.raw_velocity[-1] == 0
    assert pb.raw_position[-1] == 2 * enc.q_scale * p


def test_vectorized_integer_playback_equals_a_tick_loop():
    dm = design_modes((3.0, 7.5))
    c = 1e5
    qd = quantize_exact(dm, 100, 0.8, 0.3, target_counts(1.2, c) / c)
    tab = build_table(qd, units="counts", dtype="int32", encoding=encode_counts(qd, c),
                      counts_per_m=c)
    pb = tab.playback()
    q = tab.q_scale
    x2 = v = 0
    acc = tab.tick_accel().tolist() + [0]
    for k, a in enumerate(acc):        # the C routine, one tick at a time (Python ints)
        assert pb.position_counts[k] == (x2 + q) // (2 * q)
        assert pb.raw_velocity[k] == v and pb.raw_accel[k] == a
        x2 += 2 * v + a
        v += a


def test_counts_too_coarse_says_by_how_much():
    with pytest.raises(MsicError) as exc:
        check_resolution(100.0, np.array(NOMINAL), 0.4)
    msg = str(exc.value)
    assert "counts_per_m=100" in msg and "at least 1373 counts/m" in msg
    assert "13.7 %" in msg and "13.7 times" in msg
    assert check_resolution(1e5, np.array(NOMINAL), 0.4) < 0.01


def test_target_count_limits():
    with pytest.raises(MsicError, match="less than one count"):
        target_counts(1.5, 0.2)
    with pytest.raises(MsicError, match="int32"):
        target_counts(1.5, 2e9)


@st.composite
def designs(draw):
    n = draw(st.integers(1, 4))
    w0 = draw(st.floats(2.0, 8.0))
    ratios = draw(st.lists(st.floats(1.25, 2.0), min_size=n - 1, max_size=n - 1))
    w = [w0]
    for r in ratios:
        w.append(w[-1] * r)
    rate = draw(st.integers(100, 10_000))
    a_max = draw(st.floats(0.5, 3.0))
    v_max = draw(st.floats(0.2, 1.0))
    d = draw(st.floats(0.3, 4.0))
    return tuple(w), rate, a_max, v_max, d


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(designs())
def test_random_designs_are_tick_exact_smallest_and_zero_vibration(case):
    w, rate, a_max, v_max, d = case
    dm = design_modes(w)
    qd = quantize_exact(dm, rate, a_max, v_max, d)
    assert np.max(np.abs(qd.amplitudes)) <= a_max and qd.v_cruise <= v_max * (1 + 1e-12)
    assert np.all(residual(qd.profile, dm.freqs, dm.zetas, qd.v_cruise) <= 1e-9)
    assert qd.profile.x_end == pytest.approx(d, rel=1e-11)
    if qd.limited_by == "v_max":       # (a short move can cost more: see cost_bound_ticks)
        if qd.ticks_total > qd.cost_bound_ticks:
            # only when the feasible window the continuous tau_a opens is narrower than m
            # ticks, so the first whole-tick length after it is not feasible
            n0 = math.ceil(qd.tau_a_continuous * rate / dm.m)
            assert n0 < qd.step_ticks and infeasible_below(dm, rate, n0 + 1, a_max, qd.v_cruise)
        # no shorter step length reaches v_max within a_max with its velocity peak within
        # v_max (a stage whose velocity overshoots is slowed, so it cannot be faster)
        ns = np.arange(1, qd.step_ticks)
        amps = amplitudes_batch(dm, dm.m * ns / rate, qd.v_cruise)
        g = np.max(np.abs(amps), axis=-1)
        peak = np.max(np.abs(np.cumsum(amps, axis=-1)), axis=-1) * ns / rate
        ok = np.isfinite(g) & (g <= a_max) & (peak <= v_max * (1 + 1e-12))
        assert not ok.any()
    # the velocity limit holds through the stages too
    assert np.max(np.abs(qd.profile.v_edges)) <= v_max * (1 + 1e-12)


@pytest.mark.parametrize("seed", range(5))
def test_optimal_design_is_a_shorter_exact_table_float_and_int32(seed):
    from msic_codegen.spec.bounds import residual_limit

    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 4))
    w = np.sort(rng.uniform(2.0, 15.0, n)) * (1 + 0.1 * np.arange(n))
    z = rng.uniform(0.0, 0.05, n)
    dm = design_modes(w, z, zvd_modes="all" if seed == 4 else None)
    rate, a_max, v_max, d = 250, float(rng.uniform(0.5, 2.0)), 0.5, 2.0
    qo = quantize_optimal(dm, rate, a_max, v_max, d)
    qe = quantize_exact(dm, rate, a_max, v_max, d)
    assert qo.quantize == "optimal" and qo.ends_exactly
    assert qo.ticks_total <= qe.ticks_total and qo.ticks_accel <= qe.ticks_accel
    assert sum(qo.step_lengths) == qo.ticks_accel and 1 in qo.step_lengths
    assert np.max(np.abs(qo.amplitudes)) <= a_max * (1 + 1e-12)
    assert qo.profile.x_end == pytest.approx(d, rel=1e-12) and abs(qo.profile.v_end) < 1e-12
    assert np.max(residual(qo.profile, w, z, qo.v_cruise)) <= 1e-9
    enc = encode_counts(qo, 1e5)
    tab = build_table(qo, units="counts", dtype="int32", counts_per_m=1e5, encoding=enc)
    pb = tab.playback()
    assert int(pb.position_counts[-1]) == tab.target_counts == 200_000
    assert int(pb.raw_velocity[-1]) == 0
    assert np.max(tab.residual()[0]) <= residual_limit(tab)


@given(st.lists(st.floats(-1e6, 1e6), min_size=2, max_size=12), st.data())
def test_weighted_rounding_meets_its_sum_and_moves_only_one_tick_steps_far(real, data):
    u = np.array(data.draw(st.lists(st.integers(1, 50), min_size=len(real),
                                    max_size=len(real))), dtype=np.int64)
    u[data.draw(st.integers(0, len(real) - 1))] = 1
    r = np.array(real)
    total = int(round(float(np.dot(r, u)))) + data.draw(st.integers(-3, 3))
    alpha = np.array(round_to_weighted_sum(r, u, total, 2**31 - 1))
    assert int(np.dot(alpha, u)) == total
    far = np.abs(alpha - r) > 0.5 + 1e-9
    assert np.all(u[far] == 1)
    # what moved the one-tick steps is at most the rounding of all the others plus 3,
    # spread evenly: none moves more than its share beyond its own rounding
    assert np.sum(np.abs(alpha - r)[u == 1]) <= 0.5 * u.sum() + 3 + 1e-6
    defect = abs(total - int(np.dot(np.rint(r), u)))
    share = -(-defect // int(np.sum(u == 1)))
    assert np.max(np.abs(alpha - r)[u == 1]) <= share + 0.5 + 1e-6


def test_optimal_design_refuses_ei_partial_zvd_and_short_moves():
    with pytest.raises(MsicError, match="robust"):
        quantize_optimal(design_modes(NOMINAL, virtual=[4.0]), 1000)
    with pytest.raises(MsicError, match="zvd_modes"):
        quantize_optimal(design_modes(NOMINAL, zvd_modes=[2]), 1000)
    with pytest.raises(MsicError, match="distance"):
        quantize_optimal(design_modes(NOMINAL), 1000, 1.0, 1.4, 1.0)
