"""Input shapers on their own: zero vibration at the design frequencies, unit sum, shaped TORB."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from msic.baselines.shapers import (
    Shaper,
    ei,
    merge_events,
    multimode,
    shape_profile,
    shaped_torb,
    zv,
    zvd,
)
from msic.baselines.torb import torb
from msic.core.modal import normalized_residual
from msic.core.nominal import NOMINAL_FREQS
from msic.core.profile import Profile
from msic.errors import MsicError
from msic.grid.playback import sampled_profile

W3 = NOMINAL_FREQS
ZETAS = (0.0, 0.02, 0.1, 0.3)


@pytest.mark.parametrize("zeta", ZETAS)
@pytest.mark.parametrize("make", [zv, zvd])
def test_zv_zvd_cancel_their_mode_with_damping(make, zeta):
    w = 5.3
    sh = make(w, zeta)
    assert sh.amplitudes.sum() == pytest.approx(1.0, abs=1e-15)
    assert np.all(sh.amplitudes > 0) and sh.times[0] == 0.0
    assert sh.vibration([w], [zeta])[0] < 1e-14
    # and the vibration really depends on the frequency (not trivially zero)
    assert sh.vibration([1.3 * w], [zeta])[0] > 1e-3
    if make is zvd:         # ZVD: flat at the design frequency too
        h = 1e-4 * w
        dv = (sh.vibration([w + h], [zeta])[0] - sh.vibration([w - h], [zeta])[0]) / (2 * h)
        assert abs(dv) * w < 1e-6


@pytest.mark.parametrize("zeta", ZETAS)
def test_ei_is_v_tol_at_the_mode_and_zero_at_two_frequencies_around_it(zeta):
    w, v = 4.0, 0.05
    sh = ei(w, zeta, v)
    lo, hi = sh.zero_freqs
    assert lo < w < hi
    assert sh.amplitudes.sum() == pytest.approx(1.0, abs=1e-14)
    assert np.all(sh.amplitudes > 0)
    assert sh.vibration([w], [zeta])[0] == pytest.approx(v, abs=1e-12)
    assert np.max(sh.vibration([lo, hi], [zeta, zeta])) < 1e-12
    # a local maximum at w (dV/dw = 0) and within v_tol across [lo, hi]
    r = np.linspace(lo, hi, 401)
    curve = sh.vibration(r, np.full_like(r, zeta))
    assert np.max(curve) <= v + 1e-9


def test_ei_undamped_is_the_closed_form():
    w, v = 3.0, 0.05
    sh = ei(w, 0.0, v)
    np.testing.assert_allclose(sh.amplitudes, [(1 + v) / 4, (1 - v) / 2, (1 + v) / 4],
                               atol=1e-15)
    np.testing.assert_allclose(sh.times, [0, np.pi / w, 2 * np.pi / w], atol=1e-15)


def test_damped_ei_agrees_with_singhose_curve_fit():
    """A check only: Singhose et al.'s fits for A1, A3 (V = 5 %) are within their fit error."""
    v, z = 0.05, 0.1
    a1 = (0.24968 + 0.24961 * v + 0.80008 * z + 1.23328 * v * z + 0.49599 * z**2
          + 3.17316 * v * z**2)
    a3 = (0.25149 + 0.21474 * v - 0.83249 * z + 1.41498 * v * z + 0.85181 * z**2
          - 4.90094 * v * z**2)
    sh = ei(2.0, z, v)
    assert sh.amplitudes[0] == pytest.approx(a1, abs=2e-3)
    assert sh.amplitudes[2] == pytest.approx(a3, abs=2e-3)


@pytest.mark.parametrize("kind,count", [("zv", 8), ("zvd", 27), ("ei", 27)])
def test_multimode_convolution(kind, count):
    z = (0.0, 0.05, 0.02)
    sh = multimode(kind, W3, z)
    assert sh.n == count                          # 2^N or 3^N, none coincide here
    assert sh.amplitudes.sum() == pytest.approx(1.0, abs=1e-14)
    assert np.all(np.diff(sh.times) > 0)
    vib = sh.vibration(W3, z)
    if kind == "ei":
        assert np.all(vib <= 0.05 + 1e-12)       # each factor leaves <= V at its own mode
    else:
        assert np.max(vib) < 1e-13
    # duration is the sum of the parts'
    parts = {"zv": zv, "zvd": zvd, "ei": ei}[kind]
    assert sh.duration == pytest.approx(sum(parts(w, zz).duration for w, zz in
                                            zip(W3, z, strict=True)),
                                        rel=1e-12)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.floats(1.0, 60.0), min_size=1, max_size=4, unique=True),
       st.floats(0.0, 0.3))
def test_multimode_zv_cancels_every_mode(ws, zeta):
    ws = sorted(ws)
    if np.any(np.diff(ws) < 1e-3 * ws[-1]):
        return
    zs = [zeta] * len(ws)
    for kind in ("zv", "zvd"):
        sh = multimode(kind, ws, zs)
        assert sh.amplitudes.sum() == pytest.approx(1.0, abs=1e-12)
        assert np.max(sh.vibration(ws, zs)) < 1e-10


@pytest.mark.parametrize("zeta", [0.0, 0.05])
@pytest.mark.parametrize("kind", ["zv", "zvd"])
@pytest.mark.parametrize("v,d", [(0.4, 1.5), (1.4, 4.0)])
def test_shaped_torb_is_at_rest_and_keeps_the_limits(kind, zeta, v, d):
    z = (zeta,) * 3
    sh = multimode(kind, W3, z)
    mv = shaped_torb(sh, 1.0, v, d)
    prof = mv.profile
    assert prof.a_peak <= 1.0 + 1e-12
    assert prof.x_end == pytest.approx(d, abs=1e-12)
    assert abs(prof.v_end) < 1e-14
    assert mv.T == pytest.approx(torb(1.0, v, d).T + sh.duration, abs=1e-12)
    assert prof.duration == pytest.approx(mv.T, abs=1e-12)
    assert np.max(normalized_residual(prof, W3, z, v)) < 1e-12
    assert np.max(normalized_residual(mv.stage, W3, z, v)) < 1e-12
    # the unshaped TORB is far from rest: the shaper did the work
    assert np.max(normalized_residual(torb(1.0, v, d).profile, W3, z, v)) > 0.05


def test_shaping_is_convolution():
    """The shaped velocity is sum_k A_k v(t - t_k), at arbitrary times."""
    base = torb(1.0, 0.4, 1.5).profile
    sh = multimode("zvd", W3[:2])
    shaped = shape_profile(base, sh)
    t = np.linspace(-0.5, 8.0, 997)
    expect = sum(a * base.velocity(t - tk) for a, tk in
                 zip(sh.amplitudes, sh.times, strict=True))
    expect = np.where(t < 0, 0.0, expect)
    np.testing.assert_allclose(shaped.velocity(t), expect, atol=1e-13)


def test_negative_impulses_lower_the_base_acceleration():
    # a valid two-mode-free shaper with a negative impulse (sum 1): partial sums reach 1.5
    sh = Shaper("test", np.array([0.0, 0.3, 0.6]), np.array([1.5, -1.0, 0.5]))
    assert sh.peak_partial_sum == pytest.approx(1.5)
    mv = shaped_torb(sh, 1.0, 0.4, 1.5)
    assert mv.a_base < 1.0
    assert mv.profile.a_peak <= 1.0 + 1e-12
    assert mv.profile.x_end == pytest.approx(1.5, abs=1e-12)


def test_merge_events_adds_coincident_times():
    t, c = merge_events([0.3, 0.1, 0.3 + 1e-15, 0.2], [1.0, 2.0, 3.0, 4.0])
    np.testing.assert_allclose(t, [0.1, 0.2, 0.3])
    np.testing.assert_allclose(c, [2.0, 4.0, 4.0])


def test_played_back_shaper_is_nearly_zero_vibration():
    """Shaped TORB's switch times are off the tick grid: small, nonzero residual after playback."""
    sh = multimode("zv", W3)
    prof = shaped_torb(sh, 1.0, 0.4, 1.5).profile
    played = sampled_profile(prof, 1000.0)
    res = normalized_residual(played, W3, None, 0.4)
    assert np.max(res) < 1e-4 and np.max(res) > 1e-12


@pytest.mark.parametrize("bad", [dict(omega=-1.0), dict(omega=2.0, zeta=1.0),
                                 dict(omega=2.0, v_tol=0.0), dict(omega=2.0, v_tol=0.7)])
def test_bad_shaper_input(bad):
    with pytest.raises(MsicError):
        ei(**bad)


def test_unknown_kind():
    with pytest.raises(MsicError, match="shaper"):
        multimode("zvdd", W3)


def test_profile_roundtrip_of_shaped_command():
    sh = zv(4.0)                                   # half period pi/4 < 1 s: the copies overlap
    p = Profile(np.array([0.0, 1.0]), np.array([2.0]))
    out = sh.apply(p)
    np.testing.assert_allclose(out.t, [0.0, np.pi / 4, 1.0, 1.0 + np.pi / 4])
    np.testing.assert_allclose(out.a, [1.0, 2.0, 1.0])
    gap = zv(3.0).apply(p)                         # pi/3 > 1 s: a gap between them
    np.testing.assert_allclose(gap.a, [1.0, 0.0, 1.0], atol=1e-15)
