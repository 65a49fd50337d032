"""Property tests: every designed command is at rest in every designed mode."""

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from msic.core.design import design_steps
from msic.core.fastest import fastest_tau_a
from msic.core.modal import residual_amplitude, step_terms
from msic.core.move import move_from_stage
from msic.errors import IllConditionedError


@st.composite
def mode_sets(draw, max_modes: int = 6):
    n = draw(st.integers(1, max_modes))
    logs = draw(st.lists(st.floats(np.log(0.5), np.log(100.0)), min_size=n, max_size=n))
    w = np.sort(np.exp(logs))
    assume(np.all(np.diff(w) >= 0.01 * w[1:]))
    damped = draw(st.booleans())
    z = (np.array(draw(st.lists(st.floats(0.0, 0.2), min_size=n, max_size=n)))
         if damped else np.zeros(n))
    return w, z


def independent_residual(amps, dtau, w, z):
    """q, q' at tau_a by Duhamel's sum with the real-valued step terms (not the solver's path)."""
    tau_a = dtau * amps.size
    t_j = dtau * np.arange(amps.size + 1)
    c = np.diff(np.concatenate(([0.0], amps, [0.0])))
    S, D = step_terms(w[:, None], z[:, None], tau_a - t_j[None, :])
    return (S @ c) / w**2, (D @ c) / w


SETTINGS = settings(max_examples=60, deadline=None,
                    suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])


@SETTINGS
@given(modes=mode_sets(), tau_factor=st.floats(0.2, 3.0), v_f=st.floats(0.05, 3.0),
       distance_extra=st.floats(0.0, 5.0))
def test_designed_command_is_at_rest(modes, tau_factor, v_f, distance_extra):
    w, z = modes
    tau_a = tau_factor * 2 * np.pi / w.min()
    try:
        cmd = design_steps(w, tau_a, v_f, zetas=z)
    except IllConditionedError as exc:
        # refused: fine, but only with the specific error and a hint of where to go
        assert "condition number" in str(exc)
        return
    q, qd = independent_residual(cmd.amplitudes, cmd.dtau, w, z)
    amp = residual_amplitude(q, qd, w, z)
    assert np.all(amp <= 1e-8 * v_f / w)
    assert cmd.profile.v_end == pytest.approx(v_f, rel=1e-12)
    # the full move: ends at d at rest, and the modes are at rest at the end too
    d = v_f * tau_a + distance_extra
    move = move_from_stage(cmd, d)
    assert move.profile.x_end == pytest.approx(d, rel=1e-12, abs=1e-12)
    assert abs(move.profile.v_end) <= 1e-12 * v_f
    end = move.state_after(w, z)
    assert np.all(end.amplitude <= 2e-8 * v_f / w)


def test_not_every_case_is_refused():
    """The property above is not vacuous: most random cases are designed, not refused."""
    rng = np.random.default_rng(7)
    ok = 0
    for _ in range(200):
        n = rng.integers(1, 7)
        w = np.sort(np.exp(rng.uniform(np.log(0.5), np.log(100), n)))
        if np.any(np.diff(w) < 0.01 * w[1:]):
            continue
        try:
            design_steps(w, rng.uniform(0.2, 3.0) * 2 * np.pi / w.min(), 1.0)
            ok += 1
        except IllConditionedError:
            pass
    assert ok >= 100


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(modes=mode_sets(max_modes=4), a_max=st.floats(0.2, 5.0), v_f=st.floats(0.05, 2.0))
def test_fastest_is_first_feasible(modes, a_max, v_f):
    w, z = modes
    assume(w.max() / w.min() < 40)
    try:
        res = fastest_tau_a(w, a_max, v_f, zetas=z)
    except IllConditionedError:
        return
    cmd = res.command
    assert cmd.a_peak <= a_max * (1 + 1e-9)
    assert abs(cmd.amplitudes[res.binding_step - 1]) == pytest.approx(cmd.a_peak)
    # an independent dense scan below the answer finds nothing feasible
    from msic.core.design import amplitudes_batch, design_modes

    dm = design_modes(w, z)
    taus = np.linspace(v_f / a_max, res.tau_a - 1e-6, 4000)
    amp = np.abs(amplitudes_batch(dm, taus, v_f))
    # a singular tau_a gives a NaN row: left out (as -inf), not warned about
    peak = np.max(np.where(np.isnan(amp), -np.inf, amp), axis=-1)
    assert np.all(peak[np.isfinite(peak)] > a_max)
