"""ZVD and EI widen the band of frequencies the command leaves (nearly) at rest."""

import numpy as np
import pytest

from msic.core.fastest import fastest_tau_a
from msic.core.modal import modal_state
from msic.core.nominal import NOMINAL_FREQS
from msic.core.robust import ei_frequencies, insensitive_range, sensitivity_curve
from msic.errors import MsicError
from msic.io.spec import DesignSpec

W3 = NOMINAL_FREQS


def fastest(spec: DesignSpec):
    return fastest_tau_a(spec.modes(), 1.0, 0.4).command


@pytest.mark.parametrize("w", [np.pi, 4.707, 6.275])
def test_zvd_insensitive_range_is_wider_than_zv(w):
    zv = fastest(DesignSpec((w,)))
    zvd = fastest(DesignSpec((w,), robust="zvd"))
    r_zv = insensitive_range(zv.profile, w, 0.05)
    r_zvd = insensitive_range(zvd.profile, w, 0.05)
    assert r_zv.lo < 0 < r_zv.hi
    assert r_zvd.lo < r_zv.lo and r_zvd.hi > r_zv.hi
    assert r_zvd.width > r_zv.width


def test_insensitive_range_edges_are_at_the_tolerance():
    cmd = fastest(DesignSpec((np.pi,)))
    r = insensitive_range(cmd.profile, np.pi, 0.05)
    at = sensitivity_curve(cmd.profile, [np.pi], [1 + r.lo, 1 + r.hi]).residual[0]
    assert at == pytest.approx([0.05, 0.05], rel=1e-6)
    inside = sensitivity_curve(cmd.profile, [np.pi], np.linspace(1 + r.lo, 1 + r.hi, 201))
    assert inside.residual.max() <= 0.05 + 1e-9


@pytest.mark.parametrize("freqs, which", [((np.pi,), None), (W3, (2,))])
def test_ei_covers_more_of_its_band(freqs, which):
    band = (-0.3, 0.5)
    ratios = np.linspace(1 + band[0], 1 + band[1], 2001)
    target = freqs[(which or (1,))[0] - 1]
    cover = {}
    for robust in ("zv", "zvd", "ei"):
        spec = DesignSpec(freqs, robust=robust, zvd_modes=which if robust == "zvd" else None,
                          band=band, ei_modes=which)
        cmd = fastest(spec)
        cover[robust] = float(np.mean(
            sensitivity_curve(cmd.profile, [target], ratios).residual[0] <= 0.05))
    assert cover["ei"] > cover["zvd"] and cover["ei"] > cover["zv"]


def test_sensitivity_curve_is_normalized_by_an_unshaped_step():
    """1.0 means as bad as an instant velocity step: check against that step's own residual."""
    cmd = fastest(DesignSpec((np.pi,)))
    w_actual = np.pi * 1.37
    st = modal_state(cmd.profile, [w_actual])
    expected = st.amplitude[0] / (cmd.v_f / w_actual)
    got = sensitivity_curve(cmd.profile, [np.pi], [1.37]).residual[0, 0]
    assert got == pytest.approx(expected, rel=1e-12)
    # an unshaped rectangular pulse far shorter than a period is nearly an impulse: ~1
    from msic.core.profile import steps_profile

    pulse = steps_profile([1e4], 1e-4 * 0.4)
    assert sensitivity_curve(pulse, [np.pi], [1.0]).residual[0, 0] == pytest.approx(1, rel=1e-4)


def test_ei_band_validation():
    assert ei_frequencies(10.0, (-0.2, 0.3), inset=1.0) == pytest.approx([8.0, 13.0])
    lo, hi = ei_frequencies(10.0, (-0.2, 0.3))
    assert 8.0 < lo < 10.0 < hi < 13.0
    with pytest.raises(MsicError, match="band"):
        ei_frequencies(10.0, (0.2, 0.3))
    with pytest.raises(MsicError, match="band"):
        ei_frequencies(10.0, (-1.5, 0.3))
