"""The full move: rest to rest over d, within the limits, short distances included."""

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from msic.baselines.torb import torb
from msic.core.design import design_modes
from msic.core.move import plan_move
from msic.errors import IllConditionedError, InfeasibleError


@st.composite
def cases(draw):
    n = draw(st.integers(1, 4))
    w = [draw(st.floats(2.0, 8.0))]
    for _ in range(n - 1):
        w.append(w[-1] * draw(st.floats(1.2, 2.0)))
    d = draw(st.one_of(st.floats(0.02, 0.5), st.floats(0.5, 4.0)))
    return (tuple(w), draw(st.sampled_from([None, "all"])), draw(st.floats(0.5, 3.0)),
            draw(st.floats(0.2, 1.0)), d)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cases())
def test_every_move_is_rest_to_rest_within_limits(case):
    w, zvd, a_max, v_max, d = case
    dm = design_modes(w, zvd_modes=zvd)
    try:
        move = plan_move(dm, a_max, v_max, d)
    except IllConditionedError:
        return
    assert move.tau_c >= 0 and move.v_cruise <= v_max * (1 + 1e-12)
    assert move.stage.a_peak <= a_max * (1 + 1e-9)
    assert move.profile.x_end == pytest.approx(d, rel=1e-11)
    assert abs(move.profile.v_end) <= 1e-12 * v_max
    assert move.T == pytest.approx(move.tau_a + d / move.v_cruise, rel=1e-12)
    assert max(move.state_after(dm.freqs).amplitude * dm.freqs / move.v_cruise) < 1e-9
    assert (move.limited_by == "v_max") == (move.v_cruise == v_max)
    assert move.limited_by in ("v_max", "distance", "v_peak")
    # the velocity limit holds during the stages too, not only in the cruise
    assert max(abs(move.profile.v_edges)) <= v_max * (1 + 1e-12)
    # no shaped move beats the rigid-body optimum
    assert move.T >= torb(a_max, v_max, d).T - 1e-12
    # a cruise is a real phase or none: not the nanoseconds a minimizer stops short by
    assert move.tau_c <= 1e-9 * move.tau_a or move.tau_c >= 1e-6


def test_zvd_overshoot_lowers_the_cruise_to_keep_v_max(paper_freqs):
    w = paper_freqs
    move = plan_move(w, 1.0, 0.4, 1.5, zvd_modes=[1, 2])
    assert move.limited_by == "v_peak" and move.v_cruise <= 0.4
    assert max(abs(move.profile.v_edges)) == pytest.approx(0.4, rel=1e-9)
    # the fastest stage at v_max overshoots: slowing it down would take longer
    from msic.core.fastest import fastest_tau_a

    fast = fastest_tau_a(w, 1.0, 0.4, zvd_modes=[1, 2]).command
    r = max(abs(fast.profile.v_edges)) / 0.4
    assert r > 1.01
    assert move.T <= fast.tau_a + 1.5 * r / 0.4


def test_short_move_beats_the_slowed_fastest_stage(paper_freqs):
    """Too short to reach v_max: the planner's T is no worse than the fastest stage slowed."""
    w = paper_freqs
    long = plan_move(w, 1.0, 0.4, 1.5)
    d = 0.3
    short = plan_move(w, 1.0, 0.4, d)
    assert short.limited_by == "distance" and short.v_cruise < 0.4
    # the fastest-at-v_max stage scaled down to reach d with no cruise takes 2 tau_a
    assert short.T <= 2 * long.tau_a + 1e-9


def test_distance_limited_zvd_ends_its_stage_on_the_corner():
    """Section 4.3's move with ZVD on the plant's four modes: T is minimal with no cruise."""
    w = (4.6509, 6.4683, 16.6548, 23.838)
    move = plan_move(w, 1.0, 1.4, 4.0, zvd_modes="all")
    assert move.limited_by == "distance"
    assert move.tau_c <= 1e-9 * move.tau_a
    assert move.T == pytest.approx(2 * move.tau_a, rel=1e-9)
    assert move.stage.a_peak <= 1.0 * (1 + 1e-9) and move.profile.x_end == pytest.approx(4.0)
    # the corner is the optimum: a shorter stage breaks a_max, a longer one takes longer
    with pytest.raises(InfeasibleError):
        plan_move(w, 1.0, 1.4, 4.0, zvd_modes="all", tau_a=move.tau_a * (1 - 1e-4))
    assert plan_move(w, 1.0, 1.4, 4.0, zvd_modes="all", tau_a=move.tau_a * (1 + 1e-4)).T > move.T
