"""The output-error fit (msic.plant.identification.modal_input_fit): modes refined with the input
known.

Records as tests/test_identify_battery.py makes them (the crane's modal model, a push-pull
of the jib of 0.15 s each way, 4 s of free response from its end, noise 5 % of each
signal's rms, noise seed = trial seed), started from ``identify``'s free-response modes.
The bound they are held to is the Cramer-Rao bound of the known-input model, computed
here independently: each mode's p = 1 response by scipy.signal.lsim (zero-order hold on a
1 ms grid through the kick's corners) and its derivatives in (w, zeta) by central
differences; gains and offsets as further parameters.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from msic.core.profile import Profile
from msic.errors import DesignError
from msic.plant.identification.identify import identify
from msic.plant.identification.modal_input_fit import fit_with_input, refine_identification

sys.path.insert(0, str(Path(__file__).parent))
from test_identify_battery import BOTH, KICK, NOISE, SHARE, crb, plant_case  # noqa: E402

CRB_KEEP = 0.002


def _lsim_response(t: np.ndarray, w: float, z: float) -> np.ndarray:
    """q'' + 2 z w q' + w^2 q = u'' (p = 1) for the kick, sampled at ``t`` (lsim, ZOH)."""
    grid = np.arange(0.0, t[-1] + 5e-4, 1e-3)
    u = np.where(grid < 0.15 - 1e-12, 1.0, np.where(grid < 0.3 - 1e-12, -1.0, 0.0))
    sys_ = signal.lti([1.0], [1.0, 2 * z * w, w * w])
    _, q, _ = signal.lsim(sys_, u, grid, interp=False)
    return np.interp(t, grid, q)


def crb_known_input(case) -> tuple[np.ndarray, np.ndarray]:
    """1-sigma CRB of w_n (relative) of the modes carrying >= CRB_KEEP of some signal."""
    keep = np.flatnonzero(np.max(case.share, axis=0) >= CRB_KEEP)
    w, z = case.freqs[keep], case.zetas[keep]
    K, S, n = keep.size, case.clean.shape[0], case.t.size
    r = np.array([_lsim_response(case.t, w[k], z[k]) for k in range(K)])
    dr = np.empty((2 * K, n))
    for k in range(K):
        h = 1e-6 * w[k]
        dr[k] = (_lsim_response(case.t, w[k] + h, z[k])
                 - _lsim_response(case.t, w[k] - h, z[k])) / (2 * h)
        h = 1e-6
        dr[K + k] = (_lsim_response(case.t, w[k], z[k] + h)
                     - _lsim_response(case.t, w[k], z[k] - h)) / (2 * h)
    noise = NOISE * np.sqrt(np.mean(case.clean**2, axis=1))
    J = np.zeros((S, n, 2 * K + S * (K + 1)))
    for s in range(S):
        g = np.array([case.parts[s, keep[k]] @ r[k] / (r[k] @ r[k]) for k in range(K)])
        J[s, :, :K] = (g[:, None] * dr[:K]).T
        J[s, :, K:2 * K] = (g[:, None] * dr[K:]).T
        base = 2 * K + s * (K + 1)
        J[s, :, base:base + K] = r.T
        J[s, :, base + K] = 1.0
        J[s] /= noise[s]
    J2 = J.reshape(S * n, -1)
    sd = np.sqrt(np.diag(np.linalg.inv(J2.T @ J2)))
    out = np.full(case.freqs.size, np.nan)
    out[keep] = sd[:K] / w
    return out, keep


def _errors(case, seeds):
    """Per seed and required mode: the free fit's and the refined fit's relative errors and
    the refined u90 (3 sigma, relative)."""
    req = case.required
    free, oe, u90 = (np.full((len(seeds), req.size), np.nan) for _ in range(3))
    for i, seed in enumerate(seeds):
        rec = case.record(seed)
        ident = identify(rec, n_modes=None)
        fit = fit_with_input(rec.t, rec.signals, KICK, ident.freqs, ident.zetas)
        for j, k in enumerate(req):
            a = int(np.argmin(np.abs(ident.freqs - case.freqs[k])))
            b = int(np.argmin(np.abs(fit.freqs - case.freqs[k])))
            free[i, j] = ident.freqs[a] / case.freqs[k] - 1
            oe[i, j] = fit.freqs[b] / case.freqs[k] - 1
            u90[i, j] = 3 * fit.freqs_std[b] / case.freqs[k]
    return free, oe, u90


def _rms(e: np.ndarray) -> np.ndarray:
    return np.sqrt(np.mean(e**2, axis=0))


@pytest.mark.parametrize("hw,outputs", [(0.05, BOTH), (0.1, ("eta_rel",))])
def test_the_input_known_fit_reaches_its_bound_and_beats_the_free_fit(hw, outputs):
    # h/W 0.05: the 7 % pair (4.38 / 4.70 rad/s) in both signals; h/W 0.1: the paper's
    # crane in eta alone; 100 Hz, seeds 0-7
    case = plant_case(hw, 3.0, 100.0, outputs)
    crb, _ = crb_known_input(case)
    free, oe, _ = _errors(case, range(8))
    bound = crb[case.required]
    assert np.all(_rms(oe) <= 2.0 * bound), (_rms(oe), bound)
    # the lowest two modes (the swing and the first sloshing) at least 1.5x better
    assert np.all(_rms(free)[:2] >= 1.5 * _rms(oe)[:2]), (_rms(free), _rms(oe))


def test_the_bound_here_is_below_the_free_responses():
    # not vacuous: knowing the input is worth a factor (one gain a mode instead of an
    # amplitude and a phase), so a fit at the free-response CRB would fail the test above
    case = plant_case(0.1, 3.0, 100.0, ("eta_rel",))
    known, _ = crb_known_input(case)
    free, _ = crb(case)
    req = case.required[:2]
    assert np.all(free[req] / case.freqs[req] >= 2.0 * known[req])   # crb(): rad/s


def test_the_refined_interval_covers_the_truth():
    # 20 noise seeds (0..19), the paper's crane, eta alone, 4 s at 100 Hz, the modes with
    # >= SHARE of the rms: the 3-sigma interval covers the true frequency in >= 90 %
    case = plant_case(0.1, 3.0, 100.0, ("eta_rel",))
    assert np.max(case.share[0, case.required]) >= SHARE
    _, oe, u90 = _errors(case, range(20))
    cover = np.abs(oe) <= u90
    assert np.all(cover.mean(axis=0) >= 0.9), cover.mean(axis=0)


def test_a_pair_closer_than_a_bin_keeps_an_interval_that_covers():
    # the 7 % pair (0.32 rad/s apart, a 4 s record's bin is 1.57) in eta alone: the local
    # error of the refined fit is too small there (its own u90 covers ~80 %), so such a
    # mode keeps the free fit's wider one: 20 seeds, every required mode covered >= 90 %
    case = plant_case(0.05, 3.0, 100.0, ("eta_rel",))
    cover = []
    for seed in range(20):
        rec = case.record(seed)
        ident = identify(rec, n_modes=None)
        ref, refined, _ = refine_identification(ident, rec.t, rec.signals, KICK)
        assert refined
        row = []
        for k in case.required:
            b = int(np.argmin(np.abs(ref.freqs - case.freqs[k])))
            row.append(abs(ref.freqs[b] - case.freqs[k]) <= 3 * ref.freqs_std[b])
        cover.append(row)
    assert np.all(np.mean(cover, axis=0) >= 0.9), np.mean(cover, axis=0)


def test_a_wrong_input_is_not_taken():
    # the record told a history 40 ms late (a drive's following error, a sensor's delay):
    # the refined fit cannot match the noise, and the free fit is kept
    case = plant_case(0.1, 3.0, 100.0, BOTH)
    rec = case.record(0)
    ident = identify(rec, n_modes=None)
    late = Profile(KICK.t + 0.04, KICK.a)
    same, refined, _ = refine_identification(ident, rec.t, rec.signals, late)
    assert refined is False and same is ident
    better, refined, _ = refine_identification(ident, rec.t, rec.signals, KICK)
    assert refined is True
    assert np.all(np.diff(better.freqs) > 0)
    assert np.all(better.freqs_std[:3] < ident.freqs_std[:3])


def test_bad_records_are_named():
    case = plant_case(0.1, 3.0, 100.0, ("theta",))
    with pytest.raises(DesignError) as exc:
        fit_with_input(case.t[:5], case.clean[:, :5], KICK, case.freqs[:3], case.zetas[:3])
    assert exc.value.parameter == "record"
    y = case.clean.copy()
    y[0, 10] = np.nan
    with pytest.raises(DesignError) as exc:
        fit_with_input(case.t, y, KICK, case.freqs[:3], case.zetas[:3])
    assert exc.value.parameter == "record"
    with pytest.raises(DesignError) as exc:
        fit_with_input(case.t, case.clean, KICK, [], [])
    assert exc.value.parameter == "freqs"


def test_an_exact_record_gives_the_exact_modes():
    # no noise: the refined modes are the plant's to rounding, nothing divides by zero
    case = plant_case(0.1, 3.0, 100.0, BOTH)
    keep = np.flatnonzero(np.max(case.share, axis=0) >= 1e-6)
    fit = fit_with_input(case.t, case.clean, KICK, case.freqs[keep] * 1.002,
                         case.zetas[keep] * 1.1)
    assert np.allclose(fit.freqs, case.freqs[keep], rtol=1e-7)
    assert np.allclose(fit.zetas, case.zetas[keep], rtol=1e-4)
