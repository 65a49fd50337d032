"""An external log's clock found from the data (msic.plant.identification.clock_align,
modal_input_fit's delay).

The log is made here without the project's simulator: each mode's response by
scipy.signal.lsim (zero-order hold on the drive's 1 kHz ticks: a trapezoid move of
0.4 s ramps), mixed into two signals, sampled at a logger's own 173 Hz instants on
its own clock (the move starts at log time D = 7.654321 s, unknown to the fit), noise
5 % of each signal's rms, noise seed = trial seed.  The modes start from ``identify``
on the free response after the latest the move could have ended.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from msic.core.profile import Profile
from msic.errors import DesignError
from msic.plant.identification.clock_align import align_clock
from msic.plant.identification.identify import identify, make_record
from msic.plant.identification.modal_input_fit import fit_with_input

RATE, LOG_RATE, D = 1000.0, 173.0, 7.654321
ACC = np.concatenate([np.ones(400), np.zeros(3350), -np.ones(400), np.zeros(10000)])
HISTORY = Profile(np.arange(ACC.size + 1) / RATE, ACC)
W, Z = np.array([3.6, 12.0, 19.0]), np.array([0.004, 0.01, 0.015])
C = np.array([[-0.3, 0.02, 0.0], [0.0, 0.01, 0.006]])
LO, HI = D - 0.3, D + 1.9              # what a session can bound it to (latency 2 s)


def _clean(rate_error: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    grid = np.arange(ACC.size) / RATE
    q = np.array([signal.lsim(signal.lti([1.0], [1.0, 2 * z * w, w * w]), ACC, grid,
                              interp=False)[1] for w, z in zip(W, Z, strict=True)])
    tl = np.arange(int((D - 1.0) * LOG_RATE), int((D + 14.0) * LOG_RATE)) / LOG_RATE
    ts = (tl - D) / (1 + rate_error)            # the axis' seconds at the log's stamps
    return tl, C @ np.array([np.interp(ts, grid, qi, left=0.0) for qi in q])


TL, CLEAN = _clean()


def _trial(seed: int, y: np.ndarray | None = None):
    rng = np.random.default_rng(seed)
    if y is None:
        sd = 0.05 * np.sqrt(np.mean(CLEAN**2, axis=1, keepdims=True))
        y = CLEAN + sd * rng.standard_normal(CLEAN.shape)
    free = TL >= HI + ACC[:4150].size / RATE
    ident = identify(make_record(TL[free] - TL[free][0], y[:, free], ("a", "b")), fmin=2,
                     fmax=60)
    al = align_clock(TL, y, HISTORY, ident.freqs, ident.zetas, LO, HI, ident.residual_rms)
    return ident, al, y


def test_the_delay_is_found_to_a_fraction_of_a_tick_and_its_error_is_reported():
    errs, stds = [], []
    for seed in range(16):
        ident, al, y = _trial(seed)
        assert al.contrast > 100                       # the data say where the move was
        assert abs(al.delay - D) < 2e-3                # the grid and scalar search alone
        fit = fit_with_input(TL, y, HISTORY, ident.freqs, ident.zetas, delay=al.delay)
        errs.append(fit.delay - D)
        stds.append(fit.delay_std)
        # the modes it refines with the delay are the truth's
        assert np.max(np.abs(np.sort(fit.freqs)[:2] / W[:2] - 1)) < 2e-3
    e, s = np.array(errs), np.array(stds)
    assert np.max(np.abs(e)) < 0.5e-3                  # half a drive tick at 1 kHz
    assert abs(np.mean(e)) < 3 * np.sqrt(np.mean(e**2) / e.size) + 1e-5   # no bias
    # the reported error is the spread's scale (between 0.5x and 2x its rms)
    ratio = np.sqrt(np.mean(e**2)) / np.mean(s)
    assert 0.5 < ratio < 2.0, ratio


def test_a_log_clock_running_fast_is_found_with_the_delay():
    # 200 ppm fast: over the 15 s log, 3 ms; the joint fit finds both
    tl, clean = _clean(200e-6)
    errs = []
    for seed in range(6):
        rng = np.random.default_rng(seed)
        y = clean + 0.05 * np.sqrt(np.mean(clean**2, axis=1, keepdims=True)) * \
            rng.standard_normal(clean.shape)
        ident, al, _ = _trial(seed, y)
        fit = fit_with_input(TL, y, HISTORY, ident.freqs, ident.zetas, delay=al.delay,
                             clock_rate=True)
        assert fit.rate_std < 80e-6 and abs(fit.delay - D) < 1e-3     # (measured: 48 ppm)
        errs.append((fit.rate - 200e-6) / fit.rate_std)
        # the modes come out on the axis' clock, not the log's
        assert np.max(np.abs(np.sort(fit.freqs)[:2] / W[:2] - 1)) < 2e-3
    assert np.max(np.abs(errs)) < 4 and np.sqrt(np.mean(np.square(errs))) < 2.5


def test_exact_log_gives_the_delay_to_microseconds():
    ident, al, y = _trial(0, CLEAN.copy())
    fit = fit_with_input(TL, y, HISTORY, ident.freqs, ident.zetas, delay=al.delay)
    assert abs(fit.delay - D) < 2e-5


def test_a_log_without_the_response_has_no_contrast():
    # noise alone where the load's motion should be: no delay fits better than another
    rng = np.random.default_rng(3)
    y = rng.standard_normal(CLEAN.shape) * 1e-3
    y[:, TL >= HI + 4.15] += CLEAN[:, TL >= HI + 4.15]      # a free response to fit modes on
    _, al, _ = _trial(3, y)
    assert al.contrast < 4.0


def test_bad_bounds_and_records_are_refused():
    with pytest.raises(DesignError, match="delay bounds"):
        align_clock(TL, CLEAN, HISTORY, W, Z, 2.0, 1.0)
    with pytest.raises(DesignError, match="freqs"):
        align_clock(TL, CLEAN, HISTORY, [], [], LO, HI)
    y = CLEAN.copy()
    y[0, 5] = np.nan
    with pytest.raises(DesignError, match="record"):
        align_clock(TL, y, HISTORY, W, Z, LO, HI)
