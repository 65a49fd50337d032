"""MMZV (Eq. 9) and TOZV (Eq. 10) on their own: their constraints hold, their search reports."""

import numpy as np
import pytest

from msic.baselines.mmzv import eq9_jacobian, eq9_residual, mmzv
from msic.baselines.shapers import shaped_torb
from msic.baselines.tozv import (
    NoSolutionError,
    _Problem,
    bang_bang_from,
    tozv_conditions,
    tozv_move,
    tozv_stage,
)
from msic.core.fastest import fastest_tau_a
from msic.core.modal import modal_state, normalized_residual
from msic.core.nominal import NOMINAL_FREQS
from msic.core.profile import Profile
from msic.errors import InfeasibleError, MsicError
from msic.grid.optimal import optimal_stage

W3 = np.asarray(NOMINAL_FREQS)


# ------------------------------------------------------------------ MMZV

@pytest.mark.parametrize("zeta", [0.0, 0.05])
def test_mmzv_solves_eq9(zeta):
    z = np.full(3, zeta)
    res = mmzv(W3, z, starts=24)
    sh = res.shaper
    assert sh.n == 4                                       # N + 1 impulses
    assert sh.times[0] == 0.0 and np.all(np.diff(sh.times) > 0)
    assert np.max(np.abs(eq9_residual(sh.amplitudes, sh.times, W3, z))) < 1e-11
    assert sh.amplitudes.sum() == pytest.approx(1.0, abs=1e-12)
    assert np.max(sh.vibration(W3, z)) < 1e-11
    # shorter than the convolved ZV shaper (sum of half periods), Hyde's point
    assert sh.duration < np.sum(np.pi / (W3 * np.sqrt(1 - z**2)))
    # the kept one is the shortest found
    assert all(sh.duration <= c.duration + 1e-12 for c in res.candidates)
    mv = shaped_torb(sh, 1.0, 0.4, 1.5)
    assert np.max(normalized_residual(mv.profile, W3, z, 0.4)) < 1e-11


def test_mmzv_picks_the_fastest_move_given_limits():
    res = mmzv(W3, starts=24, a_max=1.0, v_max=1.4, distance=4.0)
    T = shaped_torb(res.shaper, 1.0, 1.4, 4.0).T
    assert all(T <= shaped_torb(c, 1.0, 1.4, 4.0).T + 1e-12 for c in res.candidates)


def test_eq9_jacobian_matches_finite_differences():
    z = np.array([0.05, 0.02, 0.1])
    a = np.array([0.2, 0.3, 0.4, 0.1])
    t = np.array([0.0, 0.4, 0.8, 1.3])
    J = eq9_jacobian(a, t, W3, z)
    x = np.concatenate((a, t[1:]))

    def f(x):
        return eq9_residual(x[:4], np.concatenate(([0.0], x[4:])), W3, z)

    Jn = np.array([(f(x + 1e-7 * e) - f(x - 1e-7 * e)) / 2e-7 for e in np.eye(7)]).T
    np.testing.assert_allclose(J, Jn, atol=1e-7)


def test_mmzv_reports_no_solution(monkeypatch):
    """When no start converges the search says so rather than returning a shaper."""
    import msic.baselines.mmzv as mod

    class NotConverged:
        cost = 1.0
        x = np.zeros(7)

    monkeypatch.setattr(mod, "least_squares", lambda *a, **k: NotConverged())
    with pytest.raises(InfeasibleError, match="none of 5 starts converged"):
        mmzv(W3, starts=5)
    with pytest.raises(InfeasibleError, match="starting points"):
        mmzv(W3, starts=0)


# ------------------------------------------------------------------ TOZV

def _check_eq10(st, v_f, a_max=1.0):
    """Eq. 10's form and its conditions to 1e-9, independently of the solver's own rows."""
    prof = st.profile
    assert st.tau[0] == 0.0 and np.all(np.diff(np.append(st.tau, st.tau_a)) >= 0)
    # +a_max first, then alternating: a_max H(tau_1) + 2 a_max sum (-1)^(k-1) H(tau_k)
    assert prof.a[0] == a_max
    assert np.all(np.abs(prof.a) == a_max) and np.all(prof.a[1:] == -prof.a[:-1])
    st_end = modal_state(prof, st.freqs, st.zetas)
    assert np.max(st_end.amplitude * st.freqs / v_f) <= 1e-9
    assert abs(prof.v_end - v_f) <= 1e-9 * v_f
    assert np.max(np.abs(st.conditions)) <= 1e-9


@pytest.mark.parametrize("v", [0.4, 1.4])
def test_tozv_meets_eq10(v):
    st = tozv_stage(W3, 1.0, v, starts=24)
    assert st.m == 2 * W3.size + 1
    _check_eq10(st, v)
    assert st.v_peak <= v * (1 + 1e-3)
    # TOZV uses the full acceleration throughout and beats the fastest MSIC
    assert st.tau_a < fastest_tau_a(W3, 1.0, v).tau_a


def test_tozv_seeded_by_the_digital_optimum_is_not_longer():
    v = 1.4
    seed = optimal_stage(W3, 1.0, v, 1000.0).profile
    plain = tozv_stage(W3, 1.0, v, starts=24)
    seeded = tozv_stage(W3, 1.0, v, starts=24, seed_profile=seed)
    _check_eq10(seeded, v)
    assert seeded.tau_a <= plain.tau_a + 1e-12
    # the continuous optimum is a lower bound of the digital one, within a tick
    assert seeded.tau_a <= seed.duration + 1e-12
    assert seed.duration - seeded.tau_a < 1e-3


def test_tozv_damped():
    z = np.full(3, 0.05)
    st = tozv_stage(W3, 1.0, 1.4, z, starts=24)
    _check_eq10(st, 1.4)


def test_tozv_conditions_jacobian():
    pb = _Problem(W3, np.array([0.0, 0.05, 0.1]), 1.0, 0.4)
    d = np.random.default_rng(1).uniform(0.05, 0.3, 7)
    J = pb.jac(d)
    Jn = np.array([(pb.cons(d + 1e-7 * e) - pb.cons(d - 1e-7 * e)) / 2e-7
                   for e in np.eye(7)]).T
    np.testing.assert_allclose(J, Jn, atol=1e-6)


def test_tozv_conditions_match_the_modal_closed_form():
    tau = np.array([0.0, 0.2, 0.5, 0.6, 0.9])
    ta = 1.3
    prof = Profile(np.append(tau, ta), np.array([1.0, -1.0, 1.0, -1.0, 1.0]))
    c = tozv_conditions(tau, ta, W3, np.zeros(3), 1.0, 0.4)
    st = modal_state(prof, W3)
    np.testing.assert_allclose(np.hypot(c[:3], c[3:6]), st.amplitude * W3 / 0.4, atol=1e-14)
    assert c[-1] == pytest.approx((prof.v_end - 0.4) / 0.4, abs=1e-14)


def test_tozv_says_when_no_solution_is_found():
    with pytest.raises(NoSolutionError, match="no TOZV solution found"):
        tozv_stage(W3, 1.0, 0.4, starts=0)
    # solutions exist but all pass v_max by more than allowed: say so, return nothing
    with pytest.raises(NoSolutionError, match="exceed v_max"):
        tozv_stage(W3, 1.0, 0.4, np.full(3, 0.05), starts=12, v_overshoot=1e-6)


def test_tozv_move_refuses_a_distance_too_short_to_cruise():
    with pytest.raises(InfeasibleError, match="distance"):
        tozv_move(W3, 1.0, 1.4, 1.0, starts=8)


def test_tozv_move_is_rest_to_rest():
    mv = tozv_move(W3, 1.0, 0.4, 1.5, starts=12)
    assert mv.profile.x_end == pytest.approx(1.5, abs=1e-12)
    assert abs(mv.profile.v_end) < 1e-14
    assert np.max(normalized_residual(mv.profile, W3, None, 0.4)) < 1e-9
    assert mv.T == pytest.approx(mv.tau_a + 1.5 / 0.4, abs=1e-12)


def test_bang_bang_from_splits_partial_ticks():
    prof = Profile(np.array([0.0, 1.0, 2.0, 3.0]), np.array([1.0, 0.5, -1.0]))
    d = bang_bang_from(prof, 1.0)
    # 1 + 0.75 at +1, 0.25 + 1 at -1
    np.testing.assert_allclose(d, [1.75, 1.25])
    assert bang_bang_from(Profile(np.array([0.0, 1.0]), np.array([-1.0])), 1.0) is None


def test_bad_input():
    with pytest.raises(MsicError):
        tozv_stage(W3, -1.0, 0.4)
    with pytest.raises(MsicError, match="v_f"):
        tozv_stage(W3, 1.0, 0.5, v_max=0.4)
