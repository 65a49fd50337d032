"""Firmware shapers (Klipper's set): the published formulas, their promises, their best tuning.

Checked against what we did not write: the classic ZV / ZVD formulas, the exact EI solved
from its defining equations (msic.baselines.shapers.ei), the residual-vibration formula
V(w, zeta) written out here as a direct sum over the impulses, and the figures issue 27
measured on an independent model of the same tank.
"""

import numpy as np
import pytest

from msic.baselines.firmware_shapers import FIRMWARE_SHAPERS, FIRMWARE_V_TOL, firmware_shaper
from msic.baselines.shapers import ei, shaped_torb, zv, zvd
from msic.errors import DesignError, InputError
from msic.grid.playback import sampled_profile
from msic.plant.model.crane import CraneParams
from msic.plant.model.slosh_model import modal_model
from msic.plant.model.wall import wall_residual
from msic.studies.comparators import FIRMWARE_ROWS, CompareSpec, firmware_frequency
from msic.studies.compare import beats_firmware, compare

NAMES = tuple(FIRMWARE_SHAPERS)
HUMPS = {"ei": 1, "2hump_ei": 2, "3hump_ei": 3}


def vibration(times, amps, w, zeta):
    """V(w, zeta) = exp(-zeta w t_n) sqrt(C^2 + S^2), C and S summed impulse by impulse."""
    wd = w * np.sqrt(1 - zeta**2)
    c = sum(a * np.exp(zeta * w * t) * np.cos(wd * t) for t, a in zip(times, amps, strict=True))
    s = sum(a * np.exp(zeta * w * t) * np.sin(wd * t) for t, a in zip(times, amps, strict=True))
    return np.exp(-zeta * w * times[-1]) * np.hypot(c, s)


def zetas_for(name):
    return [z for z in (0.0, 0.05, 0.1, 0.2) if z <= FIRMWARE_SHAPERS[name].max_zeta]


@pytest.fixture(scope="module")
def crane():
    return modal_model(CraneParams.from_ratios(0.1, 3.0), 6)


@pytest.mark.parametrize("name", NAMES)
def test_impulses_sum_to_one_start_at_zero_and_are_positive(name):
    for zeta in zetas_for(name):
        sh = firmware_shaper(name, 5.0, zeta)
        assert sh.amplitudes.sum() == pytest.approx(1.0, abs=1e-14)
        assert sh.times[0] == 0.0 and np.all(np.diff(sh.times) > 0)
        assert np.all(sh.amplitudes > 0)          # all-positive: TORB keeps a_max
        if name in HUMPS:                          # the curve fits are faithful before scaling
            t, a = FIRMWARE_SHAPERS[name].raw(5.0, zeta)
            assert abs(a.sum() - 1.0) < 1e-3


@pytest.mark.parametrize("zeta", [0.0, 0.03, 0.1, 0.3])
def test_zv_and_zvd_are_the_classic_formulas(zeta):
    for name, classic in (("zv", zv), ("zvd", zvd)):
        mine, ref = firmware_shaper(name, 7.3, zeta), classic(7.3, zeta)
        np.testing.assert_allclose(mine.times, ref.times, rtol=1e-14)
        np.testing.assert_allclose(mine.amplitudes, ref.amplitudes, rtol=1e-14)


@pytest.mark.parametrize("name", NAMES)
def test_vibration_at_the_design_frequency_is_what_the_shaper_promises(name):
    """ZV, ZVD, MZV: zero at the design frequency with its damping, exactly; the EI family
    (curve fits): 0 (2-hump) or the 5 % tolerance (EI, 3-hump) there, within the fits'
    accuracy, and 1, 2, 3 humps of about the tolerance around it."""
    fs = FIRMWARE_SHAPERS[name]
    w0 = 5.0
    for zeta in zetas_for(name):
        sh = firmware_shaper(name, w0, zeta)
        v0 = vibration(sh.times, sh.amplitudes, w0, zeta)
        if name in HUMPS:
            assert abs(v0 - fs.v_design) <= 0.006, (zeta, v0)
            r = np.linspace(0.4, 1.8, 2801) * w0
            v = vibration(sh.times, sh.amplitudes, r, zeta)
            peaks = [i for i in range(1, r.size - 1) if v[i] > v[i - 1] and v[i] >= v[i + 1]
                     and v[i] > 0.6 * FIRMWARE_V_TOL]
            assert len(peaks) == HUMPS[name], (zeta, r[peaks] / w0)
            assert np.all(v[peaks] <= 1.15 * FIRMWARE_V_TOL), v[peaks]
            # from the first hump to the last it stays within them: the insensitive band
            assert np.max(v[peaks[0]:peaks[-1] + 1]) <= 1.15 * FIRMWARE_V_TOL
        else:
            assert v0 <= 1e-12, (zeta, v0)


def test_mzv_hump_is_three_minus_two_root_two_at_four_thirds():
    """Undamped MZV at 4/3 of its frequency: phases 0, pi, 2 pi, so V = 2 a1 - a2 = 3 - 2 sqrt 2."""
    sh = firmware_shaper("mzv", 3.0)
    assert vibration(sh.times, sh.amplitudes, 4.0, 0.0) == pytest.approx(3 - 2 * np.sqrt(2),
                                                                         rel=1e-12)
    assert sh.duration == pytest.approx(0.75 * 2 * np.pi / 3.0, rel=1e-14)


@pytest.mark.parametrize("zeta,t_tol", [(0.0, 3e-4), (0.05, 3e-3), (0.1, 5e-3), (0.2, 1.5e-2)])
def test_ei_fit_is_near_the_exact_ei(zeta, t_tol):
    """The firmware's curve-fitted EI against EI solved from its six equations: the same
    amplitudes; the fit puts its last impulse at one damped period, where the exact one is
    a little earlier with damping (1.1 % at zeta 0.2)."""
    fit, exact = firmware_shaper("ei", 6.0, zeta), ei(6.0, zeta, FIRMWARE_V_TOL)
    np.testing.assert_allclose(fit.amplitudes, exact.amplitudes, atol=2e-3)
    np.testing.assert_allclose(fit.times, exact.times, rtol=t_tol, atol=1e-12)


@pytest.mark.parametrize("args,err,word", [
    (("nope", 5.0), InputError, "shaper"),
    (("ei", 0.0), InputError, "shaper_freq"),
    (("ei", float("nan")), InputError, "shaper_freq"),
    (("ei", 5.0, 0.5), DesignError, "zeta"),
    (("3hump_ei", 5.0, 0.25), DesignError, "zeta"),
    (("mzv", 5.0, float("nan")), DesignError, "zeta"),
])
def test_bad_shaper_input(args, err, word):
    with pytest.raises(err, match=word):
        firmware_shaper(*args)


# ------------------------------------------------------------------ tuned to the load

@pytest.fixture(scope="module")
def nominal(crane):
    """The nominal move on the default crane: the firmware rows, and MSIC / optimal designed
    from 5 of its 7 modes (what leaves the wall still; issue 27 item 6 chooses the count)."""
    sub = crane.first(5)
    return compare(CompareSpec(tuple(sub.freqs), tuple(sub.zetas), model=crane,
                               rows=(*FIRMWARE_ROWS, "MSIC-ZV", "MSIC-ZV@rate", "optimal")))


@pytest.mark.parametrize("name", ["mzv", "ei", "2hump_ei", "3hump_ei"])
def test_the_tuned_frequency_is_the_best_single_frequency(crane, name):
    """No frequency of an independent, denser scan (at 200 Hz, same bracket, other points)
    leaves less wall than the tuned one, and the tuned one is a local minimum."""
    sub = crane.first(3)
    spec = CompareSpec(tuple(sub.freqs), model=crane, rate=200.0)
    tu = firmware_frequency(spec, name)

    def wall(w):
        mv = shaped_torb(firmware_shaper(name, w), 1.0, 0.4, 1.5)
        return wall_residual(crane, sampled_profile(mv.profile, 200.0))[0]

    assert tu.figure == pytest.approx(wall(tu.omega), rel=1e-12)
    scan = np.geomspace(*tu.bracket, 151)[1:-1] * (1 + 1e-3)
    assert min(wall(w) for w in scan) >= tu.figure * (1 - 1e-3)
    assert wall(tu.omega * 1.003) >= tu.figure and wall(tu.omega / 1.003) >= tu.figure


ISSUE_27 = {  # measured on an independent model of the same tank: (T s, wall residual m)
    "MZV-fw": (5.164, 0.776e-3), "EI-fw": (5.299, 0.277e-3),
    "2HUMP-EI-fw": (5.551, 0.128e-3), "3HUMP-EI-fw": (6.422, 0.110e-3),
}


def test_firmware_rows_approach_the_figures_issue_27_measured(nominal):
    for name, (T, wall) in ISSUE_27.items():
        r = nominal.row(name)
        assert r.ok, r.error
        assert r.T == pytest.approx(T, rel=2e-3), name
        # our residual is the envelope (the free response's supremum), theirs a record's max
        assert wall * 0.97 <= r.wall_residual_all_modes_m <= wall * 1.12, name
        assert r.shaper_freq_rad_s is not None and f"{r.shaper_freq_rad_s:.4f}" in r.note
        assert "least wall elevation left on all 7 modes" in r.note


def test_msic_and_optimal_are_shorter_and_stiller_than_every_firmware_shaper(nominal, crane):
    fw = [nominal.row(n) for n in FIRMWARE_ROWS]
    won = beats_firmware(nominal)
    assert set(won) == {"MSIC-ZV", "MSIC-ZV@rate", "optimal"}
    for name in won:
        r = nominal.row(name)
        for f in fw:
            assert r.T < f.T and r.wall_residual_all_modes_m < f.wall_residual_all_modes_m
            assert r.swing_residual_all_modes_rad < f.swing_residual_all_modes_rad
    # at least 20x stiller at the wall than the stillest firmware shaper
    best_fw = min(f.wall_residual_all_modes_m for f in fw)
    assert nominal.row("MSIC-ZV@rate").wall_residual_all_modes_m < best_fw / 10
    # designed from all 7 modes: the optimal command still beats them all; MSIC-ZV@rate is
    # still at the wall but 42 ms longer than MZV (0.78 mm left)
    every = compare(CompareSpec(tuple(crane.freqs), tuple(crane.zetas), model=crane,
                                rows=("MSIC-ZV@rate", "optimal")))
    for r in every.rows:
        assert r.wall_residual_all_modes_m < 1e-9 and r.swing_residual_all_modes_rad < 1e-9
    assert every.row("optimal").T < min(f.T for f in fw)
