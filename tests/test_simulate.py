"""The exact simulator against solve_ivp, the nonlinear reference, the figures of merit."""

import numpy as np
import pytest

from msic.core.modal import modal_state, step_terms
from msic.core.profile import Profile, steps_profile
from msic.errors import MsicError
from msic.plant.model.crane import CraneParams
from msic.plant.model.merit import (
    figures_of_merit,
    merit_of,
    residual_envelopes,
    rms,
    sweep_vib_amp,
    vib_amp,
)
from msic.plant.model.ode_reference import simulate_linear_ode, simulate_nonlinear
from msic.plant.model.simulate import modal_response, record_times, simulate
from msic.plant.model.slosh_model import modal_model
from msic.studies.inputs import msic_command, torb_command
from msic.studies.table2 import table2_rows

G = 9.81


@pytest.fixture(scope="module")
def plant(crane_model):
    return crane_model


@pytest.fixture(scope="module")
def moves(plant):
    return {"torb": torb_command(), "msic": msic_command(plant, 3)}


def relerr(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def direct_sum(profile, w, z, p, t):
    """The O(samples x jumps) Duhamel sum of msic.core.modal, as an independent reference."""
    tj, cj = profile.jumps()
    S, D = step_terms(w[:, None, None], z[:, None, None], t[None, :, None] - tj[None, None, :])
    return (p / w**2)[:, None] * (S @ cj), (p / w)[:, None] * (D @ cj)


# ------------------------------------------------------------------ closed form


def test_record_is_801_samples():
    t = record_times()
    assert t.size == 801 and t[0] == 0 and t[-1] == pytest.approx(8.0)


@pytest.mark.parametrize("zeta", [0.0, 0.03])
@pytest.mark.parametrize("which", ["torb", "msic"])
def test_closed_form_matches_solve_ivp_on_the_linear_equations(plant, moves, zeta, which):
    m = plant.with_damping(zeta)
    prof = moves[which].profile
    t = record_times()
    exact = simulate(m, prof, t)
    ode = simulate_linear_ode(m, prof, t, rtol=1e-12)
    for name in ("theta", "eta_rel", "eta_abs"):
        assert relerr(exact.output(name), ode.output(name)) < 1e-8
    assert np.allclose(exact.x, ode.x, rtol=0, atol=1e-8 * np.abs(ode.x).max())


def test_closed_form_matches_the_direct_duhamel_sum():
    rng = np.random.default_rng(3)
    edges = np.concatenate(([0.0], np.sort(rng.uniform(0, 3, 40)), [3.0]))
    prof = Profile(edges, rng.normal(size=edges.size - 1))
    w = np.array([4.6, 6.5, 16.7, 40.0])
    z = np.array([0.0, 0.02, 0.3, 0.7])
    p = np.array([-2.1, -0.1, 0.5, 1.0])
    t = np.linspace(-0.5, 6.0, 700)
    q, qd = modal_response(prof, w, z, p, t)
    q_ref, qd_ref = direct_sum(prof, w, z, p, t)
    assert np.allclose(q, q_ref, rtol=0, atol=1e-12 * np.abs(q_ref).max())
    assert np.allclose(qd, qd_ref, rtol=0, atol=1e-12 * np.abs(qd_ref).max())
    assert np.all(q[:, t < 0] == 0)


def test_tick_grid_equals_the_step_profile(plant, moves):
    prof = moves["msic"].profile
    # a drive's 1 kHz playback of the same command (with the step edges kept as
    # breakpoints): 5000+ intervals, most jumps zero
    edges = np.unique(np.concatenate((np.arange(0.0, prof.t[-1], 1e-3), prof.t)))
    grid = Profile(edges, prof.accel(0.5 * (edges[:-1] + edges[1:])))
    assert grid.a.size > 5000
    t = record_times(6.0, 1e-3)
    a, b = simulate(plant, prof, t), simulate(plant, grid, t)
    for name in ("theta", "eta_rel"):
        assert relerr(b.output(name), a.output(name)) < 1e-11
    # the closed form on the grid against the direct sum over its jumps
    q_ref, _ = direct_sum(grid, plant.freqs[:2], plant.zetas[:2], plant.p[:2], t[::50])
    assert np.allclose(b.q[:2, ::50], q_ref, rtol=0, atol=1e-10 * np.abs(q_ref).max())


def test_heavy_damping_on_a_long_grid_stays_finite_and_exact():
    rng = np.random.default_rng(0)
    edges = np.arange(0.0, 60.0 + 1e-9, 0.01)
    prof = Profile(edges, rng.normal(size=edges.size - 1))
    w = np.array([5.0, 40.0])
    z = np.array([0.5, 0.9])          # exp(zeta w t) would reach e^2160
    p = np.ones(2)
    t = np.linspace(0, 60, 301)
    q, qd = modal_response(prof, w, z, p, t)
    assert np.all(np.isfinite(q)) and np.all(np.isfinite(qd))
    tail = t >= 50
    q_ref, qd_ref = direct_sum(prof, w, z, p, t[tail])
    assert np.allclose(q[:, tail], q_ref, rtol=0, atol=1e-9 * np.abs(q_ref).max())


def test_end_state_agrees_with_the_designers_modal_state(plant, moves):
    prof = moves["torb"].profile
    st = modal_state(prof, plant.freqs, plant.zetas)
    q, qd = modal_response(prof, plant.freqs, plant.zetas, plant.p, [prof.t[-1]])
    assert np.allclose(q[:, 0], plant.p * st.q, rtol=1e-12, atol=1e-15)
    assert np.allclose(qd[:, 0], plant.p * st.qdot, rtol=1e-12, atol=1e-15)


def test_free_response_from_an_initial_state():
    w, z = np.array([3.0]), np.array([0.1])
    t = np.linspace(0, 5, 50)
    prof = Profile(np.array([0.0, 1e-9]), np.array([0.0]))
    q, qd = modal_response(prof, w, z, [1.0], t, q0=[0.2], qd0=[0.0])
    wd = 3.0 * np.sqrt(1 - 0.01)
    ref = 0.2 * np.exp(-0.3 * t) * (np.cos(wd * t) + 0.1 / np.sqrt(0.99) * np.sin(wd * t))
    assert np.allclose(q[0], ref, atol=1e-14)
    assert np.allclose(qd[0], -0.2 * 3.0 / np.sqrt(0.99) * np.exp(-0.3 * t) * np.sin(wd * t),
                       atol=1e-14)


def test_constant_acceleration_settles_with_the_surface_parallel_to_the_bottom(plant):
    m = plant.with_damping(0.05)
    prof = Profile(np.array([0.0, 200.0]), np.array([0.5]))
    r = simulate(m, prof, [150.0])
    assert r.theta[0] == pytest.approx(-0.5 / G, rel=1e-9)
    assert abs(r.eta_rel[0]) < 1e-12
    assert r.eta_abs[0] == pytest.approx(0.125 * -0.5 / G, rel=1e-9)


def test_msic_from_every_plant_mode_leaves_the_plant_at_rest(plant):
    cmd = msic_command(plant, plant.n_modes)
    env = residual_envelopes(plant, cmd.profile)
    r = simulate(plant, cmd.profile, np.linspace(cmd.T, cmd.T + 3, 300))
    assert np.max(env) < 1e-9
    assert np.max(np.abs(r.theta)) < 1e-9 and np.max(np.abs(r.eta_rel)) < 1e-9


# ------------------------------------------------------------------ nonlinear reference


def test_nonlinear_agrees_at_small_amplitude_and_departs_with_it(plant, moves):
    base = moves["torb"].profile
    t = record_times()
    errs = []
    for scale in (0.01, 0.3, 1.0, 3.0):
        prof = Profile(base.t, base.a * scale)
        lin, nl = simulate(plant, prof, t), simulate_nonlinear(plant, prof, t)
        errs.append(max(relerr(nl.theta, lin.theta), relerr(nl.eta_rel, lin.eta_rel)))
    assert errs[0] < 1e-4
    assert all(a < b for a, b in zip(errs, errs[1:], strict=False))
    assert errs[-1] > 0.1       # 3 m/s^2 swings the container ~37 degrees


def test_nonlinear_model_linearizes_to_the_same_equations(plant, moves):
    prof = Profile(moves["msic"].profile.t, moves["msic"].profile.a * 1e-4)
    t = record_times(6.0, 0.05)
    m = plant.with_damping(0.02)
    lin, nl = simulate(m, prof, t), simulate_nonlinear(m, prof, t, rtol=1e-11)
    assert relerr(nl.theta, lin.theta) < 1e-6
    assert relerr(nl.eta_rel, lin.eta_rel) < 1e-6
    # eta_abs has the second-order (l + H - h)(1 - cos theta): relative ~ theta (l + H)/W
    assert relerr(nl.eta_abs, lin.eta_abs) < 1e-4


def test_ode_references_need_the_full_model(plant, moves):
    with pytest.raises(MsicError):
        simulate_linear_ode(plant.first(3), moves["torb"].profile)
    with pytest.raises(MsicError):
        simulate_nonlinear(modal_model(CraneParams(), 3, locked=True), moves["torb"].profile)


# ------------------------------------------------------------------ figures of merit


def test_figures_of_merit_are_what_they_say(plant, moves):
    prof = moves["torb"].profile
    r = simulate(plant, prof)
    mt = merit_of(plant, prof, r)
    assert mt.n_samples == 801
    assert mt.theta_rms == pytest.approx(np.sqrt(np.mean(r.theta**2)))
    assert mt.eta_rms == pytest.approx(rms(r.eta_rel))
    assert mt.eta_peak == pytest.approx(np.abs(r.eta_rel).max())
    assert mt.vib_amp == pytest.approx(mt.theta_rms + mt.eta_rms / 0.025)
    assert vib_amp(0.01, 0.0005, 0.025) == pytest.approx(0.03)
    # the residual bound holds on the free oscillation after the move
    after = simulate(plant, prof, np.linspace(prof.t[-1], prof.t[-1] + 10, 4000))
    assert np.abs(after.eta_rel).max() <= mt.residual_eta * (1 + 1e-9)
    assert np.abs(after.theta).max() <= mt.residual_theta * (1 + 1e-9)
    assert np.abs(after.theta).max() > 0.9 * mt.residual_theta
    assert figures_of_merit(plant, prof) == mt
    with pytest.raises(MsicError):
        rms([])


def test_shaping_reduces_every_figure(plant, moves):
    a = figures_of_merit(plant, moves["torb"].profile)
    b = figures_of_merit(plant, moves["msic"].profile)
    for f in ("theta_rms", "eta_rms", "eta_peak", "residual_theta", "vib_amp"):
        assert getattr(b, f) < getattr(a, f)


def test_table2_fastest_msic_on_this_plant():
    rows = table2_rows(h_over_w=(0.1,), extras=(0.0, 0.2))
    fast, slow = rows
    assert fast.T_torb == pytest.approx(4.15)
    assert fast.increase <= 0.30
    assert fast.reduction >= 0.85
    assert slow.tau_a == pytest.approx(fast.tau_a + 0.2)
    assert slow.eta_rms < fast.eta_rms


def test_sweep_is_zero_vibration_only_at_the_design_point(plant):
    cmd = msic_command(plant, plant.n_modes)
    hs = [0.0125, 0.025, 0.0375]
    res = sweep_vib_amp(cmd.profile, [CraneParams(h=h) for h in hs], 6)
    assert res.vib_amp.shape == (3,)
    assert res.residual_eta[1] < 1e-9
    assert res.residual_eta[0] > 1e-5 and res.residual_eta[2] > 1e-5


def test_steps_profile_response_is_linear_in_the_input(plant):
    a = steps_profile([0.3, -0.2, 0.5], 0.4)
    b = steps_profile([0.6, -0.4, 1.0], 0.4)
    t = record_times(4.0)
    assert np.allclose(2 * simulate(plant, a, t).eta_rel, simulate(plant, b, t).eta_rel)
